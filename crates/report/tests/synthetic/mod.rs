//! Synthetic report input shared by the browser test and `examples/synthetic_report.rs`:
//! made-up but realistic pictures, a minimum-jerk trajectory, timings and a latency budget.

use evade_report::{
    Figure, GhostStyle, JointLimits, LatencyBudget, LatencyStage, PoseView, ReportPage, Rgb,
    RgbImage, SceneSection, SceneSummary, StageKind, TimingStage, TrajectoryData, compose_ghosts,
    ghost_poses,
};

const WIDTH: usize = 640;
const HEIGHT: usize = 480;

fn fill_rect(image: &mut RgbImage, x: i64, y: i64, w: i64, h: i64, color: Rgb) {
    for yy in y..y + h {
        for xx in x..x + w {
            image.set_pixel(xx, yy, color);
        }
    }
}

/// A thick line from `a` to `b`: discs of diameter `width` stamped along it.
fn thick_line(image: &mut RgbImage, a: (f64, f64), b: (f64, f64), width: f64, color: Rgb) {
    let r = width / 2.0;
    let steps = ((b.0 - a.0).hypot(b.1 - a.1)).ceil().max(1.0) as usize;
    for k in 0..=steps {
        let t = k as f64 / steps as f64;
        let (cx, cy) = (a.0 + t * (b.0 - a.0), a.1 + t * (b.1 - a.1));
        for yy in (cy - r).floor() as i64..=(cy + r).ceil() as i64 {
            for xx in (cx - r).floor() as i64..=(cx + r).ceil() as i64 {
                if (xx as f64 + 0.5 - cx).hypot(yy as f64 + 0.5 - cy) <= r {
                    image.set_pixel(xx, yy, color);
                }
            }
        }
    }
}

/// A fake cell: wall gradient, table, two boxes.
fn cell(seed: usize) -> RgbImage {
    let mut image = RgbImage::filled(WIDTH, HEIGHT, Rgb::WHITE);
    for y in 0..HEIGHT {
        let shade = (170 + y * 60 / HEIGHT) as u8;
        fill_rect(
            &mut image,
            0,
            y as i64,
            WIDTH as i64,
            1,
            Rgb([shade, shade, shade.saturating_add(10)]),
        );
    }
    fill_rect(&mut image, 40, 330, 560, 150, Rgb([150, 110, 70]));
    fill_rect(
        &mut image,
        120 + 30 * seed as i64,
        250,
        70,
        80,
        Rgb([200, 40, 40]),
    );
    fill_rect(&mut image, 430, 270, 60, 60, Rgb([40, 90, 200]));
    image
}

/// Draws a planar stand-in of the arm for joints `q` in `color`.
fn draw_arm(image: &mut RgbImage, q: &[f64; 6], color: Rgb) {
    let base = (320.0, 330.0);
    let lengths = [130.0, 110.0, 50.0];
    let widths = [16.0, 12.0, 9.0];
    let mut angle = -std::f64::consts::FRAC_PI_2;
    let mut p = base;
    for (i, (l, w)) in lengths.iter().zip(widths).enumerate() {
        angle += q[i + 1];
        let next = (p.0 + l * angle.cos(), p.1 + l * angle.sin());
        thick_line(image, p, next, w, color);
        thick_line(image, p, p, w + 6.0, color);
        p = next;
    }
}

/// A "render" of the cell with the arm at `q`, with its robot mask.
pub fn render(q: &[f64; 6]) -> Result<PoseView, String> {
    let background = cell(0);
    let mut image = background.clone();
    draw_arm(&mut image, q, Rgb([90, 90, 100]));
    let mut marker = background.clone();
    draw_arm(&mut marker, q, Rgb([255, 0, 255]));
    let mask = marker
        .data()
        .chunks(3)
        .zip(background.data().chunks(3))
        .map(|(a, b)| a != b)
        .collect();
    PoseView::new(image, mask).map_err(|e| e.to_string())
}

/// A minimum-jerk motion from `from` to `to` in `duration` seconds at 100 Hz.
pub fn trajectory(from: [f64; 6], to: [f64; 6], duration: f64) -> TrajectoryData {
    let n = (duration * 100.0) as usize + 1;
    let mut out = TrajectoryData::default();
    for i in 0..n {
        let t = duration * i as f64 / (n - 1) as f64;
        let tau = t / duration;
        let s = 10.0 * tau.powi(3) - 15.0 * tau.powi(4) + 6.0 * tau.powi(5);
        let sd = (30.0 * tau.powi(2) - 60.0 * tau.powi(3) + 30.0 * tau.powi(4)) / duration;
        out.t.push(t);
        out.q
            .push(std::array::from_fn(|j| from[j] + s * (to[j] - from[j])));
        out.qd.push(std::array::from_fn(|j| sd * (to[j] - from[j])));
    }
    out
}

