//! Organised point clouds: one point per pixel, back-projected from a depth image through a
//! pinhole model, then moved into the robot base frame; and the workspace crop.

use glam::{DVec3, Mat3, Vec3};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use evade_kinematics::Pose;

use crate::VisionError;

/// A pinhole camera: image size and intrinsics, in pixels. The camera frame is the usual
/// optical one: x right, y down, z forward along the optical axis.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Pinhole {
    /// Image width, pixels.
    pub width: usize,
    /// Image height, pixels.
    pub height: usize,
    /// Focal length along x, pixels.
    pub fx: f64,
    /// Focal length along y, pixels.
    pub fy: f64,
    /// Principal point x, pixels.
    pub cx: f64,
    /// Principal point y, pixels.
    pub cy: f64,
}

impl Pinhole {
    /// Checks that a depth image of `len` pixels fits these intrinsics.
    pub fn check_depth_len(&self, len: usize) -> Result<(), VisionError> {
        if len == self.pixels() {
            return Ok(());
        }
        Err(VisionError::Input(format!(
            "depth image has {len} pixels, camera is {}x{} = {}",
            self.width,
            self.height,
            self.pixels()
        )))
    }

    /// Checks that the intrinsics can back-project anything.
    pub fn validate(&self) -> Result<(), VisionError> {
        let ok = self.width > 0
            && self.height > 0
            && self.fx.is_finite()
            && self.fy.is_finite()
            && self.fx > 0.0
            && self.fy > 0.0
            && self.cx.is_finite()
            && self.cy.is_finite();
        if ok {
            Ok(())
        } else {
            Err(VisionError::Input(format!(
                "camera intrinsics are unusable: {}x{} fx {} fy {} cx {} cy {}",
                self.width, self.height, self.fx, self.fy, self.cx, self.cy
            )))
        }
    }

    /// Number of pixels.
    pub fn pixels(&self) -> usize {
        self.width * self.height
    }

    /// Projects a point in the camera frame to pixel coordinates `(u, v)`; `None` behind the
    /// camera.
    pub fn project(&self, point_in_camera: DVec3) -> Option<(f64, f64)> {
        if point_in_camera.z <= 1e-6 {
            return None;
        }
        Some((
            self.fx * point_in_camera.x / point_in_camera.z + self.cx,
            self.fy * point_in_camera.y / point_in_camera.z + self.cy,
        ))
    }
}

/// The 4-neighbours of pixel `i` of a row-major `width × height` grid (`None` off its edge).
#[inline]
pub(crate) fn grid_neighbours(i: usize, width: usize, height: usize) -> [Option<usize>; 4] {
    let (u, v) = (i % width, i / width);
    [
        (u > 0).then(|| i - 1),
        (u + 1 < width).then(|| i + 1),
        (v > 0).then(|| i - width),
        (v + 1 < height).then(|| i + width),
    ]
}

/// An organised point cloud: `points[v * width + u]` is the 3-D point of pixel `(u, v)`, NaN
/// where the depth was missing. The frame the points are in is the caller's to name
/// (`cloud_in_camera`, `cloud_in_base`).
#[derive(Clone, Debug, Default)]
pub struct OrganisedCloud {
    /// Columns.
    pub width: usize,
    /// Rows.
    pub height: usize,
    /// One point per pixel, metres; NaN components mark an invalid pixel.
    pub points: Vec<Vec3>,
}

impl OrganisedCloud {
    /// Back-projects a depth image (`depth[v * width + u]` in units of `depth_scale` metres,
    /// 0 = no return) through `camera` into the camera frame. Pixels with zero depth, or depth
    /// beyond `max_range` metres, become NaN.
    ///
    /// Errors when the depth buffer's size is not the camera's, or when no pixel has a depth.
    pub fn from_depth(
        camera: &Pinhole,
        depth: &[u16],
        depth_scale: f64,
        max_range: f64,
    ) -> Result<OrganisedCloud, VisionError> {
        OrganisedCloud::from_depth_filtered(camera, depth, depth_scale, max_range, 0)
    }

