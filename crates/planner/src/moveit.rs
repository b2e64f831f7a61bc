//! MoveIt `moveit_msgs/MotionPlanRequest` in its YAML form (as `rostopic echo` / `ros2 topic
//! echo` print it): the start `joint_state` and joint-space goals (`goal_constraints[]
//! .joint_constraints`). The scene side (`PlanningScene`) is `evade_geometry::moveit`.
//!
//! Read: `start_state.joint_state.{name, position}` (optional: without it the caller's start
//! is used), every `goal_constraints[i]` with `joint_constraints` as one alternative goal (any
//! of them solves the request, as in MoveIt), `allowed_planning_time`,
//! `max_velocity_scaling_factor`, `max_acceleration_scaling_factor`, `group_name`. The
//! document may also be wrapped in `request:` or `motion_plan_request:`. Joints not in the
//! arm (gripper fingers) are ignored; each goal must constrain all six arm joints. Joint
//! tolerances are read and checked but the planner aims at the exact position (inside every
//! tolerance). Position/orientation constraints are not supported and are reported as errors
//! rather than silently dropped. Other MoveIt fields are ignored.

use evade_kinematics::Joints;
use saphyr::{LoadableYamlNode, Scalar, Yaml};

use crate::PlanError;

pub use evade_kinematics::UR_JOINT_NAMES;

/// The parts of a `MotionPlanRequest` evade plans.
#[derive(Clone, Debug, PartialEq)]
pub struct MotionPlanRequest {
    /// `start_state.joint_state`, in arm joint order; `None` when the request has none.
    pub start: Option<Joints>,
    /// One joint goal per `goal_constraints` entry, in arm joint order.
    pub goals: Vec<Joints>,
    /// `allowed_planning_time`, seconds.
    pub allowed_planning_time: Option<f64>,
    /// `max_velocity_scaling_factor`.
    pub max_velocity_scaling_factor: Option<f64>,
    /// `max_acceleration_scaling_factor`.
    pub max_acceleration_scaling_factor: Option<f64>,
    /// `group_name`.
    pub group_name: Option<String>,
}

/// Reads a request file; `joint_names` are the arm's six joint names, base first.
pub fn read_motion_plan_request(
    path: &std::path::Path,
    joint_names: &[String; 6],
) -> Result<MotionPlanRequest, PlanError> {
    let bytes = std::fs::read(path).map_err(|e| PlanError::MoveitRequest {
        source_name: path.display().to_string(),
        message: format!("cannot read: {e}"),
    })?;
    parse_motion_plan_request(&bytes, joint_names).map_err(|e| match e {
        PlanError::MoveitRequest { message, .. } => PlanError::MoveitRequest {
            source_name: path.display().to_string(),
            message,
        },
        other => other,
    })
}

/// Fuzz entry point: parses `bytes` as a request for a UR arm; never panics.
pub fn fuzz_motion_plan_request(bytes: &[u8]) {
    let names = UR_JOINT_NAMES.map(String::from);
    let _ = parse_motion_plan_request(bytes, &names);
}

fn err(message: impl Into<String>) -> PlanError {
    PlanError::MoveitRequest {
        source_name: "<bytes>".to_string(),
        message: message.into(),
    }
}

/// A YAML node (`saphyr`'s borrowed tree over the input text).
type Value<'a> = Yaml<'a>;

fn get<'a, 'i>(v: &'a Value<'i>, key: &str) -> Option<&'a Value<'i>> {
    v.as_mapping_get(key)
}

fn number(v: &Value, what: &str) -> Result<f64, PlanError> {
    let x = v
        .as_floating_point()
        .or_else(|| v.as_integer().map(|i| i as f64))
        .ok_or_else(|| err(format!("{what} is not a number: {}", short(v))))?;
    if !x.is_finite() {
        return Err(err(format!("{what} = {x} is not finite")));
    }
    Ok(x)
}

