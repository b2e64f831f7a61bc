//! The object script of a scene file: objects that appear, move and leave at given times.
//!
//! A scene file (TOML or JSON, the keys of `evade_geometry::Scene`) may carry a `script`
//! section, one entry per object, in the form of [`ScriptEntry`]:
//!
//! ```toml
//! [[script]]
//! name = "box"            # unique among the scene's objects and the script's
//! shape = "box"           # cylinder | box | sphere
//! size = [0.1, 0.1, 0.2]  # box; radius (cylinder, sphere), height (cylinder)
//! position = [0.2, 0.4, 0.09]   # centre when it appears, m, base frame
//! rpy = [0.0, 0.0, 0.5]   # optional orientation, rad (roll, pitch, yaw)
//! velocity = [0.0, 0.0, 0.0]    # m/s from `appear_s` on, default at rest
//! appear_s = 1.5          # s on the camera's clock (the run's start is 0)
//! leave_s = 6.0           # optional
//! ```
//!
//! The cell (`objects`) is what the simulated controller holds as its ground truth; the script's
//! objects are what the simulated camera shows on top of it at each frame's stamp
//! ([`crate::sim_source::scene_at`]). `evade_geometry`'s scene reader skips the section, so a
//! scene file with a script is still a scene everywhere else (`evade plan`, `evade perceive`).
//!
//! [`load_scene_with_script`] reads both; [`parse_script`] is the section alone. Every error
//! names the file, the entry (`script[i]`, and its name where it has one) and the field, and
//! nothing is returned half-read. The older place, `[[camera.script]]` in `evade run`'s
//! configuration, is still read by `evade run` (the two are joined; a name given twice is an
//! error).

use std::path::Path;

use evade_geometry::Scene;

use crate::CameraError;
use crate::scenario::{BUILTIN_SCENES, builtin_scene};
use crate::sim_source::{ScriptEntry, ScriptedObject};

/// A scene and its object script.
#[derive(Clone, Debug, PartialEq)]
pub struct ScriptedScene {
    /// The cell (the ground truth without the scripted objects).
    pub scene: Scene,
    /// The scripted objects, in file order.
    pub script: Vec<ScriptedObject>,
}

/// The format of a scene file's text.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SceneFormat {
    /// TOML (any extension but `.json`).
    Toml,
    /// JSON (`.json`).
    Json,
}

impl SceneFormat {
    /// The format a scene file of this path is read in.
    pub fn of(path: &Path) -> SceneFormat {
        if path
            .extension()
            .is_some_and(|e| e.eq_ignore_ascii_case("json"))
        {
            SceneFormat::Json
        } else {
            SceneFormat::Toml
        }
    }
}

fn bad(name: &str, message: impl std::fmt::Display) -> CameraError {
    CameraError::InvalidArgument(format!("{name}: {message}"))
}

/// The `script` section of a scene file's text (`name` names the file in errors). A text
/// without the section has an empty script. Checks every entry ([`ScriptEntry::to_scripted`])
/// and that names are unique among themselves and `scene_objects`.
pub fn parse_script(
    text: &str,
    name: &str,
    format: SceneFormat,
    scene_objects: &[&str],
) -> Result<Vec<ScriptedObject>, CameraError> {
    // The section as a list of loosely typed entries, so that each entry's error names it.
    let entries: Vec<serde_json::Value> = match format {
        SceneFormat::Toml => {
            let table: toml::Table = toml::from_str(text).map_err(|e| bad(name, e))?;
            match table.get("script") {
                None => Vec::new(),
                Some(toml::Value::Array(list)) => list
                    .iter()
                    .map(|v| serde_json::to_value(v).map_err(|e| bad(name, format!("script: {e}"))))
                    .collect::<Result<_, _>>()?,
                Some(other) => {
                    return Err(bad(
                        name,
                        format!(
                            "script: expected a list of entries ([[script]]), found a {}",
                            other.type_str()
                        ),
                    ));
                }
            }
        }
        SceneFormat::Json => {
            let value: serde_json::Value = serde_json::from_str(text).map_err(|e| bad(name, e))?;
            match value.get("script") {
                None | Some(serde_json::Value::Null) => Vec::new(),
                Some(serde_json::Value::Array(list)) => list.clone(),
                Some(_) => {
                    return Err(bad(
                        name,
                        "script: expected a list of entries ([{...}, ...])",
                    ));
                }
            }
        }
    };
    let mut script = Vec::with_capacity(entries.len());
    for (i, value) in entries.into_iter().enumerate() {
        let label = match value.get("name").and_then(|n| n.as_str()) {
            Some(n) => format!("script[{i}] (`{n}`)"),
            None => format!("script[{i}]"),
        };
        let entry = entry_of(&value).map_err(|e| bad(name, format!("{label}{e}")))?;
        if entry.name.is_empty() {
            return Err(bad(name, format!("{label}.name: empty")));
        }
        if scene_objects.contains(&entry.name.as_str())
            || script
                .iter()
                .any(|s: &ScriptedObject| s.object.name == entry.name)
        {
            return Err(bad(
                name,
                format!("{label}.name: `{}` is used twice in the scene", entry.name),
            ));
        }
        let scripted = entry
            .scripted()
            .map_err(|(field, e)| bad(name, format!("{label}.{field}: {e}")))?;
        script.push(scripted);
    }
    Ok(script)
}

