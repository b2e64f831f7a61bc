//! RRT-Connect: J. J. Kuffner and S. M. LaValle, "RRT-Connect: An efficient approach to
//! single-query path planning", ICRA 2000.
//!
//! Two trees grow towards each other: one rooted at the start, one rooted at every goal of the
//! goal set. Each iteration draws a uniform sample, EXTENDs one tree one step (at most
//! [`RrtConnect::range`]) towards it, then CONNECTs the other tree to the new node (repeated
//! steps until it is reached or blocked); then the smaller tree is the one that EXTENDs
//! ([`RrtConnect::balanced`], the default; otherwise the trees swap roles). Before any sampling, the
//! straight segment from the start to each goal (closest first) is tried: most tabletop
//! problems are solved there.
//!
//! Edges are checked by the world's [`MotionValidator`] when they are added: certified
//! when the world is a collision world (it steps along the segment by the clearance it
//! finds), screened when [`crate::plan`] screens (the world's batched sampled check; `plan`
//! then certifies the path it returns). With a finite
//! [`RrtConnect::resolution`] the older lazy scheme is used instead: while growing, a tree
//! edge is only checked at states that far apart; when the trees meet, every edge on the
//! candidate path that is not yet certified goes through the certified check, and an edge
//! that fails is cut — its child node and every node grown from it are marked dead
//! (children always have larger indices than their parents, so one forward pass finds them)
//! — and the search goes on. Either way the returned path is collision-free on its
//! segments, not only at its vertices. A search that has not found a path after
//! [`RrtConnect::narrow_after`] samples switches to that lazy scheme with shorter edges
//! ([`RrtConnect::narrow_range`], [`RrtConnect::narrow_resolution`]): in narrow passages most
//! certified edges end in a dead branch, and certifying only the candidate paths' edges is
//! where the time is saved.
//!
//! Goals: the preferred goals (closest 2π-equivalents) are tried first; after
//! [`RrtConnect::ALTERNATIVE_GOAL_DELAY`] iterations the fallback equivalents of
//! [`ProblemDefinition::alternative_goals`] are tried by direct segments and join the goal
//! tree as roots.
//!
//! Data layout: a tree is a flat `Vec<[f64; 6]>` of nodes and a `Vec<u32>` of parent indices;
//! nearest-neighbour search is a linear scan (trees of these problems have tens to a few
//! thousand nodes, where a scan over contiguous memory beats a spatial index). Nothing is
//! allocated per iteration besides amortised tree growth.

use std::time::Instant;

use evade_kinematics::Joints;
use rand::SeedableRng;
use rand::rngs::StdRng;

use crate::diagnosis::{Obstruction, SearchDiagnosis};
use crate::problem::{PlanStatus, ProblemDefinition, Termination};
use crate::trajectory::Path;
use crate::validity::{CheckCounter, JointSpace, ValidityWorld, distance_squared, interpolate};

/// RRT-Connect parameters.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RrtConnect {
    /// Longest edge added by one EXTEND step, radians (joint-space Euclidean). Larger values
    /// explore faster in open space and waste more checks in clutter. 1.5 by default: the
    /// fastest of 0.6–3 on the seed, tabletop and UR5-URDF benchmark sets.
    pub range: f64,
    /// Seed of the sampler: the same seed, problem and world give the same path (when the
    /// time limit does not cut the search short).
    pub seed: u64,
    /// `f64::INFINITY` (the default): every tree edge is certified by the
    /// [`MotionValidator`](crate::MotionValidator) when it is added. A finite value grows
    /// edges lazily instead: checked only at states this many radians apart, and certified
    /// when they end up on a candidate solution (an edge that fails is cut from its tree with
    /// everything grown from it) — cheaper only with a world whose certified check is much
    /// dearer than a state check. The returned path is always fully certified.
    pub resolution: f64,
    /// After this many samples without a path the problem is taken to be narrow (a cage, a
    /// shelf) and the search switches to [`RrtConnect::narrow_range`] and
    /// [`RrtConnect::narrow_resolution`]: short edges grown lazily, certified when they end
    /// up on a candidate path (edges certified so far stay certified). `u64::MAX`: never.
    /// Open problems are solved before the switch (most by the direct segment), so their
    /// cost is unchanged; on the MotionBenchMaker UR5 cage set the switch cut the median
    /// planning time several-fold (see the README's planning table).
    pub narrow_after: u64,
    /// The range used after [`RrtConnect::narrow_after`] samples, radians.
    pub narrow_range: f64,
    /// The lazy edge resolution used after [`RrtConnect::narrow_after`] samples, radians
    /// (`f64::INFINITY` keeps certifying every edge).
    pub narrow_resolution: f64,
    /// Balanced trees (the default): the smaller tree EXTENDs each iteration (the other
    /// CONNECTs), instead of the two taking turns. A tree boxed in (a goal inside a cage or a
    /// shelf) then gets the samples it needs to find its way out: on the MotionBenchMaker
    /// cage set it halved the median planning time and the 95th percentile.
    pub balanced: bool,
}

