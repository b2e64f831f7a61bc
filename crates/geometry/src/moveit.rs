//! MoveIt `PlanningScene` YAML (as `moveit_msgs/PlanningScene` is dumped to YAML by MoveIt,
//! robowflex and MotionBenchMaker) → scene objects and allowed contacts.
//!
//! Read: `world.collision_objects[]` with `id`, `header.frame_id`, an optional object `pose`,
//! `primitives[]` (`type` as the message constant — 1 box, 2 sphere, 3 cylinder, 5 capsule
//! is not in MoveIt and is refused — or its name `box`/`sphere`/`cylinder`) with `dimensions`
//! (box `[x, y, z]`, sphere `[radius]`, cylinder `[height, radius]`) and `primitive_poses[]`;
//! each primitive's pose is `object pose × primitive pose`. Positions are `{x, y, z}` maps or
//! `[x, y, z]` lists, orientations `{x, y, z, w}` or `[x, y, z, w]` (quaternions must be unit).
//! An object with several primitives becomes objects `id/0`, `id/1`, ….
//! `allowed_collision_matrix` (`entry_names`, `entry_values` as rows of booleans — the
//! robowflex/MotionBenchMaker form — or as `- enabled: […]` entries — the `ros2 topic echo`
//! form —, and `default_entry_names`/`default_entry_values`) becomes link–object allowed
//! contacts.
//! Other keys (robot state, colours, padding, …) are ignored. Meshes, planes, octomaps and
//! cones are errors naming the object.

use std::path::Path;

use evade_kinematics::Pose;
use glam::DVec3;
use saphyr::{LoadableYamlNode, Scalar, Yaml};

use crate::shape::{Object, Shape};
use crate::{GeometryError, RobotSpec, Scene};

/// One collision primitive of a MoveIt scene, in the frame its header names.
#[derive(Clone, Debug, PartialEq)]
pub struct MoveitObject {
    /// The object (`id`, or `id/k` for the k-th of several primitives).
    pub object: Object,
    /// The collision object's id.
    pub id: String,
    /// `header.frame_id` (`""` when absent).
    pub frame_id: String,
}

/// What evade reads from a MoveIt `PlanningScene`.
#[derive(Clone, Debug, PartialEq)]
pub struct PlanningScene {
    /// `name`.
    pub name: String,
    /// Collision primitives with their frames.
    pub objects: Vec<MoveitObject>,
    /// Pairs of names (links or object ids) allowed to touch, from the ACM entries.
    pub allowed_pairs: Vec<(String, String)>,
    /// Names allowed to touch everything (`default_entry_values` true).
    pub allowed_always: Vec<String>,
}

fn invalid(path: &str, key: impl Into<String>, message: impl Into<String>) -> GeometryError {
    GeometryError::Invalid {
        path: path.to_string(),
        key: key.into(),
        message: message.into(),
    }
}

/// A YAML node (`saphyr`'s borrowed tree over the input text).
type Value<'a> = Yaml<'a>;

/// `v[key]` when `v` is a mapping with that key.
fn get<'a, 'i>(v: &'a Value<'i>, key: &str) -> Option<&'a Value<'i>> {
    v.as_mapping_get(key)
}

/// A number: YAML integers and floats (`.nan`, `.inf` included; callers check finiteness).
fn as_f64(v: &Value) -> Option<f64> {
    v.as_floating_point()
        .or_else(|| v.as_integer().map(|i| i as f64))
}

/// A short description of a node for error messages: the scalar as written, or its kind.
fn describe(v: &Value) -> String {
    match v {
        Yaml::Value(Scalar::Null) => "null".to_string(),
        Yaml::Value(Scalar::Boolean(b)) => b.to_string(),
        Yaml::Value(Scalar::Integer(i)) => i.to_string(),
        Yaml::Value(Scalar::FloatingPoint(x)) => x.to_string(),
        Yaml::Value(Scalar::String(s)) => {
            let t: String = s.chars().take(40).collect();
            if t.len() < s.len() {
                format!("\"{t}…\"")
            } else {
                format!("\"{t}\"")
            }
        }
        Yaml::Sequence(s) => format!("a list of {}", s.len()),
        Yaml::Mapping(_) => "a mapping".to_string(),
        Yaml::Tagged(tag, _) => format!("a value tagged `{tag}`"),
        Yaml::Representation(s, ..) => format!("`{s}`"),
        Yaml::Alias(_) | Yaml::BadValue => "an unresolved value".to_string(),
    }
}

