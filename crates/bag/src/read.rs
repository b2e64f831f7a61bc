//! Reading bags: the index pass ([`Bag::open`]), one frame ([`Bag::frame`]), playback
//! ([`BagSource`]) and the topic table ([`bag_info`]).

use std::collections::{BTreeMap, HashMap};
use std::fs::File;
use std::io::BufReader;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use evade_camera::{Frame, FrameSource, SourceError, TimedFrame};
use evade_kinematics::{Joints, Pose};
use serde::Serialize;

use crate::convert::{camera_from_msg, check_color, check_depth, color_from_msg, depth_from_msg};
use crate::msgs::{
    CAMERA_INFO_TYPE, CameraInfoMsg, IMAGE_TYPE, Image, JOINT_STATE_TYPE, JointStateMsg, TF_TYPE,
    decode_tf_message,
};
use crate::tf::{TfTree, pose_of};
use crate::{
    BagError, DEFAULT_BASE_FRAME, DEFAULT_COLOR_TOPICS, DEFAULT_DEPTH_TOPICS, TopicSelection,
    UR_JOINT_NAMES,
};

/// How to read a bag.
#[derive(Clone, Debug)]
pub struct BagOptions {
    /// Which topics (defaults: the RealSense wrapper's).
    pub topics: TopicSelection,
    /// The robot base frame the camera pose is looked up in (`base` by default).
    pub base_frame: String,
    /// The camera pose to use when the bag's transforms do not reach the camera's optical
    /// frame (a run configuration's `camera_to_base`); without it that is an error.
    pub camera_to_base: Option<Pose>,
    /// Largest colour–depth stamp difference of a pair, seconds (default half the median
    /// colour period).
    pub pair_tolerance: Option<f64>,
    /// Joint states are used up to this far (seconds) outside their first and last stamp,
    /// and into a gap of over a second between two of them; further away a frame has no
    /// joints.
    pub joint_tolerance: f64,
}

impl Default for BagOptions {
    fn default() -> Self {
        BagOptions {
            topics: TopicSelection::default(),
            base_frame: DEFAULT_BASE_FRAME.into(),
            camera_to_base: None,
            pair_tolerance: None,
            joint_tolerance: 0.1,
        }
    }
}

/// One frame of a bag: a colour image and the depth image paired with it.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct BagFrame {
    /// Index of the colour message on its topic (a gap: a colour image without depth).
    pub index: u64,
    /// Colour stamp, seconds (the frame's stamp).
    pub stamp: f64,
    /// Depth stamp, seconds.
    pub depth_stamp: f64,
    /// Index of the depth message on its topic.
    pub depth_index: u64,
    #[serde(skip)]
    color_ordinal: u64,
    #[serde(skip)]
    depth_ordinal: u64,
}

/// An indexed bag: topics chosen, frames paired, camera, transforms and joint states read.
#[derive(Clone, Debug)]
pub struct Bag {
    path: PathBuf,
    /// Colour topic read.
    pub color_topic: String,
    /// Depth topic read.
    pub depth_topic: String,
    /// Camera info topic read.
    pub camera_info_topic: String,
    /// Joint state topic read.
    pub joint_topic: String,
    /// Colour optical frame (the images' `frame_id`).
    pub camera_frame: String,
    info: CameraInfoMsg,
    tf: TfTree,
    joints: Vec<(f64, Joints)>,
    frames: Vec<BagFrame>,
    period: Option<f64>,
    base_frame: String,
    camera_to_base: Option<Pose>,
    joint_tolerance: f64,
    /// Colour images left without a depth image within the tolerance.
    pub unpaired: usize,
}

/// What the index pass keeps of an image message.
struct ImageEntry {
    ordinal: u64,
    index: u64,
    stamp: f64,
    frame_id: String,
    size: (u32, u32),
}

fn base_type(name: &str) -> String {
    name.replace("/msg/", "/")
}

fn check_channel(
    path: &Path,
    msg: &mcap::Message<'_>,
    index: u64,
    expected: &str,
) -> Result<(), BagError> {
    let topic = &msg.channel.topic;
    let bad = |message: String| BagError::Message {
        path: path.to_path_buf(),
        topic: topic.clone(),
        index,
        message,
    };
    if msg.channel.message_encoding != "cdr" {
        return Err(bad(format!(
            "message encoding `{}`, expected `cdr` (a ROS 2 bag)",
            msg.channel.message_encoding
        )));
    }
    let type_name = msg.channel.schema.as_ref().map(|s| s.name.as_str());
    match type_name {
        Some(t) if base_type(t) == base_type(expected) => Ok(()),
        other => Err(bad(format!(
            "type `{}`, expected `{expected}`",
            other.unwrap_or("(no schema)")
        ))),
    }
}