impl Default for RrtConnect {
    fn default() -> Self {
        RrtConnect {
            range: 1.5,
            seed: 0,
            resolution: f64::INFINITY,
            narrow_after: 100,
            narrow_range: 0.75,
            narrow_resolution: 0.2,
            balanced: true,
        }
    }
}

/// What one `solve` did, for statistics.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct RrtStats {
    /// Samples drawn.
    pub iterations: u64,
    /// Nodes in the start tree plus the goal tree when the search stopped.
    pub tree_nodes: usize,
    /// Whether the straight start–goal segment solved the problem.
    pub direct: bool,
    /// After a timeout or the iteration limit: how close the trees came, and where the
    /// search was narrowest ([`SearchDiagnosis`]).
    pub diagnosis: Option<Box<SearchDiagnosis>>,
}

const ROOT: u32 = u32::MAX;

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
#[inline(never)]
fn nearest_avx2(cols: &[Vec<f64>; 6], n: usize, q: &Joints) -> usize {
    nearest_scan(cols, n, q)
}

#[inline(never)]
fn nearest_baseline(cols: &[Vec<f64>; 6], n: usize, q: &Joints) -> usize {
    nearest_scan(cols, n, q)
}

/// The scan behind [`Tree::nearest`]: eight nodes at a time, the first of equals.
#[inline(always)]
fn nearest_scan(cols: &[Vec<f64>; 6], n: usize, q: &Joints) -> usize {
    const W: usize = 8;
    let mut best = 0;
    let mut best_d = f64::INFINITY;
    let full = n / W * W;
    let mut base = 0;
    while base < full {
        let mut d = [0.0f64; W];
        for (col, &qj) in cols.iter().zip(q) {
            let Some(col) = col.get(base..base + W) else {
                break;
            };
            for k in 0..W {
                let t = col[k] - qj;
                d[k] += t * t;
            }
        }
        // Pairwise compare-and-select (no NaN rules): vector minima.
        let select = |a: f64, b: f64| if b < a { b } else { a };
        let m4: [f64; 4] = std::array::from_fn(|k| select(d[k], d[k + 4]));
        let m2: [f64; 2] = std::array::from_fn(|k| select(m4[k], m4[k + 2]));
        let least = select(m2[0], m2[1]);
        if least < best_d {
            for (k, &dk) in d.iter().enumerate() {
                if dk < best_d {
                    best_d = dk;
                    best = base + k;
                }
            }
        }
        base += W;
    }
    for i in full..n {
        let mut d = 0.0;
        for (j, col) in cols.iter().enumerate() {
            let t = col[i] - q[j];
            d += t * t;
        }
        if d < best_d {
            best_d = d;
            best = i;
        }
    }
    best
}

/// A search tree: flat nodes plus parent indices (`ROOT` for roots).
struct Tree {
    nodes: Vec<Joints>,
    /// The nodes by coordinate (structure of arrays), for the nearest-neighbour scan, which
    /// then runs over eight nodes at a time in vector lanes; a dead node's are +∞.
    cols: [Vec<f64>; 6],
    parent: Vec<u32>,
    /// Whether the edge to the parent has passed the certified check.
    certified: Vec<bool>,
    /// Cut from the tree (an ancestor edge failed certification).
    dead: Vec<bool>,
}

enum Extend {
    Trapped,
    Advanced(usize),
    Reached(usize),
}

