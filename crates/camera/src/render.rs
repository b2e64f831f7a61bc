//! The ray caster: analytic ray–primitive intersection of boxes, capped cylinders, spheres and
//! capsules, tile culling with per-primitive screen-space bounds, Lambert shading and a
//! time-of-flight sensor model, in parallel over bands of image rows.
//!
//! Rays are built in the camera frame as `(x, y, 1)` (normalised image coordinates, distortion
//! removed), so the ray parameter of a hit *is* the depth along the optical axis. Each primitive
//! is intersected in its own frame: the camera origin in that frame and the camera-to-local
//! rotation are computed once per frame, so a ray costs one 3×3 product per candidate.
//!
//! Noise is drawn from a counter-based hash of (seed, pixel, stream), never from a shared
//! generator, so an image is the same whatever the thread count or scheduling.

use evade_kinematics::Pose;
use glam::DVec3;
use rayon::prelude::*;

use crate::frame::{CameraInfo, DepthImage, Frame, LabelImage, RgbImage};
use crate::labels;

/// The solid primitives the camera can see, each in its own local frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Solid {
    /// Axis-aligned box centred at the origin with these half extents.
    Box {
        /// Half extents along local x, y, z, metres.
        half: DVec3,
    },
    /// Capped cylinder along local z, centred at the origin.
    Cylinder {
        /// Radius, metres.
        radius: f64,
        /// Half of the height, metres.
        half_height: f64,
    },
    /// Sphere centred at the origin.
    Sphere {
        /// Radius, metres.
        radius: f64,
    },
    /// Capsule: the points within `radius` of the segment from `(0,0,−half_length)` to
    /// `(0,0,half_length)`.
    Capsule {
        /// Radius, metres.
        radius: f64,
        /// Half of the segment length, metres.
        half_length: f64,
    },
}

impl Solid {
    /// Half extents of the solid's local axis-aligned bounding box.
    pub fn local_half_extents(&self) -> DVec3 {
        match *self {
            Solid::Box { half } => half,
            Solid::Cylinder {
                radius,
                half_height,
            } => DVec3::new(radius, radius, half_height),
            Solid::Sphere { radius } => DVec3::splat(radius),
            Solid::Capsule {
                radius,
                half_length,
            } => DVec3::new(radius, radius, half_length + radius),
        }
    }

    /// Signed distance of a local point to the surface (negative inside); used by tests and by
    /// placement checks.
    pub fn signed_distance(&self, p: DVec3) -> f64 {
        match *self {
            Solid::Box { half } => {
                let q = p.abs() - half;
                q.max(DVec3::ZERO).length() + q.max_element().min(0.0)
            }
            Solid::Cylinder {
                radius,
                half_height,
            } => {
                let dr = (p.x * p.x + p.y * p.y).sqrt() - radius;
                let dz = p.z.abs() - half_height;
                let outside = (dr.max(0.0).powi(2) + dz.max(0.0).powi(2)).sqrt();
                outside + dr.max(dz).min(0.0)
            }
            Solid::Sphere { radius } => p.length() - radius,
            Solid::Capsule {
                radius,
                half_length,
            } => {
                let z = p.z.clamp(-half_length, half_length);
                (p - DVec3::new(0.0, 0.0, z)).length() - radius
            }
        }
    }
}

/// One visible solid of the scene: where it is, its colour and its class id.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Primitive {
    /// The solid, in its local frame.
    pub solid: Solid,
    /// Pose of the local frame in the robot base frame.
    pub base_from_local: Pose,
    /// Surface colour (albedo), RGB.
    pub color: [u8; 3],
    /// Class id written to `labels.png` (see [`crate::labels`]).
    pub class: u8,
}

/// A directional light plus ambient light, and an optional second (fill) light. Shade =
/// `ambient + diffuse · max(0, n·l) + fill_diffuse · max(0, n·l₂)`, times the albedo; a
/// surface's specular highlight (Blinn–Phong, [`RenderOptions::materials`]) adds white on top.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Light {
    /// Direction from the surfaces towards the light, robot base frame (normalised on use).
    pub direction_in_base: DVec3,
    /// Ambient term.
    pub ambient: f64,
    /// Diffuse (Lambert) term.
    pub diffuse: f64,
    /// Direction towards the second light, robot base frame.
    pub fill_direction_in_base: DVec3,
    /// Diffuse term of the second light (0: none).
    pub fill_diffuse: f64,
}

impl Default for Light {
    /// Light from above, slightly from the camera side and the robot's left; no second light.
    fn default() -> Self {
        Light {
            direction_in_base: DVec3::new(0.3, 0.6, 1.0),
            ambient: 0.45,
            diffuse: 0.6,
            fill_direction_in_base: DVec3::new(-0.5, 1.0, 0.5),
            fill_diffuse: 0.0,
        }
    }
}

/// Surface materials drawn per primitive from a seed: a Blinn–Phong specular highlight of
/// strength in `[0, specular]` and exponent in `shininess`, and a diffuse albedo scale in
/// `diffuse`. Off (`None` in [`RenderOptions::materials`]): every surface matte, as the
/// albedo says.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Materials {
    /// Seed of the per-primitive draws.
    pub seed: u64,
    /// Largest specular strength (share of full white at the highlight's peak).
    pub specular: f64,
    /// Range of the Blinn–Phong exponent.
    pub shininess: [f64; 2],
    /// Range of the albedo scale.
    pub diffuse: [f64; 2],
}

/// Procedural textures on the static cell (the table's and the wall's surfaces, by class):
/// per primitive, one of wood grain, value noise, a printed checker or stripes, fixed to the
/// surface (drawn in its local frame), modulating the albedo. Labels are unaffected.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Textures {
    /// Seed of the pattern choices and parameters.
    pub seed: u64,
    /// Largest modulation of the albedo (0.35: between 0.65 and 1.35 times).
    pub contrast: f64,
}

/// The depth sensor's family: how depth goes wrong.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum DepthFamily {
    /// Time of flight (Kinect v2): noise growing with z², flying pixels at depth edges,
    /// grazing-angle holes ([`Noise`]'s fields).
    TimeOfFlight,
    /// Active stereo (RealSense D4xx): depth from a disparity quantised to `subpixel` pixels
    /// over a `baseline` (metres, the left camera being the reference), holes where the right
    /// camera cannot see what the left one does (left of foreground edges), no flying pixels.
    Stereo {
        /// Baseline between the two imagers, metres.
        baseline: f64,
        /// Disparity quantisation step, pixels.
        subpixel: f64,
    },
}

