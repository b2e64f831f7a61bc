//! The tight-cell UR3 problem set ([`ur3_tight`], `evade bench plan --set ur3-tight`):
//! obstacles 1–3 cm from the arm's documented housings along a path that a reference check
//! *with the housings themselves* (not evade's sphere model) finds free.
//!
//! Each problem, from its own seed (`seed` and its index):
//!
//! 1. The seed cell's table and wall (its two cylinders left out; it has no pedestal), the
//!    seed robot (UR3 with the seed's cylindrical gripper, 4 × 15.5 cm).
//! 2. Start and goal: IK solutions of random gripper-down poses 5–30 cm above the table (as
//!    the tabletop set), free for the housings ([`HousingModel`]: clear of table and wall;
//!    self-collision is judged by the tight sphere model's self pairs, within 5 mm of the
//!    housings, not by the housings themselves).
//! 3. A reference path checked densely (joint steps ≤ [`STEP_RAD`]) with the housings: the
//!    straight segment, or for every second problem (and whenever the straight segment is not
//!    free) a path through one random via configuration, whose straight start–goal segment a
//!    *blocker* obstacle then closes (it intersects the housings there, and keeps ≥ 1 cm from
//!    the via path).
//! 4. Two to four *near* obstacles (boxes, cylinders, 3–10 cm): each is put 1–3 cm outward from
//!    a random point of a housing's surface at a random configuration of the path, and kept
//!    only if its clearance to the housings over the whole reference path is 1–3 cm.
//!
//! Clearances are measured on the housings' surfaces sampled every [`SAMPLE_SPACING`] m with
//! exact point–obstacle distances: a sampled distance `d` means a true distance in
//! `[d − SAMPLE_SPACING, d]`, and the generator keeps `d − SAMPLE_SPACING ≥ 1 cm` and
//! `d ≤ 3 cm` (and `d > SAMPLE_SPACING` for the table and wall).
//! The reference is the generator's own check, not a search: what is kept is solvable for the
//! housings by construction (up to the dense steps).

use std::f64::consts::PI;

use evade_geometry::housing::Link;
use evade_geometry::{
    CollisionWorld, Housing, Object, RobotBody, RobotSpec, Scene, Shape, ur_housings,
};
use evade_kinematics::{Arm, Joints, Pose};
use glam::{DMat3, DVec3};
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};

use crate::PlanError;
use crate::problems::{Problem, free_ik, random_pose_above};

/// Spacing of the housing surface samples, metres (also the bound on the sampling error).
pub const SAMPLE_SPACING: f64 = 0.003;
/// Spacing of the coarse samples that bound the distance before the fine ones are read.
const COARSE_SPACING: f64 = 0.012;
/// Largest joint step of the dense reference check, radians.
pub const STEP_RAD: f64 = 0.004;
/// Clearance band of the near obstacles to the housings along the reference path, metres.
pub const NEAR_BAND: [f64; 2] = [0.01, 0.03];

/// A surface sample of a housing: point and outward normal, in the housing's shape frame.
#[derive(Clone, Copy, Debug)]
struct Sample {
    point: DVec3,
    normal: DVec3,
}

/// Surface samples of a cylinder (axis z, centred) at most `spacing` apart.
fn cylinder_samples(radius: f64, height: f64, spacing: f64) -> Vec<Sample> {
    let mut out = Vec::new();
    let rings = (height / spacing).ceil().max(1.0) as usize;
    let around = ((2.0 * PI * radius / spacing).ceil() as usize).max(6);
    for i in 0..=rings {
        let z = -height * 0.5 + height * i as f64 / rings as f64;
        for k in 0..around {
            let (s, c) = (2.0 * PI * k as f64 / around as f64).sin_cos();
            out.push(Sample {
                point: DVec3::new(radius * c, radius * s, z),
                normal: DVec3::new(c, s, 0.0),
            });
        }
    }
    let radial = (radius / spacing).ceil().max(1.0) as usize;
    for sign in [-1.0, 1.0] {
        out.push(Sample {
            point: DVec3::new(0.0, 0.0, sign * height * 0.5),
            normal: DVec3::Z * sign,
        });
        for j in 1..radial {
            let rho = radius * j as f64 / radial as f64;
            let n = ((2.0 * PI * rho / spacing).ceil() as usize).max(6);
            for k in 0..n {
                let (s, c) = (2.0 * PI * k as f64 / n as f64).sin_cos();
                out.push(Sample {
                    point: DVec3::new(rho * c, rho * s, sign * height * 0.5),
                    normal: DVec3::Z * sign,
                });
            }
        }
    }
    out
}

