//! Where a run's observations go (`--record`, `--spawn`, `--connect`): the MCAP bag of
//! [`evade_live::record::Recorder`] and, with the cargo feature `rerun`, rerun recordings and
//! viewers ([`crate::rerun`]). [`Sinks`] starts what was asked and hands the loop one
//! [`Observer`] feeding them all ([`Observer::tee`]); each keeps its own queue.
//!
//! Built without the feature, a `.rrd` path, `--spawn` and `--connect` are refused before
//! anything starts, with a message saying how to build evade with it.

use std::path::{Path, PathBuf};

use anyhow::{Result, anyhow, bail};
use evade_geometry::RobotBody;
use evade_kinematics::Arm;
use evade_live::Clock;
use evade_live::record::{Observer, RecordOptions, RecordStats, Recorder};

/// What the recording flags ask for.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct Targets {
    /// A ROS 2 bag.
    pub mcap: Option<PathBuf>,
    /// A rerun recording (`.rrd`).
    pub rrd: Option<PathBuf>,
    /// Stream to a rerun viewer: `None`, or the viewer's URL (`None` inside: spawn one).
    pub viewer: Option<Option<String>>,
}

/// The message for a rerun flag in a build without the feature.
#[cfg(not(feature = "rerun"))]
fn no_rerun(flag: &str) -> anyhow::Error {
    anyhow!(
        "{flag}: this evade was built without rerun; build it with `cargo build --release --features rerun` \
         (or record a ROS 2 bag: --record FILE.mcap)"
    )
}

impl Targets {
    /// Nothing to record.
    pub fn is_empty(&self) -> bool {
        self.mcap.is_none() && self.rrd.is_none() && self.viewer.is_none()
    }

    /// The viewer flags: `--spawn`, `--connect ADDR` (loopback only).
    #[cfg_attr(not(feature = "rerun"), allow(unused_mut))]
    pub fn with_viewer(mut self, spawn: bool, connect: Option<&str>) -> Result<Targets> {
        match (spawn, connect) {
            (false, None) => {}
            (true, Some(_)) => bail!(
                "--spawn and --connect: give one (--spawn starts a viewer, --connect uses a running one)"
            ),
            #[cfg(feature = "rerun")]
            (true, None) => {
                crate::rerun::check_spawn()?;
                self.viewer = Some(None);
            }
            #[cfg(feature = "rerun")]
            (false, Some(addr)) => self.viewer = Some(Some(crate::rerun::connect_url(addr)?)),
            #[cfg(not(feature = "rerun"))]
            (true, None) => return Err(no_rerun("--spawn")),
            #[cfg(not(feature = "rerun"))]
            (false, Some(_)) => return Err(no_rerun("--connect")),
        }
        Ok(self)
    }

    /// `--record FILE`: `.mcap` a ROS 2 bag, `.rrd` a rerun recording.
    pub fn with_file(mut self, path: &Path) -> Result<Targets> {
        match path.extension().and_then(|e| e.to_str()) {
            Some("mcap") => self.mcap = Some(path.to_path_buf()),
            Some("rrd") => {
                #[cfg(not(feature = "rerun"))]
                return Err(no_rerun(&format!("--record {}", path.display())));
                #[cfg(feature = "rerun")]
                {
                    self.rrd = Some(path.to_path_buf());
                }
            }
            _ => bail!(
                "--record {}: the file name must end in .mcap (a ROS 2 bag, what --frames reads) or .rrd (a rerun recording)",
                path.display()
            ),
        }
        Ok(self)
    }

    /// `--record DIR` of `evade demo`: `DIR/NAME.mcap`, and `DIR/NAME.rrd` when built with rerun.
    pub fn in_dir(dir: &Path, name: &str) -> Targets {
        Targets {
            mcap: Some(dir.join(format!("{name}.mcap"))),
            rrd: cfg!(feature = "rerun").then(|| dir.join(format!("{name}.rrd"))),
            viewer: None,
        }
    }
}

/// What one rerun sink logged, or why it failed.
pub type RerunOutcome = std::result::Result<serde_json::Value, String>;

/// What the sinks wrote when finished.
#[derive(Debug, Default)]
pub struct Finished {
    /// The bag's statistics, or its error.
    pub mcap: Option<std::result::Result<RecordStats, String>>,
    /// Each rerun sink's statistics (JSON), or its error.
    pub rerun: Vec<RerunOutcome>,
}

