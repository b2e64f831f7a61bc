//! The report's charts, drawn with `plotters` (bitmap backend; text through
//! [`crate::backend::ChartBackend`], supersampled, the embedded DejaVu Sans): line charts (axes with "nice" ticks, grid, a legend beside the plot,
//! dashed reference lines labelled in place, a footnote) and horizontal bar charts (linear or
//! logarithmic), plus the three charts the report shows — joint angles, joint speeds with
//! their limits, and stage timings.

use plotters::coord::Shift;
use plotters::coord::ranged1d::{SegmentedCoord, ValueFormatter};
use plotters::coord::types::RangedCoordusize;
use plotters::prelude::*;

use crate::ReportError;
use crate::backend::{ChartBackend, SCALE, downsample};
use crate::raster::{Rgb, RgbImage};

/// The family name the charts ask for; [`ChartBackend`] draws every text in the embedded DejaVu
/// Sans whatever the name.
const FONT: &str = "sans-serif";

/// Stroke pattern of a line.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Stroke {
    /// A continuous line.
    Solid,
    /// Dashes of `on` pixels separated by gaps of `off` pixels.
    Dashed {
        /// Dash length in pixels.
        on: f64,
        /// Gap length in pixels.
        off: f64,
    },
}

/// Default chart size: readable when shown at its natural size in the report.
pub const DEFAULT_SIZE: (usize, usize) = (900, 500);

/// Colours of joints 1..6 (Tableau 10, distinguishable and print-safe).
pub const JOINT_COLORS: [Rgb; 6] = [
    Rgb([31, 119, 180]),
    Rgb([255, 127, 14]),
    Rgb([44, 160, 44]),
    Rgb([214, 39, 40]),
    Rgb([148, 103, 189]),
    Rgb([140, 86, 75]),
];

const BACKGROUND: Rgb = Rgb([255, 255, 255]);
const INK: Rgb = Rgb([34, 34, 34]);
const MUTED: Rgb = Rgb([100, 100, 100]);
const GRID: Rgb = Rgb([228, 228, 228]);
const ZERO_LINE: Rgb = Rgb([170, 170, 170]);
const LIMIT: Rgb = Rgb([200, 30, 30]);

/// Font size (pixels) of tick labels, legend entries, notes.
const TEXT: f64 = 16.0;
/// Font size of axis titles.
const AXIS: f64 = 17.0;
/// Font size of chart titles.
const TITLE: f64 = 24.0;

fn color(c: Rgb) -> RGBColor {
    RGBColor(c.0[0], c.0[1], c.0[2])
}

/// Plotters draws on the [`SCALE`]× finer canvas; every length in chart pixels goes through
/// `px`.
const fn px(v: i32) -> i32 {
    v * SCALE as i32
}

/// `px` for sizes.
const fn pxu(v: u32) -> u32 {
    v * SCALE
}

/// A text style of `size` chart pixels.
fn font(size: f64, c: Rgb) -> TextStyle<'static> {
    (FONT, size * f64::from(SCALE)).into_font().color(&color(c))
}

/// A line style `width` chart pixels wide.
fn line(c: Rgb, width: u32) -> ShapeStyle {
    color(c).stroke_width(pxu(width.max(1)))
}

fn draw_error<E: std::error::Error + Send + Sync>(
    what: &str,
) -> impl Fn(DrawingAreaErrorKind<E>) -> ReportError + '_ {
    move |e| ReportError::InvalidChart(format!("{what}: drawing failed: {e}"))
}

