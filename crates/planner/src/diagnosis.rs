//! Why planning failed, in terms a user can act on: an [`Obstruction`] (which link touches or
//! comes closest to which obstacle, at which configuration, by how much) for a start or goal
//! in collision, and a [`SearchDiagnosis`] for a search that ran out of time or iterations —
//! how close the two RRT-Connect trees came to each other, what blocks the straight segment
//! between their closest nodes, and the narrowest clearance any tree node reached.
//!
//! Everything here runs once, after the search has stopped; none of it is on the planner's
//! hot path. Distances come from [`StateValidityChecker::nearest_obstacle`] (for a collision
//! world: the sphere model's signed distance, padding included).

use std::fmt;

use evade_geometry::{ContactKind, Proximity};
use evade_kinematics::Joints;
use serde::Serialize;

use crate::validity::{StateValidityChecker, distance_squared, interpolate};

/// A link near (or in) an obstacle at one configuration.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Obstruction {
    /// The robot link, e.g. `forearm_link`.
    pub link: String,
    /// The object, or the other link of a self-collision pair.
    pub other: String,
    /// Whether `other` is a robot link (self-collision) rather than a scene object.
    pub other_is_link: bool,
    /// Signed distance, metres: clearance when positive, minus the penetration depth when
    /// negative.
    pub distance_m: f64,
    /// The configuration.
    pub joints: Joints,
}

impl Obstruction {
    /// The obstruction of a [`Proximity`] at `joints` (`None` for a contact that names no
    /// pair, e.g. non-finite joints).
    pub fn new(p: &Proximity, joints: Joints) -> Option<Obstruction> {
        let other_is_link = match p.contact.kind {
            ContactKind::Object => false,
            ContactKind::Link => true,
            ContactKind::InvalidJoints | ContactKind::NoRobot => return None,
        };
        Some(Obstruction {
            link: p.contact.link.clone(),
            other: p.contact.other.clone(),
            other_is_link,
            distance_m: p.distance,
            joints,
        })
    }

    /// The closest obstacle of `world` at `q`, if the world can tell.
    pub fn at<W: StateValidityChecker + ?Sized>(world: &W, q: &Joints) -> Option<Obstruction> {
        world
            .nearest_obstacle(q)
            .and_then(|p| Obstruction::new(&p, *q))
    }

    /// "link L with object `O`" / "link L with link M".
    pub fn pair(&self) -> String {
        if self.other_is_link {
            format!("link {} with link {}", self.link, self.other)
        } else {
            format!("link {} with object `{}`", self.link, self.other)
        }
    }
}

impl fmt::Display for Obstruction {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let what = if self.distance_m < 0.0 {
            format!("penetration {:.1} mm", -1e3 * self.distance_m)
        } else {
            format!("clearance {:.1} mm", 1e3 * self.distance_m)
        };
        write!(
            f,
            "{}, {what}, at {}",
            self.pair(),
            joints_text(&self.joints)
        )
    }
}

fn joints_text(q: &Joints) -> String {
    let parts: Vec<String> = q.iter().map(|v| format!("{v:.3}")).collect();
    format!("[{}] rad", parts.join(", "))
}

/// What an unsuccessful search reached.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct SearchDiagnosis {
    /// Samples drawn.
    pub iterations: u64,
    /// Nodes of the start tree.
    pub start_tree_nodes: usize,
    /// Nodes of the goal tree.
    pub goal_tree_nodes: usize,
    /// Joint-space distance between the closest start-tree and goal-tree nodes found,
    /// radians (over every pair when there are at most [`SearchDiagnosis::MAX_PAIRS`],
    /// otherwise over evenly strided nodes of the larger tree).
    pub gap_rad: f64,
    /// The start-tree node of that pair.
    pub start_side: Joints,
    /// The goal-tree node of that pair.
    pub goal_side: Joints,
    /// The first configuration on the straight segment between the pair, sampled every
    /// [`SearchDiagnosis::SEGMENT_STEP`] rad, that is in collision, and what it hits;
    /// `None` when every sample is free (the trees had not tried that connection) or the
    /// world cannot name the obstacle.
    pub blocked_by: Option<Obstruction>,
    /// The tree node of least clearance among those examined, and its closest obstacle: the
    /// narrowest place the search reached.
    pub narrowest: Option<Obstruction>,
    /// Tree nodes whose clearance was measured (all, up to
    /// [`SearchDiagnosis::MAX_CLEARANCE_NODES`]; otherwise evenly strided).
    pub nodes_examined: usize,
}

