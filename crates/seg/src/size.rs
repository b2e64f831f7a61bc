//! The object-size check: a labelled region too small to be of its class takes the class its
//! size allows.
//!
//! The network judges a pixel by its colour and its neighbourhood (33×33 pixels for the
//! refiner, a few cells for the network). Two of the seed's classes differ mostly in size: the
//! mahogany cylinder is the orange one's colour at about half the brightness, so under the
//! random light of the simulated cell a brightly lit mahogany cylinder looks orange, and the
//! network labels part or all of it obj1. Its size (Ø 8 × 8 cm against Ø 16 × 20 cm) tells
//! them apart, and depth measures it.
//!
//! [`SizeCheck::apply`] groups the pixels of the sized classes into regions (4-connected,
//! without a depth jump), measures each region's visible width and height in metres from the
//! image extent at its median depth and the camera's focal length, and asks whether the
//! camera saw the whole object: an outline mostly free of nearer occluders (the table an
//! object stands on is no occluder; missing depth at a silhouette is looked through for a
//! few pixels; the image border hides). A whole object smaller than a class's smallest
//! instance is not of that class. The pixels of a ruled-out class take the most frequent class
//! of the region that is not ruled out, or, when every label is ruled out, the one sized class
//! whose range the region fits.
//!
//! Only *too small* rules a class out. A region larger than a class allows may be several
//! touching objects (regions merge objects, never split them), so size is no evidence against
//! the smaller class; and a partly hidden object may look smaller than it is, so a region with
//! a hidden outline rules nothing out.
//!
//! The width is taken along the image rows and the height along its columns: the camera is
//! assumed upright (as the seed's Kinect and the simulated camera are). A roll of up to about
//! 45° makes both extents of an upright object larger, which only makes the check rule out
//! less; a camera on its side swaps them, which the seed's two sizes survive (obj1 turned is
//! still no smaller than obj1 may be) but other classes might not.
//!
//! What it is not: an object fit. The vision crate fits cylinders in the robot's frame and
//! re-decides classes there too; this check runs on the image so that the segmenter's own
//! labels (`evade seg predict`, `seg eval`) are right.

use serde::{Deserialize, Serialize};

use crate::SegError;

/// A class whose objects have a known size.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SizedClass {
    /// Class id.
    pub class: u8,
    /// Nominal visible width (a cylinder's diameter), metres.
    pub width: f64,
    /// Nominal visible height, metres.
    pub height: f64,
}

/// The pinhole focal lengths of the camera that took a frame, pixels.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Focal {
    /// Along the image rows.
    pub fx: f64,
    /// Along the image columns.
    pub fy: f64,
}

/// The check's classes and thresholds.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SizeCheck {
    /// The sized classes.
    pub classes: Vec<SizedClass>,
    /// Objects of a class are within this share of its nominal size (the simulated cell draws
    /// them within ±25 %).
    pub tolerance: f64,
    /// Further share allowed for the measurement (pixel quantisation, silhouette edges).
    pub margin: f64,
    /// A region whose outline is hidden over more than this share is not a whole view.
    pub max_hidden: f64,
    /// Regions with fewer pixels are left alone.
    pub min_pixels: usize,
    /// Neighbouring pixels further apart in depth than this (metres) are not one surface, and
    /// a neighbour this much nearer hides what lies behind it.
    pub depth_step: f32,
    /// Missing depth at a region's outline is looked through for this many pixels.
    pub gap: usize,
    /// A nearer neighbour of this class (the table) is what objects stand on, not an occluder.
    pub support: Option<u8>,
    /// Classes that lie behind every object (the background beyond the cell, the wall): a
    /// neighbour of theirs without depth (out of range) hides nothing.
    pub behind: Vec<u8>,
}

impl SizeCheck {
    /// A check of `classes` with the thresholds chosen on the tuning frames (the
    /// hidden-outline share 0.3 over 0.1, 0.2 and 0.5; the others did not matter there).
    pub fn new(classes: Vec<SizedClass>, support: Option<u8>, behind: Vec<u8>) -> Self {
        SizeCheck {
            classes,
            tolerance: 0.25,
            margin: 0.1,
            max_hidden: 0.3,
            min_pixels: 50,
            depth_step: 0.03,
            gap: 5,
            support,
            behind,
        }
    }

