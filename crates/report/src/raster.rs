//! RGB image buffers: the plain-data currency of the crate (camera frames, overlays, renders,
//! charts), with the per-pixel operations the ghosted path pictures need (alpha blending,
//! cropping), PNG encoding and atomic file writes. Drawing (lines, text, axes) is plotters'
//! job, in [`crate::chart`].

use std::io::Write;
use std::path::Path;

use crate::ReportError;

/// An 8-bit sRGB colour.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct Rgb(pub [u8; 3]);

impl Rgb {
    /// Black.
    pub const BLACK: Rgb = Rgb([0, 0, 0]);
    /// White.
    pub const WHITE: Rgb = Rgb([255, 255, 255]);

    /// `self` blended towards `other` by `amount` in 0..=1 (0 = self, 1 = other).
    pub fn mix(self, other: Rgb, amount: f32) -> Rgb {
        let a = amount.clamp(0.0, 1.0);
        let mut out = [0u8; 3];
        for (o, (s, t)) in out.iter_mut().zip(self.0.iter().zip(other.0.iter())) {
            *o = (f32::from(*s) * (1.0 - a) + f32::from(*t) * a).round() as u8;
        }
        Rgb(out)
    }
}

/// An 8-bit RGB image, rows top to bottom, 3 bytes per pixel — the plain-data currency of this
/// crate (camera frames, overlays and renders come in as `(width, height, Vec<u8>)`).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct RgbImage {
    width: usize,
    height: usize,
    data: Vec<u8>,
}

impl RgbImage {
    /// Wraps an RGB buffer of `width × height × 3` bytes.
    ///
    /// # Errors
    /// [`ReportError::InvalidImage`] when a dimension is zero or the buffer length is wrong.
    pub fn from_rgb(width: usize, height: usize, data: Vec<u8>) -> Result<Self, ReportError> {
        if width == 0 || height == 0 {
            return Err(ReportError::InvalidImage(format!(
                "image is {width}×{height}: both dimensions must be positive"
            )));
        }
        let expected = width
            .checked_mul(height)
            .and_then(|n| n.checked_mul(3))
            .ok_or_else(|| {
                ReportError::InvalidImage(format!("image {width}×{height} too large"))
            })?;
        if data.len() != expected {
            return Err(ReportError::InvalidImage(format!(
                "image buffer has {} bytes, expected {expected} for {width}×{height} RGB",
                data.len()
            )));
        }
        Ok(Self {
            width,
            height,
            data,
        })
    }

    /// An image filled with one colour. Zero dimensions are raised to 1.
    pub fn filled(width: usize, height: usize, color: Rgb) -> Self {
        let (width, height) = (width.max(1), height.max(1));
        let data = color.0.repeat(width * height);
        Self {
            width,
            height,
            data,
        }
    }

    /// Width in pixels.
    pub fn width(&self) -> usize {
        self.width
    }

    /// Height in pixels.
    pub fn height(&self) -> usize {
        self.height
    }

    /// The RGB bytes, row-major.
    pub fn data(&self) -> &[u8] {
        &self.data
    }

    /// Consumes the image, returning `(width, height, bytes)`.
    pub fn into_parts(self) -> (usize, usize, Vec<u8>) {
        (self.width, self.height, self.data)
    }

    /// The colour at (`x`, `y`), or `None` outside the image.
    pub fn pixel(&self, x: usize, y: usize) -> Option<Rgb> {
        if x >= self.width || y >= self.height {
            return None;
        }
        let i = (y * self.width + x) * 3;
        Some(Rgb([self.data[i], self.data[i + 1], self.data[i + 2]]))
    }

    /// The `w × h` part of the image whose top-left corner is (`x`, `y`).
    ///
    /// # Errors
    /// [`ReportError::InvalidImage`] if the rectangle is empty or leaves the image.
    pub fn crop(&self, x: usize, y: usize, w: usize, h: usize) -> Result<RgbImage, ReportError> {
        if w == 0 || h == 0 || x + w > self.width || y + h > self.height {
            return Err(ReportError::InvalidImage(format!(
                "crop {w}×{h} at ({x}, {y}) does not fit in a {}×{} image",
                self.width, self.height
            )));
        }
        let mut data = Vec::with_capacity(w * h * 3);
        for row in y..y + h {
            let start = (row * self.width + x) * 3;
            data.extend_from_slice(&self.data[start..start + w * 3]);
        }
        RgbImage::from_rgb(w, h, data)
    }

    /// Sets (`x`, `y`) to `color`; ignored outside the image.
    pub fn set_pixel(&mut self, x: i64, y: i64, color: Rgb) {
        self.blend_pixel(x, y, color, 1.0);
    }

    /// Blends `color` over (`x`, `y`) with opacity `alpha` in 0..=1; ignored outside the image.
    pub fn blend_pixel(&mut self, x: i64, y: i64, color: Rgb, alpha: f32) {
        if x < 0 || y < 0 || x as usize >= self.width || y as usize >= self.height {
            return;
        }
        let i = (y as usize * self.width + x as usize) * 3;
        let old = Rgb([self.data[i], self.data[i + 1], self.data[i + 2]]);
        let new = if alpha >= 1.0 {
            color
        } else {
            old.mix(color, alpha)
        };
        self.data[i..i + 3].copy_from_slice(&new.0);
    }

