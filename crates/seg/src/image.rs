//! The pixels the segmenter reads and writes: a frame directory's `color.png`, `labels.png`
//! and, for a depth network, `depth.png` with the `depth_scale` of `camera.json` (the format
//! is evade-camera's; this crate reads only these files, so that it needs nothing but `png`
//! and `serde_json`), and the resampling between frame and network resolution.

use rayon::prelude::*;
use std::path::Path;

use crate::SegError;
use crate::size::Focal;

/// An 8-bit RGB image, rows top to bottom, interleaved `R, G, B`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Rgb {
    /// Width, pixels.
    pub width: usize,
    /// Height, pixels.
    pub height: usize,
    /// `3 * width * height` bytes.
    pub data: Vec<u8>,
}

/// One labelled frame: its colour image and the class id of every pixel.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct LabelledImage {
    /// The colour image.
    pub rgb: Rgb,
    /// `width * height` class ids, row-major.
    pub labels: Vec<u8>,
}

/// Decodes an 8-bit PNG into its pixels and channel count; never panics.
fn decode_png8(bytes: &[u8]) -> Result<(usize, usize, usize, Vec<u8>), String> {
    let mut decoder = png::Decoder::new(bytes);
    decoder.set_transformations(png::Transformations::EXPAND);
    let mut reader = decoder.read_info().map_err(|e| e.to_string())?;
    let mut buf = vec![0; reader.output_buffer_size()];
    let info = reader.next_frame(&mut buf).map_err(|e| e.to_string())?;
    if info.bit_depth != png::BitDepth::Eight {
        return Err(format!(
            "expected 8-bit samples, found {:?}",
            info.bit_depth
        ));
    }
    let channels = info.color_type.samples();
    let (w, h) = (info.width as usize, info.height as usize);
    buf.truncate(w * h * channels);
    Ok((w, h, channels, buf))
}

/// Decodes an 8-bit RGB (or RGBA, alpha dropped) PNG. Never panics on bad bytes.
pub fn decode_rgb_png(bytes: &[u8]) -> Result<Rgb, String> {
    let (width, height, channels, buf) = decode_png8(bytes)?;
    let data = match channels {
        3 => buf,
        4 => buf
            .chunks_exact(4)
            .flat_map(|p| [p[0], p[1], p[2]])
            .collect(),
        n => return Err(format!("expected an RGB image, found {n} channel(s)")),
    };
    Ok(Rgb {
        width,
        height,
        data,
    })
}

/// Decodes an 8-bit grey PNG of class ids. Never panics on bad bytes.
pub fn decode_labels_png(bytes: &[u8]) -> Result<(usize, usize, Vec<u8>), String> {
    let (w, h, channels, buf) = decode_png8(bytes)?;
    if channels != 1 {
        return Err(format!(
            "expected a 1-channel (grey) label image, found {channels} channels"
        ));
    }
    Ok((w, h, buf))
}

/// Encodes class ids as an 8-bit grey PNG.
pub fn encode_labels_png(width: usize, height: usize, labels: &[u8]) -> Result<Vec<u8>, String> {
    let mut out = Vec::new();
    {
        let mut enc = png::Encoder::new(&mut out, width as u32, height as u32);
        enc.set_color(png::ColorType::Grayscale);
        enc.set_depth(png::BitDepth::Eight);
        let mut w = enc.write_header().map_err(|e| e.to_string())?;
        w.write_image_data(labels).map_err(|e| e.to_string())?;
    }
    Ok(out)
}

pub(crate) fn read(path: &Path) -> Result<Vec<u8>, SegError> {
    std::fs::read(path).map_err(|source| SegError::Io {
        path: path.to_path_buf(),
        source,
    })
}

/// Reads `DIR/color.png`.
pub fn read_color(frame_dir: &Path) -> Result<Rgb, SegError> {
    let path = frame_dir.join("color.png");
    decode_rgb_png(&read(&path)?).map_err(|reason| SegError::BadImage { path, reason })
}

