//! Scene 4 of `evade demo`: a box put down on the remaining path while the arm moves.
//!
//! [`Eyes`] is the simulated camera and the perception behind it for one look (render at
//! given joints, perceive, fuse with the scene memory, build the padded collision world);
//! [`Placement`] chooses where the box goes so that the scene tests what it should: on the
//! first plan's path late enough for the loop to see it and stop, apart from the other
//! objects, and where a replan from where the arm will have stopped exists **in the live
//! loop's own world model** (render, perceive and fuse as the frame thread does, the loop's
//! margins and plan clearance, its plan attempt: [`crate::fuse`]) — so the box's unseen space,
//! which the world model rightly keeps occupied, does not cover the stop or the goal. The
//! stop and the replan themselves are the live loop ([`crate::run_live`]), as for every
//! other scene.

use evade_camera::scenario::render_scene;
use evade_camera::{CameraInfo, Frame, RenderOptions};
use evade_geometry::{CollisionWorld, Object, RobotBody, Scene, Shape};
use evade_kinematics::{Arm, Joints, Pose};
use evade_planner::Goal;
use evade_seg::Segmenter;
use evade_vision::PerceptionConfig;
use evade_vision::memory::{MemoryUpdate, SceneMemory};
use glam::DVec3;

use crate::LiveError;
use crate::stages::{self as pipeline, MotionConfig, Perceived};

type Result<T> = std::result::Result<T, LiveError>;

/// Scene 4's box comes into the camera's view this fraction of the motion's duration in.
pub const APPEAR_FRACTION: f64 = 0.10;

/// The arm comes to rest about this fraction of the motion's duration after the box appears
/// (the next frame sees it, the stop decelerates at 3 rad/s²; measured in the demo: 0.2–0.3 s
/// of a 7–8 s motion).
const STOP_AFTER_FRACTION: f64 = 0.04;

/// Scene 4's simulated camera and the perception behind it: what the robot sees of a world
/// with the arm at given joints, fused with the scene memory, as a collision world to plan in.
pub struct Eyes<'a> {
    /// The cell (its static structure and robot; its objects are what must be perceived).
    cell: &'a Scene,
    static_cell: Vec<Object>,
    camera: &'a CameraInfo,
    body: &'a RobotBody,
    segmenter: Option<&'a Segmenter>,
    padding: f64,
}

/// What one [`Eyes::look`] gave.
pub struct Look {
    /// The rendered frame.
    pub frame: Frame,
    /// What perception found in it.
    pub perceived: Perceived,
    /// Fused with the memory.
    pub fused: MemoryUpdate,
    /// The padded collision world of the fused obstacles.
    pub world: CollisionWorld,
}

impl<'a> Eyes<'a> {
    /// Eyes on `cell` through `camera`.
    pub fn new(
        cell: &'a Scene,
        camera: &'a CameraInfo,
        body: &'a RobotBody,
        segmenter: Option<&'a Segmenter>,
        padding: f64,
    ) -> Eyes<'a> {
        Eyes {
            cell,
            static_cell: pipeline::static_objects(cell),
            camera,
            body,
            segmenter,
            padding,
        }
    }

    /// Renders `seen` with the arm at `q` (camera noise seeded by `seed`), perceives, fuses
    /// the obstacles with `memory` and builds the padded collision world.
    pub fn look(
        &self,
        name: &str,
        seed: u64,
        seen: &Scene,
        q: &Joints,
        memory: &mut SceneMemory,
    ) -> Result<Look> {
        let (frame, _) = render_scene(
            name,
            Some(seed),
            seen,
            q,
            self.camera,
            &RenderOptions::kinect_v2(seed),
        );
        let perceived = pipeline::perceive(
            &frame,
            q,
            self.body,
            &self.static_cell,
            self.segmenter,
            &PerceptionConfig::default(),
        )?;
        let fused = memory.update(&frame, &perceived.obstacles);
        let scene =
            pipeline::planning_scene(self.cell, &fused.obstacles, self.body, q, self.padding);
        let world = pipeline::world(&scene, self.padding)?;
        Ok(Look {
            frame,
            perceived,
            fused,
            world,
        })
    }
}