    /// As [`OrganisedCloud::from_depth`], dropping flying pixels on the way: a pixel with
    /// fewer than `min_support` supporting neighbours (see [`remove_flying_pixels`], whose
    /// result this equals) gets no point. `min_support = 0` keeps every pixel. One pass over
    /// the image, without the filtered copy of the depth.
    pub fn from_depth_filtered(
        camera: &Pinhole,
        depth: &[u16],
        depth_scale: f64,
        max_range: f64,
        min_support: usize,
    ) -> Result<OrganisedCloud, VisionError> {
        back_project(
            camera,
            None,
            depth,
            depth_scale,
            max_range,
            min_support,
            None,
        )
    }

    /// Back-projects a depth image straight into a parent frame
    /// (`point_in_parent = parent_from_camera * point_in_camera`), along the per-pixel `rays`
    /// when given (see [`OrganisedCloud::from_depth_rays`]) and dropping flying pixels as
    /// [`OrganisedCloud::from_depth_filtered`] does: the pipeline's first two stages in one
    /// pass (a point is `z · (R ray) + t`, with `R ray` from per-row and per-column terms).
    pub fn from_depth_in_parent(
        camera: &Pinhole,
        rays: Option<&[[f32; 2]]>,
        depth: &[u16],
        depth_scale: f64,
        max_range: f64,
        min_support: usize,
        parent_from_camera: &Pose,
    ) -> Result<OrganisedCloud, VisionError> {
        back_project(
            camera,
            rays,
            depth,
            depth_scale,
            max_range,
            min_support,
            Some(parent_from_camera),
        )
    }

    /// Back-projects a depth image along per-pixel rays: `rays[i]` are the normalised image
    /// coordinates `(x/z, y/z)` of pixel `i` with lens distortion removed, so the point is
    /// `z * (x, y, 1)`. Otherwise as [`OrganisedCloud::from_depth`].
    pub fn from_depth_rays(
        camera: &Pinhole,
        rays: &[[f32; 2]],
        depth: &[u16],
        depth_scale: f64,
        max_range: f64,
    ) -> Result<OrganisedCloud, VisionError> {
        OrganisedCloud::from_depth_rays_filtered(camera, rays, depth, depth_scale, max_range, 0)
    }

    /// As [`OrganisedCloud::from_depth_rays`], dropping flying pixels as
    /// [`OrganisedCloud::from_depth_filtered`] does.
    pub fn from_depth_rays_filtered(
        camera: &Pinhole,
        rays: &[[f32; 2]],
        depth: &[u16],
        depth_scale: f64,
        max_range: f64,
        min_support: usize,
    ) -> Result<OrganisedCloud, VisionError> {
        back_project(
            camera,
            Some(rays),
            depth,
            depth_scale,
            max_range,
            min_support,
            None,
        )
    }

    /// Back-projects a floating-point depth image (metres; NaN, ±inf, ≤ 0 = no return).
    pub fn from_depth_f32(
        camera: &Pinhole,
        depth: &[f32],
        max_range: f64,
    ) -> Result<OrganisedCloud, VisionError> {
        camera.validate()?;
        camera.check_depth_len(depth.len())?;
        let w = camera.width;
        let max = max_range as f32;
        let (fx, fy, cx, cy) = (
            camera.fx as f32,
            camera.fy as f32,
            camera.cx as f32,
            camera.cy as f32,
        );
        let mut points = vec![Vec3::NAN; camera.pixels()];
        points
            .par_chunks_mut(w)
            .zip(depth.par_chunks(w))
            .enumerate()
            .for_each(|(v, (row, drow))| {
                for (u, (p, &z)) in row.iter_mut().zip(drow).enumerate() {
                    if z.is_finite() && z > 0.0 && z <= max {
                        *p = Vec3::new((u as f32 - cx) / fx * z, (v as f32 - cy) / fy * z, z);
                    }
                }
            });
        if !points.iter().any(|p| !p.x.is_nan()) {
            return Err(VisionError::Input(
                "depth image has no valid pixel (all NaN, zero or beyond range)".into(),
            ));
        }
        Ok(OrganisedCloud {
            width: w,
            height: camera.height,
            points,
        })
    }

    /// The same cloud with every valid point mapped through `parent_from_cloud`
    /// (`point_in_base = base_from_camera * point_in_camera`).
    pub fn transformed(&self, parent_from_cloud: &Pose) -> OrganisedCloud {
        let mut out = self.clone();
        out.transform(parent_from_cloud);
        out
    }

