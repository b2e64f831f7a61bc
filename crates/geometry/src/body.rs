//! [`RobotBody`]: a robot as a kinematic chain of six revolute joints plus a
//! [`SphereModel`] — the representation the checker, the planner and perception's
//! self-filter share, whether the robot is a built-in UR model or a URDF.
//!
//! A built-in UR body's spheres are generated from its housings ([`crate::ur_housings`]) by
//! [`cover`]: every point of every housing lies in a sphere of its link, and no sphere reaches
//! more than [`UR_MODEL_EXCESS`] (5 mm) beyond the link's housings (UR3 about 450 spheres with
//! the seed's tool, UR10 about 900). URDF bodies keep their own spheres, and their cylinders
//! and boxes get the coarse [`cover_shape`].

use evade_kinematics::{Arm, Joints, Pose, RobotModel, rotation_from_rotvec};
use glam::DVec3;
use serde::{Deserialize, Serialize};

use crate::housing::{Link, ur_housings};
use crate::shape::Shape;
use crate::{GeometryError, ToolGeometry};

pub mod cover;

/// Most spheres a body may have (the built-in UR10 with a tool has about 900).
pub const MAX_SPHERES: usize = 1024;
/// Most links with geometry a body may have (link sets are 64-bit masks).
pub const MAX_LINKS: usize = 64;

/// A sphere in a moving frame of the body.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct LocalSphere {
    /// Centre in the frame.
    pub center: DVec3,
    /// Radius, metres.
    pub radius: f64,
}

/// A sphere posed in the base frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PosedSphere {
    /// Index of its link in [`SphereModel::links`] (name: [`RobotBody::link_name`]).
    pub link: usize,
    /// Centre in the base frame.
    pub center: DVec3,
    /// Radius.
    pub radius: f64,
}

/// One link of a sphere model: the spheres fixed to one moving frame, and a sphere bounding
/// all of them.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SphereLink {
    /// Link name (`wrist_2_link`, …).
    pub name: String,
    /// Moving frame index: 0 = base, `k` = after joint `k` (1-based).
    pub frame: usize,
    /// Spheres in that frame.
    pub spheres: Vec<LocalSphere>,
    /// A sphere containing every sphere of the link (for early exit).
    pub bound: LocalSphere,
}

/// Per link a set of spheres and a bounding sphere, plus the self-collision pairs to check.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SphereModel {
    /// Links with geometry, in chain order.
    pub links: Vec<SphereLink>,
    /// Link index pairs `(a, b)` (frame of `a` ≤ frame of `b`) checked for self-collision: not adjacent, not on
    /// the same frame, not disabled by an SRDF, and not overlapping in the zero configuration.
    pub self_pairs: Vec<(usize, usize)>,
}

/// Spheres covering a shape placed at `frame_from_shape`, conservatively (every point of the
/// shape lies in at least one sphere). Cylinders are cut into slabs of height ≤ their
/// radius, each covered by its circumscribed sphere; capsules get spheres along the core
/// segment; boxes a grid of cells of edge ≤ their smallest edge; point and voxel sets one
/// sphere per element.
pub fn cover_shape(frame_from_shape: &Pose, shape: &Shape) -> Vec<LocalSphere> {
    // A relative and absolute margin against rounding.
    let grow = |r: f64| r * (1.0 + 1e-9) + 1e-9;
    let mut local: Vec<LocalSphere> = Vec::new();
    match shape {
        Shape::Sphere { radius } => local.push(LocalSphere {
            center: DVec3::ZERO,
            radius: grow(*radius),
        }),
        Shape::Cylinder { radius, height } => {
            let n = ((height / radius) - 1e-9).ceil().clamp(1.0, 256.0) as usize;
            let step = height / n as f64;
            let r = grow(radius.hypot(step * 0.5));
            for k in 0..n {
                let z = -height * 0.5 + (k as f64 + 0.5) * step;
                local.push(LocalSphere {
                    center: DVec3::new(0.0, 0.0, z),
                    radius: r,
                });
            }
        }
        Shape::Capsule { radius, length } => {
            let n = ((length / radius) - 1e-9).ceil().clamp(1.0, 256.0) as usize;
            let step = length / n as f64;
            let r = grow(radius.hypot(step * 0.5));
            for k in 0..=n {
                let z = -length * 0.5 + k as f64 * step;
                local.push(LocalSphere {
                    center: DVec3::new(0.0, 0.0, z),
                    radius: r,
                });
            }
        }
        Shape::Box { size } => {
            let m = size.min_element();
            let n = (*size / m - DVec3::splat(1e-9))
                .ceil()
                .clamp(DVec3::ONE, DVec3::splat(16.0));
            let cell = *size / n;
            let r = grow((cell * 0.5).length());
            for i in 0..n.x as usize {
                for j in 0..n.y as usize {
                    for k in 0..n.z as usize {
                        let c =
                            -*size * 0.5 + cell * (DVec3::new(i as f64, j as f64, k as f64) + 0.5);
                        local.push(LocalSphere {
                            center: c,
                            radius: r,
                        });
                    }
                }
            }
        }
        Shape::Points { points, radius } => {
            for p in points {
                local.push(LocalSphere {
                    center: *p,
                    radius: grow(*radius),
                });
            }
        }
        Shape::Voxels {
            voxel_size,
            centers,
        } => {
            for p in centers {
                local.push(LocalSphere {
                    center: *p,
                    radius: grow(voxel_size * 0.5 * 3f64.sqrt()),
                });
            }
        }
    }
    for s in &mut local {
        s.center = frame_from_shape.transform_point(s.center);
    }
    local
}

