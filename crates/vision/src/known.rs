//! The known objects, as configuration: what the recognisers look for.
//!
//! Each [`KnownObject`] has a name, the class id its pixels carry in label images (the
//! segmenter's classes for known objects: 1 `obj1`, 2 `obj2`), a shape with its nominal size
//! and tolerance, and a [`ColourModel`]: a small set of boxes in HSV ([`HsvRange`]), not one
//! RGB triple, so that shading (which scales a colour's value and keeps its hue and
//! saturation) and a range of paints (obj2 "from red to mahogany") are accepted. The
//! label-free recogniser ([`crate::pipeline`]) and the binary's segmenter size check read them;
//! the seed's two cylinders are the default ([`KnownObject::seed_obj1`],
//! [`KnownObject::seed_obj2`], [`seed_known_objects`]).
//!
//! In a configuration file (JSON or TOML, [`crate::PerceptionConfig::parse`]) they are the
//! `known` list; a wrong one (an unknown shape, an empty colour range, a duplicate class id,
//! a class id the segmenter does not have) is refused with an error that names the entry and
//! the field:
//!
//! ```toml
//! [[known]]
//! name = "obj2"
//! class_id = 2
//! shape = "cylinder"
//! radius = 0.04
//! height = 0.08
//! size_tolerance = 0.25
//! colour = [{ hue = [345.0, 45.0], saturation = [0.7, 1.0], value = [25.0, 255.0] }]
//! ```

use evade_camera::colour::{
    Hsv, HsvRange, SEED_ORANGE_RANGE, SEED_RED_TO_MAHOGANY_RANGE, rgb_to_hsv,
};
use evade_camera::labels;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::VisionError;
use crate::label::Class;
use crate::obstacle::ObstacleLabel;

/// The shape a known object is fitted with.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum KnownShape {
    /// An upright cylinder (`radius`, `height`), fitted to its visible surface.
    Cylinder,
}

impl KnownShape {
    /// The names a configuration may use.
    pub const NAMES: [&'static str; 1] = ["cylinder"];
}

impl<'de> Deserialize<'de> for KnownShape {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let name = String::deserialize(d)?;
        match name.as_str() {
            "cylinder" => Ok(KnownShape::Cylinder),
            other => Err(serde::de::Error::custom(format!(
                "shape `{other}` is unknown: the shapes known objects are fitted with are {}",
                KnownShape::NAMES.join(", ")
            ))),
        }
    }
}

/// A colour model: the union of a few HSV boxes. A pixel is of the model when any box holds
/// its colour.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(transparent)]
pub struct ColourModel {
    /// The boxes (at least one).
    pub ranges: Vec<HsvRange>,
}

impl ColourModel {
    /// A model of one box.
    pub fn range(range: HsvRange) -> Self {
        ColourModel {
            ranges: vec![range],
        }
    }

    /// Whether the model holds an HSV colour.
    #[inline]
    pub fn contains(&self, c: Hsv) -> bool {
        self.ranges.iter().any(|r| r.contains(c))
    }

    /// Whether the model holds an 8-bit sRGB pixel.
    #[inline]
    pub fn matches(&self, px: [u8; 3]) -> bool {
        self.contains(rgb_to_hsv(px))
    }

    /// Why the model is unusable, if it is (no box; a box that holds nothing).
    pub fn problem(&self) -> Option<String> {
        if self.ranges.is_empty() {
            return Some("the colour model is empty: give at least one HSV range".into());
        }
        self.ranges
            .iter()
            .enumerate()
            .find_map(|(i, r)| r.problem().map(|p| format!("[{i}].{p}")))
    }
}

/// An object the pipeline knows by class, colour and size.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct KnownObject {
    /// Name for people (logs, configuration errors); the obstacle it becomes is labelled by
    /// its class ([`KnownObject::label`]).
    pub name: String,
    /// Class id in label images: one of the segmenter's known-object classes
    /// ([`KNOWN_CLASS_IDS`]).
    pub class_id: u8,
    /// The shape it is fitted with.
    pub shape: KnownShape,
    /// Nominal radius, metres (`None`: fitted, and not used to tell objects apart).
    #[serde(default)]
    pub radius: Option<f64>,
    /// Nominal height, metres (`None`: not used to tell objects apart; the reported height is
    /// always measured).
    #[serde(default)]
    pub height: Option<f64>,
    /// Objects of this kind are within this share of the nominal size (0.25: ±25 %, the
    /// seed's objects as the simulated cell draws them). Size tests scale with it.
    #[serde(default = "KnownObject::default_size_tolerance")]
    pub size_tolerance: f64,
    /// What colours its surface shows.
    pub colour: ColourModel,
    /// Fewest points for an instance.
    #[serde(default = "KnownObject::default_min_points")]
    pub min_points: usize,
}

