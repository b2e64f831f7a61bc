//! # evade-bag
//!
//! ROS 2 bags in and out, without a ROS install: MCAP files (the default rosbag2 storage since
//! Iron) read and written with the `mcap` crate, and the messages in them decoded and encoded by
//! a hand-written plain-CDR (XCDR1, either byte order) codec.
//!
//! - Reading: [`Bag::open`] makes one streaming pass over the file (a `Read`er, never the whole
//!   file in memory: memory is bounded by the largest chunk) to index the colour and depth
//!   images (their stamps, sizes and encodings), and to collect the camera info,
//!   `/tf_static` and `/tf` and `/joint_states`. It pairs colour and depth by stamp (within
//!   half a frame period by default) and checks everything a frame needs up front, so a bad
//!   bag fails at open with an error naming the topic and the message index. [`Bag::frame`]
//!   decodes one frame; [`BagSource`] plays them all as an
//!   [`evade_camera::FrameSource`] at the recorded speed or as fast as possible, with the
//!   camera pose (tf chained from the image's optical frame to the robot base frame through
//!   intermediate frames) and the arm's joints interpolated at each image's stamp.
//!   [`bag_info`] lists topics, types, counts and rates.
//! - Writing: [`BagWriter`] (any topic, CDR with its `ros2msg` schema or JSON with a JSON
//!   Schema) and [`BagRecorder`] (a run: frames, joint states and evade's own topics,
//!   obstacles per frame, trajectories and [`RunEvent`]s — first sightings, plans, stops with
//!   the frame that decided them, rest, replans, the goal, give-ups, failures — see
//!   [`schema`]). Files are written to a hidden temporary and renamed into place when
//!   finished, so a file under its name is complete. The live loop's recorder
//!   (`evade_live::record`, `evade run --record`) writes through [`BagRecorder`];
//!   [`json_messages`] reads evade's topics back (JSON or `std_msgs/msg/String`). The files
//!   carry rosbag2's `ros2` profile, `ros2msg` schemas and channel metadata, for Foxglove
//!   and `ros2 bag info`; PyPI `rosbags` reads them (tested) when evade's topics are
//!   `std_msgs/msg/String` ([`EvadeEncoding::RosString`]: rosbags does not read `jsonschema`
//!   channels).
//! - A camera pose on `/tf_static` that looks along the base frame's axes reads back exactly
//!   ([`tf::pose_of`]), so a recorded frame of such a camera back-projects bit for bit on
//!   replay.
//!
//! Messages: `sensor_msgs/msg/Image` (colour `rgb8`, `bgr8`, `rgba8`, `bgra8`; depth `16UC1`
//! millimetres or `32FC1` metres, registered to the colour image), `sensor_msgs/msg/CameraInfo`
//! (plumb bob, or no distortion), `tf2_msgs/msg/TFMessage`, `sensor_msgs/msg/JointState` (the
//! six UR joint names in any order, optionally prefixed as by ur_robot_driver's `tf_prefix`).
//! Topics default to the RealSense ROS 2 wrapper's names ([`TopicSelection`]).
//!
//! Chunks may be uncompressed or zstd-compressed (what `ros2 bag record -s mcap` writes by
//! default; `mcap` is built with its `zstd` feature only). What it is not: no ROS node or DDS
//! participant (it reads and writes files), no lz4 chunks (refused with a message saying how to
//! convert the bag), no `compressed` image transport, no unregistered depth.
//!
//! Why the CDR codec is hand-written: evade reads and writes five message types, the reader
//! must name the field a short or corrupt payload breaks at (a bad bag is refused at open,
//! naming topic, message index and field), and image data should be a slice borrowed from the
//! chunk, not a copy. [`cdr::CdrReader`] does that in about 200 lines and is fuzzed. A
//! serde-based CDR crate (`cdr`, last released 2021; RustDDS's `cdr-encoding`, maintained)
//! would need serde types for each message; a ROS client crate (`r2r`) needs a ROS install.
//!
//! ```
//! use evade_bag::{Bag, BagOptions, BagRecorder, RecorderOptions};
//! use evade_camera::{RenderOptions, TimedFrame, scenario};
//! let dir = std::env::temp_dir().join(format!("evade-bag-doc-{}", std::process::id()));
//! let path = dir.join("run.mcap");
//! let scene = scenario::validation_2();
//! let q = scene.start.unwrap();
//! let camera = scenario::default_camera(true).half().half();
//! let (frame, _) = scenario::render_scene("v2", None, &scene, &q, &camera, &RenderOptions::exact());
//! let mut rec = BagRecorder::create(&path, RecorderOptions::default()).unwrap();
//! rec.record_frame(&TimedFrame { index: 0, stamp: 100.0, joints: Some(q), frame: frame.clone() }).unwrap();
//! rec.finish().unwrap();
//! let bag = Bag::open(&path, &BagOptions::default()).unwrap();
//! let read = bag.frame(0).unwrap();
//! assert_eq!(read.frame.color, frame.color);
//! assert_eq!(read.joints, Some(q));
//! std::fs::remove_dir_all(&dir).unwrap();
//! ```

