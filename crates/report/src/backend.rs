//! The charts' plotters [`DrawingBackend`]: the bitmap backend on a canvas [`SCALE`]× the
//! chart's size, with text laid out and rasterised here with `ab_glyph` and the embedded
//! DejaVu Sans. [`downsample`] then averages each `SCALE × SCALE` block into one pixel: that
//! anti-aliases lines and edges (plotters' bitmap backend draws thick lines without it, which
//! looks jagged at chart size), and areas of one colour keep their exact colour. The chart
//! code gives plotters every length already scaled (`chart::px`).
//!
//! Why not plotters' own `ab_glyph` feature: in plotters 0.3.7 it places each glyph at the pen
//! position without its left side bearing and puts the baseline at half the font size, so
//! words come out with uneven gaps ("tim e"). Here glyphs are positioned by `ab_glyph`
//! (advance, kerning, bearing, baseline at the ascent), anchored and rotated as plotters asks
//! (`HPos`/`VPos`, `FontTransform` for the vertical axis title), and blended by coverage.
//! Everything else is the bitmap backend's.

use ab_glyph::{Font, FontRef, PxScale, ScaleFont, point};
use plotters::prelude::BitMapBackend;
use plotters_backend::text_anchor::{HPos, VPos};
use plotters_backend::{
    BackendColor, BackendCoord, BackendStyle, BackendTextStyle, DrawingBackend, DrawingErrorKind,
};

use crate::ReportError;

/// DejaVu Sans (Bitstream Vera licence, `fonts/DejaVu-LICENSE`), compiled in, so charts look
/// the same on every machine and need no system font lookup.
const FONT_BYTES: &[u8] = include_bytes!("../fonts/DejaVuSans.ttf");

/// The embedded font, parsed.
pub(crate) fn font() -> Result<FontRef<'static>, ReportError> {
    FontRef::try_from_slice(FONT_BYTES).map_err(|e| {
        ReportError::InvalidChart(format!("the embedded DejaVu Sans does not parse: {e}"))
    })
}

/// Coverage of each pixel of `text` at `size` pixels, in a frame whose top-left is the top of
/// the line box (baseline at the ascent), and the box's width and height.
fn layout(font: &FontRef<'static>, size: f64, text: &str) -> (Vec<(i32, i32, f32)>, u32, u32) {
    let scaled = font.as_scaled(PxScale::from(size as f32));
    let ascent = scaled.ascent();
    let height = (scaled.ascent() - scaled.descent()).ceil().max(1.0) as u32;
    let mut pen = 0.0f32;
    let mut prev = None;
    let mut pixels = Vec::new();
    for c in text.chars() {
        let id = scaled.glyph_id(c);
        if let Some(p) = prev {
            pen += scaled.kern(p, id);
        }
        let glyph = id.with_scale_and_position(scaled.scale(), point(pen, ascent));
        if let Some(outline) = scaled.outline_glyph(glyph) {
            let b = outline.px_bounds();
            outline.draw(|x, y, c| {
                if c > 0.0 {
                    pixels.push((b.min.x as i32 + x as i32, b.min.y as i32 + y as i32, c));
                }
            });
        }
        pen += scaled.h_advance(id);
        prev = Some(id);
    }
    (pixels, pen.ceil().max(0.0) as u32, height)
}

/// Supersampling factor.
pub(crate) const SCALE: u32 = 2;

/// The bitmap backend with this module's text.
pub(crate) struct ChartBackend<'a> {
    inner: BitMapBackend<'a>,
    font: FontRef<'static>,
}

impl<'a> ChartBackend<'a> {
    /// A chart of `size` chart pixels drawing into `buffer`, RGB of `size × SCALE` (see
    /// [`downsample`]).
    pub(crate) fn new(buffer: &'a mut [u8], size: (u32, u32), font: FontRef<'static>) -> Self {
        ChartBackend {
            inner: BitMapBackend::with_buffer(buffer, (size.0 * SCALE, size.1 * SCALE)),
            font,
        }
    }
}

/// Averages each `SCALE × SCALE` block of `fine` (RGB, `width·SCALE × height·SCALE`) into one
/// pixel of a `width × height` RGB image.
pub(crate) fn downsample(fine: &[u8], width: usize, height: usize) -> Vec<u8> {
    let k = SCALE as usize;
    let fine_w = width * k;
    let mut out = vec![0u8; width * height * 3];
    for y in 0..height {
        for x in 0..width {
            for c in 0..3 {
                let mut sum = 0u32;
                for dy in 0..k {
                    for dx in 0..k {
                        sum += u32::from(fine[((y * k + dy) * fine_w + x * k + dx) * 3 + c]);
                    }
                }
                let n = (k * k) as u32;
                out[(y * width + x) * 3 + c] = ((sum + n / 2) / n) as u8;
            }
        }
    }
    out
}

type Error<'a> = DrawingErrorKind<<BitMapBackend<'a> as DrawingBackend>::ErrorType>;