/// The most the built-in UR sphere models ([`RobotBody::ur`]) reach beyond the housings
/// they cover, metres (an exact bound: see [`cover`]).
pub const UR_MODEL_EXCESS: f64 = 0.005;

/// Spheres covering a shape placed at `frame_from_shape` that reach at most `excess` beyond
/// it: cylinders by [`cover::cover_cylinder`], a sphere by itself; other shapes (and a
/// cylinder no tight design covers) as [`cover_shape`] does.
pub fn cover_shape_tight(frame_from_shape: &Pose, shape: &Shape, excess: f64) -> Vec<LocalSphere> {
    let local = match shape {
        Shape::Cylinder { radius, height } => cover::cover_cylinder(*radius, *height, excess),
        _ => None,
    };
    match local {
        Some(mut spheres) => {
            for s in &mut spheres {
                s.center = frame_from_shape.transform_point(s.center);
            }
            spheres
        }
        None => {
            if matches!(shape, Shape::Cylinder { .. }) {
                tracing::warn!("no tight sphere cover for {shape:?}: using the coarse one");
            }
            cover_shape(frame_from_shape, shape)
        }
    }
}

/// Spheres covering housing `h` of a link whose housings are `own` (in the link's frame),
/// each reaching at most `excess` beyond their union: [`cover_shape_tight`], or where an end
/// of a cylinder lies inside another of the link's housings the cheaper
/// [`cover::cover_cylinder_open`] layout, kept only if every sphere's radius is at most the
/// depth of its centre inside one of `own` plus `excess` (which bounds its excess exactly).
fn cover_housing(h: &crate::Housing, own: &[&crate::Housing], excess: f64) -> Vec<LocalSphere> {
    let Shape::Cylinder { radius, height } = h.shape else {
        return cover_shape_tight(&h.frame_from_shape, &h.shape, excess);
    };
    let inverse: Vec<Pose> = own.iter().map(|o| o.frame_from_shape.inverse()).collect();
    let depth = |p: DVec3| {
        own.iter()
            .zip(&inverse)
            .map(|(o, inv)| -o.shape.signed_distance(inv.transform_point(p)))
            .fold(f64::NEG_INFINITY, f64::max)
    };
    let mut best: Option<Vec<LocalSphere>> = None;
    for open in [[true, true], [true, false], [false, true]] {
        let Some(mut spheres) = cover::cover_cylinder_open(radius, height, excess, open) else {
            continue;
        };
        for s in &mut spheres {
            s.center = h.frame_from_shape.transform_point(s.center);
        }
        let bounded = spheres
            .iter()
            .all(|s| s.radius <= depth(s.center) + excess * (1.0 + 1e-6));
        if bounded && best.as_ref().is_none_or(|b| spheres.len() < b.len()) {
            best = Some(spheres);
        }
    }
    best.unwrap_or_else(|| cover_shape_tight(&h.frame_from_shape, &h.shape, excess))
}

