//! A recorded run replays to the same decisions.
//!
//! The run: validation scene 1 against the simulated controller (ground truth loaded), the
//! simulated camera at the arm's actual joints, and a box that the camera sees from a
//! scripted time on, put on the remaining path (the demo's scene 4 placement). The loop stops,
//! replans and reaches the goal, recorded by [`Recorder`] into an MCAP bag.
//!
//! The replay: that bag through the loop as `evade run --frames run.mcap
//! --as-fast-as-possible` plays it ([`BagSource`] as fast as possible, stamped on delivery by
//! [`OnLoopClock`]), against a fresh simulated controller, with the same first path; recorded
//! again.
//!
//! What is deterministic, and asserted: the frames and the joints they were perceived at are
//! the recorded ones, bit for bit, so the world model after every frame is the same (obstacle
//! shapes, voxel cells, track ids), and the first stop is decided on the same frame, on the
//! same path. What is not, and why: the replayed arm is a new simulated controller moving in
//! real time while the frames come as fast as the loop takes them, so the arm is elsewhere
//! on its path at each frame — it stops at another pose, so the replanned path (planned
//! from there) and any later decision can differ, and the bag's frames end long before that
//! replanned motion does: the replay ends with the camera ended (a safe stop), where the
//! recording reached the goal. Tracked speeds differ too (the stamps are delivery times), and
//! are not compared.
//!
//! Every decision, not only the first stop: the decision replay
//! ([`evade_live::replay::replay_decisions`]) perceives, fuses and decides every recorded frame
//! again at its recorded joints, on the path and from the joints the recorded watcher checked,
//! without an arm; its decisions are the recorded ones on every frame, every stop included
//! (and a wider margin changes some, so the comparison can fail).

mod common;

use common::*;
use evade_bag::{Bag, BagOptions, BagSource, Playback, json_messages, schema};
use evade_live::record::{RecordOptions, Recorder};
use evade_live::replay::replay_decisions;
use evade_live::{Ending, EventKind, GiveUp, OnLoopClock, Rebase};
use serde_json::Value;

/// The obstacles of a recorded `/evade/obstacles` message without the tracked speeds.
fn world_without_speeds(v: &Value) -> Value {
    let mut v = v.clone();
    if let Some(list) = v["obstacles"].as_array_mut() {
        for o in list {
            if let Some(o) = o.as_object_mut() {
                o.remove("speed");
            }
        }
    }
    v["obstacles"].clone()
}

/// JSON values equal, numbers within `tol`.
fn close(a: &Value, b: &Value, tol: f64) -> Result<(), String> {
    match (a, b) {
        (Value::Number(x), Value::Number(y)) => {
            let (x, y) = (
                x.as_f64().unwrap_or(f64::NAN),
                y.as_f64().unwrap_or(f64::NAN),
            );
            if (x - y).abs() <= tol {
                Ok(())
            } else {
                Err(format!("{x} vs {y}"))
            }
        }
        (Value::Array(x), Value::Array(y)) => {
            if x.len() != y.len() {
                return Err(format!("{} vs {} items", x.len(), y.len()));
            }
            for (i, (p, q)) in x.iter().zip(y).enumerate() {
                close(p, q, tol).map_err(|e| format!("[{i}]: {e}"))?;
            }
            Ok(())
        }
        (Value::Object(x), Value::Object(y)) => {
            if x.keys().ne(y.keys()) {
                return Err(format!(
                    "keys {:?} vs {:?}",
                    x.keys().collect::<Vec<_>>(),
                    y.keys().collect::<Vec<_>>()
                ));
            }
            for (k, p) in x {
                close(p, &y[k], tol).map_err(|e| format!(".{k}: {e}"))?;
            }
            Ok(())
        }
        _ if a == b => Ok(()),
        _ => Err(format!("{a} vs {b}")),
    }
}

/// Positions (in the bag's frame order) of the frames whose world message says `stop`.
fn stop_positions(worlds: &[evade_bag::JsonMessage]) -> Vec<usize> {
    worlds
        .iter()
        .enumerate()
        .filter(|(_, w)| w.value["decision"] == "stop")
        .map(|(i, _)| i)
        .collect()
}