    /// Encodes the image as an 8-bit RGB PNG.
    ///
    /// # Errors
    /// [`ReportError::Png`] if the encoder fails.
    pub fn to_png(&self) -> Result<Vec<u8>, ReportError> {
        let mut bytes = Vec::new();
        {
            let mut encoder = png::Encoder::new(&mut bytes, self.width as u32, self.height as u32);
            encoder.set_color(png::ColorType::Rgb);
            encoder.set_depth(png::BitDepth::Eight);
            let mut writer = encoder
                .write_header()
                .map_err(|e| ReportError::Png(e.to_string()))?;
            writer
                .write_image_data(&self.data)
                .map_err(|e| ReportError::Png(e.to_string()))?;
            writer
                .finish()
                .map_err(|e| ReportError::Png(e.to_string()))?;
        }
        Ok(bytes)
    }

    /// Writes the image as a PNG file atomically (temporary file in the same directory, then
    /// rename).
    ///
    /// # Errors
    /// [`ReportError::Png`] or [`ReportError::Io`] naming the path.
    pub fn write_png(&self, path: &Path) -> Result<(), ReportError> {
        write_atomic(path, &self.to_png()?)
    }
}

/// Writes `bytes` to `path` atomically: a temporary sibling file, flushed, then renamed over
/// `path`, so a reader never sees a half-written file.
///
/// # Errors
/// [`ReportError::Io`] naming the path.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), ReportError> {
    let io_error = |source| ReportError::Io {
        path: path.to_path_buf(),
        source,
    };
    let file_name = path.file_name().ok_or_else(|| ReportError::Io {
        path: path.to_path_buf(),
        source: std::io::Error::new(std::io::ErrorKind::InvalidInput, "path has no file name"),
    })?;
    let mut temp_name = std::ffi::OsString::from(".");
    temp_name.push(file_name);
    temp_name.push(format!(".{}.tmp", std::process::id()));
    let temp = path.with_file_name(temp_name);
    let result = (|| {
        let mut file = std::fs::File::create(&temp)?;
        file.write_all(bytes)?;
        file.sync_all()?;
        std::fs::rename(&temp, path)
    })();
    if result.is_err() {
        // Best effort: do not leave the temporary file behind.
        let _ = std::fs::remove_file(&temp);
    }
    result.map_err(io_error)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn from_rgb_validates_the_buffer() {
        assert!(RgbImage::from_rgb(2, 2, vec![0; 12]).is_ok());
        let err = RgbImage::from_rgb(2, 2, vec![0; 11]).unwrap_err();
        assert!(err.to_string().contains("11 bytes"), "{err}");
        assert!(RgbImage::from_rgb(0, 2, vec![]).is_err());
        assert!(RgbImage::from_rgb(usize::MAX, 3, vec![]).is_err());
    }

    #[test]
    fn crop_takes_the_rectangle() {
        let mut image = RgbImage::filled(5, 4, Rgb::WHITE);
        image.set_pixel(2, 1, Rgb::BLACK);
        let part = image.crop(2, 1, 3, 2).unwrap();
        assert_eq!((part.width(), part.height()), (3, 2));
        assert_eq!(part.pixel(0, 0), Some(Rgb::BLACK));
        assert_eq!(part.pixel(1, 0), Some(Rgb::WHITE));
        assert!(image.crop(3, 0, 3, 1).is_err());
        assert!(image.crop(0, 0, 0, 1).is_err());
    }

    #[test]
    fn png_round_trips() {
        let mut image = RgbImage::filled(7, 5, Rgb([10, 20, 30]));
        image.set_pixel(3, 2, Rgb([200, 100, 50]));
        let bytes = image.to_png().unwrap();
        let decoder = png::Decoder::new(std::io::Cursor::new(bytes));
        let mut reader = decoder.read_info().unwrap();
        let mut buf = vec![0; reader.output_buffer_size()];
        let info = reader.next_frame(&mut buf).unwrap();
        assert_eq!((info.width, info.height), (7, 5));
        assert_eq!(info.color_type, png::ColorType::Rgb);
        assert_eq!(&buf[..info.buffer_size()], image.data());
    }

    #[test]
    fn atomic_write_replaces_the_file_and_leaves_no_temporary() {
        let dir = std::env::temp_dir().join(format!("evade-report-raster-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("x.txt");
        write_atomic(&path, b"one").unwrap();
        write_atomic(&path, b"two").unwrap();
        assert_eq!(std::fs::read(&path).unwrap(), b"two");
        assert_eq!(std::fs::read_dir(&dir).unwrap().count(), 1);
        std::fs::remove_dir_all(&dir).unwrap();
        let err = write_atomic(&dir.join("missing/x.txt"), b"x").unwrap_err();
        assert!(err.to_string().contains("missing"), "{err}");
    }
}
