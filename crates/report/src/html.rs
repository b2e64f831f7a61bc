//! The report directory: `index.html` (self-contained, offline), one PNG per picture next to
//! it, and `summary.json`.
//!
//! Pictures are separate PNG files referenced by relative path rather than inlined as data
//! URIs: each picture stays usable on its own (the issue asks for PNGs per scene), the HTML stays
//! small enough to read and diff, and a browser opening `index.html` from disk loads siblings
//! without any network. The page has no script and no external URL, and says so to the
//! browser with a Content-Security-Policy that allows only same-directory images and inline
//! style, so an accidental external reference fails loudly (the browser test catches it).

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use crate::ReportError;
use crate::chart::{
    StageKind, TimingStage, format_duration, joint_angle_chart, joint_speed_chart, timing_chart,
};
use crate::raster::{RgbImage, write_atomic};
use crate::summary::{Report, SceneSummary};

/// The file name of the page inside the report directory.
pub const INDEX_FILE: &str = "index.html";
/// The file name of the summary inside the report directory.
pub const SUMMARY_FILE: &str = "summary.json";

/// A time-parameterised joint trajectory as plain data (the fields of
/// `evade_planner::Trajectory`): times in s, joints in rad, speeds in rad/s.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct TrajectoryData {
    /// Sample times from the start, seconds, non-decreasing.
    pub t: Vec<f64>,
    /// Joint positions, radians.
    pub q: Vec<[f64; 6]>,
    /// Joint velocities, rad/s.
    pub qd: Vec<[f64; 6]>,
}

/// The robot's limits drawn on the joint charts (the fields of
/// `evade_kinematics::RobotModel`).
#[derive(Clone, Debug, PartialEq)]
pub struct JointLimits {
    /// `[min, max]` joint positions, radians.
    pub position: [[f64; 2]; 6],
    /// Maximum joint speeds, rad/s.
    pub speed: [f64; 6],
}

/// An extra captioned picture for a scene (e.g. the frame in which a new obstacle appeared).
#[derive(Clone, Debug, PartialEq)]
pub struct Figure {
    /// Caption under the picture.
    pub caption: String,
    /// The picture.
    pub image: RgbImage,
}

/// Everything the report shows about one scene. Missing pictures are listed as "not
/// available" rather than silently dropped.
#[derive(Clone, Debug, PartialEq)]
pub struct SceneSection {
    /// The numbers (also written to `summary.json`).
    pub summary: SceneSummary,
    /// A sentence or two about the scene (plain text).
    pub description: String,
    /// The camera's colour image.
    pub camera: Option<RgbImage>,
    /// The segmentation overlay with the fitted obstacles.
    pub overlay: Option<RgbImage>,
    /// The planned path as ghosted arm poses ([`crate::compose_ghosts`]).
    pub ghosts: Option<RgbImage>,
    /// The executed (or planned) trajectory, for the joint charts.
    pub trajectory: Option<TrajectoryData>,
    /// Stage timings for the timing chart (perception stages, planning, execution).
    pub timings: Vec<TimingStage>,
    /// Further pictures.
    pub extra_figures: Vec<Figure>,
    /// Remarks shown as a list (plain text), e.g. why a replan happened.
    pub notes: Vec<String>,
    /// What happened when, for scenes that watch while they move: first sightings, paths
    /// sent, stops with their reason and latency, rest, replans, the ending.
    pub timeline: Vec<TimelineEntry>,
}

/// One row of a scene's stop–replan timeline.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct TimelineEntry {
    /// Seconds since the scene's motion began.
    pub t: f64,
    /// What happened, in a word or two ("first seen", "path sent", "stop", "at rest",
    /// "goal reached", "gave up").
    pub event: String,
    /// The particulars (plain text).
    pub detail: String,
}

impl SceneSection {
    /// A section with only the numbers; add pictures by setting the fields.
    pub fn new(summary: SceneSummary) -> Self {
        Self {
            summary,
            description: String::new(),
            camera: None,
            overlay: None,
            ghosts: None,
            trajectory: None,
            timings: Vec::new(),
            extra_figures: Vec::new(),
            notes: Vec::new(),
            timeline: Vec::new(),
        }
    }
}