impl Tree {
    fn with_roots(roots: &[Joints]) -> Tree {
        let mut nodes = Vec::with_capacity(256);
        nodes.extend_from_slice(roots);
        Tree {
            cols: std::array::from_fn(|j| roots.iter().map(|q| q[j]).collect()),
            parent: vec![ROOT; roots.len()],
            certified: vec![true; roots.len()],
            dead: vec![false; roots.len()],
            nodes,
        }
    }

    /// A further root (a goal that joins the search late).
    fn add_root(&mut self, q: Joints) {
        self.nodes.push(q);
        for (col, v) in self.cols.iter_mut().zip(q) {
            col.push(v);
        }
        self.parent.push(ROOT);
        self.certified.push(true);
        self.dead.push(false);
    }

    #[inline]
    fn push(&mut self, q: Joints, parent: usize) -> usize {
        self.nodes.push(q);
        for (col, v) in self.cols.iter_mut().zip(q) {
            col.push(v);
        }
        self.parent.push(parent as u32);
        self.certified.push(false);
        self.dead.push(false);
        self.nodes.len() - 1
    }

    /// The live node nearest to `q` (the first of equals; node 0 when none is live). The
    /// distances are summed in the order of [`distance_squared`], so the answer is the plain
    /// scan's. Compiled for AVX2 where the CPU has it (eight nodes in two registers).
    #[inline]
    fn nearest(&self, q: &Joints) -> usize {
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: the CPU has AVX2 (checked just above).
            return unsafe { nearest_avx2(&self.cols, self.nodes.len(), q) };
        }
        nearest_baseline(&self.cols, self.nodes.len(), q)
    }

    /// Certifies the edges from node `i` up to its root; on the first failure cuts the
    /// failing edge's child (and its descendants) and returns `false`.
    fn certify_branch<W: ValidityWorld + ?Sized>(
        &mut self,
        mut i: usize,
        world: &W,
        counter: &CheckCounter,
    ) -> bool {
        loop {
            let p = self.parent[i];
            if p == ROOT {
                return true;
            }
            let p = p as usize;
            if !self.certified[i] {
                if counter.check_motion(world, &self.nodes[p], &self.nodes[i]) {
                    self.certified[i] = true;
                } else {
                    self.cut(i);
                    return false;
                }
            }
            i = p;
        }
    }

    /// Marks node `i` and every descendant dead.
    fn cut(&mut self, i: usize) {
        self.kill(i);
        for j in i + 1..self.nodes.len() {
            let p = self.parent[j];
            if p != ROOT && self.dead[p as usize] {
                self.kill(j);
            }
        }
    }

    /// Marks node `i` dead and moves it out of the nearest-neighbour scan's reach.
    fn kill(&mut self, i: usize) {
        self.dead[i] = true;
        for col in &mut self.cols {
            col[i] = f64::INFINITY;
        }
    }

    /// The nodes not cut from the tree.
    fn live_nodes(&self) -> Vec<Joints> {
        self.nodes
            .iter()
            .zip(&self.dead)
            .filter(|(_, dead)| !**dead)
            .map(|(q, _)| *q)
            .collect()
    }

    /// Node `i` and its ancestors up to the root, `i` first.
    fn branch(&self, mut i: usize) -> Vec<Joints> {
        let mut out = Vec::new();
        loop {
            out.push(self.nodes[i]);
            let p = self.parent[i];
            if p == ROOT {
                return out;
            }
            i = p as usize;
        }
    }
}

impl RrtConnect {
    /// Iterations after which the fallback goals of
    /// [`ProblemDefinition::alternative_goals`] join the search: each is tried by a direct
    /// segment (closest first), then all valid ones become roots of the goal tree.
    pub const ALTERNATIVE_GOAL_DELAY: u64 = 48;

    /// Solves `problem` in `world` within `space`, stopping at `termination`; every question
    /// asked of the world is counted in `counter`.
    ///
    /// The start must lie inside the limits and be valid; goals outside the limits or in
    /// collision are dropped from the goal set (if none remains: [`PlanStatus::InvalidGoal`]).
    pub fn solve<W: ValidityWorld + ?Sized>(
        &self,
        world: &W,
        space: &JointSpace,
        problem: &ProblemDefinition,
        termination: Termination,
        counter: &CheckCounter,
        stats: &mut RrtStats,
    ) -> PlanStatus {
        self.solve_until(world, space, problem, termination, counter, stats, None)
    }