/// One `[[script]]` entry from its loosely typed value; the error is `.field: what is wrong`
/// (or `: what is wrong` for the entry as a whole).
fn entry_of(value: &serde_json::Value) -> Result<ScriptEntry, String> {
    use serde_json::Value;
    let Value::Object(map) = value else {
        return Err(": expected a table of fields (name, shape, position, appear_s, ...)".into());
    };
    const FIELDS: [&str; 10] = [
        "name", "shape", "radius", "height", "size", "position", "rpy", "velocity", "appear_s",
        "leave_s",
    ];
    if let Some(k) = map.keys().find(|k| !FIELDS.contains(&k.as_str())) {
        return Err(format!(
            ".{k}: unknown field (expected one of {})",
            FIELDS.join(", ")
        ));
    }
    let text = |k: &str| -> Result<String, String> {
        match map.get(k) {
            Some(Value::String(s)) => Ok(s.clone()),
            Some(other) => Err(format!(".{k}: expected a string, found {other}")),
            None => Err(format!(".{k}: missing")),
        }
    };
    let number = |k: &str| -> Result<Option<f64>, String> {
        match map.get(k) {
            None => Ok(None),
            Some(v) => v
                .as_f64()
                .map(Some)
                .ok_or_else(|| format!(".{k}: expected a number, found {v}")),
        }
    };
    let triple = |k: &str| -> Result<Option<[f64; 3]>, String> {
        match map.get(k) {
            None => Ok(None),
            Some(Value::Array(a)) if a.len() == 3 => {
                let mut out = [0.0; 3];
                for (o, v) in out.iter_mut().zip(a) {
                    *o = v
                        .as_f64()
                        .ok_or_else(|| format!(".{k}: expected 3 numbers, found {v}"))?;
                }
                Ok(Some(out))
            }
            Some(v) => Err(format!(".{k}: expected 3 numbers [x, y, z], found {v}")),
        }
    };
    Ok(ScriptEntry {
        name: text("name")?,
        shape: text("shape")?,
        radius: number("radius")?,
        height: number("height")?,
        size: triple("size")?,
        position: triple("position")?.ok_or_else(|| ".position: missing".to_string())?,
        rpy: triple("rpy")?,
        velocity: triple("velocity")?.unwrap_or([0.0; 3]),
        appear_s: number("appear_s")?.ok_or_else(|| ".appear_s: missing".to_string())?,
        leave_s: number("leave_s")?,
    })
}