    /// The seed's cell with the simulated camera's label ids: obj1 (1) a Ø 16 × 20 cm
    /// cylinder, obj2 (2) Ø 8 × 8 cm, standing on the table (5), in front of the background
    /// (0) and the wall (6). (`evade` builds its check from the perception config's known
    /// objects, whose default this is.)
    pub fn seed() -> Self {
        SizeCheck::new(
            vec![
                SizedClass {
                    class: 1,
                    width: 0.16,
                    height: 0.20,
                },
                SizedClass {
                    class: 2,
                    width: 0.08,
                    height: 0.08,
                },
            ],
            Some(5),
            vec![0, 6],
        )
    }

    /// Refuses thresholds that make no sense, naming the field.
    pub fn validate(&self) -> Result<(), SegError> {
        let bad = |what: &str, v: f64| {
            Err(SegError::BadInput(format!(
                "size check {what} = {v}: out of range"
            )))
        };
        for c in &self.classes {
            if !(c.width.is_finite() && c.width > 0.0) {
                return bad("class width", c.width);
            }
            if !(c.height.is_finite() && c.height > 0.0) {
                return bad("class height", c.height);
            }
        }
        if !(0.0..1.0).contains(&self.tolerance) {
            return bad("tolerance", self.tolerance);
        }
        if !(0.0..1.0).contains(&self.margin) {
            return bad("margin", self.margin);
        }
        if !(0.0..=1.0).contains(&self.max_hidden) {
            return bad("max_hidden", self.max_hidden);
        }
        if !(self.depth_step.is_finite() && self.depth_step > 0.0) {
            return bad("depth_step", f64::from(self.depth_step));
        }
        Ok(())
    }

    /// Re-labels, in place, the regions of `labels` too small for their class (see the
    /// module doc). `labels` and `depth` (metres; `≤ 0` or non-finite = no reading) are
    /// `width × height`, row-major. Returns what was changed.
    pub fn apply(
        &self,
        width: usize,
        height: usize,
        depth: &[f32],
        focal: Focal,
        labels: &mut [u8],
    ) -> Result<Vec<SizeDecision>, SegError> {
        let n = width * height;
        if labels.len() != n || depth.len() != n {
            return Err(SegError::BadInput(format!(
                "a {width}×{height} frame needs {n} labels and depths, got {} and {}",
                labels.len(),
                depth.len()
            )));
        }
        if !(focal.fx.is_finite() && focal.fx > 0.0 && focal.fy.is_finite() && focal.fy > 0.0) {
            return Err(SegError::BadInput(format!(
                "focal lengths {} × {} px: expected positive numbers",
                focal.fx, focal.fy
            )));
        }
        self.validate()?;
        if self.classes.is_empty() {
            return Ok(Vec::new());
        }
        let mut grid = Grid::new(self, width, height, depth);
        let mut decisions = Vec::new();
        let (mut members, mut stack, mut depths) = (Vec::new(), Vec::new(), Vec::new());
        let mut next: u32 = 0;
        let mut from = 0;
        // The next pixel of a sized class (a tight scan: most of a frame is not).
        while let Some(offset) = labels[from..].iter().position(|&l| grid.slot(l).is_some()) {
            let seed = from + offset;
            from = seed + 1;
            if grid.region[seed] != NONE || !grid.valid(seed) {
                continue;
            }
            let id = next;
            next += 1;
            grid.flood(seed, id, labels, self.depth_step, &mut stack, &mut members);
            if members.len() < self.min_pixels {
                continue;
            }
            let Some(mut d) = self.decide(&grid, focal, labels, id, &members, &mut depths) else {
                continue;
            };
            for &i in &members {
                if d.ruled_out.contains(&labels[i]) {
                    labels[i] = d.to;
                }
            }
            // The pixels without depth at its silhouette (in no region) go with it, where they
            // carry a ruled-out class. Slivers the depth step cut off the silhouette are left
            // alone: on the tuning frames they were as often of the touching object.
            for &i in &members {
                for j in grid.neighbours(i) {
                    if !grid.valid(j) && d.ruled_out.contains(&labels[j]) {
                        labels[j] = d.to;
                        d.relabelled += 1;
                    }
                }
            }
            tracing::debug!(
                pixels = d.pixels,
                relabelled = d.relabelled,
                to = d.to,
                width_m = d.width,
                height_m = d.height,
                hidden = d.hidden,
                "size check re-labelled a region"
            );
            decisions.push(d);
        }
        Ok(decisions)
    }