/// The six UR joints of a joint state in evade's order, `None` when one is missing.
fn ur_joints(msg: &JointStateMsg) -> Result<Option<Joints>, String> {
    if msg.position.len() != msg.name.len() {
        return Err(format!(
            "{} names but {} positions",
            msg.name.len(),
            msg.position.len()
        ));
    }
    let mut q = [0.0; 6];
    for (k, want) in UR_JOINT_NAMES.iter().enumerate() {
        let mut found = None;
        for (i, name) in msg.name.iter().enumerate() {
            let matches = name == want
                || name
                    .strip_suffix(want)
                    .is_some_and(|p| p.ends_with('_') || p.ends_with('/'));
            if matches {
                if found.is_some() {
                    return Err(format!("two joints are named like `{want}`"));
                }
                found = Some(i);
            }
        }
        let Some(i) = found else {
            return Ok(None);
        };
        let v = msg.position[i];
        if !v.is_finite() {
            return Err(format!("{} position is not finite", msg.name[i]));
        }
        q[k] = v;
    }
    Ok(Some(q))
}

fn sibling_info_topic(color: &str) -> String {
    match color.rsplit_once('/') {
        Some((parent, _)) => format!("{parent}/camera_info"),
        None => "camera_info".into(),
    }
}

fn median_period(stamps: &[f64]) -> Option<f64> {
    let mut d: Vec<f64> = stamps.windows(2).map(|w| w[1] - w[0]).collect();
    if d.is_empty() {
        return None;
    }
    d.sort_by(f64::total_cmp);
    Some(d[d.len() / 2])
}