/// Renders `draw` into a fresh white `size` image.
fn render_with(
    title: &str,
    size: (usize, usize),
    draw: impl FnOnce(&DrawingArea<ChartBackend<'_>, Shift>) -> Result<(), ReportError>,
) -> Result<RgbImage, ReportError> {
    let font = crate::backend::font()?;
    let (w, h) = size;
    let k = SCALE as usize;
    let mut fine = vec![255u8; w * k * h * k * 3];
    {
        let root = ChartBackend::new(&mut fine, (w as u32, h as u32), font).into_drawing_area();
        draw(&root)?;
        root.present().map_err(draw_error(title))?;
    }
    RgbImage::from_rgb(w, h, downsample(&fine, w, h))
}

/// Width in pixels of `text` at font size `size` (an estimate when the font is unavailable).
fn text_px<DB: DrawingBackend>(area: &DrawingArea<DB, Shift>, text: &str, size: f64) -> u32 {
    area.estimate_text_size(text, &font(size, INK))
        .map(|(w, _)| w)
        .unwrap_or((text.chars().count() as f64 * size * 0.6) as u32)
}

/// `points` split into runs of finite points (a non-finite point breaks the line).
fn finite_runs(points: &[(f64, f64)]) -> Vec<Vec<(f64, f64)>> {
    let mut runs = vec![Vec::new()];
    for p in points {
        if p.0.is_finite() && p.1.is_finite() {
            if let Some(run) = runs.last_mut() {
                run.push(*p);
            }
        } else if runs.last().is_some_and(|r| !r.is_empty()) {
            runs.push(Vec::new());
        }
    }
    runs.retain(|r| !r.is_empty());
    runs
}

/// One polyline of a line chart.
#[derive(Clone, Debug, PartialEq)]
pub struct Series {
    /// Legend entry.
    pub name: String,
    /// Line colour.
    pub color: Rgb,
    /// Data points `(x, y)` in data units; non-finite points break the line.
    pub points: Vec<(f64, f64)>,
    /// Solid or dashed.
    pub stroke: Stroke,
    /// Line width in pixels.
    pub width: f64,
}

/// A horizontal line across the plot at `y` (e.g. a joint limit), labelled in place.
#[derive(Clone, Debug, PartialEq)]
pub struct ReferenceLine {
    /// Height in data units.
    pub y: f64,
    /// Label drawn just above the line at its right end (may be empty).
    pub label: String,
    /// Line and label colour.
    pub color: Rgb,
    /// Solid or dashed.
    pub stroke: Stroke,
}

/// A line chart, rendered by [`LineChart::render`].
#[derive(Clone, Debug, PartialEq)]
pub struct LineChart {
    /// Title at the top.
    pub title: String,
    /// Horizontal axis title (with unit).
    pub x_label: String,
    /// Vertical axis title (with unit).
    pub y_label: String,
    /// Image size in pixels.
    pub size: (usize, usize),
    /// The data.
    pub series: Vec<Series>,
    /// Horizontal reference lines; each is included in the vertical range.
    pub reference_lines: Vec<ReferenceLine>,
    /// A note under the horizontal axis (e.g. limits that are off scale).
    pub footnote: Option<String>,
}

/// Evenly spaced "nice" tick values (steps of 1, 2 or 5 × 10ⁿ) covering `lo..=hi` with about
/// `target` intervals; returns the step and the ticks inside the range.
pub fn nice_ticks(lo: f64, hi: f64, target: usize) -> (f64, Vec<f64>) {
    let span = (hi - lo).abs();
    if !span.is_finite() || span == 0.0 {
        return (1.0, vec![lo]);
    }
    let raw = span / target.max(1) as f64;
    let magnitude = 10f64.powf(raw.log10().floor());
    let step = [1.0, 2.0, 5.0, 10.0]
        .iter()
        .map(|m| m * magnitude)
        .find(|s| *s >= raw * 0.999)
        .unwrap_or(10.0 * magnitude);
    let first = (lo / step - 1e-9).ceil() as i64;
    let last = (hi / step + 1e-9).floor() as i64;
    let ticks = (first..=last).map(|k| k as f64 * step).collect();
    (step, ticks)
}

/// `lo..hi` widened to whole "nice" steps, with the step: of the steps [`nice_ticks`] picks
/// for 5 to 8 intervals, the one whose widened range is the tightest (the fewest intervals on a
/// tie), so a range just over a round number (±6.8 rad) becomes −8..8 in steps of 2 rather
/// than −10..10 in steps of 5, which would leave a third of the plot empty.
pub(crate) fn nice_range(lo: f64, hi: f64) -> (f64, f64, f64) {
    let mut best: Option<(f64, f64, f64)> = None;
    for target in 5..=8 {
        let (step, _) = nice_ticks(lo, hi, target);
        let (l, h) = ((lo / step).floor() * step, (hi / step).ceil() * step);
        if best.is_none_or(|(bl, bh, _)| h - l < (bh - bl) * (1.0 - 1e-9)) {
            best = Some((l, h, step));
        }
    }
    best.unwrap_or((lo, hi, 1.0))
}

/// The logarithmic duration axis (milliseconds) from the decade at or below `min_positive` to
/// the decade at or above `max`. The lower end sits a hair below its decade: plotters places
/// the first tick at `10^ceil(log10(start))`, and `log10(1e-4)` rounds to −3.999…, which
/// would drop the axis' first label.
pub(crate) fn log_axis_range(min_positive: f64, max: f64) -> (f64, f64) {
    let lo = 10f64.powf(min_positive.log10().floor()) * (1.0 - 1e-9);
    let hi = 10f64.powf(max.log10().ceil());
    (lo, hi.max(lo * 10.0))
}

/// Formats a tick value with as many decimals as the step needs; never prints `-0`.
pub fn format_tick(value: f64, step: f64) -> String {
    let decimals = if step >= 1.0 || step <= 0.0 || !step.is_finite() {
        0
    } else {
        (-step.log10().floor()) as usize
    };
    let text = format!("{value:.decimals$}");
    if text
        .trim_start_matches('-')
        .chars()
        .all(|c| c == '0' || c == '.')
    {
        text.trim_start_matches('-').to_string()
    } else {
        text
    }
}

/// Formats a duration in seconds with a fitting unit (`µs`, `ms`, `s`) and 3 significant
/// digits.
pub fn format_duration(seconds: f64) -> String {
    let (value, unit) = if seconds.abs() < 1e-3 {
        (seconds * 1e6, "µs")
    } else if seconds.abs() < 1.0 {
        (seconds * 1e3, "ms")
    } else {
        (seconds, "s")
    };
    let decimals = if value.abs() >= 100.0 {
        0
    } else if value.abs() >= 10.0 {
        1
    } else {
        2
    };
    format!("{value:.decimals$} {unit}")
}

fn finite_range(values: impl Iterator<Item = f64>) -> Option<(f64, f64)> {
    values
        .filter(|v| v.is_finite())
        .fold(None, |acc, v| match acc {
            None => Some((v, v)),
            Some((lo, hi)) => Some((lo.min(v), hi.max(v))),
        })
}

fn check_size(size: (usize, usize), what: &str) -> Result<(), ReportError> {
    if size.0 < 200 || size.1 < 150 || size.0 > 8000 || size.1 > 8000 {
        return Err(ReportError::InvalidChart(format!(
            "{what}: size {}×{} is outside 200×150 ..= 8000×8000",
            size.0, size.1
        )));
    }
    Ok(())
}

impl LineChart {
    /// Draws the chart.
    ///
    /// # Errors
    /// [`ReportError::InvalidChart`] when the size is unreasonable or no series has a finite
    /// point.
    pub fn render(&self) -> Result<RgbImage, ReportError> {
        check_size(self.size, &self.title)?;
        let Some((x_lo, x_hi)) = finite_range(
            self.series
                .iter()
                .flat_map(|s| s.points.iter().filter(|p| p.1.is_finite()).map(|p| p.0)),
        ) else {
            return Err(ReportError::InvalidChart(format!(
                "{}: no finite data points",
                self.title
            )));
        };
        let (y_data_lo, y_data_hi) = finite_range(
            self.series
                .iter()
                .flat_map(|s| s.points.iter().filter(|p| p.0.is_finite()).map(|p| p.1))
                .chain(self.reference_lines.iter().map(|r| r.y)),
        )
        .unwrap_or((0.0, 1.0));
        let (x_lo, x_hi) = if x_hi > x_lo {
            (x_lo, x_hi)
        } else {
            (x_lo - 0.5, x_hi + 0.5)
        };
        let (y_lo, y_hi) = if y_data_hi > y_data_lo {
            let pad = 0.04 * (y_data_hi - y_data_lo);
            (y_data_lo - pad, y_data_hi + pad)
        } else {
            let pad = (y_data_lo.abs() * 0.1).max(0.5);
            (y_data_lo - pad, y_data_hi + pad)
        };
        let (y_lo, y_hi, y_step) = nice_range(y_lo, y_hi);
        let (_, y_ticks) = nice_ticks(y_lo, y_hi, ((y_hi - y_lo) / y_step).round() as usize);
        let (x_step, x_ticks) = nice_ticks(x_lo, x_hi, 8);
        let title = self.title.as_str();
        render_with(title, self.size, |root| {
            let err = draw_error(title);
            root.fill(&color(BACKGROUND)).map_err(&err)?;
            let root = root.titled(title, font(TITLE, INK)).map_err(&err)?;
            let root = match &self.footnote {
                Some(note) => {
                    let h = root.dim_in_pixel().1;
                    let (main, foot) = root.split_vertically(h.saturating_sub(pxu(28)));
                    foot.draw(&Text::new(note.clone(), (px(12), px(4)), font(TEXT, MUTED)))
                        .map_err(&err)?;
                    main
                }
                None => root,
            };
            // The legend goes in a column right of the plot, never over the data.
            let legend_w = self
                .series
                .iter()
                .map(|s| text_px(&root, &s.name, TEXT))
                .max()
                .map_or(0, |w| w + pxu(52));
            let (plot_area, legend) =
                root.split_horizontally(root.dim_in_pixel().0.saturating_sub(legend_w));
            let y_label_w = y_ticks
                .iter()
                .map(|v| text_px(&root, &format_tick(*v, y_step), TEXT))
                .max()
                .unwrap_or(0)
                + pxu(14);
            let mut chart = ChartBuilder::on(&plot_area)
                .margin_left(pxu(10))
                .margin_right(pxu(14))
                .margin_top(pxu(8))
                .x_label_area_size(pxu(52))
                .y_label_area_size(y_label_w + pxu(30))
                .build_cartesian_2d(x_lo..x_hi, y_lo..y_hi)
                .map_err(&err)?;
            let x_fmt = |v: &f64| format_tick(*v, x_step);
            let y_fmt = |v: &f64| format_tick(*v, y_step);
            chart
                .configure_mesh()
                .bold_line_style(line(GRID, 1))
                .light_line_style(TRANSPARENT)
                .axis_style(line(INK, 1))
                .set_all_tick_mark_size(px(5))
                .x_labels(x_ticks.len().max(2))
                .y_labels(y_ticks.len().max(2))
                .x_desc(self.x_label.as_str())
                .y_desc(self.y_label.as_str())
                .x_label_formatter(&x_fmt)
                .y_label_formatter(&y_fmt)
                .label_style(font(TEXT, INK))
                .axis_desc_style(font(AXIS, INK))
                .draw()
                .map_err(&err)?;
            if y_lo < 0.0 && y_hi > 0.0 {
                chart
                    .draw_series(LineSeries::new(
                        [(x_lo, 0.0), (x_hi, 0.0)],
                        line(ZERO_LINE, 1),
                    ))
                    .map_err(&err)?;
            }
            for series in &self.series {
                let style = line(series.color, series.width.round().max(1.0) as u32);
                for run in finite_runs(&series.points) {
                    draw_line(&mut chart, run, style, series.stroke).map_err(&err)?;
                }
            }
            for r in &self.reference_lines {
                let style = line(r.color, 2);
                draw_line(&mut chart, vec![(x_lo, r.y), (x_hi, r.y)], style, r.stroke)
                    .map_err(&err)?;
            }
            // Reference labels at the right end, just above their line, each on a white box,
            // shifted left past any label already placed that it would overlap.
            let mut placed: Vec<(i32, i32, i32)> = Vec::new();
            for line in self.reference_lines.iter().filter(|l| !l.label.is_empty()) {
                let (px_right, py) = chart.backend_coord(&(x_hi, line.y));
                let w = text_px(&root, &line.label, TEXT) as i32 + px(6);
                let top = py - px(20);
                let mut right = px_right - px(4);
                while let Some(&(x0, _, _)) = placed
                    .iter()
                    .find(|(x0, x1, y)| (y - top).abs() < px(20) && right > *x0 && right - w < *x1)
                {
                    right = x0 - px(8);
                }
                placed.push((right - w, right, top));
                let area = chart.plotting_area().strip_coord_spec();
                let (ox, oy) = area.get_base_pixel();
                let (bx, by) = (right - w - ox, top - oy);
                area.draw(&Rectangle::new(
                    [(bx, by), (bx + w, by + px(18))],
                    color(BACKGROUND).mix(0.85).filled(),
                ))
                .map_err(&err)?;
                area.draw(&Text::new(
                    line.label.clone(),
                    (bx + px(3), by + px(1)),
                    font(TEXT, line.color),
                ))
                .map_err(&err)?;
            }
            // Legend: a short line sample and the name per series.
            for (i, series) in self.series.iter().enumerate() {
                let y = px(40 + 26 * i as i32);
                let style = line(series.color, 3);
                legend
                    .draw(&PathElement::new(
                        vec![(px(6), y + px(9)), (px(34), y + px(9))],
                        style,
                    ))
                    .map_err(&err)?;
                legend
                    .draw(&Text::new(
                        series.name.clone(),
                        (px(42), y),
                        font(TEXT, INK),
                    ))
                    .map_err(&err)?;
            }
            Ok(())
        })
    }
}

/// Draws one polyline in data coordinates, solid or dashed.
fn draw_line<'a, DB: DrawingBackend + 'a, X, Y>(
    chart: &mut ChartContext<'a, DB, Cartesian2d<X, Y>>,
    points: Vec<(f64, f64)>,
    style: ShapeStyle,
    stroke: Stroke,
) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>>
where
    X: Ranged<ValueType = f64>,
    Y: Ranged<ValueType = f64>,
{
    match stroke {
        Stroke::Solid => chart
            .draw_series(LineSeries::new(points, style))
            .map(|_| ()),
        Stroke::Dashed { on, off } => chart
            .draw_series(DashedLineSeries::new(
                points,
                pxu(on.max(1.0).round() as u32),
                pxu(off.max(1.0).round() as u32),
                style,
            ))
            .map(|_| ()),
    }
}

fn check_trajectory(t: &[f64], values: &[[f64; 6]], what: &str) -> Result<(), ReportError> {
    if t.is_empty() {
        return Err(ReportError::InvalidChart(format!(
            "{what}: the trajectory has no samples"
        )));
    }
    if t.len() != values.len() {
        return Err(ReportError::InvalidChart(format!(
            "{what}: {} times but {} samples",
            t.len(),
            values.len()
        )));
    }
    if let Some(i) = t.iter().position(|v| !v.is_finite()) {
        return Err(ReportError::InvalidChart(format!(
            "{what}: time {i} is not finite"
        )));
    }
    if let Some(i) = t.windows(2).position(|w| w[1] < w[0]) {
        return Err(ReportError::InvalidChart(format!(
            "{what}: times decrease at sample {}",
            i + 1
        )));
    }
    Ok(())
}

fn joint_series(t: &[f64], values: &[[f64; 6]]) -> Vec<Series> {
    (0..6)
        .map(|j| Series {
            name: format!("J{}", j + 1),
            color: JOINT_COLORS[j],
            points: t.iter().zip(values).map(|(t, v)| (*t, v[j])).collect(),
            stroke: Stroke::Solid,
            width: 2.0,
        })
        .collect()
}

/// Groups joints that share a value ("J1-3" for consecutive runs, "J1,J4" otherwise).
fn joint_group_label(joints: &[usize]) -> String {
    let consecutive = joints.windows(2).all(|w| w[1] == w[0] + 1);
    match joints {
        [one] => format!("J{}", one + 1),
        [first, .., last] if consecutive => format!("J{}-{}", first + 1, last + 1),
        _ => joints
            .iter()
            .map(|j| format!("J{}", j + 1))
            .collect::<Vec<_>>()
            .join(","),
    }
}

/// Distinct values among `values` with the joints having each, in first-seen order.
fn group_by_value(values: impl Iterator<Item = f64>) -> Vec<(f64, Vec<usize>)> {
    let mut groups: Vec<(f64, Vec<usize>)> = Vec::new();
    for (j, v) in values.enumerate() {
        match groups
            .iter_mut()
            .find(|(g, _)| (g - v).abs() <= 1e-9 * v.abs().max(1.0))
        {
            Some((_, joints)) => joints.push(j),
            None => groups.push((v, vec![j])),
        }
    }
    groups
}

/// Adds dashed lines for the position-limit groups (joints sharing `[min, max]`) that lie
/// near the data, and returns the text describing the ones left off scale.
fn position_limit_lines(
    limits: &[[f64; 2]; 6],
    data_range: (f64, f64),
    lines: &mut Vec<ReferenceLine>,
) -> Vec<String> {
    let (lo, hi) = data_range;
    let span = (hi - lo).max(1e-9);
    let mut groups: Vec<([f64; 2], Vec<usize>)> = Vec::new();
    for (j, l) in limits.iter().enumerate() {
        match groups.iter_mut().find(|(g, _)| g == l) {
            Some((_, joints)) => joints.push(j),
            None => groups.push((*l, vec![j])),
        }
    }
    let mut off_scale = Vec::new();
    for (limit, joints) in &groups {
        let name = joint_group_label(joints);
        let mut far = Vec::new();
        for (value, which) in [(limit[0], "min"), (limit[1], "max")] {
            // Draw a limit only if it does not squash the data to under a third of the plot.
            if (hi.max(value) - lo.min(value)) / span <= 3.0 {
                lines.push(ReferenceLine {
                    y: value,
                    label: format!("{name} {which} {}", format_limit(value)),
                    color: LIMIT,
                    stroke: Stroke::Dashed { on: 8.0, off: 6.0 },
                });
            } else {
                far.push(format!("{which} {}", format_limit(value)));
            }
        }
        if !far.is_empty() {
            off_scale.push(format!("{name} limits {} rad", far.join(", ")));
        }
    }
    off_scale
}

fn format_limit(v: f64) -> String {
    format!("{v:.2}")
}

/// Joint angles over time, one line per joint; the position limits (`[min, max]` per joint,
/// e.g. `RobotModel::position_limits`) are drawn as dashed lines when they are near the data
/// and listed as "off scale" under the axis otherwise.
///
/// # Errors
/// [`ReportError::InvalidChart`] for an empty trajectory, mismatched lengths or decreasing
/// times.
pub fn joint_angle_chart(
    title: &str,
    t: &[f64],
    q: &[[f64; 6]],
    position_limits: Option<&[[f64; 2]; 6]>,
) -> Result<RgbImage, ReportError> {
    check_trajectory(t, q, title)?;
    let data = finite_range(q.iter().flatten().copied()).unwrap_or((0.0, 0.0));
    let mut reference_lines = Vec::new();
    let off_scale = match position_limits {
        Some(limits) => position_limit_lines(limits, data, &mut reference_lines),
        None => Vec::new(),
    };
    LineChart {
        title: title.to_string(),
        x_label: "time (s)".into(),
        y_label: "joint angle (rad)".into(),
        size: DEFAULT_SIZE,
        series: joint_series(t, q),
        reference_lines,
        footnote: footnote(&off_scale),
    }
    .render()
}

/// Joint speeds over time, one line per joint, with ± the speed limits (e.g.
/// `RobotModel::max_speed`, rad/s) as dashed lines; limits far above the data (which would
/// flatten it) are listed under the axis instead of drawn. Without limits, the footnote says
/// they are unknown.
///
/// # Errors
/// [`ReportError::InvalidChart`] for an empty trajectory, mismatched lengths, decreasing times
/// or a non-positive limit.
pub fn joint_speed_chart(
    title: &str,
    t: &[f64],
    qd: &[[f64; 6]],
    speed_limits: Option<&[f64; 6]>,
) -> Result<RgbImage, ReportError> {
    check_trajectory(t, qd, title)?;
    let Some(speed_limits) = speed_limits else {
        return LineChart {
            title: title.to_string(),
            x_label: "time (s)".into(),
            y_label: "joint speed (rad/s)".into(),
            size: DEFAULT_SIZE,
            series: joint_series(t, qd),
            reference_lines: Vec::new(),
            footnote: Some("speed limits unknown".into()),
        }
        .render();
    };
    if let Some(j) = speed_limits
        .iter()
        .position(|v| !(v.is_finite() && *v > 0.0))
    {
        return Err(ReportError::InvalidChart(format!(
            "{title}: speed limit of joint {} is {}, expected a positive number",
            j + 1,
            speed_limits[j]
        )));
    }
    let peak = qd
        .iter()
        .flatten()
        .filter(|v| v.is_finite())
        .fold(0.0f64, |m, v| m.max(v.abs()));
    let groups = group_by_value(speed_limits.iter().copied());
    let mut reference_lines = Vec::new();
    let mut off_scale = Vec::new();
    for (value, joints) in &groups {
        // Symmetric: compare with the peak speed in both directions.
        let label = format!(
            "{} limit ±{}",
            joint_group_label(joints),
            format_limit(*value)
        );
        if *value <= 3.0 * peak.max(1e-9) {
            for sign in [1.0, -1.0] {
                reference_lines.push(ReferenceLine {
                    y: sign * value,
                    label: if sign > 0.0 {
                        label.clone()
                    } else {
                        String::new()
                    },
                    color: LIMIT,
                    stroke: Stroke::Dashed { on: 8.0, off: 6.0 },
                });
            }
        } else {
            off_scale.push(format!("{label} rad/s"));
        }
    }
    LineChart {
        title: title.to_string(),
        x_label: "time (s)".into(),
        y_label: "joint speed (rad/s)".into(),
        size: DEFAULT_SIZE,
        series: joint_series(t, qd),
        reference_lines,
        footnote: footnote(&off_scale),
    }
    .render()
}

fn footnote(off_scale: &[String]) -> Option<String> {
    (!off_scale.is_empty()).then(|| format!("off scale: {}", off_scale.join("; ")))
}

/// What a timed stage belongs to; sets its bar colour.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum StageKind {
    /// Capture, segmentation, obstacle fitting, …
    Perception,
    /// Planning, smoothing, time parameterisation.
    Planning,
    /// Motion on the robot.
    Execution,
    /// Anything else.
    Other,
}