/// Reads `DIR/color.png` and `DIR/labels.png`, checking that their sizes agree.
pub fn read_labelled(frame_dir: &Path) -> Result<LabelledImage, SegError> {
    let rgb = read_color(frame_dir)?;
    let path = frame_dir.join("labels.png");
    let (w, h, labels) = decode_labels_png(&read(&path)?).map_err(|reason| SegError::BadImage {
        path: path.clone(),
        reason,
    })?;
    if (w, h) != (rgb.width, rgb.height) {
        return Err(SegError::BadImage {
            path,
            reason: format!(
                "labels are {w}×{h} but color.png is {}×{}",
                rgb.width, rgb.height
            ),
        });
    }
    Ok(LabelledImage { rgb, labels })
}

/// [`read_labelled`] and the depth registered to its colour image ([`read_depth`]).
pub fn read_labelled_rgbd(frame_dir: &Path) -> Result<(LabelledImage, Vec<f32>), SegError> {
    let img = read_labelled(frame_dir)?;
    let depth = read_depth(frame_dir, img.rgb.width, img.rgb.height)?;
    Ok((img, depth))
}

/// Decodes a 16-bit grey PNG into its raw samples. Never panics on bad bytes.
pub fn decode_depth_png(bytes: &[u8]) -> Result<(usize, usize, Vec<u16>), String> {
    let decoder = png::Decoder::new(bytes);
    let mut reader = decoder.read_info().map_err(|e| e.to_string())?;
    let mut buf = vec![0; reader.output_buffer_size()];
    let info = reader.next_frame(&mut buf).map_err(|e| e.to_string())?;
    if info.bit_depth != png::BitDepth::Sixteen || info.color_type != png::ColorType::Grayscale {
        return Err(format!(
            "expected a 16-bit grey depth image, found {:?} {:?}",
            info.color_type, info.bit_depth
        ));
    }
    let (w, h) = (info.width as usize, info.height as usize);
    let data = buf[..w * h * 2]
        .chunks_exact(2)
        .map(|b| u16::from_be_bytes([b[0], b[1]]))
        .collect();
    Ok((w, h, data))
}

/// What the segmenter reads of a frame directory's `camera.json` (the format belongs to
/// evade-camera; this reads only these fields).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FrameCamera {
    /// Metres per depth count (`depth_scale`; 0.001 if absent).
    pub depth_scale: f64,
    /// The colour grid's focal lengths (`fx`, `fy`), if given: what the size check needs.
    pub focal: Option<Focal>,
}

/// Reads `DIR/camera.json`, refusing a frame whose depth is on a separate sensor's grid
/// (`depth_sensor`): the segmenter needs depth registered to the colour image.
pub fn read_camera(frame_dir: &Path) -> Result<FrameCamera, SegError> {
    let path = frame_dir.join("camera.json");
    let bad = |reason: String| SegError::BadImage {
        path: path.clone(),
        reason,
    };
    let camera: serde_json::Value =
        serde_json::from_slice(&read(&path)?).map_err(|e| bad(e.to_string()))?;
    if camera.get("depth_sensor").is_some_and(|v| !v.is_null()) {
        return Err(bad(
            "the depth image is on a separate sensor's grid; the depth segmenter needs \
             depth registered to the colour image"
                .into(),
        ));
    }
    let positive = |key: &str| -> Result<Option<f64>, SegError> {
        match camera.get(key) {
            None => Ok(None),
            Some(v) => v
                .as_f64()
                .filter(|s| s.is_finite() && *s > 0.0)
                .map(Some)
                .ok_or_else(|| bad(format!("{key} {v}: expected a positive number"))),
        }
    };
    let depth_scale = positive("depth_scale")?.unwrap_or(0.001);
    let focal = match (positive("fx")?, positive("fy")?) {
        (Some(fx), Some(fy)) => Some(Focal { fx, fy }),
        _ => None,
    };
    Ok(FrameCamera { depth_scale, focal })
}

