//! A sequence of frame directories as a [`FrameSource`]: a recording, played back.
//!
//! The frames are the sub-directories of one directory that hold a `camera.json`, in name
//! order. Each frame's stamp is its `camera.json` `stamp` key (seconds on the recording's
//! clock, see FORMAT.md) or, without one, its position in the order at a given rate
//! (`index / rate_hz`); the `joints` key, where present, is the arm's joints at capture.
//! Stamps must increase: a frame whose stamp is not after the previous one is still handed
//! out (a recording may hold one), and the consumer drops it as out of order.
//!
//! Playback is as fast as the consumer reads, or **paced** on a clock: the first frame is due
//! when playback starts, each later one when its stamp's distance from the first has elapsed,
//! and the stamps handed out are shifted onto that clock (the recording's spacing is kept; a
//! frame is never re-stamped with its delivery time).

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use crate::frame::{Capture, parse_capture};
use crate::source::{FrameSource, SourceError, TimedFrame};
use crate::{CameraError, read_frame};

/// How a [`FrameSequence`] is played.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Playback {
    /// Every frame as soon as it is asked for, stamps as recorded.
    AsFast,
    /// In real time on a clock whose zero is `origin`: stamps are shifted so that the first
    /// frame's stamp is the time playback started on that clock.
    Paced {
        /// The clock's zero.
        origin: Instant,
    },
}

/// Frame directories played as a stream.
#[derive(Debug)]
pub struct FrameSequence {
    dir: PathBuf,
    frames: Vec<PathBuf>,
    rate_hz: f64,
    playback: Playback,
    next: usize,
    /// (first recorded stamp, loop-clock time of the first delivery), once started.
    offset: Option<(f64, f64)>,
}

impl FrameSequence {
    /// The frame directories under `dir` (or `dir` itself when it is one frame), with
    /// `rate_hz` for frames without a stamp.
    pub fn open(
        dir: &Path,
        rate_hz: f64,
        playback: Playback,
    ) -> Result<FrameSequence, CameraError> {
        if !(rate_hz.is_finite() && rate_hz > 0.0) {
            return Err(CameraError::InvalidArgument(format!(
                "frame rate {rate_hz} Hz: expected a positive number"
            )));
        }
        let frames = if dir.join("camera.json").is_file() {
            vec![dir.to_path_buf()]
        } else {
            let entries = std::fs::read_dir(dir).map_err(|source| CameraError::Io {
                path: dir.to_path_buf(),
                source,
            })?;
            let mut frames: Vec<PathBuf> = entries
                .filter_map(|e| e.ok().map(|e| e.path()))
                .filter(|p| p.join("camera.json").is_file())
                .collect();
            frames.sort();
            frames
        };
        if frames.is_empty() {
            return Err(CameraError::InvalidArgument(format!(
                "{}: no frame directory (with a camera.json) in it",
                dir.display()
            )));
        }
        Ok(FrameSequence {
            dir: dir.to_path_buf(),
            frames,
            rate_hz,
            playback,
            next: 0,
            offset: None,
        })
    }

    /// The frame directories, in playing order.
    pub fn frames(&self) -> &[PathBuf] {
        &self.frames
    }

    fn failed(&self, message: String) -> SourceError {
        SourceError::Failed {
            source_name: self.name(),
            message,
        }
    }
}

impl FrameSource for FrameSequence {
    fn name(&self) -> String {
        format!("frame sequence {}", self.dir.display())
    }

    fn period(&self) -> Option<f64> {
        Some(1.0 / self.rate_hz)
    }