#[test]
fn a_recorded_run_replays_to_the_same_world_and_the_same_stop() {
    let dir = std::env::temp_dir().join(format!("evade-live-replay-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let recorded = dir.join("run.mcap");
    let replayed = dir.join("replay.mcap");

    // The run of the scene-4 test: a first plan on a one-shot frame, a box placed on it.
    let BoxOnPath {
        truth,
        physical,
        script,
        first,
        goal,
    } = box_on_path();
    let mut rec_rig = common::rig(&physical);
    let mut cam = camera(&rec_rig, &truth, script, 15.0);
    let recorder = Recorder::start(&recorded, rec_rig.clock, RecordOptions::default()).unwrap();
    let outcome = run_observed(
        &mut rec_rig,
        &truth,
        &mut cam,
        goal,
        &test_config(),
        Some(first.clone()),
        Some(recorder.observer()),
    );
    drop(cam);
    let stats = recorder.finish().unwrap();
    assert_eq!(rec_rig.handle.controller().collisions(), 0);
    rec_rig.handle.stop();
    for e in &outcome.events {
        eprintln!("recorded {:.3} {:?}", e.t, e.kind);
    }
    eprintln!("recording: {stats:?}");
    assert_eq!(outcome.ending, Ending::GoalReached, "{:?}", outcome.events);
    let stops: Vec<u64> = outcome
        .events
        .iter()
        .filter_map(|e| match e.kind {
            EventKind::Stop { frame, .. } => Some(frame),
            _ => None,
        })
        .collect();
    assert!(!stops.is_empty(), "the box never stopped the arm");
    assert!(outcome.sent.len() >= 2, "no replan");
    // Everything the loop used is in the bag (the writer kept up).
    assert_eq!(stats.dropped_frames, 0, "{stats:?}");
    assert_eq!(stats.write_errors, 0, "{stats:?}");
    assert_eq!(stats.frames, outcome.counters.used);
    assert_eq!(stats.worlds, outcome.counters.used);
    assert_eq!(stats.trajectories, outcome.sent.len() as u64);

    // The bag: frames with joints at every frame, evade's topics.
    let bag = Bag::open(&recorded, &BagOptions::default()).unwrap();
    // The camera reads back exactly (intrinsics, and the pose through /tf_static).
    assert_eq!(bag.frame(0).unwrap().frame.camera, test_camera());
    assert_eq!(bag.frames().len() as u64, outcome.counters.used);
    assert!(bag.has_joints());
    let worlds = json_messages(&recorded, schema::OBSTACLES_TOPIC).unwrap();
    assert_eq!(worlds.len() as u64, outcome.counters.used);
    let recorded_frames: Vec<u64> = worlds
        .iter()
        .map(|w| w.value["frame"].as_u64().unwrap())
        .collect();
    let recorded_stops = stop_positions(&worlds);
    assert_eq!(
        recorded_stops
            .iter()
            .map(|&p| recorded_frames[p])
            .collect::<Vec<_>>(),
        stops,
        "the world messages' decisions are the loop's stops"
    );
    let events = json_messages(&recorded, schema::EVENTS_TOPIC).unwrap();
    let kinds: Vec<&str> = events
        .iter()
        .map(|e| e.value["kind"].as_str().unwrap())
        .collect();
    eprintln!("recorded events: {kinds:?}");
    for want in ["plan", "stop", "at_rest", "replan", "goal_reached"] {
        assert!(kinds.contains(&want), "no `{want}` event in {kinds:?}");
    }
    let stop_event = events.iter().find(|e| e.value["kind"] == "stop").unwrap();
    assert_eq!(stop_event.value["frame"].as_u64(), Some(stops[0]));
    let trajectories = json_messages(&recorded, schema::TRAJECTORY_TOPIC).unwrap();
    assert_eq!(
        trajectories[0].value["q"].as_array().unwrap().len(),
        first.0.q.len()
    );

    // The decision replay: every recorded frame perceived, fused and decided again on the
    // question the recorded watcher was asked (no arm): every decision, every stop included.
    let body = rec_rig.body.clone();
    let motion = evade_live::stages::MotionConfig::default();
    let perception = evade_vision::PerceptionConfig::default();
    let decisions = replay_decisions(
        &recorded,
        &truth,
        &body,
        motion.padding,
        &perception,
        &test_config(),
    )
    .unwrap();
    assert_eq!(decisions.frames.len(), worlds.len());
    let (recorded_stop_frames, replayed_stop_frames) = decisions.stops();
    assert_eq!(recorded_stop_frames, stops);
    assert_eq!(
        replayed_stop_frames, stops,
        "every recorded stop decided again"
    );
    for f in decisions.differing() {
        eprintln!("decision replay differs at frame {}: {f:?}", f.frame);
    }
    assert!(decisions.differing().is_empty());
    assert!(
        decisions
            .frames
            .iter()
            .any(|f| f.recorded == evade_live::latency::Decision::Clear),
        "no frame was watched clear"
    );
    // The world model taken again is the recorded one (speeds aside: see the replay's doc).
    for (k, (f, w)) in decisions.frames.iter().zip(&worlds).enumerate() {
        let ids: Vec<u64> = f.obstacles.iter().map(|o| o.id).collect();
        let recorded_ids: Vec<u64> = w.value["obstacles"]
            .as_array()
            .unwrap()
            .iter()
            .map(|o| o["track_id"].as_u64().unwrap())
            .collect();
        assert_eq!(ids, recorded_ids, "frame {k}: track ids");
    }
    // The replay is a real check: with a 25 cm margin constant the same frames decide
    // otherwise somewhere.
    let wide = evade_live::LiveConfig {
        margin: evade_live::watch::Margin {
            constant: 0.25,
            ..test_config().margin
        },
        ..test_config()
    };
    let other =
        replay_decisions(&recorded, &truth, &body, motion.padding, &perception, &wide).unwrap();
    assert!(
        !other.differing().is_empty(),
        "a 25 cm margin changed no decision"
    );

    // The replay: as fast as possible, a fresh controller, the same first path.
    let mut rig = common::rig(&physical);
    let source = BagSource::open(
        &recorded,
        &BagOptions::default(),
        Playback::AsFastAsPossible,
    )
    .unwrap();
    let mut source = OnLoopClock::new(source, rig.clock, Rebase::AtDelivery);
    let recorder = Recorder::start(&replayed, rig.clock, RecordOptions::default()).unwrap();
    let replay = run_observed(
        &mut rig,
        &truth,
        &mut source,
        goal,
        &test_config(),
        Some(first),
        Some(recorder.observer()),
    );
    drop(source);
    let replay_stats = recorder.finish().unwrap();
    let replay_collisions = rig.handle.controller().collisions();
    rig.handle.stop();
    for e in &replay.events {
        eprintln!("replayed {:.3} {:?}", e.t, e.kind);
    }
    eprintln!("replay recording: {replay_stats:?}");
    assert_eq!(replay_stats.dropped_frames, 0);

    // Every frame of the bag was used, in order, with its recorded joints.
    let again = json_messages(&replayed, schema::OBSTACLES_TOPIC).unwrap();
    assert_eq!(replay.counters.without_joints, 0, "{:?}", replay.counters);
    assert_eq!(replay.counters.out_of_order, 0, "{:?}", replay.counters);
    let first_stop = recorded_stops[0];
    assert!(
        again.len() > first_stop,
        "the replay ended after {} of {} frames, before the recorded stop at {first_stop}",
        again.len(),
        worlds.len()
    );
    // Each frame perceived at its recorded joints, and the world model after every frame
    // is the recorded one.
    let mut differ = Vec::new();
    for (k, (a, b)) in worlds.iter().zip(&again).enumerate() {
        assert_eq!(
            b.value["frame"].as_u64(),
            Some(k as u64),
            "replay frame order"
        );
        assert_eq!(a.value["joints"], b.value["joints"], "frame {k}: joints");
        if let Err(e) = close(
            &world_without_speeds(&a.value),
            &world_without_speeds(&b.value),
            1e-9,
        ) {
            eprintln!(
                "frame {k} (recorded index {}): the replayed world differs: {e}",
                recorded_frames[k]
            );
            differ.push(k);
        }
    }
    assert!(differ.is_empty(), "worlds differ at {differ:?}");
    // The first stop on the same frame; every earlier frame clear or idle in both.
    let replay_stops = stop_positions(&again);
    assert_eq!(
        replay_stops.first(),
        Some(&first_stop),
        "recorded stops at {recorded_stops:?}, replayed at {replay_stops:?}"
    );
    // The same kind of reaction: stop, rest, replan; then the frames run out (see the doc).
    let replay_kinds: Vec<&str> = json_messages(&replayed, schema::EVENTS_TOPIC)
        .unwrap()
        .into_iter()
        .map(|e| match e.value["kind"].as_str() {
            Some("stop") => "stop",
            Some("at_rest") => "at_rest",
            Some("replan") => "replan",
            Some("plan") => "plan",
            Some("goal_reached") => "goal_reached",
            Some("gave_up") => "gave_up",
            _ => "other",
        })
        .collect();
    eprintln!("replayed events: {replay_kinds:?}");
    let order = |kinds: &[&str]| -> Vec<String> {
        let mut v: Vec<String> = Vec::new();
        for k in kinds {
            if ["plan", "stop", "at_rest", "replan"].contains(k) && v.last().is_none_or(|l| l != k)
            {
                v.push((*k).to_string());
            }
        }
        v.truncate(4);
        v
    };
    assert_eq!(order(&kinds), ["plan", "stop", "at_rest", "replan"]);
    assert_eq!(order(&replay_kinds), order(&kinds));
    match &replay.ending {
        Ending::GoalReached | Ending::GaveUp(GiveUp::CameraEnded) => {}
        other => panic!("the replay ended {other:?}"),
    }
    assert_eq!(replay_collisions, 0);
    let _ = std::fs::remove_dir_all(&dir);
}