/// Reads `DIR/depth.png` in metres (0 = no reading), scaled by `DIR/camera.json`'s
/// `depth_scale`, and checks that it lies on the colour image's `width × height` grid: a
/// frame from a separate depth sensor (`depth_sensor` in `camera.json`) must be registered
/// first.
pub fn read_depth(frame_dir: &Path, width: usize, height: usize) -> Result<Vec<f32>, SegError> {
    read_depth_with(frame_dir, &read_camera(frame_dir)?, width, height)
}

/// As [`read_depth`], with the frame's `camera.json` already read.
pub fn read_depth_with(
    frame_dir: &Path,
    camera: &FrameCamera,
    width: usize,
    height: usize,
) -> Result<Vec<f32>, SegError> {
    let path = frame_dir.join("depth.png");
    let (w, h, raw) = decode_depth_png(&read(&path)?).map_err(|reason| SegError::BadImage {
        path: path.clone(),
        reason,
    })?;
    if (w, h) != (width, height) {
        return Err(SegError::BadImage {
            path,
            reason: format!("depth is {w}×{h} but color.png is {width}×{height}"),
        });
    }
    let scale = camera.depth_scale;
    Ok(raw.iter().map(|&d| (f64::from(d) * scale) as f32).collect())
}

/// Writes class ids as `path` (8-bit grey PNG), through a temporary file and a rename.
pub fn write_labels(
    path: &Path,
    width: usize,
    height: usize,
    labels: &[u8],
) -> Result<(), SegError> {
    let bytes = encode_labels_png(width, height, labels).map_err(|reason| SegError::BadImage {
        path: path.to_path_buf(),
        reason,
    })?;
    write_atomically(path, &bytes)
}

/// Writes `bytes` to `path.tmp`, then renames it over `path`.
pub fn write_atomically(path: &Path, bytes: &[u8]) -> Result<(), SegError> {
    let mut tmp = path.as_os_str().to_owned();
    tmp.push(".tmp");
    let tmp = std::path::PathBuf::from(tmp);
    let io = |source| SegError::Io {
        path: path.to_path_buf(),
        source,
    };
    std::fs::write(&tmp, bytes).map_err(io)?;
    std::fs::rename(&tmp, path).map_err(io)
}

/// Area-average resize of interleaved 8-bit RGB (box filter with fractional footprints, so
/// no aliasing when shrinking 960×540 → 320×180, and exact averages for integer factors).
pub fn resize_rgb_area(src: &Rgb, width: usize, height: usize) -> Rgb {
    let xs = area_taps(src.width, width);
    let ys = area_taps(src.height, height);
    // Horizontal pass into f32 rows, then vertical; rows in parallel (each value is
    // computed as by one thread).
    let mut tmp = vec![0f32; src.height * width * 3];
    tmp.par_chunks_exact_mut(width * 3)
        .zip(src.data.par_chunks_exact(src.width * 3))
        .for_each(|(dst, row)| {
            for (ox, taps) in xs.iter().enumerate() {
                let mut acc = [0f32; 3];
                for &(ix, wgt) in taps {
                    for (a, &v) in acc.iter_mut().zip(&row[ix * 3..ix * 3 + 3]) {
                        *a += wgt * f32::from(v);
                    }
                }
                dst[ox * 3..ox * 3 + 3].copy_from_slice(&acc);
            }
        });
    let mut data = vec![0u8; width * height * 3];
    data.par_chunks_exact_mut(width * 3).zip(&ys).for_each_init(
        || vec![0f32; width * 3],
        |acc, (out_row, taps)| {
            // Tap by tap over the whole row (vectorised); each value still sums its
            // taps in order.
            acc.fill(0.0);
            for &(iy, wgt) in taps {
                for (a, &v) in acc.iter_mut().zip(&tmp[iy * width * 3..][..width * 3]) {
                    *a += wgt * v;
                }
            }
            for (out, &v) in out_row.iter_mut().zip(acc.iter()) {
                *out = v.round().clamp(0.0, 255.0) as u8;
            }
        },
    );
    Rgb {
        width,
        height,
        data,
    }
}