/// One step of the latency budget.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct LatencyStage {
    /// What the step does, e.g. "frame → obstacles".
    pub name: String,
    /// Its duration in seconds.
    pub seconds: f64,
}

/// The measured latency from a camera frame to the first motion command, step by step.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct LatencyBudget {
    /// Which configuration was measured, e.g. "colour segmentation (no CNN)" or "with the CNN".
    pub name: String,
    /// The steps in order (frame → obstacles → plan → first motion command).
    pub stages: Vec<LatencyStage>,
    /// The target for the total, seconds (issue 7: 0.200).
    pub target_s: f64,
    /// How it was measured (plain text), e.g. "median of 20 runs, release build, no CNN".
    pub note: String,
}

impl LatencyBudget {
    /// Sum of the steps, seconds.
    pub fn total_s(&self) -> f64 {
        self.stages.iter().map(|s| s.seconds).sum()
    }
}

/// The whole report page.
#[derive(Clone, Debug, PartialEq)]
pub struct ReportPage {
    /// Page title.
    pub title: String,
    /// A line under the title (plain text), e.g. the command and robot model.
    pub subtitle: String,
    /// One section per scene, in order.
    pub scenes: Vec<SceneSection>,
    /// The latency budgets measured (e.g. without and with the CNN); may be empty.
    pub latency: Vec<LatencyBudget>,
    /// Limits drawn on the joint charts, if known.
    pub limits: Option<JointLimits>,
}

impl ReportPage {
    /// The `summary.json` content of this page.
    pub fn summary(&self) -> Report {
        Report {
            scenes: self.scenes.iter().map(|s| s.summary.clone()).collect(),
        }
    }
}

/// What [`write_report`] wrote.
#[derive(Clone, Debug, PartialEq)]
pub struct WrittenReport {
    /// `<dir>/index.html`.
    pub index: PathBuf,
    /// `<dir>/summary.json`.
    pub summary: PathBuf,
    /// Every PNG written, in page order.
    pub images: Vec<PathBuf>,
}

/// Escapes text for HTML element content and attribute values.
pub fn escape_html(text: &str) -> String {
    let mut out = String::with_capacity(text.len());
    for c in text.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            '\'' => out.push_str("&#39;"),
            _ => out.push(c),
        }
    }
    out
}

/// A file-name-safe version of a scene name: lowercase ASCII letters, digits and `-`.
pub fn slug(name: &str) -> String {
    let mut out = String::new();
    for c in name.chars() {
        if c.is_ascii_alphanumeric() {
            out.push(c.to_ascii_lowercase());
        } else if !out.ends_with('-') {
            out.push('-');
        }
    }
    let trimmed = out.trim_matches('-');
    if trimmed.is_empty() {
        "scene".to_string()
    } else {
        trimmed.to_string()
    }
}

