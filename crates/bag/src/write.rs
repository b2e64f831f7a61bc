//! Writing bags: [`BagWriter`] (any topic: CDR messages with their `ros2msg` schema, JSON
//! messages with a JSON Schema) and [`BagRecorder`] (what a run saw and did: frames, joint
//! states, and evade's own topics). Files are written to a temporary sibling and renamed into
//! place by `finish`, so a bag on disk is always complete; one dropped unfinished is removed.

use std::collections::{BTreeMap, HashMap};
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

use evade_camera::TimedFrame;
use evade_kinematics::{Joints, Pose};
use serde::Serialize;

use crate::convert::{depth_mm_bytes, msg_from_camera};
use crate::msgs::{
    self, CAMERA_INFO_TYPE, Header, IMAGE_TYPE, Image, JOINT_STATE_TYPE, JointStateMsg, TF_TYPE,
    TransformStamped, seconds_to_nanos,
};
use crate::schema;
use crate::tf::parts_of;
use crate::{BagError, Topics, UR_JOINT_NAMES};

/// Writes an MCAP file of ROS 2 (CDR) and JSON messages.
pub struct BagWriter {
    writer: Option<mcap::Writer<BufWriter<File>>>,
    path: PathBuf,
    temp: PathBuf,
    schemas: HashMap<String, u16>,
    channels: HashMap<String, u16>,
    sequence: HashMap<u16, u32>,
}

/// How a [`BagWriter`] stores its chunks.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum ChunkCompression {
    /// Uncompressed chunks (the default: images do not compress much, and it is fastest).
    #[default]
    None,
    /// zstd-compressed chunks, as `ros2 bag record -s mcap` writes by default.
    Zstd,
}

impl BagWriter {
    /// Starts a bag at `path` (written to a temporary sibling until [`BagWriter::finish`]).
    pub fn create(path: &Path) -> Result<BagWriter, BagError> {
        BagWriter::create_with(path, ChunkCompression::None)
    }

    /// [`BagWriter::create`] with a chunk compression.
    pub fn create_with(path: &Path, compression: ChunkCompression) -> Result<BagWriter, BagError> {
        let io = |source| BagError::Io {
            path: path.to_path_buf(),
            source,
        };
        let name = path
            .file_name()
            .ok_or_else(|| BagError::Invalid(format!("{} has no file name", path.display())))?
            .to_string_lossy()
            .into_owned();
        let parent = match path.parent() {
            Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
            _ => PathBuf::from("."),
        };
        std::fs::create_dir_all(&parent).map_err(io)?;
        let temp = parent.join(format!(".{name}.tmp-{}", std::process::id()));
        let file = File::create(&temp).map_err(|source| BagError::Io {
            path: temp.clone(),
            source,
        })?;
        let writer = mcap::WriteOptions::new()
            .compression(match compression {
                ChunkCompression::None => None,
                ChunkCompression::Zstd => Some(mcap::Compression::Zstd),
            })
            .profile("ros2")
            .library(concat!("evade-bag ", env!("CARGO_PKG_VERSION")))
            .create(BufWriter::with_capacity(1 << 20, file))
            .map_err(|e| BagError::Mcap {
                path: temp.clone(),
                message: e.to_string(),
            })?;
        Ok(BagWriter {
            writer: Some(writer),
            path: path.to_path_buf(),
            temp,
            schemas: HashMap::new(),
            channels: HashMap::new(),
            sequence: HashMap::new(),
        })
    }

    fn mcap_error(&self, e: mcap::McapError) -> BagError {
        BagError::Mcap {
            path: self.temp.clone(),
            message: e.to_string(),
        }
    }

    fn channel(
        &mut self,
        topic: &str,
        schema_name: &str,
        schema_encoding: &str,
        schema_data: &str,
        message_encoding: &str,
    ) -> Result<u16, BagError> {
        if let Some(&id) = self.channels.get(topic) {
            return Ok(id);
        }
        let writer = self
            .writer
            .as_mut()
            .ok_or_else(|| BagError::Invalid("bag writer already finished".into()))?;
        let schema_id = match self.schemas.get(schema_name) {
            Some(&id) => id,
            None => {
                let id = writer
                    .add_schema(schema_name, schema_encoding, schema_data.as_bytes())
                    .map_err(|e| BagError::Mcap {
                        path: self.temp.clone(),
                        message: e.to_string(),
                    })?;
                self.schemas.insert(schema_name.to_string(), id);
                id
            }
        };
        let mut metadata = BTreeMap::new();
        if message_encoding == "cdr" {
            // What rosbag2 puts on every channel (`ros2 bag info` shows it).
            metadata.insert("offered_qos_profiles".to_string(), String::new());
        }
        let id = writer
            .add_channel(schema_id, topic, message_encoding, &metadata)
            .map_err(|e| BagError::Mcap {
                path: self.temp.clone(),
                message: e.to_string(),
            })?;
        self.channels.insert(topic.to_string(), id);
        Ok(id)
    }

