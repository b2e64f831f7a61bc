//! The ROS 2 messages a bag of an RGB-D camera and an arm holds, decoded from and encoded to
//! CDR by hand: `sensor_msgs/msg/Image`, `sensor_msgs/msg/CameraInfo`, `tf2_msgs/msg/TFMessage`
//! (`geometry_msgs/msg/TransformStamped`) and `sensor_msgs/msg/JointState`, with their
//! `ros2msg` schema texts as rosbag2 writes them into an MCAP file (the message definition,
//! then each nested type after a line of 80 `=` and `MSG: pkg/Type`).
//!
//! Decoders borrow the image bytes from the payload; nothing is copied until the image is
//! converted to evade's [`Frame`](evade_camera::Frame) layout.

use crate::cdr::{CdrError, CdrReader, CdrWriter};

/// ROS 2 time (`builtin_interfaces/Time`) as seconds.
pub fn stamp_seconds(sec: i32, nanosec: u32) -> f64 {
    f64::from(sec) + f64::from(nanosec) * 1e-9
}

/// Seconds to `(sec, nanosec)`, rounded to the nanosecond.
pub fn seconds_to_stamp(t: f64) -> (i32, u32) {
    let ns = (t * 1e9).round() as i64;
    let sec = ns.div_euclid(1_000_000_000);
    let nanosec = ns.rem_euclid(1_000_000_000);
    (sec as i32, nanosec as u32)
}

/// Seconds to nanoseconds since the epoch (MCAP log time); negative times clamp to 0.
pub fn seconds_to_nanos(t: f64) -> u64 {
    (t * 1e9).round().max(0.0) as u64
}

/// `std_msgs/Header`.
#[derive(Clone, Debug, PartialEq)]
pub struct Header {
    /// Stamp, seconds.
    pub stamp: f64,
    /// Coordinate frame of the data.
    pub frame_id: String,
}

impl Header {
    fn read(r: &mut CdrReader<'_>) -> Result<Header, CdrError> {
        let sec = r.i32("header.stamp.sec")?;
        let nanosec = r.u32("header.stamp.nanosec")?;
        let frame_id = r.string("header.frame_id")?;
        Ok(Header {
            stamp: stamp_seconds(sec, nanosec),
            frame_id,
        })
    }

    fn write(&self, w: &mut CdrWriter) {
        let (sec, nanosec) = seconds_to_stamp(self.stamp);
        w.i32(sec);
        w.u32(nanosec);
        w.string(&self.frame_id);
    }
}

/// `sensor_msgs/Image`, its pixels borrowed from the payload.
#[derive(Clone, Debug, PartialEq)]
pub struct Image<'a> {
    /// Stamp and optical frame.
    pub header: Header,
    /// Rows.
    pub height: u32,
    /// Columns.
    pub width: u32,
    /// Pixel encoding (`rgb8`, `bgr8`, `rgba8`, `bgra8`, `16UC1`, `32FC1`, `mono8`…).
    pub encoding: String,
    /// Whether multi-byte pixel values are big endian.
    pub is_bigendian: bool,
    /// Bytes per row.
    pub step: u32,
    /// `step * height` bytes.
    pub data: &'a [u8],
}