    /// Maps every valid point through `parent_from_cloud` in place.
    pub fn transform(&mut self, parent_from_cloud: &Pose) {
        let r = parent_from_cloud.rotation.as_mat3();
        let t = parent_from_cloud.translation.as_vec3();
        transform_points(&mut self.points, r, t);
    }

    /// Whether pixel `i` has a point.
    #[inline]
    pub fn is_valid(&self, i: usize) -> bool {
        !self.points[i].x.is_nan()
    }

    /// Number of valid points.
    pub fn valid_count(&self) -> usize {
        self.points.par_iter().filter(|p| !p.x.is_nan()).count()
    }
}

/// Depth → organised cloud, in the camera frame or (with `parent_from_camera`) straight in
/// its parent frame; see [`OrganisedCloud::from_depth_in_parent`].
fn back_project(
    camera: &Pinhole,
    rays: Option<&[[f32; 2]]>,
    depth: &[u16],
    depth_scale: f64,
    max_range: f64,
    min_support: usize,
    parent_from_camera: Option<&Pose>,
) -> Result<OrganisedCloud, VisionError> {
    camera.validate()?;
    camera.check_depth_len(depth.len())?;
    if !(depth_scale.is_finite() && depth_scale > 0.0) {
        return Err(VisionError::Input(format!(
            "depth scale {depth_scale} is not a positive number"
        )));
    }
    let (w, h) = (camera.width, camera.height);
    let scale = depth_scale as f32;
    let inv_scale = 1.0 / scale;
    let max_units = (max_range / depth_scale).min(u16::MAX as f64) as u32;
    let inv_fx = (1.0 / camera.fx) as f32;
    let inv_fy = (1.0 / camera.fy) as f32;
    let (cx, cy) = (camera.cx as f32, camera.cy as f32);
    // Per-column and per-row ray slopes, so the inner loop is two multiplications.
    let slope_x: Vec<f32> = (0..w).map(|u| (u as f32 - cx) * inv_fx).collect();
    if let Some(r) = rays
        && r.len() != camera.pixels()
    {
        return Err(VisionError::Input(format!(
            "ray table has {} entries, camera has {} pixels",
            r.len(),
            camera.pixels()
        )));
    }
    // point = z · (R · (sx, sy, 1)) + t; R · (sx, sy, 1) = sx c0 + sy c1 + c2.
    let (r, t) = match parent_from_camera {
        Some(pose) => (pose.rotation.as_mat3(), pose.translation.as_vec3()),
        None => (Mat3::IDENTITY, Vec3::ZERO),
    };
    let column_term: Vec<Vec3> = slope_x.iter().map(|&sx| r.x_axis * sx).collect();
    let filter = min_support > 0 && w >= 3 && h >= 3;
    let mut points = vec![Vec3::NAN; camera.pixels()];
    let valid: usize = points
        .par_chunks_mut(w)
        .enumerate()
        .map(|(v, row)| {
            let sy = (v as f32 - cy) * inv_fy;
            let row_term = r.y_axis * sy + r.z_axis;
            let ray_row = rays.map(|rr| &rr[v * w..(v + 1) * w]);
            let drow = &depth[v * w..(v + 1) * w];
            let mut valid = 0;
            let interior = filter && v > 0 && v + 1 < h;
            let (up, down) = if interior {
                (&depth[(v - 1) * w..v * w], &depth[(v + 1) * w..(v + 2) * w])
            } else {
                (drow, drow)
            };
            for u in 0..w {
                let d = drow[u];
                if d == 0 || (d as u32) > max_units {
                    continue;
                }
                if interior && u > 0 && u + 1 < w {
                    let t = flying_tolerance(d, scale, inv_scale);
                    let near = |n: u16| (n != 0 && (n as i32 - d as i32).abs() <= t) as usize;
                    let support = near(up[u - 1])
                        + near(up[u])
                        + near(up[u + 1])
                        + near(drow[u - 1])
                        + near(drow[u + 1])
                        + near(down[u - 1])
                        + near(down[u])
                        + near(down[u + 1]);
                    if support < min_support {
                        continue;
                    }
                }
                let z = d as f32 * scale;
                let dir = match ray_row {
                    Some(rr) => r.x_axis * rr[u][0] + r.y_axis * rr[u][1] + r.z_axis,
                    None => column_term[u] + row_term,
                };
                row[u] = dir * z + t;
                valid += 1;
            }
            valid
        })
        .sum();
    if valid == 0 {
        return Err(VisionError::Input(
            "depth image has no valid pixel (all zero or beyond range)".into(),
        ));
    }
    Ok(OrganisedCloud {
        width: w,
        height: h,
        points,
    })
}