    fn write_raw(&mut self, channel_id: u16, stamp: f64, data: &[u8]) -> Result<(), BagError> {
        let seq = self.sequence.entry(channel_id).or_insert(0);
        *seq += 1;
        let header = mcap::records::MessageHeader {
            channel_id,
            sequence: *seq,
            log_time: seconds_to_nanos(stamp),
            publish_time: seconds_to_nanos(stamp),
        };
        let result = match self.writer.as_mut() {
            Some(w) => w.write_to_known_channel(&header, data),
            None => return Err(BagError::Invalid("bag writer already finished".into())),
        };
        result.map_err(|e| self.mcap_error(e))
    }

    /// Writes a CDR payload of a ROS 2 type this crate has the schema of
    /// ([`msgs::ros2msg_schema`]), logged at `stamp` seconds.
    pub fn write_cdr(
        &mut self,
        topic: &str,
        type_name: &str,
        stamp: f64,
        payload: &[u8],
    ) -> Result<(), BagError> {
        let schema = msgs::ros2msg_schema(type_name)
            .ok_or_else(|| BagError::Invalid(format!("no ros2msg schema for `{type_name}`")))?;
        let id = self.channel(topic, type_name, "ros2msg", &schema, "cdr")?;
        self.write_raw(id, stamp, payload)
    }

    /// Writes a JSON message whose schema is `json_schema` (JSON Schema text), logged at
    /// `stamp` seconds.
    pub fn write_json<T: Serialize + ?Sized>(
        &mut self,
        topic: &str,
        schema_name: &str,
        json_schema: &str,
        stamp: f64,
        value: &T,
    ) -> Result<(), BagError> {
        let bytes = serde_json::to_vec(value)
            .map_err(|e| BagError::Invalid(format!("{topic}: cannot serialise: {e}")))?;
        let id = self.channel(topic, schema_name, "jsonschema", json_schema, "json")?;
        self.write_raw(id, stamp, &bytes)
    }

    /// Writes a value as JSON text in a `std_msgs/msg/String` (CDR), which every ROS 2 tool
    /// reads and `ros2 bag play` publishes, logged at `stamp` seconds.
    pub fn write_json_string<T: Serialize + ?Sized>(
        &mut self,
        topic: &str,
        stamp: f64,
        value: &T,
    ) -> Result<(), BagError> {
        let text = serde_json::to_string(value)
            .map_err(|e| BagError::Invalid(format!("{topic}: cannot serialise: {e}")))?;
        self.write_cdr(topic, msgs::STRING_TYPE, stamp, &msgs::encode_string(&text))
    }

    /// Completes the file (summary, indexes) and moves it to its path.
    pub fn finish(mut self) -> Result<(), BagError> {
        let Some(mut writer) = self.writer.take() else {
            return Ok(());
        };
        writer.finish().map_err(|e| self.mcap_error(e))?;
        let buf = writer.into_inner();
        let file = buf.into_inner().map_err(|e| BagError::Io {
            path: self.temp.clone(),
            source: e.into_error(),
        })?;
        file.sync_all().map_err(|source| BagError::Io {
            path: self.temp.clone(),
            source,
        })?;
        drop(file);
        std::fs::rename(&self.temp, &self.path).map_err(|source| BagError::Io {
            path: self.path.clone(),
            source,
        })
    }
}

impl Drop for BagWriter {
    fn drop(&mut self) {
        if let Some(writer) = self.writer.take() {
            drop(writer);
            // Unfinished: nothing half-written stays behind (best effort).
            let _ = std::fs::remove_file(&self.temp);
        }
    }
}

/// How the camera's pose is recorded.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum CameraTf {
    /// Once on `/tf_static` (a fixed camera; a later change of pose is written there again).
    Static,
    /// On `/tf` with every frame (a camera that moves between frames, e.g. simulated datasets).
    PerFrame,
}

/// What [`BagRecorder`] names things.
#[derive(Clone, Debug)]
pub struct RecorderOptions {
    /// Topic names (the RealSense wrapper's by default).
    pub topics: Topics,
    /// The robot base frame (`base`, the UR controller's base frame in ur_description).
    pub base_frame: String,
    /// The colour camera's optical frame.
    pub camera_frame: String,
    /// How the camera pose is written.
    pub camera_tf: CameraTf,
    /// How evade's own topics are encoded.
    pub evade_topics: EvadeEncoding,
}

