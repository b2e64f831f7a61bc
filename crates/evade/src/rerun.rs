//! The rerun recording and live view (cargo feature `rerun`): a sink of the live loop's
//! observations ([`evade_live::record::Observation`]) beside the MCAP recorder, written to an
//! `.rrd` file (`--record run.rrd`) or streamed to a rerun viewer on loopback (`--spawn`,
//! `--connect ADDR`).
//!
//! Like [`evade_live::record::Recorder`] it is a thread (`rerun-record`) fed through a bounded
//! queue ([`Observer::queue`]): the loop never waits for it; when it falls behind, frames are
//! dropped and counted. It is not a second recorder format of the bag: nothing here is read
//! back by evade, and the MCAP recorder is unchanged by it.
//!
//! What is logged, on the timeline `capture_time` (loop-clock seconds: a frame at its capture
//! stamp, everything else when it happened), in the robot base frame `world` (z up):
//!
//! | entity | archetype | what |
//! | --- | --- | --- |
//! | `world/camera` | `Transform3D` | `base_from_camera` of each frame |
//! | `world/camera/image` | `Pinhole` | the colour grid's intrinsics (rerun puts pixel centres at +0.5, evade at integers: the principal point is shifted by half a pixel) |
//! | `world/camera/image/rgb`, `…/depth` | `Image`, `DepthImage` | each frame's colour and registered depth (an unregistered depth sensor gets its own `world/depth_camera`) |
//! | `world/cloud` | `Points3D` | the frame's depth back-projected into the base frame, averaged on a 1 cm voxel grid, coloured |
//! | `world/obstacles/{cylinders,boxes,spheres}` | `Cylinders3D`, `Boxes3D`, `Ellipsoids3D` | the world model after each frame, labelled with class, track id and speed |
//! | `world/obstacles/voxels/seen`, `…/unseen` | `Boxes3D` | voxel obstacles' cells on the frame's measured surface (solid), and those it cannot see (hidden behind a surface or without a reading: shadow volumes, remembered space; wireframe) |
//! | `world/robot` | `Ellipsoids3D` | the collision spheres of `RobotBody` at the frame's joints |
//! | `world/tcp/actual`, `world/tcp/planned/N` | `LineStrips3D` | the TCP trace of the RTDE samples so far, and of each path sent |
//! | `joints/actual/NAME`, `joints/planned/N/NAME` | `Scalars` | joint angles: RTDE samples (50 Hz), and each sent trajectory over its own time |
//! | `events` | `TextLog` | every timeline event (plan, first seen, stop, at rest, look, replan, plan failed, goal reached, gave up, failed) with its reason |
//!
//! The file is written to a hidden temporary beside its path and renamed when the recording
//! finishes, so a file under the asked name is complete.

use std::path::PathBuf;
use std::thread::JoinHandle;
use std::time::Duration;

use anyhow::{Context, Result, anyhow, bail};
use evade_camera::{Frame, TimedFrame};
use evade_geometry::RobotBody;
use evade_kinematics::{Arm, Joints, Pose};
use evade_live::record::{Observation, Observations, Observer};
use evade_live::{Ending, EventKind};
use evade_vision::memory::{DepthView, TrackedObstacle, Visibility};
use evade_vision::{ObstacleLabel, ShapeKind};
use glam::{DQuat, DVec3, EulerRot};
use re_sdk::{RecordingStream, RecordingStreamBuilder};
use re_sdk_types::archetypes::{
    Boxes3D, Cylinders3D, DepthImage, Ellipsoids3D, Image, LineStrips3D, Pinhole, Points3D,
    Scalars, TextLog, Transform3D, ViewCoordinates,
};
use re_sdk_types::components::{Color, FillMode};
use re_sdk_types::datatypes::Quaternion;
use serde::Serialize;

/// The rerun viewer version whose `.rrd` files this build writes (PyPI `rerun-sdk`).
pub const RERUN_VERSION: &str = "0.36.3";

/// The timeline every entity is logged on: loop-clock seconds.
pub const TIMELINE: &str = "capture_time";

/// Where a rerun recording goes.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum RerunTarget {
    /// An `.rrd` file.
    File(PathBuf),
    /// A viewer started now (`rerun` on PATH), on loopback.
    Spawn,
    /// A running viewer's gRPC proxy, `rerun+http://HOST:PORT/proxy` on loopback.
    Connect(String),
}