/// For each of `n_out` output cells, the source indices it covers and their weights (sum 1).
fn area_taps(n_in: usize, n_out: usize) -> Vec<Vec<(usize, f32)>> {
    let scale = n_in as f64 / n_out as f64;
    (0..n_out)
        .map(|o| {
            let (a, b) = (o as f64 * scale, (o + 1) as f64 * scale);
            let mut taps = Vec::new();
            let mut i = a.floor() as usize;
            while (i as f64) < b && i < n_in {
                let overlap = (b.min(i as f64 + 1.0) - a.max(i as f64)) / scale;
                if overlap > 1e-9 {
                    taps.push((i, overlap as f32));
                }
                i += 1;
            }
            if taps.is_empty() {
                taps.push((n_in.saturating_sub(1).min(a as usize), 1.0));
            }
            taps
        })
        .collect()
}

/// Area-average resize of depths (metres) over the valid readings only (`> 0`, finite); a
/// cell without any valid reading is 0.
pub fn resize_depth_area(
    src: &[f32],
    src_width: usize,
    src_height: usize,
    width: usize,
    height: usize,
) -> Vec<f32> {
    let xs = area_taps(src_width, width);
    let ys = area_taps(src_height, height);
    let valid = |d: f32| d > 0.0 && d.is_finite();
    // Horizontal pass: weighted sums and weights of valid readings, then vertical; rows
    // in parallel.
    let mut sum = vec![0f32; src_height * width];
    let mut wsum = vec![0f32; src_height * width];
    sum.par_chunks_exact_mut(width)
        .zip(wsum.par_chunks_exact_mut(width))
        .zip(src.par_chunks_exact(src_width))
        .for_each(|((sum, wsum), row)| {
            for (ox, taps) in xs.iter().enumerate() {
                for &(ix, wgt) in taps {
                    if valid(row[ix]) {
                        sum[ox] += wgt * row[ix];
                        wsum[ox] += wgt;
                    }
                }
            }
        });
    let mut out = vec![0f32; width * height];
    out.par_chunks_exact_mut(width).zip(&ys).for_each_init(
        || (vec![0f32; width], vec![0f32; width]),
        |(s, w), (out_row, taps)| {
            // Tap by tap over the whole row (vectorised); each value still sums its
            // taps in order.
            s.fill(0.0);
            w.fill(0.0);
            for &(iy, wgt) in taps {
                let (sr, wr) = (&sum[iy * width..][..width], &wsum[iy * width..][..width]);
                for (((s, w), &a), &b) in s.iter_mut().zip(w.iter_mut()).zip(sr).zip(wr) {
                    *s += wgt * a;
                    *w += wgt * b;
                }
            }
            for ((o, &s), &w) in out_row.iter_mut().zip(s.iter()).zip(w.iter()) {
                if w > 1e-6 {
                    *o = s / w;
                }
            }
        },
    );
    out
}