/// `spheres` in a spatially coherent order: split at the median along the longest side of
/// their centres' bounding box, recursively, halves in turn. The checker bounds runs of
/// consecutive spheres of a link with one sphere each (its middle level of the hierarchy), so
/// neighbours in this order should be neighbours in space.
fn spatial_order(mut spheres: Vec<LocalSphere>) -> Vec<LocalSphere> {
    fn split(s: &mut [LocalSphere]) {
        if s.len() <= 2 {
            return;
        }
        let (mut lo, mut hi) = (DVec3::splat(f64::INFINITY), DVec3::splat(f64::NEG_INFINITY));
        for x in s.iter() {
            lo = lo.min(x.center);
            hi = hi.max(x.center);
        }
        let ext = hi - lo;
        let axis = if ext.x >= ext.y && ext.x >= ext.z {
            0
        } else if ext.y >= ext.z {
            1
        } else {
            2
        };
        s.sort_by(|a, b| a.center[axis].total_cmp(&b.center[axis]));
        let mid = s.len() / 2;
        let (a, b) = s.split_at_mut(mid);
        split(a);
        split(b);
    }
    split(&mut spheres);
    spheres
}

/// A sphere containing all of `spheres` (centre of their bounding box).
pub fn bounding_sphere(spheres: &[LocalSphere]) -> LocalSphere {
    let mut lo = DVec3::splat(f64::INFINITY);
    let mut hi = DVec3::splat(f64::NEG_INFINITY);
    for s in spheres {
        lo = lo.min(s.center - DVec3::splat(s.radius));
        hi = hi.max(s.center + DVec3::splat(s.radius));
    }
    let center = (lo + hi) * 0.5;
    let radius = spheres
        .iter()
        .map(|s| (s.center - center).length() + s.radius)
        .fold(0.0, f64::max);
    LocalSphere {
        center,
        radius: radius * (1.0 + 1e-12) + 1e-12,
    }
}

/// One revolute joint of a general chain: `frame_k = frame_{k−1} · parent_from_joint ·
/// Rot(axis, q_k)`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct ChainJoint {
    pub parent_from_joint: Pose,
    pub axis: DVec3,
}

#[derive(Clone, Debug, PartialEq)]
enum Chain {
    Ur(Box<Arm>),
    General(Box<[ChainJoint; 6]>),
}

/// A robot's collision body: its forward kinematics to seven moving frames (base and the
/// frames after each joint) and its [`SphereModel`].
#[derive(Clone, Debug, PartialEq)]
pub struct RobotBody {
    name: String,
    base_frame: String,
    chain: Chain,
    model: SphereModel,
    limits: [[f64; 2]; 6],
    joint_names: [String; 6],
    /// `reach[j][k]`: bound on the distance from joint `j`'s axis to the origin of frame `k`.
    reach: [[f64; 7]; 6],
    /// `axis_reach[k][j]` (`j ≥ k`): bound on the distance from frame `k`'s origin to joint
    /// `j`'s axis.
    axis_reach: [[f64; 6]; 7],
    /// Per link and joint: bound on the distance from the joint axis to any sphere centre.
    lever: Vec<[f64; 6]>,
}

/// A link of a body under construction.
pub(crate) struct LinkGeometry {
    pub name: String,
    pub frame: usize,
    pub spheres: Vec<LocalSphere>,
}

/// One joint of a body's chain in the form every chain takes: the frame after joint `i` is
/// `frame_i · pre · Rz(q_i) · post` (for a UR body the DH step `Rz(θ)·Tz(d)·Tx(a)·Rx(α)`,
/// `pre` the identity; for a URDF joint about axis `a`, `pre = parent_from_joint · Q` and
/// `post = Qᵀ` with `Q·z = a`). The batched checker poses eight configurations at once with
/// it ([`CollisionWorld::motion_free_sampled`](crate::CollisionWorld::motion_free_sampled)).
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct ChainStep {
    pub pre: Pose,
    /// `pre` is the identity (skip it).
    pub pre_identity: bool,
    pub post: Pose,
    /// `post` is the identity (skip it).
    pub post_identity: bool,
    /// The joint turns its frame (a zero axis does not).
    pub turns: bool,
}

