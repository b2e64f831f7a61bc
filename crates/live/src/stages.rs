//! The stages of one pass, in order: frame → obstacles → planning scene → plan → trajectory →
//! validated motion → execution with monitoring. The live loop ([`crate::live`]) runs them per
//! frame and per replan; `evade perceive`, `evade seg` and the demo's scene building call them
//! one at a time.

use std::time::{Duration, Instant};

use evade_camera::Frame;
use evade_camera::labels::{BACKGROUND, TABLE, WALL};
use evade_geometry::{CollisionWorld, Object, RobotBody, Scene};
use evade_kinematics::{Arm, Joints};
use evade_planner::{Goal, JointSpace, Plan, PlannerConfig, TimeParameterization, Trajectory};
use evade_seg::Segmenter;
use evade_seg::size::{Focal, SizeCheck, SizeDecision, SizedClass};
use evade_ur::execute::{ExecuteOptions, ExecutionReport, Method, RobotLink, ValidatedTrajectory};
use evade_vision::{ObstacleSet, PerceptionConfig, StageTimings};
use serde::{Deserialize, Serialize};

use crate::LiveError;

type Result<T> = std::result::Result<T, LiveError>;

/// Labels of the static cell: what the planning scene keeps from the cell description.
pub const STATIC_LABELS: [&str; 2] = ["table", "wall"];

/// How the frame's pixels are classified before the geometric stages.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Recogniser {
    /// The shipped DeepLab v3+ / ResNet-18 segmenter, then geometry.
    Cnn,
    /// The seed's colour search, then geometry (no CNN).
    Colour,
}

/// What one perception pass found, with its costs.
pub struct Perceived {
    /// The obstacles in the robot base frame.
    pub obstacles: ObstacleSet,
    /// Per-pixel classes the geometric stages used (for the overlay).
    pub pixel_classes: Vec<u8>,
    /// Stage timings of the geometric path, seconds.
    pub timings: StageTimings,
    /// CNN inference time, seconds (0 without the CNN).
    pub segmentation_s: f64,
    /// Whole perception, seconds.
    pub total_s: f64,
}

impl Perceived {
    /// Number of obstacles of a known class (obj1/obj2).
    pub fn known(&self) -> usize {
        self.obstacles
            .obstacles
            .iter()
            .filter(|o| o.label != evade_vision::ObstacleLabel::Unknown)
            .count()
    }

    /// Number of unknown obstacles.
    pub fn unknown(&self) -> usize {
        self.obstacles.obstacles.len() - self.known()
    }
}

/// The static part of a cell: its table and wall (and anything else labelled as structure).
pub fn static_objects(cell: &Scene) -> Vec<Object> {
    cell.objects
        .iter()
        .filter(|o| {
            o.label
                .as_deref()
                .is_some_and(|l| STATIC_LABELS.contains(&l))
        })
        .cloned()
        .collect()
}

/// The segmenter's size check for the known objects of a perception configuration: every
/// known object with a known radius and height, standing on the table, in front of the wall
/// and the background.
pub fn size_check(config: &PerceptionConfig) -> SizeCheck {
    let classes = config
        .known
        .iter()
        .filter_map(|k| {
            Some(SizedClass {
                class: k.class_id,
                width: 2.0 * k.radius?,
                height: k.height?,
            })
        })
        .collect();
    SizeCheck::new(classes, Some(TABLE), vec![BACKGROUND, WALL])
}

