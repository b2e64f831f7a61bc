//! ROS image and camera messages to evade's frame layout and back: colour `rgb8`, `bgr8`,
//! `rgba8`, `bgra8` to 8-bit RGB; depth `16UC1` (millimetres) and `32FC1` (metres) to 16-bit
//! millimetre counts; `plumb_bob` camera info to pinhole intrinsics with Brown–Conrady
//! distortion.

use evade_camera::{CameraInfo, DEFAULT_DEPTH_SCALE, DepthImage, Distortion, RgbImage};
use evade_kinematics::Pose;

use crate::msgs::{CameraInfoMsg, Header, Image};

/// Checks the size and row stride of an image with `bytes_per_pixel`.
fn check_layout(img: &Image<'_>, bytes_per_pixel: usize) -> Result<(usize, usize, usize), String> {
    let (w, h) = (img.width as usize, img.height as usize);
    if w == 0
        || h == 0
        || img.width > evade_camera::frame::MAX_IMAGE_SIDE
        || img.height > evade_camera::frame::MAX_IMAGE_SIDE
    {
        return Err(format!(
            "image size {w}×{h} is outside 1..={} pixels per side",
            evade_camera::frame::MAX_IMAGE_SIDE
        ));
    }
    let row = w.saturating_mul(bytes_per_pixel);
    let step = img.step as usize;
    if step < row {
        return Err(format!(
            "step {step} is shorter than a row of {w} `{}` pixels ({row} bytes)",
            img.encoding
        ));
    }
    let need = step.saturating_mul(h - 1).saturating_add(row);
    if img.data.len() < need {
        return Err(format!(
            "data has {} bytes, {w}×{h} `{}` with step {step} needs {need} (payload cut short?)",
            img.data.len(),
            img.encoding
        ));
    }
    Ok((w, h, step))
}

fn color_layout(encoding: &str) -> Result<(usize, [usize; 3]), String> {
    Ok(match encoding {
        "rgb8" => (3, [0, 1, 2]),
        "bgr8" => (3, [2, 1, 0]),
        "rgba8" => (4, [0, 1, 2]),
        "bgra8" => (4, [2, 1, 0]),
        other => {
            return Err(format!(
                "colour encoding `{other}` is not supported (rgb8, bgr8, rgba8, bgra8)"
            ));
        }
    })
}

fn depth_bytes_per_pixel(encoding: &str) -> Result<usize, String> {
    match encoding {
        "16UC1" | "mono16" => Ok(2),
        "32FC1" => Ok(4),
        other => Err(format!(
            "depth encoding `{other}` is not supported (16UC1 millimetres, 32FC1 metres)"
        )),
    }
}

/// The checks of [`color_from_msg`] (encoding, size, stride, data length) without converting.
pub fn check_color(img: &Image<'_>) -> Result<(), String> {
    check_layout(img, color_layout(&img.encoding)?.0).map(|_| ())
}

/// The checks of [`depth_from_msg`] without converting.
pub fn check_depth(img: &Image<'_>) -> Result<(), String> {
    check_layout(img, depth_bytes_per_pixel(&img.encoding)?).map(|_| ())
}

/// A colour image message as 8-bit RGB.
pub fn color_from_msg(img: &Image<'_>) -> Result<RgbImage, String> {
    let (bpp, order) = color_layout(&img.encoding)?;
    let (w, h, step) = check_layout(img, bpp)?;
    let mut data = vec![0u8; 3 * w * h];
    for (y, out_row) in data.chunks_exact_mut(3 * w).enumerate() {
        let row = &img.data[y * step..y * step + w * bpp];
        if bpp == 3 && order == [0, 1, 2] {
            out_row.copy_from_slice(row);
        } else {
            for (o, p) in out_row.chunks_exact_mut(3).zip(row.chunks_exact(bpp)) {
                o[0] = p[order[0]];
                o[1] = p[order[1]];
                o[2] = p[order[2]];
            }
        }
    }
    Ok(RgbImage {
        width: img.width,
        height: img.height,
        data,
    })
}