/// Which sphere cover of the UR housings a built-in body uses.
///
/// Both cover the housings, so a path valid for either is safe for the arm. They trade
/// tightness for checking cost (UR3, seed gripper): [`CollisionModel::Fast`] has 41 spheres
/// reaching 20–50 mm beyond the housings; [`CollisionModel::Tight`] about 500 reaching at
/// most [`UR_MODEL_EXCESS`] (5 mm) beyond them, which opens narrow passages the real arm can
/// take (obstacles 1–3 cm from its path) at 4–15× the checking cost.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum CollisionModel {
    /// Few large spheres per housing ([`cover_shape`]); the default.
    #[default]
    Fast,
    /// Many small spheres within 5 mm of the housings ([`cover`]).
    Tight,
}

impl CollisionModel {
    /// Parses `fast` or `tight`.
    pub fn parse(s: &str) -> Option<CollisionModel> {
        match s {
            "fast" => Some(CollisionModel::Fast),
            "tight" => Some(CollisionModel::Tight),
            _ => None,
        }
    }
}

impl RobotBody {
    /// The built-in body of a UR model with the default [`CollisionModel::Fast`] cover (see
    /// [`RobotBody::ur_with`]).
    pub fn ur(model: &RobotModel, tool: Option<&ToolGeometry>) -> RobotBody {
        RobotBody::ur_with(model, tool, CollisionModel::Fast)
    }

    /// The built-in body of a UR model: its housings ([`ur_housings`]) covered by spheres
    /// as `cover` says (for [`CollisionModel::Tight`], reaching at most [`UR_MODEL_EXCESS`]
    /// beyond them, [`cover`]), the tool (if any) on `tool0`. Self-collision: links not
    /// adjacent in the chain `base_link … wrist_3_link, tool0` and not overlapping at the
    /// zero configuration.
    pub fn ur_with(
        model: &RobotModel,
        tool: Option<&ToolGeometry>,
        cover: CollisionModel,
    ) -> RobotBody {
        let housings = ur_housings(model, tool);
        let mut links: Vec<LinkGeometry> = Vec::new();
        for link in Link::ALL {
            let own: Vec<&crate::Housing> = housings.iter().filter(|h| h.link == link).collect();
            let spheres: Vec<LocalSphere> = match cover {
                CollisionModel::Fast => own
                    .iter()
                    .flat_map(|h| cover_shape(&h.frame_from_shape, &h.shape))
                    .collect(),
                CollisionModel::Tight => spatial_order(
                    own.iter()
                        .flat_map(|h| cover_housing(h, &own, UR_MODEL_EXCESS))
                        .collect(),
                ),
            };
            if !spheres.is_empty() {
                links.push(LinkGeometry {
                    name: link.name().to_string(),
                    frame: link.frame(),
                    spheres,
                });
            }
        }
        let adjacent: Vec<(String, String)> = Link::ALL
            .windows(2)
            .map(|w| (w[0].name().to_string(), w[1].name().to_string()))
            .collect();
        let dh = &model.dh;
        let a = [0.0, dh.a2, dh.a3, 0.0, 0.0, 0.0];
        let d = [dh.d1, 0.0, 0.0, dh.d4, dh.d5, dh.d6];
        let mut reach = [[0.0; 7]; 6];
        for (j, row) in reach.iter_mut().enumerate() {
            let mut acc = a[j].abs();
            row[j + 1] = acc;
            for k in j + 2..7 {
                acc += a[k - 1].hypot(d[k - 1]);
                row[k] = acc;
            }
        }
        // Joint j turns about z of frame j, through its origin; frame m is |(a, d)| of
        // step m from frame m − 1.
        let mut axis_reach = [[0.0; 6]; 7];
        for (k, row) in axis_reach.iter_mut().enumerate() {
            let mut acc = 0.0;
            for (j, v) in row.iter_mut().enumerate().skip(k) {
                if j > k {
                    acc += a[j - 1].hypot(d[j - 1]);
                }
                *v = acc;
            }
        }
        let names = evade_kinematics::UR_JOINT_NAMES.map(String::from);
        // Built-in models are valid and have < 64 links and few spheres.
        Self::assemble(
            model.name.clone(),
            "base_link".to_string(),
            Chain::Ur(Box::new(Arm::without_tool(model.clone()))),
            links,
            &adjacent,
            &[],
            model.position_limits,
            names,
            reach,
            axis_reach,
        )
        .unwrap_or_else(|e| unreachable!("built-in body is valid: {e}"))
    }