impl std::fmt::Display for RerunTarget {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            RerunTarget::File(p) => write!(f, "{}", p.display()),
            RerunTarget::Spawn => write!(f, "a spawned rerun viewer"),
            RerunTarget::Connect(url) => write!(f, "the rerun viewer at {url}"),
        }
    }
}

/// The viewer URL of `--connect ADDR`: `HOST:PORT` or a full `rerun+http://HOST:PORT/proxy`,
/// the host a loopback address (`127.x.x.x`, `::1`, `localhost`).
pub fn connect_url(addr: &str) -> Result<String> {
    let rest = addr
        .strip_prefix("rerun+http://")
        .or_else(|| addr.strip_prefix("http://"))
        .unwrap_or(addr);
    let authority = rest.split('/').next().unwrap_or("");
    let (host, port) = authority.rsplit_once(':').ok_or_else(|| {
        anyhow!("--connect {addr}: expected HOST:PORT or rerun+http://HOST:PORT/proxy")
    })?;
    let port: u16 = port
        .parse()
        .map_err(|_| anyhow!("--connect {addr}: `{port}` is not a port number"))?;
    let host_ip = host.trim_start_matches('[').trim_end_matches(']');
    let loopback = host_ip == "localhost"
        || host_ip
            .parse::<std::net::IpAddr>()
            .is_ok_and(|ip| ip.is_loopback());
    if !loopback {
        bail!(
            "--connect {addr}: only a viewer on this machine (loopback: 127.0.0.1, ::1, localhost)"
        );
    }
    Ok(format!("rerun+http://{host}:{port}/proxy"))
}

/// `--spawn` needs the viewer: checked with the flags, before anything starts.
pub fn check_spawn() -> Result<()> {
    if !on_path("rerun") {
        bail!(
            "--spawn: no `rerun` viewer on PATH; install it with `pip install rerun-sdk=={RERUN_VERSION}` \
             (or record to a file with --record run.rrd and open it later)"
        );
    }
    Ok(())
}

/// Whether an executable `name` is on PATH.
fn on_path(name: &str) -> bool {
    std::env::var_os("PATH").is_some_and(|paths| {
        std::env::split_paths(&paths).any(|dir| {
            let p = dir.join(name);
            p.is_file()
                && std::fs::metadata(&p).is_ok_and(|m| {
                    use std::os::unix::fs::PermissionsExt;
                    m.permissions().mode() & 0o111 != 0
                })
        })
    })
}

/// What a rerun recording logged.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct RerunStats {
    /// The `.rrd` file, or where it streamed to.
    pub target: String,
    /// Frames logged (images, pinhole, pose, cloud, robot).
    pub frames: u64,
    /// World models logged (obstacles).
    pub worlds: u64,
    /// Paths logged (joint series and TCP traces).
    pub trajectories: u64,
    /// Events logged.
    pub events: u64,
    /// RTDE samples logged as joint angles (one each 20 ms).
    pub joint_samples: u64,
    /// Frames dropped because the sink was behind.
    pub dropped_frames: u64,
    /// Other observations dropped because the queue was full.
    pub dropped_other: u64,
    /// Observations that could not be logged (the first error is in the log).
    pub log_errors: u64,
}

/// A rerun recording being made: the sink thread and the [`Observer`] that feeds it.
pub struct RerunSink {
    observer: Observer,
    thread: Option<JoinHandle<RerunStats>>,
    stream: RecordingStream,
    /// For a file: (temporary, final path).
    file: Option<(PathBuf, PathBuf)>,
    target: RerunTarget,
}