#![deny(missing_docs)]

pub mod cdr;
pub mod convert;
pub mod msgs;
mod read;
pub mod schema;
pub mod tf;
mod write;

use std::path::PathBuf;

pub use read::{
    Bag, BagFrame, BagInfo, BagOptions, BagSource, JsonMessage, Playback, TopicInfo, bag_info,
    json_messages,
};
pub use write::{
    BagRecorder, BagWriter, CameraTf, ChunkCompression, EvadeEncoding, RecorderOptions, RunEvent,
    RunEventKind,
};

pub use evade_kinematics::UR_JOINT_NAMES;

/// The robot base frame of evade: ur_description's `base` (the controller's base frame;
/// `base_link` is the same origin turned by π about z).
pub const DEFAULT_BASE_FRAME: &str = "base";

/// The RealSense wrapper's colour optical frame.
pub const DEFAULT_CAMERA_FRAME: &str = "camera_color_optical_frame";

/// Topic names of a bag as written (and, for reading, the first candidates; see
/// [`TopicSelection`]).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Topics {
    /// Colour images.
    pub color: String,
    /// Depth images registered to the colour images.
    pub depth: String,
    /// Colour camera info.
    pub camera_info: String,
    /// Joint states of the arm.
    pub joint_states: String,
    /// Dynamic transforms.
    pub tf: String,
    /// Static transforms.
    pub tf_static: String,
}

impl Default for Topics {
    /// The RealSense ROS 2 wrapper's names (with `align_depth.enable:=true`).
    fn default() -> Self {
        Topics {
            color: "/camera/color/image_raw".into(),
            depth: "/camera/aligned_depth_to_color/image_raw".into(),
            camera_info: "/camera/color/camera_info".into(),
            joint_states: "/joint_states".into(),
            tf: "/tf".into(),
            tf_static: "/tf_static".into(),
        }
    }
}

/// Which topics to read: an explicit name, or `None` for the first of the defaults the bag
/// has (the RealSense wrapper's names, with and without the `/camera/camera` namespace of its
/// 4.x releases; the depth aligned to colour before the raw depth).
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct TopicSelection {
    /// Colour images.
    pub color: Option<String>,
    /// Registered depth images.
    pub depth: Option<String>,
    /// Camera info (default: `camera_info` beside the colour topic).
    pub camera_info: Option<String>,
    /// Joint states (default `/joint_states`).
    pub joint_states: Option<String>,
}

/// Colour topics tried in order when none is given.
pub const DEFAULT_COLOR_TOPICS: [&str; 2] =
    ["/camera/color/image_raw", "/camera/camera/color/image_raw"];