/// A depth image message as millimetre counts ([`DEFAULT_DEPTH_SCALE`]); `32FC1` metres are
/// rounded to the millimetre, and NaN, infinite, non-positive or over 65.535 m values become 0
/// (no reading).
pub fn depth_from_msg(img: &Image<'_>) -> Result<DepthImage, String> {
    let bpp = depth_bytes_per_pixel(&img.encoding)?;
    let (w, h, step) = check_layout(img, bpp)?;
    let mut data = vec![0u16; w * h];
    let big = img.is_bigendian;
    for (y, out_row) in data.chunks_exact_mut(w).enumerate() {
        let row = &img.data[y * step..y * step + w * bpp];
        if bpp == 2 {
            for (o, p) in out_row.iter_mut().zip(row.chunks_exact(2)) {
                let b = [p[0], p[1]];
                *o = if big {
                    u16::from_be_bytes(b)
                } else {
                    u16::from_le_bytes(b)
                };
            }
        } else {
            for (o, p) in out_row.iter_mut().zip(row.chunks_exact(4)) {
                let b = [p[0], p[1], p[2], p[3]];
                let m = if big {
                    f32::from_be_bytes(b)
                } else {
                    f32::from_le_bytes(b)
                };
                let mm = f64::from(m) * 1000.0;
                *o = if (0.5..65_535.5).contains(&mm) {
                    mm.round() as u16
                } else {
                    0
                };
            }
        }
    }
    Ok(DepthImage {
        width: img.width,
        height: img.height,
        data,
        scale: DEFAULT_DEPTH_SCALE,
    })
}

/// Camera info to evade's camera (pose and depth scale filled in by the caller). Plumb bob
/// only (5 coefficients, OpenCV's `k1, k2, p1, p2, k3`); any model whose coefficients are all
/// zero is no distortion; other models are refused.
pub fn camera_from_msg(info: &CameraInfoMsg, base_from_camera: Pose) -> Result<CameraInfo, String> {
    let all_zero = info.d.iter().all(|&v| v == 0.0);
    let distortion = match info.distortion_model.as_str() {
        _ if all_zero => None,
        "plumb_bob" => {
            if info.d.len() != 5 {
                return Err(format!(
                    "plumb_bob distortion needs 5 coefficients, got {}",
                    info.d.len()
                ));
            }
            Some(Distortion {
                k1: info.d[0],
                k2: info.d[1],
                p1: info.d[2],
                p2: info.d[3],
                k3: info.d[4],
            })
        }
        other => {
            return Err(format!(
                "distortion model `{other}` is not supported: evade reads plumb_bob (Brown–Conrady k1, k2, p1, p2, k3) or no distortion; rectify the images first (image_proc) and record the rectified topic"
            ));
        }
    };
    if info.binning_x > 1 || info.binning_y > 1 {
        return Err(format!(
            "binning {}×{} is not supported",
            info.binning_x, info.binning_y
        ));
    }
    if info.roi[2] != 0 || info.roi[3] != 0 {
        return Err("a region of interest is not supported".into());
    }
    let k = info.k;
    let camera = CameraInfo {
        width: info.width,
        height: info.height,
        fx: k[0],
        fy: k[4],
        cx: k[2],
        cy: k[5],
        depth_scale: DEFAULT_DEPTH_SCALE,
        base_from_camera,
        distortion,
        depth_sensor: None,
    };
    camera.validate()?;
    Ok(camera)
}

/// Camera info of evade's camera (plumb bob, zeros when undistorted).
pub fn msg_from_camera(camera: &CameraInfo, header: Header) -> CameraInfoMsg {
    let d = match &camera.distortion {
        Some(d) => vec![d.k1, d.k2, d.p1, d.p2, d.k3],
        None => vec![0.0; 5],
    };
    let (fx, fy, cx, cy) = (camera.fx, camera.fy, camera.cx, camera.cy);
    CameraInfoMsg {
        header,
        height: camera.height,
        width: camera.width,
        distortion_model: "plumb_bob".into(),
        d,
        k: [fx, 0.0, cx, 0.0, fy, cy, 0.0, 0.0, 1.0],
        r: [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0],
        p: [fx, 0.0, cx, 0.0, 0.0, fy, cy, 0.0, 0.0, 0.0, 1.0, 0.0],
        binning_x: 0,
        binning_y: 0,
        roi: [0; 4],
        roi_do_rectify: false,
    }
}