/// A housing with its surface samples and bounding radius (about its shape origin).
#[derive(Clone, Debug)]
struct SampledHousing {
    housing: Housing,
    samples: Vec<Sample>,
    /// Samples at most [`COARSE_SPACING`] apart: a lower bound before the fine ones.
    coarse: Vec<Sample>,
    bound: f64,
    /// Index of the housing's link in the body's sphere model.
    link: usize,
}

/// The arm's documented housings ([`ur_housings`]) as a collision model: the reference the
/// tight set is built against. Distances are measured from surface samples (see the module
/// documentation).
#[derive(Clone, Debug)]
pub struct HousingModel {
    arm: Arm,
    spacing: f64,
    base: Pose,
    housings: Vec<SampledHousing>,
    /// The body's sphere model without objects: its self-collision pairs.
    self_world: CollisionWorld,
}

impl HousingModel {
    /// The housings of a UR robot spec (with its tool), sampled every `spacing` metres.
    pub fn new(robot: &RobotSpec, spacing: f64) -> Result<HousingModel, PlanError> {
        if robot.urdf.is_some() {
            return Err(PlanError::InvalidParameter(
                "the housing model needs a built-in UR robot, not a URDF".into(),
            ));
        }
        let body = RobotBody::ur_with(
            &robot.model,
            robot.tool.as_ref(),
            evade_geometry::CollisionModel::Tight,
        );
        let housings: Vec<SampledHousing> = ur_housings(&robot.model, robot.tool.as_ref())
            .into_iter()
            .map(|h| {
                let (samples, coarse, bound) = match h.shape {
                    Shape::Cylinder { radius, height } => (
                        cylinder_samples(radius, height, spacing),
                        cylinder_samples(radius, height, COARSE_SPACING.max(spacing)),
                        radius.hypot(height * 0.5),
                    ),
                    _ => (Vec::new(), Vec::new(), 0.0),
                };
                let link = body.link_index(h.link.name()).unwrap_or(usize::MAX);
                SampledHousing {
                    housing: h,
                    samples,
                    coarse,
                    bound,
                    link,
                }
            })
            .collect();
        let self_world = CollisionWorld::from_body(body, &[], &[])?;
        Ok(HousingModel {
            arm: Arm::without_tool(robot.model.clone()),
            spacing,
            base: robot.base_pose,
            housings,
            self_world,
        })
    }

    /// `base_from_shape` of every housing at `q`.
    /// A random surface sample of a random housing not on link `skip_link`, posed by `poses`
    /// (this model's [`Self::poses`]): its point and outward normal in the base frame. `None`
    /// when the drawn housing is on that link or has no samples.
    fn random_surface_point(
        &self,
        poses: &[Pose],
        skip_link: usize,
        rng: &mut StdRng,
    ) -> Option<(DVec3, DVec3)> {
        let h = rng.random_range(0..self.housings.len());
        let hs = &self.housings[h];
        if hs.link == skip_link || hs.samples.is_empty() {
            return None;
        }
        let s = hs.samples[rng.random_range(0..hs.samples.len())];
        Some((
            poses[h].transform_point(s.point),
            poses[h].rotation * s.normal,
        ))
    }

    fn poses(&self, q: &Joints) -> Vec<Pose> {
        let frames = self.arm.link_frames(q);
        self.housings
            .iter()
            .map(|h| self.base * h.housing.pose(&frames))
            .collect()
    }

    /// The smallest sampled distance from the housings at `poses` to `object`, skipping
    /// housings of the links in `skip`: exact below `cap` (at least `cap` otherwise); the
    /// search stops at the first distance below `stop`.
    fn distance_to(
        &self,
        poses: &[Pose],
        object: &Object,
        skip: &[usize],
        stop: f64,
        cap: f64,
    ) -> f64 {
        let inverse = object.pose.inverse();
        let mut best = cap;
        for (h, pose) in self.housings.iter().zip(poses) {
            if skip.contains(&h.link) {
                continue;
            }
            let centre = inverse.transform_point(pose.translation);
            if object.shape.signed_distance(centre) - h.bound >= best {
                continue;
            }
            let coarse = h
                .coarse
                .iter()
                .map(|s| {
                    object
                        .shape
                        .signed_distance(inverse.transform_point(pose.transform_point(s.point)))
                })
                .fold(f64::INFINITY, f64::min);
            if coarse - COARSE_SPACING.max(self.spacing) >= best {
                continue;
            }
            for s in &h.samples {
                let p = inverse.transform_point(pose.transform_point(s.point));
                let d = object.shape.signed_distance(p);
                if d < best {
                    best = d;
                    if best < stop {
                        return best;
                    }
                }
            }
        }
        best
    }