/// `points[i] = r * points[i] + t` for the valid points, in parallel.
pub fn transform_points(points: &mut [Vec3], r: Mat3, t: Vec3) {
    points.par_chunks_mut(1 << 14).for_each(|chunk| {
        for p in chunk {
            if !p.x.is_nan() {
                *p = r * *p + t;
            }
        }
    });
}

/// Removes flying pixels (time-of-flight mixed pixels at depth edges, whose depth lies
/// between the two surfaces) from a depth image: a pixel is kept when at least `min_support`
/// of its 8 neighbours have a depth within `0.01 m + 0.008 z²` of its own (about three noise
/// sigmas of a Kinect v2 at that depth); the others become 0.
pub fn remove_flying_pixels(
    depth: &[u16],
    width: usize,
    height: usize,
    depth_scale: f64,
    min_support: usize,
) -> Vec<u16> {
    let mut out = depth.to_vec();
    if width < 3 || height < 3 || depth.len() != width * height {
        return out;
    }
    let scale = depth_scale as f32;
    let inv_scale = 1.0 / scale;
    out.par_chunks_mut(width).enumerate().for_each(|(v, row)| {
        if v == 0 || v + 1 == height {
            return;
        }
        for u in 1..width - 1 {
            let d = depth[v * width + u];
            if d == 0 {
                continue;
            }
            let t = flying_tolerance(d, scale, inv_scale);
            let mut support = 0;
            for (du, dv) in [
                (-1i32, -1i32),
                (0, -1),
                (1, -1),
                (-1, 0),
                (1, 0),
                (-1, 1),
                (0, 1),
                (1, 1),
            ] {
                let n = depth[(v as i32 + dv) as usize * width + (u as i32 + du) as usize];
                if n != 0 && (n as i32 - d as i32).abs() <= t {
                    support += 1;
                }
            }
            if support < min_support {
                row[u] = 0;
            }
        }
    });
    out
}

/// The depth difference (in depth units) within which a neighbour supports a pixel of depth
/// `d`: `0.01 m + 0.008 z²` (`inv_scale` = 1 / metres per unit: no division per pixel).
#[inline]
fn flying_tolerance(d: u16, scale: f32, inv_scale: f32) -> i32 {
    let z = d as f32 * scale;
    ((0.01 + 0.008 * z * z) * inv_scale) as i32
}

/// The part of space perception cares about, in the robot base frame. Points outside are
/// dropped before anything else looks at them.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum Workspace {
    /// An axis-aligned box `[min, max]`, metres.
    Box {
        /// Lower corner.
        min: [f64; 3],
        /// Upper corner.
        max: [f64; 3],
    },
    /// A ball around `center` of `radius` metres.
    Sphere {
        /// Centre.
        center: [f64; 3],
        /// Radius.
        radius: f64,
    },
}

impl Default for Workspace {
    /// The seed cell around a UR3 at the origin: the table (x ±0.5, y 0..0.75) and the
    /// space above it up to 1 m, the wall's front face, and a margin beyond the arm's reach.
    fn default() -> Self {
        Workspace::Box {
            min: [-0.75, -0.3, -0.1],
            max: [0.75, 0.9, 1.0],
        }
    }
}

impl Workspace {
    /// Whether a base-frame point lies inside (NaN points never do).
    #[inline]
    pub fn contains(&self, p: Vec3) -> bool {
        match *self {
            Workspace::Box { min, max } => {
                p.x >= min[0] as f32
                    && p.x <= max[0] as f32
                    && p.y >= min[1] as f32
                    && p.y <= max[1] as f32
                    && p.z >= min[2] as f32
                    && p.z <= max[2] as f32
            }
            Workspace::Sphere { center, radius } => {
                let c = Vec3::new(center[0] as f32, center[1] as f32, center[2] as f32);
                (p - c).length_squared() <= (radius * radius) as f32
            }
        }
    }