/// What scene 4's box placement needs to try a place: the cell, the arm, and the camera and
/// perception that will look at it.
pub struct Placement<'a> {
    /// The camera and perception.
    pub eyes: &'a Eyes<'a>,
    /// The arm.
    pub arm: &'a Arm,
    /// Planning settings for the replan check.
    pub motion: &'a MotionConfig,
    /// Camera noise seed.
    pub seed: u64,
    /// The loop that will react to the box (its world model, margin and plan clearance are
    /// what the replan check uses).
    pub live: &'a crate::LiveConfig,
}

impl Placement<'_> {
    /// Scene 4's box: under the path's TCP somewhere from 30 % to 90 % along the path, at the
    /// first place where the path does not touch it before a third of the way (so that a watcher
    /// has time to see it and stop), apart from the cell's other objects, and where the
    /// camera's view of it from where the robot will have stopped still allows a replan:
    /// perception treats the space behind a new object as occupied, and a goal hidden behind
    /// the box cannot be certified (evade would rightly refuse to move there). That check runs
    /// the real thing in the live loop's own world (`replannable`): render the camera with
    /// the box, perceive and fuse as the frame thread does, build the plan worlds with the
    /// loop's margins, plan.
    pub fn place(&self, samples: &[Joints]) -> Result<Object> {
        let n = samples.len();
        let cell = self.eyes.cell;
        let statics = &self.eyes.static_cell;
        let candidates = (30..=90)
            .step_by(5)
            .flat_map(|percent| [(percent, 0.10), (percent, 0.07)]);
        // The perception check costs a render and a perception each: only a few.
        let mut perception_checks = 0;
        for (percent, footprint) in candidates {
            if perception_checks == 12 {
                break;
            }
            let tcp = self.arm.fk(&samples[n * percent / 100]).translation;
            let object = appearing_object(tcp, footprint);
            // The cell's structure (the scene's allowed contacts name it) and the box alone.
            let mut alone = cell.clone();
            alone.objects = statics.clone();
            alone.objects.push(object.clone());
            let world = pipeline::world(&alone, 0.0)?;
            let Some(first_hit) = samples.iter().position(|q| !world.is_free(q)) else {
                continue;
            };
            // Apart from the objects standing on the table (not overlapping them).
            let clear_of_cell = cell
                .objects
                .iter()
                .filter(|o| !statics.iter().any(|s| s.name == o.name))
                .all(|o| footprint_gap(o, &object, footprint) > 0.01);
            let late = first_hit >= n / 3;
            tracing::debug!(
                percent,
                footprint,
                first_hit_percent = first_hit * 100 / n,
                clear_of_cell,
                "scene 4: box placement candidate"
            );
            if late && clear_of_cell {
                perception_checks += 1;
                // Where the robot will about be when the watcher has seen the box and the
                // stop has taken effect.
                let stop_at = (n as f64 * (APPEAR_FRACTION + STOP_AFTER_FRACTION)) as usize;
                let stop = samples[stop_at.min(first_hit)];
                if self.replannable(&object, samples[0], stop, samples[n - 1])? {
                    return Ok(object);
                }
            }
        }
        Err(LiveError::Plan(
            "scene 4: no place on the path for the appearing box (see Placement::place)".into(),
        ))
    }

    /// Whether the live loop, having seen the cell from the start (`start`) and then `object`
    /// from `stop` (where the arm will about have stopped), can replan to `goal` and get
    /// there: checked in the loop's own world model — frames rendered and fused by
    /// [`crate::fuse::Fusion`] as the frame thread fuses them (unknown space behind the box
    /// stays occupied: it is never seen empty), the plan worlds of
    /// [`crate::fuse::plan_worlds`] with the loop's margin and plan clearance, the plan
    /// attempt of [`crate::fuse::plan_in`]. The stop and the goal must be free, a path between
    /// them must exist, and the watcher must let it run: frames taken along the replanned
    /// motion are fused in turn, and at each the rest of the path must stay certified free
    /// with the margin (space the box hides that the arm leaves is occupied again in the next
    /// frame, so a path through the box's shadow near the robot's base would stop again).
    fn replannable(
        &self,
        object: &Object,
        start: Joints,
        stop: Joints,
        goal: Joints,
    ) -> Result<bool> {
        let eyes = self.eyes;
        let live = self.live;
        let mut seen = eyes.cell.clone();
        seen.objects.push(object.clone());
        let mut fusion = crate::fuse::Fusion::new(eyes.cell, live.world);
        let period = 0.1;
        let mut k = 0u64;
        let mut look = |fusion: &mut crate::fuse::Fusion, scene: &Scene, q: &Joints| {
            let seed = self.seed.wrapping_add(k);
            let (frame, _) = render_scene(
                "scene4-placement",
                Some(seed),
                scene,
                q,
                eyes.camera,
                &RenderOptions::kinect_v2(seed),
            );
            let stamp = k as f64 * period;
            k += 1;
            fusion
                .fuse(&frame, stamp, q, eyes.body, &PerceptionConfig::default())
                .map(|(_, update)| update)
        };
        // Two frames before the box (the loop's first frames), two with it from the stop.
        look(&mut fusion, eyes.cell, &start)?;
        look(&mut fusion, eyes.cell, &start)?;
        look(&mut fusion, &seen, &stop)?;
        let update = look(&mut fusion, &seen, &stop)?;
        let fastest = self
            .arm
            .model
            .max_speed
            .map(|v| v * self.motion.speed_scale);
        let worlds = crate::fuse::plan_worlds(
            eyes.cell,
            &update.obstacles,
            eyes.body,
            &stop,
            self.motion.padding,
            &live.margin,
            live.plan_clearance,
            live.margin.horizon(period, period, &fastest),
        )?;
        if !(worlds.tight.is_free(&stop) && worlds.tight.is_free(&goal)) {
            tracing::debug!("scene 4: the stop or the goal is not free in the loop's world");
            return Ok(false);
        }
        // The loop's first replan is its second plan attempt (planner seed + 1).
        let motion = MotionConfig {
            seed: self.motion.seed.wrapping_add(1),
            ..self.motion.clone()
        };
        let Ok((trajectory, waypoints, _, _)) =
            crate::fuse::plan_in(&worlds, self.arm, &stop, &Goal::Joints(goal), &motion)
        else {
            tracing::debug!("scene 4: no replan in the loop's world");
            return Ok(false);
        };
        // The watcher along the replanned motion, about 12 frames of it.
        let mut rest = crate::watch::RestOfPath::new(&trajectory, &waypoints);
        let n = trajectory.q.len();
        for i in (0..n).step_by((n / 12).max(1)).chain([n - 1]) {
            let q = trajectory.q[i];
            let update = look(&mut fusion, &seen, &q)?;
            let world = crate::watch::check_world(
                eyes.cell,
                &update.obstacles,
                eyes.body,
                &q,
                self.motion.padding,
                &live.margin,
                live.margin.horizon(period, period, &trajectory.qd[i]),
            )?;
            if let Some((_, why)) = crate::watch::first_conflict(&world, &rest.from(&q)) {
                tracing::debug!(
                    at = i * 100 / n,
                    why,
                    "scene 4: the watcher would stop the replanned motion"
                );
                return Ok(false);
            }
        }
        tracing::debug!(
            "scene 4: the loop's world allows a replan to the goal with the box in view"
        );
        Ok(true)
    }
}