fn number(path: &str, key: &str, v: &Value) -> Result<f64, GeometryError> {
    match as_f64(v) {
        Some(x) if x.is_finite() => Ok(x),
        _ => Err(invalid(
            path,
            key,
            format!("{} is not a finite number", describe(v)),
        )),
    }
}

fn vector<const N: usize>(
    path: &str,
    key: &str,
    v: Option<&Value>,
    names: [&str; N],
    default: [f64; N],
) -> Result<[f64; N], GeometryError> {
    let Some(v) = v else {
        return Ok(default);
    };
    let mut out = default;
    match v {
        Yaml::Sequence(s) => {
            if s.len() != N {
                return Err(invalid(
                    path,
                    key,
                    format!("has {} values, expected {N}", s.len()),
                ));
            }
            for (i, x) in s.iter().enumerate() {
                out[i] = number(path, &format!("{key}[{i}]"), x)?;
            }
        }
        Yaml::Mapping(m) => {
            for (k, x) in m {
                let kname = k.as_str().unwrap_or("");
                match names.iter().position(|n| *n == kname) {
                    Some(i) => out[i] = number(path, &format!("{key}.{kname}"), x)?,
                    None => {
                        return Err(invalid(path, format!("{key}.{kname}"), "unknown key"));
                    }
                }
            }
        }
        Yaml::Value(Scalar::Null) => {}
        other => {
            return Err(invalid(
                path,
                key,
                format!("{} is not a vector", describe(other)),
            ));
        }
    }
    Ok(out)
}

fn pose_of(path: &str, key: &str, v: Option<&Value>) -> Result<Pose, GeometryError> {
    let Some(v) = v.filter(|v| !v.is_null()) else {
        return Ok(Pose::IDENTITY);
    };
    let position = vector(
        path,
        &format!("{key}.position"),
        get(v, "position"),
        ["x", "y", "z"],
        [0.0; 3],
    )?;
    let q = vector(
        path,
        &format!("{key}.orientation"),
        get(v, "orientation"),
        ["x", "y", "z", "w"],
        [0.0, 0.0, 0.0, 1.0],
    )?;
    Pose::from_quaternion(position, q)
        .map_err(|e| invalid(path, format!("{key}.orientation"), format!("{q:?}: {e}")))
}