impl RerunSink {
    /// Starts a recording named `name` (the scene, the run) to `target`, drawing the arm with
    /// `arm` and `body`. A file's directory must exist; `--spawn` needs `rerun` on PATH;
    /// both are checked here, before the run.
    pub fn start(
        target: &RerunTarget,
        name: &str,
        arm: &Arm,
        body: &RobotBody,
    ) -> Result<RerunSink> {
        let builder = RecordingStreamBuilder::new("evade")
            .recording_name(name)
            .default_enabled(true);
        let mut file = None;
        let stream = match target {
            RerunTarget::File(path) => {
                let file_name = path
                    .file_name()
                    .ok_or_else(|| anyhow!("--record {}: no file name", path.display()))?;
                let tmp = path.with_file_name(format!(
                    ".{}.tmp-{}",
                    file_name.to_string_lossy(),
                    std::process::id()
                ));
                let stream = builder
                    .save(&tmp)
                    .with_context(|| format!("--record {}: cannot write", path.display()))?;
                file = Some((tmp, path.clone()));
                stream
            }
            RerunTarget::Spawn => {
                check_spawn()?;
                let options = re_sdk::SpawnOptions {
                    wait_for_bind: true,
                    // The viewer's gRPC server, like every server of evade, on loopback only.
                    extra_args: vec!["--bind".into(), "127.0.0.1".into()],
                    ..re_sdk::SpawnOptions::default()
                };
                builder
                    .spawn_opts(&options)
                    .context("--spawn: starting the rerun viewer")?
            }
            RerunTarget::Connect(url) => builder
                .connect_grpc_opts(url.clone())
                .with_context(|| format!("--connect {url}"))?,
        };
        stream.log_static("world", &ViewCoordinates::RIGHT_HAND_Z_UP())?;
        let (observer, rx) = Observer::queue(16, 4096);
        let logger = Logger {
            rec: stream.clone(),
            arm: arm.clone(),
            body: body.clone(),
            stats: RerunStats {
                target: target.to_string(),
                ..RerunStats::default()
            },
            last_frame: None,
            tcp_actual: Vec::new(),
            last_joint_log: f64::NEG_INFINITY,
            paths: 0,
            stopped_before: false,
        };
        let thread = std::thread::Builder::new()
            .name("rerun-record".into())
            .spawn(move || logger.run(&rx))
            .context("rerun recorder thread")?;
        Ok(RerunSink {
            observer,
            thread: Some(thread),
            stream,
            file,
            target: target.clone(),
        })
    }

    /// The observer to give the loop.
    pub fn observer(&self) -> &Observer {
        &self.observer
    }

    /// Logs what is queued, flushes the stream and, for a file, moves it to its path.
    pub fn finish(mut self) -> Result<RerunStats> {
        self.observer.close();
        let thread = self
            .thread
            .take()
            .ok_or_else(|| anyhow!("the rerun recorder was already finished"))?;
        let mut stats = thread
            .join()
            .map_err(|_| anyhow!("the rerun recorder thread panicked"))?;
        (stats.dropped_frames, stats.dropped_other) = self.observer.dropped();
        // A viewer that went away must not hold the run's end: streams get a bounded flush.
        let flushed = match &self.target {
            RerunTarget::File(_) => self.stream.flush_blocking(),
            _ => self.stream.flush_with_timeout(Duration::from_secs(5)),
        };
        flushed.with_context(|| format!("rerun: flushing to {}", self.target))?;
        // Dropping the last handle closes the file sink (its writer thread is joined).
        let stream = std::mem::replace(&mut self.stream, RecordingStream::disabled());
        drop(stream);
        if let Some((tmp, path)) = self.file.take() {
            std::fs::rename(&tmp, &path).with_context(|| {
                format!(
                    "--record {}: moving the finished recording into place",
                    path.display()
                )
            })?;
        }
        Ok(stats)
    }
}

impl Drop for RerunSink {
    fn drop(&mut self) {
        if let Some(thread) = self.thread.take() {
            // Not finished (an early return): stop the thread; the temporary stays behind
            // unrenamed, as the MCAP recorder's does on a crash.
            self.observer.close();
            let _ = thread.join();
        }
    }
}

/// The sink thread's state.
struct Logger {
    rec: RecordingStream,
    arm: Arm,
    body: RobotBody,
    stats: RerunStats,
    /// The last frame (for the visibility of the world model's voxels).
    last_frame: Option<(u64, Frame)>,
    /// TCP positions of the RTDE samples so far (1 mm apart at least).
    tcp_actual: Vec<[f32; 3]>,
    /// Stamp of the last joint sample logged as scalars.
    last_joint_log: f64,
    /// Paths sent so far.
    paths: u64,
    stopped_before: bool,
}

fn f3(v: DVec3) -> [f32; 3] {
    [v.x as f32, v.y as f32, v.z as f32]
}