    fn next_frame(&mut self, timeout: Duration) -> Result<Option<TimedFrame>, SourceError> {
        let Some(path) = self.frames.get(self.next).cloned() else {
            return Ok(None);
        };
        let camera_json = path.join("camera.json");
        let bytes = std::fs::read(&camera_json)
            .map_err(|e| self.failed(format!("{}: {e}", camera_json.display())))?;
        let capture: Capture = parse_capture(&bytes)
            .map_err(|e| self.failed(format!("{}: {e}", camera_json.display())))?;
        let recorded = capture.stamp.unwrap_or(self.next as f64 / self.rate_hz);
        let stamp = match self.playback {
            Playback::AsFast => recorded,
            Playback::Paced { origin } => {
                let now = origin.elapsed().as_secs_f64();
                let (first, start) = *self.offset.get_or_insert((recorded, now));
                let due = start + (recorded - first);
                let wait = due - now;
                if wait > timeout.as_secs_f64() {
                    std::thread::sleep(timeout);
                    return Err(SourceError::Timeout {
                        source_name: self.name(),
                        waited: timeout,
                    });
                }
                if wait > 0.0 {
                    std::thread::sleep(Duration::from_secs_f64(wait));
                }
                due
            }
        };
        let frame = read_frame(&path).map_err(|e| self.failed(e.to_string()))?;
        let index = self.next as u64;
        self.next += 1;
        Ok(Some(TimedFrame {
            index,
            stamp,
            joints: capture.joints,
            frame,
        }))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scenario::{default_camera, render_scene, validation_1};
    use crate::{RenderOptions, write_frame};

    fn recording(stamps: &[Option<f64>]) -> PathBuf {
        let dir = std::env::temp_dir().join(format!(
            "evade-sequence-{}-{}",
            std::process::id(),
            stamps.len()
        ));
        let _ = std::fs::remove_dir_all(&dir);
        let scene = validation_1();
        let mut camera = default_camera(true).half();
        camera = camera.half();
        let (frame, _) = render_scene(
            "seq",
            None,
            &scene,
            &scene.start.unwrap_or_default(),
            &camera,
            &RenderOptions::exact(),
        );
        for (i, stamp) in stamps.iter().enumerate() {
            let d = dir.join(format!("{i:04}"));
            write_frame(&d, &frame).unwrap();
            if let Some(t) = stamp {
                let path = d.join("camera.json");
                let text = std::fs::read_to_string(&path).unwrap();
                let text = text.trim_end().trim_end_matches('}').to_string()
                    + &format!(",\n  \"stamp\": {t},\n  \"joints\": [0, 0, 0, 0, 0, 0]\n}}\n");
                std::fs::write(&path, text).unwrap();
            }
        }
        dir
    }

    #[test]
    fn stamps_come_from_camera_json_or_the_order() {
        let dir = recording(&[Some(10.0), Some(10.5), None]);
        let mut seq = FrameSequence::open(&dir, 4.0, Playback::AsFast).unwrap();
        let t = Duration::from_millis(10);
        let a = seq.next_frame(t).unwrap().unwrap();
        let b = seq.next_frame(t).unwrap().unwrap();
        let c = seq.next_frame(t).unwrap().unwrap();
        assert_eq!((a.stamp, b.stamp, c.stamp), (10.0, 10.5, 0.5));
        assert_eq!(a.joints, Some([0.0; 6]));
        assert_eq!(c.joints, None);
        assert_eq!((a.index, c.index), (0, 2));
        assert!(seq.next_frame(t).unwrap().is_none());
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn paced_playback_keeps_the_spacing_on_the_clock() {
        let dir = recording(&[Some(3.0), Some(3.2)]);
        let origin = Instant::now();
        let mut seq = FrameSequence::open(&dir, 30.0, Playback::Paced { origin }).unwrap();
        let a = seq.next_frame(Duration::from_secs(1)).unwrap().unwrap();
        // Not due within 10 ms: a timeout, then the frame.
        assert!(matches!(
            seq.next_frame(Duration::from_millis(10)),
            Err(SourceError::Timeout { .. })
        ));
        let b = seq.next_frame(Duration::from_secs(1)).unwrap().unwrap();
        assert!((b.stamp - a.stamp - 0.2).abs() < 1e-9);
        assert!(origin.elapsed().as_secs_f64() >= b.stamp - 1e-3);
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn a_bad_stamp_is_an_error_naming_the_file() {
        let dir = recording(&[Some(1.0)]);
        let path = dir.join("0000/camera.json");
        let text = std::fs::read_to_string(&path)
            .unwrap()
            .replace("\"stamp\": 1", "\"stamp\": -1");
        std::fs::write(&path, text).unwrap();
        let mut seq = FrameSequence::open(&dir, 30.0, Playback::AsFast).unwrap();
        match seq.next_frame(Duration::from_millis(10)) {
            Err(SourceError::Failed { message, .. }) => {
                assert!(
                    message.contains("camera.json") && message.contains("stamp"),
                    "{message}"
                )
            }
            other => panic!("expected a failure, got {other:?}"),
        }
        let _ = std::fs::remove_dir_all(&dir);
    }
}