/// Horizontal gap between an object standing on the table and scene 4's upright box of
/// `footprint` (square), metres; negative when their footprints overlap. Objects other than
/// upright cylinders and boxes count by their bounding circle.
fn footprint_gap(other: &Object, new_box: &Object, footprint: f64) -> f64 {
    let radius = match &other.shape {
        Shape::Cylinder { radius, .. } => *radius,
        Shape::Box { size } => 0.5 * size.truncate().length(),
        Shape::Sphere { radius } => *radius,
        _ => 0.3,
    };
    let d = (other.pose.translation - new_box.pose.translation).truncate();
    let half = 0.5 * footprint;
    let outside = glam::DVec2::new((d.x.abs() - half).max(0.0), (d.y.abs() - half).max(0.0));
    outside.length() - radius
}

/// The object that appears mid-motion in scene 4: a box standing on the table under `at`
/// (a TCP position of the remaining path), tall enough to reach it.
pub fn appearing_object(at: DVec3, footprint: f64) -> Object {
    let table_top = -0.01;
    let height = (at.z - table_top + 0.05).clamp(0.08, 0.5);
    Object {
        name: "new_box".into(),
        shape: Shape::Box {
            size: DVec3::new(footprint, footprint, height),
        },
        pose: Pose::from_translation(DVec3::new(at.x, at.y, table_top + height / 2.0)),
        label: Some("unknown".into()),
        color: Some([60, 170, 70]),
    }
}