fn quat(q: DQuat) -> Quaternion {
    Quaternion::from_xyzw([q.x as f32, q.y as f32, q.z as f32, q.w as f32])
}

/// Roll-pitch-yaw (`Rz(yaw)·Ry(pitch)·Rx(roll)`, the obstacles' convention) as a quaternion.
fn rpy_quat(rpy: [f64; 3]) -> Quaternion {
    quat(DQuat::from_euler(EulerRot::ZYX, rpy[2], rpy[1], rpy[0]))
}

fn pose_transform(pose: &Pose) -> Transform3D {
    Transform3D::from_translation_rotation(
        f3(pose.translation),
        quat(DQuat::from_mat3(&pose.rotation)),
    )
}

/// Colour of an obstacle class (the report's: obj1 orange, obj2 red, unknown grey-violet).
fn label_color(label: ObstacleLabel) -> Color {
    match label {
        ObstacleLabel::Obj1 => Color::from_rgb(255, 140, 0),
        ObstacleLabel::Obj2 => Color::from_rgb(200, 30, 30),
        ObstacleLabel::Unknown => Color::from_rgb(150, 110, 190),
    }
}

fn obstacle_label(t: &TrackedObstacle) -> String {
    if t.speed > 0.0 {
        format!("{} #{} {:.2} m/s", t.obstacle.label.name(), t.id, t.speed)
    } else {
        format!("{} #{}", t.obstacle.label.name(), t.id)
    }
}

/// The event's name in the log: a path sent after a stop is a replan.
fn event_name(kind: &EventKind, stopped_before: bool) -> &'static str {
    match kind {
        EventKind::FirstSeen { .. } => "first seen",
        EventKind::Sent { .. } if stopped_before => "replan",
        EventKind::Sent { .. } => "plan",
        EventKind::PlanFailed { .. } => "plan failed",
        EventKind::Stop { .. } => "stop",
        EventKind::AtRest { .. } => "at rest",
        EventKind::Look { .. } => "look",
        EventKind::GoalReached => "goal reached",
        EventKind::GaveUp { .. } => "gave up",
    }
}

fn event_level(kind: &EventKind) -> &'static str {
    match kind {
        EventKind::Stop { .. } | EventKind::PlanFailed { .. } => "WARN",
        EventKind::GaveUp { .. } => "ERROR",
        _ => "INFO",
    }
}

impl Logger {
    fn run(mut self, rx: &Observations) -> RerunStats {
        while let Some(observation) = rx.next() {
            if let Err(e) = self.log(observation) {
                if self.stats.log_errors == 0 {
                    tracing::error!("rerun recording: {e:#}");
                }
                self.stats.log_errors += 1;
            }
        }
        self.stats
    }

    fn at(&self, t: f64) {
        self.rec.set_duration_secs(TIMELINE, t);
    }

    fn log(&mut self, observation: Observation) -> Result<()> {
        match observation {
            Observation::Frame {
                frame,
                joint_samples,
            } => {
                self.log_joints(&joint_samples)?;
                self.log_frame(&frame)?;
                self.stats.frames += 1;
                self.last_frame = Some((frame.index, frame.frame));
            }
            Observation::Joints(samples) => self.log_joints(&samples)?,
            Observation::World {
                index,
                stamp,
                obstacles,
                ..
            } => {
                self.at(stamp);
                self.log_world(index, &obstacles)?;
                self.stats.worlds += 1;
            }
            Observation::Sent {
                t,
                trajectory,
                waypoints: _,
            } => {
                self.at(t);
                let n = self.paths;
                self.paths += 1;
                let tcp: Vec<[f32; 3]> = trajectory
                    .q
                    .iter()
                    .map(|q| f3(self.arm.fk(q).translation))
                    .collect();
                self.rec.log(
                    format!("world/tcp/planned/{n}"),
                    &LineStrips3D::new([tcp])
                        .with_radii([0.003])
                        .with_colors([Color::from_rgb(60, 160, 255)])
                        .with_labels([format!("path {n}")]),
                )?;
                // The joint series over the trajectory's own time from when it was sent, at
                // 50 Hz at most.
                let names = self.body.joint_names().clone();
                let mut last = f64::NEG_INFINITY;
                let end = trajectory.q.len().saturating_sub(1);
                for (i, (ts, q)) in trajectory.t.iter().zip(&trajectory.q).enumerate() {
                    if ts - last < 0.02 && i != end {
                        continue;
                    }
                    last = *ts;
                    self.at(t + ts);
                    for (name, v) in names.iter().zip(q) {
                        self.rec
                            .log(format!("joints/planned/{n}/{name}"), &Scalars::single(*v))?;
                    }
                }
                self.stats.trajectories += 1;
            }
            Observation::Event(e) => {
                self.at(e.t);
                let name = event_name(&e.kind, self.stopped_before);
                self.stopped_before |= matches!(e.kind, EventKind::Stop { .. });
                let detail = e.kind.detail();
                let text = if detail.is_empty() {
                    name.to_string()
                } else {
                    format!("{name}: {detail}")
                };
                self.rec.log(
                    "events",
                    &TextLog::new(text).with_level(event_level(&e.kind)),
                )?;
                self.stats.events += 1;
            }
            Observation::Ended { t, ending } => {
                // Reaching the goal and giving up are events of the timeline already.
                if let Ending::Failed(message) = ending {
                    self.at(t);
                    self.rec.log(
                        "events",
                        &TextLog::new(format!("failed: {message}")).with_level("ERROR"),
                    )?;
                    self.stats.events += 1;
                }
            }
        }
        Ok(())
    }

