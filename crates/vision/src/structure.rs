//! The static cell (table, wall) and the robot itself: what every depth frame sees that is
//! not an obstacle. Points are removed geometrically, against known boxes and the robot's
//! collision spheres at its current joints, so the pipeline works with or without labels.
//!
//! ## Depth noise measured on the cell
//!
//! A fixed tolerance around the boxes suits one sensor. Depth errors lie along the viewing
//! ray and grow with range, and how fast depends on the sensor: a time-of-flight camera errs
//! by millimetres at 2 m, an active-stereo camera quantises disparity and errs by centimetres
//! there (`z² · step / (f · b)`). Patches of a wall measured a few centimetres in front of it
//! are phantom obstacles.
//!
//! So each frame measures its own depth noise where it is unambiguous: behind the surfaces of
//! the static boxes. Nothing can be seen inside a table or a wall, so every measured point
//! inside one is a depth error, and how far it lies behind the surface the viewing ray entered
//! through is that error. [`StructureFilter::measure_depth_noise`] takes a high quantile of
//! those errors divided by the squared range (both sensor families err in proportion to `z²`),
//! which gives the tolerance at every range, also where the boxes showed few points; depth
//! noise is symmetric about the surface, so a point that far *in front* of a box along its ray
//! is as likely to be the box. The measured tolerance only widens the fixed one (never
//! narrows it) and is capped
//! ([`DepthNoiseParams::max_tolerance`]): an object closer to a wall than the sensor's own
//! error cannot be told from the wall by any filter. Query points that are not measurements
//! (a shadow's cells) use the fixed tolerance only: [`StructureFilter::is_static`] against
//! [`StructureFilter::is_static_measured`].
//!
//! For the same reason a measured point *behind* a box — its viewing ray passed through the
//! box before reaching it — is a depth error (time-of-flight multipath in a corner reads
//! several centimetres deep), not an obstacle: the static boxes are solid.

use glam::{DMat3, DVec3, Mat3, Vec3};
use serde::{Deserialize, Serialize};

use evade_kinematics::Pose;

/// A box of the static cell in the base frame (`base_from_box` places its centre).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct StaticBox {
    /// Name, for logs ("table", "wall").
    pub name: String,
    /// Pose of the box centre; axes along its edges.
    pub base_from_box: Pose,
    /// Edge lengths along the box's x, y, z, metres.
    pub size: [f64; 3],
}

impl StaticBox {
    /// An axis-aligned box.
    pub fn axis_aligned(name: &str, center: [f64; 3], size: [f64; 3]) -> StaticBox {
        StaticBox {
            name: name.into(),
            base_from_box: Pose::from_translation(DVec3::from_array(center)),
            size,
        }
    }

    /// The seed cell's table: 1 × 0.75 × 0.05 m at [0, 0.375, -0.035].
    pub fn seed_table() -> StaticBox {
        StaticBox::axis_aligned("table", [0.0, 0.375, -0.035], [1.0, 0.75, 0.05])
    }

    /// The seed cell's wall: 1 × 0.05 × 1 m at [0, -0.2, 0.1].
    pub fn seed_wall() -> StaticBox {
        StaticBox::axis_aligned("wall", [0.0, -0.2, 0.1], [1.0, 0.05, 1.0])
    }

    /// Highest z of the box (its top face when it is axis-aligned).
    pub fn top_z(&self) -> f64 {
        let r = self.base_from_box.rotation;
        let h = DVec3::from_array(self.size) * 0.5;
        self.base_from_box.translation.z
            + (r.x_axis.z.abs() * h.x + r.y_axis.z.abs() * h.y + r.z_axis.z.abs() * h.z)
    }

    /// Whether the box's footprint (its xy extent) covers the base-frame point `(x, y)`.
    pub fn covers_xy(&self, x: f64, y: f64, margin: f64) -> bool {
        let local = self.base_from_box.inverse().transform_point(DVec3::new(
            x,
            y,
            self.base_from_box.translation.z,
        ));
        local.x.abs() <= self.size[0] * 0.5 + margin && local.y.abs() <= self.size[1] * 0.5 + margin
    }

