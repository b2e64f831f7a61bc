//! Latency accounting: every stage of every frame, on the loop's clock.
//!
//! A [`FrameTiming`] follows one frame from its capture stamp: when the frame thread had it
//! (`received`), perception done, world model updated (and the check world built), the
//! decision taken, and — on a conflict — the stop command written to the controller's
//! socket. All are seconds after the capture stamp, so each is "frame → that point".
//! [`LatencySummary`] gives p50 / p99 of each.

use serde::Serialize;

/// What the watcher decided on a frame.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Decision {
    /// No motion was executing: the frame only updated the world model.
    Idle,
    /// The rest of the path is certified free with the margin.
    Clear,
    /// It is not: a stop was sent.
    Stop,
}

/// One frame's way through the loop, seconds after its capture stamp.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct FrameTiming {
    /// The source's index.
    pub index: u64,
    /// Capture stamp, s (loop clock).
    pub stamp: f64,
    /// The frame thread had the frame.
    pub received: f64,
    /// Label-free perception done.
    pub perceived: f64,
    /// World model updated and the check world built.
    pub fused: f64,
    /// Decision taken.
    pub decided: f64,
    /// Stop command written (on a stop).
    pub stop_sent: Option<f64>,
    /// The decision.
    pub decision: Decision,
    /// Obstacles in the world model after this frame.
    pub obstacles: usize,
    /// The horizon `T` of the margin, s.
    pub horizon: f64,
}

/// p50 and p99 of a set of durations, s.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Percentiles {
    /// How many.
    pub n: usize,
    /// Median.
    pub p50: f64,
    /// 99th percentile (nearest rank).
    pub p99: f64,
    /// Largest.
    pub max: f64,
}

impl Percentiles {
    /// Of `values` (none: all zero).
    pub fn of(mut values: Vec<f64>) -> Percentiles {
        if values.is_empty() {
            return Percentiles {
                n: 0,
                p50: 0.0,
                p99: 0.0,
                max: 0.0,
            };
        }
        values.sort_by(f64::total_cmp);
        let rank = |p: f64| {
            let k = ((p * values.len() as f64).ceil() as usize).clamp(1, values.len());
            values[k - 1]
        };
        Percentiles {
            n: values.len(),
            p50: rank(0.5),
            p99: rank(0.99),
            max: values[values.len() - 1],
        }
    }
}

/// The latency budget of a run, stage by stage.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct LatencySummary {
    /// capture → frame thread (the source's own latency and the queue).
    pub to_received: Percentiles,
    /// frame thread → perception done.
    pub perception: Percentiles,
    /// perception → world model and check world.
    pub fusion: Percentiles,
    /// world → decision (the certified check of the rest of the path).
    pub check: Percentiles,
    /// capture → decision.
    pub frame_to_decision: Percentiles,
    /// capture → stop command written (stop frames only).
    pub frame_to_stop: Percentiles,
    /// capture → the CNN's fits in the world model's inbox.
    pub cnn: Percentiles,
}

impl LatencySummary {
    /// Of the frames' timings and the CNN results' ages.
    pub fn of(frames: &[FrameTiming], cnn_ages: &[f64]) -> LatencySummary {
        let col = |f: &dyn Fn(&FrameTiming) -> f64| Percentiles::of(frames.iter().map(f).collect());
        LatencySummary {
            to_received: col(&|t| t.received),
            perception: col(&|t| t.perceived - t.received),
            fusion: col(&|t| t.fused - t.perceived),
            check: col(&|t| t.decided - t.fused),
            frame_to_decision: col(&|t| t.decided),
            frame_to_stop: Percentiles::of(frames.iter().filter_map(|t| t.stop_sent).collect()),
            cnn: Percentiles::of(cnn_ages.to_vec()),
        }
    }

    /// One line per stage, milliseconds.
    pub fn lines(&self) -> Vec<String> {
        let row = |name: &str, p: &Percentiles| {
            format!(
                "{name:<34} n {:>5}  p50 {:>7.1} ms  p99 {:>7.1} ms  max {:>7.1} ms",
                p.n,
                p.p50 * 1e3,
                p.p99 * 1e3,
                p.max * 1e3
            )
        };
        vec![
            row("capture → frame thread", &self.to_received),
            row("perception (label-free)", &self.perception),
            row("world model + check world", &self.fusion),
            row("certified check of the rest", &self.check),
            row("frame → decision", &self.frame_to_decision),
            row("frame → stop command", &self.frame_to_stop),
            row("frame → CNN fits (async)", &self.cnn),
        ]
    }
}

/// The CPU model (`/proc/cpuinfo`'s `model name`), for figures.
pub fn cpu_model() -> String {
    std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|t| {
            t.lines()
                .find(|l| l.starts_with("model name"))
                .and_then(|l| l.split(':').nth(1))
                .map(|s| s.trim().to_string())
        })
        .unwrap_or_else(|| "unknown CPU".into())
        + &format!(
            ", {} threads",
            std::thread::available_parallelism().map_or(1, |n| n.get())
        )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn percentiles_by_nearest_rank() {
        let p = Percentiles::of((1..=100).map(f64::from).collect());
        assert_eq!((p.n, p.p50, p.p99, p.max), (100, 50.0, 99.0, 100.0));
        assert_eq!(Percentiles::of(vec![]).n, 0);
    }
}