/// The encoding of evade's own topics (obstacles, trajectories, events).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum EvadeEncoding {
    /// MCAP `json` messages with their JSON Schema (Foxglove shows the fields; rosbags and
    /// rosbag2 playback do not know the `json` encoding).
    Json,
    /// The same JSON text in a `std_msgs/msg/String` (CDR): every ROS 2 tool reads it, and
    /// `ros2 bag play` publishes it; the schema is the documented one of [`crate::schema`].
    RosString,
}

impl Default for RecorderOptions {
    fn default() -> Self {
        RecorderOptions {
            topics: Topics::default(),
            base_frame: crate::DEFAULT_BASE_FRAME.into(),
            camera_frame: crate::DEFAULT_CAMERA_FRAME.into(),
            camera_tf: CameraTf::Static,
            evade_topics: EvadeEncoding::Json,
        }
    }
}

/// Kinds of [`RunEvent`] (what the live loop decided or saw, in `snake_case` on the wire).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RunEventKind {
    /// An obstacle was seen for the first time (logged at its frame's stamp).
    FirstSeen,
    /// The first path was planned, validated and sent.
    Plan,
    /// A plan attempt found no path (the arm waits).
    PlanFailed,
    /// The arm was stopped (obstacle on the path, stale frames, a robot fault…).
    Stop,
    /// The arm came to rest after a stop.
    AtRest,
    /// Remembered unknown space the arm hides from the camera blocks the way: the arm moves
    /// to a viewpoint from which the camera sees it (`joints`: the viewpoint).
    Look,
    /// A new path was planned around what the camera sees, validated and sent: the motion
    /// resumes.
    Replan,
    /// The goal was reached.
    GoalReached,
    /// A give-up rule ended the run with the arm stopped.
    GaveUp,
    /// The run ended with an error.
    Failed,
}

/// One of evade's events during a run (`/evade/events`, see [`schema::EVENT`]).
#[derive(Clone, Debug, PartialEq, Serialize, serde::Deserialize)]
pub struct RunEvent {
    /// What happened.
    pub kind: RunEventKind,
    /// Why, for people.
    pub reason: String,
    /// The arm's joints when it happened, radians, if known.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub joints: Option<Joints>,
    /// The index of the frame that decided it (a stop, a first sighting), if one did.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub frame: Option<u64>,
}

/// Records a run: every frame (colour, depth, camera info, the camera pose on tf), the joint
/// states, and evade's own topics, `/evade/obstacles`, `/evade/trajectory` and
/// `/evade/events` (JSON with the JSON Schemas of [`crate::schema`]).
pub struct BagRecorder {
    writer: BagWriter,
    options: RecorderOptions,
    last_camera: Option<Pose>,
    last_stamp: Option<f64>,
}

impl BagRecorder {
    /// Starts recording to `path`.
    pub fn create(path: &Path, options: RecorderOptions) -> Result<BagRecorder, BagError> {
        Ok(BagRecorder {
            writer: BagWriter::create(path)?,
            options,
            last_camera: None,
            last_stamp: None,
        })
    }

    /// The underlying writer, for further topics.
    pub fn writer(&mut self) -> &mut BagWriter {
        &mut self.writer
    }