    /// RTDE samples: joint angles at 50 Hz, the TCP trace (logged with the next frame).
    fn log_joints(&mut self, samples: &[evade_live::history::JointSample]) -> Result<()> {
        let names = self.body.joint_names().clone();
        for s in samples {
            let p = f3(self.arm.fk(&s.q).translation);
            let moved = self.tcp_actual.last().is_none_or(|l| {
                let d: f32 = l.iter().zip(&p).map(|(a, b)| (a - b) * (a - b)).sum();
                d > 1e-6
            });
            if moved {
                self.tcp_actual.push(p);
            }
            if s.stamp - self.last_joint_log < 0.02 {
                continue;
            }
            self.last_joint_log = s.stamp;
            self.at(s.stamp);
            for (name, v) in names.iter().zip(&s.q) {
                self.rec
                    .log(format!("joints/actual/{name}"), &Scalars::single(*v))?;
            }
            self.stats.joint_samples += 1;
        }
        Ok(())
    }

    fn log_frame(&mut self, timed: &TimedFrame) -> Result<()> {
        let frame = &timed.frame;
        let cam = &frame.camera;
        self.at(timed.stamp);
        self.rec
            .log("world/camera", &pose_transform(&cam.base_from_camera))?;
        self.rec.log(
            "world/camera/image",
            &Pinhole::from_focal_length_and_resolution(
                [cam.fx as f32, cam.fy as f32],
                [cam.width as f32, cam.height as f32],
            )
            .with_principal_point([cam.cx as f32 + 0.5, cam.cy as f32 + 0.5])
            .with_image_plane_distance(0.3),
        )?;
        self.rec.log(
            "world/camera/image/rgb",
            &Image::from_rgb24(
                frame.color.data.clone(),
                [frame.color.width, frame.color.height],
            ),
        )?;
        let depth_bytes: Vec<u8> = frame
            .depth
            .data
            .iter()
            .flat_map(|d| d.to_le_bytes())
            .collect();
        let depth = DepthImage::from_gray16(depth_bytes, [frame.depth.width, frame.depth.height])
            .with_meter((1.0 / frame.depth.scale) as f32);
        match &cam.depth_sensor {
            None => self.rec.log("world/camera/image/depth", &depth)?,
            Some(ds) => {
                self.rec.log(
                    "world/depth_camera",
                    &pose_transform(&cam.base_from_depth()),
                )?;
                self.rec.log(
                    "world/depth_camera/image",
                    &Pinhole::from_focal_length_and_resolution(
                        [ds.fx as f32, ds.fy as f32],
                        [ds.width as f32, ds.height as f32],
                    )
                    .with_principal_point([ds.cx as f32 + 0.5, ds.cy as f32 + 0.5])
                    .with_image_plane_distance(0.3),
                )?;
                self.rec.log("world/depth_camera/image/depth", &depth)?;
            }
        }
        self.log_cloud(frame)?;
        if let Some(q) = &timed.joints {
            self.log_robot(q)?;
        }
        if self.tcp_actual.len() >= 2 {
            self.rec.log(
                "world/tcp/actual",
                &LineStrips3D::new([self.tcp_actual.clone()])
                    .with_radii([0.004])
                    .with_colors([Color::from_rgb(40, 200, 90)]),
            )?;
        }
        Ok(())
    }