fn open_reader(path: &Path) -> Result<mcap::io::MessageReader<BufReader<File>>, BagError> {
    let file = File::open(path).map_err(|source| BagError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    Ok(mcap::io::MessageReader::new(BufReader::with_capacity(
        1 << 20,
        file,
    )))
}

fn mcap_error(path: &Path, e: mcap::McapError) -> BagError {
    let message = match &e {
        mcap::McapError::UnexpectedEof | mcap::McapError::UnexpectedEoc => {
            format!("{e}: the file is truncated (a recording that did not finish?)")
        }
        mcap::McapError::BadMagic => format!("{e}: not an MCAP file (or truncated)"),
        mcap::McapError::UnsupportedCompression(name) => format!(
            "chunks are compressed with `{name}`, which this build does not read (it reads uncompressed and zstd chunks); convert the bag first (`mcap convert --compression zstd in.mcap out.mcap`, or `ros2 bag convert`)"
        ),
        _ => e.to_string(),
    };
    BagError::Mcap {
        path: path.to_path_buf(),
        message,
    }
}

impl Bag {
    /// Indexes a bag in one streaming pass and checks it (see the crate documentation).
    pub fn open(path: &Path, options: &BagOptions) -> Result<Bag, BagError> {
        let sel = &options.topics;
        let color_candidates: Vec<String> = match &sel.color {
            Some(t) => vec![t.clone()],
            None => DEFAULT_COLOR_TOPICS.iter().map(|s| s.to_string()).collect(),
        };
        let depth_candidates: Vec<String> = match &sel.depth {
            Some(t) => vec![t.clone()],
            None => DEFAULT_DEPTH_TOPICS.iter().map(|s| s.to_string()).collect(),
        };
        let info_candidates: Vec<String> = match &sel.camera_info {
            Some(t) => vec![t.clone()],
            None => color_candidates
                .iter()
                .map(|c| sibling_info_topic(c))
                .collect(),
        };
        let joint_topic = sel
            .joint_states
            .clone()
            .unwrap_or_else(|| "/joint_states".into());

        let mut counts: BTreeMap<String, u64> = BTreeMap::new();
        let mut images: HashMap<String, Vec<ImageEntry>> = HashMap::new();
        let mut infos: HashMap<String, CameraInfoMsg> = HashMap::new();
        let mut tf = TfTree::new();
        let mut joints: Vec<(f64, Joints)> = Vec::new();
        let mut joint_messages = 0u64;
        for (ordinal, msg) in open_reader(path)?.enumerate() {
            let msg = msg.map_err(|e| mcap_error(path, e))?;
            let this = ordinal as u64;
            let topic = msg.channel.topic.as_str();
            let count = counts.entry(topic.to_string()).or_insert(0);
            let index = *count;
            *count += 1;
            let bad = |message: String| BagError::Message {
                path: path.to_path_buf(),
                topic: topic.to_string(),
                index,
                message,
            };
            let is_color = color_candidates.iter().any(|t| t == topic);
            let is_depth = depth_candidates.iter().any(|t| t == topic);
            if is_color || is_depth {
                check_channel(path, &msg, index, IMAGE_TYPE)?;
                let img = Image::decode(&msg.data).map_err(|e| bad(e.to_string()))?;
                // Check the encoding and the layout now, so that playback cannot fail on them.
                let checked = if is_color {
                    check_color(&img)
                } else {
                    check_depth(&img)
                };
                checked.map_err(bad)?;
                images
                    .entry(topic.to_string())
                    .or_default()
                    .push(ImageEntry {
                        ordinal: this,
                        index,
                        stamp: img.header.stamp,
                        frame_id: img.header.frame_id,
                        size: (img.width, img.height),
                    });
            } else if info_candidates.iter().any(|t| t == topic) {
                if infos.contains_key(topic) {
                    continue;
                }
                check_channel(path, &msg, index, CAMERA_INFO_TYPE)?;
                let info = CameraInfoMsg::decode(&msg.data).map_err(|e| bad(e.to_string()))?;
                camera_from_msg(&info, Pose::IDENTITY).map_err(bad)?;
                infos.insert(topic.to_string(), info);
            } else if topic == "/tf" || topic == "/tf_static" {
                check_channel(path, &msg, index, TF_TYPE)?;
                let is_static = topic == "/tf_static";
                for t in decode_tf_message(&msg.data).map_err(|e| bad(e.to_string()))? {
                    let pose = pose_of(t.translation, t.rotation).map_err(|e| {
                        bad(format!(
                            "transform {} → {}: {e}",
                            t.header.frame_id, t.child_frame_id
                        ))
                    })?;
                    let parent = t.header.frame_id.trim_start_matches('/');
                    let child = t.child_frame_id.trim_start_matches('/');
                    tf.insert(parent, child, t.header.stamp, pose, is_static);
                }
            } else if topic == joint_topic {
                check_channel(path, &msg, index, JOINT_STATE_TYPE)?;
                joint_messages += 1;
                let js = JointStateMsg::decode(&msg.data).map_err(|e| bad(e.to_string()))?;
                let Some(q) = ur_joints(&js).map_err(bad)? else {
                    continue;
                };
                let t = js.header.stamp;
                if let Some(&(last, _)) = joints.last()
                    && t < last
                {
                    return Err(bad(format!(
                        "stamp {t:.9} s is before the previous joint state's {last:.9} s (stamps out of order)"
                    )));
                }
                joints.push((t, q));
            }
        }
        let topic_list = || {
            let names: Vec<&str> = counts.keys().map(String::as_str).collect();
            if names.is_empty() {
                "none".to_string()
            } else {
                names.join(", ")
            }
        };
        let missing = |what: &str, tried: &[String], flag: &str| BagError::MissingTopic {
            path: path.to_path_buf(),
            message: format!(
                "no {what}: {} not in the bag (its topics: {}); choose one with {flag}",
                tried.join(", "),
                topic_list()
            ),
        };
        let color_topic = color_candidates
            .iter()
            .find(|t| images.contains_key(*t))
            .cloned()
            .ok_or_else(|| missing("colour images", &color_candidates, "--color-topic"))?;
        let depth_topic = depth_candidates
            .iter()
            .find(|t| images.contains_key(*t))
            .cloned()
            .ok_or_else(|| missing("depth images", &depth_candidates, "--depth-topic"))?;
        let info_tried = match &sel.camera_info {
            Some(t) => vec![t.clone()],
            None => vec![sibling_info_topic(&color_topic)],
        };
        let camera_info_topic = info_tried[0].clone();
        let info = infos
            .remove(&camera_info_topic)
            .ok_or_else(|| missing("camera info", &info_tried, "--camera-info-topic"))?;
        let colors = images.remove(&color_topic).unwrap_or_default();
        let depths = images.remove(&depth_topic).unwrap_or_default();
        for (topic, list) in [(&color_topic, &colors), (&depth_topic, &depths)] {
            for w in list.windows(2) {
                if w[1].stamp <= w[0].stamp {
                    return Err(BagError::Message {
                        path: path.to_path_buf(),
                        topic: topic.clone(),
                        index: w[1].index,
                        message: format!(
                            "stamp {:.9} s is not after the previous image's {:.9} s (stamps out of order)",
                            w[1].stamp, w[0].stamp
                        ),
                    });
                }
            }
        }
        let first = &colors[0];
        let camera_frame = first.frame_id.trim_start_matches('/').to_string();
        if (info.width, info.height) != first.size {
            return Err(BagError::Message {
                path: path.to_path_buf(),
                topic: camera_info_topic.clone(),
                index: 0,
                message: format!(
                    "camera info is {}×{} but the colour images on {color_topic} are {}×{}",
                    info.width, info.height, first.size.0, first.size.1
                ),
            });
        }
        for c in &colors {
            if c.size != first.size {
                return Err(BagError::Message {
                    path: path.to_path_buf(),
                    topic: color_topic.clone(),
                    index: c.index,
                    message: format!(
                        "image is {}×{}, the first was {}×{}",
                        c.size.0, c.size.1, first.size.0, first.size.1
                    ),
                });
            }
        }
        for d in &depths {
            let frame = d.frame_id.trim_start_matches('/');
            if frame != camera_frame || d.size != first.size {
                return Err(BagError::Message {
                    path: path.to_path_buf(),
                    topic: depth_topic.clone(),
                    index: d.index,
                    message: format!(
                        "depth is not registered to the colour image: frame `{frame}` {}×{}, colour `{camera_frame}` {}×{}; record the depth aligned to colour (RealSense: align_depth.enable:=true, topic /camera/aligned_depth_to_color/image_raw) and pass it with --depth-topic",
                        d.size.0, d.size.1, first.size.0, first.size.1
                    ),
                });
            }
        }
        let stamps: Vec<f64> = colors.iter().map(|c| c.stamp).collect();
        let period = median_period(&stamps);
        let tolerance = match options.pair_tolerance {
            Some(t) if t.is_finite() && t >= 0.0 => t,
            Some(t) => {
                return Err(BagError::Invalid(format!(
                    "pair tolerance {t} s must be a number ≥ 0"
                )));
            }
            None => period.map_or(0.05, |p| p / 2.0),
        };
        let mut frames = Vec::with_capacity(colors.len());
        let mut used = vec![false; depths.len()];
        let mut unpaired = 0;
        for c in &colors {
            let i = depths.partition_point(|d| d.stamp < c.stamp);
            let best = [i.checked_sub(1), Some(i)]
                .into_iter()
                .flatten()
                .filter(|&j| j < depths.len() && !used[j])
                .min_by(|&a, &b| {
                    (depths[a].stamp - c.stamp)
                        .abs()
                        .total_cmp(&(depths[b].stamp - c.stamp).abs())
                });
            match best {
                Some(j) if (depths[j].stamp - c.stamp).abs() <= tolerance => {
                    used[j] = true;
                    frames.push(BagFrame {
                        index: c.index,
                        stamp: c.stamp,
                        depth_stamp: depths[j].stamp,
                        depth_index: depths[j].index,
                        color_ordinal: c.ordinal,
                        depth_ordinal: depths[j].ordinal,
                    });
                }
                _ => unpaired += 1,
            }
        }
        if unpaired > 0 {
            tracing::warn!(
                unpaired,
                tolerance,
                "colour images without a depth image within the tolerance are skipped"
            );
        }
        if frames.is_empty() {
            return Err(BagError::Content {
                path: path.to_path_buf(),
                message: format!(
                    "no colour image on {color_topic} has a depth image on {depth_topic} within {tolerance} s"
                ),
            });
        }
        if joint_messages > 0 && joints.is_empty() {
            tracing::warn!(
                topic = %joint_topic,
                "no joint state names all six UR joints: frames have no joints"
            );
        }
        let bag = Bag {
            path: path.to_path_buf(),
            color_topic,
            depth_topic,
            camera_info_topic,
            joint_topic,
            camera_frame,
            info,
            tf,
            joints,
            frames,
            period,
            base_frame: options.base_frame.clone(),
            camera_to_base: options.camera_to_base,
            joint_tolerance: options.joint_tolerance,
            unpaired,
        };
        // Fail now rather than at the first frame when the camera pose is unknown.
        bag.camera_pose(bag.frames[0].stamp)?;
        Ok(bag)
    }

    /// The bag file.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The paired frames in stamp order.
    pub fn frames(&self) -> &[BagFrame] {
        &self.frames
    }

    /// Median colour period, seconds (`None` with one image).
    pub fn period(&self) -> Option<f64> {
        self.period
    }

    /// Whether the joint states of the bag give the arm's joints (at some stamps).
    pub fn has_joints(&self) -> bool {
        !self.joints.is_empty()
    }

    /// Position in [`Bag::frames`] of the frame nearest `seconds` after the first frame.
    pub fn frame_at(&self, seconds: f64) -> Result<usize, BagError> {
        let t0 = self.frames[0].stamp;
        let last = self.frames[self.frames.len() - 1].stamp - t0;
        if !seconds.is_finite()
            || seconds < -0.5 * self.period.unwrap_or(0.0)
            || seconds > last + self.period.unwrap_or(0.0)
        {
            return Err(BagError::Content {
                path: self.path.clone(),
                message: format!(
                    "no frame at {seconds} s: the frames span 0 to {last:.3} s after the first"
                ),
            });
        }
        let t = t0 + seconds;
        let i = self.frames.partition_point(|f| f.stamp < t);
        let best = [i.checked_sub(1), Some(i)]
            .into_iter()
            .flatten()
            .filter(|&j| j < self.frames.len())
            .min_by(|&a, &b| {
                (self.frames[a].stamp - t)
                    .abs()
                    .total_cmp(&(self.frames[b].stamp - t).abs())
            })
            .unwrap_or(0);
        Ok(best)
    }

    /// Position in [`Bag::frames`] of the frame whose colour message index is `index`.
    pub fn frame_with_index(&self, index: u64) -> Result<usize, BagError> {
        self.frames
            .iter()
            .position(|f| f.index == index)
            .ok_or_else(|| BagError::Content {
                path: self.path.clone(),
                message: format!(
                    "no frame {index}: {} frames, indices {}..={}{}",
                    self.frames.len(),
                    self.frames[0].index,
                    self.frames[self.frames.len() - 1].index,
                    if self.unpaired > 0 {
                        format!(
                            " ({} colour images have no depth and are skipped)",
                            self.unpaired
                        )
                    } else {
                        String::new()
                    }
                ),
            })
    }

    /// `base_from_camera` at `t`: the bag's transforms, or the configured pose.
    pub fn camera_pose(&self, t: f64) -> Result<Pose, BagError> {
        match self.tf.lookup(&self.base_frame, &self.camera_frame, t) {
            Ok(p) => Ok(p),
            Err(why) => match self.camera_to_base {
                Some(p) => {
                    if !self.tf.is_empty() {
                        tracing::debug!("{why}; using the configured camera_to_base");
                    }
                    Ok(p)
                }
                None => Err(BagError::Content {
                    path: self.path.clone(),
                    message: format!(
                        "camera pose: {why}; pass the base frame with --base-frame, or give camera_to_base in the configuration"
                    ),
                }),
            },
        }
    }

    /// The arm's joints at `t`, linearly interpolated between the joint states around it.
    pub fn joints_at(&self, t: f64) -> Option<Joints> {
        let j = &self.joints;
        if j.is_empty() {
            return None;
        }
        let i = j.partition_point(|(s, _)| *s <= t);
        if i == 0 {
            return (j[0].0 - t <= self.joint_tolerance).then_some(j[0].1);
        }
        if i == j.len() {
            let (s, q) = j[j.len() - 1];
            return (t - s <= self.joint_tolerance).then_some(q);
        }
        let (t0, q0) = j[i - 1];
        let (t1, q1) = j[i];
        // Across a gap of over a second in the joint states nothing is known, except near
        // its ends.
        if t1 - t0 > 1.0 && (t - t0).min(t1 - t) > self.joint_tolerance {
            return None;
        }
        let a = if t1 > t0 { (t - t0) / (t1 - t0) } else { 0.0 };
        Some(std::array::from_fn(|k| q0[k] + a * (q1[k] - q0[k])))
    }

    fn build(&self, entry: &BagFrame, color: &[u8], depth: &[u8]) -> Result<TimedFrame, BagError> {
        let bad = |topic: &str, index: u64, message: String| BagError::Message {
            path: self.path.clone(),
            topic: topic.to_string(),
            index,
            message,
        };
        let c =
            Image::decode(color).map_err(|e| bad(&self.color_topic, entry.index, e.to_string()))?;
        let d = Image::decode(depth)
            .map_err(|e| bad(&self.depth_topic, entry.depth_index, e.to_string()))?;
        let color = color_from_msg(&c).map_err(|e| bad(&self.color_topic, entry.index, e))?;
        let depth = depth_from_msg(&d).map_err(|e| bad(&self.depth_topic, entry.depth_index, e))?;
        let pose = self.camera_pose(entry.stamp)?;
        let camera =
            camera_from_msg(&self.info, pose).map_err(|e| bad(&self.camera_info_topic, 0, e))?;
        let frame = Frame {
            camera,
            color,
            depth,
            labels: None,
        };
        frame
            .validate()
            .map_err(|e| bad(&self.color_topic, entry.index, e.to_string()))?;
        Ok(TimedFrame {
            index: entry.index,
            stamp: entry.stamp,
            joints: self.joints_at(entry.stamp),
            frame,
        })
    }

    /// Decodes frame `position` of [`Bag::frames`] (one streaming pass up to its messages).
    pub fn frame(&self, position: usize) -> Result<TimedFrame, BagError> {
        let entry = self.frames.get(position).ok_or_else(|| BagError::Content {
            path: self.path.clone(),
            message: format!("no frame {position}: the bag has {}", self.frames.len()),
        })?;
        let (mut color, mut depth) = (None, None);
        for (ordinal, msg) in open_reader(&self.path)?.enumerate() {
            let msg = msg.map_err(|e| mcap_error(&self.path, e))?;
            let ordinal = ordinal as u64;
            if ordinal == entry.color_ordinal {
                color = Some(msg.data.into_owned());
            } else if ordinal == entry.depth_ordinal {
                depth = Some(msg.data.into_owned());
            }
            if let (Some(c), Some(d)) = (&color, &depth) {
                return self.build(entry, c, d);
            }
        }
        Err(BagError::Mcap {
            path: self.path.clone(),
            message: "the file changed since it was indexed (frame messages not found)".into(),
        })
    }

    /// Plays the bag as a frame source.
    pub fn into_source(self, playback: Playback) -> Result<BagSource, BagError> {
        let reader = open_reader(&self.path)?;
        let mut wanted = HashMap::with_capacity(2 * self.frames.len());
        for f in &self.frames {
            wanted.insert(f.color_ordinal, ());
            wanted.insert(f.depth_ordinal, ());
        }
        Ok(BagSource {
            bag: self,
            reader,
            ordinal: 0,
            wanted,
            pending: HashMap::new(),
            next: 0,
            ready: None,
            playback,
            clock: None,
            failed: false,
        })
    }
}

/// How fast a [`BagSource`] hands out frames.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Playback {
    /// Frame `k` is due `stamp_k − stamp_0` after the first call (the recorded speed).
    RecordedSpeed,
    /// Each frame as soon as it is decoded.
    AsFastAsPossible,
}