    /// Writes one frame at its stamp: colour (`rgb8`), registered depth (`16UC1` mm), camera
    /// info (plumb bob), the camera pose, and the joints if the frame has them. Refuses
    /// unregistered depth and stamps that go back in time.
    pub fn record_frame(&mut self, frame: &TimedFrame) -> Result<(), BagError> {
        let f = &frame.frame;
        f.validate()
            .map_err(|e| BagError::Invalid(format!("frame {}: {e}", frame.index)))?;
        if f.camera.depth_sensor.is_some() {
            return Err(BagError::Invalid(format!(
                "frame {}: unregistered depth cannot be recorded (register it to the colour grid first)",
                frame.index
            )));
        }
        if !frame.stamp.is_finite() || self.last_stamp.is_some_and(|t| frame.stamp <= t) {
            return Err(BagError::Invalid(format!(
                "frame {}: stamp {} is not after the previous frame's",
                frame.index, frame.stamp
            )));
        }
        self.last_stamp = Some(frame.stamp);
        let t = frame.stamp;
        let header = Header {
            stamp: t,
            frame_id: self.options.camera_frame.clone(),
        };
        // The pose first, so that a reader knows it before the images.
        let pose = f.camera.base_from_camera;
        let moved = self.last_camera.is_none_or(|p| {
            let (dt, dr) = p.distance(&pose);
            dt > 1e-12 || dr > 1e-12
        });
        if self.options.camera_tf == CameraTf::PerFrame || moved {
            let (translation, rotation) = parts_of(&pose);
            let tf = [TransformStamped {
                header: Header {
                    stamp: t,
                    frame_id: self.options.base_frame.clone(),
                },
                child_frame_id: self.options.camera_frame.clone(),
                translation,
                rotation,
            }];
            let topic = match self.options.camera_tf {
                CameraTf::Static => self.options.topics.tf_static.clone(),
                CameraTf::PerFrame => self.options.topics.tf.clone(),
            };
            self.writer
                .write_cdr(&topic, TF_TYPE, t, &msgs::encode_tf_message(&tf))?;
            self.last_camera = Some(pose);
        }
        let info = msg_from_camera(&f.camera, header.clone());
        let topics = self.options.topics.clone();
        self.writer
            .write_cdr(&topics.camera_info, CAMERA_INFO_TYPE, t, &info.encode())?;
        let color = Image {
            header: header.clone(),
            height: f.color.height,
            width: f.color.width,
            encoding: "rgb8".into(),
            is_bigendian: false,
            step: 3 * f.color.width,
            data: &f.color.data,
        };
        self.writer
            .write_cdr(&topics.color, IMAGE_TYPE, t, &color.encode())?;
        let depth_bytes = depth_mm_bytes(&f.depth);
        let depth = Image {
            header,
            height: f.depth.height,
            width: f.depth.width,
            encoding: "16UC1".into(),
            is_bigendian: false,
            step: 2 * f.depth.width,
            data: &depth_bytes,
        };
        self.writer
            .write_cdr(&topics.depth, IMAGE_TYPE, t, &depth.encode())?;
        if let Some(q) = frame.joints {
            self.record_joints(t, &q)?;
        }
        Ok(())
    }

    /// Writes the arm's joints (`sensor_msgs/JointState` with the UR joint names).
    pub fn record_joints(&mut self, stamp: f64, joints: &Joints) -> Result<(), BagError> {
        self.record_joint_state(stamp, joints, None)
    }

    /// Writes the arm's joints and velocities.
    pub fn record_joint_state(
        &mut self,
        stamp: f64,
        joints: &Joints,
        velocities: Option<&Joints>,
    ) -> Result<(), BagError> {
        let msg = JointStateMsg {
            header: Header {
                stamp,
                frame_id: String::new(),
            },
            name: UR_JOINT_NAMES.iter().map(|s| s.to_string()).collect(),
            position: joints.to_vec(),
            velocity: velocities.map(|v| v.to_vec()).unwrap_or_default(),
            effort: Vec::new(),
        };
        let topic = self.options.topics.joint_states.clone();
        self.writer
            .write_cdr(&topic, JOINT_STATE_TYPE, stamp, &msg.encode())
    }

    fn write_evade<T: Serialize + ?Sized>(
        &mut self,
        topic: &str,
        (name, schema): (&str, &str),
        stamp: f64,
        value: &T,
    ) -> Result<(), BagError> {
        match self.options.evade_topics {
            EvadeEncoding::Json => self.writer.write_json(topic, name, schema, stamp, value),
            EvadeEncoding::RosString => self.writer.write_json_string(topic, stamp, value),
        }
    }

    /// Writes the obstacles perceived at `stamp` (`/evade/obstacles`; the value is evade's
    /// `obstacles.json` object, see [`schema::OBSTACLES`]).
    pub fn record_obstacles<T: Serialize + ?Sized>(
        &mut self,
        stamp: f64,
        obstacles: &T,
    ) -> Result<(), BagError> {
        self.write_evade(
            schema::OBSTACLES_TOPIC,
            (schema::OBSTACLES_NAME, schema::OBSTACLES),
            stamp,
            obstacles,
        )
    }

    /// Writes the trajectory planned at `stamp` (`/evade/trajectory`, see
    /// [`schema::TRAJECTORY`]).
    pub fn record_trajectory<T: Serialize + ?Sized>(
        &mut self,
        stamp: f64,
        trajectory: &T,
    ) -> Result<(), BagError> {
        self.write_evade(
            schema::TRAJECTORY_TOPIC,
            (schema::TRAJECTORY_NAME, schema::TRAJECTORY),
            stamp,
            trajectory,
        )
    }

    /// Writes a stop / replan / resume… event (`/evade/events`, see [`schema::EVENT`]).
    pub fn record_event(&mut self, stamp: f64, event: &RunEvent) -> Result<(), BagError> {
        self.write_evade(
            schema::EVENTS_TOPIC,
            (schema::EVENT_NAME, schema::EVENT),
            stamp,
            event,
        )
    }

    /// Completes the bag.
    pub fn finish(self) -> Result<(), BagError> {
        self.writer.finish()
    }
}