    /// The body a scene's robot spec describes (same as [`crate::RobotSpec::body`]).
    pub fn from_spec(spec: &crate::RobotSpec) -> Result<RobotBody, GeometryError> {
        spec.body()
    }

    /// A body from a general chain (the URDF reader's entry point).
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn general(
        name: String,
        base_frame: String,
        joints: [ChainJoint; 6],
        links: Vec<LinkGeometry>,
        adjacent: &[(String, String)],
        disabled: &[(String, String)],
        limits: [[f64; 2]; 6],
        joint_names: [String; 6],
    ) -> Result<RobotBody, GeometryError> {
        let mut reach = [[0.0; 7]; 6];
        for (j, row) in reach.iter_mut().enumerate() {
            let mut acc = 0.0;
            for k in j + 2..7 {
                acc += joints[k - 1].parent_from_joint.translation.length();
                row[k] = acc;
            }
        }
        // Joint j's axis passes through the origin of frame j + 1.
        let mut axis_reach = [[0.0; 6]; 7];
        for (k, row) in axis_reach.iter_mut().enumerate() {
            let mut acc = 0.0;
            for (j, v) in row.iter_mut().enumerate().skip(k) {
                acc += joints[j].parent_from_joint.translation.length();
                *v = acc;
            }
        }
        Self::assemble(
            name,
            base_frame,
            Chain::General(Box::new(joints)),
            links,
            adjacent,
            disabled,
            limits,
            joint_names,
            reach,
            axis_reach,
        )
    }

    #[allow(clippy::too_many_arguments)]
    fn assemble(
        name: String,
        base_frame: String,
        chain: Chain,
        links: Vec<LinkGeometry>,
        adjacent: &[(String, String)],
        disabled: &[(String, String)],
        limits: [[f64; 2]; 6],
        joint_names: [String; 6],
        reach: [[f64; 7]; 6],
        axis_reach: [[f64; 6]; 7],
    ) -> Result<RobotBody, GeometryError> {
        let total: usize = links.iter().map(|l| l.spheres.len()).sum();
        if links.len() > MAX_LINKS || total > MAX_SPHERES {
            return Err(GeometryError::Robot {
                path: name,
                message: format!(
                    "{} links with {total} spheres: at most {MAX_LINKS} links and \
                     {MAX_SPHERES} spheres are supported",
                    links.len()
                ),
            });
        }
        let sphere_links: Vec<SphereLink> = links
            .into_iter()
            .map(|l| SphereLink {
                bound: bounding_sphere(&l.spheres),
                name: l.name,
                frame: l.frame,
                spheres: l.spheres,
            })
            .collect();
        let lever = sphere_links
            .iter()
            .map(|l| {
                let offset = l
                    .spheres
                    .iter()
                    .map(|s| s.center.length())
                    .fold(l.bound.center.length(), f64::max);
                std::array::from_fn(|j| {
                    if l.frame > j {
                        reach[j][l.frame] + offset
                    } else {
                        0.0
                    }
                })
            })
            .collect();
        let mut body = RobotBody {
            base_frame,
            name,
            chain,
            model: SphereModel {
                links: sphere_links,
                self_pairs: Vec::new(),
            },
            limits,
            joint_names,
            reach,
            axis_reach,
            lever,
        };
        let pair_named = |list: &[(String, String)], a: &str, b: &str| {
            list.iter()
                .any(|(x, y)| (x == a && y == b) || (x == b && y == a))
        };
        let zero = body.spheres_at(&[0.0; 6]);
        let links = &body.model.links;
        let mut pairs = Vec::new();
        for a in 0..links.len() {
            for b in a + 1..links.len() {
                let (la, lb) = (&links[a], &links[b]);
                if la.frame == lb.frame
                    || pair_named(adjacent, &la.name, &lb.name)
                    || pair_named(disabled, &la.name, &lb.name)
                {
                    continue;
                }
                let overlap = zero.iter().filter(|s| s.link == a).any(|sa| {
                    zero.iter()
                        .filter(|s| s.link == b)
                        .any(|sb| (sa.center - sb.center).length() < sa.radius + sb.radius)
                });
                if overlap {
                    tracing::debug!(
                        "{}: {} and {} overlap at the zero configuration: never checked",
                        body.name,
                        la.name,
                        lb.name
                    );
                    continue;
                }
                // Deeper link second: the motion check inflates pairs by the joints between.
                if la.frame <= lb.frame {
                    pairs.push((a, b));
                } else {
                    pairs.push((b, a));
                }
            }
        }
        body.model.self_pairs = pairs;
        Ok(body)
    }