/// The sensor model: what makes a simulated frame look like a Kinect v2's.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Noise {
    /// Seed of every random draw of the frame.
    pub seed: u64,
    /// Standard deviation of per-pixel, per-channel colour noise, in 8-bit counts.
    pub color_sigma: f64,
    /// Standard deviation of the per-frame exposure gain around 1 (also drives a smaller
    /// per-channel white-balance jitter).
    pub exposure_sigma: f64,
    /// Depth noise standard deviation at 1 m, metres; it grows with the square of the depth.
    pub depth_sigma_at_1m: f64,
    /// Probability that a valid depth pixel has no reading.
    pub dropout: f64,
    /// Surfaces seen more obliquely than this cosine of the view angle give no reading.
    pub grazing_cos: f64,
    /// Depth jump to a neighbour pixel (metres) that makes a pixel a depth edge.
    pub edge_jump: f64,
    /// Probability that a depth-edge pixel becomes a flying pixel (a depth between the two
    /// surfaces) or, at a silhouette against nothing, a missing one.
    pub flying: f64,
    /// How depth goes wrong beyond the noise above.
    pub family: DepthFamily,
    /// Time-of-flight multipath gain (0: none): a pixel in a concave corner (a table meeting
    /// a wall, an object standing on the table) also receives light by way of the other face,
    /// which arrives late, so it reads deeper, by this times the corner's depth
    /// ([`multipath_bias`]). Only for [`DepthFamily::TimeOfFlight`].
    pub multipath: f64,
    /// How far across the image the multipath reaches, pixels.
    pub multipath_reach: usize,
}

impl Noise {
    /// Kinect-v2-like defaults with the given seed.
    pub fn kinect_v2(seed: u64) -> Noise {
        Noise {
            seed,
            color_sigma: 3.0,
            exposure_sigma: 0.06,
            depth_sigma_at_1m: 0.0015,
            dropout: 0.003,
            grazing_cos: 0.08,
            edge_jump: 0.03,
            flying: 0.5,
            family: DepthFamily::TimeOfFlight,
            multipath: 0.0,
            multipath_reach: 8,
        }
    }
}

/// Everything about a render that is not the camera or the scene.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RenderOptions {
    /// The light.
    pub light: Light,
    /// Sensor noise; `None` renders exact images (for tests).
    pub noise: Option<Noise>,
    /// Nearest depth the sensor reads, metres (nearer surfaces read 0).
    pub min_range: f64,
    /// Farthest depth the sensor reads, metres.
    pub max_range: f64,
    /// Colour where no primitive is hit.
    pub background: [u8; 3],
    /// Per-surface materials (`None`: matte).
    pub materials: Option<Materials>,
    /// Procedural textures on the table and the wall (`None`: plain).
    pub textures: Option<Textures>,
}

impl RenderOptions {
    /// Kinect-v2-like options: default light, range 0.5–4.5 m, noise from `seed`.
    pub fn kinect_v2(seed: u64) -> RenderOptions {
        RenderOptions {
            noise: Some(Noise::kinect_v2(seed)),
            ..RenderOptions::exact()
        }
    }

    /// Noise-free options (default light, range 0.5–4.5 m).
    pub fn exact() -> RenderOptions {
        RenderOptions {
            light: Light::default(),
            noise: None,
            min_range: 0.5,
            max_range: 4.5,
            background: [38, 40, 46],
            materials: None,
            textures: None,
        }
    }
}

/// Side of a square culling tile, pixels.
const TILE: usize = 16;
/// Nearest ray parameter (depth) accepted as a hit, metres.
const T_MIN: f64 = 1e-3;

/// A primitive prepared for one camera pose.
struct Prepared {
    solid: Solid,
    /// Columns: the camera's x, y, z axes in the local frame.
    local_from_camera: [DVec3; 3],
    /// The camera origin in the local frame.
    origin: DVec3,
    /// Light direction in the local frame, normalised.
    light: DVec3,
    /// Second light's direction in the local frame, normalised.
    fill: DVec3,
    /// Specular strength (0: matte) and exponent.
    specular: (f64, f64),
    /// Texture of the surface, if it has one.
    texture: Option<Pattern>,
    /// Screen bounds in normalised coordinates: x min, x max, y min, y max.
    bounds: [f64; 4],
    albedo: [f64; 3],
    class: u8,
}

fn prepare(
    base_from_camera: &Pose,
    options: &RenderOptions,
    index: usize,
    p: &Primitive,
) -> Prepared {
    let light = &options.light;
    let local_from_base = p.base_from_local.inverse();
    let r = local_from_base.rotation * base_from_camera.rotation;
    let origin = local_from_base.transform_point(base_from_camera.translation);
    let light_dir = local_from_base
        .transform_vector(light.direction_in_base)
        .normalize_or_zero();
    let fill = local_from_base
        .transform_vector(light.fill_direction_in_base)
        .normalize_or_zero();
    let mut albedo = p.color.map(f64::from);
    let mut specular = (0.0, 1.0);
    if let Some(m) = &options.materials {
        let mut rng = PixelRng::new(m.seed, STREAM_MATERIAL, index as u64);
        let lerp = |[a, b]: [f64; 2], t: f64| a + t * (b - a);
        specular = (m.specular * rng.uniform(), lerp(m.shininess, rng.uniform()));
        let scale = lerp(m.diffuse, rng.uniform());
        albedo = albedo.map(|a| a * scale);
    }
    let texture = options
        .textures
        .filter(|_| p.class == labels::TABLE || p.class == labels::WALL)
        .map(|t| Pattern::draw(&t, index));
    // Screen bounds: project the corners of the local bounding box.
    let camera_from_local = base_from_camera.inverse() * p.base_from_local;
    let h = p.solid.local_half_extents();
    let mut bounds = [
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::INFINITY,
        f64::NEG_INFINITY,
    ];
    for i in 0..8 {
        let corner = DVec3::new(
            if i & 1 == 0 { -h.x } else { h.x },
            if i & 2 == 0 { -h.y } else { h.y },
            if i & 4 == 0 { -h.z } else { h.z },
        );
        let c = camera_from_local.transform_point(corner);
        if c.z < T_MIN {
            bounds = [
                f64::NEG_INFINITY,
                f64::INFINITY,
                f64::NEG_INFINITY,
                f64::INFINITY,
            ];
            break;
        }
        let (x, y) = (c.x / c.z, c.y / c.z);
        bounds[0] = bounds[0].min(x);
        bounds[1] = bounds[1].max(x);
        bounds[2] = bounds[2].min(y);
        bounds[3] = bounds[3].max(y);
    }
    const PAD: f64 = 1e-6;
    bounds[0] -= PAD;
    bounds[1] += PAD;
    bounds[2] -= PAD;
    bounds[3] += PAD;
    Prepared {
        solid: p.solid,
        local_from_camera: [r.x_axis, r.y_axis, r.z_axis],
        origin,
        light: light_dir,
        fill,
        specular,
        texture,
        bounds,
        albedo,
        class: p.class,
    }
}

