//! The frame directory: one RGB-D frame on disk (`color.png`, `depth.png`, optional
//! `labels.png`, `camera.json`), its in-memory form [`Frame`], and the strict reader and atomic
//! writer. The format is described in the crate documentation and in `FORMAT.md`.

use std::fs;
use std::io::Cursor;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

use evade_kinematics::Pose;
use glam::DVec3;
use serde::{Deserialize, Serialize};

use crate::CameraError;

/// File name of the colour image (8-bit RGB PNG).
pub const COLOR_FILE: &str = "color.png";
/// File name of the depth image (16-bit grey PNG, units of `depth_scale` metres, 0 = no reading).
pub const DEPTH_FILE: &str = "depth.png";
/// File name of the optional per-pixel class ids (8-bit grey PNG, see [`crate::labels`]).
pub const LABELS_FILE: &str = "labels.png";
/// File name of the camera description (JSON).
pub const CAMERA_FILE: &str = "camera.json";

/// Largest accepted image side, pixels.
pub const MAX_IMAGE_SIDE: u32 = 16_384;

/// Default depth unit: one millimetre per count.
pub const DEFAULT_DEPTH_SCALE: f64 = 0.001;

/// Brown–Conrady lens distortion (OpenCV's `k1, k2, p1, p2, k3`), applied to normalised image
/// coordinates `(x/z, y/z)`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Distortion {
    /// Radial coefficient of r².
    pub k1: f64,
    /// Radial coefficient of r⁴.
    pub k2: f64,
    /// First tangential coefficient.
    pub p1: f64,
    /// Second tangential coefficient.
    pub p2: f64,
    /// Radial coefficient of r⁶.
    pub k3: f64,
}

impl Distortion {
    /// Distorts normalised coordinates.
    pub fn distort(&self, x: f64, y: f64) -> (f64, f64) {
        let r2 = x * x + y * y;
        let radial = 1.0 + r2 * (self.k1 + r2 * (self.k2 + r2 * self.k3));
        let xd = x * radial + 2.0 * self.p1 * x * y + self.p2 * (r2 + 2.0 * x * x);
        let yd = y * radial + self.p1 * (r2 + 2.0 * y * y) + 2.0 * self.p2 * x * y;
        (xd, yd)
    }

    /// Inverts [`Distortion::distort`] by fixed-point iteration (as OpenCV's `undistortPoints`).
    pub fn undistort(&self, xd: f64, yd: f64) -> (f64, f64) {
        let (mut x, mut y) = (xd, yd);
        for _ in 0..20 {
            let r2 = x * x + y * y;
            let radial = 1.0 + r2 * (self.k1 + r2 * (self.k2 + r2 * self.k3));
            let dx = 2.0 * self.p1 * x * y + self.p2 * (r2 + 2.0 * x * x);
            let dy = self.p1 * (r2 + 2.0 * y * y) + 2.0 * self.p2 * x * y;
            let nx = (xd - dx) / radial;
            let ny = (yd - dy) / radial;
            let done = (nx - x).abs() < 1e-12 && (ny - y).abs() < 1e-12;
            x = nx;
            y = ny;
            if done {
                break;
            }
        }
        (x, y)
    }

    fn values(&self) -> [f64; 5] {
        [self.k1, self.k2, self.p1, self.p2, self.k3]
    }
}

/// The separate depth sensor of an unregistered RGB-D camera: `depth.png` then lies on this
/// sensor's pixel grid instead of the colour grid.
#[derive(Clone, Debug, PartialEq)]
pub struct DepthSensor {
    /// Depth image width, pixels.
    pub width: u32,
    /// Depth image height, pixels.
    pub height: u32,
    /// Focal length along x, pixels.
    pub fx: f64,
    /// Focal length along y, pixels.
    pub fy: f64,
    /// Principal point x, pixels (pixel centres at integer coordinates).
    pub cx: f64,
    /// Principal point y, pixels.
    pub cy: f64,
    /// Pose of the depth sensor in the colour camera frame (`depth_to_color` in JSON).
    pub color_from_depth: Pose,
    /// Lens distortion of the depth sensor.
    pub distortion: Option<Distortion>,
}

