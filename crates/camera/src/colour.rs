//! Colour in a perceptual space: 8-bit sRGB ↔ HSV, and [`HsvRange`], a box of hue, saturation
//! and value that a colour model of a known object is made of.
//!
//! Both sides of evade use this one conversion: the dataset renderer draws the known objects'
//! colours from their configured ranges, and the colour recogniser (`evade-vision`) tests
//! pixels against the same ranges, so what one draws the other accepts by construction.
//! Lambert shading multiplies the three channels by one factor, which changes a colour's value
//! and keeps its hue and saturation: ranges that are wide in value and narrow in hue survive
//! the light.

use serde::{Deserialize, Serialize};

/// An HSV colour: hue in degrees `[0, 360)`, saturation `(max − min) / max` in `[0, 1]`,
/// value (the largest channel) in `[0, 255]`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Hsv {
    /// Degrees, `[0, 360)`.
    pub hue: f64,
    /// `[0, 1]`.
    pub saturation: f64,
    /// `[0, 255]`, 8-bit counts.
    pub value: f64,
}

/// The HSV colour of an 8-bit sRGB pixel (the hue of a grey, undefined, is 0).
#[inline]
pub fn rgb_to_hsv(px: [u8; 3]) -> Hsv {
    let (r, g, b) = (px[0] as f64, px[1] as f64, px[2] as f64);
    let max = r.max(g).max(b);
    let min = r.min(g).min(b);
    let d = max - min;
    let saturation = if max > 0.0 { d / max } else { 0.0 };
    let hue = if d <= 0.0 {
        0.0
    } else if max == r {
        60.0 * ((g - b) / d).rem_euclid(6.0)
    } else if max == g {
        60.0 * ((b - r) / d + 2.0)
    } else {
        60.0 * ((r - g) / d + 4.0)
    };
    Hsv {
        hue,
        saturation,
        value: max,
    }
}

/// The 8-bit sRGB pixel of an HSV colour (hue wraps; saturation and value are clamped).
pub fn hsv_to_rgb(c: Hsv) -> [u8; 3] {
    let s = c.saturation.clamp(0.0, 1.0);
    let v = c.value.clamp(0.0, 255.0) / 255.0;
    let chroma = v * s;
    let hp = c.hue.rem_euclid(360.0) / 60.0;
    let x = chroma * (1.0 - (hp % 2.0 - 1.0).abs());
    let (r, g, b) = match hp as u32 {
        0 => (chroma, x, 0.0),
        1 => (x, chroma, 0.0),
        2 => (0.0, chroma, x),
        3 => (0.0, x, chroma),
        4 => (x, 0.0, chroma),
        _ => (chroma, 0.0, x),
    };
    let m = v - chroma;
    [r, g, b].map(|k| ((k + m) * 255.0).round().clamp(0.0, 255.0) as u8)
}

/// A box in HSV: hues from `hue[0]` up to `hue[1]` degrees (wrapping through 0° when
/// `hue[0] > hue[1]`: `[345, 40]` is red through orange), saturations and values within their
/// closed intervals.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct HsvRange {
    /// `[from, to]` degrees in `[0, 360]`; wraps through 0° when `from > to`.
    pub hue: [f64; 2],
    /// `[min, max]` in `[0, 1]`.
    pub saturation: [f64; 2],
    /// `[min, max]` in `[0, 255]` (8-bit counts of the largest channel).
    pub value: [f64; 2],
}

impl HsvRange {
    /// Whether the range holds the colour.
    #[inline]
    pub fn contains(&self, c: Hsv) -> bool {
        self.contains_sv(c.saturation, c.value) && self.contains_hue(c.hue)
    }

    /// Whether the range's saturation and value intervals hold `(saturation, value)`.
    #[inline]
    pub fn contains_sv(&self, saturation: f64, value: f64) -> bool {
        saturation >= self.saturation[0]
            && saturation <= self.saturation[1]
            && value >= self.value[0]
            && value <= self.value[1]
    }