    /// [`RrtConnect::solve`] that also stops (as at a timeout, [`PlanStatus::Timeout`]) once
    /// `cancel` is set: a search racing another that has already won.
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn solve_until<W: ValidityWorld + ?Sized>(
        &self,
        world: &W,
        space: &JointSpace,
        problem: &ProblemDefinition,
        termination: Termination,
        counter: &CheckCounter,
        stats: &mut RrtStats,
        cancel: Option<&std::sync::atomic::AtomicBool>,
    ) -> PlanStatus {
        let started = Instant::now();
        let deadline = termination.deadline(started);
        *stats = RrtStats::default();
        let start = problem.start;
        if let Some((i, v, [lo, hi])) = space.violation(&start) {
            return PlanStatus::InvalidStart {
                reason: limit_reason(i, v, lo, hi),
                obstruction: None,
            };
        }
        if !counter.is_valid(world, &start) {
            let (reason, obstruction) = collision_reason(world, &start);
            return PlanStatus::InvalidStart {
                reason,
                obstruction,
            };
        }
        let mut goals: Vec<Joints> = Vec::with_capacity(problem.goals.len());
        let mut first_reason: Option<(String, Option<Obstruction>)> = None;
        for g in &problem.goals {
            if let Some((i, v, [lo, hi])) = space.violation(g) {
                first_reason.get_or_insert_with(|| (limit_reason(i, v, lo, hi), None));
                continue;
            }
            if counter.is_valid(world, g) {
                goals.push(*g);
            } else if first_reason.is_none() {
                first_reason = Some(collision_reason(world, g));
            }
        }
        if goals.is_empty() {
            let (reason, obstruction) =
                first_reason.unwrap_or_else(|| ("empty goal set".to_string(), None));
            return PlanStatus::InvalidGoal {
                reason,
                obstruction,
            };
        }
        // Closest goal first: the direct attempts and the goal tree's root order.
        goals.sort_by(|a, b| distance_squared(a, &start).total_cmp(&distance_squared(b, &start)));
        let resolution = self.resolution.max(1e-4);
        for g in &goals {
            if counter.filtered_motion(world, &start, g, resolution) {
                stats.direct = true;
                stats.tree_nodes = 2;
                return PlanStatus::Exact(Path {
                    waypoints: vec![start, *g],
                });
            }
        }

        let mut rng = StdRng::seed_from_u64(self.seed);
        let mut start_tree = Tree::with_roots(&[start]);
        let mut goal_tree = Tree::with_roots(&goals);
        let range = self.range.max(1e-6);
        let range_sq = range * range;
        // `a` is the tree that EXTENDs this iteration; `a_is_start` tells which one it is.
        let mut a_is_start = true;
        let mut iteration = 0u64;
        loop {
            let out_of_iterations = iteration >= termination.max_iterations;
            let cancelled = cancel.is_some_and(|c| c.load(std::sync::atomic::Ordering::Relaxed));
            if cancelled {
                stats.iterations = iteration;
                stats.tree_nodes = start_tree.nodes.len() + goal_tree.nodes.len();
                return PlanStatus::Timeout;
            }
            if out_of_iterations || deadline.is_some_and(|d| Instant::now() >= d) {
                stats.iterations = iteration;
                stats.tree_nodes = start_tree.nodes.len() + goal_tree.nodes.len();
                stats.diagnosis = SearchDiagnosis::of(
                    world,
                    &start_tree.live_nodes(),
                    &goal_tree.live_nodes(),
                    iteration,
                )
                .map(Box::new);
                return if out_of_iterations {
                    PlanStatus::IterationLimit
                } else {
                    PlanStatus::Timeout
                };
            }
            if iteration == Self::ALTERNATIVE_GOAL_DELAY && !problem.alternative_goals.is_empty() {
                let before = goal_tree.nodes.len();
                for g in &problem.alternative_goals {
                    if space.contains(g) && counter.is_valid(world, g) {
                        if counter.filtered_motion(world, &start, g, resolution) {
                            stats.iterations = iteration;
                            stats.direct = true;
                            stats.tree_nodes = start_tree.nodes.len() + goal_tree.nodes.len();
                            return PlanStatus::Exact(Path {
                                waypoints: vec![start, *g],
                            });
                        }
                        goal_tree.add_root(*g);
                    }
                }
                tracing::debug!(
                    "{} fallback goal equivalents joined the goal tree",
                    goal_tree.nodes.len() - before
                );
            }
            iteration += 1;
            let (range, range_sq, resolution) = if iteration > self.narrow_after {
                let r = self.narrow_range.max(1e-6);
                (r, r * r, self.narrow_resolution.max(1e-4))
            } else {
                (range, range_sq, resolution)
            };
            let sample = space.sample(&mut rng);
            let (ta, tb) = if a_is_start {
                (&mut start_tree, &mut goal_tree)
            } else {
                (&mut goal_tree, &mut start_tree)
            };
            let new_a = match extend(ta, &sample, range, range_sq, resolution, world, counter) {
                Extend::Trapped => None,
                Extend::Advanced(i) | Extend::Reached(i) => Some(i),
            };
            if let Some(ia) = new_a {
                let target = ta.nodes[ia];
                if let Some(ib) = connect(tb, &target, range, range_sq, resolution, world, counter)
                {
                    // Certify the candidate path; a failing edge is cut and the search goes on.
                    let certified = ta.certify_branch(ia, world, counter)
                        && tb.certify_branch(ib, world, counter);
                    if !certified {
                        a_is_start = self.next_extends_start(a_is_start, &start_tree, &goal_tree);
                        continue;
                    }
                    stats.iterations = iteration;
                    stats.tree_nodes = start_tree.nodes.len() + goal_tree.nodes.len();
                    let (si, gi) = if a_is_start { (ia, ib) } else { (ib, ia) };
                    let mut waypoints = start_tree.branch(si);
                    waypoints.reverse();
                    let to_goal = goal_tree.branch(gi);
                    // The connecting node appears at the end of one branch and the start of
                    // the other: keep it once.
                    waypoints.extend(to_goal.into_iter().skip(1));
                    return PlanStatus::Exact(Path { waypoints });
                }
            }
            a_is_start = self.next_extends_start(a_is_start, &start_tree, &goal_tree);
        }
    }

