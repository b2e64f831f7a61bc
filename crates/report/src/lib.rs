//! # evade-report
//!
//! The report people look at after `evade demo` / `evade run`: a directory holding
//! `index.html` (opens offline, no script, no external URL), one PNG per picture next to it,
//! and `summary.json` (`{"scenes":[{name, obstacles_known, …}]}`).
//!
//! - [`write_report`] takes a [`ReportPage`] — per scene a [`SceneSection`] with the numbers
//!   ([`SceneSummary`]), the camera image, the segmentation overlay, the ghosted path picture,
//!   the trajectory and the stage timings — plus the [`LatencyBudget`], draws the charts and
//!   writes everything atomically (temporary file, then rename; `index.html` last).
//! - Charts: [`joint_angle_chart`], [`joint_speed_chart`] (limits as dashed lines),
//!   [`timing_chart`] (linear or log bars), on top of a general [`LineChart`], drawn with
//!   plotters.
//! - Ghosted arm poses: [`compose_ghosts`] / [`render_ghosted_path`] composite renders of the
//!   cell with the robot at poses along the path (start and goal opaque, ghosts translucent,
//!   optionally cropped to the motion). The renders come from a caller-supplied closure (the camera crate's ray caster), so this
//!   crate does not depend on the camera, planner or vision crates.
//! - [`Report`] is `summary.json` itself: serde types, validated, written atomically, parsed
//!   back with [`Report::from_json_bytes`] (fuzzed).
//!
//! ```
//! use evade_report::{Report, ReportPage, SceneSection, SceneSummary, write_report};
//! let summary = SceneSummary {
//!     name: "scene1".into(), obstacles_known: 2, obstacles_unknown: 0, plan_us: 850,
//!     path_length_rad: 2.1, execution_s: 3.4, max_tracking_error_rad: 0.002,
//!     collisions: 0, executed: true, replanned: false, safe_stop: false,
//! };
//! let page = ReportPage {
//!     title: "evade demo".into(), subtitle: String::new(),
//!     scenes: vec![SceneSection::new(summary)], latency: vec![], limits: None,
//! };
//! let dir = std::env::temp_dir().join(format!("evade-report-doc-{}", std::process::id()));
//! let written = write_report(&dir, &page).unwrap();
//! assert!(Report::read(&written.summary).unwrap().all_passed());
//! # std::fs::remove_dir_all(&dir).unwrap();
//! ```
//!
//! What it is not: no browser, no knowledge of robots beyond six joint values; it never
//! perceives, plans or moves anything — it draws what it is given.
//!
//! Drawing: the charts are `plotters` (bitmap backend only, default features off) on a canvas
//! twice the chart's size, averaged down (anti-aliased lines), with text laid out by this
//! crate's backend through `ab_glyph` in DejaVu Sans, which is compiled in (`fonts/`, with its
//! licence): no system font lookup, the same picture on every machine. Plotters' own
//! `ab_glyph` text is not used because in 0.3.7 it drops each glyph's side bearing (uneven
//! letter gaps). Kept by hand, on purpose: [`RgbImage`] — the plain pixel buffer every picture
//! travels in — with the per-pixel blend and crop that [`compose_ghosts`] needs (compositing
//! renders by mask is not drawing; a drawing library adds nothing there), PNG encoding through
//! the `png` crate and atomic writes.

#![deny(missing_docs)]

mod backend;
mod chart;
mod ghost;
mod html;
mod raster;
mod summary;

use std::path::PathBuf;

pub use chart::{
    DEFAULT_SIZE, JOINT_COLORS, LineChart, ReferenceLine, Series, StageKind, Stroke, TimingStage,
    format_duration, format_tick, joint_angle_chart, joint_speed_chart, nice_ticks, timing_chart,
};
pub use ghost::{GhostStyle, PoseView, compose_ghosts, ghost_poses, render_ghosted_path};
pub use html::{
    Figure, INDEX_FILE, JointLimits, LatencyBudget, LatencyStage, ReportPage, SUMMARY_FILE,
    SceneSection, TimelineEntry, TrajectoryData, WrittenReport, escape_html, slug, write_report,
};
pub use raster::{Rgb, RgbImage, write_atomic};
pub use summary::{Report, SceneSummary};

/// Errors of this crate.
#[derive(Debug, thiserror::Error)]
pub enum ReportError {
    /// An image buffer or mask with the wrong size.
    #[error("invalid image: {0}")]
    InvalidImage(String),
    /// Chart input that cannot be drawn (empty, mismatched, non-finite).
    #[error("invalid chart input: {0}")]
    InvalidChart(String),
    /// Scene numbers that cannot go into `summary.json`.
    #[error("invalid summary: {0}")]
    InvalidSummary(String),
    /// The pose renderer failed.
    #[error("rendering a pose failed: {0}")]
    Render(String),
    /// PNG encoding failed.
    #[error("PNG encoding failed: {0}")]
    Png(String),
    /// Reading or writing a file failed.
    #[error("{}: {source}", path.display())]
    Io {
        /// The file or directory.
        path: PathBuf,
        /// The underlying error.
        #[source]
        source: std::io::Error,
    },
}
