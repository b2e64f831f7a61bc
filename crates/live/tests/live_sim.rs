//! The loop against the simulated controller with the ground truth loaded.

mod common;

use common::*;
use evade_camera::scenario::validation_1;
use evade_camera::sim_source::ScriptedObject;
use evade_geometry::{Object, Shape};
use evade_kinematics::Pose;
use evade_live::{Ending, EventKind};
use glam::DVec3;

/// The demo's scene 4 event: a box put down on the remaining path while the arm moves. The
/// box is in the simulator's ground truth from the start (a late stop is a protective stop);
/// the camera sees it from a scripted time on. The loop stops, replans from rest, finishes.
#[test]
fn a_box_put_on_the_path_mid_motion_stops_replans_and_finishes() {
    let scene = box_on_path();
    let mut rig = rig(&scene.physical);
    let mut cam = camera(&rig, &scene.truth, scene.script.clone(), 15.0);
    let outcome = run(
        &mut rig,
        &scene.truth,
        &mut cam,
        scene.goal,
        &test_config(),
        Some(scene.first.clone()),
    );
    drop(cam);
    let collisions = rig.handle.controller().collisions();
    let stops = outcome
        .events
        .iter()
        .filter(|e| matches!(e.kind, EventKind::Stop { .. }))
        .count();
    for e in &outcome.events {
        eprintln!("{:.3} {:?}", e.t, e.kind);
    }
    if outcome.ending != Ending::GoalReached {
        for l in rig.handle.controller().log().iter().rev().take(20) {
            eprintln!("controller: {l:?}");
        }
    }
    assert_eq!(outcome.ending, Ending::GoalReached, "{:?}", outcome.events);
    assert!(stops >= 1, "the box never stopped the arm");
    assert!(outcome.sent.len() >= 2, "no replan");
    assert_eq!(collisions, 0);
    rig.handle.stop();
}

/// A forearm-sized cylinder (r 4.5 cm, 30 cm) crossing the cell on a seeded random line at
/// 0.25–1 m/s that misses the arm at its start and goal: no contact while the arm moves.
#[test]
fn a_moving_forearm_never_touches_the_moving_arm() {
    use rand::{Rng, SeedableRng};
    let runs: u64 = std::env::var("EVADE_MOVING_RUNS")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(20);
    let cell = validation_1();
    let start = cell.start.unwrap();
    let goal = cell.goal.unwrap();
    let body = evade_geometry::RobotBody::from_spec(&cell.robot).unwrap();
    let (mut reached, mut safe_stops, mut at_rest_contacts) = (0, 0, 0);
    for seed in 0..runs {
        let mut rng = rand::rngs::StdRng::seed_from_u64(seed);
        let (radius, height) = (0.045, 0.30);
        let table_top = -0.01;
        // A line through a point of the arm's working area, in a random horizontal direction.
        let (object, velocity, appear_s, leave_s) = loop {
            let through = DVec3::new(
                rng.random_range(-0.35..0.35),
                rng.random_range(0.05..0.45),
                0.0,
            );
            let angle: f64 = rng.random_range(0.0..std::f64::consts::TAU);
            let dir = DVec3::new(angle.cos(), angle.sin(), 0.0);
            let speed = rng.random_range(0.25..1.0);
            let from = through - dir * 0.8;
            let from = DVec3::new(from.x, from.y, table_top + height / 2.0);
            let object = Object {
                name: "forearm".into(),
                shape: Shape::Cylinder { radius, height },
                pose: Pose::from_translation(from),
                label: Some("unknown".into()),
                color: Some([70, 110, 200]),
            };
            // Misses the arm at start and goal (5 cm to spare along the whole line).
            let crossing = evade_live::contacts::Crossing {
                from,
                dir,
                length: 1.6,
                radius,
                height,
            };
            let clear = crossing.misses(&body, &[start, goal], 0.05);
            if clear {
                let appear_s = rng.random_range(0.3..1.5);
                break (object, dir * speed, appear_s, appear_s + 1.6 / speed);
            }
        };
        let script = vec![ScriptedObject {
            object,
            appear_s,
            leave_s: Some(leave_s),
            velocity,
        }];
        let mut rig = rig(&cell);
        let contacts = script_contacts(&rig, &cell, script.clone());
        let mut cam = camera(&rig, &cell, script, 15.0);
        let outcome = run(&mut rig, &cell, &mut cam, goal, &test_config(), None);
        // Let the object finish its crossing past an arm at rest.
        while rig.clock.now() < leave_s {
            std::thread::sleep(std::time::Duration::from_millis(20));
        }
        drop(cam);
        let counts = contacts.finish();
        let (moving, resting) = (counts.moving, counts.at_rest);
        let stops = outcome
            .events
            .iter()
            .filter(|e| matches!(e.kind, EventKind::Stop { .. }))
            .count();
        eprintln!(
            "seed {seed}: speed {:.2} m/s, {:?}, {stops} stops, contacts moving {moving} / at rest {resting}",
            velocity.length(),
            outcome.ending
        );
        if !outcome.reached() {
            for o in &outcome.obstacles {
                let c = o.centers.clone().unwrap_or_default();
                let lo = c.iter().fold([9.0f64; 3], |m, p| {
                    [m[0].min(p[0]), m[1].min(p[1]), m[2].min(p[2])]
                });
                let hi = c.iter().fold([-9.0f64; 3], |m, p| {
                    [m[0].max(p[0]), m[1].max(p[1]), m[2].max(p[2])]
                });
                let above = c.iter().filter(|p| p[2] > 0.005).count();
                eprintln!(
                    "  left: {:?} {} cells ({above} above the table) {:?}..{:?}",
                    o.label,
                    c.len(),
                    lo,
                    hi
                );
            }
        }
        assert_eq!(
            moving, 0,
            "seed {seed}: contact while the arm moved: {:?}",
            outcome.events
        );
        assert_eq!(
            rig.handle.controller().collisions(),
            0,
            "seed {seed}: the static cell was hit"
        );
        match outcome.ending {
            Ending::GoalReached => reached += 1,
            Ending::GaveUp(_) => safe_stops += 1,
            Ending::Failed(e) => panic!("seed {seed}: {e}"),
        }
        at_rest_contacts += resting;
        rig.handle.stop();
    }
    eprintln!(
        "moving forearm, {runs} runs: goal reached {reached}, safe stop {safe_stops}; contacts while moving 0, with the arm at rest {at_rest_contacts}"
    );
}