/// The class of every pixel of a frame: the network (with its refiner), then, with depth
/// registered to the colour image, the size check (`check`, with the camera's focal lengths);
/// with what the check re-labelled.
pub fn segment(
    seg: &Segmenter,
    check: Option<(&SizeCheck, Focal)>,
    (width, height): (usize, usize),
    rgb: &[u8],
    depth: Option<&[f32]>,
) -> Result<(Vec<u8>, Vec<SizeDecision>)> {
    // A depth network without depth is refused by `predict_rgbd`.
    let mut labels = seg
        .predict_rgbd(width, height, rgb, depth.filter(|_| seg.needs_depth()))
        .map_err(|e| LiveError::Perception(format!("segmentation: {e}")))?;
    let decisions = match (check, depth) {
        (Some((check, focal)), Some(depth)) => check
            .apply(width, height, depth, focal, &mut labels)
            .map_err(|e| LiveError::Perception(format!("segmentation size check: {e}")))?,
        _ => Vec::new(),
    };
    Ok((labels, decisions))
}

/// Perceives a frame taken with the robot at `joints` (for the self-filter): the segmenter's
/// labels (with the size check) or, without a segmenter, the label-free recogniser, then the
/// geometric stages.
pub fn perceive(
    frame: &Frame,
    joints: &Joints,
    body: &RobotBody,
    static_cell: &[Object],
    segmenter: Option<&Segmenter>,
    base_config: &PerceptionConfig,
) -> Result<Perceived> {
    perceive_with(
        frame,
        joints,
        body,
        static_cell,
        segmenter,
        true,
        base_config,
    )
}

/// [`segment`] of a whole frame: depth on the colour grid is the network's input (a depth
/// network) and the size check's, with the frame's focal length. A depth network refuses a
/// frame whose depth is on a separate sensor's grid.
pub fn segment_frame(
    seg: &Segmenter,
    frame: &Frame,
    check: Option<&SizeCheck>,
) -> Result<(Vec<u8>, Vec<SizeDecision>)> {
    let depth = match frame.camera.depth_sensor {
        None => Some(frame.depth.to_metres()),
        Some(_) if seg.needs_depth() => {
            return Err(LiveError::Perception(
                "the segmentation network reads depth registered to the colour image; this \
                 frame's depth is on a separate sensor's grid"
                    .into(),
            ));
        }
        Some(_) => None,
    };
    let focal = Focal {
        fx: frame.camera.fx,
        fy: frame.camera.fy,
    };
    segment(
        seg,
        check.map(|c| (c, focal)),
        (frame.camera.width as usize, frame.camera.height as usize),
        &frame.color.data,
        depth.as_deref(),
    )
}

/// As [`perceive`], with the segmenter's size check on or off (`size_check`).
pub fn perceive_with(
    frame: &Frame,
    joints: &Joints,
    body: &RobotBody,
    static_cell: &[Object],
    segmenter: Option<&Segmenter>,
    size_check: bool,
    base_config: &PerceptionConfig,
) -> Result<Perceived> {
    let t0 = Instant::now();
    let (labels, segmentation_s) = match segmenter {
        Some(seg) => {
            let t = Instant::now();
            let check = size_check.then(|| self::size_check(base_config));
            let (labels, _) = segment_frame(seg, frame, check.as_ref())?;
            (Some(labels), t.elapsed().as_secs_f64())
        }
        None => (None, 0.0),
    };
    let mut perceived = perceive_labelled(frame, joints, body, static_cell, labels, base_config)?;
    perceived.segmentation_s = segmentation_s;
    perceived.total_s = t0.elapsed().as_secs_f64();
    Ok(perceived)
}

/// The geometric stages of [`perceive`] on a frame whose pixels `labels` classifies (one
/// class id per colour pixel); `None` runs the label-free recogniser, never the labels a
/// simulated frame may carry.
pub fn perceive_labelled(
    frame: &Frame,
    joints: &Joints,
    body: &RobotBody,
    static_cell: &[Object],
    labels: Option<Vec<u8>>,
    base_config: &PerceptionConfig,
) -> Result<Perceived> {
    let t0 = Instant::now();
    let mut config = base_config.clone();
    config.static_boxes = evade_vision::static_boxes(static_cell);
    let prepared = match labels {
        Some(l) => evade_vision::PreparedFrame::new(frame, Some(l)),
        None => {
            let mut unlabelled = frame.clone();
            unlabelled.labels = None;
            evade_vision::PreparedFrame::new(&unlabelled, None)
        }
    }
    .map_err(|e| LiveError::Perception(format!("preparing the frame: {e}")))?;
    let spheres = evade_vision::robot_spheres(body, joints);
    let perception = evade_vision::perceive(&prepared.view(), &spheres, &config)
        .map_err(|e| LiveError::Perception(e.to_string()))?;
    Ok(Perceived {
        obstacles: perception.obstacles,
        pixel_classes: perception.pixel_classes,
        timings: perception.timings,
        segmentation_s: 0.0,
        total_s: t0.elapsed().as_secs_f64(),
    })
}