    fn prepared(&self, tolerance: f64) -> PreparedBox {
        let box_from_base = self.base_from_box.inverse();
        PreparedBox {
            rotation: box_from_base.rotation.as_mat3(),
            translation: box_from_base.translation.as_vec3(),
            half: (DVec3::from_array(self.size) * 0.5 + DVec3::splat(tolerance)).as_vec3(),
            exact: (DVec3::from_array(self.size) * 0.5).as_vec3(),
        }
    }
}

#[derive(Clone, Copy, Debug)]
struct PreparedBox {
    rotation: Mat3,
    translation: Vec3,
    /// Half extents with the fixed tolerance.
    half: Vec3,
    /// Half extents of the box itself.
    exact: Vec3,
}

impl PreparedBox {
    #[inline]
    fn local(&self, p: Vec3) -> Vec3 {
        self.rotation * p + self.translation
    }

    #[inline]
    fn contains(&self, p: Vec3) -> bool {
        let l = self.local(p);
        l.x.abs() <= self.half.x && l.y.abs() <= self.half.y && l.z.abs() <= self.half.z
    }

    /// The entry and exit parameters `(t0, t1)` of the ray `o + t·d` (box frame) through the
    /// box itself, if it meets it.
    #[inline]
    fn slab(&self, o: Vec3, d: Vec3) -> Option<(f32, f32)> {
        let (mut t0, mut t1) = (f32::NEG_INFINITY, f32::INFINITY);
        for k in 0..3 {
            let (ok, dk, h) = (o[k], d[k], self.exact[k]);
            if dk.abs() < 1e-12 {
                if ok.abs() > h {
                    return None;
                }
                continue;
            }
            let (a, b) = ((-h - ok) / dk, (h - ok) / dk);
            t0 = t0.max(a.min(b));
            t1 = t1.min(a.max(b));
        }
        (t0 <= t1).then_some((t0, t1))
    }

    /// How far `p` (range `r` from `viewpoint`) lies behind the surface its viewing ray
    /// entered the box through, if it lies inside the box itself.
    #[inline]
    fn depth_behind(&self, viewpoint: Vec3, p: Vec3, r: f32) -> Option<f32> {
        let l = self.local(p);
        if l.x.abs() > self.exact.x || l.y.abs() > self.exact.y || l.z.abs() > self.exact.z {
            return None;
        }
        let o = self.local(viewpoint);
        let (t0, _) = self.slab(o, (l - o) / r)?;
        // A viewpoint inside the box sees no surface of it.
        (t0 > 0.0).then_some(r - t0)
    }

    /// Whether the measured point `p` (range `r` from `viewpoint`) is this box by its viewing
    /// ray: the ray meets the box itself between `r` and `r + tolerance` (`p` at most
    /// `tolerance` in front of it), or passes through it before reaching `p` (behind it, where
    /// a solid box lets nothing be seen). One slab test for both.
    #[inline]
    fn explains_along_ray(&self, viewpoint: Vec3, p: Vec3, r: f32, tolerance: f32) -> bool {
        let o = self.local(viewpoint);
        let l = self.local(p);
        match self.slab(o, (l - o) / r) {
            Some((t0, t1)) => {
                let in_front = tolerance > 0.0 && t1 >= r && t0 <= r + tolerance;
                let behind = t0 > 0.0 && t1 < r;
                in_front || behind
            }
            None => false,
        }
    }
}

/// How [`StructureFilter::measure_depth_noise`] turns the errors behind the static boxes
/// into a tolerance along the viewing ray.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct DepthNoiseParams {
    /// Quantile of the range-normalised errors (`error / range²`) taken as the noise
    /// coefficient.
    pub quantile: f64,
    /// The coefficient is the quantile times `1 + margin` (the quantile is an estimate from
    /// one frame's points).
    pub margin: f64,
    /// Fewest errors a frame needs for a measurement (with fewer, the fixed tolerance alone).
    pub min_points: usize,
    /// Largest tolerance along the ray, metres (0: the measurement is off).
    pub max_tolerance: f64,
}

impl Default for DepthNoiseParams {
    fn default() -> Self {
        DepthNoiseParams {
            quantile: 0.99,
            margin: 0.1,
            min_points: 30,
            max_tolerance: 0.05,
        }
    }
}