/// What a camera is: pinhole intrinsics of the colour grid, the depth unit, where the camera
/// sits in the robot base frame, and optionally lens distortion and an unregistered depth sensor.
///
/// Camera axes follow OpenCV: x right, y down, z forward (the optical axis). Pixel centres lie
/// at integer coordinates, so the centre of a 1920 × 1080 image is (959.5, 539.5).
#[derive(Clone, Debug, PartialEq)]
pub struct CameraInfo {
    /// Image width, pixels.
    pub width: u32,
    /// Image height, pixels.
    pub height: u32,
    /// Focal length along x, pixels.
    pub fx: f64,
    /// Focal length along y, pixels.
    pub fy: f64,
    /// Principal point x, pixels.
    pub cx: f64,
    /// Principal point y, pixels.
    pub cy: f64,
    /// Metres per depth count.
    pub depth_scale: f64,
    /// Pose of the camera in the robot base frame (`camera_to_base` in JSON).
    pub base_from_camera: Pose,
    /// Lens distortion of the colour camera.
    pub distortion: Option<Distortion>,
    /// Separate depth sensor, when depth is not registered to the colour grid.
    pub depth_sensor: Option<DepthSensor>,
}

/// Kinect v2 colour focal length, pixels (typical factory calibration).
pub const KINECT_V2_FOCAL: f64 = 1081.37;

impl CameraInfo {
    /// Kinect-v2-like colour camera: 1920 × 1080, fx = fy = 1081.37, principal point at the image
    /// centre, millimetre depth, registered, no distortion.
    pub fn kinect_v2(base_from_camera: Pose) -> CameraInfo {
        CameraInfo {
            width: 1920,
            height: 1080,
            fx: KINECT_V2_FOCAL,
            fy: KINECT_V2_FOCAL,
            cx: 959.5,
            cy: 539.5,
            depth_scale: DEFAULT_DEPTH_SCALE,
            base_from_camera,
            distortion: None,
            depth_sensor: None,
        }
    }

    /// The same camera binned 2 × 2: half the size, focal lengths halved, principal point moved
    /// so that the same rays pass through the same (binned) pixels: `c' = (c + 0.5) / 2 − 0.5`.
    pub fn half(&self) -> CameraInfo {
        CameraInfo {
            width: (self.width / 2).max(1),
            height: (self.height / 2).max(1),
            fx: self.fx / 2.0,
            fy: self.fy / 2.0,
            cx: (self.cx + 0.5) / 2.0 - 0.5,
            cy: (self.cy + 0.5) / 2.0 - 0.5,
            ..self.clone()
        }
    }

    /// Number of pixels of the colour grid.
    pub fn pixel_count(&self) -> usize {
        self.width as usize * self.height as usize
    }

    /// Size `(width, height)` of the depth image: the colour grid unless unregistered.
    pub fn depth_size(&self) -> (u32, u32) {
        match &self.depth_sensor {
            Some(d) => (d.width, d.height),
            None => (self.width, self.height),
        }
    }

    /// Normalised ray `(x, y, 1)` (camera frame) through the colour pixel `(u, v)`, with lens
    /// distortion removed. A point at depth `z` on it is `z * ray`.
    pub fn pixel_ray(&self, u: f64, v: f64) -> DVec3 {
        let xd = (u - self.cx) / self.fx;
        let yd = (v - self.cy) / self.fy;
        let (x, y) = match &self.distortion {
            Some(d) => d.undistort(xd, yd),
            None => (xd, yd),
        };
        DVec3::new(x, y, 1.0)
    }

    /// Back-projects colour pixel `(u, v)` with depth `z` (metres along the optical axis) into
    /// the camera frame.
    pub fn back_project(&self, u: f64, v: f64, z: f64) -> DVec3 {
        self.pixel_ray(u, v) * z
    }

    /// Projects a point of the camera frame to colour pixel coordinates; `None` behind the
    /// camera.
    pub fn project(&self, point_in_camera: DVec3) -> Option<[f64; 2]> {
        pinhole_project(
            [self.fx, self.fy, self.cx, self.cy],
            self.distortion.as_ref(),
            point_in_camera,
        )
    }