/// A bag played as a frame source. Messages are streamed once from the file; only the images
/// of the frames not handed out yet that were already read are held.
pub struct BagSource {
    bag: Bag,
    reader: mcap::io::MessageReader<BufReader<File>>,
    ordinal: u64,
    wanted: HashMap<u64, ()>,
    pending: HashMap<u64, Vec<u8>>,
    next: usize,
    ready: Option<TimedFrame>,
    playback: Playback,
    clock: Option<(Instant, f64)>,
    failed: bool,
}

impl BagSource {
    /// Opens and indexes a bag and plays it.
    pub fn open(
        path: &Path,
        options: &BagOptions,
        playback: Playback,
    ) -> Result<BagSource, BagError> {
        Bag::open(path, options)?.into_source(playback)
    }

    /// The indexed bag.
    pub fn bag(&self) -> &Bag {
        &self.bag
    }

    fn failed(&mut self, e: BagError) -> SourceError {
        self.failed = true;
        SourceError::Failed {
            source_name: self.name(),
            message: e.to_string(),
        }
    }

    fn decode_next(&mut self) -> Result<TimedFrame, BagError> {
        let entry = self.bag.frames[self.next].clone();
        while !(self.pending.contains_key(&entry.color_ordinal)
            && self.pending.contains_key(&entry.depth_ordinal))
        {
            let Some(msg) = self.reader.next() else {
                return Err(BagError::Mcap {
                    path: self.bag.path.clone(),
                    message: "the file changed since it was indexed (frame messages not found)"
                        .into(),
                });
            };
            let msg = msg.map_err(|e| mcap_error(&self.bag.path, e))?;
            let ordinal = self.ordinal;
            self.ordinal += 1;
            if self.wanted.remove(&ordinal).is_some() {
                self.pending.insert(ordinal, msg.data.into_owned());
            }
        }
        let color = self
            .pending
            .remove(&entry.color_ordinal)
            .unwrap_or_default();
        let depth = self
            .pending
            .remove(&entry.depth_ordinal)
            .unwrap_or_default();
        self.bag.build(&entry, &color, &depth)
    }
}