/// The class ids a known object may have: the segmenter's (and `labels.png`'s) classes for
/// known objects, [`labels::OBJ1`] and [`labels::OBJ2`]. The others are the background, the
/// robot, the static cell and unknown objects.
pub const KNOWN_CLASS_IDS: [u8; 2] = [labels::OBJ1, labels::OBJ2];

impl KnownObject {
    fn default_size_tolerance() -> f64 {
        0.25
    }

    fn default_min_points() -> usize {
        40
    }

    /// The seed's obj1: the orange cylinder, radius 8 cm, height 20 cm (seed §3.1, annex 1),
    /// its colour the oranges around RGB [250 120 20] ([`SEED_ORANGE_RANGE`]).
    pub fn seed_obj1() -> KnownObject {
        KnownObject {
            name: "obj1".into(),
            class_id: Class::Obj1.id(),
            shape: KnownShape::Cylinder,
            radius: Some(0.08),
            height: Some(0.20),
            size_tolerance: 0.25,
            colour: ColourModel::range(SEED_ORANGE_RANGE),
            min_points: 40,
        }
    }

    /// The seed's obj2: the red cylinder ("el rojo" of the seed's CNN chapter, mahogany
    /// RGB [130 70 0] in its colour search), radius 4 cm, height 8 cm; accepted from red to
    /// mahogany ([`SEED_RED_TO_MAHOGANY_RANGE`]).
    pub fn seed_obj2() -> KnownObject {
        KnownObject {
            name: "obj2".into(),
            class_id: Class::Obj2.id(),
            shape: KnownShape::Cylinder,
            radius: Some(0.04),
            height: Some(0.08),
            size_tolerance: 0.25,
            colour: ColourModel::range(SEED_RED_TO_MAHOGANY_RANGE),
            min_points: 40,
        }
    }

    /// The label of the obstacles it becomes (its class's).
    pub fn label(&self) -> ObstacleLabel {
        match self.class_id {
            labels::OBJ1 => ObstacleLabel::Obj1,
            labels::OBJ2 => ObstacleLabel::Obj2,
            _ => ObstacleLabel::Unknown,
        }
    }
}

/// The seed's two known objects, the default of every configuration.
pub fn seed_known_objects() -> Vec<KnownObject> {
    vec![KnownObject::seed_obj1(), KnownObject::seed_obj2()]
}

/// Checks a list of known objects, naming the entry and the field of the first problem:
/// an empty name, a class id the segmenter does not have or that two entries share, a size
/// that is not a positive length, a tolerance outside `[0, 1)`, an empty colour model.
pub fn validate_known(known: &[KnownObject]) -> Result<(), VisionError> {
    let err = |i: usize, k: &KnownObject, field: &str, what: String| {
        Err(VisionError::Config(format!(
            "known[{i}] (`{}`).{field}: {what}",
            k.name
        )))
    };
    for (i, k) in known.iter().enumerate() {
        if k.name.trim().is_empty() {
            return err(i, k, "name", "is empty".into());
        }
        if !KNOWN_CLASS_IDS.contains(&k.class_id) {
            let ids: Vec<String> = KNOWN_CLASS_IDS
                .iter()
                .map(|&c| format!("{c} ({})", labels::CLASS_NAMES[c as usize]))
                .collect();
            let what = labels::CLASS_NAMES
                .get(k.class_id as usize)
                .map_or("no class of the segmenter".to_string(), |n| {
                    format!("the segmenter's class `{n}`, not a known object's")
                });
            return err(
                i,
                k,
                "class_id",
                format!(
                    "{} is {what}; known objects take {}",
                    k.class_id,
                    ids.join(" or ")
                ),
            );
        }
        if let Some(j) = known[..i].iter().position(|o| o.class_id == k.class_id) {
            return err(
                i,
                k,
                "class_id",
                format!(
                    "{} is already known[{j}] (`{}`)'s: each class is one kind of object",
                    k.class_id, known[j].name
                ),
            );
        }
        if let Some(j) = known[..i].iter().position(|o| o.name == k.name) {
            return err(i, k, "name", format!("is already known[{j}]'s"));
        }
        for (field, v) in [("radius", k.radius), ("height", k.height)] {
            if let Some(v) = v
                && !(v.is_finite() && v > 0.0)
            {
                return err(i, k, field, format!("{v} m is not a positive length"));
            }
        }
        if !(k.size_tolerance.is_finite() && (0.0..1.0).contains(&k.size_tolerance))
            || k.size_tolerance == 0.0
        {
            return err(
                i,
                k,
                "size_tolerance",
                format!("{} must lie in (0, 1)", k.size_tolerance),
            );
        }
        if let Some(p) = k.colour.problem() {
            return err(i, k, "colour", p);
        }
    }
    Ok(())
}