    /// The frame's cloud in the base frame, averaged on a 1 cm grid.
    fn log_cloud(&self, frame: &Frame) -> Result<()> {
        let prepared = evade_vision::PreparedFrame::new(frame, None)?;
        let cloud = evade_vision::OrganisedCloud::from_depth_in_parent(
            &prepared.camera,
            prepared.rays.as_deref(),
            &prepared.depth,
            prepared.depth_scale,
            8.0,
            0,
            &prepared.base_from_camera,
        )?;
        let valid: Vec<u32> = (0..cloud.points.len() as u32)
            .filter(|&i| cloud.is_valid(i as usize))
            .collect();
        let voxels = evade_vision::downsample(
            &cloud.points,
            Some(prepared.rgb.as_slice()),
            Some(valid.as_slice()),
            0.01,
        );
        self.rec.log(
            "world/cloud",
            &Points3D::new(voxels.points.iter().map(|p| [p.x, p.y, p.z]))
                .with_colors(
                    voxels
                        .colors
                        .iter()
                        .map(|c| Color::from_rgb(c[0], c[1], c[2])),
                )
                .with_radii([0.004]),
        )?;
        Ok(())
    }

    /// The collision spheres at `q`, a colour per link.
    fn log_robot(&self, q: &Joints) -> Result<()> {
        const PALETTE: [[u8; 3]; 4] = [
            [70, 130, 180],
            [110, 160, 210],
            [90, 110, 150],
            [150, 180, 220],
        ];
        let spheres = self.body.spheres_at(q);
        self.rec.log(
            "world/robot",
            &Ellipsoids3D::from_centers_and_radii(
                spheres.iter().map(|s| f3(s.center)),
                spheres.iter().map(|s| s.radius as f32),
            )
            .with_colors(spheres.iter().map(|s| {
                let c = PALETTE[s.link % PALETTE.len()];
                Color::from_unmultiplied_rgba(c[0], c[1], c[2], 160)
            }))
            .with_fill_mode(FillMode::Solid),
        )?;
        Ok(())
    }