/// The planning scene: the cell's static objects plus the perceived obstacles.
///
/// Space the robot's own body occupied when the frame was taken (`body` at `joints`) cannot
/// hold an obstacle: voxel cells of perceived obstacles (hidden space behind an unknown object
/// is extended away from the camera and may reach the arm) that overlap the robot's collision
/// spheres (grown by the planning `padding`) are dropped, so the current configuration is not
/// reported as in collision.
pub fn planning_scene(
    cell: &Scene,
    obstacles: &ObstacleSet,
    body: &RobotBody,
    joints: &Joints,
    padding: f64,
) -> Scene {
    let mut scene = cell.clone();
    scene.objects = static_objects(cell);
    let spheres = body.spheres_at(joints);
    scene.objects.extend(
        obstacles
            .to_objects()
            .into_iter()
            .filter_map(|o| clear_robot_space(o, &spheres, padding)),
    );
    scene
}

/// A perceived object less the voxel cells that overlap the robot's collision spheres
/// (`spheres`, grown by `padding`): the robot's own space cannot hold an obstacle. `None`
/// when nothing is left.
pub fn clear_robot_space(
    mut object: Object,
    spheres: &[evade_geometry::PosedSphere],
    padding: f64,
) -> Option<Object> {
    if let evade_geometry::Shape::Voxels {
        voxel_size,
        centers,
    } = &mut object.shape
    {
        let margin = *voxel_size * 0.5 * 3f64.sqrt() + padding;
        centers.retain(|c| {
            let p = object.pose.transform_point(*c);
            spheres
                .iter()
                .all(|s| (p - s.center).length() > s.radius + margin)
        });
        if centers.is_empty() {
            return None;
        }
    }
    Some(object)
}

/// Planning and time-parameterisation settings.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MotionConfig {
    /// Safety padding around every obstacle while planning, metres.
    pub padding: f64,
    /// Fraction of the joint speed and acceleration limits to use, (0, 1].
    pub speed_scale: f64,
    /// Planner seed (same seed, same path).
    pub seed: u64,
    /// Planning time limit, seconds.
    pub time_limit_s: f64,
    /// Trajectory sample rate, Hz.
    pub rate_hz: f64,
}

impl Default for MotionConfig {
    fn default() -> Self {
        MotionConfig {
            padding: 0.02,
            speed_scale: 0.5,
            seed: 1,
            time_limit_s: 2.0,
            rate_hz: 500.0,
        }
    }
}

impl MotionConfig {
    /// Checks the numbers make sense.
    pub fn validate(&self) -> Result<()> {
        if !(self.padding.is_finite() && self.padding >= 0.0 && self.padding < 0.5) {
            return Err(LiveError::Config(format!(
                "motion.padding = {} must be in [0, 0.5) m",
                self.padding
            )));
        }
        if !(self.speed_scale > 0.0 && self.speed_scale <= 1.0) {
            return Err(LiveError::Config(format!(
                "motion.speed_scale = {} must be in (0, 1]",
                self.speed_scale
            )));
        }
        if !(self.time_limit_s > 0.0 && self.time_limit_s.is_finite()) {
            return Err(LiveError::Config(format!(
                "motion.time_limit_s = {} must be positive",
                self.time_limit_s
            )));
        }
        if !(self.rate_hz >= 1.0 && self.rate_hz <= 10_000.0) {
            return Err(LiveError::Config(format!(
                "motion.rate_hz = {} must be in [1, 10000]",
                self.rate_hz
            )));
        }
        Ok(())
    }
}