impl Finished {
    /// The first error of any sink.
    pub fn error(&self) -> Option<&str> {
        self.mcap
            .as_ref()
            .and_then(|m| m.as_ref().err())
            .or_else(|| self.rerun.iter().find_map(|r| r.as_ref().err()))
            .map(String::as_str)
    }

    /// One line per sink for people (stderr).
    pub fn lines(&self) -> Vec<String> {
        let mut lines = Vec::new();
        match &self.mcap {
            Some(Ok(stats)) => lines.push(format!(
                "recorded {}: {} frames, {} joint states, {} trajectories, {} events ({} frames dropped, {} not written)",
                stats.path.display(),
                stats.frames,
                stats.joint_states,
                stats.trajectories,
                stats.events,
                stats.dropped_frames,
                stats.write_errors
            )),
            Some(Err(e)) => lines.push(format!("error: {e}")),
            None => {}
        }
        for r in &self.rerun {
            match r {
                Ok(v) => lines.push(format!(
                    "rerun: {}: {} frames, {} worlds, {} paths, {} events ({} frames dropped, {} not logged)",
                    v["target"].as_str().unwrap_or("?"),
                    v["frames"],
                    v["worlds"],
                    v["trajectories"],
                    v["events"],
                    v["dropped_frames"],
                    v["log_errors"]
                )),
                Err(e) => lines.push(format!("error: rerun: {e}")),
            }
        }
        lines
    }
}

/// The recordings of one run.
pub struct Sinks {
    mcap: Option<Recorder>,
    #[cfg(feature = "rerun")]
    rerun: Vec<crate::rerun::RerunSink>,
    observer: Option<Observer>,
    clock: Clock,
}

impl Sinks {
    /// Starts every recording `targets` asks for (files created now, a viewer spawned or
    /// connected now: what cannot be done fails here, before the run). `name` names the
    /// rerun recording; `arm` and `body` draw the robot in it.
    pub fn start(
        targets: &Targets,
        clock: Clock,
        name: &str,
        arm: &Arm,
        body: &RobotBody,
    ) -> Result<Sinks> {
        let mcap = targets
            .mcap
            .as_ref()
            .map(|path| Recorder::start(path, clock, RecordOptions::default()))
            .transpose()
            .map_err(|e| anyhow!("--record: {e}"))?;
        #[cfg(feature = "rerun")]
        let rerun = {
            use crate::rerun::{RerunSink, RerunTarget};
            let mut sinks = Vec::new();
            if let Some(path) = &targets.rrd {
                sinks.push(RerunSink::start(
                    &RerunTarget::File(path.clone()),
                    name,
                    arm,
                    body,
                )?);
            }
            match &targets.viewer {
                Some(None) => sinks.push(RerunSink::start(&RerunTarget::Spawn, name, arm, body)?),
                Some(Some(url)) => sinks.push(RerunSink::start(
                    &RerunTarget::Connect(url.clone()),
                    name,
                    arm,
                    body,
                )?),
                None => {}
            }
            sinks
        };
        #[cfg(not(feature = "rerun"))]
        let _ = (name, arm, body);
        #[cfg_attr(not(feature = "rerun"), allow(unused_mut))]
        let mut observers: Vec<&Observer> = mcap.iter().map(Recorder::observer).collect();
        #[cfg(feature = "rerun")]
        observers.extend(rerun.iter().map(crate::rerun::RerunSink::observer));
        let observer = Observer::tee(&observers);
        Ok(Sinks {
            mcap,
            #[cfg(feature = "rerun")]
            rerun,
            observer,
            clock,
        })
    }

    /// The observer to give the loop (`None` when nothing records).
    pub fn observer(&self) -> Option<&Observer> {
        self.observer.as_ref()
    }

    /// Records `error` as the run's `failed` ending (now).
    pub fn fail(&self, error: &str) {
        if let Some(o) = &self.observer {
            o.failed(self.clock.now(), error);
        }
    }

    /// Completes every recording (each whatever the others do).
    pub fn finish(self) -> Finished {
        let mcap = self.mcap.map(|r| r.finish().map_err(|e| e.to_string()));
        #[cfg(feature = "rerun")]
        let rerun = self
            .rerun
            .into_iter()
            .map(|s| {
                s.finish()
                    .map(|stats| serde_json::to_value(stats).unwrap_or_default())
                    .map_err(|e| format!("{e:#}"))
            })
            .collect();
        #[cfg(not(feature = "rerun"))]
        let rerun = Vec::new();
        Finished { mcap, rerun }
    }
}