impl PlanningScene {
    /// Parses YAML text; `path` names it in errors.
    pub fn parse(text: &str, path: &str) -> Result<PlanningScene, GeometryError> {
        let docs = Yaml::load_from_str(text).map_err(|e| GeometryError::Parse {
            path: path.to_string(),
            message: e.to_string(),
        })?;
        if docs.len() > 1 {
            return Err(GeometryError::Parse {
                path: path.to_string(),
                message: format!("{} YAML documents, expected one PlanningScene", docs.len()),
            });
        }
        let doc = docs.into_iter().next().unwrap_or(Yaml::Value(Scalar::Null));
        if !doc.is_mapping() {
            return Err(invalid(path, "<root>", "a PlanningScene is a mapping"));
        }
        let name = get(&doc, "name")
            .and_then(Value::as_str)
            .unwrap_or("")
            .to_string();
        let mut objects = Vec::new();
        let list = get(&doc, "world")
            .and_then(|w| get(w, "collision_objects"))
            .and_then(Value::as_sequence)
            .cloned()
            .unwrap_or_default();
        for (i, co) in list.iter().enumerate() {
            let key = format!("world.collision_objects[{i}]");
            let id = get(co, "id")
                .and_then(Value::as_str)
                .filter(|s| !s.is_empty())
                .ok_or_else(|| invalid(path, format!("{key}.id"), "missing or empty"))?
                .to_string();
            let key = format!("{key} (`{id}`)");
            for unsupported in ["meshes", "planes"] {
                if get(co, unsupported)
                    .and_then(Value::as_sequence)
                    .is_some_and(|s| !s.is_empty())
                {
                    return Err(invalid(
                        path,
                        format!("{key}.{unsupported}"),
                        "not supported (only box, sphere and cylinder primitives)",
                    ));
                }
            }
            let frame_id = get(co, "header")
                .and_then(|h| get(h, "frame_id"))
                .and_then(Value::as_str)
                .unwrap_or("")
                .trim_start_matches('/')
                .to_string();
            let object_pose = pose_of(path, &format!("{key}.pose"), get(co, "pose"))?;
            let prims = get(co, "primitives")
                .and_then(Value::as_sequence)
                .cloned()
                .unwrap_or_default();
            let poses = get(co, "primitive_poses")
                .and_then(Value::as_sequence)
                .cloned()
                .unwrap_or_default();
            if prims.len() != poses.len() {
                return Err(invalid(
                    path,
                    format!("{key}.primitive_poses"),
                    format!("{} poses for {} primitives", poses.len(), prims.len()),
                ));
            }
            for (k, (p, pp)) in prims.iter().zip(&poses).enumerate() {
                let pkey = format!("{key}.primitives[{k}]");
                let kind = match get(p, "type") {
                    Some(Yaml::Value(Scalar::Integer(n))) => match n {
                        1 => "box",
                        2 => "sphere",
                        3 => "cylinder",
                        4 => "cone",
                        _ => "unknown",
                    }
                    .to_string(),
                    Some(Yaml::Value(Scalar::String(s))) => s.to_ascii_lowercase(),
                    other => {
                        return Err(invalid(
                            path,
                            format!("{pkey}.type"),
                            format!(
                                "{} is not a primitive type",
                                other.map_or("nothing".to_string(), describe)
                            ),
                        ));
                    }
                };
                let dims: Vec<f64> = get(p, "dimensions")
                    .and_then(Value::as_sequence)
                    .ok_or_else(|| invalid(path, format!("{pkey}.dimensions"), "missing"))?
                    .iter()
                    .enumerate()
                    .map(|(j, v)| number(path, &format!("{pkey}.dimensions[{j}]"), v))
                    .collect::<Result<_, _>>()?;
                let want = |n: usize| -> Result<(), GeometryError> {
                    if dims.len() == n {
                        Ok(())
                    } else {
                        Err(invalid(
                            path,
                            format!("{pkey}.dimensions"),
                            format!("{dims:?}: a {kind} has {n} dimensions"),
                        ))
                    }
                };
                let shape = match kind.as_str() {
                    "box" => {
                        want(3)?;
                        Shape::Box {
                            size: DVec3::new(dims[0], dims[1], dims[2]),
                        }
                    }
                    "sphere" => {
                        want(1)?;
                        Shape::Sphere { radius: dims[0] }
                    }
                    "cylinder" => {
                        want(2)?;
                        Shape::Cylinder {
                            height: dims[0],
                            radius: dims[1],
                        }
                    }
                    other => {
                        return Err(invalid(
                            path,
                            format!("{pkey}.type"),
                            format!("`{other}` is not supported (box, sphere, cylinder)"),
                        ));
                    }
                };
                shape
                    .validate()
                    .map_err(|(sk, m)| invalid(path, format!("{pkey}.{sk}"), m))?;
                let pose =
                    object_pose * pose_of(path, &format!("{key}.primitive_poses[{k}]"), Some(pp))?;
                let name = if prims.len() == 1 {
                    id.clone()
                } else {
                    format!("{id}/{k}")
                };
                objects.push(MoveitObject {
                    object: Object::new(name, shape, pose),
                    id: id.clone(),
                    frame_id: frame_id.clone(),
                });
            }
        }
        let (allowed_pairs, allowed_always) =
            read_acm(path, get(&doc, "allowed_collision_matrix"))?;
        Ok(PlanningScene {
            name,
            objects,
            allowed_pairs,
            allowed_always,
        })
    }

