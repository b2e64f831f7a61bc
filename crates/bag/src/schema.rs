//! evade's own topics in a recorded bag: JSON messages (MCAP message encoding `json`) whose
//! schemas (encoding `jsonschema`) are written into the file, so Foxglove shows their fields
//! and any MCAP reader can check them — or, with
//! [`EvadeEncoding::RosString`](crate::EvadeEncoding::RosString), the same JSON text in a
//! `std_msgs/msg/String` for tools that read only CDR (rosbags, `ros2 bag play`).
//!
//! | topic | schema name | message |
//! | --- | --- | --- |
//! | `/evade/obstacles` | `evade/Obstacles` | evade-vision's `obstacles.json` object: `{"obstacles": [...]}` in the robot base frame; a recorded live run adds `frame` (the frame's index), `joints` (those it was perceived at), `decision` (`idle`: no motion, `clear`: the rest of the path certified free, `stop`: a stop was sent), `watched` (what the watcher checked: the path's position among `/evade/trajectory`, the joints it checked from, the horizon `T`; absent when idle) and, per obstacle, `track_id` and `speed` (m/s) of the world model |
//! | `/evade/trajectory` | `evade/Trajectory` | evade-planner's `Trajectory`: `{"t": [s], "q": [[rad; 6]], "qd": [[rad/s; 6]]}`, `t` from the start of the motion; a recorded live run adds `waypoints` (the path's, rad) |
//! | `/evade/events` | `evade/RunEvent` | [`RunEvent`](crate::RunEvent): `{"kind": "first_seen"\|"plan"\|"plan_failed"\|"stop"\|"at_rest"\|"look"\|"replan"\|"goal_reached"\|"gave_up"\|"failed", "reason": "…", "joints": [rad; 6]?, "frame": index?}` |
//!
//! Each message is logged at the time it refers to (the frame's stamp for obstacles, the time
//! the plan was sent for trajectories, the time of the event).

/// Topic of the obstacles.
pub const OBSTACLES_TOPIC: &str = "/evade/obstacles";
/// Schema name of the obstacles.
pub const OBSTACLES_NAME: &str = "evade/Obstacles";
/// Topic of the planned trajectories.
pub const TRAJECTORY_TOPIC: &str = "/evade/trajectory";
/// Schema name of the trajectories.
pub const TRAJECTORY_NAME: &str = "evade/Trajectory";
/// Topic of the run events.
pub const EVENTS_TOPIC: &str = "/evade/events";
/// Schema name of the run events.
pub const EVENT_NAME: &str = "evade/RunEvent";

/// JSON Schema of `/evade/obstacles`.
pub const OBSTACLES: &str = r#"{
  "$schema": "https://json-schema.org/draft/2020-12/schema",
  "title": "evade/Obstacles",
  "description": "Obstacles perceived in one frame, robot base frame, metres and radians",
  "type": "object",
  "required": ["obstacles"],
  "properties": {
    "frame": {"type": "integer", "minimum": 0, "description": "index of the frame (a recorded live run)"},
    "joints": {"type": "array", "items": {"type": "number"}, "minItems": 6, "maxItems": 6, "description": "the joints the frame was perceived at, rad (a recorded live run)"},
    "decision": {"type": "string", "enum": ["idle", "clear", "stop"], "description": "the watcher's decision on this frame (a recorded live run)"},
    "watched": {"type": "object", "required": ["path", "q", "horizon"], "description": "what the watcher checked on this frame, absent when idle (a recorded live run; evade_live::replay decides again from it)", "properties": {"path": {"type": "integer", "minimum": 0, "description": "the executing path: its position among the /evade/trajectory messages"}, "q": {"type": "array", "items": {"type": "number"}, "minItems": 6, "maxItems": 6, "description": "the arm's newest joints when the decision was taken, rad"}, "horizon": {"type": "number", "minimum": 0, "description": "the margin's horizon T, s"}}},
    "obstacles": {
      "type": "array",
      "items": {
        "type": "object",
        "required": ["label", "shape", "center", "rpy", "points", "confidence"],
        "properties": {
          "label": {"type": "string", "enum": ["obj1", "obj2", "unknown"]},
          "shape": {"type": "string", "enum": ["cylinder", "box", "sphere", "voxels"]},
          "center": {"type": "array", "items": {"type": "number"}, "minItems": 3, "maxItems": 3},
          "rpy": {"type": "array", "items": {"type": "number"}, "minItems": 3, "maxItems": 3},
          "radius": {"type": "number"},
          "height": {"type": "number"},
          "size": {"type": "array", "items": {"type": "number"}, "minItems": 3, "maxItems": 3},
          "voxel_size": {"type": "number"},
          "centers": {"type": "array", "items": {"type": "array", "items": {"type": "number"}, "minItems": 3, "maxItems": 3}},
          "points": {"type": "integer", "minimum": 0},
          "confidence": {"type": "number", "minimum": 0, "maximum": 1},
          "track_id": {"type": "integer", "minimum": 0, "description": "world-model track id"},
          "speed": {"type": "number", "minimum": 0, "description": "tracked speed of the centre, m/s"}
        }
      }
    }
  }
}"#;