    /// Checks the workspace is a non-empty region.
    pub fn validate(&self) -> Result<(), VisionError> {
        let ok = match *self {
            Workspace::Box { min, max } => {
                (0..3).all(|k| min[k].is_finite() && max[k].is_finite() && min[k] < max[k])
            }
            Workspace::Sphere { center, radius } => {
                center.iter().all(|c| c.is_finite()) && radius.is_finite() && radius > 0.0
            }
        };
        if ok {
            Ok(())
        } else {
            Err(VisionError::Config(format!("workspace {self:?} is empty")))
        }
    }

    /// Indices of the valid points inside the workspace.
    pub fn crop_indices(&self, points: &[Vec3]) -> Vec<u32> {
        const CHUNK: usize = 1 << 15;
        let parts: Vec<Vec<u32>> = points
            .par_chunks(CHUNK)
            .enumerate()
            .map(|(c, chunk)| {
                let base = (c * CHUNK) as u32;
                chunk
                    .iter()
                    .enumerate()
                    .filter(|(_, p)| self.contains(**p))
                    .map(|(i, _)| base + i as u32)
                    .collect()
            })
            .collect();
        parts.concat()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn camera() -> Pinhole {
        Pinhole {
            width: 4,
            height: 3,
            fx: 2.0,
            fy: 2.0,
            cx: 1.5,
            cy: 1.0,
        }
    }

    #[test]
    fn back_projection_inverts_projection() {
        let cam = camera();
        let depth: Vec<u16> = (0..12).map(|i| 1000 + 10 * i as u16).collect();
        let cloud = OrganisedCloud::from_depth(&cam, &depth, 0.001, 10.0).unwrap();
        for v in 0..3 {
            for u in 0..4 {
                let p = cloud.points[v * 4 + u].as_dvec3();
                let (pu, pv) = cam.project(p).unwrap();
                assert!((pu - u as f64).abs() < 1e-4 && (pv - v as f64).abs() < 1e-4);
                assert!((p.z - depth[v * 4 + u] as f64 * 0.001).abs() < 1e-6);
            }
        }
    }

    #[test]
    fn zero_depth_is_invalid_and_all_zero_is_an_error() {
        let cam = camera();
        let mut depth = vec![0u16; 12];
        let err = OrganisedCloud::from_depth(&cam, &depth, 0.001, 10.0).unwrap_err();
        assert!(err.to_string().contains("no valid pixel"), "{err}");
        depth[5] = 1500;
        let cloud = OrganisedCloud::from_depth(&cam, &depth, 0.001, 10.0).unwrap();
        assert_eq!(cloud.valid_count(), 1);
        assert!(cloud.is_valid(5) && !cloud.is_valid(4));
    }

    #[test]
    fn size_mismatch_and_nan_depth_are_errors() {
        let cam = camera();
        let err = OrganisedCloud::from_depth(&cam, &[1000u16; 11], 0.001, 10.0).unwrap_err();
        assert!(err.to_string().contains("11 pixels"), "{err}");
        let err = OrganisedCloud::from_depth_f32(&cam, &[f32::NAN; 12], 10.0).unwrap_err();
        assert!(err.to_string().contains("no valid pixel"), "{err}");
        let err = OrganisedCloud::from_depth(&cam, &[1000u16; 12], f64::NAN, 10.0).unwrap_err();
        assert!(err.to_string().contains("depth scale"), "{err}");
    }

    #[test]
    fn transform_moves_points_into_the_base_frame() {
        let cam = camera();
        let cloud = OrganisedCloud::from_depth(&cam, &[2000u16; 12], 0.001, 10.0).unwrap();
        let base_from_camera = Pose::from_rpy([0.1, 1.75, 0.2], [-1.5, 0.1, 3.0]);
        let moved = cloud.transformed(&base_from_camera);
        for (a, b) in cloud.points.iter().zip(&moved.points) {
            let want = base_from_camera.transform_point(a.as_dvec3());
            assert!((want - b.as_dvec3()).length() < 1e-5);
        }
    }

    #[test]
    fn flying_pixels_between_surfaces_are_removed() {
        // Left half at 1.0 m, right half at 2.0 m, one mixed pixel at 1.5 m on the edge.
        let (w, h) = (8, 5);
        let mut depth: Vec<u16> = (0..w * h)
            .map(|i| if i % w < 4 { 1000 } else { 2000 })
            .collect();
        depth[2 * w + 4] = 1500;
        let out = remove_flying_pixels(&depth, w, h, 0.001, 3);
        assert_eq!(out[2 * w + 4], 0);
        assert_eq!(out[2 * w + 3], 1000);
        assert_eq!(out[2 * w + 5], 2000);
        assert_eq!(out.iter().filter(|&&d| d == 0).count(), 1);
    }

    #[test]
    fn fused_flying_pixel_filter_equals_filter_then_back_project() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand::rngs::StdRng::seed_from_u64(7);
        let cam = Pinhole {
            width: 37,
            height: 23,
            fx: 30.0,
            fy: 31.0,
            cx: 18.0,
            cy: 11.5,
        };
        // Patches of similar depth, holes and isolated spikes.
        let depth: Vec<u16> = (0..cam.pixels())
            .map(|i| match rng.random_range(0..10) {
                0 => 0,
                1 => rng.random_range(500..7000),
                _ => 1500 + ((i % cam.width) / 9) as u16 * 400 + rng.random_range(0..20),
            })
            .collect();
        for min_support in [0, 3, 5] {
            let fused =
                OrganisedCloud::from_depth_filtered(&cam, &depth, 0.001, 6.0, min_support).unwrap();
            let filtered = if min_support == 0 {
                depth.clone()
            } else {
                remove_flying_pixels(&depth, cam.width, cam.height, 0.001, min_support)
            };
            let two_pass = OrganisedCloud::from_depth(&cam, &filtered, 0.001, 6.0).unwrap();
            assert_eq!(fused.valid_count(), two_pass.valid_count());
            for (a, b) in fused.points.iter().zip(&two_pass.points) {
                assert!(a == b || (a.x.is_nan() && b.x.is_nan()), "{a} {b}");
            }
        }
    }