impl StageKind {
    /// Bar colour.
    pub fn color(self) -> Rgb {
        match self {
            StageKind::Perception => Rgb([31, 119, 180]),
            StageKind::Planning => Rgb([255, 127, 14]),
            StageKind::Execution => Rgb([44, 160, 44]),
            StageKind::Other => Rgb([127, 127, 127]),
        }
    }

    /// Legend name.
    pub fn name(self) -> &'static str {
        match self {
            StageKind::Perception => "perception",
            StageKind::Planning => "planning",
            StageKind::Execution => "execution",
            StageKind::Other => "other",
        }
    }
}

/// One measured stage of a run.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct TimingStage {
    /// Stage name, e.g. "segmentation".
    pub name: String,
    /// Duration in seconds.
    pub seconds: f64,
    /// Which part of the pipeline it belongs to.
    pub kind: StageKind,
}

/// A horizontal bar chart of stage durations, each bar labelled with its value. When the
/// longest stage is more than 30× the shortest (execution in seconds beside perception in
/// milliseconds) the axis is logarithmic, so every bar stays visible; the axis title says so.
///
/// # Errors
/// [`ReportError::InvalidChart`] for no stages or a negative / non-finite duration.
pub fn timing_chart(title: &str, stages: &[TimingStage]) -> Result<RgbImage, ReportError> {
    if stages.is_empty() {
        return Err(ReportError::InvalidChart(format!("{title}: no stages")));
    }
    if let Some(s) = stages
        .iter()
        .find(|s| !(s.seconds.is_finite() && s.seconds >= 0.0))
    {
        return Err(ReportError::InvalidChart(format!(
            "{title}: stage `{}` lasts {} s, expected a finite non-negative number",
            s.name, s.seconds
        )));
    }
    let (width, _) = DEFAULT_SIZE;
    let bar_pitch = 40.0;
    let height = (40.0 + 34.0 + stages.len() as f64 * bar_pitch + 70.0).max(220.0) as usize;
    check_size((width, height), title)?;

    let ms: Vec<f64> = stages.iter().map(|s| s.seconds * 1e3).collect();
    let max = ms.iter().copied().fold(0.0f64, f64::max);
    let min_positive = ms
        .iter()
        .copied()
        .filter(|v| *v > 0.0)
        .fold(f64::INFINITY, f64::min);
    let logarithmic = max > 0.0 && min_positive.is_finite() && max / min_positive > 30.0;
    let n = stages.len();
    // Stage i sits in the band n-1-i .. n-i, so the first stage is at the top.
    let band = |i: usize| n - 1 - i;
    let name_of = |v: &SegmentValue<usize>| -> String {
        match v {
            SegmentValue::CenterOf(k) if *k < n => stages[n - 1 - k].name.clone(),
            _ => String::new(),
        }
    };
    let mut kinds: Vec<StageKind> = Vec::new();
    for s in stages {
        if !kinds.contains(&s.kind) {
            kinds.push(s.kind);
        }
    }
    render_with(title, (width, height), |root| {
        let err = draw_error(title);
        root.fill(&color(BACKGROUND)).map_err(&err)?;
        let root = root.titled(title, font(TITLE, INK)).map_err(&err)?;
        let (legend, root) = root.split_vertically(px(30));
        let name_w = stages
            .iter()
            .map(|s| text_px(&root, &s.name, TEXT))
            .max()
            .unwrap_or(0);
        let value_w = stages
            .iter()
            .map(|s| text_px(&root, &format_duration(s.seconds), TEXT))
            .max()
            .unwrap_or(0);
        let mut lx = name_w as i32 + px(24);
        for kind in &kinds {
            legend
                .draw(&Rectangle::new(
                    [(lx, px(6)), (lx + px(14), px(20))],
                    color(kind.color()).filled(),
                ))
                .map_err(&err)?;
            legend
                .draw(&Text::new(
                    kind.name(),
                    (lx + px(20), px(4)),
                    font(TEXT, INK),
                ))
                .map_err(&err)?;
            lx += px(20) + text_px(&root, kind.name(), TEXT) as i32 + px(24);
        }
        let axis = if logarithmic {
            "duration (ms, log scale)"
        } else {
            "duration (ms)"
        };
        // n segments, 0..=n-1 (an integer range is inclusive of its end in plotters).
        let y_range = (0..n - 1).into_segmented();
        let label_area = name_w + pxu(16);
        let right = value_w + pxu(20);
        let y_fmt = |v: &SegmentValue<usize>| name_of(v);
        let bars = TimingBars {
            title,
            axis,
            stages,
            ms: &ms,
            y_fmt: &y_fmt,
            band: &band,
        };
        let mut builder = ChartBuilder::on(&root);
        builder
            .margin_left(pxu(8))
            .margin_right(right)
            .x_label_area_size(pxu(52))
            .y_label_area_size(label_area);
        if logarithmic {
            let (lo, hi) = log_axis_range(min_positive, max);
            let chart = builder
                .build_cartesian_2d((lo..hi).log_scale(), y_range)
                .map_err(&err)?;
            bars.draw(&root, chart, None, &|v| format_tick(*v, v.min(1.0)), lo)
        } else {
            let hi = if max > 0.0 { max * 1.05 } else { 1.0 };
            let (step, ticks) = nice_ticks(0.0, hi, 6);
            let hi = (hi / step).ceil() * step;
            let chart = builder.build_cartesian_2d(0.0..hi, y_range).map_err(&err)?;
            let x_labels = Some(ticks.len().max(2));
            bars.draw(&root, chart, x_labels, &|v| format_tick(*v, step), 0.0)
        }
    })
}