/// Nearest-neighbour resize of class ids (the source pixel under each output pixel's centre).
pub fn resize_labels_nearest(
    src: &[u8],
    src_width: usize,
    src_height: usize,
    width: usize,
    height: usize,
) -> Vec<u8> {
    let map = |o: usize, n_out: usize, n_in: usize| {
        (((o as f64 + 0.5) * n_in as f64 / n_out as f64) as usize).min(n_in - 1)
    };
    let cols: Vec<usize> = (0..width).map(|x| map(x, width, src_width)).collect();
    let mut out = Vec::with_capacity(width * height);
    for y in 0..height {
        let sy = map(y, height, src_height);
        out.extend(cols.iter().map(|&sx| src[sy * src_width + sx]));
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The resizes as first written (value by value, one thread): the parallel, row-wise
    /// ones must give the same bits.
    fn rgb_area_one_by_one(src: &Rgb, width: usize, height: usize) -> Vec<u8> {
        let (xs, ys) = (area_taps(src.width, width), area_taps(src.height, height));
        let mut tmp = vec![0f32; src.height * width * 3];
        for y in 0..src.height {
            let row = &src.data[y * src.width * 3..(y + 1) * src.width * 3];
            for (ox, taps) in xs.iter().enumerate() {
                for c in 0..3 {
                    let mut a = 0f32;
                    for &(ix, wgt) in taps {
                        a += wgt * f32::from(row[ix * 3 + c]);
                    }
                    tmp[(y * width + ox) * 3 + c] = a;
                }
            }
        }
        let mut out = vec![0u8; width * height * 3];
        for (oy, taps) in ys.iter().enumerate() {
            for i in 0..width * 3 {
                let v: f32 = taps
                    .iter()
                    .map(|&(iy, wgt)| wgt * tmp[iy * width * 3 + i])
                    .sum();
                out[oy * width * 3 + i] = v.round().clamp(0.0, 255.0) as u8;
            }
        }
        out
    }

    fn depth_area_one_by_one(src: &[f32], sw: usize, sh: usize, w: usize, h: usize) -> Vec<f32> {
        let (xs, ys) = (area_taps(sw, w), area_taps(sh, h));
        let (mut sum, mut wsum) = (vec![0f32; sh * w], vec![0f32; sh * w]);
        for y in 0..sh {
            for (ox, taps) in xs.iter().enumerate() {
                for &(ix, wgt) in taps {
                    let d = src[y * sw + ix];
                    if d > 0.0 && d.is_finite() {
                        sum[y * w + ox] += wgt * d;
                        wsum[y * w + ox] += wgt;
                    }
                }
            }
        }
        let mut out = vec![0f32; w * h];
        for (oy, taps) in ys.iter().enumerate() {
            for ox in 0..w {
                let (mut s, mut t) = (0f32, 0f32);
                for &(iy, wgt) in taps {
                    s += wgt * sum[iy * w + ox];
                    t += wgt * wsum[iy * w + ox];
                }
                if t > 1e-6 {
                    out[oy * w + ox] = s / t;
                }
            }
        }
        out
    }

    #[test]
    fn parallel_resizes_equal_the_value_by_value_ones() {
        let mut state = 0x9e37_79b9_7f4a_7c15u64;
        let mut next = move |n: u64| {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            state % n
        };
        for _ in 0..25 {
            let (sw, sh) = (1 + next(200) as usize, 1 + next(120) as usize);
            let (w, h) = (
                1 + next(sw as u64 + 40) as usize,
                1 + next(sh as u64 + 20) as usize,
            );
            let src = Rgb {
                width: sw,
                height: sh,
                data: (0..sw * sh * 3).map(|_| next(256) as u8).collect(),
            };
            assert_eq!(
                resize_rgb_area(&src, w, h).data,
                rgb_area_one_by_one(&src, w, h),
                "{sw}×{sh} → {w}×{h}"
            );
            let depth: Vec<f32> = (0..sw * sh)
                .map(|_| match next(10) {
                    0 => 0.0,
                    1 => f32::NAN,
                    _ => 0.5 + next(3000) as f32 / 1000.0,
                })
                .collect();
            let a = resize_depth_area(&depth, sw, sh, w, h);
            let b = depth_area_one_by_one(&depth, sw, sh, w, h);
            assert!(
                a.iter().zip(&b).all(|(x, y)| x.to_bits() == y.to_bits()),
                "depth {sw}×{sh} → {w}×{h}"
            );
        }
    }

    #[test]
    fn area_resize_of_a_constant_is_the_constant_and_integer_factor_averages() {
        let src = Rgb {
            width: 6,
            height: 3,
            data: (0..18).flat_map(|i| [i as u8 * 10, 7, 200]).collect(),
        };
        let out = resize_rgb_area(&src, 2, 1);
        // Left cell averages columns 0..3 of all 3 rows: values i = 0,1,2,6,7,8,12,13,14.
        assert_eq!(out.data[0], 70);
        assert_eq!(out.data[1], 7);
        assert_eq!(out.data[2], 200);
        assert_eq!(out.data[3], 100);
        let taps = area_taps(3, 2);
        let sums: Vec<f32> = taps.iter().map(|t| t.iter().map(|p| p.1).sum()).collect();
        assert!(sums.iter().all(|s| (s - 1.0).abs() < 1e-6), "{sums:?}");
    }

    #[test]
    fn depth_resize_averages_valid_readings_only() {
        // 4×2 → 2×1: left cell has readings 1, 2 and two holes; right cell is all holes.
        let src = [1.0, 0.0, 0.0, f32::NAN, 2.0, 0.0, 0.0, 0.0];
        assert_eq!(resize_depth_area(&src, 4, 2, 2, 1), vec![1.5, 0.0]);
        let flat = vec![0.8f32; 12];
        assert!(
            resize_depth_area(&flat, 4, 3, 3, 2)
                .iter()
                .all(|d| (d - 0.8).abs() < 1e-6)
        );
    }

    #[test]
    fn depth_png_decodes_big_endian_and_rejects_8_bit() {
        let mut bytes = Vec::new();
        {
            let mut enc = png::Encoder::new(&mut bytes, 2, 1);
            enc.set_color(png::ColorType::Grayscale);
            enc.set_depth(png::BitDepth::Sixteen);
            let mut w = enc.write_header().unwrap();
            w.write_image_data(&[0x03, 0xe8, 0x00, 0x00]).unwrap();
        }
        assert_eq!(decode_depth_png(&bytes).unwrap(), (2, 1, vec![1000, 0]));
        let labels = encode_labels_png(2, 1, &[1, 2]).unwrap();
        assert!(decode_depth_png(&labels).is_err());
        assert!(decode_depth_png(&bytes[..bytes.len() / 2]).is_err());
    }

    #[test]
    fn camera_json_gives_the_depth_scale_and_the_focal_lengths() {
        let dir = std::env::temp_dir().join(format!("evade-seg-camera-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let read = |text: &str| {
            std::fs::write(dir.join("camera.json"), text).unwrap();
            read_camera(&dir)
        };
        let c = read(r#"{"fx": 540.5, "fy": 541.0, "depth_scale": 0.0005}"#).unwrap();
        assert_eq!(c.depth_scale, 0.0005);
        assert_eq!(
            c.focal,
            Some(Focal {
                fx: 540.5,
                fy: 541.0
            })
        );
        let c = read("{}").unwrap();
        assert_eq!((c.depth_scale, c.focal), (0.001, None));
        for bad in [
            r#"{"fx": -1, "fy": 500}"#,
            r#"{"depth_scale": 0}"#,
            "not json",
        ] {
            assert!(read(bad).is_err(), "{bad}");
        }
        let e = read(r#"{"depth_sensor": {"width": 512}}"#).unwrap_err();
        assert!(e.to_string().contains("separate sensor"), "{e}");
        std::fs::remove_dir_all(&dir).ok();
    }

    #[test]
    fn nearest_labels_pick_the_centre_pixel() {
        let src: Vec<u8> = (0..9).collect();
        assert_eq!(resize_labels_nearest(&src, 3, 3, 1, 1), vec![4]);
        assert_eq!(resize_labels_nearest(&src, 3, 3, 3, 3), src);
    }

    #[test]
    fn labels_png_round_trips_and_garbage_is_an_error() {
        let labels: Vec<u8> = (0..35).map(|i| (i % 8) as u8).collect();
        let bytes = encode_labels_png(7, 5, &labels).unwrap();
        assert_eq!(decode_labels_png(&bytes).unwrap(), (7, 5, labels));
        assert!(decode_labels_png(&bytes[..bytes.len() / 2]).is_err());
        assert!(decode_rgb_png(&bytes).is_err(), "grey is not RGB");
        assert!(decode_rgb_png(b"not a png").is_err());
    }
}
