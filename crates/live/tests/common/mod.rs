//! The rig of the loop's tests: the simulated controller on loopback with the ground truth
//! loaded (a contact is a protective stop and counted), the simulated camera at the arm's
//! actual joints, and a contact counter for scripted (moving) objects, which the simulator's
//! static ground truth cannot hold.

#![allow(dead_code)]

use std::time::Duration;

use evade_camera::CameraInfo;
use evade_camera::scenario::default_camera;
use evade_camera::sim_source::{ScriptedObject, SimCamera, SimCameraConfig};
use evade_geometry::{RobotBody, Scene};
use evade_kinematics::{Arm, Joints};
use evade_live::stages::MotionConfig;
use evade_live::{Clock, LiveConfig, LiveInputs, LiveOutcome};
use evade_planner::{Goal, Trajectory};
use evade_ur::execute::{Endpoints, ExecuteOptions, Method, RobotLink};
use evade_ur::script::{ServojLayout, ServojParams};
use evade_vision::PerceptionConfig;

pub struct Rig {
    pub handle: evade_ursim::Handle,
    pub link: RobotLink,
    pub endpoints: Endpoints,
    pub arm: Arm,
    pub body: RobotBody,
    pub clock: Clock,
}

/// Starts the simulator with `truth` as its ground truth and the arm at the truth's start.
pub fn rig(truth: &Scene) -> Rig {
    let config = evade_ursim::Config::for_tests().with_scene(truth.clone());
    let handle = evade_ursim::run(config, evade_ursim::Shutdown::new()).expect("simulator");
    let p = handle.ports();
    let endpoints = Endpoints {
        rtde: p.rtde,
        script: p.primary,
        dashboard: Some(p.dashboard),
    };
    let link = RobotLink::connect(&endpoints, ServojLayout::default(), Duration::from_secs(5))
        .expect("connect");
    Rig {
        handle,
        link,
        endpoints,
        arm: Arm::new(truth.robot.model.clone(), truth.robot.tcp),
        body: RobotBody::from_spec(&truth.robot).expect("body"),
        clock: Clock::start(),
    }
}

/// Quarter-resolution frames (240 × 135) keep the tests quick on two cores.
pub fn test_camera() -> CameraInfo {
    default_camera(true).half().half()
}

/// The simulated camera on `cell` + `script` at `rate_hz`, joints over RTDE.
pub fn camera(rig: &Rig, cell: &Scene, script: Vec<ScriptedObject>, rate_hz: f64) -> SimCamera {
    let mut config = SimCameraConfig::new(test_camera());
    config.rate_hz = rate_hz;
    let reader = evade_live::history::rtde_joint_reader(rig.endpoints.rtde).expect("reader");
    SimCamera::start(cell.clone(), script, config, rig.clock.origin(), reader).expect("camera")
}

/// Loop settings for tests: the documented defaults, but a camera stall only after 20 frame
/// periods (the test machine is loaded by other builds; the stall rule has its own test).
pub fn test_config() -> LiveConfig {
    LiveConfig {
        stall_periods: 20.0,
        cnn: false,
        keep_last_frame: false,
        ..LiveConfig::default()
    }
}

/// Runs the loop on the rig towards `goal`.
pub fn run(
    rig: &mut Rig,
    cell: &Scene,
    source: &mut dyn evade_camera::FrameSource,
    goal: Joints,
    config: &LiveConfig,
    first: Option<(Trajectory, Vec<Joints>)>,
) -> LiveOutcome {
    run_observed(rig, cell, source, goal, config, first, None)
}

/// [`run`] with an observer (a recording).
pub fn run_observed(
    rig: &mut Rig,
    cell: &Scene,
    source: &mut dyn evade_camera::FrameSource,
    goal: Joints,
    config: &LiveConfig,
    first: Option<(Trajectory, Vec<Joints>)>,
    observer: Option<&evade_live::record::Observer>,
) -> LiveOutcome {
    let motion = MotionConfig::default();
    let perception = PerceptionConfig::default();
    let method = Method::Servoj {
        params: ServojParams::default(),
    };
    let execute = ExecuteOptions::default();
    let inputs = LiveInputs {
        cell,
        arm: &rig.arm,
        body: &rig.body,
        motion: &motion,
        perception: &perception,
        segmenter: None,
        method: &method,
        execute: &execute,
        endpoints: &rig.endpoints,
        clock: rig.clock,
        first,
    };
    evade_live::run_live_observed(
        &mut rig.link,
        source,
        &Goal::Joints(goal),
        &inputs,
        config,
        observer,
    )
    .expect("the loop")
}

/// Counts contacts of the rig's simulated arm with scripted objects
/// ([`evade_live::contacts::ScriptContacts`] on the rig's clock, reading the controller).
pub fn script_contacts(
    rig: &Rig,
    cell: &Scene,
    script: Vec<ScriptedObject>,
) -> evade_live::contacts::ScriptContacts {
    let controller = rig.handle.controller().clone();
    evade_live::contacts::ScriptContacts::start(
        cell,
        script,
        rig.clock,
        Box::new(move || {
            let j = controller.status().snapshot.joints;
            Some((j.q, j.qd))
        }),
    )
    .expect("the contact counter")
}

/// The demo's scene 4 event set up: validation 1, the first plan on a one-shot frame, and the
/// box the demo's placement puts on that plan (`physical`: the cell with the box, for the
/// simulator's ground truth), seen from shortly after the motion starts.
pub struct BoxOnPath {
    /// The cell without the box (what the loop is told).
    pub truth: Scene,
    /// The cell with the box (the simulator's ground truth).
    pub physical: Scene,
    /// The box, appearing at `appear_s` (script time, s).
    pub script: Vec<ScriptedObject>,
    /// The first plan's trajectory and waypoints.
    pub first: (Trajectory, Vec<Joints>),
    /// The goal.
    pub goal: Joints,
}

/// Builds [`BoxOnPath`].
pub fn box_on_path() -> BoxOnPath {
    use evade_live::scene4::{APPEAR_FRACTION, Eyes, Placement};
    use evade_vision::memory::{MemoryConfig, SceneMemory};
    let truth = evade_camera::scenario::validation_1();
    let start = truth.start.expect("validation 1 has a start");
    let goal = truth.goal.expect("validation 1 has a goal");
    let motion = MotionConfig::default();
    let arm = Arm::new(truth.robot.model.clone(), truth.robot.tcp);
    let body = RobotBody::from_spec(&truth.robot).expect("the UR3 body");
    let camera = test_camera();
    let eyes = Eyes::new(&truth, &camera, &body, None, motion.padding);
    let mut memory = SceneMemory::new(MemoryConfig::default());
    let look = eyes
        .look("first", 1, &truth, &start, &mut memory)
        .expect("the first look");
    let planned =
        evade_live::stages::plan_motion(&look.world, &arm, &start, &Goal::Joints(goal), &motion)
            .expect("the first plan");
    let live = test_config();
    let placement = Placement {
        eyes: &eyes,
        arm: &arm,
        motion: &motion,
        seed: 1,
        live: &live,
    };
    let object = placement
        .place(&planned.trajectory.q)
        .expect("a place for the box");
    let mut physical = truth.clone();
    physical.objects.push(object.clone());
    let appear_s = 0.3 + planned.trajectory.duration() * APPEAR_FRACTION;
    BoxOnPath {
        truth,
        physical,
        script: vec![ScriptedObject {
            object,
            appear_s,
            leave_s: None,
            velocity: glam::DVec3::ZERO,
        }],
        first: (planned.trajectory, planned.plan.path.waypoints),
        goal,
    }
}