    /// Pose of the sensor the depth image comes from, in the base frame: the colour camera
    /// when depth is registered, else the depth sensor.
    pub fn base_from_depth(&self) -> Pose {
        match &self.depth_sensor {
            None => self.base_from_camera,
            Some(ds) => self.base_from_camera * ds.color_from_depth,
        }
    }

    /// Projects a point of the depth sensor's frame (see [`CameraInfo::base_from_depth`]) to
    /// depth-image pixel coordinates; `None` behind the sensor.
    pub fn project_depth(&self, point_in_depth: DVec3) -> Option<[f64; 2]> {
        match &self.depth_sensor {
            None => self.project(point_in_depth),
            Some(ds) => pinhole_project(
                [ds.fx, ds.fy, ds.cx, ds.cy],
                ds.distortion.as_ref(),
                point_in_depth,
            ),
        }
    }

    /// Checks every number: positive sizes within [`MAX_IMAGE_SIDE`], positive finite focal
    /// lengths and depth scale, finite principal point and distortion.
    pub fn validate(&self) -> Result<(), String> {
        check_intrinsics(self.width, self.height, self.fx, self.fy, self.cx, self.cy)?;
        if !(self.depth_scale.is_finite() && self.depth_scale > 0.0) {
            return Err(format!(
                "depth_scale must be a positive number, got {}",
                self.depth_scale
            ));
        }
        if let Some(d) = &self.distortion
            && d.values().iter().any(|v| !v.is_finite())
        {
            return Err("distortion has a non-finite coefficient".into());
        }
        if let Some(s) = &self.depth_sensor {
            check_intrinsics(s.width, s.height, s.fx, s.fy, s.cx, s.cy)
                .map_err(|e| format!("depth_camera: {e}"))?;
            if let Some(d) = &s.distortion
                && d.values().iter().any(|v| !v.is_finite())
            {
                return Err("depth_camera: distortion has a non-finite coefficient".into());
            }
        }
        Ok(())
    }

    /// The JSON text of `camera.json` (pretty-printed, fields in a fixed order, floats in
    /// shortest round-trip form, trailing newline).
    pub fn to_json(&self) -> String {
        let json = CameraJson {
            width: self.width,
            height: self.height,
            fx: self.fx,
            fy: self.fy,
            cx: self.cx,
            cy: self.cy,
            depth_scale: self.depth_scale,
            camera_to_base: self.base_from_camera.to_matrix(),
            distortion: self.distortion,
            depth_camera: self.depth_sensor.as_ref().map(|s| DepthCameraJson {
                width: s.width,
                height: s.height,
                fx: s.fx,
                fy: s.fy,
                cx: s.cx,
                cy: s.cy,
                depth_to_color: s.color_from_depth.to_matrix(),
                distortion: s.distortion,
            }),
            stamp: None,
            joints: None,
        };
        // Serialising plain numbers and structs cannot fail.
        let mut text = serde_json::to_string_pretty(&json).unwrap_or_default();
        text.push('\n');
        text
    }
}

fn check_intrinsics(w: u32, h: u32, fx: f64, fy: f64, cx: f64, cy: f64) -> Result<(), String> {
    if w == 0 || h == 0 || w > MAX_IMAGE_SIDE || h > MAX_IMAGE_SIDE {
        return Err(format!(
            "image size {w}×{h} is outside 1..={MAX_IMAGE_SIDE} pixels per side"
        ));
    }
    for (name, v) in [("fx", fx), ("fy", fy)] {
        if !(v.is_finite() && v > 0.0) {
            return Err(format!("{name} must be a positive number, got {v}"));
        }
    }
    for (name, v) in [("cx", cx), ("cy", cy)] {
        if !v.is_finite() {
            return Err(format!("{name} must be a finite number, got {v}"));
        }
    }
    Ok(())
}