/// JSON Schema of `/evade/trajectory`.
pub const TRAJECTORY: &str = r#"{
  "$schema": "https://json-schema.org/draft/2020-12/schema",
  "title": "evade/Trajectory",
  "description": "A validated joint trajectory sampled at a fixed rate: t seconds from its start, q radians, qd rad/s, joints base first",
  "type": "object",
  "required": ["t", "q", "qd"],
  "properties": {
    "t": {"type": "array", "items": {"type": "number"}},
    "q": {"type": "array", "items": {"type": "array", "items": {"type": "number"}, "minItems": 6, "maxItems": 6}},
    "qd": {"type": "array", "items": {"type": "array", "items": {"type": "number"}, "minItems": 6, "maxItems": 6}},
    "waypoints": {"type": "array", "items": {"type": "array", "items": {"type": "number"}, "minItems": 6, "maxItems": 6}}
  }
}"#;

/// JSON Schema of `/evade/events`.
pub const EVENT: &str = r#"{
  "$schema": "https://json-schema.org/draft/2020-12/schema",
  "title": "evade/RunEvent",
  "description": "Something the live loop saw or decided: a first sighting, a plan, a stop, rest, a replan, the goal reached, a give-up, a failure",
  "type": "object",
  "required": ["kind", "reason"],
  "properties": {
    "kind": {"type": "string", "enum": ["first_seen", "plan", "plan_failed", "stop", "at_rest", "look", "replan", "goal_reached", "gave_up", "failed"]},
    "reason": {"type": "string"},
    "joints": {"type": "array", "items": {"type": "number"}, "minItems": 6, "maxItems": 6},
    "frame": {"type": "integer", "minimum": 0, "description": "index of the frame that decided it"}
  }
}"#;

#[cfg(test)]
mod tests {
    #[test]
    fn schemas_are_json() {
        for s in [super::OBSTACLES, super::TRAJECTORY, super::EVENT] {
            let v: serde_json::Value = serde_json::from_str(s).unwrap();
            assert_eq!(v["type"], "object");
        }
    }

    /// Every kind of event serialises to a name the schema lists, and the schema lists no
    /// other.
    #[test]
    fn the_event_schema_lists_every_kind() {
        use crate::RunEventKind::*;
        let kinds = [
            FirstSeen,
            Plan,
            PlanFailed,
            Stop,
            AtRest,
            Look,
            Replan,
            GoalReached,
            GaveUp,
            Failed,
        ];
        let v: serde_json::Value = serde_json::from_str(super::EVENT).unwrap();
        let listed: Vec<&str> = v["properties"]["kind"]["enum"]
            .as_array()
            .unwrap()
            .iter()
            .map(|k| k.as_str().unwrap())
            .collect();
        let names: Vec<String> = kinds
            .iter()
            .map(|k| {
                serde_json::to_value(k)
                    .unwrap()
                    .as_str()
                    .unwrap()
                    .to_string()
            })
            .collect();
        assert_eq!(listed, names);
    }
}