    /// Whether the arm collides with itself at `q`: the self-collision pairs of the tight
    /// sphere model (within 5 mm of the housings; the housings' own pairwise distances are not
    /// sampled).
    fn self_collides(&self, q: &Joints) -> bool {
        !self.self_world.is_free(q)
    }
}

/// Dense configurations of a path (joint steps ≤ [`STEP_RAD`]), waypoints included.
fn densify(path: &[Joints]) -> Vec<Joints> {
    let mut out = vec![path[0]];
    for w in path.windows(2) {
        let (a, b) = (w[0], w[1]);
        let span = (0..6).map(|j| (b[j] - a[j]).abs()).fold(0.0, f64::max);
        let n = (span / STEP_RAD).ceil().max(1.0) as usize;
        for k in 1..=n {
            let t = k as f64 / n as f64;
            out.push(std::array::from_fn(|j| a[j] + (b[j] - a[j]) * t));
        }
    }
    out
}

/// One generated problem with what the generator measured.
#[derive(Clone, Debug)]
pub struct TightProblem {
    /// The problem (scene with table, wall and the placed obstacles).
    pub problem: Problem,
    /// The reference path (2 or 3 waypoints) the housings follow free.
    pub reference: Vec<Joints>,
    /// Each near obstacle's sampled clearance to the housings along the reference path,
    /// metres (true clearance within [`SAMPLE_SPACING`] below).
    pub near_clearances: Vec<f64>,
    /// Whether the straight start–goal segment is closed for the housings (by the cell, or
    /// by a blocker put there), so that the reference path goes through a via point.
    pub blocked: bool,
}

/// A random box or cylinder, `d` outward from `point` along `normal` (base frame).
fn place_obstacle(rng: &mut StdRng, name: String, point: DVec3, normal: DVec3, d: f64) -> Object {
    let axis = normal.normalize_or(DVec3::Z);
    // A frame with z along the normal.
    let helper = if axis.z.abs() < 0.9 {
        DVec3::Z
    } else {
        DVec3::X
    };
    let x = helper.cross(axis).normalize();
    let y = axis.cross(x);
    let spin = DMat3::from_axis_angle(axis, rng.random_range(-PI..PI));
    let frame = spin * DMat3::from_cols(x, y, axis);
    if rng.random_bool(0.5) {
        let size = DVec3::new(
            rng.random_range(0.03..0.10),
            rng.random_range(0.03..0.10),
            rng.random_range(0.03..0.10),
        );
        Object {
            name,
            shape: Shape::Box { size },
            pose: Pose::new(frame, point + axis * (d + size.z * 0.5)),
            label: Some("unknown".into()),
            color: None,
        }
    } else {
        // Cylinder axis across the normal: its side faces the housing.
        let radius = rng.random_range(0.015..0.05);
        let height = rng.random_range(0.03..0.10);
        let u = frame.x_axis;
        Object {
            name,
            shape: Shape::Cylinder { radius, height },
            pose: Pose::new(
                DMat3::from_cols(axis, u.cross(axis), u),
                point + axis * (d + radius),
            ),
            label: Some("unknown".into()),
            color: None,
        }
    }
}

/// The seed cell reduced to its table and wall, with the seed robot.
fn tight_cell() -> Scene {
    let mut cell = Scene::seed_cell();
    cell.objects
        .retain(|o| o.name == "table" || o.name == "wall");
    cell.start = None;
    cell.goal = None;
    // Obstacles 1–3 cm from the housings: the set is for the tight cover.
    cell.robot.collision = evade_geometry::CollisionModel::Tight;
    cell
}

/// The generator's state for one scene: the housings and the objects so far.
struct Cell<'a> {
    model: &'a HousingModel,
    objects: Vec<Object>,
    /// Links allowed to touch each object (the base on the table).
    skip: Vec<Vec<usize>>,
}

impl Cell<'_> {
    /// Whether `q` is free for the housings (clear of every object by more than the sampling
    /// spacing, no self-collision).
    fn free(&self, q: &Joints) -> bool {
        if self.model.self_collides(q) {
            return false;
        }
        let poses = self.model.poses(q);
        self.objects.iter().zip(&self.skip).all(|(o, skip)| {
            self.model
                .distance_to(&poses, o, skip, SAMPLE_SPACING, 2.0 * SAMPLE_SPACING)
                > SAMPLE_SPACING
        })
    }

    /// Whether every dense configuration of `path` is free.
    fn path_free(&self, path: &[Joints]) -> bool {
        densify(path).iter().all(|q| self.free(q))
    }
}