/// Pinhole projection with optional lens distortion; `[fx, fy, cx, cy]`.
fn pinhole_project(
    intrinsics: [f64; 4],
    distortion: Option<&Distortion>,
    point: DVec3,
) -> Option<[f64; 2]> {
    if point.z <= 1e-9 {
        return None;
    }
    let [fx, fy, cx, cy] = intrinsics;
    let (x, y) = (point.x / point.z, point.y / point.z);
    let (x, y) = match distortion {
        Some(d) => d.distort(x, y),
        None => (x, y),
    };
    Some([fx * x + cx, fy * y + cy])
}

#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct CameraJson {
    width: u32,
    height: u32,
    fx: f64,
    fy: f64,
    cx: f64,
    cy: f64,
    depth_scale: f64,
    camera_to_base: [[f64; 4]; 4],
    #[serde(default, skip_serializing_if = "Option::is_none")]
    distortion: Option<Distortion>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    depth_camera: Option<DepthCameraJson>,
    /// Capture metadata (see [`Capture`]); not part of [`CameraInfo`].
    #[serde(default, skip_serializing_if = "Option::is_none")]
    stamp: Option<f64>,
    /// Capture metadata (see [`Capture`]); not part of [`CameraInfo`].
    #[serde(default, skip_serializing_if = "Option::is_none")]
    joints: Option<[f64; 6]>,
}

/// The optional capture keys of a `camera.json`: when the frame was taken (`stamp`, seconds on
/// the recording's clock) and the arm's joints then (`joints`, radians). Read by
/// [`crate::sequence::FrameSequence`]; [`Frame`] does not carry them (writing a frame drops
/// them).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Capture {
    /// Capture time, s.
    pub stamp: Option<f64>,
    /// Joints at capture, rad.
    pub joints: Option<[f64; 6]>,
}

/// The capture keys of a `camera.json` text (the rest is checked by [`parse_camera_json`]).
/// A stamp must be finite and ≥ 0, joints finite.
pub fn parse_capture(bytes: &[u8]) -> Result<Capture, String> {
    let json: CameraJson = serde_json::from_slice(bytes).map_err(|e| e.to_string())?;
    if let Some(t) = json.stamp
        && !(t.is_finite() && t >= 0.0)
    {
        return Err(format!(
            "stamp = {t}: expected a finite number of seconds >= 0"
        ));
    }
    if let Some(q) = json.joints
        && q.iter().any(|v| !v.is_finite())
    {
        return Err("joints: expected six finite numbers (radians)".into());
    }
    Ok(Capture {
        stamp: json.stamp,
        joints: json.joints,
    })
}

#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct DepthCameraJson {
    width: u32,
    height: u32,
    fx: f64,
    fy: f64,
    cx: f64,
    cy: f64,
    depth_to_color: [[f64; 4]; 4],
    #[serde(default, skip_serializing_if = "Option::is_none")]
    distortion: Option<Distortion>,
}

/// Parses the text of a `camera.json` and validates every value. Never panics (a fuzz entry
/// point); the error message says what is wrong, without the file name (see [`read_frame`]).
pub fn parse_camera_json(bytes: &[u8]) -> Result<CameraInfo, String> {
    let json: CameraJson = serde_json::from_slice(bytes).map_err(|e| e.to_string())?;
    let base_from_camera = Pose::from_matrix(json.camera_to_base)
        .map_err(|e| format!("camera_to_base is not a rigid transform: {e}"))?;
    let depth_sensor = match json.depth_camera {
        None => None,
        Some(d) => Some(DepthSensor {
            width: d.width,
            height: d.height,
            fx: d.fx,
            fy: d.fy,
            cx: d.cx,
            cy: d.cy,
            color_from_depth: Pose::from_matrix(d.depth_to_color).map_err(|e| {
                format!("depth_camera.depth_to_color is not a rigid transform: {e}")
            })?,
            distortion: d.distortion,
        }),
    };
    let camera = CameraInfo {
        width: json.width,
        height: json.height,
        fx: json.fx,
        fy: json.fy,
        cx: json.cx,
        cy: json.cy,
        depth_scale: json.depth_scale,
        base_from_camera,
        distortion: json.distortion,
        depth_sensor,
    };
    camera.validate()?;
    Ok(camera)
}