impl<'a> Image<'a> {
    /// Decodes the whole message.
    pub fn decode(payload: &'a [u8]) -> Result<Image<'a>, CdrError> {
        let mut r = CdrReader::new(payload)?;
        let ImageHeader {
            header,
            height,
            width,
            encoding,
        } = ImageHeader::read(&mut r)?;
        let is_bigendian = r.bool("is_bigendian")?;
        let step = r.u32("step")?;
        let data = r.bytes("data")?;
        Ok(Image {
            header,
            height,
            width,
            encoding,
            is_bigendian,
            step,
            data,
        })
    }

    /// Decodes the header, size and encoding only (the pixels are not checked).
    pub fn decode_header(payload: &[u8]) -> Result<ImageHeader, CdrError> {
        ImageHeader::read(&mut CdrReader::new(payload)?)
    }

    /// Encodes the message (little endian).
    pub fn encode(&self) -> Vec<u8> {
        let mut w = CdrWriter::with_capacity(self.data.len() + 96, true);
        self.header.write(&mut w);
        w.u32(self.height);
        w.u32(self.width);
        w.string(&self.encoding);
        w.bool(self.is_bigendian);
        w.u32(self.step);
        w.bytes(self.data);
        w.finish()
    }
}

/// What [`Image::decode_header`] reads.
#[derive(Clone, Debug, PartialEq)]
pub struct ImageHeader {
    /// Stamp and optical frame.
    pub header: Header,
    /// Rows.
    pub height: u32,
    /// Columns.
    pub width: u32,
    /// Pixel encoding.
    pub encoding: String,
}

impl ImageHeader {
    /// The fields an `Image` message starts with.
    fn read(r: &mut CdrReader<'_>) -> Result<ImageHeader, CdrError> {
        Ok(ImageHeader {
            header: Header::read(r)?,
            height: r.u32("height")?,
            width: r.u32("width")?,
            encoding: r.string("encoding")?,
        })
    }
}

/// `sensor_msgs/CameraInfo` (the fields evade uses, plus `r` and `p` to write a complete one).
#[derive(Clone, Debug, PartialEq)]
pub struct CameraInfoMsg {
    /// Stamp and optical frame.
    pub header: Header,
    /// Rows.
    pub height: u32,
    /// Columns.
    pub width: u32,
    /// `plumb_bob`, `rational_polynomial`, `equidistant`…
    pub distortion_model: String,
    /// Distortion coefficients (`k1, k2, t1, t2, k3` for plumb_bob).
    pub d: Vec<f64>,
    /// Intrinsic matrix, row-major.
    pub k: [f64; 9],
    /// Rectification rotation, row-major.
    pub r: [f64; 9],
    /// Projection matrix, row-major 3×4.
    pub p: [f64; 12],
    /// Horizontal binning.
    pub binning_x: u32,
    /// Vertical binning.
    pub binning_y: u32,
    /// Region of interest `[x_offset, y_offset, height, width]` (all 0: the full image).
    pub roi: [u32; 4],
    /// Region of interest `do_rectify`.
    pub roi_do_rectify: bool,
}

impl CameraInfoMsg {
    /// Decodes the message.
    pub fn decode(payload: &[u8]) -> Result<CameraInfoMsg, CdrError> {
        let mut r = CdrReader::new(payload)?;
        let header = Header::read(&mut r)?;
        let height = r.u32("height")?;
        let width = r.u32("width")?;
        let distortion_model = r.string("distortion_model")?;
        let d = r.f64_seq("d")?;
        let k = r.f64_array::<9>("k")?;
        let rr = r.f64_array::<9>("r")?;
        let p = r.f64_array::<12>("p")?;
        let binning_x = r.u32("binning_x")?;
        let binning_y = r.u32("binning_y")?;
        let roi = [
            r.u32("roi.x_offset")?,
            r.u32("roi.y_offset")?,
            r.u32("roi.height")?,
            r.u32("roi.width")?,
        ];
        let roi_do_rectify = r.bool("roi.do_rectify")?;
        Ok(CameraInfoMsg {
            header,
            height,
            width,
            distortion_model,
            d,
            k,
            r: rr,
            p,
            binning_x,
            binning_y,
            roi,
            roi_do_rectify,
        })
    }

