//! Moving to see: when remembered unknown space that the arm itself hides from the camera keeps
//! the goal out of reach, move the arm to where the camera can look at that space.
//!
//! The world model keeps unknown space occupied until a frame sees it empty. When an obstacle
//! passes between the camera and the arm and the arm stops, the space the obstacle's shadow
//! swept over can end up behind the arm at rest: no frame can see it while the arm stays, so
//! it stays occupied, and if the goal (or every path to it) crosses it the loop waits until it
//! gives up. Measured before this module: in `evade bench live` most episodes ended in such a
//! safe stop, the remembered cells all lying behind the arm's links as seen from the camera.
//!
//! The rule here keeps the world model's law (space is freed only by being seen empty) and
//! uses the arm: [`viewpoint`] searches configurations near the arm's own for one that is free
//! in the planning world and from which the camera's rays to the hidden cells miss the arm's
//! collision spheres; the executor goes there (planned, validated and watched like any
//! motion), lets the camera look, and plans to the goal again.
//!
//! What it is NOT: a next-best-view planner over the whole workspace. Candidates are local
//! (each joint within [`ViewSearch::reach`] of where the arm is), the camera is fixed, and
//! visibility is judged against the arm's spheres only (other occluders are what the
//! camera shows anyway).

use evade_geometry::{CollisionWorld, PosedSphere, RobotBody};
use evade_kinematics::{Joints, RobotModel};
use evade_vision::memory::TrackedObstacle;
use evade_vision::obstacle::ShapeKind;
use glam::DVec3;
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};

/// Settings of the viewpoint search.
#[derive(Clone, Copy, Debug)]
pub struct ViewSearch {
    /// Candidate configurations tried.
    pub candidates: usize,
    /// Each joint of a candidate lies within this of the arm's, rad (the wrists within half).
    pub reach: f64,
    /// A ray that passes this close to one of the arm's spheres counts as hidden by it, m
    /// (the arm's surface lies inside its spheres; its rendering, its housings' edges and the
    /// depth image's resolution blur that).
    pub ray_margin: f64,
    /// A viewpoint must show at least this fraction of the hidden cells.
    pub min_fraction: f64,
    /// Seed of the candidates.
    pub seed: u64,
}

impl Default for ViewSearch {
    fn default() -> ViewSearch {
        ViewSearch {
            candidates: 400,
            reach: 1.0,
            ray_margin: 0.03,
            min_fraction: 0.5,
            seed: 1,
        }
    }
}

/// A configuration to look from.
#[derive(Clone, Debug, PartialEq)]
pub struct Viewpoint {
    /// The configuration.
    pub q: Joints,
    /// Hidden cells the camera would see from it.
    pub revealed: usize,
    /// Hidden cells searched for.
    pub hidden: usize,
}

/// Whether the ray from `camera` to `point` passes within `margin` of one of `spheres` (or
/// `point` lies in one).
pub fn hidden_by(spheres: &[PosedSphere], camera: DVec3, point: DVec3, margin: f64) -> bool {
    let d = point - camera;
    let len = d.length();
    if len < 1e-9 {
        return false;
    }
    let u = d / len;
    spheres.iter().any(|s| {
        let t = (s.center - camera).dot(u).clamp(0.0, len);
        (camera + u * t - s.center).length() < s.radius + margin
    })
}

/// The remembered unknown cells (the world model's id-0 voxels) that the arm's `spheres` hide
/// from `camera`.
pub fn hidden_cells(
    tracked: &[TrackedObstacle],
    spheres: &[PosedSphere],
    camera: DVec3,
    margin: f64,
) -> Vec<DVec3> {
    tracked
        .iter()
        .filter(|t| t.id == 0 && t.obstacle.shape == ShapeKind::Voxels)
        .filter_map(|t| t.obstacle.centers.as_ref())
        .flatten()
        .map(|c| DVec3::from_array(*c))
        .filter(|&c| hidden_by(spheres, camera, c, margin))
        .collect()
}