/// An 8-bit RGB image, rows top to bottom, `data.len() == 3 * width * height`.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct RgbImage {
    /// Width, pixels.
    pub width: u32,
    /// Height, pixels.
    pub height: u32,
    /// Interleaved R, G, B bytes.
    pub data: Vec<u8>,
}

impl RgbImage {
    /// A black image.
    pub fn new(width: u32, height: u32) -> RgbImage {
        RgbImage {
            width,
            height,
            data: vec![0; 3 * width as usize * height as usize],
        }
    }

    /// The colour of pixel `(u, v)`.
    pub fn get(&self, u: u32, v: u32) -> [u8; 3] {
        let i = 3 * (v as usize * self.width as usize + u as usize);
        [self.data[i], self.data[i + 1], self.data[i + 2]]
    }
}

/// A depth image: counts of `scale` metres along the optical axis, 0 = no reading.
#[derive(Clone, Debug, PartialEq)]
pub struct DepthImage {
    /// Width, pixels.
    pub width: u32,
    /// Height, pixels.
    pub height: u32,
    /// Row-major depth counts.
    pub data: Vec<u16>,
    /// Metres per count (the `depth_scale` of `camera.json`).
    pub scale: f64,
}

impl DepthImage {
    /// Depth of pixel `(u, v)` in metres, `None` where there is no reading.
    pub fn metres(&self, u: u32, v: u32) -> Option<f64> {
        let raw = self.data[v as usize * self.width as usize + u as usize];
        (raw != 0).then(|| f64::from(raw) * self.scale)
    }

    /// The whole image in metres as `f32`, row-major, 0 where there is no reading (what
    /// `evade-seg`'s depth network reads; computed in `f64` then rounded, as that crate's
    /// own `depth.png` reader does).
    pub fn to_metres(&self) -> Vec<f32> {
        self.data
            .iter()
            .map(|&d| (f64::from(d) * self.scale) as f32)
            .collect()
    }
}

/// Per-pixel class ids (see [`crate::labels`]).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct LabelImage {
    /// Width, pixels.
    pub width: u32,
    /// Height, pixels.
    pub height: u32,
    /// Row-major class ids.
    pub data: Vec<u8>,
}

impl LabelImage {
    /// The class id of pixel `(u, v)`.
    pub fn get(&self, u: u32, v: u32) -> u8 {
        self.data[v as usize * self.width as usize + u as usize]
    }
}

/// One RGB-D frame: what a camera saw, and how to turn its pixels into points in the robot base
/// frame.
#[derive(Clone, Debug, PartialEq)]
pub struct Frame {
    /// Intrinsics, depth unit and pose.
    pub camera: CameraInfo,
    /// Colour image on the colour grid.
    pub color: RgbImage,
    /// Depth image (colour grid when registered).
    pub depth: DepthImage,
    /// Optional ground-truth or predicted class ids on the colour grid.
    pub labels: Option<LabelImage>,
}

impl Frame {
    /// Checks that the images agree with the camera and with each other.
    pub fn validate(&self) -> Result<(), CameraError> {
        self.camera.validate().map_err(CameraError::InvalidCamera)?;
        let expect = (self.camera.width, self.camera.height);
        check_size(COLOR_FILE, expect, (self.color.width, self.color.height))?;
        if self.color.data.len() != 3 * self.camera.pixel_count() {
            return Err(CameraError::InvalidCamera(
                "colour buffer length is not 3 × width × height".into(),
            ));
        }
        let depth_size = self.camera.depth_size();
        check_size(
            DEPTH_FILE,
            depth_size,
            (self.depth.width, self.depth.height),
        )?;
        if self.depth.data.len() != depth_size.0 as usize * depth_size.1 as usize {
            return Err(CameraError::InvalidCamera(
                "depth buffer length is not width × height".into(),
            ));
        }
        if self.depth.scale != self.camera.depth_scale {
            return Err(CameraError::InvalidCamera(format!(
                "depth image scale {} differs from camera depth_scale {}",
                self.depth.scale, self.camera.depth_scale
            )));
        }
        if let Some(labels) = &self.labels {
            check_size(LABELS_FILE, expect, (labels.width, labels.height))?;
            if labels.data.len() != self.camera.pixel_count() {
                return Err(CameraError::InvalidCamera(
                    "label buffer length is not width × height".into(),
                ));
            }
        }
        Ok(())
    }

