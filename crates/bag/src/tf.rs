//! The transform tree of a bag: every `geometry_msgs/TransformStamped` of `/tf_static`
//! (timeless) and `/tf` (a time series per frame), and the lookup of one frame in another at a
//! time, chained through intermediate frames as tf2 does (up from both frames to their common
//! ancestor).

use std::collections::{BTreeSet, HashMap};

use evade_kinematics::Pose;
use glam::{DQuat, DVec3};

/// One parent → child edge.
#[derive(Clone, Debug)]
struct Edge {
    parent: String,
    /// `(stamp, parent_from_child)` in stamp order; one sample with `stamp = None` when static.
    samples: Vec<(f64, Pose)>,
    is_static: bool,
}

/// The transforms of a bag.
#[derive(Clone, Debug, Default)]
pub struct TfTree {
    edges: HashMap<String, Edge>,
}

/// Longest chain followed before giving up (a loop in a malformed tree).
const MAX_DEPTH: usize = 64;

impl TfTree {
    /// An empty tree.
    pub fn new() -> TfTree {
        TfTree::default()
    }

    /// Whether no transform was added.
    pub fn is_empty(&self) -> bool {
        self.edges.is_empty()
    }

    /// Every frame named by a transform, sorted.
    pub fn frames(&self) -> BTreeSet<String> {
        let mut s = BTreeSet::new();
        for (child, e) in &self.edges {
            s.insert(child.clone());
            s.insert(e.parent.clone());
        }
        s
    }

    /// Adds `parent_from_child` (static ones are timeless; a later static transform of the same
    /// child replaces the earlier one, as tf2's latched `/tf_static` does).
    pub fn insert(
        &mut self,
        parent: &str,
        child: &str,
        stamp: f64,
        parent_from_child: Pose,
        is_static: bool,
    ) {
        let edge = self.edges.entry(child.to_string()).or_insert_with(|| Edge {
            parent: parent.to_string(),
            samples: Vec::new(),
            is_static,
        });
        if edge.parent != parent || edge.is_static != is_static {
            tracing::warn!(
                child,
                old_parent = %edge.parent,
                new_parent = parent,
                "tf: frame re-parented (or moved between /tf and /tf_static); the newer transform wins"
            );
            edge.parent = parent.to_string();
            edge.samples.clear();
            edge.is_static = is_static;
        }
        if is_static {
            edge.samples = vec![(stamp, parent_from_child)];
            return;
        }
        // Keep stamp order; transforms usually arrive in order.
        let at = edge.samples.partition_point(|(t, _)| *t <= stamp);
        edge.samples.insert(at, (stamp, parent_from_child));
    }

    /// `parent_from_child` of one edge at `t`: static, or the samples interpolated (linear
    /// translation, spherical rotation); outside the samples the nearest one.
    fn edge_at(edge: &Edge, t: f64) -> Pose {
        let s = &edge.samples;
        if edge.is_static || s.len() == 1 {
            return s[0].1;
        }
        let i = s.partition_point(|(ts, _)| *ts <= t);
        if i == 0 {
            return s[0].1;
        }
        if i == s.len() {
            return s[s.len() - 1].1;
        }
        let (t0, p0) = s[i - 1];
        let (t1, p1) = s[i];
        let a = if t1 > t0 { (t - t0) / (t1 - t0) } else { 0.0 };
        let q0 = DQuat::from_mat3(&p0.rotation);
        let q1 = DQuat::from_mat3(&p1.rotation);
        let q = q0.slerp(q1, a).normalize();
        Pose::new(
            glam::DMat3::from_quat(q),
            p0.translation.lerp(p1.translation, a),
        )
    }

    /// `root_from_frame` for each ancestor of `frame` (the frame itself first, with the identity).
    fn ancestors(&self, frame: &str, t: f64) -> Vec<(String, Pose)> {
        let mut out = vec![(frame.to_string(), Pose::IDENTITY)];
        let mut current = frame.to_string();
        let mut acc = Pose::IDENTITY; // ancestor_from_frame
        while let Some(edge) = self.edges.get(&current) {
            if out.len() > MAX_DEPTH || edge.samples.is_empty() {
                break;
            }
            acc = Self::edge_at(edge, t) * acc;
            current = edge.parent.clone();
            if out.iter().any(|(f, _)| *f == current) {
                break; // a loop
            }
            out.push((current.clone(), acc));
        }
        out
    }

    /// `target_from_source` at `t`, or why there is none.
    pub fn lookup(&self, target: &str, source: &str, t: f64) -> Result<Pose, String> {
        let up_source = self.ancestors(source, t);
        let up_target = self.ancestors(target, t);
        for (frame, ancestor_from_source) in &up_source {
            if let Some((_, ancestor_from_target)) = up_target.iter().find(|(f, _)| f == frame) {
                return Ok(ancestor_from_target.inverse() * *ancestor_from_source);
            }
        }
        let frames: Vec<String> = self.frames().into_iter().collect();
        Err(format!(
            "no chain of transforms from `{source}` to `{target}` (frames in /tf and /tf_static: {})",
            if frames.is_empty() {
                "none".to_string()
            } else {
                frames.join(", ")
            }
        ))
    }
}