/// One surface's procedural texture ([`Textures`]), in its local frame.
#[derive(Clone, Copy, Debug)]
struct Pattern {
    kind: u8,
    /// Spatial frequency, cycles per metre (or cell size for the checker).
    scale: f64,
    /// Direction of the grain / stripes in the local frame.
    axis: DVec3,
    contrast: f64,
    seed: u64,
    /// Per-channel tint of the dark parts.
    tint: [f64; 3],
}

impl Pattern {
    fn draw(t: &Textures, index: usize) -> Pattern {
        let mut rng = PixelRng::new(t.seed, STREAM_TEXTURE, index as u64);
        let kind = (rng.next_u64() % 4) as u8;
        let (a, b) = (rng.uniform() * std::f64::consts::TAU, rng.uniform() - 0.5);
        let axis = DVec3::new(a.cos(), a.sin(), b).normalize_or_zero();
        let scale = match kind {
            0 => 8.0 + 30.0 * rng.uniform(),
            1 => 10.0 + 40.0 * rng.uniform(),
            2 => 0.03 + 0.09 * rng.uniform(),
            _ => 5.0 + 20.0 * rng.uniform(),
        };
        let contrast = t.contrast * (0.4 + 0.6 * rng.uniform());
        let tint = [0, 1, 2].map(|_| 0.85 + 0.3 * rng.uniform());
        Pattern {
            kind,
            scale,
            axis,
            contrast,
            seed: rng.next_u64(),
            tint,
        }
    }

    /// The albedo factor per channel at a local point.
    fn factor(&self, p: DVec3) -> [f64; 3] {
        let s = self.scale;
        // In [-1, 1].
        let f = match self.kind {
            // Wood grain: rings along the axis, bent by a slow wave.
            0 => {
                let x = p.dot(self.axis);
                let bend = 0.35 * (p.cross(self.axis).length() * 9.0).sin();
                (std::f64::consts::TAU * (x * s + bend)).sin().powi(3)
            }
            // Value noise over two octaves.
            1 => {
                0.65 * value_noise(self.seed, p * s)
                    + 0.35 * value_noise(self.seed ^ 1, p * 3.0 * s)
            }
            // A printed checker of cell `s` metres.
            2 => {
                let c = (p / s).floor();
                if (c.x + c.y + c.z).rem_euclid(2.0) < 1.0 {
                    1.0
                } else {
                    -1.0
                }
            }
            // Printed stripes.
            _ => {
                if (p.dot(self.axis) * s).rem_euclid(1.0) < 0.5 {
                    1.0
                } else {
                    -1.0
                }
            }
        };
        let k = 1.0 + self.contrast * f;
        if f < 0.0 {
            self.tint.map(|t| k * t)
        } else {
            [k; 3]
        }
    }
}

/// Smooth lattice value noise in [-1, 1] at `p` (unit cells), from a seed.
fn value_noise(seed: u64, p: DVec3) -> f64 {
    let c = p.floor();
    let f = p - c;
    let smooth = f * f * (DVec3::splat(3.0) - 2.0 * f);
    let corner = |dx: i64, dy: i64, dz: i64| {
        let key = ((c.x as i64 + dx) as u64).wrapping_mul(0x9e37_79b9_7f4a_7c15)
            ^ ((c.y as i64 + dy) as u64).wrapping_mul(0xc2b2_ae3d_27d4_eb4f)
            ^ ((c.z as i64 + dz) as u64).wrapping_mul(0x1656_67b1_9e37_79f9);
        (mix64(seed ^ key) >> 11) as f64 * (2.0 / (1u64 << 53) as f64) - 1.0
    };
    let lerp = |a: f64, b: f64, t: f64| a + t * (b - a);
    let x00 = lerp(corner(0, 0, 0), corner(1, 0, 0), smooth.x);
    let x10 = lerp(corner(0, 1, 0), corner(1, 1, 0), smooth.x);
    let x01 = lerp(corner(0, 0, 1), corner(1, 0, 1), smooth.x);
    let x11 = lerp(corner(0, 1, 1), corner(1, 1, 1), smooth.x);
    lerp(lerp(x00, x10, smooth.y), lerp(x01, x11, smooth.y), smooth.z)
}

/// Nearest hit of the ray `o + t·d` (local frame) with a solid for `t > T_MIN`: `(t, outward
/// normal)`.
pub fn intersect(solid: &Solid, o: DVec3, d: DVec3) -> Option<(f64, DVec3)> {
    match *solid {
        Solid::Box { half } => intersect_box(half, o, d),
        Solid::Sphere { radius } => intersect_sphere(DVec3::ZERO, radius, o, d),
        Solid::Cylinder {
            radius,
            half_height,
        } => intersect_cylinder(radius, half_height, o, d),
        Solid::Capsule {
            radius,
            half_length,
        } => intersect_capsule(radius, half_length, o, d),
    }
}