    /// Model or robot name.
    pub fn name(&self) -> &str {
        &self.name
    }

    /// Name of the body's base frame: `base_link` for UR bodies, the root link of a URDF.
    pub fn base_frame_name(&self) -> &str {
        &self.base_frame
    }

    /// The sphere model.
    pub fn sphere_model(&self) -> &SphereModel {
        &self.model
    }

    /// Names of the links with geometry, in model order.
    pub fn link_names(&self) -> impl Iterator<Item = &str> {
        self.model.links.iter().map(|l| l.name.as_str())
    }

    /// Name of link `index`.
    pub fn link_name(&self, index: usize) -> &str {
        &self.model.links[index].name
    }

    /// Index of a link by name.
    pub fn link_index(&self, name: &str) -> Option<usize> {
        self.model.links.iter().position(|l| l.name == name)
    }

    /// Joint names (UR description names for built-in bodies, the URDF's otherwise).
    pub fn joint_names(&self) -> &[String; 6] {
        &self.joint_names
    }

    /// Joint position limits `[lower, upper]`, radians.
    pub fn position_limits(&self) -> [[f64; 2]; 6] {
        self.limits
    }

    /// The UR arm behind a built-in body (`None` for a URDF body).
    pub fn arm(&self) -> Option<&Arm> {
        match &self.chain {
            Chain::Ur(arm) => Some(arm),
            Chain::General(_) => None,
        }
    }

    /// Per link (model order) and joint: an upper bound, valid in every configuration, on the
    /// distance from the joint's axis to any sphere centre of the link (0 where the joint
    /// does not move the link). The certified motion check rests on these.
    pub fn lever_arms(&self) -> &[[f64; 6]] {
        &self.lever
    }

    /// `reach[j][k]`: bound on the distance from joint `j`'s axis to frame `k`'s origin.
    pub fn frame_reach(&self) -> &[[f64; 7]; 6] {
        &self.reach
    }

    /// `axis_reach[k][j]` for `j ≥ k`: an upper bound, valid in every configuration, on the
    /// distance from frame `k`'s origin to joint `j`'s axis (0 for `j < k`). The certified
    /// motion check uses it to bound how a later joint's axis moves relative to link `k`.
    pub fn axis_reach(&self) -> &[[f64; 6]; 7] {
        &self.axis_reach
    }

    /// The seven moving frames at `q` in the base frame: `[0]` the base (identity), `[k]` the
    /// frame after joint `k` (for a UR body the standard DH frames, `[6]` the flange).
    #[inline]
    pub fn frames(&self, q: &Joints) -> [Pose; 7] {
        match &self.chain {
            // The kinematics crate's DH chain (vector trig, the UR α column multiplied out).
            Chain::Ur(arm) => arm.link_frames(q).frames,
            Chain::General(joints) => {
                let mut f = [Pose::IDENTITY; 7];
                for (i, j) in joints.iter().enumerate() {
                    // parent_from_joint · Rot(axis, q) in one step (the axis is a unit
                    // vector, or zero for a joint that turns nothing).
                    let turn = if j.axis == DVec3::ZERO {
                        rotation_from_rotvec(DVec3::ZERO)
                    } else {
                        glam::DMat3::from_axis_angle(j.axis, q[i])
                    };
                    let joint = Pose {
                        rotation: j.parent_from_joint.rotation * turn,
                        translation: j.parent_from_joint.translation,
                    };
                    f[i + 1] = f[i] * joint;
                }
                f
            }
        }
    }