/// The depth noise one frame showed behind the static boxes: a tolerance along the viewing
/// ray growing with the square of the range, as the depth error of time-of-flight and of
/// stereo sensors does (`coefficient · r²`, capped).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct DepthNoise {
    /// Where the frame was seen from; `None` until measured (or with the measurement off).
    viewpoint: Option<Vec3>,
    /// Metres of tolerance per square metre of range.
    pub coefficient: f32,
    /// The cap, metres.
    cap: f32,
    /// Errors measured (points inside the boxes).
    pub samples: usize,
}

impl DepthNoise {
    /// The tolerance along the ray at range `r`, metres (0 when nothing was measured).
    pub fn tolerance_at(&self, r: f32) -> f32 {
        if !r.is_finite() || r < 0.0 {
            return 0.0;
        }
        (self.coefficient * r * r).min(self.cap)
    }
}

/// A collision sphere of the robot in the base frame.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Sphere {
    /// Centre, metres.
    pub center: DVec3,
    /// Radius, metres.
    pub radius: f64,
}

/// Removes the static cell and the robot: a point is "structure" when it lies within
/// `static_tolerance` of a static box or within `self_padding` of a robot sphere.
#[derive(Clone, Debug)]
pub struct StructureFilter {
    boxes: Vec<PreparedBox>,
    spheres: Vec<(Vec3, f32)>,
    robot_min: Vec3,
    robot_max: Vec3,
    /// Measured depth noise (see the module docs); none until measured.
    noise: DepthNoise,
}

impl StructureFilter {
    /// A filter for these boxes and robot spheres (base frame).
    pub fn new(
        boxes: &[StaticBox],
        static_tolerance: f64,
        spheres: &[Sphere],
        self_padding: f64,
    ) -> StructureFilter {
        let spheres: Vec<(Vec3, f32)> = spheres
            .iter()
            .map(|s| (s.center.as_vec3(), (s.radius + self_padding) as f32))
            .collect();
        let (mut robot_min, mut robot_max) = (Vec3::splat(f32::MAX), Vec3::splat(f32::MIN));
        for (c, r) in &spheres {
            robot_min = robot_min.min(*c - Vec3::splat(*r));
            robot_max = robot_max.max(*c + Vec3::splat(*r));
        }
        StructureFilter {
            boxes: boxes.iter().map(|b| b.prepared(static_tolerance)).collect(),
            spheres,
            robot_min,
            robot_max,
            noise: DepthNoise::default(),
        }
    }

    /// Measures the depth noise behind the static boxes on the measured `points` (base
    /// frame, seen from `viewpoint`), and from then on lets [`Self::is_static_measured`] and
    /// [`Self::is_structure`] count a point that far in front of a box along its viewing ray
    /// as the box (see the module docs). Returns the measurement.
    pub fn measure_depth_noise(
        &mut self,
        points: &[Vec3],
        viewpoint: Vec3,
        params: &DepthNoiseParams,
    ) -> &DepthNoise {
        let cap = params.max_tolerance.max(0.0) as f32;
        let mut normalised: Vec<f32> = Vec::new();
        if cap > 0.0 {
            for &p in points {
                let r = (p - viewpoint).length();
                if !r.is_finite() || r <= 0.0 {
                    continue;
                }
                if let Some(e) = self
                    .boxes
                    .iter()
                    .filter_map(|b| b.depth_behind(viewpoint, p, r))
                    .reduce(f32::min)
                {
                    normalised.push(e / (r * r));
                }
            }
        }
        let samples = normalised.len();
        let coefficient = if samples >= params.min_points.max(1) {
            let k = ((samples - 1) as f64 * params.quantile.clamp(0.0, 1.0)).round() as usize;
            *normalised.select_nth_unstable_by(k, f32::total_cmp).1
                * (1.0 + params.margin.max(0.0) as f32)
        } else {
            0.0
        };
        self.noise = DepthNoise {
            viewpoint: (cap > 0.0).then_some(viewpoint),
            coefficient,
            cap,
            samples,
        };
        &self.noise
    }

    /// The depth noise measured last ([`Self::measure_depth_noise`]).
    pub fn depth_noise(&self) -> &DepthNoise {
        &self.noise
    }

    /// Whether the point belongs to the static cell (within the fixed tolerance of a box).
    /// For any point, measured or not.
    #[inline]
    pub fn is_static(&self, p: Vec3) -> bool {
        self.boxes.iter().any(|b| b.contains(p))
    }