fn intersect_box(half: DVec3, o: DVec3, d: DVec3) -> Option<(f64, DVec3)> {
    let mut t_near = f64::NEG_INFINITY;
    let mut t_far = f64::INFINITY;
    let mut axis_near = 0usize;
    let mut axis_far = 0usize;
    for axis in 0..3 {
        let (oa, da, ha) = (o[axis], d[axis], half[axis]);
        if da.abs() < 1e-15 {
            if oa.abs() > ha {
                return None;
            }
            continue;
        }
        let inv = 1.0 / da;
        let mut t0 = (-ha - oa) * inv;
        let mut t1 = (ha - oa) * inv;
        if t0 > t1 {
            std::mem::swap(&mut t0, &mut t1);
        }
        if t0 > t_near {
            t_near = t0;
            axis_near = axis;
        }
        if t1 < t_far {
            t_far = t1;
            axis_far = axis;
        }
        if t_near > t_far {
            return None;
        }
    }
    let (t, axis) = if t_near > T_MIN {
        (t_near, axis_near)
    } else if t_far > T_MIN {
        (t_far, axis_far)
    } else {
        return None;
    };
    let p = o + d * t;
    let mut n = DVec3::ZERO;
    n[axis] = p[axis].signum();
    Some((t, n))
}

fn intersect_sphere(c: DVec3, r: f64, o: DVec3, d: DVec3) -> Option<(f64, DVec3)> {
    let oc = o - c;
    let a = d.length_squared();
    let b = oc.dot(d);
    let cc = oc.length_squared() - r * r;
    let disc = b * b - a * cc;
    if disc < 0.0 {
        return None;
    }
    let s = disc.sqrt();
    let mut t = (-b - s) / a;
    if t <= T_MIN {
        t = (-b + s) / a;
        if t <= T_MIN {
            return None;
        }
    }
    Some((t, (oc + d * t) / r))
}

/// Entry/exit of the infinite cylinder `x² + y² = r²`: `None` if missed, `(−∞, ∞)` when the ray
/// is parallel to the axis inside it.
fn infinite_cylinder(r: f64, o: DVec3, d: DVec3) -> Option<(f64, f64)> {
    let a = d.x * d.x + d.y * d.y;
    let c = o.x * o.x + o.y * o.y - r * r;
    if a < 1e-18 {
        return (c <= 0.0).then_some((f64::NEG_INFINITY, f64::INFINITY));
    }
    let b = o.x * d.x + o.y * d.y;
    let disc = b * b - a * c;
    if disc < 0.0 {
        return None;
    }
    let s = disc.sqrt();
    Some(((-b - s) / a, (-b + s) / a))
}

fn intersect_cylinder(r: f64, h: f64, o: DVec3, d: DVec3) -> Option<(f64, DVec3)> {
    let (c0, c1) = infinite_cylinder(r, o, d)?;
    let (z0, z1) = if d.z.abs() < 1e-15 {
        if o.z.abs() > h {
            return None;
        }
        (f64::NEG_INFINITY, f64::INFINITY)
    } else {
        let a = (-h - o.z) / d.z;
        let b = (h - o.z) / d.z;
        (a.min(b), a.max(b))
    };
    let t_near = c0.max(z0);
    let t_far = c1.min(z1);
    if t_near > t_far {
        return None;
    }
    let (t, side) = if t_near > T_MIN {
        (t_near, c0 >= z0)
    } else if t_far > T_MIN {
        (t_far, c1 <= z1)
    } else {
        return None;
    };
    let p = o + d * t;
    let n = if side {
        DVec3::new(p.x / r, p.y / r, 0.0)
    } else {
        DVec3::new(0.0, 0.0, p.z.signum())
    };
    Some((t, n))
}

fn intersect_capsule(r: f64, hl: f64, o: DVec3, d: DVec3) -> Option<(f64, DVec3)> {
    let (c0, c1) = infinite_cylinder(r, o, d)?;
    // Entering through the side within the segment: done.
    if c0.is_finite() && c0 > T_MIN {
        let z = o.z + d.z * c0;
        if z.abs() <= hl {
            let p = o + d * c0;
            return Some((c0, DVec3::new(p.x / r, p.y / r, 0.0)));
        }
    }
    // Otherwise the nearest of the two end spheres, or the side from inside.
    let mut best: Option<(f64, DVec3)> = None;
    for cz in [-hl, hl] {
        if let Some((t, n)) = intersect_sphere(DVec3::new(0.0, 0.0, cz), r, o, d)
            && best.is_none_or(|(bt, _)| t < bt)
        {
            best = Some((t, n));
        }
    }
    if c1.is_finite() && c1 > T_MIN && c0 <= T_MIN {
        let z = o.z + d.z * c1;
        if z.abs() <= hl && best.is_none_or(|(bt, _)| c1 < bt) {
            let p = o + d * c1;
            best = Some((c1, DVec3::new(p.x / r, p.y / r, 0.0)));
        }
    }
    best
}

// ---------------------------------------------------------------------------------------------
// Counter-based noise

#[inline]
pub(crate) fn mix64(mut z: u64) -> u64 {
    // SplitMix64's finaliser: a bijective, well-mixing hash of a 64-bit counter.
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

/// A tiny generator keyed by (seed, stream, pixel): deterministic per pixel.
struct PixelRng(u64);

impl PixelRng {
    #[inline]
    fn new(seed: u64, stream: u64, pixel: u64) -> PixelRng {
        PixelRng(mix64(
            seed ^ mix64(stream.wrapping_mul(0x9e37_79b9_7f4a_7c15) ^ pixel),
        ))
    }

    #[inline]
    fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        mix64(self.0)
    }

    /// Uniform in [0, 1).
    #[inline]
    fn uniform(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }

    /// Approximately standard normal: the sum of four 16-bit uniforms, centred and scaled to
    /// unit variance (Irwin–Hall, bounded at ±3.46 σ). Cheap enough for every pixel.
    #[inline]
    fn normal(&mut self) -> f64 {
        let x = self.next_u64();
        let sum = (x & 0xffff) + ((x >> 16) & 0xffff) + ((x >> 32) & 0xffff) + (x >> 48);
        (sum as f64 / 65536.0 - 2.0) * 3f64.sqrt()
    }
}

const STREAM_COLOR: u64 = 1;
const STREAM_DEPTH: u64 = 2;
const STREAM_FRAME: u64 = 3;
const STREAM_MATERIAL: u64 = 4;
const STREAM_TEXTURE: u64 = 5;

// ---------------------------------------------------------------------------------------------
// The renderer

/// Renders colour, depth and labels of `primitives` seen by `camera`.
///
/// Depth is registered to the colour grid (an unregistered `depth_sensor` in `camera` is
/// ignored for rendering and dropped from the returned frame's camera).
pub fn render(camera: &CameraInfo, primitives: &[Primitive], options: &RenderOptions) -> Frame {
    render_with_ids(camera, primitives, options).frame
}