impl FrameSource for BagSource {
    fn name(&self) -> String {
        format!("bag {}", self.bag.path.display())
    }

    fn period(&self) -> Option<f64> {
        self.bag.period
    }

    fn next_frame(&mut self, timeout: Duration) -> Result<Option<TimedFrame>, SourceError> {
        if self.failed {
            return Ok(None);
        }
        if self.ready.is_none() {
            if self.next >= self.bag.frames.len() {
                return Ok(None);
            }
            let frame = self.decode_next().map_err(|e| self.failed(e))?;
            self.next += 1;
            self.ready = Some(frame);
        }
        let stamp = self.ready.as_ref().map_or(0.0, |f| f.stamp);
        if self.playback == Playback::RecordedSpeed {
            let (start, t0) = *self.clock.get_or_insert((Instant::now(), stamp));
            let due = start + Duration::from_secs_f64((stamp - t0).max(0.0));
            let now = Instant::now();
            if due > now {
                let wait = due - now;
                if wait > timeout {
                    std::thread::sleep(timeout);
                    return Err(SourceError::Timeout {
                        source_name: self.name(),
                        waited: timeout,
                    });
                }
                std::thread::sleep(wait);
            }
        }
        Ok(self.ready.take())
    }
}

/// One topic of [`BagInfo`].
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct TopicInfo {
    /// Topic name.
    pub topic: String,
    /// Message type (schema name).
    pub message_type: String,
    /// Message encoding (`cdr`, `json`…).
    pub encoding: String,
    /// Messages.
    pub count: u64,
    /// Messages per second between the first and last log time (`None` with fewer than 2).
    pub rate_hz: Option<f64>,
    /// First log time, seconds.
    pub first_s: f64,
    /// Last log time, seconds.
    pub last_s: f64,
}