fn overlay(camera: &RgbImage) -> RgbImage {
    let mut image = camera.clone();
    // Tint the "segmented" boxes and outline "fitted obstacles".
    for (x, y, w, h) in [(120, 250, 70, 80), (430, 270, 60, 60)] {
        for yy in y..y + h {
            for xx in x..x + w {
                image.blend_pixel(xx, yy, Rgb([255, 255, 0]), 0.45);
            }
        }
        let corners = [
            (x as f64 - 4.0, y as f64 - 4.0),
            ((x + w) as f64 + 4.0, y as f64 - 4.0),
            ((x + w) as f64 + 4.0, (y + h) as f64 + 4.0),
            (x as f64 - 4.0, (y + h) as f64 + 4.0),
        ];
        for k in 0..4 {
            thick_line(
                &mut image,
                corners[k],
                corners[(k + 1) % 4],
                3.0,
                Rgb([0, 200, 0]),
            );
        }
    }
    image
}

/// A page with `scenes` synthetic scenes (the last one replanned, with an extra figure).
pub fn page(scenes: usize) -> ReportPage {
    let starts = [
        [0.0, -0.6, 0.9, -0.3, 1.2, 0.0],
        [0.4, -1.1, 1.5, 0.2, -0.8, 0.5],
    ];
    let goals = [
        [1.2, 0.7, -0.9, 0.6, 0.3, -0.4],
        [-0.8, 0.6, -1.2, -0.4, 0.9, 1.1],
    ];
    let sections = (0..scenes)
        .map(|i| {
            let traj = trajectory(starts[i % 2], goals[i % 2], 3.0 + i as f64 * 0.5);
            let views: Vec<PoseView> = ghost_poses(&traj.q, 7)
                .iter()
                .map(|q| render(q).expect("synthetic render"))
                .collect();
            let ghosts = compose_ghosts(&views, &GhostStyle::default()).expect("compose");
            let camera = cell(i);
            let replanned = i + 1 == scenes && scenes > 1;
            let mut section = SceneSection::new(SceneSummary {
                name: format!("scene{}", i + 1),
                obstacles_known: 2,
                obstacles_unknown: usize::from(replanned),
                plan_us: 900 + 350 * i as u64,
                path_length_rad: 2.0 + 0.3 * i as f64,
                execution_s: traj.t.last().copied().unwrap_or(0.0),
                max_tracking_error_rad: 0.0012 * (i + 1) as f64,
                collisions: 0,
                executed: true,
                replanned,
                safe_stop: false,
            });
            section.description = format!(
                "Synthetic scene {} <with> characters that need escaping & more.",
                i + 1
            );
            section.overlay = Some(overlay(&camera));
            section.camera = Some(camera);
            section.ghosts = Some(ghosts);
            section.trajectory = Some(traj);
            section.timings = vec![
                TimingStage {
                    name: "capture".into(),
                    seconds: 0.004,
                    kind: StageKind::Perception,
                },
                TimingStage {
                    name: "segmentation".into(),
                    seconds: 0.021,
                    kind: StageKind::Perception,
                },
                TimingStage {
                    name: "obstacle fit".into(),
                    seconds: 0.0065,
                    kind: StageKind::Perception,
                },
                TimingStage {
                    name: "planning".into(),
                    seconds: 0.0009 + 0.00035 * i as f64,
                    kind: StageKind::Planning,
                },
                TimingStage {
                    name: "time param.".into(),
                    seconds: 0.0003,
                    kind: StageKind::Planning,
                },
                TimingStage {
                    name: "execution".into(),
                    seconds: 3.0 + i as f64 * 0.5,
                    kind: StageKind::Execution,
                },
            ];
            if replanned {
                section
                    .notes
                    .push("An obstacle appeared at t = 1.2 s; stopped and replanned.".into());
                section.extra_figures.push(Figure {
                    caption: "Camera frame when the new obstacle was seen".into(),
                    image: cell(i + 2),
                });
            }
            section
        })
        .collect();
    ReportPage {
        title: "evade demo — synthetic report".into(),
        subtitle: "UR3, simulated controller on loopback (synthetic test data)".into(),
        scenes: sections,
        latency: vec![
            LatencyBudget {
                name: "colour segmentation (no CNN)".into(),
                stages: vec![
                    LatencyStage {
                        name: "frame → obstacles".into(),
                        seconds: 0.0315,
                    },
                    LatencyStage {
                        name: "obstacles → plan".into(),
                        seconds: 0.0012,
                    },
                    LatencyStage {
                        name: "plan → first motion command".into(),
                        seconds: 0.0081,
                    },
                ],
                target_s: 0.2,
                note: "Synthetic numbers.".into(),
            },
            LatencyBudget {
                name: "with the CNN".into(),
                stages: vec![
                    LatencyStage {
                        name: "frame → obstacles".into(),
                        seconds: 0.2315,
                    },
                    LatencyStage {
                        name: "obstacles → plan".into(),
                        seconds: 0.0012,
                    },
                    LatencyStage {
                        name: "plan → first motion command".into(),
                        seconds: 0.0081,
                    },
                ],
                target_s: 0.2,
                note: "Synthetic numbers; over budget on purpose.".into(),
            },
        ],
        limits: Some(JointLimits {
            position: [[-2.0 * std::f64::consts::PI, 2.0 * std::f64::consts::PI]; 6],
            speed: [
                std::f64::consts::PI,
                std::f64::consts::PI,
                std::f64::consts::PI,
                2.0 * std::f64::consts::PI,
                2.0 * std::f64::consts::PI,
                2.0 * std::f64::consts::PI,
            ],
        }),
    }
}
