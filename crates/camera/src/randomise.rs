//! Domain randomisation of the random scenes ([`crate::scenario::random_scene`]): a network
//! trained on frames of one renderer learns that renderer, so training frames vary what a real
//! camera and cell vary. Each switch of [`Randomisation`] is independent:
//!
//! | switch | what varies |
//! |---|---|
//! | `colours` | obj1's and obj2's paint, drawn across their configured HSV ranges ([`KnownColours`]; by default obj1 across the oranges, obj2 from red to mahogany) |
//! | `light` | the main light's direction and intensity, the ambient level, a second (fill) light, the background |
//! | `material` | per surface: diffuse albedo scale, Blinn–Phong specular strength and shininess |
//! | `texture` | wood grain, value noise, printed checkers or stripes on the table and the wall |
//! | `camera` | the camera pose per frame (a further ±3 cm, ±2°) and, per dataset, the intrinsics (focal lengths ±4 %, principal point ±1.5 %: one dataset is one camera, as a bag of it is) |
//! | `depth` | the depth sensor's family: time of flight with random noise, dropout and flying-pixel rates and multipath in concave corners, or active stereo (baseline 4–9.5 cm, disparity quantisation, occlusion holes); only with sensor noise on |
//! | `clutter` | 1–5 more unknown objects (distractors) on the table |
//!
//! The draws come from a generator of their own, seeded from the scene's seed, so a switch
//! that is off leaves everything it does not own exactly as without randomisation, and the
//! same seed and switches give the same frame. Labels come from the geometry alone (the ray
//! caster's hits), so no switch can make them disagree with the scene.

use rand::Rng;
use rand::rngs::StdRng;
use serde::Serialize;

use crate::colour::{HsvRange, SEED_ORANGE_RANGE, SEED_RED_TO_MAHOGANY_RANGE, hsv_to_rgb};

/// Which aspects of a random scene are randomised (see the module doc).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize)]
pub struct Randomisation {
    /// Known objects' colours across their ranges.
    pub colours: bool,
    /// Light direction, intensity, ambient, a second light, background.
    pub light: bool,
    /// Diffuse and specular materials, shininess.
    pub material: bool,
    /// Procedural textures on the table and the wall.
    pub texture: bool,
    /// Camera pose and intrinsics jitter.
    pub camera: bool,
    /// Depth-noise families (time of flight, stereo).
    pub depth: bool,
    /// Distractor clutter of unknown objects.
    pub clutter: bool,
}

impl Randomisation {
    /// The switch names, in order.
    pub const NAMES: [&'static str; 7] = [
        "colours", "light", "material", "texture", "camera", "depth", "clutter",
    ];

    /// Every switch on (training sets).
    pub const ALL: Randomisation = Randomisation {
        colours: true,
        light: true,
        material: true,
        texture: true,
        camera: true,
        depth: true,
        clutter: true,
    };

    /// Every switch off: the frames of the generator without randomisation.
    pub const NONE: Randomisation = Randomisation {
        colours: false,
        light: false,
        material: false,
        texture: false,
        camera: false,
        depth: false,
        clutter: false,
    };

    fn slot(&mut self, name: &str) -> Option<&mut bool> {
        Some(match name {
            "colours" | "colors" => &mut self.colours,
            "light" => &mut self.light,
            "material" => &mut self.material,
            "texture" => &mut self.texture,
            "camera" => &mut self.camera,
            "depth" => &mut self.depth,
            "clutter" => &mut self.clutter,
            _ => return None,
        })
    }

    /// `all`, `none`, or a comma-separated list of switch names ([`Randomisation::NAMES`]).
    pub fn parse(text: &str) -> Result<Randomisation, String> {
        match text.trim() {
            "all" => return Ok(Randomisation::ALL),
            "none" => return Ok(Randomisation::NONE),
            _ => {}
        }
        let mut r = Randomisation::NONE;
        for name in text.split(',').map(str::trim) {
            match r.slot(name) {
                Some(on) => *on = true,
                None => {
                    return Err(format!(
                        "`{name}` is no randomisation switch: give all, none or a list of {}",
                        Randomisation::NAMES.join(", ")
                    ));
                }
            }
        }
        Ok(r)
    }

    /// The names of the switches that are on.
    pub fn names(&self) -> Vec<&'static str> {
        let mut copy = *self;
        Randomisation::NAMES
            .into_iter()
            .filter(|n| copy.slot(n).is_some_and(|on| *on))
            .collect()
    }

    /// Whether any switch is on.
    pub fn any(&self) -> bool {
        *self != Randomisation::NONE
    }
}