/// A camera that misbehaves on a plan: after the 5th frame an old frame again (out of order),
/// then a gap of 4 indices (dropped frames), then a frame stamped past the joint history (no
/// joint state), and from the 12th frame on nothing at all (a stall) while the arm moves.
struct Faulty<S> {
    inner: S,
    delivered: u64,
    last: Option<evade_camera::TimedFrame>,
}

impl<S: evade_camera::FrameSource> evade_camera::FrameSource for Faulty<S> {
    fn name(&self) -> String {
        format!("faulty {}", self.inner.name())
    }
    fn period(&self) -> Option<f64> {
        self.inner.period()
    }
    fn next_frame(
        &mut self,
        timeout: std::time::Duration,
    ) -> Result<Option<evade_camera::TimedFrame>, evade_camera::SourceError> {
        if self.delivered >= 12 {
            std::thread::sleep(timeout);
            return Err(evade_camera::SourceError::Timeout {
                source_name: self.name(),
                waited: timeout,
            });
        }
        if self.delivered == 5
            && let Some(old) = self.last.clone()
        {
            self.delivered += 1;
            let mut again = old;
            again.stamp -= 0.2;
            return Ok(Some(again));
        }
        let Some(mut f) = self.inner.next_frame(timeout)? else {
            return Ok(None);
        };
        self.delivered += 1;
        if self.delivered > 6 {
            f.index += 4;
        }
        if self.delivered == 8 {
            f.stamp += 1.0;
        }
        self.last = Some(f.clone());
        Ok(Some(f))
    }
}

#[test]
fn camera_faults_are_counted_and_a_stall_stops_the_arm() {
    let cell = validation_1();
    let goal = cell.goal.unwrap();
    let mut rig = rig(&cell);
    let cam = camera(&rig, &cell, vec![], 10.0);
    let mut faulty = Faulty {
        inner: cam,
        delivered: 0,
        last: None,
    };
    let config = evade_live::LiveConfig {
        cnn: false,
        ..evade_live::LiveConfig::default()
    };
    let outcome = run(&mut rig, &cell, &mut faulty, goal, &config, None);
    drop(faulty);
    for e in &outcome.events {
        eprintln!("{:.3} {:?}", e.t, e.kind);
    }
    let c = outcome.counters;
    eprintln!("{c:?}");
    assert!(
        matches!(
            outcome.ending,
            Ending::GaveUp(evade_live::GiveUp::CameraStalled { .. })
        ),
        "{:?}",
        outcome.ending
    );
    assert_eq!(c.out_of_order, 1, "{c:?}");
    assert!(c.dropped >= 4, "{c:?}");
    // The frame stamped a second ahead of the joint history has no joint state: not used.
    assert!(c.without_joints >= 1, "{c:?}");
    assert!(outcome.sent.len() == 1, "nothing is sent after the stall");
    // The arm is at rest and stays there; nothing touched the cell.
    let still = rig
        .handle
        .controller()
        .wait_until(std::time::Duration::from_secs(3), |s| {
            s.snapshot.joints.qd.iter().all(|v| v.abs() < 1e-3)
        });
    assert!(still, "the arm did not stop after the stall");
    assert_eq!(rig.handle.controller().collisions(), 0);
    assert!(!outcome.reached());
    rig.handle.stop();
}