/// What is in a bag (`evade bag info`).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct BagInfo {
    /// The file.
    pub path: PathBuf,
    /// File size, bytes.
    pub bytes: u64,
    /// Messages.
    pub messages: u64,
    /// First log time, seconds.
    pub start_s: f64,
    /// Last log time − first, seconds.
    pub duration_s: f64,
    /// Topics by name.
    pub topics: Vec<TopicInfo>,
}

/// One message of a JSON topic (evade's own topics, [`crate::schema`]).
#[derive(Clone, Debug, PartialEq)]
pub struct JsonMessage {
    /// Log time, seconds (Unix time in a recorded run).
    pub stamp: f64,
    /// The message.
    pub value: serde_json::Value,
}

/// Every message of `topic`, in file order, as JSON: MCAP `json` messages, or the JSON text
/// of `std_msgs/msg/String` messages (how [`crate::EvadeEncoding`] writes evade's topics).
/// A topic the bag does not have gives no messages; a message that is neither is an error
/// naming the topic and its index.
pub fn json_messages(path: &Path, topic: &str) -> Result<Vec<JsonMessage>, BagError> {
    let mut out = Vec::new();
    let mut index = 0u64;
    for msg in open_reader(path)? {
        let msg = msg.map_err(|e| mcap_error(path, e))?;
        if msg.channel.topic != topic {
            continue;
        }
        let bad = |message: String| BagError::Message {
            path: path.to_path_buf(),
            topic: topic.to_string(),
            index,
            message,
        };
        let text = match msg.channel.message_encoding.as_str() {
            "json" => std::str::from_utf8(&msg.data)
                .map_err(|e| bad(format!("not UTF-8: {e}")))?
                .to_string(),
            "cdr" => {
                let type_name = msg.channel.schema.as_ref().map(|s| s.name.as_str());
                if type_name != Some(crate::msgs::STRING_TYPE) {
                    return Err(bad(format!(
                        "type {} is not {} (JSON text)",
                        type_name.unwrap_or("(none)"),
                        crate::msgs::STRING_TYPE
                    )));
                }
                crate::msgs::decode_string(&msg.data).map_err(|e| bad(e.to_string()))?
            }
            other => {
                return Err(bad(format!(
                    "message encoding `{other}` is not json or cdr"
                )));
            }
        };
        let value = serde_json::from_str(&text).map_err(|e| bad(format!("not JSON: {e}")))?;
        out.push(JsonMessage {
            stamp: msg.log_time as f64 * 1e-9,
            value,
        });
        index += 1;
    }
    Ok(out)
}