    /// The chain as six [`ChainStep`]s (the same frames as [`RobotBody::frames`], to rounding).
    pub(crate) fn chain_steps(&self) -> [ChainStep; 6] {
        let is_identity =
            |p: &Pose| p.rotation == glam::DMat3::IDENTITY && p.translation == DVec3::ZERO;
        match &self.chain {
            Chain::Ur(_) => {
                // q = 0: Rz(0) is the identity, so the constant part is frame_i⁻¹ · frame_{i+1}.
                let f = self.frames(&[0.0; 6]);
                std::array::from_fn(|i| {
                    let post = f[i].inverse() * f[i + 1];
                    ChainStep {
                        pre: Pose::IDENTITY,
                        pre_identity: true,
                        post,
                        post_identity: is_identity(&post),
                        turns: true,
                    }
                })
            }
            Chain::General(joints) => std::array::from_fn(|i| {
                let j = &joints[i];
                if j.axis == DVec3::ZERO {
                    return ChainStep {
                        pre: j.parent_from_joint,
                        pre_identity: is_identity(&j.parent_from_joint),
                        post: Pose::IDENTITY,
                        post_identity: true,
                        turns: false,
                    };
                }
                let a = j.axis.normalize();
                // Q = (u, a × u, a): a rotation taking z to the axis (the identity for z).
                let q = if a == DVec3::Z {
                    glam::DMat3::IDENTITY
                } else {
                    let u = a.any_orthonormal_vector();
                    glam::DMat3::from_cols(u, a.cross(u), a)
                };
                let pre = Pose {
                    rotation: j.parent_from_joint.rotation * q,
                    translation: j.parent_from_joint.translation,
                };
                let post = Pose {
                    rotation: q.transpose(),
                    translation: DVec3::ZERO,
                };
                ChainStep {
                    pre,
                    pre_identity: is_identity(&pre),
                    post,
                    post_identity: is_identity(&post),
                    turns: true,
                }
            }),
        }
    }

    /// The six joint axes in the base frame for the moving frames `frames` (as
    /// [`RobotBody::frames`] returns them): per joint a point on the axis and its unit
    /// direction. Joint `j` (0-based) moves frames `j + 1 ..= 6`.
    #[inline]
    pub fn joint_axes(&self, frames: &[Pose; 7]) -> [(DVec3, DVec3); 6] {
        match &self.chain {
            // DH: joint `j + 1` turns about `z` of frame `j`, through its origin.
            Chain::Ur(_) => {
                std::array::from_fn(|j| (frames[j].translation, frames[j].rotation.z_axis))
            }
            Chain::General(joints) => std::array::from_fn(|j| {
                let joint = frames[j] * joints[j].parent_from_joint;
                (
                    joint.translation,
                    (joint.rotation * joints[j].axis).normalize_or_zero(),
                )
            }),
        }
    }

    /// Every sphere posed at `q` (appended to `out`, which is cleared first).
    pub fn spheres_at_into(&self, q: &Joints, out: &mut Vec<PosedSphere>) {
        out.clear();
        let frames = self.frames(q);
        for (i, l) in self.model.links.iter().enumerate() {
            let f = &frames[l.frame];
            out.extend(l.spheres.iter().map(|s| PosedSphere {
                link: i,
                center: f.transform_point(s.center),
                radius: s.radius,
            }));
        }
    }

    /// Every sphere posed at `q`.
    pub fn spheres_at(&self, q: &Joints) -> Vec<PosedSphere> {
        let mut out = Vec::new();
        self.spheres_at_into(q, &mut out);
        out
    }

    /// Every link's bounding sphere posed at `q` (`link` = link index).
    pub fn bounds_at(&self, q: &Joints) -> Vec<PosedSphere> {
        let frames = self.frames(q);
        self.model
            .links
            .iter()
            .enumerate()
            .map(|(i, l)| PosedSphere {
                link: i,
                center: frames[l.frame].transform_point(l.bound.center),
                radius: l.bound.radius,
            })
            .collect()
    }

    /// Removes self-collision pairs named in `allowed` (link name pairs, either order).
    pub fn allow_self_pairs(&mut self, allowed: &[(String, String)]) {
        let links = &self.model.links;
        self.model.self_pairs.retain(|&(a, b)| {
            let (na, nb) = (&links[a].name, &links[b].name);
            !allowed
                .iter()
                .any(|(x, y)| (x == na && y == nb) || (x == nb && y == na))
        });
    }
}