/// A free configuration near `q` from which the camera at `camera` sees at least
/// [`ViewSearch::min_fraction`] of `cells` past the arm; the one that shows most, the nearer of
/// equals. `None` when there are no cells or no candidate shows enough.
pub fn viewpoint(
    body: &RobotBody,
    model: &RobotModel,
    world: &CollisionWorld,
    q: &Joints,
    cells: &[DVec3],
    camera: DVec3,
    search: &ViewSearch,
) -> Option<Viewpoint> {
    if cells.is_empty() {
        return None;
    }
    let need = ((cells.len() as f64 * search.min_fraction).ceil() as usize).max(1);
    let mut rng = StdRng::seed_from_u64(search.seed);
    let mut spheres = Vec::new();
    let mut best: Option<(usize, f64, Joints)> = None;
    // Single-joint moves of the three large joints first (the arm swung or lifted aside),
    // then random configurations around the arm's.
    let mut singles = Vec::new();
    for j in 0..3 {
        for k in 1..=8 {
            let delta = search.reach * f64::from(k) / 8.0;
            for sign in [-1.0, 1.0] {
                let mut c = *q;
                c[j] += sign * delta;
                singles.push(c);
            }
        }
    }
    let random = (0..search.candidates).map(|_| {
        let mut c = *q;
        for (j, v) in c.iter_mut().enumerate() {
            let reach = if j < 3 {
                search.reach
            } else {
                0.5 * search.reach
            };
            *v += rng.random_range(-reach..=reach);
        }
        c
    });
    let candidates: Vec<Joints> = singles.into_iter().chain(random).collect();
    for mut c in candidates {
        for (v, [lo, hi]) in c.iter_mut().zip(model.position_limits) {
            *v = v.clamp(lo, hi);
        }
        if !world.is_free(&c) {
            continue;
        }
        body.spheres_at_into(&c, &mut spheres);
        let revealed = cells
            .iter()
            .filter(|&&p| !hidden_by(&spheres, camera, p, search.ray_margin))
            .count();
        let distance = evade_kinematics::joint_distance(q, &c);
        let better = match &best {
            None => true,
            Some((r, d, _)) => revealed > *r || (revealed == *r && distance < *d),
        };
        if revealed >= need && better {
            best = Some((revealed, distance, c));
        }
    }
    best.map(|(revealed, _, q)| Viewpoint {
        q,
        revealed,
        hidden: cells.len(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use evade_geometry::Scene;
    use evade_vision::obstacle::{Obstacle, ObstacleLabel};

    fn sphere(center: DVec3, radius: f64) -> PosedSphere {
        PosedSphere {
            link: 0,
            center,
            radius,
        }
    }

    #[test]
    fn a_ray_through_a_sphere_is_hidden_and_one_beside_it_is_not() {
        let s = [sphere(DVec3::new(0.0, 1.0, 0.0), 0.1)];
        let cam = DVec3::ZERO;
        assert!(hidden_by(&s, cam, DVec3::new(0.0, 2.0, 0.0), 0.0));
        assert!(!hidden_by(&s, cam, DVec3::new(0.5, 2.0, 0.0), 0.0));
        // In front of the sphere: not hidden by it.
        assert!(!hidden_by(&s, cam, DVec3::new(0.0, 0.5, 0.0), 0.0));
        // The margin widens the sphere.
        assert!(hidden_by(&s, cam, DVec3::new(0.24, 2.0, 0.0), 0.03));
        assert!(!hidden_by(&s, cam, DVec3::new(0.24, 2.0, 0.0), 0.0));
    }

    fn cell() -> (RobotBody, RobotModel, Scene) {
        let scene = evade_camera::scenario::validation_1();
        let body = RobotBody::from_spec(&scene.robot).unwrap();
        let model = scene.robot.model.clone();
        (body, model, scene)
    }

    #[test]
    fn only_remembered_cells_behind_the_arm_count_as_hidden() {
        let (body, _, _) = cell();
        let q = [0.0, -1.2, 1.0, -1.4, -1.57, 0.0];
        let spheres = body.spheres_at(&q);
        // The camera looks at the arm's largest sphere from 1.5 m; one cell right behind it,
        // one far off to the side.
        let big = spheres
            .iter()
            .max_by(|a, b| a.radius.total_cmp(&b.radius))
            .unwrap();
        let camera = big.center + DVec3::new(0.0, 1.5, 0.0);
        let behind = big.center - DVec3::new(0.0, 0.2, 0.0);
        let aside = big.center + DVec3::new(1.0, -0.2, 0.0);
        let remembered = TrackedObstacle {
            obstacle: Obstacle::voxels(ObstacleLabel::Unknown, 0.02, vec![behind, aside], 0, 0.0),
            id: 0,
            speed: 0.0,
            first_seen: 0.0,
        };
        let mut tracked_cluster = remembered.clone();
        tracked_cluster.id = 7;
        let hidden = hidden_cells(&[remembered, tracked_cluster], &spheres, camera, 0.0);
        assert_eq!(hidden, vec![behind], "only id 0's cell behind the arm");
    }

    #[test]
    fn the_viewpoint_is_free_within_reach_and_shows_the_hidden_cells() {
        let (body, model, scene) = cell();
        let world = CollisionWorld::new(&scene).unwrap();
        let q = scene.start.expect("validation 1 has a start");
        assert!(world.is_free(&q));
        let spheres = body.spheres_at(&q);
        // The upper arm's middle: a sphere that moves with the shoulder joint.
        let big = spheres
            .iter()
            .filter(|s| body.link_name(s.link).contains("upper_arm"))
            .max_by(|a, b| a.radius.total_cmp(&b.radius))
            .unwrap();
        // A camera above it, cells below it (above the table).
        let camera = big.center + DVec3::new(0.0, 0.0, 1.5);
        let cells: Vec<DVec3> = (0..4)
            .map(|k| big.center - DVec3::new(0.0, 0.0, 0.12 + 0.02 * k as f64))
            .collect();
        assert!(cells.iter().all(|&c| hidden_by(&spheres, camera, c, 0.03)));
        let search = ViewSearch::default();
        let v = viewpoint(&body, &model, &world, &q, &cells, camera, &search)
            .expect("a viewpoint near the arm");
        assert!(world.is_free(&v.q));
        assert!(v.revealed * 2 >= cells.len() && v.hidden == cells.len());
        assert!(
            v.q.iter()
                .zip(&q)
                .enumerate()
                .all(|(j, (a, b))| (a - b).abs() <= if j < 3 { 1.0 } else { 0.5 } + 1e-12)
        );
        let after = body.spheres_at(&v.q);
        let seen = cells
            .iter()
            .filter(|&&c| !hidden_by(&after, camera, c, search.ray_margin))
            .count();
        assert_eq!(seen, v.revealed);
        // The same seed gives the same viewpoint; no cells, no viewpoint.
        assert_eq!(
            viewpoint(&body, &model, &world, &q, &cells, camera, &search),
            Some(v)
        );
        assert_eq!(
            viewpoint(&body, &model, &world, &q, &[], camera, &search),
            None
        );
    }
}