/// A `TransformStamped`'s translation and quaternion as a pose; a non-unit quaternion is an
/// error.
///
/// A rotation that is a signed permutation of the axes within the precision of a quaternion
/// (every matrix entry within 1e-12 of 0 or ±1: a camera looking along an axis of the base
/// frame) is made exact, so that such a pose written to a bag reads back bit for bit (and a
/// replayed frame back-projects to the same points as the recorded one).
pub fn pose_of(translation: [f64; 3], rotation: [f64; 4]) -> Result<Pose, String> {
    let pose = Pose::from_quaternion(translation, rotation).map_err(|e| e.to_string())?;
    let m = pose.rotation.to_cols_array();
    let snap = |v: f64| {
        [0.0f64, 1.0, -1.0]
            .into_iter()
            .find(|&exact| (v - exact).abs() < 1e-12)
    };
    match m.iter().map(|&v| snap(v)).collect::<Option<Vec<f64>>>() {
        Some(exact) => {
            let mut cols = [0.0; 9];
            cols.copy_from_slice(&exact);
            Ok(Pose::new(
                glam::DMat3::from_cols_array(&cols),
                pose.translation,
            ))
        }
        None => Ok(pose),
    }
}

/// The translation and `[x, y, z, w]` quaternion of a pose.
pub fn parts_of(pose: &Pose) -> ([f64; 3], [f64; 4]) {
    let t: DVec3 = pose.translation;
    (t.to_array(), pose.quaternion())
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::DMat3;

    fn close(a: &Pose, b: &Pose) -> bool {
        let (dt, dr) = a.distance(b);
        dt < 1e-9 && dr < 1e-9
    }

    /// A camera looking along the base frame's axes reads back exactly from its quaternion;
    /// a tilted one within float noise.
    #[test]
    fn axis_aligned_rotations_round_trip_exactly() {
        let aligned = Pose::new(
            DMat3::from_cols(
                DVec3::new(-1.0, 0.0, 0.0),
                DVec3::new(0.0, 0.0, -1.0),
                DVec3::new(0.0, -1.0, 0.0),
            ),
            DVec3::new(0.0, 1.75, 0.1),
        );
        for r in [
            DMat3::IDENTITY,
            DMat3::from_rotation_z(std::f64::consts::FRAC_PI_2),
        ] {
            let pose = Pose::new(r * aligned.rotation, aligned.translation);
            let (t, q) = parts_of(&pose);
            let back = pose_of(t, q).unwrap();
            let exact = Pose::new(
                DMat3::from_cols_array(&pose.rotation.to_cols_array().map(f64::round)),
                pose.translation,
            );
            assert_eq!(back, exact);
        }
        let tilted = Pose::new(DMat3::from_rotation_x(0.3), DVec3::new(0.0, 1.7, 0.1));
        let (t, q) = parts_of(&tilted);
        assert!(close(&pose_of(t, q).unwrap(), &tilted));
    }

    #[test]
    fn chains_through_intermediate_frames_and_common_ancestors() {
        let mut tf = TfTree::new();
        let base_link_from_base =
            Pose::new(DMat3::from_rotation_z(std::f64::consts::PI), DVec3::ZERO);
        let link_from_cam_link = Pose::new(DMat3::from_rotation_x(0.3), DVec3::new(0.0, 1.7, 0.1));
        let cam_link_from_optical =
            Pose::new(DMat3::from_rotation_y(0.2), DVec3::new(0.0, 0.02, 0.0));
        tf.insert("base_link", "base", 0.0, base_link_from_base, true);
        tf.insert("base_link", "camera_link", 0.0, link_from_cam_link, true);
        tf.insert("camera_link", "optical", 0.0, cam_link_from_optical, true);
        let got = tf.lookup("base", "optical", 5.0).unwrap();
        let want = base_link_from_base.inverse() * link_from_cam_link * cam_link_from_optical;
        assert!(close(&got, &want));
        let back = tf.lookup("optical", "base", 5.0).unwrap();
        assert!(close(&back, &want.inverse()));
        assert!(close(
            &tf.lookup("base", "base", 0.0).unwrap(),
            &Pose::IDENTITY
        ));
        let e = tf.lookup("base", "nowhere", 0.0).unwrap_err();
        assert!(e.contains("nowhere") && e.contains("camera_link"), "{e}");
    }

    #[test]
    fn dynamic_transforms_are_interpolated_at_the_stamp() {
        let mut tf = TfTree::new();
        tf.insert(
            "base",
            "cam",
            1.0,
            Pose::from_translation(DVec3::new(0.0, 0.0, 0.0)),
            false,
        );
        tf.insert(
            "base",
            "cam",
            2.0,
            Pose::from_translation(DVec3::new(1.0, 0.0, 0.0)),
            false,
        );
        let p = tf.lookup("base", "cam", 1.25).unwrap();
        assert!((p.translation.x - 0.25).abs() < 1e-12);
        assert!((tf.lookup("base", "cam", 9.0).unwrap().translation.x - 1.0).abs() < 1e-12);
    }
}