impl SearchDiagnosis {
    /// Most node pairs compared when looking for the trees' closest pair.
    pub const MAX_PAIRS: usize = 20_000_000;
    /// Most tree nodes whose clearance is measured.
    pub const MAX_CLEARANCE_NODES: usize = 4096;
    /// Sample spacing on the segment between the closest pair, radians.
    pub const SEGMENT_STEP: f64 = 0.01;

    /// Diagnoses a search that stopped with trees `start_tree` and `goal_tree` (live nodes
    /// only) after `iterations` samples.
    pub fn of<W: StateValidityChecker + ?Sized>(
        world: &W,
        start_tree: &[Joints],
        goal_tree: &[Joints],
        iterations: u64,
    ) -> Option<SearchDiagnosis> {
        let (first_s, first_g) = (start_tree.first()?, goal_tree.first()?);
        // Closest pair: every pair, or the smaller tree against a stride of the larger.
        let (small, large, small_is_start) = if start_tree.len() <= goal_tree.len() {
            (start_tree, goal_tree, true)
        } else {
            (goal_tree, start_tree, false)
        };
        let per_small = (Self::MAX_PAIRS / small.len().max(1)).max(1);
        let stride = large.len().div_ceil(per_small).max(1);
        let mut best = (f64::INFINITY, *first_s, *first_g);
        for a in small {
            for b in large.iter().step_by(stride) {
                let d = distance_squared(a, b);
                if d < best.0 {
                    best = if small_is_start {
                        (d, *a, *b)
                    } else {
                        (d, *b, *a)
                    };
                }
            }
        }
        let (gap_sq, start_side, goal_side) = best;
        let gap_rad = gap_sq.sqrt();
        let steps = ((gap_rad / Self::SEGMENT_STEP).ceil() as usize).clamp(1, 100_000);
        let blocked_by = (1..=steps)
            .map(|k| interpolate(&start_side, &goal_side, k as f64 / steps as f64))
            .find(|q| !world.is_valid(q))
            .and_then(|q| Obstruction::at(world, &q));
        let total = start_tree.len() + goal_tree.len();
        let stride = total.div_ceil(Self::MAX_CLEARANCE_NODES).max(1);
        let mut narrowest: Option<Obstruction> = None;
        let mut nodes_examined = 0;
        for q in start_tree.iter().chain(goal_tree).step_by(stride) {
            nodes_examined += 1;
            if let Some(o) = Obstruction::at(world, q)
                && narrowest
                    .as_ref()
                    .is_none_or(|n| o.distance_m < n.distance_m)
            {
                narrowest = Some(o);
            }
        }
        Some(SearchDiagnosis {
            iterations,
            start_tree_nodes: start_tree.len(),
            goal_tree_nodes: goal_tree.len(),
            gap_rad,
            start_side,
            goal_side,
            blocked_by,
            narrowest,
            nodes_examined,
        })
    }
}

impl fmt::Display for SearchDiagnosis {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "after {} samples ({} + {} tree nodes) the trees came within {:.3} rad of each other",
            self.iterations, self.start_tree_nodes, self.goal_tree_nodes, self.gap_rad
        )?;
        match &self.blocked_by {
            Some(o) => write!(f, "; between them {}", o)?,
            None => write!(
                f,
                " ({} → {})",
                joints_text(&self.start_side),
                joints_text(&self.goal_side)
            )?,
        }
        if let Some(n) = &self.narrowest {
            write!(f, "; narrowest clearance reached: {n}")?;
        }
        Ok(())
    }
}

/// The text after "no path within …" for an optional diagnosis.
pub(crate) fn suffix(d: &Option<Box<SearchDiagnosis>>) -> String {
    match d {
        Some(d) => format!(": {d}"),
        None => String::new(),
    }
}