    /// The point seen at colour pixel `(u, v)` in the robot base frame (registered depth only).
    pub fn point_in_base(&self, u: u32, v: u32) -> Option<DVec3> {
        if self.camera.depth_sensor.is_some() {
            return None;
        }
        let z = self.depth.metres(u, v)?;
        let point_in_camera = self.camera.back_project(f64::from(u), f64::from(v), z);
        Some(self.camera.base_from_camera * point_in_camera)
    }
}

fn check_size(file: &str, expected: (u32, u32), found: (u32, u32)) -> Result<(), CameraError> {
    if expected != found {
        return Err(CameraError::SizeMismatch {
            file: PathBuf::from(file),
            expected,
            found,
        });
    }
    Ok(())
}

// ---------------------------------------------------------------------------------------------
// PNG

/// Decompression bound: a deflate stream expands at most ~1032×, so a PNG whose header claims
/// more pixels than its bytes can hold is truncated or hostile; refusing it early avoids
/// allocating for a lie.
const MAX_DEFLATE_RATIO: usize = 1100;

struct DecodedPng {
    width: u32,
    height: u32,
    color: png::ColorType,
    depth: png::BitDepth,
    data: Vec<u8>,
}

fn decode_png(bytes: &[u8]) -> Result<DecodedPng, String> {
    let limits = png::Limits { bytes: 1 << 30 };
    let mut decoder = png::Decoder::new_with_limits(Cursor::new(bytes), limits);
    decoder.set_transformations(png::Transformations::IDENTITY);
    let mut reader = decoder
        .read_info()
        .map_err(|e| format!("not a readable PNG: {e}"))?;
    let (width, height) = reader.info().size();
    if width > MAX_IMAGE_SIDE || height > MAX_IMAGE_SIDE {
        return Err(format!(
            "image size {width}×{height} exceeds {MAX_IMAGE_SIDE} pixels per side"
        ));
    }
    let size = reader.output_buffer_size();
    if size > bytes.len().saturating_mul(MAX_DEFLATE_RATIO) + 4096 {
        return Err(format!(
            "truncated PNG: header claims {width}×{height} pixels but the file has only {} bytes",
            bytes.len()
        ));
    }
    let color = reader.info().color_type;
    let depth = reader.info().bit_depth;
    let mut data = vec![0; size];
    reader
        .next_frame(&mut data)
        .map_err(|e| format!("corrupt or truncated PNG: {e}"))?;
    Ok(DecodedPng {
        width,
        height,
        color,
        depth,
        data,
    })
}

fn describe(color: png::ColorType, depth: png::BitDepth) -> String {
    let bits = depth as u8;
    let kind = match color {
        png::ColorType::Grayscale => "grey",
        png::ColorType::Rgb => "RGB",
        png::ColorType::Indexed => "palette",
        png::ColorType::GrayscaleAlpha => "grey+alpha",
        png::ColorType::Rgba => "RGBA",
    };
    format!("{bits}-bit {kind}")
}

fn expect_format(
    png: &DecodedPng,
    color: png::ColorType,
    depth: png::BitDepth,
) -> Result<(), String> {
    if png.color != color || png.depth != depth {
        return Err(format!(
            "expected a {} PNG, found {}",
            describe(color, depth),
            describe(png.color, png.depth)
        ));
    }
    Ok(())
}

/// Decodes a colour image: 8-bit RGB PNG only. Never panics (a fuzz entry point).
pub fn decode_color_png(bytes: &[u8]) -> Result<RgbImage, String> {
    let png = decode_png(bytes)?;
    expect_format(&png, png::ColorType::Rgb, png::BitDepth::Eight)?;
    Ok(RgbImage {
        width: png.width,
        height: png.height,
        data: png.data,
    })
}