/// The smallest sampled clearance of `object` to the housings along `dense` (exact below
/// `cap`; the search stops below `stop`).
fn path_clearance(
    model: &HousingModel,
    dense: &[Joints],
    object: &Object,
    stop: f64,
    cap: f64,
) -> f64 {
    // Every 8th configuration first: most rejected obstacles are found there.
    let mut best = cap;
    for pass in [8, 1] {
        for (i, q) in dense.iter().enumerate() {
            if pass == 1 && i % 8 == 0 {
                continue;
            }
            if i % pass != 0 {
                continue;
            }
            best = best.min(model.distance_to(&model.poses(q), object, &[], stop, best));
            if best < stop {
                return best;
            }
        }
    }
    best
}

/// One draw's reference path, objects, near clearances and whether the straight segment is
/// closed.
type Draw = (Vec<Joints>, Vec<Object>, Vec<f64>, bool);

/// One draw of a tight problem, or `None` when it does not give one.
fn attempt(
    model: &HousingModel,
    cell: &Scene,
    base_link: usize,
    rng: &mut StdRng,
    via: bool,
) -> Option<Draw> {
    let arm = Arm::new(cell.robot.model.clone(), cell.robot.tcp);
    let mut state = Cell {
        model,
        objects: cell.objects.clone(),
        skip: cell
            .objects
            .iter()
            .map(|o| {
                if o.name == "table" {
                    vec![base_link]
                } else {
                    vec![]
                }
            })
            .collect(),
    };
    // The seed table's top is at z = -0.01.
    let (a, b) = (random_pose_above(rng, -0.01), random_pose_above(rng, -0.01));
    if (a.translation - b.translation).length() < 0.15 {
        return None;
    }
    let start = free_ik(&arm, |q| state.free(q), &a, rng)?;
    let goal = free_ik(&arm, |q| state.free(q), &b, rng)?;
    let straight = vec![start, goal];
    let mut path = straight.clone();
    let straight_free = state.path_free(&straight);
    if via || !straight_free {
        let mut found = None;
        for _ in 0..20 {
            let w: Joints =
                std::array::from_fn(|j| 0.5 * (start[j] + goal[j]) + rng.random_range(-0.8..0.8));
            let candidate = vec![start, w, goal];
            if state.free(&w) && state.path_free(&candidate) {
                found = Some(candidate);
                break;
            }
        }
        path = found?;
    }
    let dense = densify(&path);
    // With a via point the straight segment is closed: by the cell, or by a blocker.
    let blocked = path.len() == 3;
    if path.len() == 3 && straight_free {
        // A blocker on the straight segment: at a housing point of its middle configuration.
        let mid = densify(&straight);
        let q = mid[mid.len() / 2];
        let poses = model.poses(&q);
        let mut placed = false;
        for _ in 0..30 {
            let Some((point, normal)) = model.random_surface_point(&poses, base_link, rng) else {
                continue;
            };
            // Overlapping the housing by 1 cm.
            let o = place_obstacle(rng, "blocker".into(), point, normal, -0.01);
            let stop = NEAR_BAND[0] + SAMPLE_SPACING;
            if path_clearance(model, &dense, &o, stop, stop) >= stop {
                state.objects.push(o);
                state.skip.push(vec![]);
                placed = true;
                break;
            }
        }
        if !placed {
            return None;
        }
    }
    let wanted = rng.random_range(2..=4);
    let mut clearances = Vec::new();
    let mut tries = 0;
    while clearances.len() < wanted && tries < 60 {
        tries += 1;
        let q = dense
            [rng.random_range(dense.len() / 10..(dense.len() * 9 / 10).max(dense.len() / 10 + 1))];
        let poses = model.poses(&q);
        let Some((point, normal)) = model.random_surface_point(&poses, base_link, rng) else {
            continue;
        };
        let d = rng.random_range(NEAR_BAND[0] + SAMPLE_SPACING..NEAR_BAND[1]);
        let o = place_obstacle(rng, format!("near_{}", clearances.len()), point, normal, d);
        let lower = NEAR_BAND[0] + SAMPLE_SPACING;
        let c = path_clearance(model, &dense, &o, lower, NEAR_BAND[1] + 1e-9);
        if c - SAMPLE_SPACING >= NEAR_BAND[0] && c <= NEAR_BAND[1] {
            state.objects.push(o);
            state.skip.push(vec![]);
            clearances.push(c);
        }
    }
    if clearances.len() < wanted {
        return None;
    }
    Some((path, state.objects, clearances, blocked))
}