    /// Whether the hue interval (wrapping when `hue[0] > hue[1]`) holds `hue`.
    #[inline]
    pub fn contains_hue(&self, hue: f64) -> bool {
        let [from, to] = self.hue;
        if from <= to {
            hue >= from && hue <= to
        } else {
            hue >= from || hue <= to
        }
    }

    /// Width of the hue interval, degrees.
    pub fn hue_width(&self) -> f64 {
        let [from, to] = self.hue;
        if from <= to {
            to - from
        } else {
            360.0 - from + to
        }
    }

    /// The hue at `t ∈ [0, 1]` along the interval.
    pub fn hue_at(&self, t: f64) -> f64 {
        (self.hue[0] + t * self.hue_width()).rem_euclid(360.0)
    }

    /// Why the range is unusable, if it is: a bound outside its space, a non-finite number,
    /// or an interval that holds nothing (`min > max`, or a hue interval of zero width).
    pub fn problem(&self) -> Option<String> {
        let finite = self
            .hue
            .iter()
            .chain(&self.saturation)
            .chain(&self.value)
            .all(|v| v.is_finite());
        if !finite {
            return Some("a bound is not a finite number".into());
        }
        if self.hue.iter().any(|h| !(0.0..=360.0).contains(h)) {
            return Some(format!(
                "hue = {:?}: degrees must lie in [0, 360]",
                self.hue
            ));
        }
        if self.hue_width() <= 0.0 {
            return Some(format!("hue = {:?}: the interval is empty", self.hue));
        }
        if self.saturation.iter().any(|s| !(0.0..=1.0).contains(s)) {
            return Some(format!(
                "saturation = {:?}: must lie in [0, 1]",
                self.saturation
            ));
        }
        if self.saturation[0] > self.saturation[1] {
            return Some(format!(
                "saturation = {:?}: the interval is empty (min > max)",
                self.saturation
            ));
        }
        if self.value.iter().any(|v| !(0.0..=255.0).contains(v)) {
            return Some(format!("value = {:?}: must lie in [0, 255]", self.value));
        }
        if self.value[0] > self.value[1] {
            return Some(format!(
                "value = {:?}: the interval is empty (min > max)",
                self.value
            ));
        }
        None
    }

    /// The colour at `(t_hue, t_saturation, t_value) ∈ [0, 1]³` across the range (for
    /// drawing colours: uniform `t`s give colours spread over the range).
    pub fn at(&self, t: [f64; 3]) -> Hsv {
        let lerp = |[a, b]: [f64; 2], t: f64| a + t.clamp(0.0, 1.0) * (b - a);
        Hsv {
            hue: self.hue_at(t[0].clamp(0.0, 1.0)),
            saturation: lerp(self.saturation, t[1]),
            value: lerp(self.value, t[2]),
        }
    }
}

/// The seed's orange obj1 (RGB [250 120 20], hue 26°) across the oranges a light makes of it:
/// hue 5°–45°, saturation ≥ 0.7, value ≥ 25.
pub const SEED_ORANGE_RANGE: HsvRange = HsvRange {
    hue: [5.0, 45.0],
    saturation: [0.7, 1.0],
    value: [25.0, 255.0],
};