    /// The decision for region `id` (its pixels `members`), if its size rules out one of its
    /// labels. `depths` is scratch space.
    fn decide(
        &self,
        grid: &Grid,
        focal: Focal,
        labels: &[u8],
        id: u32,
        members: &[usize],
        depths: &mut Vec<f32>,
    ) -> Option<SizeDecision> {
        let (mut x0, mut x1, mut y0, mut y1) = (usize::MAX, 0, usize::MAX, 0);
        let mut counts = vec![0usize; self.classes.len()];
        depths.clear();
        for &i in members {
            let (x, y) = (i % grid.width, i / grid.width);
            x0 = x0.min(x);
            x1 = x1.max(x);
            y0 = y0.min(y);
            y1 = y1.max(y);
            if let Some(k) = grid.slot(labels[i]) {
                counts[k] += 1;
            }
            depths.push(grid.depth[i]);
        }
        let mid = depths.len() / 2;
        let z = f64::from(*depths.select_nth_unstable_by(mid, f32::total_cmp).1);
        let w = (x1 - x0 + 1) as f64 * z / focal.fx;
        let h = (y1 - y0 + 1) as f64 * z / focal.fy;
        let hidden = self.hidden_share(grid, labels, id, members);
        let whole = hidden <= self.max_hidden;
        let low = (1.0 - self.tolerance) * (1.0 - self.margin);
        let high = (1.0 + self.tolerance) * (1.0 + self.margin);
        let ruled_out: Vec<usize> = (0..self.classes.len())
            .filter(|&k| {
                let c = &self.classes[k];
                whole && (w < c.width * low || h < c.height * low)
            })
            .collect();
        let relabelled: usize = ruled_out.iter().map(|&k| counts[k]).sum();
        if relabelled == 0 {
            return None;
        }
        let kept = (0..self.classes.len()).filter(|k| !ruled_out.contains(k));
        let to = match kept
            .clone()
            .filter(|&k| counts[k] > 0)
            .max_by_key(|&k| counts[k])
        {
            Some(k) => k,
            None => {
                let mut fits = kept.filter(|&k| {
                    let c = &self.classes[k];
                    w <= c.width * high && h <= c.height * high
                });
                match (fits.next(), fits.next()) {
                    (Some(k), None) => k,
                    _ => return None,
                }
            }
        };
        Some(SizeDecision {
            pixels: members.len(),
            relabelled,
            ruled_out: ruled_out.iter().map(|&k| self.classes[k].class).collect(),
            to: self.classes[to].class,
            width: w,
            height: h,
            hidden,
        })
    }

    /// The share of a region's outline (pixel edges to a pixel outside it) behind which the
    /// object may go on unseen: the image border, depth missing for more than
    /// [`SizeCheck::gap`] pixels (unless labelled as something behind), or a nearer
    /// neighbour that is not the support.
    fn hidden_share(&self, grid: &Grid, labels: &[u8], id: u32, members: &[usize]) -> f64 {
        let (width, height) = (grid.width as isize, grid.height as isize);
        let at = |x: isize, y: isize| {
            (x >= 0 && y >= 0 && x < width && y < height)
                .then(|| y as usize * grid.width + x as usize)
        };
        let (mut outline, mut hidden) = (0usize, 0usize);
        for &i in members {
            let (x, y) = ((i % grid.width) as isize, (i / grid.width) as isize);
            for (dx, dy) in [(-1isize, 0isize), (1, 0), (0, -1), (0, 1)] {
                let (mut nx, mut ny) = (x + dx, y + dy);
                if at(nx, ny).is_some_and(|j| grid.region[j] == id) {
                    continue;
                }
                outline += 1;
                let mut steps = 0;
                while at(nx, ny).is_some_and(|j| !grid.valid(j)) && steps < self.gap {
                    nx += dx;
                    ny += dy;
                    steps += 1;
                }
                let occluder = match at(nx, ny) {
                    None => true,
                    Some(j) if grid.valid(j) => {
                        grid.depth[j] < grid.depth[i] - self.depth_step
                            && Some(labels[j]) != self.support
                    }
                    Some(j) => !self.behind.contains(&labels[j]),
                };
                hidden += usize::from(occluder);
            }
        }
        if outline == 0 {
            return 1.0;
        }
        hidden as f64 / outline as f64
    }
}