const STYLE: &str = "\
body{font-family:system-ui,-apple-system,'Segoe UI',Roboto,sans-serif;margin:0 auto;max-width:1900px;padding:16px 24px;color:#222;background:#fafafa}
h1{margin:0 0 4px}h2{margin:32px 0 8px;padding-top:12px;border-top:2px solid #ddd}
.sub{color:#555;margin:0 0 16px}
table{border-collapse:collapse;margin:8px 0 16px;background:#fff}
th,td{border:1px solid #ccc;padding:4px 8px;text-align:right;font-variant-numeric:tabular-nums}
th{background:#f0f0f0}td.name,th.name{text-align:left}
code{font-size:90%}
.pass{color:#176b17;font-weight:bold}.fail{color:#b00;font-weight:bold}
.grid{display:flex;flex-wrap:wrap;gap:16px;align-items:flex-start;margin:8px 0}
figure{margin:0;background:#fff;border:1px solid #ddd;padding:8px;box-sizing:border-box}
.pics figure{flex:1 1 340px;max-width:660px}
.charts figure{flex:0 1 918px}
figure img{display:block;width:100%;height:auto}
figcaption{color:#444;font-size:90%;margin-top:4px}
.missing{color:#777;font-style:italic}
.scroll{overflow-x:auto}
table.timeline td:nth-child(2),table.timeline td:nth-child(3){text-align:left}
table.timeline tr.stop td{background:#fdecea}table.timeline tr.done td{background:#eaf6ea}
.bar{display:flex;position:relative;height:28px;max-width:900px;border:1px solid #999;background:#fff;margin:8px 0}
.bar .target{position:absolute;top:-4px;bottom:-4px;width:0;border-left:3px solid #b00;padding:0}
.bar div{height:100%;border-right:1px solid #fff;overflow:hidden;color:#fff;font-size:12px;line-height:28px;padding-left:4px;box-sizing:border-box;white-space:nowrap}
";

/// Builds the charts and pictures of `page`, then writes them, `summary.json` and finally
/// `index.html` into `dir` (created if missing), each file atomically. Returns the paths.
///
/// # Errors
/// [`ReportError::InvalidSummary`] for invalid numbers (nothing is written then),
/// [`ReportError::InvalidChart`] for bad trajectories / timings, [`ReportError::Io`] and
/// [`ReportError::Png`] for write failures.
pub fn write_report(dir: &Path, page: &ReportPage) -> Result<WrittenReport, ReportError> {
    let summary = page.summary();
    summary.validate()?;
    if let Some(s) = page
        .latency
        .iter()
        .flat_map(|l| &l.stages)
        .find(|s| !(s.seconds.is_finite() && s.seconds >= 0.0))
    {
        return Err(ReportError::InvalidSummary(format!(
            "latency stage `{}` lasts {} s, expected a finite non-negative number",
            s.name, s.seconds
        )));
    }
    if let Some(latency) = page
        .latency
        .iter()
        .find(|l| !(l.target_s.is_finite() && l.target_s > 0.0))
    {
        return Err(ReportError::InvalidSummary(format!(
            "latency budget `{}`: target is {} s, expected a positive number",
            latency.name, latency.target_s
        )));
    }
    // Render everything before writing anything.
    let mut files: Vec<(String, RgbImage)> = Vec::new();
    let mut body = String::new();
    let mut html = String::new();
    write_overview(&mut body, page);
    for (index, scene) in page.scenes.iter().enumerate() {
        write_scene(&mut body, index, scene, page.limits.as_ref(), &mut files)?;
    }
    let _ = write!(
        html,
        "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n\
         <meta http-equiv=\"Content-Security-Policy\" content=\"default-src 'none'; img-src 'self'; style-src 'unsafe-inline'\">\n\
         <meta name=\"viewport\" content=\"width=device-width, initial-scale=1\">\n\
         <title>{}</title>\n<style>\n{STYLE}</style>\n</head>\n<body>\n{body}</body>\n</html>\n",
        escape_html(&page.title)
    );

    std::fs::create_dir_all(dir).map_err(|source| ReportError::Io {
        path: dir.to_path_buf(),
        source,
    })?;
    let mut images = Vec::with_capacity(files.len());
    for (name, image) in &files {
        let path = dir.join(name);
        image.write_png(&path)?;
        images.push(path);
    }
    let summary_path = dir.join(SUMMARY_FILE);
    summary.write(&summary_path)?;
    let index = dir.join(INDEX_FILE);
    write_atomic(&index, html.as_bytes())?;
    tracing::info!(path = %index.display(), images = images.len(), "wrote report");
    Ok(WrittenReport {
        index,
        summary: summary_path,
        images,
    })
}

fn pass_cell(summary: &SceneSummary) -> &'static str {
    if summary.passed() {
        "<span class=\"pass\">pass</span>"
    } else {
        "<span class=\"fail\">FAIL</span>"
    }
}

const COLUMNS: [&str; 11] = [
    "name",
    "obstacles_known",
    "obstacles_unknown",
    "plan_us",
    "path_length_rad",
    "execution_s",
    "max_tracking_error_rad",
    "collisions",
    "executed",
    "replanned",
    "safe_stop",
];

fn summary_cells(s: &SceneSummary) -> [String; 11] {
    [
        escape_html(&s.name),
        s.obstacles_known.to_string(),
        s.obstacles_unknown.to_string(),
        s.plan_us.to_string(),
        format!("{:.3}", s.path_length_rad),
        format!("{:.3}", s.execution_s),
        format!("{:.5}", s.max_tracking_error_rad),
        s.collisions.to_string(),
        s.executed.to_string(),
        s.replanned.to_string(),
        s.safe_stop.to_string(),
    ]
}

fn write_overview(out: &mut String, page: &ReportPage) {
    let summary = page.summary();
    let _ = writeln!(out, "<h1>{}</h1>", escape_html(&page.title));
    if !page.subtitle.is_empty() {
        let _ = writeln!(out, "<p class=\"sub\">{}</p>", escape_html(&page.subtitle));
    }
    let verdict = if summary.all_passed() {
        "<span class=\"pass\">all scenes passed</span>"
    } else {
        "<span class=\"fail\">not all scenes passed</span>"
    };
    let _ = writeln!(
        out,
        "<p>{} scene(s): {verdict} (pass = executed, or ended in a safe stop where the scene allows one, with 0 collisions). \
         The same numbers are in <a href=\"{SUMMARY_FILE}\"><code>{SUMMARY_FILE}</code></a>.</p>",
        summary.scenes.len()
    );
    out.push_str("<div class=\"scroll\"><table id=\"summary\">\n<tr>");
    for c in COLUMNS {
        let class = if c == "name" { " class=\"name\"" } else { "" };
        let _ = write!(out, "<th{class}><code>{c}</code></th>");
    }
    out.push_str("<th>result</th></tr>\n");
    for (i, s) in summary.scenes.iter().enumerate() {
        out.push_str("<tr>");
        for (j, cell) in summary_cells(s).iter().enumerate() {
            if j == 0 {
                let _ = write!(
                    out,
                    "<td class=\"name\"><a href=\"#{}\">{cell}</a></td>",
                    section_id(i, &s.name)
                );
            } else {
                let _ = write!(out, "<td>{cell}</td>");
            }
        }
        let _ = writeln!(out, "<td>{}</td></tr>", pass_cell(s));
    }
    out.push_str("</table></div>\n");
    if !page.latency.is_empty() {
        let _ = writeln!(
            out,
            "<h2 id=\"latency\">Latency budget: frame → obstacles → plan → first motion command</h2>"
        );
    }
    for (i, latency) in page.latency.iter().enumerate() {
        write_latency(out, i, latency);
    }
}

fn write_latency(out: &mut String, index: usize, latency: &LatencyBudget) {
    let total = latency.total_s();
    let within = total <= latency.target_s;
    if !latency.name.is_empty() {
        let _ = writeln!(
            out,
            "<h3 id=\"latency-{}\">{}</h3>",
            index + 1,
            escape_html(&latency.name)
        );
    }
    let _ = writeln!(
        out,
        "<p>Total <b>{}</b> against a target of {}: {}.{}</p>",
        format_duration(total),
        format_duration(latency.target_s),
        if within {
            "<span class=\"pass\">within budget</span>"
        } else {
            "<span class=\"fail\">over budget</span>"
        },
        if latency.note.is_empty() {
            String::new()
        } else {
            format!(" {}", escape_html(&latency.note))
        }
    );
    let scale = total.max(latency.target_s).max(1e-12);
    out.push_str("<div class=\"bar\" role=\"img\" aria-label=\"latency stages\">");
    let colors = [
        "#1f77b4", "#ff7f0e", "#2ca02c", "#9467bd", "#8c564b", "#7f7f7f",
    ];
    for (i, stage) in latency.stages.iter().enumerate() {
        let _ = write!(
            out,
            "<div style=\"width:{:.2}%;background:{}\" title=\"{}: {}\">{}</div>",
            100.0 * stage.seconds / scale,
            colors[i % colors.len()],
            escape_html(&stage.name),
            format_duration(stage.seconds),
            escape_html(&stage.name)
        );
    }
    let _ = write!(
        out,
        "<div class=\"target\" style=\"left:{:.2}%\" title=\"target {}\"></div>",
        100.0 * latency.target_s / scale,
        format_duration(latency.target_s)
    );
    let _ = writeln!(
        out,
        "</div>\n<p class=\"sub\">Bar: the steps to scale, full width {}; red mark: the {} \
         target.</p>",
        format_duration(scale),
        format_duration(latency.target_s)
    );
    out.push_str(
        "<table class=\"latency\">\n<tr><th class=\"name\">step</th><th>duration</th>\
         <th>cumulative</th></tr>\n",
    );
    let mut cumulative = 0.0;
    for stage in &latency.stages {
        cumulative += stage.seconds;
        let _ = writeln!(
            out,
            "<tr><td class=\"name\">{}</td><td>{}</td><td>{}</td></tr>",
            escape_html(&stage.name),
            format_duration(stage.seconds),
            format_duration(cumulative)
        );
    }
    out.push_str("</table>\n");
}

fn section_id(index: usize, name: &str) -> String {
    format!("scene-{}-{}", index + 1, slug(name))
}

fn figure(out: &mut String, file: &str, image: &RgbImage, alt: &str, caption: &str) {
    let _ = writeln!(
        out,
        "<figure><a href=\"{file}\"><img src=\"{file}\" width=\"{}\" height=\"{}\" \
         alt=\"{}\"></a><figcaption>{}</figcaption></figure>",
        image.width(),
        image.height(),
        escape_html(alt),
        escape_html(caption)
    );
}

fn missing(out: &mut String, what: &str) {
    let _ = writeln!(
        out,
        "<p class=\"missing\">{} not available.</p>",
        escape_html(what)
    );
}

/// The stop–replan timeline as a table: time, event, particulars; stops stand out.
fn write_timeline(out: &mut String, timeline: &[TimelineEntry]) {
    if timeline.is_empty() {
        return;
    }
    out.push_str(
        "<h3>Stop–replan timeline</h3>\n<div class=\"scroll\"><table class=\"timeline\">\n\
         <tr><th>t (s)</th><th>event</th><th>details</th></tr>\n",
    );
    for e in timeline {
        let class = match e.event.as_str() {
            "stop" | "gave up" => " class=\"stop\"",
            "goal reached" => " class=\"done\"",
            _ => "",
        };
        let _ = writeln!(
            out,
            "<tr{class}><td>{:.2}</td><td>{}</td><td>{}</td></tr>",
            e.t,
            escape_html(&e.event),
            escape_html(&e.detail)
        );
    }
    out.push_str("</table></div>\n");
}

fn write_scene(
    out: &mut String,
    index: usize,
    scene: &SceneSection,
    limits: Option<&JointLimits>,
    files: &mut Vec<(String, RgbImage)>,
) -> Result<(), ReportError> {
    let s = &scene.summary;
    let prefix = format!("{:02}-{}", index + 1, slug(&s.name));
    let _ = writeln!(
        out,
        "<section id=\"{}\">\n<h2>{} — {}</h2>",
        section_id(index, &s.name),
        escape_html(&s.name),
        pass_cell(s)
    );
    if !scene.description.is_empty() {
        let _ = writeln!(out, "<p>{}</p>", escape_html(&scene.description));
    }
    out.push_str("<div class=\"scroll\"><table>\n<tr>");
    for c in COLUMNS {
        let _ = write!(out, "<th><code>{c}</code></th>");
    }
    out.push_str("</tr>\n<tr>");
    for cell in summary_cells(s) {
        let _ = write!(out, "<td>{cell}</td>");
    }
    out.push_str("</tr>\n</table></div>\n");
    if !scene.notes.is_empty() {
        out.push_str("<ul>\n");
        for note in &scene.notes {
            let _ = writeln!(out, "<li>{}</li>", escape_html(note));
        }
        out.push_str("</ul>\n");
    }
    write_timeline(out, &scene.timeline);

    out.push_str("<div class=\"grid pics\">\n");
    let pictures = [
        (
            &scene.camera,
            "camera",
            "Camera colour image",
            "The camera frame the pipeline perceived.",
        ),
        (
            &scene.overlay,
            "overlay",
            "Segmentation overlay with fitted obstacles",
            "Segmentation overlay with the fitted obstacles.",
        ),
        (
            &scene.ghosts,
            "path",
            "Planned path as ghosted arm poses",
            "Planned path: start (opaque, blue outline), intermediate poses (translucent, \
             blue → orange), goal (opaque, orange outline).",
        ),
    ];
    let mut absent = Vec::new();
    for (image, kind, alt, caption) in pictures {
        match image {
            Some(image) => {
                let file = format!("{prefix}-{kind}.png");
                figure(out, &file, image, &format!("{}: {alt}", s.name), caption);
                files.push((file, image.clone()));
            }
            None => absent.push(alt),
        }
    }
    for (i, extra) in scene.extra_figures.iter().enumerate() {
        let file = format!("{prefix}-extra{}.png", i + 1);
        figure(out, &file, &extra.image, &extra.caption, &extra.caption);
        files.push((file, extra.image.clone()));
    }
    out.push_str("</div>\n");
    for what in absent {
        missing(out, what);
    }

    out.push_str("<div class=\"grid charts\">\n");
    match &scene.trajectory {
        Some(traj) => {
            let angles = joint_angle_chart(
                &format!("{}: joint angles", s.name),
                &traj.t,
                &traj.q,
                limits.map(|l| &l.position),
            )?;
            let file = format!("{prefix}-joint-angles.png");
            figure(
                out,
                &file,
                &angles,
                &format!("{}: joint angles over time", s.name),
                "Joint angles over time; dashed red: position limits (when near the data).",
            );
            files.push((file, angles));
            let speeds = joint_speed_chart(
                &format!("{}: joint speeds", s.name),
                &traj.t,
                &traj.qd,
                limits.map(|l| &l.speed),
            )?;
            let file = format!("{prefix}-joint-speeds.png");
            figure(
                out,
                &file,
                &speeds,
                &format!("{}: joint speeds over time", s.name),
                "Joint speeds over time; dashed red: ± the speed limits.",
            );
            files.push((file, speeds));
        }
        None => missing(out, "Trajectory (joint angle and speed charts)"),
    }
    if scene.timings.is_empty() {
        out.push_str("</div>\n");
        missing(out, "Stage timings");
    } else {
        let chart = timing_chart(&format!("{}: stage timings", s.name), &scene.timings)?;
        let file = format!("{prefix}-timings.png");
        let kinds: Vec<&str> = [
            StageKind::Perception,
            StageKind::Planning,
            StageKind::Execution,
        ]
        .iter()
        .filter(|k| scene.timings.iter().any(|t| t.kind == **k))
        .map(|k| k.name())
        .collect();
        figure(
            out,
            &file,
            &chart,
            &format!("{}: stage timings", s.name),
            &format!("Time spent per stage ({}).", kinds.join(", ")),
        );
        files.push((file, chart));
        out.push_str("</div>\n");
    }
    out.push_str("</section>\n");
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_timeline_is_a_table_in_order_with_stops_marked_and_text_escaped() {
        let mut out = String::new();
        write_timeline(&mut out, &[]);
        assert!(out.is_empty(), "no table without events");
        let entry = |t: f64, event: &str, detail: &str| TimelineEntry {
            t,
            event: event.into(),
            detail: detail.into(),
        };
        write_timeline(
            &mut out,
            &[
                entry(0.5, "first seen", "obstacle 3 (unknown)"),
                entry(1.25, "stop", "frame 12: <path> blocked"),
                entry(2.0, "goal reached", ""),
            ],
        );
        assert!(out.contains("<h3>Stop–replan timeline</h3>"));
        let first = out.find("first seen").unwrap();
        let stop = out
            .find("<tr class=\"stop\"><td>1.25</td><td>stop</td>")
            .unwrap();
        let done = out.find("<tr class=\"done\"><td>2.00</td>").unwrap();
        assert!(first < stop && stop < done, "{out}");
        assert!(out.contains("&lt;path&gt; blocked"), "{out}");
    }

    #[test]
    fn slugs_are_file_safe() {
        assert_eq!(slug("Scene 1"), "scene-1");
        assert_eq!(slug("  ../x/../"), "x");
        assert_eq!(slug("ñ"), "scene");
        assert_eq!(slug("a__b"), "a-b");
    }

    #[test]
    fn html_is_escaped() {
        assert_eq!(
            escape_html("<a href=\"x\">'&'</a>"),
            "&lt;a href=&quot;x&quot;&gt;&#39;&amp;&#39;&lt;/a&gt;"
        );
    }
}