    /// Whether the measured point belongs to the static cell: within the fixed tolerance of a
    /// box, in front of one along its viewing ray by no more than the measured depth noise at
    /// its range, or behind one (a depth error: the boxes are solid). The last two once the
    /// noise is measured ([`Self::measure_depth_noise`]).
    #[inline]
    pub fn is_static_measured(&self, p: Vec3) -> bool {
        if self.is_static(p) {
            return true;
        }
        let Some(vp) = self.noise.viewpoint else {
            return false;
        };
        let r = (p - vp).length();
        let t = self.noise.tolerance_at(r);
        self.boxes.iter().any(|b| b.explains_along_ray(vp, p, r, t))
    }

    /// Whether the point lies on (within the padding of) the robot.
    #[inline]
    pub fn is_robot(&self, p: Vec3) -> bool {
        if p.cmplt(self.robot_min).any() || p.cmpgt(self.robot_max).any() {
            return false;
        }
        self.spheres
            .iter()
            .any(|(c, r)| (p - *c).length_squared() <= r * r)
    }

    /// Whether the measured point is structure (static, measured noise included, or robot).
    #[inline]
    pub fn is_structure(&self, p: Vec3) -> bool {
        self.is_static_measured(p) || self.is_robot(p)
    }
}

/// The rotation that turns a yaw angle about base z into a matrix (for boxes on the table).
pub fn yaw_rotation(yaw: f64) -> DMat3 {
    DMat3::from_rotation_z(yaw)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn seed_cell_geometry() {
        let t = StaticBox::seed_table();
        assert!((t.top_z() + 0.01).abs() < 1e-12);
        assert!(t.covers_xy(0.4, 0.7, 0.0) && !t.covers_xy(0.4, 0.8, 0.0));
        let f = StructureFilter::new(&[t, StaticBox::seed_wall()], 0.01, &[], 0.0);
        assert!(f.is_static(Vec3::new(0.2, 0.3, -0.005)));
        assert!(!f.is_static(Vec3::new(0.2, 0.3, 0.01)));
        assert!(f.is_static(Vec3::new(0.0, -0.17, 0.5)));
        assert!(!f.is_static(Vec3::new(0.0, -0.16, 0.5)));
    }

    /// Wall points seen from about 1.9 m with depth errors along the ray, uniform in ±`e` at
    /// 1.95 m and in proportion to range² (the wall's front face is at y = -0.175).
    fn noisy_wall(viewpoint: Vec3, e: f32, n: usize) -> Vec<Vec3> {
        let mut seed = 12345u64;
        let mut uniform = move || {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((seed >> 33) as f32 / (1u64 << 31) as f32) * 2.0 - 1.0
        };
        (0..n)
            .map(|_| {
                let surface = Vec3::new(0.4 * uniform(), -0.175, 0.3 + 0.3 * uniform());
                let ray = surface - viewpoint;
                let r = ray.length();
                surface + ray / r * (e * (r / 1.95).powi(2) * uniform())
            })
            .collect()
    }

    #[test]
    fn measured_depth_noise_widens_the_tolerance_along_the_ray_only() {
        let viewpoint = Vec3::new(0.0, 1.75, 0.3);
        let wall = StaticBox::seed_wall();
        let params = DepthNoiseParams::default();
        // Stereo-like errors of ±3.5 cm: the fixed 1.5 cm leaves points in front of the wall.
        let points = noisy_wall(viewpoint, 0.035, 4000);
        let mut f = StructureFilter::new(std::slice::from_ref(&wall), 0.015, &[], 0.0);
        let fixed_left = points.iter().filter(|p| !f.is_structure(**p)).count();
        assert!(fixed_left > 400, "{fixed_left}");
        let noise = f.measure_depth_noise(&points, viewpoint, &params).clone();
        assert!(noise.samples > 1500, "{noise:?}");
        let t = noise.tolerance_at(1.95);
        assert!((0.033..=0.04).contains(&t), "measured {t} at 1.95 m");
        // It scales with range².
        assert!((noise.tolerance_at(0.975) - t / 4.0).abs() < 1e-6);
        let left = points.iter().filter(|p| !f.is_structure(**p)).count();
        assert!(left * 50 < points.len(), "{left} of {} left", points.len());
        // An object 6 cm in front of the wall stays; so does a point beside the wall at the
        // same range (its ray meets no box).
        assert!(!f.is_structure(Vec3::new(0.0, -0.115, 0.3)));
        assert!(!f.is_structure(Vec3::new(0.7, -0.145, 0.3)));
        // A point 3 cm in front is the wall for a measured point, not for a query point.
        let p = Vec3::new(0.1, -0.145, 0.3);
        assert!(f.is_static_measured(p) && !f.is_static(p));
        // Behind the wall (beyond its back face and tolerance): a depth error.
        let p = Vec3::new(0.1, -0.3, 0.3);
        assert!(f.is_static_measured(p) && !f.is_static(p));
    }

    #[test]
    fn small_noise_keeps_the_fixed_tolerance_and_the_cap_holds() {
        let viewpoint = Vec3::new(0.0, 1.75, 0.3);
        let wall = StaticBox::seed_wall();
        // Time-of-flight-like ±4 mm: measured tolerance ≤ 4 mm, the fixed 1.5 cm decides.
        let points = noisy_wall(viewpoint, 0.004, 2000);
        let mut f = StructureFilter::new(std::slice::from_ref(&wall), 0.015, &[], 0.0);
        let t = f
            .measure_depth_noise(&points, viewpoint, &DepthNoiseParams::default())
            .tolerance_at(1.95);
        assert!(t <= 0.0045, "{t}");
        assert!(!f.is_structure(Vec3::new(0.0, -0.155, 0.3)));
        // ±20 cm errors are capped at max_tolerance.
        let points = noisy_wall(viewpoint, 0.2, 2000);
        let params = DepthNoiseParams {
            max_tolerance: 0.04,
            ..DepthNoiseParams::default()
        };
        let t = f
            .measure_depth_noise(&points, viewpoint, &params)
            .tolerance_at(1.95);
        assert!((t - 0.04).abs() < 1e-6, "{t}");
        // Off: nothing measured.
        let off = DepthNoiseParams {
            max_tolerance: 0.0,
            ..DepthNoiseParams::default()
        };
        let n = f.measure_depth_noise(&points, viewpoint, &off);
        assert_eq!((n.samples, n.tolerance_at(1.95)), (0, 0.0));
    }

    #[test]
    fn depth_behind_is_measured_from_the_face_the_ray_entered() {
        let wall = StaticBox::seed_wall().prepared(0.0);
        let viewpoint = Vec3::new(0.0, 1.75, 0.3);
        // 4 cm behind the front face of a 5 cm wall: 1 cm from its back face, 4 cm behind
        // the face the camera sees.
        let p = Vec3::new(0.0, -0.215, 0.3);
        let r = (p - viewpoint).length();
        let e = wall.depth_behind(viewpoint, p, r).unwrap();
        assert!((e - 0.04).abs() < 1e-4, "{e}");
        assert!(
            wall.depth_behind(viewpoint, Vec3::new(0.0, -0.1, 0.3), 1.85)
                .is_none()
        );
    }

    #[test]
    fn robot_spheres_with_padding() {
        let s = [Sphere {
            center: DVec3::new(0.0, 0.0, 0.1),
            radius: 0.05,
        }];
        let f = StructureFilter::new(&[], 0.0, &s, 0.02);
        assert!(f.is_robot(Vec3::new(0.069, 0.0, 0.1)));
        assert!(!f.is_robot(Vec3::new(0.071, 0.0, 0.1)));
        assert!(!StructureFilter::new(&[], 0.0, &[], 0.02).is_robot(Vec3::ZERO));
    }

    #[test]
    fn rotated_box() {
        let b = StaticBox {
            name: "b".into(),
            base_from_box: Pose::new(yaw_rotation(std::f64::consts::FRAC_PI_2), DVec3::ZERO),
            size: [1.0, 0.1, 0.1],
        };
        let f = StructureFilter::new(&[b], 0.0, &[], 0.0);
        assert!(f.is_static(Vec3::new(0.0, 0.45, 0.0)));
        assert!(!f.is_static(Vec3::new(0.45, 0.0, 0.0)));
    }
}