/// What [`render_with_ids`] returns: the frame and, per colour pixel, the index into the
/// primitive slice of the surface seen there ([`NO_PRIMITIVE`] where none).
#[derive(Clone, Debug, PartialEq)]
pub struct Rendered {
    /// The rendered frame (labels always present).
    pub frame: Frame,
    /// Row-major primitive index per pixel.
    pub primitive_ids: Vec<u32>,
}

/// Marks a pixel where no primitive was hit in [`Rendered::primitive_ids`].
pub const NO_PRIMITIVE: u32 = u32::MAX;

/// [`render`], also reporting which primitive each pixel sees (for ground-truth pixel counts).
pub fn render_with_ids(
    camera: &CameraInfo,
    primitives: &[Primitive],
    options: &RenderOptions,
) -> Rendered {
    let width = camera.width as usize;
    let height = camera.height as usize;
    let pose = camera.base_from_camera;
    let prepared: Vec<Prepared> = primitives
        .iter()
        .enumerate()
        .map(|(i, p)| prepare(&pose, options, i, p))
        .collect();

    // Normalised coordinates of every pixel when there is distortion; otherwise computed.
    let ray_table: Option<Vec<[f64; 2]>> = camera.distortion.map(|_| {
        (0..width * height)
            .into_par_iter()
            .map(|i| {
                let r = camera.pixel_ray((i % width) as f64, (i / width) as f64);
                [r.x, r.y]
            })
            .collect()
    });
    let ray_xy = |u: usize, v: usize| -> (f64, f64) {
        match &ray_table {
            Some(t) => {
                let r = t[v * width + u];
                (r[0], r[1])
            }
            None => (
                (u as f64 - camera.cx) / camera.fx,
                (v as f64 - camera.cy) / camera.fy,
            ),
        }
    };

    // Per-frame exposure gain and white balance.
    let (gain, balance) = match &options.noise {
        Some(n) => {
            let mut rng = PixelRng::new(n.seed, STREAM_FRAME, 0);
            let gain = (1.0 + n.exposure_sigma * rng.normal()).clamp(0.5, 1.5);
            let wb = [0, 1, 2].map(|_| 1.0 + 0.3 * n.exposure_sigma * rng.normal());
            (gain, wb)
        }
        None => (1.0, [1.0; 3]),
    };

    let mut color = vec![0u8; 3 * width * height];
    let mut labels = vec![0u8; width * height];
    // Exact depth of the first hit, 0 for none; negative where the view is too grazing for a
    // reading (with noise on).
    let mut exact = vec![0f32; width * height];
    let mut ids = vec![NO_PRIMITIVE; width * height];

    let band_rows = TILE;
    color
        .par_chunks_mut(3 * width * band_rows)
        .zip(labels.par_chunks_mut(width * band_rows))
        .zip(exact.par_chunks_mut(width * band_rows))
        .zip(ids.par_chunks_mut(width * band_rows))
        .enumerate()
        .for_each(|(band, (((color, labels), exact), ids))| {
            let v0 = band * band_rows;
            let rows = labels.len() / width;
            let mut candidates: Vec<usize> = Vec::with_capacity(prepared.len());
            for u0 in (0..width).step_by(TILE) {
                let u1 = (u0 + TILE).min(width);
                // Tile bounds in normalised coordinates.
                let mut tb = [
                    f64::INFINITY,
                    f64::NEG_INFINITY,
                    f64::INFINITY,
                    f64::NEG_INFINITY,
                ];
                if ray_table.is_some() {
                    for v in v0..v0 + rows {
                        for u in u0..u1 {
                            let (x, y) = ray_xy(u, v);
                            tb[0] = tb[0].min(x);
                            tb[1] = tb[1].max(x);
                            tb[2] = tb[2].min(y);
                            tb[3] = tb[3].max(y);
                        }
                    }
                } else {
                    let (x0, y0) = ray_xy(u0, v0);
                    let (x1, y1) = ray_xy(u1 - 1, v0 + rows - 1);
                    tb = [x0, x1, y0, y1];
                }
                candidates.clear();
                candidates.extend(prepared.iter().enumerate().filter_map(|(i, p)| {
                    let b = &p.bounds;
                    (b[0] <= tb[1] && b[1] >= tb[0] && b[2] <= tb[3] && b[3] >= tb[2]).then_some(i)
                }));
                for row in 0..rows {
                    let v = v0 + row;
                    for u in u0..u1 {
                        let (x, y) = ray_xy(u, v);
                        let mut best_t = f64::INFINITY;
                        let mut best: Option<(usize, DVec3, DVec3)> = None;
                        for &i in &candidates {
                            let p = &prepared[i];
                            let b = &p.bounds;
                            if x < b[0] || x > b[1] || y < b[2] || y > b[3] {
                                continue;
                            }
                            let [cx, cy, cz] = p.local_from_camera;
                            let d = cx * x + cy * y + cz;
                            if let Some((t, n)) = intersect(&p.solid, p.origin, d)
                                && t < best_t
                            {
                                best_t = t;
                                best = Some((i, n, d));
                            }
                        }
                        let pixel = row * width + u;
                        let global = (v * width + u) as u64;
                        let rgb = match best {
                            None => {
                                labels[pixel] = labels::BACKGROUND;
                                exact[pixel] = 0.0;
                                options.background.map(f64::from)
                            }
                            Some((i, n, d)) => {
                                let p = &prepared[i];
                                labels[pixel] = p.class;
                                ids[pixel] = i as u32;
                                let cos_view = (n.dot(d) / d.length()).abs();
                                let grazing = options
                                    .noise
                                    .as_ref()
                                    .is_some_and(|nz| cos_view < nz.grazing_cos);
                                exact[pixel] = if grazing {
                                    -(best_t as f32)
                                } else {
                                    best_t as f32
                                };
                                let light = &options.light;
                                let shade = light.ambient
                                    + light.diffuse * n.dot(p.light).max(0.0)
                                    + light.fill_diffuse * n.dot(p.fill).max(0.0);
                                let mut albedo = p.albedo;
                                if let Some(t) = &p.texture {
                                    let at = p.origin + d * best_t;
                                    for (a, k) in albedo.iter_mut().zip(t.factor(at)) {
                                        *a *= k;
                                    }
                                }
                                let (strength, exponent) = p.specular;
                                let highlight = if strength > 0.0 {
                                    let view = -d.normalize_or_zero();
                                    let half = (view + p.light).normalize_or_zero();
                                    let lit = n.dot(p.light) > 0.0;
                                    f64::from(u8::from(lit))
                                        * 255.0
                                        * strength
                                        * light.diffuse
                                        * n.dot(half).max(0.0).powf(exponent)
                                } else {
                                    0.0
                                };
                                albedo.map(|a| a * shade + highlight)
                            }
                        };
                        let out = &mut color[3 * pixel..3 * pixel + 3];
                        match &options.noise {
                            Some(nz) => {
                                let mut rng = PixelRng::new(nz.seed, STREAM_COLOR, global);
                                for ((o, value), wb) in out.iter_mut().zip(rgb).zip(balance) {
                                    let value = value * gain * wb + nz.color_sigma * rng.normal();
                                    *o = value.round().clamp(0.0, 255.0) as u8;
                                }
                            }
                            None => {
                                for (o, value) in out.iter_mut().zip(rgb) {
                                    *o = value.round().clamp(0.0, 255.0) as u8;
                                }
                            }
                        }
                    }
                }
            }
        });

    // Depth: sensor model on the exact buffer (needs neighbours, hence a second pass).
    let scale = camera.depth_scale;
    let mut depth = vec![0u16; width * height];
    depth
        .par_chunks_mut(width)
        .enumerate()
        .for_each(|(v, row)| {
            for (u, out) in row.iter_mut().enumerate() {
                let i = v * width + u;
                let z = f64::from(exact[i]);
                let reading = match &options.noise {
                    None => z.abs(),
                    Some(nz) => sensor_depth(nz, &exact, width, height, u, v, z, camera.fx),
                };
                *out = if reading > 0.0
                    && reading >= options.min_range
                    && reading <= options.max_range
                {
                    (reading / scale).round().clamp(1.0, 65535.0) as u16
                } else {
                    0
                };
            }
        });

    let mut frame_camera = camera.clone();
    frame_camera.depth_sensor = None;
    let frame = Frame {
        camera: frame_camera,
        color: RgbImage {
            width: camera.width,
            height: camera.height,
            data: color,
        },
        depth: DepthImage {
            width: camera.width,
            height: camera.height,
            data: depth,
            scale,
        },
        labels: Some(LabelImage {
            width: camera.width,
            height: camera.height,
            data: labels,
        }),
    };
    Rendered {
        frame,
        primitive_ids: ids,
    }
}