impl<'a> DrawingBackend for ChartBackend<'a> {
    type ErrorType = <BitMapBackend<'a> as DrawingBackend>::ErrorType;

    fn get_size(&self) -> (u32, u32) {
        self.inner.get_size()
    }

    fn ensure_prepared(&mut self) -> Result<(), Error<'a>> {
        self.inner.ensure_prepared()
    }

    fn present(&mut self) -> Result<(), Error<'a>> {
        self.inner.present()
    }

    fn draw_pixel(&mut self, point: BackendCoord, color: BackendColor) -> Result<(), Error<'a>> {
        self.inner.draw_pixel(point, color)
    }

    fn draw_line<S: BackendStyle>(
        &mut self,
        from: BackendCoord,
        to: BackendCoord,
        style: &S,
    ) -> Result<(), Error<'a>> {
        self.inner.draw_line(from, to, style)
    }

    fn draw_rect<S: BackendStyle>(
        &mut self,
        upper_left: BackendCoord,
        bottom_right: BackendCoord,
        style: &S,
        fill: bool,
    ) -> Result<(), Error<'a>> {
        self.inner.draw_rect(upper_left, bottom_right, style, fill)
    }

    fn draw_path<S: BackendStyle, I: IntoIterator<Item = BackendCoord>>(
        &mut self,
        path: I,
        style: &S,
    ) -> Result<(), Error<'a>> {
        self.inner.draw_path(path, style)
    }

    fn draw_circle<S: BackendStyle>(
        &mut self,
        center: BackendCoord,
        radius: u32,
        style: &S,
        fill: bool,
    ) -> Result<(), Error<'a>> {
        self.inner.draw_circle(center, radius, style, fill)
    }

    fn fill_polygon<S: BackendStyle, I: IntoIterator<Item = BackendCoord>>(
        &mut self,
        vert: I,
        style: &S,
    ) -> Result<(), Error<'a>> {
        self.inner.fill_polygon(vert, style)
    }

    fn blit_bitmap(
        &mut self,
        pos: BackendCoord,
        (iw, ih): (u32, u32),
        src: &[u8],
    ) -> Result<(), Error<'a>> {
        self.inner.blit_bitmap(pos, (iw, ih), src)
    }

    fn estimate_text_size<T: BackendTextStyle>(
        &self,
        text: &str,
        style: &T,
    ) -> Result<(u32, u32), Error<'a>> {
        let (_, w, h) = layout(&self.font, style.size(), text);
        Ok((w, h))
    }

    fn draw_text<T: BackendTextStyle>(
        &mut self,
        text: &str,
        style: &T,
        pos: BackendCoord,
    ) -> Result<(), Error<'a>> {
        let color = style.color();
        if color.alpha == 0.0 {
            return Ok(());
        }
        let (pixels, w, h) = layout(&self.font, style.size(), text);
        let (w, h) = (w as i32, h as i32);
        let dx = match style.anchor().h_pos {
            HPos::Left => 0,
            HPos::Right => -w,
            HPos::Center => -w / 2,
        };
        let dy = match style.anchor().v_pos {
            VPos::Top => 0,
            VPos::Center => -h / 2,
            VPos::Bottom => -h,
        };
        let transform = style.transform();
        let (width, height) = self.get_size();
        for (x, y, coverage) in pixels {
            let (x, y) = transform.transform(x + dx, y + dy);
            let (x, y) = (pos.0 + x, pos.1 + y);
            if x >= 0 && y >= 0 && x < width as i32 && y < height as i32 {
                let alpha = if coverage >= 0.999 {
                    color.alpha
                } else {
                    color.alpha * f64::from(coverage)
                };
                self.inner.draw_pixel(
                    (x, y),
                    BackendColor {
                        alpha,
                        rgb: color.rgb,
                    },
                )?;
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn glyphs_advance_without_overlap_or_gaps() {
        let font = font().unwrap();
        // Advances differ per glyph; the line box is the size (ascent − descent).
        let (_, w_il, h) = layout(&font, 16.0, "il");
        let (_, w_mm, _) = layout(&font, 16.0, "mm");
        assert!(w_il < w_mm, "{w_il} vs {w_mm}");
        assert_eq!(h, 16);
        // The ink of "time" is one run of columns with no empty column between letters wider
        // than a normal letter gap (the plotters 0.3.7 layout leaves a gap after "m").
        let (pixels, w, _) = layout(&font, 16.0, "time");
        let mut inked = vec![false; w as usize + 2];
        for (x, _, c) in &pixels {
            if *c > 0.3 && *x >= 0 && (*x as usize) < inked.len() {
                inked[*x as usize] = true;
            }
        }
        let first = inked.iter().position(|i| *i).unwrap();
        let last = inked.iter().rposition(|i| *i).unwrap();
        let longest_gap = inked[first..=last]
            .split(|i| *i)
            .map(<[bool]>::len)
            .max()
            .unwrap_or(0);
        assert!(longest_gap <= 2, "gap of {longest_gap} px inside `time`");
    }
}