fn short(v: &Value) -> String {
    let s = match v {
        Yaml::Value(Scalar::Null) => "null".to_string(),
        Yaml::Value(Scalar::Boolean(b)) => b.to_string(),
        Yaml::Value(Scalar::Integer(i)) => i.to_string(),
        Yaml::Value(Scalar::FloatingPoint(x)) => x.to_string(),
        Yaml::Value(Scalar::String(s)) => format!("\"{s}\""),
        Yaml::Sequence(s) => format!("a list of {}", s.len()),
        Yaml::Mapping(_) => "a mapping".to_string(),
        Yaml::Tagged(tag, _) => format!("a value tagged `{tag}`"),
        Yaml::Representation(s, ..) => format!("`{s}`"),
        Yaml::Alias(_) | Yaml::BadValue => "an unresolved value".to_string(),
    };
    if s.chars().count() > 60 {
        format!("{}…", s.chars().take(60).collect::<String>())
    } else {
        s
    }
}

fn optional_number(v: &Value, key: &str) -> Result<Option<f64>, PlanError> {
    match get(v, key) {
        None | Some(Yaml::Value(Scalar::Null)) => Ok(None),
        Some(x) => number(x, key).map(Some),
    }
}

/// Parses a request from YAML bytes; `joint_names` are the arm's six joint names.
pub fn parse_motion_plan_request(
    bytes: &[u8],
    joint_names: &[String; 6],
) -> Result<MotionPlanRequest, PlanError> {
    let text = std::str::from_utf8(bytes).map_err(|e| err(format!("not UTF-8: {e}")))?;
    let docs = Yaml::load_from_str(text).map_err(|e| err(format!("not YAML: {e}")))?;
    if docs.len() > 1 {
        return Err(err(format!(
            "{} YAML documents, expected one MotionPlanRequest",
            docs.len()
        )));
    }
    let doc = docs.into_iter().next().unwrap_or(Yaml::Value(Scalar::Null));
    if !doc.is_mapping() {
        return Err(err("expected a mapping (a MotionPlanRequest)"));
    }
    let req = get(&doc, "motion_plan_request")
        .or_else(|| get(&doc, "request"))
        .unwrap_or(&doc);
    let start = match get(req, "start_state").and_then(|s| get(s, "joint_state")) {
        None | Some(Yaml::Value(Scalar::Null)) => None,
        Some(js) => {
            let names = get(js, "name")
                .and_then(Value::as_sequence)
                .ok_or_else(|| err("start_state.joint_state.name is missing or not a list"))?;
            let positions = get(js, "position")
                .and_then(Value::as_sequence)
                .ok_or_else(|| err("start_state.joint_state.position is missing or not a list"))?;
            if names.len() != positions.len() {
                return Err(err(format!(
                    "start_state.joint_state has {} names but {} positions",
                    names.len(),
                    positions.len()
                )));
            }
            let mut q: [Option<f64>; 6] = [None; 6];
            for (n, p) in names.iter().zip(positions) {
                let n = n
                    .as_str()
                    .ok_or_else(|| err(format!("joint name {} is not a string", short(n))))?;
                if let Some(i) = joint_names.iter().position(|j| j == n) {
                    q[i] = Some(number(p, &format!("start position of `{n}`"))?);
                }
            }
            let mut out = [0.0; 6];
            for i in 0..6 {
                out[i] = q[i].ok_or_else(|| {
                    err(format!(
                        "start_state.joint_state lacks arm joint `{}`",
                        joint_names[i]
                    ))
                })?;
            }
            Some(out)
        }
    };
    let constraints = get(req, "goal_constraints")
        .and_then(Value::as_sequence)
        .ok_or_else(|| err("goal_constraints is missing or not a list"))?;
    if constraints.is_empty() {
        return Err(err("goal_constraints is empty"));
    }
    let mut goals = Vec::with_capacity(constraints.len());
    for (k, c) in constraints.iter().enumerate() {
        for unsupported in [
            "position_constraints",
            "orientation_constraints",
            "visibility_constraints",
        ] {
            if get(c, unsupported)
                .and_then(Value::as_sequence)
                .is_some_and(|s| !s.is_empty())
            {
                return Err(err(format!(
                    "goal_constraints[{k}].{unsupported} is not supported (use joint_constraints, or `evade plan --goal-pose`)"
                )));
            }
        }
        let jc = get(c, "joint_constraints")
            .and_then(Value::as_sequence)
            .ok_or_else(|| {
                err(format!(
                    "goal_constraints[{k}].joint_constraints is missing or not a list"
                ))
            })?;
        let mut q: [Option<f64>; 6] = [None; 6];
        for (m, j) in jc.iter().enumerate() {
            let where_ = format!("goal_constraints[{k}].joint_constraints[{m}]");
            let name = get(j, "joint_name")
                .and_then(Value::as_str)
                .ok_or_else(|| err(format!("{where_}.joint_name is missing or not a string")))?;
            let position = number(
                get(j, "position").ok_or_else(|| err(format!("{where_}.position is missing")))?,
                &format!("{where_}.position"),
            )?;
            for tol in ["tolerance_above", "tolerance_below"] {
                if let Some(t) = get(j, tol) {
                    let t = number(t, &format!("{where_}.{tol}"))?;
                    if t < 0.0 {
                        return Err(err(format!("{where_}.{tol} = {t} is negative")));
                    }
                }
            }
            if let Some(i) = joint_names.iter().position(|n| n == name) {
                q[i] = Some(position);
            }
        }
        let mut out = [0.0; 6];
        for i in 0..6 {
            out[i] = q[i].ok_or_else(|| {
                err(format!(
                    "goal_constraints[{k}] does not constrain arm joint `{}`",
                    joint_names[i]
                ))
            })?;
        }
        goals.push(out);
    }
    let allowed_planning_time = optional_number(req, "allowed_planning_time")?;
    if let Some(t) = allowed_planning_time
        && t < 0.0
    {
        return Err(err(format!("allowed_planning_time = {t} is negative")));
    }
    let max_velocity_scaling_factor = optional_number(req, "max_velocity_scaling_factor")?;
    let max_acceleration_scaling_factor = optional_number(req, "max_acceleration_scaling_factor")?;
    for (key, v) in [
        ("max_velocity_scaling_factor", max_velocity_scaling_factor),
        (
            "max_acceleration_scaling_factor",
            max_acceleration_scaling_factor,
        ),
    ] {
        if let Some(v) = v
            && !(0.0..=1.0).contains(&v)
        {
            return Err(err(format!("{key} = {v} is outside [0, 1]")));
        }
    }
    let group_name = get(req, "group_name")
        .and_then(Value::as_str)
        .map(str::to_string);
    Ok(MotionPlanRequest {
        start,
        goals,
        allowed_planning_time,
        max_velocity_scaling_factor,
        max_acceleration_scaling_factor,
        group_name,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn names() -> [String; 6] {
        UR_JOINT_NAMES.map(String::from)
    }

    const EXAMPLE: &str = r#"
group_name: manipulator
allowed_planning_time: 1.5
max_velocity_scaling_factor: 0.5
start_state:
  joint_state:
    name: [shoulder_pan_joint, shoulder_lift_joint, elbow_joint, wrist_1_joint, wrist_2_joint, wrist_3_joint, finger_joint]
    position: [0.1, -1.2, 1.0, -1.4, -1.57, 0.0, 0.3]
goal_constraints:
  - joint_constraints:
      - {joint_name: wrist_3_joint, position: 0.5, tolerance_above: 0.01, tolerance_below: 0.01, weight: 1.0}
      - {joint_name: shoulder_pan_joint, position: 1.0}
      - {joint_name: shoulder_lift_joint, position: -1.0}
      - {joint_name: elbow_joint, position: 0.8}
      - {joint_name: wrist_1_joint, position: -1.2}
      - {joint_name: wrist_2_joint, position: -1.57}
"#;

    #[test]
    fn reads_example() {
        let r = parse_motion_plan_request(EXAMPLE.as_bytes(), &names()).unwrap();
        assert_eq!(r.start, Some([0.1, -1.2, 1.0, -1.4, -1.57, 0.0]));
        assert_eq!(r.goals, vec![[1.0, -1.0, 0.8, -1.2, -1.57, 0.5]]);
        assert_eq!(r.allowed_planning_time, Some(1.5));
        assert_eq!(r.max_velocity_scaling_factor, Some(0.5));
        assert_eq!(r.group_name.as_deref(), Some("manipulator"));
    }

    fn check(input: &str, expected_error: &str) {
        let e = parse_motion_plan_request(input.as_bytes(), &names()).unwrap_err();
        let msg = e.to_string();
        assert!(
            msg.contains(expected_error),
            "`{msg}` lacks `{expected_error}`"
        );
    }

    #[test]
    fn bad_requests_name_the_problem() {
        check("[1, 2]", "expected a mapping");
        check("a: [", "not YAML");
        check("start_state: {}", "goal_constraints is missing");
        check("goal_constraints: []", "goal_constraints is empty");
        check(
            &EXAMPLE.replace(
                "{joint_name: elbow_joint, position: 0.8}",
                "{joint_name: elbow_joint}",
            ),
            "joint_constraints[3].position is missing",
        );
        check(
            &EXAMPLE.replace(
                "{joint_name: elbow_joint, position: 0.8}",
                "{joint_name: other, position: 0.8}",
            ),
            "does not constrain arm joint `elbow_joint`",
        );
        check(
            &EXAMPLE.replace("0.1, -1.2, 1.0, -1.4, -1.57, 0.0, 0.3", "0.1, -1.2"),
            "7 names but 2 positions",
        );
        check(
            &EXAMPLE.replace(
                "max_velocity_scaling_factor: 0.5",
                "max_velocity_scaling_factor: 3",
            ),
            "outside [0, 1]",
        );
        check(
            &EXAMPLE.replace("position: 0.5,", "position: .nan,"),
            "is not finite",
        );
        check(
            &EXAMPLE.replace(
                "  - joint_constraints:",
                "  - position_constraints: [{link_name: tool0}]\n    joint_constraints:",
            ),
            "position_constraints is not supported",
        );
    }

    /// MotionBenchMaker UR5 `box` request 1 as robowflex writes it (keys in any order,
    /// gripper joints in the start state, zero scaling factors), read unchanged.
    #[test]
    #[allow(clippy::approx_constant)] // the file's own numbers (1.5707, 3.14), not π/2 and π
    fn reads_motionbenchmaker_request() {
        let path = std::path::Path::new(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../geometry/tests/data/motionbenchmaker/box_ur5/request0001.yaml"
        ));
        let r = read_motion_plan_request(path, &names()).unwrap();
        assert_eq!(r.start, Some([1.57, -1.5707, 0.0, -1.5707, -1.57, 3.14]));
        assert_eq!(
            r.goals,
            vec![[
                -0.5967475061264721,
                -0.7665678720674942,
                1.373208815745217,
                -2.184912337240673,
                -1.563569777871108,
                0.1145459363691259
            ]]
        );
        assert_eq!(r.allowed_planning_time, Some(60.0));
        assert_eq!(r.max_velocity_scaling_factor, Some(0.0));
        assert_eq!(r.group_name.as_deref(), Some("manipulator"));
    }

    #[test]
    fn fuzz_smoke() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand::rngs::StdRng::seed_from_u64(3);
        let base = EXAMPLE.as_bytes();
        for _ in 0..3000 {
            let mut bytes = base.to_vec();
            match rng.random_range(0..3) {
                0 => bytes.truncate(rng.random_range(0..base.len())),
                1 => {
                    for _ in 0..rng.random_range(1..8) {
                        let i = rng.random_range(0..bytes.len());
                        bytes[i] = rng.random();
                    }
                }
                _ => {
                    bytes = (0..rng.random_range(0..64)).map(|_| rng.random()).collect();
                }
            }
            fuzz_motion_plan_request(&bytes);
        }
    }
}