/// A built-in scene (no script) or a scene file with its script section.
pub fn load_scene_with_script(spec: &str) -> Result<ScriptedScene, CameraError> {
    if let Some(scene) = builtin_scene(spec) {
        return Ok(ScriptedScene {
            scene,
            script: Vec::new(),
        });
    }
    let path = Path::new(spec);
    if !path.exists() {
        return Err(CameraError::InvalidArgument(format!(
            "scene `{spec}` is neither a built-in scene ({}) nor an existing file",
            BUILTIN_SCENES.join(", ")
        )));
    }
    let text = std::fs::read_to_string(path).map_err(|e| bad(spec, e))?;
    let name = path.display().to_string();
    let format = SceneFormat::of(path);
    let scene = match format {
        SceneFormat::Json => Scene::from_json_str(&text, &name, path.parent()),
        SceneFormat::Toml => Scene::from_toml_str(&text, &name, path.parent()),
    }
    .map_err(|e| CameraError::InvalidArgument(e.to_string()))?;
    let names: Vec<&str> = scene.objects.iter().map(|o| o.name.as_str()).collect();
    let script = parse_script(&text, &name, format, &names)?;
    Ok(ScriptedScene { scene, script })
}

/// Fuzz entry point: parses arbitrary bytes as a scene file's text (TOML, then JSON) with its
/// script section; never panics.
pub fn fuzz_scene_script(data: &[u8]) {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    for format in [SceneFormat::Toml, SceneFormat::Json] {
        let parsed = match format {
            SceneFormat::Toml => Scene::from_toml_str(text, "fuzz.toml", None),
            SceneFormat::Json => Scene::from_json_str(text, "fuzz.json", None),
        };
        let names: Vec<String> = parsed
            .map(|s| s.objects.into_iter().map(|o| o.name).collect())
            .unwrap_or_default();
        let names: Vec<&str> = names.iter().map(String::as_str).collect();
        let _ = parse_script(text, "fuzz", format, &names);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::DVec3;

    const SCENE: &str = r#"
start = [0.0, -1.5, 0.0, -1.5, 0.0, 0.0]

[[objects]]
name = "table"
label = "table"
shape = { type = "box", size = [1.0, 0.75, 0.05] }
pose = { position = [0.0, 0.375, -0.035] }

[[script]]
name = "box"
shape = "box"
size = [0.1, 0.1, 0.2]
position = [0.2, 0.4, 0.09]
appear_s = 1.5

[[script]]
name = "forearm"
shape = "cylinder"
radius = 0.045
height = 0.3
position = [0.5, -0.6, 0.14]
rpy = [0.0, 0.0, 0.5]
velocity = [0.0, 0.5, 0.0]
appear_s = 1.0
leave_s = 5.0
"#;

    fn write(name: &str, text: &str) -> std::path::PathBuf {
        let dir = std::env::temp_dir().join(format!("evade-script-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join(name);
        std::fs::write(&path, text).unwrap();
        path
    }

    #[test]
    fn a_scene_file_carries_its_script() {
        let path = write("scripted.toml", SCENE);
        let loaded = load_scene_with_script(path.to_str().unwrap()).unwrap();
        // The scene itself: the geometry reader skips the section.
        assert_eq!(loaded.scene, Scene::from_file(&path).unwrap());
        assert_eq!(loaded.scene.objects.len(), 1);
        assert_eq!(loaded.script.len(), 2);
        let b = &loaded.script[0];
        assert_eq!(b.object.name, "box");
        assert_eq!(b.appear_s, 1.5);
        assert_eq!(b.leave_s, None);
        assert!(b.at(1.4).is_none());
        assert_eq!(
            b.at(100.0).unwrap().pose.translation,
            DVec3::new(0.2, 0.4, 0.09)
        );
        let f = &loaded.script[1];
        assert_eq!(f.velocity, DVec3::new(0.0, 0.5, 0.0));
        assert!((f.object.pose.rpy()[2] - 0.5).abs() < 1e-12);
        let at = f.at(3.0).unwrap().pose.translation;
        assert!((at - DVec3::new(0.5, 0.4, 0.14)).length() < 1e-12);
        assert!(f.at(5.0).is_none());
        // The same scene as JSON reads the same.
        let table: toml::Table = toml::from_str(SCENE).unwrap();
        let json = write("scripted.json", &serde_json::to_string(&table).unwrap());
        let again = load_scene_with_script(json.to_str().unwrap()).unwrap();
        assert_eq!(again, loaded);
        // Built-in scenes have no script; a scene without the section has an empty one.
        assert!(
            load_scene_with_script("validation-1")
                .unwrap()
                .script
                .is_empty()
        );
        let plain = write("plain.toml", "start = [0, 0, 0, 0, 0, 0]\n");
        assert!(
            load_scene_with_script(plain.to_str().unwrap())
                .unwrap()
                .script
                .is_empty()
        );
    }

    #[test]
    fn bad_entries_are_refused_naming_the_file_the_entry_and_the_field() {
        let cases: [(&str, &str, &[&str]); 9] = [
            (
                "radius = 0.045",
                "radius = -0.045",
                &["script[1] (`forearm`)", "radius"],
            ),
            ("radius = 0.045\n", "", &["script[1] (`forearm`)", "radius"]),
            (
                "shape = \"box\"",
                "shape = \"cone\"",
                &["script[0] (`box`)", "cone"],
            ),
            (
                "appear_s = 1.5",
                "appear_s = -1",
                &["script[0] (`box`)", "appear_s"],
            ),
            (
                "leave_s = 5.0",
                "leave_s = 0.5",
                &["script[1] (`forearm`)", "leave_s"],
            ),
            (
                "appear_s = 1.5",
                "appear_s = 1.5\ncolour = 3",
                &["script[0] (`box`)", "colour"],
            ),
            (
                "name = \"forearm\"",
                "name = \"box\"",
                &["script[1] (`box`)", "twice"],
            ),
            (
                "name = \"forearm\"",
                "name = \"table\"",
                &["script[1] (`table`)", "twice"],
            ),
            (
                "size = [0.1, 0.1, 0.2]",
                "size = [0.1, 0.1]",
                &["script[0] (`box`)", "size"],
            ),
        ];
        for (k, (from, to, wanted)) in cases.iter().enumerate() {
            assert!(SCENE.contains(from), "case {k}");
            let path = write(&format!("bad-{k}.toml"), &SCENE.replacen(from, to, 1));
            let err = load_scene_with_script(path.to_str().unwrap())
                .unwrap_err()
                .to_string();
            assert!(err.contains(&path.display().to_string()), "case {k}: {err}");
            for w in *wanted {
                assert!(err.contains(w), "case {k}: `{w}` not in: {err}");
            }
        }
        let err = parse_script("script = 3", "s.toml", SceneFormat::Toml, &[])
            .unwrap_err()
            .to_string();
        assert!(err.contains("s.toml") && err.contains("list"), "{err}");
        let err = parse_script(
            r#"{"script": [{"name": "a"}]}"#,
            "s.json",
            SceneFormat::Json,
            &[],
        )
        .unwrap_err()
        .to_string();
        assert!(err.contains("s.json: script[0] (`a`)"), "{err}");
    }

    #[test]
    fn fuzz_smoke_of_scene_scripts() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand::rngs::StdRng::seed_from_u64(18);
        let table: toml::Table = toml::from_str(SCENE).unwrap();
        let seeds = [
            SCENE.as_bytes().to_vec(),
            serde_json::to_vec(&table).unwrap(),
        ];
        let mut refused = 0;
        let mut n = 0;
        for s in &seeds {
            for cut in (0..s.len()).step_by(7) {
                fuzz_scene_script(&s[..cut]);
                n += 1;
            }
            for _ in 0..600 {
                let mut m = s.clone();
                for _ in 0..rng.random_range(1..6) {
                    let i = rng.random_range(0..m.len());
                    match rng.random_range(0..3) {
                        0 => m[i] = rng.random_range(32..127),
                        1 => {
                            m.remove(i);
                        }
                        _ => m.insert(i, rng.random_range(32..127)),
                    }
                }
                fuzz_scene_script(&m);
                if let Ok(text) = std::str::from_utf8(&m)
                    && parse_script(text, "f", SceneFormat::Toml, &[]).is_err()
                    && parse_script(text, "f", SceneFormat::Json, &[]).is_err()
                {
                    refused += 1;
                }
                n += 1;
            }
        }
        assert!(n > 1000);
        // Most mutations break the text; each of those was refused with an error, not a panic.
        assert!(refused > 100, "{refused} of {n} refused");
    }
}