/// The intrinsics of the camera of a dataset with seed `seed` under [`Randomisation::camera`]:
/// `camera`'s with the focal lengths scaled by one factor in `[0.96, 1.04]` (their ratio
/// within ±0.5 %) and the principal point moved by up to 1.5 % of the image size.
pub fn jitter_intrinsics(camera: &mut crate::CameraInfo, seed: u64) {
    use rand::SeedableRng;
    let mut rng = StdRng::seed_from_u64(crate::render::mix64(seed ^ 0x1a7e_c0de_0000_0002));
    camera.fx *= rng.random_range(0.96..1.04);
    camera.fy = camera.fx * rng.random_range(0.995..1.005);
    camera.cx += rng.random_range(-0.015..0.015) * f64::from(camera.width);
    camera.cy += rng.random_range(-0.015..0.015) * f64::from(camera.height);
}

/// Most colour ranges per known object.
pub const MAX_RANGES: usize = 4;

/// The colour ranges the known objects' paint is drawn from (the perception configuration's
/// colour models; the binary fills them from it).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct KnownColours {
    /// obj1's ranges (at least one `Some`).
    pub obj1: [Option<HsvRange>; MAX_RANGES],
    /// obj2's ranges (at least one `Some`).
    pub obj2: [Option<HsvRange>; MAX_RANGES],
}

impl Default for KnownColours {
    /// The seed's: obj1 across the oranges, obj2 from red to mahogany.
    fn default() -> Self {
        KnownColours {
            obj1: [Some(SEED_ORANGE_RANGE), None, None, None],
            obj2: [Some(SEED_RED_TO_MAHOGANY_RANGE), None, None, None],
        }
    }
}

impl KnownColours {
    /// Ranges from a list (the first [`MAX_RANGES`]); `None` when the list is empty.
    pub fn ranges(list: &[HsvRange]) -> Option<[Option<HsvRange>; MAX_RANGES]> {
        if list.is_empty() {
            return None;
        }
        let mut out = [None; MAX_RANGES];
        for (slot, r) in out.iter_mut().zip(list) {
            *slot = Some(*r);
        }
        Some(out)
    }

    /// A paint (albedo) for an object of `class` ([`crate::labels::OBJ1`] or `OBJ2`), `None`
    /// for other classes: one of its ranges, a hue and saturation inside it away from its
    /// edges, and a value in its upper part so that the shaded surface mostly stays in the
    /// range.
    pub fn draw(&self, class: u8, rng: &mut StdRng) -> Option<[u8; 3]> {
        let ranges = match class {
            crate::labels::OBJ1 => &self.obj1,
            crate::labels::OBJ2 => &self.obj2,
            _ => return None,
        };
        let some: Vec<&HsvRange> = ranges.iter().flatten().collect();
        if some.is_empty() {
            return None;
        }
        let range = some[rng.random_range(0..some.len())];
        let mut c = range.at([
            rng.random_range(0.05..0.95),
            rng.random_range(0.15..1.0),
            1.0,
        ]);
        let [lo, hi] = range.value;
        let lo = if hi >= 110.0 { lo.max(110.0) } else { lo };
        c.value = rng.random_range(lo..=hi);
        Some(hsv_to_rgb(c))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::colour::rgb_to_hsv;
    use rand::SeedableRng;

    #[test]
    fn switch_lists_parse_and_name_what_is_wrong() {
        assert_eq!(Randomisation::parse("all"), Ok(Randomisation::ALL));
        assert_eq!(Randomisation::parse("none"), Ok(Randomisation::NONE));
        let r = Randomisation::parse("light, depth").expect("list");
        assert!(r.light && r.depth && !r.colours && !r.clutter);
        assert_eq!(r.names(), vec!["light", "depth"]);
        assert_eq!(Randomisation::ALL.names(), Randomisation::NAMES.to_vec());
        let e = Randomisation::parse("light,fog").expect_err("fog");
        assert!(e.contains("`fog`") && e.contains("clutter"), "{e}");
        assert!(!Randomisation::NONE.any() && Randomisation::ALL.any());
    }

    #[test]
    fn paints_lie_in_their_ranges() {
        let colours = KnownColours::default();
        let mut rng = StdRng::seed_from_u64(7);
        let mut reds = 0;
        for _ in 0..500 {
            let c = colours.draw(crate::labels::OBJ2, &mut rng).expect("obj2");
            let hsv = rgb_to_hsv(c);
            assert!(SEED_RED_TO_MAHOGANY_RANGE.contains(hsv), "{c:?} {hsv:?}");
            reds += usize::from(!(5.0..=45.0).contains(&hsv.hue));
            let c = colours.draw(crate::labels::OBJ1, &mut rng).expect("obj1");
            assert!(SEED_ORANGE_RANGE.contains(rgb_to_hsv(c)), "{c:?}");
        }
        assert!(reds > 50, "obj2 is drawn red too: {reds} of 500");
        assert_eq!(colours.draw(crate::labels::TABLE, &mut rng), None);
    }
}