/// Per pixel of an interleaved RGB8 image, bit `k` set when `known[k]`'s colour model holds
/// it (at most 8 known objects: there are fewer known-object classes). Most pixels fail on
/// saturation or value alone, which depend only on a pixel's largest and smallest channel: a
/// 256 × 256 table of that test per object (with [`rgb_to_hsv`]'s own arithmetic, so the
/// result is the same bit for bit) settles them before any hue is computed.
pub fn colour_masks(rgb: &[u8], known: &[KnownObject]) -> Vec<u8> {
    let known = &known[..known.len().min(8)];
    // One byte per (max, min): 64 KiB.
    let mut possible = vec![0u8; 256 * 256];
    for (i, slot) in possible.iter_mut().enumerate() {
        let (max, min) = ((i >> 8) as f64, (i & 255) as f64);
        if min > max {
            continue;
        }
        let saturation = if max > 0.0 { (max - min) / max } else { 0.0 };
        for (k, obj) in known.iter().enumerate() {
            if obj
                .colour
                .ranges
                .iter()
                .any(|r| r.contains_sv(saturation, max))
            {
                *slot |= 1 << k;
            }
        }
    }
    rgb.par_chunks_exact(3)
        .map(|p| {
            let max = p[0].max(p[1]).max(p[2]) as usize;
            let min = p[0].min(p[1]).min(p[2]) as usize;
            let candidates = possible[max << 8 | min];
            if candidates == 0 {
                return 0;
            }
            let hsv = rgb_to_hsv([p[0], p[1], p[2]]);
            let mut mask = 0u8;
            for (k, obj) in known.iter().enumerate() {
                if candidates >> k & 1 == 1 && obj.colour.contains(hsv) {
                    mask |= 1 << k;
                }
            }
            mask
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn masks_agree_with_the_models() {
        // Every 5th level of each channel (and the extremes): 55³ colours.
        let levels: Vec<u8> = (0..=255u8).step_by(5).chain([1, 254]).collect();
        let mut rgb = Vec::new();
        for &r in &levels {
            for &g in &levels {
                for &b in &levels {
                    rgb.extend([r, g, b]);
                }
            }
        }
        let mut all = seed_known_objects();
        all.push(KnownObject {
            colour: ColourModel {
                ranges: vec![
                    HsvRange {
                        hue: [0.0, 360.0],
                        saturation: [0.0, 1.0],
                        value: [0.0, 255.0],
                    },
                    SEED_ORANGE_RANGE,
                ],
            },
            ..KnownObject::seed_obj1()
        });
        let masks = colour_masks(&rgb, &all);
        for (p, m) in rgb.chunks_exact(3).zip(&masks) {
            for (k, obj) in all.iter().enumerate() {
                assert_eq!(
                    m >> k & 1 == 1,
                    obj.colour.matches([p[0], p[1], p[2]]),
                    "{p:?}"
                );
            }
        }
        assert!(
            masks.iter().all(|m| m & 4 != 0),
            "the full box holds every colour"
        );
    }

    #[test]
    fn the_seed_objects_are_valid_and_labelled_by_class() {
        let seed = seed_known_objects();
        validate_known(&seed).expect("valid");
        assert_eq!(seed[0].label(), ObstacleLabel::Obj1);
        assert_eq!(seed[1].label(), ObstacleLabel::Obj2);
    }

    #[test]
    fn bad_lists_name_the_entry_and_field() {
        let check = |known: Vec<KnownObject>, words: &[&str]| {
            let e = validate_known(&known).expect_err("refused").to_string();
            for w in words {
                assert!(e.contains(w), "`{e}` lacks `{w}`");
            }
        };
        let o1 = KnownObject::seed_obj1();
        let o2 = KnownObject::seed_obj2();
        check(
            vec![
                o1.clone(),
                KnownObject {
                    class_id: 1,
                    ..o2.clone()
                },
            ],
            &["known[1]", "class_id", "already known[0]"],
        );
        check(
            vec![KnownObject {
                class_id: 3,
                ..o1.clone()
            }],
            &["known[0]", "class_id", "`base`"],
        );
        check(
            vec![KnownObject {
                class_id: 42,
                ..o1.clone()
            }],
            &["class_id", "42", "no class of the segmenter"],
        );
        check(
            vec![KnownObject {
                colour: ColourModel { ranges: vec![] },
                ..o1.clone()
            }],
            &["known[0]", "colour", "empty"],
        );
        check(
            vec![KnownObject {
                colour: ColourModel::range(HsvRange {
                    value: [200.0, 30.0],
                    ..SEED_ORANGE_RANGE
                }),
                ..o1.clone()
            }],
            &["colour", "[0].value", "empty"],
        );
        check(
            vec![KnownObject {
                radius: Some(-0.1),
                ..o1.clone()
            }],
            &["radius"],
        );
        check(
            vec![KnownObject {
                size_tolerance: 1.5,
                ..o1.clone()
            }],
            &["size_tolerance"],
        );
        check(
            vec![
                o1.clone(),
                KnownObject {
                    name: "obj1".into(),
                    ..o2
                },
            ],
            &["known[1]", "name"],
        );
        check(
            vec![KnownObject {
                name: " ".into(),
                ..o1
            }],
            &["name", "empty"],
        );
    }
}