/// No region.
const NONE: u32 = u32::MAX;

/// A frame as the check walks it: its depth, which labels are sized, and the region of each
/// pixel found so far.
struct Grid<'a> {
    width: usize,
    height: usize,
    depth: &'a [f32],
    /// Index in [`SizeCheck::classes`] of each label; `u8::MAX` for the others.
    slots: [u8; 256],
    /// Region of each pixel ([`NONE`]: none yet, or not of a sized class with depth).
    region: Vec<u32>,
}

impl<'a> Grid<'a> {
    fn new(check: &SizeCheck, width: usize, height: usize, depth: &'a [f32]) -> Self {
        let mut slots = [u8::MAX; 256];
        for (k, c) in check.classes.iter().enumerate().rev() {
            slots[c.class as usize] = k as u8;
        }
        Grid {
            width,
            height,
            depth,
            slots,
            region: vec![NONE; width * height],
        }
    }

    /// The index of `label`'s class among the sized ones.
    #[inline]
    fn slot(&self, label: u8) -> Option<usize> {
        let k = self.slots[label as usize];
        (k != u8::MAX).then_some(k as usize)
    }

    /// Whether pixel `i` has a depth reading.
    #[inline]
    fn valid(&self, i: usize) -> bool {
        self.depth[i].is_finite() && self.depth[i] > 0.0
    }

    /// The 4-neighbours of pixel `i` inside the frame.
    fn neighbours(&self, i: usize) -> impl Iterator<Item = usize> + use<> {
        let (width, height) = (self.width, self.height);
        let (x, y) = (i % width, i / width);
        [
            (i.wrapping_sub(1), x > 0),
            (i + 1, x + 1 < width),
            (i.wrapping_sub(width), y > 0),
            (i + width, y + 1 < height),
        ]
        .into_iter()
        .filter_map(|(j, ok)| ok.then_some(j))
    }

    /// Marks region `id`: the pixels of a sized class reached from `seed` through
    /// neighbours with depth less than `step` apart, into `members`.
    fn flood(
        &mut self,
        seed: usize,
        id: u32,
        labels: &[u8],
        step: f32,
        stack: &mut Vec<usize>,
        members: &mut Vec<usize>,
    ) {
        members.clear();
        self.region[seed] = id;
        stack.push(seed);
        while let Some(i) = stack.pop() {
            members.push(i);
            for j in self.neighbours(i) {
                if self.slot(labels[j]).is_some()
                    && self.region[j] == NONE
                    && self.valid(j)
                    && (self.depth[j] - self.depth[i]).abs() < step
                {
                    self.region[j] = id;
                    stack.push(j);
                }
            }
        }
    }
}

/// One region the check re-labelled.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SizeDecision {
    /// Pixels of the region.
    pub pixels: usize,
    /// Pixels whose label changed.
    pub relabelled: usize,
    /// The classes its size ruled out.
    pub ruled_out: Vec<u8>,
    /// The class they took.
    pub to: u8,
    /// Visible width, metres.
    pub width: f64,
    /// Visible height, metres.
    pub height: f64,
    /// Share of the outline that was hidden.
    pub hidden: f64,
}

#[cfg(test)]
mod tests {
    use super::*;

    const W: usize = 200;
    const H: usize = 120;
    const F: Focal = Focal {
        fx: 500.0,
        fy: 500.0,
    };
    const TABLE: u8 = 5;

    fn check() -> SizeCheck {
        SizeCheck::seed()
    }

    /// A frame of a far wall (class 6, 3 m) with a table (class 5) below row 100 at 1 m.
    fn frame() -> (Vec<f32>, Vec<u8>) {
        let mut depth = vec![3.0f32; W * H];
        let mut labels = vec![6u8; W * H];
        for y in 100..H {
            for x in 0..W {
                depth[y * W + x] = 0.9;
                labels[y * W + x] = TABLE;
            }
        }
        (depth, labels)
    }