    #[test]
    fn back_projection_into_the_parent_equals_back_project_then_transform() {
        let cam = camera();
        let depth: Vec<u16> = (0..12)
            .map(|i| if i == 4 { 0 } else { 900 + 37 * i })
            .collect();
        let rays: Vec<[f32; 2]> = (0..12)
            .map(|i| [(i % 4) as f32 * 0.3 - 0.5, (i / 4) as f32 * 0.2 - 0.25])
            .collect();
        let base_from_camera = Pose::from_rpy([0.1, 1.75, 0.2], [-1.5, 0.1, 3.0]);
        for with_rays in [false, true] {
            let (fused, plain) = if with_rays {
                (
                    OrganisedCloud::from_depth_in_parent(
                        &cam,
                        Some(&rays),
                        &depth,
                        0.001,
                        10.0,
                        0,
                        &base_from_camera,
                    )
                    .unwrap(),
                    OrganisedCloud::from_depth_rays(&cam, &rays, &depth, 0.001, 10.0).unwrap(),
                )
            } else {
                (
                    OrganisedCloud::from_depth_in_parent(
                        &cam,
                        None,
                        &depth,
                        0.001,
                        10.0,
                        0,
                        &base_from_camera,
                    )
                    .unwrap(),
                    OrganisedCloud::from_depth(&cam, &depth, 0.001, 10.0).unwrap(),
                )
            };
            let moved = plain.transformed(&base_from_camera);
            assert_eq!(fused.valid_count(), 11);
            for (a, b) in fused.points.iter().zip(&moved.points) {
                assert!(
                    (a.x.is_nan() && b.x.is_nan()) || (*a - *b).length() < 1e-5,
                    "{a} {b}"
                );
            }
        }
        let err = OrganisedCloud::from_depth_in_parent(
            &cam,
            Some(&rays[..5]),
            &depth,
            0.001,
            10.0,
            0,
            &base_from_camera,
        )
        .unwrap_err();
        assert!(err.to_string().contains("ray table"), "{err}");
    }

    #[test]
    fn workspace_crop() {
        let ws = Workspace::Box {
            min: [0.0; 3],
            max: [1.0; 3],
        };
        let pts = [Vec3::splat(0.5), Vec3::splat(1.5), Vec3::NAN, Vec3::ZERO];
        assert_eq!(ws.crop_indices(&pts), vec![0, 3]);
        let ball = Workspace::Sphere {
            center: [0.0; 3],
            radius: 1.0,
        };
        assert!(ball.contains(Vec3::new(0.5, 0.5, 0.5)) && !ball.contains(Vec3::splat(0.7)));
        assert!(
            Workspace::Sphere {
                center: [0.0; 3],
                radius: -1.0
            }
            .validate()
            .is_err()
        );
    }
}