/// Depth topics tried in order when none is given.
pub const DEFAULT_DEPTH_TOPICS: [&str; 4] = [
    "/camera/aligned_depth_to_color/image_raw",
    "/camera/camera/aligned_depth_to_color/image_raw",
    "/camera/depth/image_rect_raw",
    "/camera/camera/depth/image_rect_raw",
];

/// Errors of this crate.
#[derive(Debug, thiserror::Error)]
pub enum BagError {
    /// The file could not be read or written.
    #[error("{}: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The OS error.
        source: std::io::Error,
    },
    /// The MCAP container is broken (truncated, bad magic, bad CRC, compressed…).
    #[error("{}: {message}", path.display())]
    Mcap {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
    /// One message is wrong: undecodable, unsupported, out of order.
    #[error("{}: topic {topic} message {index}: {message}", path.display())]
    Message {
        /// The file.
        path: PathBuf,
        /// The topic.
        topic: String,
        /// Index of the message on its topic (0 = first).
        index: u64,
        /// What is wrong.
        message: String,
    },
    /// A needed topic is not in the bag.
    #[error("{}: {message}", path.display())]
    MissingTopic {
        /// The file.
        path: PathBuf,
        /// Which topic and which topics the bag has.
        message: String,
    },
    /// The bag cannot give what was asked (no frame at that time, no transform to the base…).
    #[error("{}: {message}", path.display())]
    Content {
        /// The file.
        path: PathBuf,
        /// What is missing.
        message: String,
    },
    /// A bad argument or a value that cannot be written.
    #[error("{0}")]
    Invalid(String),
}

/// Fuzz entry point: decodes arbitrary bytes as every message type this crate reads (evade's
/// JSON-in-String topics too), and converts the images and camera info; never panics.
pub fn fuzz_cdr(data: &[u8]) {
    if let Ok(img) = msgs::Image::decode(data) {
        let _ = convert::color_from_msg(&img);
        let _ = convert::depth_from_msg(&img);
    }
    let _ = msgs::Image::decode_header(data);
    if let Ok(info) = msgs::CameraInfoMsg::decode(data) {
        let _ = convert::camera_from_msg(&info, evade_kinematics::Pose::IDENTITY);
    }
    if let Ok(tfs) = msgs::decode_tf_message(data) {
        for t in tfs {
            let _ = tf::pose_of(t.translation, t.rotation);
        }
    }
    let _ = msgs::JointStateMsg::decode(data);
    // evade's topics as `std_msgs/msg/String` JSON ([`json_messages`]).
    if let Ok(text) = msgs::decode_string(data) {
        let _ = serde_json::from_str::<serde_json::Value>(&text);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The fuzz entry never panics on cut or corrupted versions of real messages.
    #[test]
    fn fuzz_entry_survives_cut_and_flipped_messages() {
        let camera = evade_camera::scenario::default_camera(true);
        let header = msgs::Header {
            stamp: 1.0,
            frame_id: "camera_color_optical_frame".into(),
        };
        let info = convert::msg_from_camera(&camera, header.clone()).encode();
        let data = [3u8; 24];
        let image = msgs::Image {
            header: header.clone(),
            height: 2,
            width: 4,
            encoding: "rgb8".into(),
            is_bigendian: false,
            step: 12,
            data: &data,
        }
        .encode();
        let tf = msgs::encode_tf_message(&[msgs::TransformStamped {
            header,
            child_frame_id: "c".into(),
            translation: [1.0, 2.0, 3.0],
            rotation: [0.0, 0.0, 0.0, 1.0],
        }]);
        for payload in [info, image, tf] {
            for n in 0..payload.len() {
                fuzz_cdr(&payload[..n]);
            }
            for i in 0..payload.len() {
                for bit in [0x01u8, 0x80, 0xff] {
                    let mut p = payload.clone();
                    p[i] ^= bit;
                    fuzz_cdr(&p);
                }
            }
        }
    }
}