/// The sensor's reading of pixel `(u, v)` whose exact depth is `z` (see [`Noise`] and
/// [`DepthFamily`]; `fx` the focal length in pixels); 0 = no reading.
#[allow(clippy::too_many_arguments)]
fn sensor_depth(
    noise: &Noise,
    exact: &[f32],
    width: usize,
    height: usize,
    u: usize,
    v: usize,
    z: f64,
    fx: f64,
) -> f64 {
    if z <= 0.0 {
        return 0.0;
    }
    let mut rng = PixelRng::new(noise.seed, STREAM_DEPTH, (v * width + u) as u64);
    if rng.uniform() < noise.dropout {
        return 0.0;
    }
    if let DepthFamily::Stereo { baseline, subpixel } = noise.family {
        return stereo_depth(
            noise,
            exact,
            width,
            u,
            v,
            z,
            fx * baseline,
            subpixel,
            &mut rng,
        );
    }
    // The neighbour with the largest depth jump.
    let mut jump = 0.0;
    let mut other = 0.0;
    let neighbours = [
        (u > 0).then(|| v * width + u - 1),
        (u + 1 < width).then(|| v * width + u + 1),
        (v > 0).then(|| (v - 1) * width + u),
        (v + 1 < height).then(|| (v + 1) * width + u),
    ];
    for j in neighbours.into_iter().flatten() {
        let zn = f64::from(exact[j]).abs();
        let dz = if zn == 0.0 {
            f64::INFINITY
        } else {
            (zn - z).abs()
        };
        if dz > jump {
            jump = dz;
            other = zn;
        }
    }
    let mut reading = z;
    if jump > noise.edge_jump && rng.uniform() < noise.flying {
        if other == 0.0 {
            return 0.0;
        }
        reading = z + rng.uniform() * (other - z);
    }
    if noise.multipath > 0.0 {
        reading += multipath_bias(noise, exact, width, height, u, v, z);
    }
    reading + noise.depth_sigma_at_1m * reading * reading * rng.normal()
}

/// Neighbours farther than this in depth are another surface, not the other face of a corner.
const MULTIPATH_CONTINUITY: f64 = 0.05;
/// The largest multipath error, metres (the Kinect v2's reach a few centimetres in corners).
const MULTIPATH_MAX: f64 = 0.04;

/// The time-of-flight multipath error of pixel `(u, v)` at exact depth `z`, metres (≥ 0).
///
/// A corner's depth is how far the pixel lies behind the chord between its neighbours
/// `multipath_reach` pixels away on either side, taken along the image's rows, columns and
/// diagonals: zero on a plane, positive in a concave corner (the deepest where the faces meet,
/// fading over the reach), negative on a convex edge (no second bounce, no error). Neighbours
/// across a depth discontinuity (more than 5 cm away in depth) or without a depth do not count,
/// and the error is at most 4 cm.
/// This is the shape of the Kinect v2's multipath error — deeper readings in concave corners,
/// centimetres at most — not a light-transport simulation.
pub fn multipath_bias(
    noise: &Noise,
    exact: &[f32],
    width: usize,
    height: usize,
    u: usize,
    v: usize,
    z: f64,
) -> f64 {
    let r = noise.multipath_reach.max(1) as isize;
    let at = |du: isize, dv: isize| -> Option<f64> {
        let (x, y) = (u as isize + du, v as isize + dv);
        if x < 0 || y < 0 || x >= width as isize || y >= height as isize {
            return None;
        }
        let zn = f64::from(exact[y as usize * width + x as usize]).abs();
        (zn > 0.0 && (zn - z).abs() <= MULTIPATH_CONTINUITY).then_some(zn)
    };
    let mut corner = 0.0f64;
    for (du, dv) in [(r, 0), (0, r), (r, r), (r, -r)] {
        if let (Some(a), Some(b)) = (at(du, dv), at(-du, -dv)) {
            corner = corner.max(z - 0.5 * (a + b));
        }
    }
    (noise.multipath * corner).min(MULTIPATH_MAX)
}