/// Decodes a depth image: 16-bit grey PNG only (big-endian samples, as PNG stores them). Never
/// panics (a fuzz entry point).
pub fn decode_depth_png(bytes: &[u8], scale: f64) -> Result<DepthImage, String> {
    let png = decode_png(bytes)?;
    expect_format(&png, png::ColorType::Grayscale, png::BitDepth::Sixteen)?;
    let data = png
        .data
        .chunks_exact(2)
        .map(|b| u16::from_be_bytes([b[0], b[1]]))
        .collect();
    Ok(DepthImage {
        width: png.width,
        height: png.height,
        data,
        scale,
    })
}

/// Decodes a label image: 8-bit grey PNG only. Never panics (a fuzz entry point).
pub fn decode_labels_png(bytes: &[u8]) -> Result<LabelImage, String> {
    let png = decode_png(bytes)?;
    expect_format(&png, png::ColorType::Grayscale, png::BitDepth::Eight)?;
    Ok(LabelImage {
        width: png.width,
        height: png.height,
        data: png.data,
    })
}

/// Encodes a PNG deterministically (fixed filter and fast deflate), so that writing the same
/// pixels always gives the same bytes.
pub fn encode_png(
    width: u32,
    height: u32,
    color: png::ColorType,
    depth: png::BitDepth,
    data: &[u8],
) -> Result<Vec<u8>, String> {
    let mut out = Vec::with_capacity(data.len() / 2 + 1024);
    {
        let mut encoder = png::Encoder::new(&mut out, width, height);
        encoder.set_color(color);
        encoder.set_depth(depth);
        encoder.set_compression(png::Compression::Fast);
        encoder.set_filter(png::FilterType::Up);
        encoder.set_adaptive_filter(png::AdaptiveFilterType::NonAdaptive);
        let mut writer = encoder.write_header().map_err(|e| e.to_string())?;
        writer.write_image_data(data).map_err(|e| e.to_string())?;
        writer.finish().map_err(|e| e.to_string())?;
    }
    Ok(out)
}

/// PNG bytes of a colour image.
pub fn encode_color_png(image: &RgbImage) -> Result<Vec<u8>, String> {
    encode_png(
        image.width,
        image.height,
        png::ColorType::Rgb,
        png::BitDepth::Eight,
        &image.data,
    )
}

/// PNG bytes of a depth image (16-bit grey).
pub fn encode_depth_png(image: &DepthImage) -> Result<Vec<u8>, String> {
    let bytes: Vec<u8> = image.data.iter().flat_map(|d| d.to_be_bytes()).collect();
    encode_png(
        image.width,
        image.height,
        png::ColorType::Grayscale,
        png::BitDepth::Sixteen,
        &bytes,
    )
}

/// PNG bytes of a label image (8-bit grey).
pub fn encode_labels_png(image: &LabelImage) -> Result<Vec<u8>, String> {
    encode_png(
        image.width,
        image.height,
        png::ColorType::Grayscale,
        png::BitDepth::Eight,
        &image.data,
    )
}

// ---------------------------------------------------------------------------------------------
// Directory reader and writer

fn read_file(dir: &Path, name: &str) -> Result<Option<Vec<u8>>, CameraError> {
    let path = dir.join(name);
    match fs::read(&path) {
        Ok(bytes) => Ok(Some(bytes)),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(None),
        Err(source) => Err(CameraError::Io { path, source }),
    }
}

fn require_file(dir: &Path, name: &str) -> Result<Vec<u8>, CameraError> {
    read_file(dir, name)?.ok_or_else(|| CameraError::MissingFile {
        path: dir.join(name),
    })
}