    /// Encodes the message (little endian).
    pub fn encode(&self) -> Vec<u8> {
        let mut w = CdrWriter::with_capacity(400, true);
        self.header.write(&mut w);
        w.u32(self.height);
        w.u32(self.width);
        w.string(&self.distortion_model);
        w.f64_seq(&self.d);
        w.f64_array(&self.k);
        w.f64_array(&self.r);
        w.f64_array(&self.p);
        w.u32(self.binning_x);
        w.u32(self.binning_y);
        for v in self.roi {
            w.u32(v);
        }
        w.bool(self.roi_do_rectify);
        w.finish()
    }
}

/// `geometry_msgs/TransformStamped`: `child` expressed in `header.frame_id` (the parent).
#[derive(Clone, Debug, PartialEq)]
pub struct TransformStamped {
    /// Stamp and parent frame.
    pub header: Header,
    /// Child frame.
    pub child_frame_id: String,
    /// Translation of the child origin in the parent, metres.
    pub translation: [f64; 3],
    /// Rotation `[x, y, z, w]` of the child axes in the parent.
    pub rotation: [f64; 4],
}

/// `tf2_msgs/TFMessage` decoded.
pub fn decode_tf_message(payload: &[u8]) -> Result<Vec<TransformStamped>, CdrError> {
    let mut r = CdrReader::new(payload)?;
    // Each transform is at least a header (12 bytes) and 7 doubles.
    let n = r.seq_len(12 + 56, "transforms")?;
    let mut out = Vec::with_capacity(n);
    for _ in 0..n {
        let header = Header::read(&mut r)?;
        let child_frame_id = r.string("child_frame_id")?;
        let translation = r.f64_array::<3>("transform.translation")?;
        let rotation = r.f64_array::<4>("transform.rotation")?;
        out.push(TransformStamped {
            header,
            child_frame_id,
            translation,
            rotation,
        });
    }
    Ok(out)
}

/// `tf2_msgs/TFMessage` encoded (little endian).
pub fn encode_tf_message(transforms: &[TransformStamped]) -> Vec<u8> {
    let mut w = CdrWriter::with_capacity(128 * transforms.len(), true);
    w.seq_len(transforms.len());
    for t in transforms {
        t.header.write(&mut w);
        w.string(&t.child_frame_id);
        w.f64_array(&t.translation);
        w.f64_array(&t.rotation);
    }
    w.finish()
}

/// `sensor_msgs/JointState`.
#[derive(Clone, Debug, PartialEq)]
pub struct JointStateMsg {
    /// Stamp.
    pub header: Header,
    /// Joint names.
    pub name: Vec<String>,
    /// Positions, radians (revolute joints).
    pub position: Vec<f64>,
    /// Velocities (may be empty).
    pub velocity: Vec<f64>,
    /// Efforts (may be empty).
    pub effort: Vec<f64>,
}

impl JointStateMsg {
    /// Decodes the message.
    pub fn decode(payload: &[u8]) -> Result<JointStateMsg, CdrError> {
        let mut r = CdrReader::new(payload)?;
        Ok(JointStateMsg {
            header: Header::read(&mut r)?,
            name: r.string_seq("name")?,
            position: r.f64_seq("position")?,
            velocity: r.f64_seq("velocity")?,
            effort: r.f64_seq("effort")?,
        })
    }