/// The seed's obj2, "el rojo" of its CNN chapter and code (`% Obj rojo`) and mahogany
/// (RGB [130 70 0], hue 32°) in its colour search: from red through mahogany, hue 345°–45°
/// (through 0°), saturation ≥ 0.7, value ≥ 25. Its hues overlap the orange's — the seed's
/// mahogany is the orange at half the brightness — so size tells the two apart where hue
/// cannot.
pub const SEED_RED_TO_MAHOGANY_RANGE: HsvRange = HsvRange {
    hue: [345.0, 45.0],
    saturation: [0.7, 1.0],
    value: [25.0, 255.0],
};

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn seed_colours_convert_as_documented() {
        let orange = rgb_to_hsv([250, 120, 20]);
        assert!((orange.hue - 26.09).abs() < 0.01, "{orange:?}");
        let mahogany = rgb_to_hsv([130, 70, 0]);
        assert!((mahogany.hue - 32.31).abs() < 0.01 && mahogany.saturation == 1.0);
        assert!(SEED_ORANGE_RANGE.contains(orange));
        assert!(SEED_RED_TO_MAHOGANY_RANGE.contains(mahogany));
        assert!(SEED_RED_TO_MAHOGANY_RANGE.contains(rgb_to_hsv([200, 20, 20])));
        assert!(!SEED_ORANGE_RANGE.contains(rgb_to_hsv([200, 20, 20])));
        for other in [
            [40, 160, 60],
            [40, 80, 190],
            [176, 150, 112],
            [214, 212, 202],
        ] {
            assert!(!SEED_ORANGE_RANGE.contains(rgb_to_hsv(other)), "{other:?}");
            assert!(!SEED_RED_TO_MAHOGANY_RANGE.contains(rgb_to_hsv(other)));
        }
    }

    #[test]
    fn hsv_round_trips_within_a_count() {
        for r in (0..=255u8).step_by(15) {
            for g in (0..=255u8).step_by(17) {
                for b in (0..=255u8).step_by(19) {
                    let back = hsv_to_rgb(rgb_to_hsv([r, g, b]));
                    for (x, y) in back.iter().zip([r, g, b]) {
                        assert!(x.abs_diff(y) <= 1, "{:?} -> {back:?}", [r, g, b]);
                    }
                }
            }
        }
    }

    #[test]
    fn colours_drawn_across_a_range_lie_in_it() {
        for range in [SEED_ORANGE_RANGE, SEED_RED_TO_MAHOGANY_RANGE] {
            for i in 0..=10 {
                for j in 0..=10 {
                    let t = [i as f64 / 10.0, j as f64 / 10.0, 1.0 - j as f64 / 10.0];
                    let c = range.at(t);
                    assert!(range.contains(c), "{c:?}");
                    // Through 8-bit RGB: within the range up to quantisation at its edges.
                    let back = rgb_to_hsv(hsv_to_rgb(range.at([
                        0.02 + 0.96 * t[0],
                        0.02 + 0.96 * t[1],
                        0.3 + 0.68 * t[2],
                    ])));
                    assert!(range.contains(back), "{back:?}");
                }
            }
        }
    }

    #[test]
    fn empty_and_out_of_space_ranges_are_named() {
        let ok = SEED_ORANGE_RANGE;
        assert_eq!(ok.problem(), None);
        let cases = [
            (
                HsvRange {
                    hue: [20.0, 20.0],
                    ..ok
                },
                "hue",
            ),
            (
                HsvRange {
                    hue: [20.0, 400.0],
                    ..ok
                },
                "hue",
            ),
            (
                HsvRange {
                    saturation: [0.9, 0.2],
                    ..ok
                },
                "saturation",
            ),
            (
                HsvRange {
                    saturation: [0.0, 2.0],
                    ..ok
                },
                "saturation",
            ),
            (
                HsvRange {
                    value: [200.0, 100.0],
                    ..ok
                },
                "value",
            ),
            (
                HsvRange {
                    value: [f64::NAN, 100.0],
                    ..ok
                },
                "finite",
            ),
        ];
        for (range, word) in cases {
            let p = range.problem().expect("a problem");
            assert!(p.contains(word), "{p}");
        }
        // Wrapping hue intervals.
        let red = SEED_RED_TO_MAHOGANY_RANGE;
        assert!(red.contains_hue(350.0) && red.contains_hue(0.0) && red.contains_hue(40.0));
        assert!(!red.contains_hue(100.0) && !red.contains_hue(300.0));
        assert!((red.hue_width() - 60.0).abs() < 1e-12);
    }
}