/// `count` tight-cell UR3 problems from `seed` (see the module documentation), with what
/// the generator measured. Deterministic: problem `i` depends on `seed` and `i` only.
pub fn ur3_tight_detailed(count: usize, seed: u64) -> Result<Vec<TightProblem>, PlanError> {
    let cell = tight_cell();
    let model = HousingModel::new(&cell.robot, SAMPLE_SPACING)?;
    let base_link = model
        .housings
        .iter()
        .find(|h| h.housing.link == Link::Base)
        .map_or(usize::MAX, |h| h.link);
    let mut out = Vec::with_capacity(count);
    for index in 0..count {
        let mut rng = StdRng::seed_from_u64(
            seed ^ (0x7167_0000_0000 + index as u64).wrapping_mul(0x9e37_79b9_7f4a_7c15),
        );
        let via = index % 2 == 1;
        let mut made = None;
        for _ in 0..200 {
            if let Some(m) = attempt(&model, &cell, base_link, &mut rng, via) {
                made = Some(m);
                break;
            }
        }
        let Some((path, objects, near_clearances, blocked)) = made else {
            return Err(PlanError::InvalidParameter(format!(
                "tight set: no problem {index} in 200 draws (seed {seed})"
            )));
        };
        let (start, goal) = (path[0], path[path.len() - 1]);
        out.push(TightProblem {
            problem: Problem {
                name: format!("ur3-tight-{index:03}"),
                set: "ur3-tight".to_string(),
                scene: Scene {
                    objects,
                    start: Some(start),
                    goal: Some(goal),
                    ..cell.clone()
                },
                start,
                goal,
                other_goals: Vec::new(),
            },
            reference: path,
            near_clearances,
            blocked,
        });
    }
    Ok(out)
}

/// `count` tight-cell UR3 problems from `seed` ([`ur3_tight_detailed`] without the
/// generator's measurements).
pub fn ur3_tight(count: usize, seed: u64) -> Result<Vec<Problem>, PlanError> {
    Ok(ur3_tight_detailed(count, seed)?
        .into_iter()
        .map(|t| t.problem)
        .collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cylinder_samples_lie_on_the_surface_and_are_dense() {
        let (r, h) = (0.03, 0.1);
        let samples = cylinder_samples(r, h, 0.003);
        for s in &samples {
            let d = evade_geometry::Shape::Cylinder {
                radius: r,
                height: h,
            }
            .signed_distance(s.point);
            assert!(d.abs() < 1e-12, "{:?}", s.point);
            assert!((s.normal.length() - 1.0).abs() < 1e-12);
        }
        // Every surface point has a sample within the spacing.
        let mut rng = StdRng::seed_from_u64(3);
        for _ in 0..500 {
            let a = rng.random_range(0.0..2.0 * PI);
            let p = if rng.random_bool(0.5) {
                DVec3::new(
                    r * a.cos(),
                    r * a.sin(),
                    rng.random_range(-h / 2.0..h / 2.0),
                )
            } else {
                let rho = r * rng.random_range(0.0f64..1.0).sqrt();
                DVec3::new(rho * a.cos(), rho * a.sin(), h / 2.0)
            };
            let nearest = samples
                .iter()
                .map(|s| (s.point - p).length())
                .fold(f64::INFINITY, f64::min);
            assert!(nearest <= 0.003, "{p}: {nearest}");
        }
    }

    #[test]
    fn generation_is_deterministic_and_keeps_its_bands() {
        let a = ur3_tight_detailed(2, 7).unwrap();
        let b = ur3_tight_detailed(2, 7).unwrap();
        for (x, y) in a.iter().zip(&b) {
            assert_eq!(x.reference, y.reference);
            assert_eq!(x.problem.scene.objects, y.problem.scene.objects);
            assert!(x.near_clearances.len() >= 2);
            for c in &x.near_clearances {
                assert!(
                    *c - SAMPLE_SPACING >= NEAR_BAND[0] && *c <= NEAR_BAND[1],
                    "{c}"
                );
            }
        }
        // The second problem goes through a via point and its straight segment is blocked
        // for the housings.
        assert_eq!(a[1].reference.len(), 3);
        assert!(a[1].blocked);
        let cell = Cell {
            model: &HousingModel::new(&a[1].problem.scene.robot, SAMPLE_SPACING).unwrap(),
            objects: a[1].problem.scene.objects.clone(),
            skip: a[1].problem.scene.objects.iter().map(|_| vec![0]).collect(),
        };
        assert!(!cell.path_free(&[a[1].problem.start, a[1].problem.goal]));
        assert!(cell.path_free(&a[1].reference));
    }
}