    /// A [`Scene`] for `robot`: objects moved into the robot base frame (frames named like
    /// the body's base frame are the base frame; `world` or an empty frame is the world,
    /// placed by `robot.base_pose`), and the ACM's link–object entries as allowed contacts
    /// (entries naming links without geometry, or two objects, are dropped).
    pub fn to_scene(&self, robot: RobotSpec) -> Result<Scene, GeometryError> {
        let body = robot.body()?;
        let base_frame = body.base_frame_name().to_string();
        let base_from_world = robot.base_pose.inverse();
        let mut objects = Vec::new();
        for mo in &self.objects {
            let mut o = mo.object.clone();
            if mo.frame_id == base_frame {
            } else if mo.frame_id.is_empty() || mo.frame_id == "world" {
                o.pose = base_from_world * o.pose;
            } else {
                return Err(invalid(
                    &self.name,
                    format!("object `{}` header.frame_id", mo.id),
                    format!(
                        "`{}`: objects must be given in `world` or in the robot base frame `{base_frame}`",
                        mo.frame_id
                    ),
                ));
            }
            objects.push(o);
        }
        let is_link = |n: &str| body.link_index(n).is_some();
        let expand = |id: &str| -> Vec<String> {
            self.objects
                .iter()
                .filter(|m| m.id == id)
                .map(|m| m.object.name.clone())
                .collect()
        };
        let mut allowed: Vec<(String, String)> = Vec::new();
        for (a, b) in &self.allowed_pairs {
            let (link, obj) = if is_link(a) {
                (a, b)
            } else if is_link(b) {
                (b, a)
            } else {
                continue;
            };
            if is_link(obj) {
                allowed.push((link.clone(), obj.clone()));
            } else {
                for name in expand(obj) {
                    allowed.push((link.clone(), name));
                }
            }
        }
        for n in &self.allowed_always {
            if is_link(n) {
                for o in &objects {
                    allowed.push((n.clone(), o.name.clone()));
                }
            } else {
                for name in expand(n) {
                    for l in body.link_names() {
                        allowed.push((l.to_string(), name.clone()));
                    }
                }
            }
        }
        allowed.dedup();
        Ok(Scene {
            robot,
            objects,
            allowed_contacts: allowed,
            start: None,
            goal: None,
        })
    }
}

const ACM: &str = "allowed_collision_matrix";

/// The matrix read: pairs allowed to touch, and names allowed to touch everything.
type AllowedEntries = (Vec<(String, String)>, Vec<String>);

/// A list of names at `ACM.key` (absent or null: empty).
fn acm_names(path: &str, acm: &Value, key: &str) -> Result<Vec<String>, GeometryError> {
    match get(acm, key) {
        None | Some(Yaml::Value(Scalar::Null)) => Ok(Vec::new()),
        Some(Yaml::Sequence(s)) => s
            .iter()
            .enumerate()
            .map(|(i, v)| match v.as_str() {
                Some(n) if !n.is_empty() => Ok(n.to_string()),
                _ => Err(invalid(
                    path,
                    format!("{ACM}.{key}[{i}]"),
                    format!("{} is not a link or object name", describe(v)),
                )),
            })
            .collect(),
        Some(other) => Err(invalid(
            path,
            format!("{ACM}.{key}"),
            format!("{} is not a list of names", describe(other)),
        )),
    }
}

/// A list of booleans at `key` (the field's full name, for errors).
fn bools(path: &str, key: &str, v: &Value) -> Result<Vec<bool>, GeometryError> {
    let Some(s) = v.as_sequence() else {
        return Err(invalid(
            path,
            key,
            format!("{} is not a list of booleans", describe(v)),
        ));
    };
    s.iter()
        .enumerate()
        .map(|(j, x)| {
            x.as_bool().ok_or_else(|| {
                invalid(
                    path,
                    format!("{key}[{j}]"),
                    format!("{} is not a boolean", describe(x)),
                )
            })
        })
        .collect()
}