    /// Paints a rectangle of `w × h` metres at depth `z` whose bottom edge is row 99, with
    /// `label(x, y)` (pixel offsets in the rectangle).
    fn paint(
        depth: &mut [f32],
        labels: &mut [u8],
        x0: usize,
        z: f32,
        (w, h): (f64, f64),
        label: impl Fn(usize, usize) -> u8,
    ) -> (usize, usize) {
        let pw = (w * F.fx / f64::from(z)).round() as usize;
        let ph = (h * F.fy / f64::from(z)).round() as usize;
        for dy in 0..ph {
            for dx in 0..pw {
                let i = (99 - dy) * W + x0 + dx;
                depth[i] = z;
                labels[i] = label(dx, dy);
            }
        }
        (pw, ph)
    }

    /// Asserts that `c` changes nothing in the frame.
    fn leaves_alone(c: &SizeCheck, depth: &[f32], labels: &[u8]) {
        let mut after = labels.to_vec();
        let d = c.apply(W, H, depth, F, &mut after).unwrap();
        assert!(d.is_empty(), "{d:?}");
        assert_eq!(after, labels);
    }

    #[test]
    fn a_small_whole_object_labelled_partly_obj1_becomes_obj2() {
        let (mut depth, mut labels) = frame();
        // An 8 × 8 cm object at 1 m, its left half labelled obj1.
        let (pw, ph) = paint(&mut depth, &mut labels, 50, 1.0, (0.08, 0.08), |dx, _| {
            if dx < 20 { 1 } else { 2 }
        });
        let d = check().apply(W, H, &depth, F, &mut labels).unwrap();
        assert_eq!(d.len(), 1, "{d:?}");
        assert_eq!((d[0].ruled_out.as_slice(), d[0].to), (&[1u8][..], 2));
        assert_eq!(d[0].relabelled, 20 * ph);
        assert!((d[0].width - 0.08).abs() < 0.005 && (d[0].height - 0.08).abs() < 0.005);
        assert!(
            d[0].hidden < 0.05,
            "the table below is support: {}",
            d[0].hidden
        );
        assert!(labels.iter().all(|&l| l != 1));
        assert_eq!(labels.iter().filter(|&&l| l == 2).count(), pw * ph);
    }

    #[test]
    fn a_small_whole_object_labelled_all_obj1_becomes_the_class_its_size_fits() {
        let (mut depth, mut labels) = frame();
        paint(&mut depth, &mut labels, 50, 1.2, (0.09, 0.07), |_, _| 1);
        let d = check().apply(W, H, &depth, F, &mut labels).unwrap();
        assert_eq!(d.len(), 1);
        assert_eq!(d[0].to, 2);
        assert!(labels.iter().all(|&l| l != 1));
    }

    #[test]
    fn a_large_object_keeps_its_labels_even_with_some_obj2() {
        let (mut depth, mut labels) = frame();
        // Ø 16 × 20 cm at 1.5 m: too big for obj2, but big is no evidence (merged objects).
        let (mut depth2, mut labels2) = (depth.clone(), labels.clone());
        paint(&mut depth, &mut labels, 40, 1.5, (0.16, 0.20), |dx, _| {
            if dx < 10 { 2 } else { 1 }
        });
        leaves_alone(&check(), &depth, &labels);
        // Two obj2 side by side, one region 16 cm wide: still obj2.
        paint(&mut depth2, &mut labels2, 40, 1.5, (0.16, 0.08), |_, _| 2);
        leaves_alone(&check(), &depth2, &labels2);
    }

    #[test]
    fn a_hidden_object_is_not_judged_by_its_visible_size() {
        let (mut depth, mut labels) = frame();
        // An obj1 of which only 8 × 8 cm shows below and right of a nearer box (the robot,
        // class 4).
        let (pw, ph) = paint(&mut depth, &mut labels, 50, 1.4, (0.08, 0.08), |_, _| 1);
        for y in 20..100 {
            for x in 10..(50 + pw + 10) {
                if x < 50 || y < 100 - ph {
                    depth[y * W + x] = 1.0;
                    labels[y * W + x] = 4;
                }
            }
        }
        // And the image border hides as much of one cut off at the right edge.
        for y in 60..100 {
            for x in (W - 22)..W {
                depth[y * W + x] = 1.3;
                labels[y * W + x] = 1;
            }
        }
        leaves_alone(&check(), &depth, &labels);
        // Taken for whole views, both would be re-labelled.
        let mut c = check();
        c.max_hidden = 1.0;
        assert_eq!(c.apply(W, H, &depth, F, &mut labels).unwrap().len(), 2);
    }