    /// Encodes the message (little endian).
    pub fn encode(&self) -> Vec<u8> {
        let mut w = CdrWriter::with_capacity(512, true);
        self.header.write(&mut w);
        w.string_seq(&self.name);
        w.f64_seq(&self.position);
        w.f64_seq(&self.velocity);
        w.f64_seq(&self.effort);
        w.finish()
    }
}

/// `std_msgs/String` encoded (little endian).
pub fn encode_string(text: &str) -> Vec<u8> {
    let mut w = CdrWriter::with_capacity(text.len() + 8, true);
    w.string(text);
    w.finish()
}

/// `std_msgs/String` decoded.
pub fn decode_string(payload: &[u8]) -> Result<String, CdrError> {
    CdrReader::new(payload)?.string("data")
}

/// Schema name of `std_msgs/msg/String`.
pub const STRING_TYPE: &str = "std_msgs/msg/String";
/// Schema name of `sensor_msgs/msg/Image`.
pub const IMAGE_TYPE: &str = "sensor_msgs/msg/Image";
/// Schema name of `sensor_msgs/msg/CameraInfo`.
pub const CAMERA_INFO_TYPE: &str = "sensor_msgs/msg/CameraInfo";
/// Schema name of `tf2_msgs/msg/TFMessage`.
pub const TF_TYPE: &str = "tf2_msgs/msg/TFMessage";
/// Schema name of `sensor_msgs/msg/JointState`.
pub const JOINT_STATE_TYPE: &str = "sensor_msgs/msg/JointState";

const SEPARATOR: &str =
    "================================================================================";

const TIME_DEF: &str = "int32 sec\nuint32 nanosec\n";
const HEADER_DEF: &str = "builtin_interfaces/Time stamp\nstring frame_id\n";

fn with_deps(main: &str, deps: &[(&str, &str)]) -> String {
    let mut s = main.to_string();
    for (name, def) in deps {
        s.push_str(SEPARATOR);
        s.push_str("\nMSG: ");
        s.push_str(name);
        s.push('\n');
        s.push_str(def);
    }
    s
}

/// The `ros2msg` schema text of a message type this module knows, `None` for others.
pub fn ros2msg_schema(type_name: &str) -> Option<String> {
    let header_deps = [
        ("std_msgs/Header", HEADER_DEF),
        ("builtin_interfaces/Time", TIME_DEF),
    ];
    Some(match type_name {
        IMAGE_TYPE => with_deps(
            "std_msgs/Header header\nuint32 height\nuint32 width\nstring encoding\nuint8 is_bigendian\nuint32 step\nuint8[] data\n",
            &header_deps,
        ),
        CAMERA_INFO_TYPE => {
            let mut deps = header_deps.to_vec();
            deps.push((
                "sensor_msgs/RegionOfInterest",
                "uint32 x_offset\nuint32 y_offset\nuint32 height\nuint32 width\nbool do_rectify\n",
            ));
            with_deps(
                "std_msgs/Header header\nuint32 height\nuint32 width\nstring distortion_model\nfloat64[] d\nfloat64[9] k\nfloat64[9] r\nfloat64[12] p\nuint32 binning_x\nuint32 binning_y\nsensor_msgs/RegionOfInterest roi\n",
                &deps,
            )
        }
        TF_TYPE => with_deps(
            "geometry_msgs/TransformStamped[] transforms\n",
            &[
                (
                    "geometry_msgs/TransformStamped",
                    "std_msgs/Header header\nstring child_frame_id\ngeometry_msgs/Transform transform\n",
                ),
                ("std_msgs/Header", HEADER_DEF),
                ("builtin_interfaces/Time", TIME_DEF),
                (
                    "geometry_msgs/Transform",
                    "geometry_msgs/Vector3 translation\ngeometry_msgs/Quaternion rotation\n",
                ),
                ("geometry_msgs/Vector3", "float64 x\nfloat64 y\nfloat64 z\n"),
                (
                    "geometry_msgs/Quaternion",
                    "float64 x 0\nfloat64 y 0\nfloat64 z 0\nfloat64 w 1\n",
                ),
            ],
        ),
        JOINT_STATE_TYPE => with_deps(
            "std_msgs/Header header\nstring[] name\nfloat64[] position\nfloat64[] velocity\nfloat64[] effort\n",
            &header_deps,
        ),
        STRING_TYPE => "string data\n".to_string(),
        _ => return None,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stamps_round_trip_to_the_nanosecond() {
        let (s, ns) = seconds_to_stamp(1_700_000_000.123_456_8);
        assert_eq!(s, 1_700_000_000);
        assert!((i64::from(ns) - 123_456_789).abs() <= 256, "{ns}");
        assert_eq!(seconds_to_stamp(-0.5), (-1, 500_000_000));
        assert_eq!(stamp_seconds(2, 500_000_000), 2.5);
    }

    #[test]
    fn messages_round_trip() {
        let data = [1u8, 2, 3, 4, 5, 6];
        let img = Image {
            header: Header {
                stamp: 12.5,
                frame_id: "camera_color_optical_frame".into(),
            },
            height: 1,
            width: 2,
            encoding: "rgb8".into(),
            is_bigendian: false,
            step: 6,
            data: &data,
        };
        let bytes = img.encode();
        assert_eq!(Image::decode(&bytes).unwrap(), img);
        assert_eq!(Image::decode_header(&bytes).unwrap().encoding, "rgb8");
        let info = CameraInfoMsg {
            header: img.header.clone(),
            height: 540,
            width: 960,
            distortion_model: "plumb_bob".into(),
            d: vec![0.1, -0.2, 0.0, 0.0, 0.01],
            k: [540.0, 0.0, 479.5, 0.0, 540.0, 269.5, 0.0, 0.0, 1.0],
            r: [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0],
            p: [
                540.0, 0.0, 479.5, 0.0, 0.0, 540.0, 269.5, 0.0, 0.0, 0.0, 1.0, 0.0,
            ],
            binning_x: 0,
            binning_y: 0,
            roi: [0; 4],
            roi_do_rectify: false,
        };
        assert_eq!(CameraInfoMsg::decode(&info.encode()).unwrap(), info);
        let tf = vec![TransformStamped {
            header: Header {
                stamp: 0.0,
                frame_id: "base_link".into(),
            },
            child_frame_id: "camera_link".into(),
            translation: [0.1, 0.2, 0.3],
            rotation: [0.0, 0.0, 0.0, 1.0],
        }];
        assert_eq!(decode_tf_message(&encode_tf_message(&tf)).unwrap(), tf);
        let js = JointStateMsg {
            header: img.header.clone(),
            name: vec!["elbow_joint".into()],
            position: vec![1.0],
            velocity: vec![],
            effort: vec![],
        };
        assert_eq!(JointStateMsg::decode(&js.encode()).unwrap(), js);
    }

    #[test]
    fn big_endian_payloads_decode() {
        let mut w = CdrWriter::big_endian();
        w.i32(5);
        w.u32(250_000_000);
        w.string("");
        w.string_seq(&["elbow_joint", "wrist_1_joint"]);
        w.f64_seq(&[0.5, -0.25]);
        w.f64_seq(&[]);
        w.f64_seq(&[]);
        let js = JointStateMsg::decode(&w.finish()).unwrap();
        assert_eq!(js.header.stamp, 5.25);
        assert_eq!(js.name, vec!["elbow_joint", "wrist_1_joint"]);
        assert_eq!(js.position, vec![0.5, -0.25]);
    }

    #[test]
    fn every_cut_of_a_message_is_an_error() {
        let data = [9u8; 12];
        let img = Image {
            header: Header {
                stamp: 1.0,
                frame_id: "f".into(),
            },
            height: 2,
            width: 2,
            encoding: "rgb8".into(),
            is_bigendian: false,
            step: 6,
            data: &data,
        };
        let bytes = img.encode();
        for n in 0..bytes.len() {
            assert!(Image::decode(&bytes[..n]).is_err(), "cut at {n}");
        }
    }

    #[test]
    fn schemas_name_their_dependencies() {
        let s = ros2msg_schema(TF_TYPE).unwrap();
        assert!(s.contains("MSG: geometry_msgs/Transform\n"));
        assert!(
            ros2msg_schema(IMAGE_TYPE)
                .unwrap()
                .starts_with("std_msgs/Header header\n")
        );
        assert!(ros2msg_schema("std_msgs/msg/Bool").is_none());
        assert_eq!(
            decode_string(&encode_string("{\"a\":1}")).unwrap(),
            "{\"a\":1}"
        );
    }
}