/// The bytes of a `16UC1` little-endian image of a depth image's counts converted to
/// millimetres (counts of another scale are rescaled and rounded).
pub fn depth_mm_bytes(depth: &DepthImage) -> Vec<u8> {
    let mut out = Vec::with_capacity(depth.data.len() * 2);
    if depth.scale == DEFAULT_DEPTH_SCALE {
        for d in &depth.data {
            out.extend_from_slice(&d.to_le_bytes());
        }
    } else {
        let k = depth.scale / DEFAULT_DEPTH_SCALE;
        for &d in &depth.data {
            let mm = (f64::from(d) * k).round();
            let v = if mm < 65_535.5 { mm as u16 } else { 0 };
            out.extend_from_slice(&v.to_le_bytes());
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn header() -> Header {
        Header {
            stamp: 0.0,
            frame_id: "f".into(),
        }
    }

    #[test]
    fn colour_encodings_and_row_padding() {
        // 2×1 image, rows padded to 8 bytes.
        let data = [10, 20, 30, 40, 50, 60, 0, 0];
        let img = |enc: &str, step, data: &'static [u8]| Image {
            header: header(),
            height: 1,
            width: 2,
            encoding: enc.into(),
            is_bigendian: false,
            step,
            data,
        };
        let leaked: &'static [u8] = Box::leak(Box::new(data));
        assert_eq!(
            color_from_msg(&img("rgb8", 8, leaked)).unwrap().data,
            vec![10, 20, 30, 40, 50, 60]
        );
        assert_eq!(
            color_from_msg(&img("bgr8", 8, leaked)).unwrap().data,
            vec![30, 20, 10, 60, 50, 40]
        );
        let rgba: &'static [u8] = &[1, 2, 3, 255, 4, 5, 6, 255];
        assert_eq!(
            color_from_msg(&img("bgra8", 8, rgba)).unwrap().data,
            vec![3, 2, 1, 6, 5, 4]
        );
        assert_eq!(
            color_from_msg(&img("rgba8", 8, rgba)).unwrap().data,
            vec![1, 2, 3, 4, 5, 6]
        );
        let e = color_from_msg(&img("yuv422", 8, leaked)).unwrap_err();
        assert!(e.contains("yuv422"), "{e}");
        let e = color_from_msg(&img("rgb8", 8, &leaked[..5])).unwrap_err();
        assert!(e.contains("cut short"), "{e}");
    }

    #[test]
    fn depth_encodings() {
        let mm: &'static [u8] = &[0xe8, 0x03, 0x00, 0x00];
        let img = Image {
            header: header(),
            height: 1,
            width: 2,
            encoding: "16UC1".into(),
            is_bigendian: false,
            step: 4,
            data: mm,
        };
        assert_eq!(depth_from_msg(&img).unwrap().data, vec![1000, 0]);
        let metres: Vec<u8> = [1.2345f32, f32::NAN]
            .iter()
            .flat_map(|v| v.to_be_bytes())
            .collect();
        let metres: &'static [u8] = Box::leak(metres.into_boxed_slice());
        let img = Image {
            encoding: "32FC1".into(),
            is_bigendian: true,
            step: 8,
            data: metres,
            ..img
        };
        assert_eq!(depth_from_msg(&img).unwrap().data, vec![1235, 0]);
    }

    #[test]
    fn camera_info_models() {
        let camera = evade_camera::scenario::default_camera(true);
        let mut msg = msg_from_camera(&camera, header());
        let back = camera_from_msg(&msg, camera.base_from_camera).unwrap();
        assert_eq!(back, camera);
        msg.distortion_model = "rational_polynomial".into();
        msg.d = vec![0.1, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0];
        let e = camera_from_msg(&msg, Pose::IDENTITY).unwrap_err();
        assert!(e.contains("rational_polynomial"), "{e}");
        msg.distortion_model = "plumb_bob".into();
        msg.d = vec![0.1, -0.05, 0.001, 0.002, 0.0];
        let c = camera_from_msg(&msg, Pose::IDENTITY).unwrap();
        assert_eq!(c.distortion.unwrap().k2, -0.05);
    }
}