    /// Whether the start tree EXTENDs next: the trees take turns, or with
    /// [`RrtConnect::balanced`] the smaller one does.
    fn next_extends_start(&self, a_is_start: bool, start: &Tree, goal: &Tree) -> bool {
        if self.balanced {
            start.nodes.len() <= goal.nodes.len()
        } else {
            !a_is_start
        }
    }
}

fn limit_reason(joint: usize, value: f64, lo: f64, hi: f64) -> String {
    format!(
        "outside the joint limits: joint {} = {value:.4} rad, limits [{lo:.4}, {hi:.4}]",
        joint + 1
    )
}

/// Why `q` is invalid: the deepest contact with its penetration when the world can measure
/// it, else the world's own reason.
fn collision_reason<W: ValidityWorld + ?Sized>(
    world: &W,
    q: &Joints,
) -> (String, Option<Obstruction>) {
    if let Some(o) = Obstruction::at(world, q).filter(|o| o.distance_m <= 0.0) {
        return (
            format!(
                "in collision: {}, penetration {:.1} mm",
                o.pair(),
                -1e3 * o.distance_m
            ),
            Some(o),
        );
    }
    let reason = match world.invalid_reason(q) {
        Some(r) => format!("in collision: {r}"),
        None => "invalid".to_string(),
    };
    (reason, None)
}

/// One EXTEND step of `tree` towards `target`.
#[inline]
fn extend<W: ValidityWorld + ?Sized>(
    tree: &mut Tree,
    target: &Joints,
    range: f64,
    range_sq: f64,
    resolution: f64,
    world: &W,
    counter: &CheckCounter,
) -> Extend {
    let i = tree.nearest(target);
    step_from(tree, i, target, range, range_sq, resolution, world, counter)
}