/// A planned, time-parameterised motion and the world it was checked in.
pub struct Planned {
    /// The plan (raw and simplified path, statistics).
    pub plan: Plan,
    /// The timed trajectory.
    pub trajectory: Trajectory,
}

/// The collision world of a planning scene, padded.
pub fn world(scene: &Scene, padding: f64) -> Result<CollisionWorld> {
    Ok(CollisionWorld::new(scene)
        .map_err(|e| LiveError::Scene(format!("building the collision world: {e}")))?
        .with_padding(padding))
}

/// Plans from `start` to `goal` in `world` and time-parameterises the path.
pub fn plan_motion(
    world: &CollisionWorld,
    arm: &Arm,
    start: &Joints,
    goal: &Goal,
    config: &MotionConfig,
) -> Result<Planned> {
    let model = &arm.model;
    let space = JointSpace::from_limits(&model.position_limits);
    let mut planner = PlannerConfig::seeded(config.seed);
    planner.termination.time_limit = Some(Duration::from_secs_f64(config.time_limit_s));
    let plan = evade_planner::plan(world, &space, Some(arm), start, goal, &planner)
        .map_err(|e| LiveError::Plan(e.to_string()))?;
    let mut timing = TimeParameterization::new(model.max_speed, model.acceleration)
        .with_speed_scale(config.speed_scale);
    timing.rate_hz = config.rate_hz;
    let trajectory = timing
        .parameterize(&plan.path)
        .map_err(|e| LiveError::Plan(format!("time parameterisation: {e}")))?;
    Ok(Planned { plan, trajectory })
}

/// Validates a trajectory against the joint limits and, segment by segment (certified), the
/// current scene: the only way to get something [`RobotLink::execute`] accepts.
pub fn validate(
    trajectory: Trajectory,
    arm: &Arm,
    world: &CollisionWorld,
) -> Result<ValidatedTrajectory> {
    let mut check = |a: &Joints, b: &Joints| -> std::result::Result<(), String> {
        if world.motion_free(a, b) {
            Ok(())
        } else {
            Err(match world.first_collision_on_motion(a, b) {
                Some((_, contact)) => format!("segment in collision: {contact}"),
                None => "segment not certified free".to_string(),
            })
        }
    };
    ValidatedTrajectory::validate(trajectory, &arm.model, &mut check)
        .map_err(|e| LiveError::Rejected(e.to_string()))
}

/// Executes a validated trajectory on a connected robot.
pub fn execute(
    link: &mut RobotLink,
    trajectory: &ValidatedTrajectory,
    method: &Method,
    options: &ExecuteOptions,
) -> Result<ExecutionReport> {
    link.execute(trajectory, method, options)
        .map_err(|e| LiveError::Robot(format!("execution stopped: {e}")))
}

/// The robot's actual joints, from the next RTDE sample.
pub fn read_joints(link: &RobotLink) -> Result<Joints> {
    let sample = link
        .rtde()
        .next(Duration::from_secs(1))
        .map_err(|e| LiveError::Robot(format!("reading actual_q over RTDE: {e}")))?;
    sample
        .actual_q()
        .ok_or_else(|| LiveError::Robot("RTDE sample without actual_q".into()))
}

/// Joint-space length of a path, radians.
pub fn path_length(waypoints: &[Joints]) -> f64 {
    waypoints
        .windows(2)
        .map(|w| evade_kinematics::joint_distance(&w[0], &w[1]))
        .sum()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The perception config's default known objects are the seed's, so the segmenter's size
    /// check built from them is the seed cell's.
    #[test]
    fn the_default_size_check_is_the_seed_cells() {
        assert_eq!(size_check(&PerceptionConfig::default()), SizeCheck::seed());
    }
}