/// The allowed collision matrix: pairs allowed to touch and names allowed to touch anything.
///
/// Rows of `entry_values` come in two forms found in the wild, both read: plain lists of
/// booleans (`- [false, true, …]`, as robowflex and MotionBenchMaker write them) and
/// `moveit_msgs/AllowedCollisionEntry` mappings (`- enabled: [false, true, …]`, as
/// `ros2 topic echo` prints them). Each row has one value per entry name. As in MoveIt's
/// `AllowedCollisionMatrix(msg)`, which sets every `(i, j)` symmetrically in row order, the
/// entry in the later row (`entry_values[max(i, j)][min(i, j)]`) decides a pair; the diagonal
/// is ignored. `default_entry_values[k]` true allows `default_entry_names[k]` to touch
/// everything.
fn read_acm(path: &str, acm: Option<&Value>) -> Result<AllowedEntries, GeometryError> {
    let mut pairs = Vec::new();
    let mut always = Vec::new();
    let Some(acm) = acm.filter(|v| !v.is_null()) else {
        return Ok((pairs, always));
    };
    if !acm.is_mapping() {
        return Err(invalid(
            path,
            ACM,
            format!("{} is not a mapping", describe(acm)),
        ));
    }
    let names = acm_names(path, acm, "entry_names")?;
    let rows: &[Value] = match get(acm, "entry_values") {
        None | Some(Yaml::Value(Scalar::Null)) => &[],
        Some(Yaml::Sequence(s)) => s,
        Some(other) => {
            return Err(invalid(
                path,
                format!("{ACM}.entry_values"),
                format!("{} is not a list of rows", describe(other)),
            ));
        }
    };
    if rows.len() != names.len() {
        return Err(invalid(
            path,
            format!("{ACM}.entry_values"),
            format!("{} rows for {} entry names", rows.len(), names.len()),
        ));
    }
    let mut matrix = Vec::with_capacity(rows.len());
    for (i, row) in rows.iter().enumerate() {
        let key = format!("{ACM}.entry_values[{i}]");
        let (key, values) = match row {
            Yaml::Sequence(_) => (key.clone(), bools(path, &key, row)?),
            Yaml::Mapping(_) => {
                let key = format!("{key}.enabled");
                let enabled = get(row, "enabled").ok_or_else(|| invalid(path, &key, "missing"))?;
                (key.clone(), bools(path, &key, enabled)?)
            }
            other => {
                return Err(invalid(
                    path,
                    key,
                    format!(
                        "{} is neither a list of booleans nor a mapping with `enabled`",
                        describe(other)
                    ),
                ));
            }
        };
        if values.len() != names.len() {
            return Err(invalid(
                path,
                key,
                format!("{} values for {} entry names", values.len(), names.len()),
            ));
        }
        matrix.push(values);
    }
    for i in 0..names.len() {
        for j in 0..i {
            if matrix[i][j] {
                pairs.push((names[j].clone(), names[i].clone()));
            }
        }
    }
    let dnames = acm_names(path, acm, "default_entry_names")?;
    let dkey = format!("{ACM}.default_entry_values");
    let dvalues = match get(acm, "default_entry_values") {
        None | Some(Yaml::Value(Scalar::Null)) => Vec::new(),
        Some(v) => bools(path, &dkey, v)?,
    };
    if dvalues.len() != dnames.len() {
        return Err(invalid(
            path,
            dkey,
            format!(
                "{} values for {} default entry names",
                dvalues.len(),
                dnames.len()
            ),
        ));
    }
    for (n, v) in dnames.into_iter().zip(dvalues) {
        if v {
            always.push(n);
        }
    }
    Ok((pairs, always))
}

/// Reads a MoveIt `PlanningScene` YAML file.
pub fn read_planning_scene(path: &Path) -> Result<PlanningScene, GeometryError> {
    let text = std::fs::read_to_string(path).map_err(|e| GeometryError::Io {
        path: path.display().to_string(),
        message: e.to_string(),
    })?;
    PlanningScene::parse(&text, &path.display().to_string())
}

/// Fuzz entry point: parses arbitrary bytes as a PlanningScene YAML; never panics.
pub fn fuzz_planning_scene(data: &[u8]) {
    if let Ok(text) = std::str::from_utf8(data) {
        let _ = PlanningScene::parse(text, "<fuzz>");
    }
}