    /// The world model after frame `index`: each shape kind one entity (an empty batch clears
    /// what the previous frame had); voxel cells split by what this frame saw.
    fn log_world(&self, index: u64, obstacles: &[TrackedObstacle]) -> Result<()> {
        let of = |kind: ShapeKind| obstacles.iter().filter(move |t| t.obstacle.shape == kind);
        let cylinders: Vec<&TrackedObstacle> = of(ShapeKind::Cylinder).collect();
        self.rec.log(
            "world/obstacles/cylinders",
            &Cylinders3D::from_lengths_and_radii(
                cylinders
                    .iter()
                    .map(|t| t.obstacle.height.unwrap_or(0.0) as f32),
                cylinders
                    .iter()
                    .map(|t| t.obstacle.radius.unwrap_or(0.0) as f32),
            )
            .with_centers(
                cylinders
                    .iter()
                    .map(|t| t.obstacle.center.map(|v| v as f32)),
            )
            .with_quaternions(cylinders.iter().map(|t| rpy_quat(t.obstacle.rpy)))
            .with_colors(cylinders.iter().map(|t| label_color(t.obstacle.label)))
            .with_labels(cylinders.iter().map(|t| obstacle_label(t)))
            .with_fill_mode(FillMode::Solid),
        )?;
        let boxes: Vec<&TrackedObstacle> = of(ShapeKind::Box).collect();
        self.rec.log(
            "world/obstacles/boxes",
            &Boxes3D::from_centers_and_sizes(
                boxes.iter().map(|t| t.obstacle.center.map(|v| v as f32)),
                boxes
                    .iter()
                    .map(|t| t.obstacle.size.unwrap_or([0.0; 3]).map(|v| v as f32)),
            )
            .with_quaternions(boxes.iter().map(|t| rpy_quat(t.obstacle.rpy)))
            .with_colors(boxes.iter().map(|t| label_color(t.obstacle.label)))
            .with_labels(boxes.iter().map(|t| obstacle_label(t)))
            .with_fill_mode(FillMode::Solid),
        )?;
        let spheres: Vec<&TrackedObstacle> = of(ShapeKind::Sphere).collect();
        self.rec.log(
            "world/obstacles/spheres",
            &Ellipsoids3D::from_centers_and_radii(
                spheres.iter().map(|t| t.obstacle.center.map(|v| v as f32)),
                spheres
                    .iter()
                    .map(|t| t.obstacle.radius.unwrap_or(0.0) as f32),
            )
            .with_colors(spheres.iter().map(|t| label_color(t.obstacle.label)))
            .with_labels(spheres.iter().map(|t| obstacle_label(t)))
            .with_fill_mode(FillMode::Solid),
        )?;
        // Voxel cells: on this frame's measured surface or seen through (seen), or hidden
        // behind something nearer / without a reading (unseen: the shadow volumes and the
        // remembered space evade keeps as occupied).
        let view = self
            .last_frame
            .as_ref()
            .filter(|(i, _)| *i == index)
            .map(|(_, f)| DepthView::new(f));
        let (mut seen, mut unseen) = (Vec::new(), Vec::new());
        for t in of(ShapeKind::Voxels) {
            let (Some(size), Some(centers)) = (t.obstacle.voxel_size, &t.obstacle.centers) else {
                continue;
            };
            for c in centers {
                let visibility = view.as_ref().map_or(Visibility::Unknown, |v| {
                    v.visibility(DVec3::from_array(*c), size)
                });
                let cell = (c.map(|v| v as f32), size as f32);
                match visibility {
                    Visibility::Surface | Visibility::Free => seen.push(cell),
                    Visibility::Hidden | Visibility::Unknown => unseen.push(cell),
                }
            }
        }
        let cells = |cells: &[([f32; 3], f32)], color: Color, fill: FillMode| {
            Boxes3D::from_centers_and_sizes(
                cells.iter().map(|c| c.0),
                cells.iter().map(|c| [c.1; 3]),
            )
            .with_colors([color])
            .with_fill_mode(fill)
        };
        self.rec.log(
            "world/obstacles/voxels/seen",
            &cells(&seen, Color::from_rgb(150, 110, 190), FillMode::Solid),
        )?;
        self.rec.log(
            "world/obstacles/voxels/unseen",
            &cells(
                &unseen,
                Color::from_unmultiplied_rgba(120, 120, 120, 120),
                FillMode::MajorWireframe,
            ),
        )?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn connect_accepts_loopback_only() {
        assert_eq!(
            connect_url("127.0.0.1:9876").unwrap(),
            "rerun+http://127.0.0.1:9876/proxy"
        );
        assert_eq!(
            connect_url("rerun+http://localhost:9000/proxy").unwrap(),
            "rerun+http://localhost:9000/proxy"
        );
        assert_eq!(
            connect_url("[::1]:9876").unwrap(),
            "rerun+http://[::1]:9876/proxy"
        );
        let e = connect_url("192.168.1.5:9876").unwrap_err().to_string();
        assert!(e.contains("loopback"), "{e}");
        let e = connect_url("127.0.0.1").unwrap_err().to_string();
        assert!(e.contains("HOST:PORT"), "{e}");
        let e = connect_url("127.0.0.1:http").unwrap_err().to_string();
        assert!(e.contains("not a port"), "{e}");
    }

    /// Roll-pitch-yaw is `Rz(yaw)·Ry(pitch)·Rx(roll)`: a yaw of 90° turns x onto y.
    #[test]
    fn rpy_is_z_y_x() {
        let q = rpy_quat([0.0, 0.0, std::f64::consts::FRAC_PI_2]).xyzw();
        let q = DQuat::from_xyzw(q[0].into(), q[1].into(), q[2].into(), q[3].into());
        assert!((q * DVec3::X - DVec3::Y).length() < 1e-6);
        let q = rpy_quat([std::f64::consts::FRAC_PI_2, 0.0, 0.0]).xyzw();
        let q = DQuat::from_xyzw(q[0].into(), q[1].into(), q[2].into(), q[3].into());
        assert!((q * DVec3::Y - DVec3::Z).length() < 1e-6);
    }
}