    #[test]
    fn missing_depth_at_the_silhouette_is_looked_through() {
        let (mut depth, mut labels) = frame();
        let (pw, ph) = paint(&mut depth, &mut labels, 50, 1.0, (0.08, 0.08), |dx, _| {
            if dx < 20 { 1 } else { 2 }
        });
        // A two-pixel ring of missing depth around the object, as at real silhouettes,
        // labelled as nothing behind (the robot: it could be in front).
        for y in (99 - ph - 1)..100 {
            for x in 48..(50 + pw + 2) {
                let inside = y > 99 - ph && x >= 50 && x < 50 + pw;
                if !inside {
                    depth[y * W + x] = 0.0;
                    labels[y * W + x] = 4;
                }
            }
        }
        let d = check().apply(W, H, &depth, F, &mut labels).unwrap();
        assert_eq!(d.len(), 1, "{d:?}");
        assert!(d[0].hidden < 0.3);
        // With no look-through, the ring hides the whole outline.
        let (depth2, mut labels2) = (depth.clone(), labels.clone());
        labels2
            .iter_mut()
            .filter(|l| **l == 2)
            .take(5)
            .for_each(|l| *l = 1);
        let mut c = check();
        c.gap = 0;
        leaves_alone(&c, &depth2, &labels2);
        // Missing depth labelled as something behind (the background, out of range) hides
        // nothing, however wide.
        for (l, d) in labels2.iter_mut().zip(&depth2) {
            if *d == 0.0 {
                *l = 0;
            }
        }
        let d = c.apply(W, H, &depth2, F, &mut labels2).unwrap();
        assert_eq!(d.len(), 1, "{d:?}");
        assert_eq!(d[0].hidden, 0.0);
    }

    #[test]
    fn silhouette_pixels_without_depth_go_with_their_region() {
        let (mut depth, mut labels) = frame();
        let (pw, ph) = paint(&mut depth, &mut labels, 50, 1.0, (0.08, 0.08), |dx, _| {
            if dx < 20 { 1 } else { 2 }
        });
        // The object's left column has no depth and is labelled obj1, like a silhouette
        // edge; so is a column of a speck far from it.
        for dy in 0..ph {
            let y = 99 - dy;
            depth[y * W + 50] = 0.0;
            depth[y * W + 150] = 0.0;
            labels[y * W + 150] = 1;
        }
        let d = check().apply(W, H, &depth, F, &mut labels).unwrap();
        assert_eq!(d.len(), 1, "{d:?}");
        assert_eq!(d[0].relabelled, 20 * ph);
        assert!((0..ph).all(|dy| labels[(99 - dy) * W + 50] == 2));
        assert!((0..ph).all(|dy| labels[(99 - dy) * W + 150] == 1));
        assert_eq!(labels.iter().filter(|&&l| l == 2).count(), pw * ph);
    }

    #[test]
    fn a_depth_jump_splits_regions() {
        let (mut depth, mut labels) = frame();
        // A small obj2 at 1.0 m in front of a big obj1 at 1.3 m whose pixels touch it.
        paint(&mut depth, &mut labels, 30, 1.3, (0.16, 0.20), |_, _| 1);
        paint(&mut depth, &mut labels, 60, 1.0, (0.08, 0.08), |dx, _| {
            if dx < 10 { 1 } else { 2 }
        });
        let d = check().apply(W, H, &depth, F, &mut labels).unwrap();
        assert_eq!(d.len(), 1, "{d:?}");
        assert_eq!(d[0].pixels, 40 * 40);
        // The big one keeps obj1.
        assert_eq!(labels[99 * W + 31], 1);
    }

    #[test]
    fn bad_input_is_refused() {
        let (depth, mut labels) = frame();
        let c = check();
        assert!(c.apply(W, H - 1, &depth, F, &mut labels).is_err());
        assert!(
            c.apply(W, H, &depth, Focal { fx: 0.0, fy: 500.0 }, &mut labels)
                .is_err()
        );
        let mut bad = check();
        bad.tolerance = 1.5;
        assert!(bad.apply(W, H, &depth, F, &mut labels).is_err());
        bad = check();
        bad.classes[0].width = f64::NAN;
        assert!(bad.validate().is_err());
    }
}