/// Reads a frame directory: `camera.json`, `color.png`, `depth.png` and, if present,
/// `labels.png`. Rejects missing files, wrong PNG formats, corrupt or truncated PNGs, invalid
/// camera values and images whose sizes disagree with `camera.json`; every error names the file.
pub fn read_frame(dir: &Path) -> Result<Frame, CameraError> {
    if !dir.is_dir() {
        return Err(CameraError::MissingFile {
            path: dir.to_path_buf(),
        });
    }
    let camera_path = dir.join(CAMERA_FILE);
    let camera = parse_camera_json(&require_file(dir, CAMERA_FILE)?).map_err(|message| {
        CameraError::CameraJson {
            path: camera_path,
            message,
        }
    })?;
    let png_error = |name: &str| {
        let path = dir.join(name);
        move |message| CameraError::Png { path, message }
    };
    let color = decode_color_png(&require_file(dir, COLOR_FILE)?).map_err(png_error(COLOR_FILE))?;
    let depth = decode_depth_png(&require_file(dir, DEPTH_FILE)?, camera.depth_scale)
        .map_err(png_error(DEPTH_FILE))?;
    let labels = match read_file(dir, LABELS_FILE)? {
        None => None,
        Some(bytes) => Some(decode_labels_png(&bytes).map_err(png_error(LABELS_FILE))?),
    };
    let frame = Frame {
        camera,
        color,
        depth,
        labels,
    };
    frame.validate().map_err(|e| match e {
        CameraError::SizeMismatch {
            file,
            expected,
            found,
        } => CameraError::SizeMismatch {
            file: dir.join(file),
            expected,
            found,
        },
        other => other,
    })?;
    Ok(frame)
}

/// The files of a frame directory as bytes, in writing order (`camera.json`, `color.png`,
/// `depth.png`, `labels.png` if any).
pub fn encode_frame(frame: &Frame) -> Result<Vec<(&'static str, Vec<u8>)>, CameraError> {
    frame.validate()?;
    let png_error = |name: &'static str| {
        move |message| CameraError::Png {
            path: PathBuf::from(name),
            message,
        }
    };
    let mut files = vec![
        (CAMERA_FILE, frame.camera.to_json().into_bytes()),
        (
            COLOR_FILE,
            encode_color_png(&frame.color).map_err(png_error(COLOR_FILE))?,
        ),
        (
            DEPTH_FILE,
            encode_depth_png(&frame.depth).map_err(png_error(DEPTH_FILE))?,
        ),
    ];
    if let Some(labels) = &frame.labels {
        files.push((
            LABELS_FILE,
            encode_labels_png(labels).map_err(png_error(LABELS_FILE))?,
        ));
    }
    Ok(files)
}

/// Writes a frame directory atomically (see [`write_files_atomically`]).
pub fn write_frame(dir: &Path, frame: &Frame) -> Result<(), CameraError> {
    let files = encode_frame(frame)?;
    write_files_atomically(dir, &files)
}

static TEMP_COUNTER: AtomicU64 = AtomicU64::new(0);

/// Writes a directory of files atomically: everything goes into a hidden sibling temporary
/// directory which is then renamed onto `dir` (replacing an existing `dir`), so a reader never
/// sees a half-written frame and a crash leaves at worst a stray temporary directory.
pub fn write_files_atomically<B: AsRef<[u8]>>(
    dir: &Path,
    files: &[(&str, B)],
) -> Result<(), CameraError> {
    let io = |path: &Path| {
        let path = path.to_path_buf();
        move |source| CameraError::Io { path, source }
    };
    let name = dir
        .file_name()
        .ok_or_else(|| CameraError::InvalidArgument(format!("{} has no file name", dir.display())))?
        .to_string_lossy()
        .into_owned();
    let parent = match dir.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    };
    fs::create_dir_all(&parent).map_err(io(&parent))?;
    let unique = format!(
        "{}-{}",
        std::process::id(),
        TEMP_COUNTER.fetch_add(1, Ordering::Relaxed)
    );
    let temp = parent.join(format!(".{name}.tmp-{unique}"));
    let result = (|| {
        fs::create_dir(&temp).map_err(io(&temp))?;
        for (file, bytes) in files {
            let path = temp.join(file);
            fs::write(&path, bytes).map_err(io(&path))?;
        }
        if dir.exists() {
            let old = parent.join(format!(".{name}.old-{unique}"));
            fs::rename(dir, &old).map_err(io(dir))?;
            fs::rename(&temp, dir).map_err(io(dir))?;
            fs::remove_dir_all(&old).map_err(io(&old))?;
        } else {
            fs::rename(&temp, dir).map_err(io(dir))?;
        }
        Ok(())
    })();
    if result.is_err() && temp.exists() {
        // Best effort: the error being returned is the one that matters.
        let _ = fs::remove_dir_all(&temp);
    }
    result
}