/// An active-stereo reading of pixel `(u, v)` at exact depth `z`, the left imager being the
/// reference and `fb` = focal length × baseline (pixel·metres): a hole where a nearer surface
/// to the right hides the point from the right imager (its disparity exceeds this one's by
/// more than their distance in pixels), else the depth of a disparity with sub-pixel noise
/// quantised to `subpixel` pixels.
#[allow(clippy::too_many_arguments)]
fn stereo_depth(
    noise: &Noise,
    exact: &[f32],
    width: usize,
    u: usize,
    v: usize,
    z: f64,
    fb: f64,
    subpixel: f64,
    rng: &mut PixelRng,
) -> f64 {
    let disparity = fb / z;
    let row = &exact[v * width..(v + 1) * width];
    // A surface k pixels to the right hides this point when its disparity is larger by ≥ k.
    let reach = (disparity.ceil() as usize).min(width - 1 - u);
    for k in 1..=reach {
        let zn = f64::from(row[u + k]).abs();
        if zn > 0.0 && fb / zn - disparity >= k as f64 {
            return 0.0;
        }
    }
    // Sub-pixel matching noise, the same σ at 1 m as the time-of-flight model's depth noise.
    let sigma_px = noise.depth_sigma_at_1m * fb;
    let measured = disparity + sigma_px * rng.normal();
    let step = subpixel.max(1e-6);
    let quantised = (measured / step).round() * step;
    if quantised <= 0.0 {
        0.0
    } else {
        fb / quantised
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stereo_holes_lie_left_of_foreground_edges_and_depth_is_quantised() {
        // One row: background at 2 m left of column 50, a foreground surface at 1 m from it.
        let width = 100;
        let exact: Vec<f32> = (0..width).map(|u| if u < 50 { 2.0 } else { 1.0 }).collect();
        let (baseline, subpixel, fx) = (0.05, 0.25, 500.0);
        let noise = Noise {
            depth_sigma_at_1m: 0.0,
            dropout: 0.0,
            family: DepthFamily::Stereo { baseline, subpixel },
            ..Noise::kinect_v2(1)
        };
        let read = |u: usize| sensor_depth(&noise, &exact, width, 1, u, 0, f64::from(exact[u]), fx);
        // fb (1/1 − 1/2) = 12.5 pixels of the background left of the edge are hidden from
        // the right imager.
        for u in 0..50 {
            let hidden = 50 - u <= 12;
            assert_eq!(read(u) == 0.0, hidden, "column {u}: {}", read(u));
        }
        // Readings are depths of disparities on the sub-pixel grid.
        let fb = fx * baseline;
        for u in (0..38).chain(50..width) {
            let d = fb / read(u);
            assert!(
                ((d / subpixel) - (d / subpixel).round()).abs() < 1e-9,
                "{u}: {d}"
            );
        }
        // The time-of-flight family never reads a hole there without its noise.
        let tof = Noise {
            family: DepthFamily::TimeOfFlight,
            flying: 0.0,
            ..noise
        };
        assert!((0..width).all(|u| sensor_depth(
            &tof,
            &exact,
            width,
            1,
            u,
            0,
            f64::from(exact[u]),
            fx
        ) > 0.0));
    }

    #[test]
    fn multipath_deepens_concave_corners_only() {
        let width = 101;
        let noise = Noise {
            multipath: 2.0,
            multipath_reach: 6,
            ..Noise::kinect_v2(1)
        };
        let bias = |exact: &[f32], u: usize| {
            multipath_bias(&noise, exact, width, 1, u, 0, f64::from(exact[u]).abs())
        };
        // A concave corner at column 50 (its faces recede 2.5 mm per pixel towards it).
        let corner: Vec<f32> = (0..width)
            .map(|u| 2.0 - 0.0025 * (u as f32 - 50.0).abs())
            .collect();
        // Deepest at the crease: 6 px × 2.5 mm behind the chord, times the gain.
        assert!(
            (bias(&corner, 50) - 0.03).abs() < 1e-5,
            "{}",
            bias(&corner, 50)
        );
        assert!(bias(&corner, 53) > 0.0 && bias(&corner, 53) < bias(&corner, 50));
        // Flat beyond the reach.
        assert!(bias(&corner, 20).abs() < 1e-5 && bias(&corner, 80).abs() < 1e-5);
        // Capped: a sharper corner reads at most 4 cm deeper.
        let sharp: Vec<f32> = corner.iter().map(|z| 2.0 - 3.0 * (2.0 - z)).collect();
        assert!(
            (bias(&sharp, 50) - 0.04).abs() < 1e-5,
            "{}",
            bias(&sharp, 50)
        );
        // A convex ridge and a plane: nothing.
        let ridge: Vec<f32> = corner.iter().map(|z| 3.0 - z).collect();
        assert!((0..width).all(|u| bias(&ridge, u) <= 1e-6));
        // A depth step (a foreground edge) is no corner.
        let step: Vec<f32> = (0..width).map(|u| if u < 50 { 2.0 } else { 1.0 }).collect();
        assert!((0..width).all(|u| bias(&step, u) == 0.0));
        // Off by default, and the readings then are the old ones.
        assert_eq!(Noise::kinect_v2(1).multipath, 0.0);
    }

    #[test]
    fn textures_and_materials_change_the_picture_only() {
        let camera = crate::scenario::default_camera(true).half();
        let scene = crate::scenario::validation_2();
        let q = scene.start.expect("start");
        let prims = crate::scenario::scene_primitives(&scene, &q);
        let plain = render(&camera, &prims, &RenderOptions::exact());
        let mut options = RenderOptions::exact();
        options.textures = Some(Textures {
            seed: 3,
            contrast: 0.35,
        });
        let textured = render(&camera, &prims, &options);
        assert_eq!(plain.depth, textured.depth);
        assert_eq!(plain.labels, textured.labels);
        // Only table and wall pixels change.
        let labels = &plain.labels.as_ref().expect("labels").data;
        let mut changed_static = 0;
        for (i, &c) in labels.iter().enumerate() {
            let same = plain.color.data[3 * i..3 * i + 3] == textured.color.data[3 * i..3 * i + 3];
            if c == labels::TABLE || c == labels::WALL {
                changed_static += usize::from(!same);
            } else {
                assert!(same, "pixel {i} of class {c} changed");
            }
        }
        assert!(changed_static > 1000, "{changed_static}");
        options.textures = None;
        options.materials = Some(Materials {
            seed: 1,
            specular: 0.35,
            shininess: [4.0, 80.0],
            diffuse: [0.8, 1.1],
        });
        let shiny = render(&camera, &prims, &options);
        assert_eq!(plain.depth, shiny.depth);
        assert_ne!(plain.color, shiny.color);
    }

    fn check_hit(solid: Solid, o: [f64; 3], d: [f64; 3], expected: Option<(f64, [f64; 3])>) {
        let got = intersect(&solid, DVec3::from(o), DVec3::from(d));
        match (got, expected) {
            (None, None) => {}
            (Some((t, n)), Some((et, en))) => {
                assert!((t - et).abs() < 1e-9, "{solid:?}: t {t} != {et}");
                assert!(
                    (n - DVec3::from(en)).length() < 1e-9,
                    "{solid:?}: normal {n} != {en:?}"
                );
            }
            _ => panic!("{solid:?} from {o:?} along {d:?}: got {got:?}, expected {expected:?}"),
        }
    }

    #[test]
    fn analytic_intersections() {
        let b = Solid::Box {
            half: DVec3::new(0.5, 1.0, 2.0),
        };
        check_hit(
            b,
            [-3.0, 0.0, 0.0],
            [1.0, 0.0, 0.0],
            Some((2.5, [-1.0, 0.0, 0.0])),
        );
        check_hit(
            b,
            [0.0, 0.0, 5.0],
            [0.0, 0.0, -2.0],
            Some((1.5, [0.0, 0.0, 1.0])),
        );
        check_hit(b, [0.0, 3.0, 0.0], [1.0, 0.0, 0.0], None);
        check_hit(
            b,
            [0.0, 0.0, 0.0],
            [0.0, 1.0, 0.0],
            Some((1.0, [0.0, 1.0, 0.0])),
        );
        let s = Solid::Sphere { radius: 1.0 };
        check_hit(
            s,
            [0.0, 0.0, -4.0],
            [0.0, 0.0, 1.0],
            Some((3.0, [0.0, 0.0, -1.0])),
        );
        check_hit(s, [0.0, 1.5, -4.0], [0.0, 0.0, 1.0], None);
        let c = Solid::Cylinder {
            radius: 0.5,
            half_height: 1.0,
        };
        check_hit(
            c,
            [-2.0, 0.0, 0.0],
            [1.0, 0.0, 0.0],
            Some((1.5, [-1.0, 0.0, 0.0])),
        );
        check_hit(
            c,
            [0.0, 0.0, 3.0],
            [0.0, 0.0, -1.0],
            Some((2.0, [0.0, 0.0, 1.0])),
        );
        check_hit(c, [0.0, 0.0, 3.0], [0.0, 0.0, 1.0], None);
        check_hit(c, [-2.0, 0.0, 1.5], [1.0, 0.0, 0.0], None);
        check_hit(c, [0.6, 0.0, 3.0], [0.0, 0.0, -1.0], None);
        let k = Solid::Capsule {
            radius: 0.5,
            half_length: 1.0,
        };
        check_hit(
            k,
            [-2.0, 0.0, 0.5],
            [1.0, 0.0, 0.0],
            Some((1.5, [-1.0, 0.0, 0.0])),
        );
        check_hit(
            k,
            [0.0, 0.0, 4.0],
            [0.0, 0.0, -1.0],
            Some((2.5, [0.0, 0.0, 1.0])),
        );
        check_hit(
            k,
            [-2.0, 0.0, 1.3],
            [1.0, 0.0, 0.0],
            Some((1.6, [-0.8, 0.0, 0.6])),
        );
        check_hit(k, [-2.0, 0.0, 1.6], [1.0, 0.0, 0.0], None);
    }

    #[test]
    fn hits_lie_on_the_surface() {
        // Random rays at random solids: every reported hit is on the surface, and the normal
        // points out of it.
        let solids = [
            Solid::Box {
                half: DVec3::new(0.2, 0.3, 0.1),
            },
            Solid::Cylinder {
                radius: 0.1,
                half_height: 0.3,
            },
            Solid::Sphere { radius: 0.25 },
            Solid::Capsule {
                radius: 0.08,
                half_length: 0.2,
            },
        ];
        let mut rng = PixelRng::new(7, 0, 0);
        let mut hits = 0;
        for k in 0..4000 {
            let solid = &solids[k % solids.len()];
            let o = DVec3::new(
                rng.uniform() - 0.5,
                rng.uniform() - 0.5,
                rng.uniform() - 0.5,
            ) * 2.0;
            let target = DVec3::new(
                rng.uniform() - 0.5,
                rng.uniform() - 0.5,
                rng.uniform() - 0.5,
            ) * 0.4;
            let d = target - o;
            if solid.signed_distance(o) < 0.0 {
                continue;
            }
            if let Some((t, n)) = intersect(solid, o, d) {
                hits += 1;
                let p = o + d * t;
                assert!(solid.signed_distance(p).abs() < 1e-9, "{solid:?} {p}");
                let out = solid.signed_distance(p + n * 1e-4);
                assert!(out > 0.0, "{solid:?}: normal {n} points inwards at {p}");
                // Nothing nearer: the solid does not contain points on the ray before t.
                for s in 1..20 {
                    let q = o + d * (t * f64::from(s) / 20.0);
                    assert!(solid.signed_distance(q) > -1e-9);
                }
            }
        }
        assert!(hits > 1000);
    }

    #[test]
    fn pixel_noise_is_deterministic_and_unit_variance() {
        let mut a = PixelRng::new(1, 2, 3);
        let mut b = PixelRng::new(1, 2, 3);
        assert_eq!(a.next_u64(), b.next_u64());
        let n = 20000;
        let (mut sum, mut sq) = (0.0, 0.0);
        for i in 0..n {
            let x = PixelRng::new(5, 9, i).normal();
            sum += x;
            sq += x * x;
        }
        let mean = sum / n as f64;
        let var = sq / n as f64 - mean * mean;
        assert!(mean.abs() < 0.03, "{mean}");
        assert!((var - 1.0).abs() < 0.05, "{var}");
    }
}