/// What [`timing_chart`]'s two x axes (linear, logarithmic) share: the mesh, and one bar per
/// stage from the axis' start, with its duration written after it.
struct TimingBars<'s> {
    title: &'s str,
    axis: &'s str,
    stages: &'s [TimingStage],
    ms: &'s [f64],
    y_fmt: &'s dyn Fn(&SegmentValue<usize>) -> String,
    band: &'s dyn Fn(usize) -> usize,
}

impl TimingBars<'_> {
    /// Draws on `chart`: `x_labels` ticks (`None`: the axis' own), each bar from `start`
    /// (a bar shorter than that is drawn to it).
    fn draw<X>(
        &self,
        root: &DrawingArea<ChartBackend<'_>, Shift>,
        mut chart: ChartContext<
            '_,
            ChartBackend<'_>,
            Cartesian2d<X, SegmentedCoord<RangedCoordusize>>,
        >,
        x_labels: Option<usize>,
        x_fmt: &dyn Fn(&f64) -> String,
        start: f64,
    ) -> Result<(), ReportError>
    where
        X: Ranged<ValueType = f64> + ValueFormatter<f64>,
    {
        let err = draw_error(self.title);
        let mut mesh = chart.configure_mesh();
        mesh.disable_y_mesh()
            .bold_line_style(line(GRID, 1))
            .light_line_style(TRANSPARENT)
            .axis_style(line(INK, 1))
            .set_all_tick_mark_size(px(5))
            .y_labels(self.stages.len())
            .x_desc(self.axis)
            .x_label_formatter(x_fmt)
            .y_label_formatter(self.y_fmt)
            .label_style(font(TEXT, INK))
            .axis_desc_style(font(AXIS, INK));
        if let Some(n) = x_labels {
            mesh.x_labels(n);
        }
        mesh.draw().map_err(&err)?;
        let band = self.band;
        for (i, (stage, v)) in self.stages.iter().zip(self.ms).enumerate() {
            let end = v.max(start);
            let mut bar = Rectangle::new(
                [
                    (start, SegmentValue::Exact(band(i))),
                    (end, SegmentValue::Exact(band(i) + 1)),
                ],
                color(stage.kind.color()).filled(),
            );
            bar.set_margin(pxu(7), pxu(7), 0, 0);
            chart.plotting_area().draw(&bar).map_err(&err)?;
            let (x, y) = chart.backend_coord(&(end, SegmentValue::CenterOf(band(i))));
            let (ox, oy) = root.get_base_pixel();
            root.draw(&Text::new(
                format_duration(stage.seconds),
                (x - ox + px(8), y - oy - px(10)),
                font(TEXT, INK),
            ))
            .map_err(&err)?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn check_ticks(lo: f64, hi: f64, expected_step: f64, expected: &[f64]) {
        let (step, ticks) = nice_ticks(lo, hi, 6);
        assert!(
            (step - expected_step).abs() < 1e-12,
            "{lo}..{hi}: step {step}"
        );
        assert_eq!(ticks.len(), expected.len(), "{lo}..{hi}: {ticks:?}");
        for (t, e) in ticks.iter().zip(expected) {
            assert!((t - e).abs() < 1e-9, "{lo}..{hi}: {ticks:?}");
        }
    }

    #[test]
    fn ticks_are_nice() {
        check_ticks(0.0, 10.0, 2.0, &[0.0, 2.0, 4.0, 6.0, 8.0, 10.0]);
        check_ticks(-3.2, 3.2, 2.0, &[-2.0, 0.0, 2.0]);
        check_ticks(-3.0, 3.0, 1.0, &[-3.0, -2.0, -1.0, 0.0, 1.0, 2.0, 3.0]);
        check_ticks(0.01, 0.05, 0.01, &[0.01, 0.02, 0.03, 0.04, 0.05]);
        check_ticks(5.0, 5.0, 1.0, &[5.0]);
    }

    #[test]
    fn ranges_widen_to_the_tightest_nice_step() {
        // Joint limits ±2π with padding: −8..8 by 2, not −10..10 by 5.
        assert_eq!(nice_range(-6.8, 6.8), (-8.0, 8.0, 2.0));
        assert_eq!(nice_range(-3.4, 3.4), (-4.0, 4.0, 2.0));
        assert_eq!(nice_range(0.0, 10.0), (0.0, 10.0, 2.0));
    }

    proptest::proptest! {
        /// The widened range holds the input, ends on whole steps and is never wider than
        /// widening to the 6-interval step (the rule it replaced).
        #[test]
        fn nice_range_covers_and_is_no_looser_than_six_intervals(
            lo in -1e4f64..1e4,
            span in 1e-3f64..1e4,
        ) {
            let hi = lo + span;
            let (l, h, step) = nice_range(lo, hi);
            proptest::prop_assert!(l <= lo && h >= hi, "{l}..{h} for {lo}..{hi}");
            for end in [l, h] {
                let k = end / step;
                proptest::prop_assert!((k - k.round()).abs() < 1e-6, "{end} not a multiple of {step}");
            }
            let (six, _) = nice_ticks(lo, hi, 6);
            let old = (hi / six).ceil() * six - (lo / six).floor() * six;
            proptest::prop_assert!(h - l <= old * (1.0 + 1e-9), "{} wider than {old}", h - l);
        }
    }

    #[test]
    fn the_log_axis_labels_its_lowest_decade() {
        use plotters::coord::combinators::LogCoord;
        for (min, max) in [
            (0.00095, 3390.0),
            (0.0776, 7210.0),
            (0.5, 80.0),
            (3.0, 2000.0),
        ] {
            let (lo, hi) = log_axis_range(min, max);
            let decade = 10f64.powf(min.log10().floor());
            assert!(lo <= min && hi >= max, "{lo}..{hi} for {min}..{max}");
            let coord: LogCoord<f64> = (lo..hi).log_scale().into();
            let ticks = coord.key_points(12);
            assert!(
                ticks
                    .first()
                    .is_some_and(|t| (t / decade - 1.0).abs() < 1e-9),
                "{min}..{max}: ticks {ticks:?} do not start at {decade}"
            );
        }
    }

    /// Columns `x0..x1` of `image` holding `color`, and the mean row of those pixels.
    fn color_in_columns(image: &RgbImage, color: Rgb, x0: usize, x1: usize) -> (usize, f64) {
        let (mut n, mut rows) = (0, 0.0);
        for y in 0..image.height() {
            for x in x0..x1.min(image.width()) {
                let i = (y * image.width() + x) * 3;
                if image.data()[i..i + 3] == color.0 {
                    n += 1;
                    rows += y as f64;
                }
            }
        }
        (n, if n > 0 { rows / n as f64 } else { f64::NAN })
    }

    #[test]
    fn line_charts_have_a_legend_beside_the_plot_and_labelled_axes() {
        let (t, q, _) = ramp();
        let image = joint_angle_chart("angles", &t, &q, None).unwrap();
        let (w, h) = (image.width(), image.height());
        // The legend column is the last ~80 px ("J1".."J6" and a 28-px line sample); the data
        // lie left of it. Every joint is in both, and the legend lists J1..J6 top to bottom.
        let mut legend_rows = Vec::new();
        for (j, color) in JOINT_COLORS.into_iter().enumerate() {
            let (in_legend, row) = color_in_columns(&image, color, w - 80, w);
            let (in_plot, _) = color_in_columns(&image, color, 80, w - 100);
            assert!(
                in_legend > 20,
                "J{} missing from the legend ({in_legend} px)",
                j + 1
            );
            assert!(
                in_plot > 200,
                "J{} missing from the plot ({in_plot} px)",
                j + 1
            );
            legend_rows.push(row);
        }
        assert!(
            legend_rows.windows(2).all(|r| r[0] < r[1]),
            "{legend_rows:?}"
        );
        // Tick labels and axis titles: ink left of the plot and under it.
        let (left, _) = color_in_columns(&image, INK, 0, 70);
        assert!(left > 50, "no y tick labels or axis title ({left} px)");
        let bottom = (h - 60..h)
            .flat_map(|y| (0..w).map(move |x| (y * w + x) * 3))
            .filter(|i| image.data()[*i..*i + 3] == INK.0)
            .count();
        assert!(bottom > 50, "no x tick labels or axis title ({bottom} px)");
        // Outside the plot, the legend and the labels, the picture is background.
        assert_eq!(image.data()[..3], BACKGROUND.0);
    }

    #[test]
    fn tick_labels_have_the_needed_decimals() {
        assert_eq!(format_tick(2.0, 1.0), "2");
        assert_eq!(format_tick(0.5, 0.5), "0.5");
        assert_eq!(format_tick(-0.0000001, 0.2), "0.0");
        assert_eq!(format_tick(-1.25, 0.05), "-1.25");
    }

    #[test]
    fn durations_pick_a_unit() {
        assert_eq!(format_duration(0.000_250), "250 µs");
        assert_eq!(format_duration(0.0123), "12.3 ms");
        assert_eq!(format_duration(3.456), "3.46 s");
    }

    #[test]
    fn joint_groups_are_named_compactly() {
        assert_eq!(joint_group_label(&[0, 1, 2]), "J1-3");
        assert_eq!(joint_group_label(&[4]), "J5");
        assert_eq!(joint_group_label(&[0, 3]), "J1,J4");
        let groups = group_by_value([3.0, 3.0, 3.0, 6.0, 6.0, 6.0].into_iter());
        assert_eq!(groups, vec![(3.0, vec![0, 1, 2]), (6.0, vec![3, 4, 5])]);
    }

    fn ramp() -> (Vec<f64>, Vec<[f64; 6]>, Vec<[f64; 6]>) {
        let t: Vec<f64> = (0..200).map(|i| i as f64 * 0.02).collect();
        let q = t
            .iter()
            .map(|t| std::array::from_fn(|j| (t + j as f64).sin()))
            .collect();
        let qd = t
            .iter()
            .map(|t| std::array::from_fn(|j| (t + j as f64).cos() * 1.5))
            .collect();
        (t, q, qd)
    }

    fn count_color(image: &RgbImage, color: Rgb) -> usize {
        image.data().chunks(3).filter(|p| *p == color.0).count()
    }

    #[test]
    fn speed_chart_draws_all_joints_and_near_limits() {
        let (t, _, qd) = ramp();
        let image =
            joint_speed_chart("speeds", &t, &qd, Some(&[3.0, 3.0, 3.0, 6.0, 6.0, 6.0])).unwrap();
        assert_eq!((image.width(), image.height()), DEFAULT_SIZE);
        for color in JOINT_COLORS {
            assert!(
                count_color(&image, color) > 50,
                "joint colour {color:?} missing"
            );
        }
        assert!(count_color(&image, LIMIT) > 100, "limit lines missing");
    }

    #[test]
    fn far_limits_become_a_footnote() {
        let (t, q, _) = ramp();
        let limits = [[-100.0, 100.0]; 6];
        let image = joint_angle_chart("angles", &t, &q, Some(&limits)).unwrap();
        assert_eq!(count_color(&image, LIMIT), 0);
        assert!(count_color(&image, MUTED) > 0, "footnote missing");
        let near = [[-1.5, 1.5]; 6];
        let image = joint_angle_chart("angles", &t, &q, Some(&near)).unwrap();
        assert!(count_color(&image, LIMIT) > 100);
    }

    #[test]
    fn bad_trajectories_are_rejected_with_a_reason() {
        let err = joint_angle_chart("a", &[], &[], None).unwrap_err();
        assert!(err.to_string().contains("no samples"), "{err}");
        let err = joint_angle_chart("a", &[0.0, 1.0], &[[0.0; 6]], None).unwrap_err();
        assert!(err.to_string().contains("2 times but 1"), "{err}");
        let err = joint_angle_chart("a", &[1.0, 0.0], &[[0.0; 6]; 2], None).unwrap_err();
        assert!(err.to_string().contains("decrease"), "{err}");
        let err = joint_speed_chart("a", &[0.0], &[[0.0; 6]], Some(&[0.0; 6])).unwrap_err();
        assert!(err.to_string().contains("joint 1"), "{err}");
    }

    #[test]
    fn constant_data_still_renders() {
        let image = joint_angle_chart("flat", &[0.0], &[[0.3; 6]], None).unwrap();
        assert!(count_color(&image, JOINT_COLORS[5]) > 0);
    }

    #[test]
    fn timing_chart_with_one_stage_or_zero_durations_still_draws() {
        let one = [TimingStage {
            name: "plan".into(),
            seconds: 0.002,
            kind: StageKind::Planning,
        }];
        let image = timing_chart("one", &one).unwrap();
        assert!(count_color(&image, StageKind::Planning.color()) > 26 * 100);
        let zero = [TimingStage {
            name: "idle".into(),
            seconds: 0.0,
            kind: StageKind::Other,
        }];
        timing_chart("zero", &zero).unwrap();
    }

    #[test]
    fn timing_chart_switches_to_log_scale_for_wide_ranges() {
        let stages = [
            TimingStage {
                name: "segment".into(),
                seconds: 0.012,
                kind: StageKind::Perception,
            },
            TimingStage {
                name: "plan".into(),
                seconds: 0.0004,
                kind: StageKind::Planning,
            },
            TimingStage {
                name: "execute".into(),
                seconds: 4.2,
                kind: StageKind::Execution,
            },
        ];
        let image = timing_chart("timings", &stages).unwrap();
        for kind in [
            StageKind::Perception,
            StageKind::Planning,
            StageKind::Execution,
        ] {
            // Each bar (plus its legend square) is clearly visible.
            assert!(count_color(&image, kind.color()) > 26 * 20, "{kind:?}");
        }
        let err = timing_chart(
            "t",
            &[TimingStage {
                name: "x".into(),
                seconds: f64::NAN,
                kind: StageKind::Other,
            }],
        )
        .unwrap_err();
        assert!(err.to_string().contains("`x`"), "{err}");
    }
}