#[inline]
#[allow(clippy::too_many_arguments)]
fn step_from<W: ValidityWorld + ?Sized>(
    tree: &mut Tree,
    from: usize,
    target: &Joints,
    range: f64,
    range_sq: f64,
    resolution: f64,
    world: &W,
    counter: &CheckCounter,
) -> Extend {
    let near = tree.nodes[from];
    let d_sq = distance_squared(&near, target);
    let (q_new, reached) = if d_sq <= range_sq {
        (*target, true)
    } else {
        (interpolate(&near, target, range / d_sq.sqrt()), false)
    };
    let certify = resolution.is_infinite();
    let ok = if certify {
        counter.check_motion(world, &near, &q_new)
    } else {
        counter.sampled_motion(world, &near, &q_new, resolution)
    };
    if !ok {
        return Extend::Trapped;
    }
    let j = tree.push(q_new, from);
    tree.certified[j] = certify;
    if reached {
        Extend::Reached(j)
    } else {
        Extend::Advanced(j)
    }
}

/// CONNECT: EXTEND `tree` towards `target` until it reaches it (returns the node that equals
/// `target`) or is blocked. After the first step the walk continues from the node just added,
/// which lies on the straight line to `target`.
#[inline]
fn connect<W: ValidityWorld + ?Sized>(
    tree: &mut Tree,
    target: &Joints,
    range: f64,
    range_sq: f64,
    resolution: f64,
    world: &W,
    counter: &CheckCounter,
) -> Option<usize> {
    let mut from = tree.nearest(target);
    loop {
        match step_from(
            tree, from, target, range, range_sq, resolution, world, counter,
        ) {
            Extend::Trapped => return None,
            Extend::Reached(j) => return Some(j),
            Extend::Advanced(j) => from = j,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::validity::fixtures::{BoxWorld, wall_world};
    use crate::validity::{MotionValidator, distance};

    fn space() -> JointSpace {
        JointSpace::from_limits(&[[-std::f64::consts::TAU, std::f64::consts::TAU]; 6])
    }

    fn solve(world: &BoxWorld, start: Joints, goals: Vec<Joints>, seed: u64) -> PlanStatus {
        let rrt = RrtConnect {
            range: 1.0,
            seed,
            ..RrtConnect::default()
        };
        let counter = CheckCounter::default();
        let mut stats = RrtStats::default();
        rrt.solve(
            world,
            &space(),
            &ProblemDefinition {
                start,
                goals,
                ..ProblemDefinition::default()
            },
            Termination::iterations(100_000),
            &counter,
            &mut stats,
        )
    }

    #[test]
    fn direct_connection_first() {
        let w = BoxWorld { boxes: vec![] };
        let s = solve(&w, [0.0; 6], vec![[1.0; 6]], 1);
        assert_eq!(s.path().unwrap().waypoints, vec![[0.0; 6], [1.0; 6]]);
    }

    #[test]
    fn detours_around_a_wall_and_every_edge_is_valid() {
        let w = wall_world();
        let start = [-1.0, 0.0, 0.0, 0.0, 0.0, 0.0];
        let goal = [1.0, 0.0, 0.0, 0.0, 0.0, 0.0];
        for seed in 0..20 {
            let s = solve(&w, start, vec![goal], seed);
            let p = s.path().unwrap_or_else(|| panic!("seed {seed}: {s:?}"));
            assert_eq!(p.waypoints[0], start);
            assert_eq!(*p.waypoints.last().unwrap(), goal);
            for e in p.waypoints.windows(2) {
                assert!(w.check_motion(&e[0], &e[1]));
            }
        }
    }

    /// After the switch to lazy short edges every returned edge is still certified, and the
    /// search is as deterministic as before.
    #[test]
    fn narrow_search_returns_certified_paths() {
        let w = wall_world();
        let start = [-1.0, 0.0, 0.0, 0.0, 0.0, 0.0];
        let goal = [1.0, 0.0, 0.0, 0.0, 0.0, 0.0];
        let narrow = |seed: u64| {
            let rrt = RrtConnect {
                range: 1.0,
                seed,
                narrow_after: 0,
                narrow_range: 0.3,
                narrow_resolution: 0.25,
                ..RrtConnect::default()
            };
            let mut stats = RrtStats::default();
            let s = rrt.solve(
                &w,
                &space(),
                &ProblemDefinition {
                    start,
                    goals: vec![goal],
                    ..ProblemDefinition::default()
                },
                Termination::iterations(100_000),
                &CheckCounter::default(),
                &mut stats,
            );
            (s, stats)
        };
        for seed in 0..20 {
            let (s, stats) = narrow(seed);
            let p = s.path().unwrap_or_else(|| panic!("seed {seed}: {s:?}"));
            assert!(stats.iterations > 0, "the wall blocks the direct segment");
            for e in p.waypoints.windows(2) {
                assert!(w.check_motion(&e[0], &e[1]), "seed {seed}: {e:?}");
                assert!(distance(&e[0], &e[1]) <= 0.3 + 1e-9, "seed {seed}: {e:?}");
            }
            assert_eq!(narrow(seed).0, s);
        }
    }

    #[test]
    fn same_seed_same_path_other_seed_other_path() {
        let w = wall_world();
        let start = [-1.0, 0.0, 0.0, 0.0, 0.0, 0.0];
        let goal = [1.0, 0.0, 0.0, 0.0, 0.0, 0.0];
        let a = solve(&w, start, vec![goal], 42);
        let b = solve(&w, start, vec![goal], 42);
        let c = solve(&w, start, vec![goal], 43);
        assert_eq!(a, b);
        assert_ne!(a, c);
    }

    #[test]
    fn any_goal_of_the_set() {
        let w = wall_world();
        let start = [-1.0, 0.0, 0.0, 0.0, 0.0, 0.0];
        // First goal is inside the wall, second behind it, third reachable directly.
        let goals = vec![
            [0.0; 6],
            [1.0, 0.0, 0.0, 0.0, 0.0, 0.0],
            [-1.0, 1.0, 0.0, 0.0, 0.0, 0.0],
        ];
        let s = solve(&w, start, goals, 0);
        assert_eq!(
            s.path().unwrap().waypoints,
            vec![start, [-1.0, 1.0, 0.0, 0.0, 0.0, 0.0]]
        );
    }

    #[test]
    fn statuses() {
        let w = wall_world();
        let ok = [-1.0, 0.0, 0.0, 0.0, 0.0, 0.0];
        match solve(&w, [0.0; 6], vec![ok], 0) {
            PlanStatus::InvalidStart { reason, .. } => assert_eq!(reason, "in collision: box 0"),
            other => panic!("{other:?}"),
        }
        match solve(&w, [9.0, 0.0, 0.0, 0.0, 0.0, 0.0], vec![ok], 0) {
            PlanStatus::InvalidStart { reason, .. } => {
                assert!(
                    reason.starts_with("outside the joint limits: joint 1 = 9.0000"),
                    "{reason}"
                )
            }
            other => panic!("{other:?}"),
        }
        match solve(&w, ok, vec![[0.0, 3.0, 0.0, 0.0, 0.0, 0.0]], 0) {
            PlanStatus::InvalidGoal { reason, .. } => assert_eq!(reason, "in collision: box 1"),
            other => panic!("{other:?}"),
        }
        // A goal enclosed in a box shell cannot be reached: iteration limit.
        let shell = BoxWorld {
            boxes: (0..6)
                .flat_map(|i| {
                    let mut lo = [2.0; 6];
                    let mut hi = [4.0; 6];
                    hi[i] = 2.1;
                    let a = (lo, hi);
                    lo[i] = 3.9;
                    hi[i] = 4.0;
                    [a, (lo, hi)]
                })
                .collect(),
        };
        let rrt = RrtConnect::default();
        let mut stats = RrtStats::default();
        let s = rrt.solve(
            &shell,
            &space(),
            &ProblemDefinition {
                start: [0.0; 6],
                goals: vec![[3.0; 6]],
                ..ProblemDefinition::default()
            },
            Termination::iterations(500),
            &CheckCounter::default(),
            &mut stats,
        );
        assert_eq!(s, PlanStatus::IterationLimit);
        assert_eq!(stats.iterations, 500);
        let s = rrt.solve(
            &shell,
            &space(),
            &ProblemDefinition {
                start: [0.0; 6],
                goals: vec![[3.0; 6]],
                ..ProblemDefinition::default()
            },
            Termination::seconds(0.01, u64::MAX),
            &CheckCounter::default(),
            &mut stats,
        );
        assert_eq!(s, PlanStatus::Timeout);
    }
}