/// Lists the topics of a bag with their types, counts and rates (one streaming pass over the
/// messages' log times).
pub fn bag_info(path: &Path) -> Result<BagInfo, BagError> {
    let bytes = std::fs::metadata(path)
        .map_err(|source| BagError::Io {
            path: path.to_path_buf(),
            source,
        })?
        .len();
    let mut topics: BTreeMap<String, TopicInfo> = BTreeMap::new();
    let mut messages = 0;
    for msg in open_reader(path)? {
        let msg = msg.map_err(|e| mcap_error(path, e))?;
        messages += 1;
        let t = msg.log_time as f64 * 1e-9;
        let entry = topics
            .entry(msg.channel.topic.clone())
            .or_insert_with(|| TopicInfo {
                topic: msg.channel.topic.clone(),
                message_type: msg
                    .channel
                    .schema
                    .as_ref()
                    .map_or_else(String::new, |s| s.name.clone()),
                encoding: msg.channel.message_encoding.clone(),
                count: 0,
                rate_hz: None,
                first_s: t,
                last_s: t,
            });
        entry.count += 1;
        entry.first_s = entry.first_s.min(t);
        entry.last_s = entry.last_s.max(t);
    }
    let mut list: Vec<TopicInfo> = topics.into_values().collect();
    for t in &mut list {
        let span = t.last_s - t.first_s;
        t.rate_hz = (t.count > 1 && span > 0.0).then(|| (t.count - 1) as f64 / span);
    }
    let start_s = list.iter().map(|t| t.first_s).fold(f64::INFINITY, f64::min);
    let end_s = list
        .iter()
        .map(|t| t.last_s)
        .fold(f64::NEG_INFINITY, f64::max);
    Ok(BagInfo {
        path: path.to_path_buf(),
        bytes,
        messages,
        start_s: if list.is_empty() { 0.0 } else { start_s },
        duration_s: if list.is_empty() {
            0.0
        } else {
            end_s - start_s
        },
        topics: list,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::msgs::Header;

    #[test]
    fn ur_joint_names_in_any_order_with_prefixes() {
        let msg = JointStateMsg {
            header: Header {
                stamp: 0.0,
                frame_id: String::new(),
            },
            name: [
                "ur_wrist_3_joint",
                "ur_elbow_joint",
                "gripper_finger",
                "ur_shoulder_pan_joint",
                "ur_wrist_1_joint",
                "ur_shoulder_lift_joint",
                "ur_wrist_2_joint",
            ]
            .iter()
            .map(|s| s.to_string())
            .collect(),
            position: vec![6.0, 3.0, 9.0, 1.0, 4.0, 2.0, 5.0],
            velocity: vec![],
            effort: vec![],
        };
        assert_eq!(
            ur_joints(&msg).unwrap(),
            Some([1.0, 2.0, 3.0, 4.0, 5.0, 6.0])
        );
        let mut partial = msg.clone();
        partial.name.truncate(3);
        partial.position.truncate(3);
        assert_eq!(ur_joints(&partial).unwrap(), None);
        let mut bad = msg;
        bad.position.pop();
        assert!(ur_joints(&bad).is_err());
    }

    #[test]
    fn info_topic_beside_the_colour_topic() {
        assert_eq!(
            sibling_info_topic("/camera/color/image_raw"),
            "/camera/color/camera_info"
        );
    }
}
