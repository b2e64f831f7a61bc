//! [`CollisionWorld`]: the fast collision checker — robot sphere model against the scene's
//! objects and against itself, for single configurations and, certified, for straight
//! joint-space segments (see the crate documentation for the guarantee).

mod batch;
mod grid;

pub use batch::{LANES, SCREEN_MARGIN};

use evade_kinematics::{Joints, Pose};
use glam::{DMat3, DVec3};

use crate::body::{MAX_LINKS, RobotBody};
use crate::shape::{Object, Shape};
use crate::{GeometryError, Scene};
use grid::Grid;

thread_local! {
    /// This thread's [`CheckWork`] so far.
    static WORK: std::cell::Cell<CheckWork> =
        const { std::cell::Cell::new(CheckWork { states: 0, evaluations: 0, screened: 0 }) };
    /// Posed sphere centres of the current check (scratch, one per thread).
    static POSED: std::cell::RefCell<Vec<DVec3>> = const { std::cell::RefCell::new(Vec::new()) };
    /// Per-link motion-bound sums of the current segment check (scratch, one per thread).
    static BOUNDS: std::cell::RefCell<SegmentScratch> =
        const { std::cell::RefCell::new(SegmentScratch::new()) };
}

/// Spheres per group of the bounding hierarchy.
const GROUP: usize = 4;
/// Most groups per link (larger links get larger groups).
const MAX_GROUPS_PER_LINK: usize = 16;

/// A segment check reports a collision where the robot comes within this many metres of an
/// obstacle (or of itself) without touching it: grazing closer than 1 µm is treated as contact,
/// which bounds the work of the certified check.
pub const MOTION_RESOLUTION: f64 = 1e-6;

/// Most pending intervals of one segment check (a full stack is reported as a collision).
const MOTION_STACK: usize = 128;

/// What a robot link touches.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum ContactKind {
    /// A scene object.
    Object,
    /// Another link of the robot (self-collision).
    Link,
    /// The configuration has a non-finite joint value.
    InvalidJoints,
    /// The robot body could not be built (the message is in `other`).
    NoRobot,
}

/// A collision: which link touches what.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Contact {
    /// The robot link (`wrist_2_link`, …).
    pub link: String,
    /// The object name, or the other link's name.
    pub other: String,
    /// Whether `other` is an object or a link.
    pub kind: ContactKind,
}

impl std::fmt::Display for Contact {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self.kind {
            ContactKind::Object => write!(f, "link {} with object `{}`", self.link, self.other),
            ContactKind::Link => write!(f, "link {} with link {}", self.link, self.other),
            ContactKind::InvalidJoints => write!(f, "joint values are not finite"),
            ContactKind::NoRobot => write!(f, "no robot body: {}", self.other),
        }
    }
}

/// The closest link–obstacle (or link–link) pair at one configuration
/// ([`CollisionWorld::nearest`]).
#[derive(Clone, Debug, PartialEq)]
pub struct Proximity {
    /// The pair: `contact.link` and `contact.other` (an object or, for a self pair, a link).
    pub contact: Contact,
    /// Signed distance of the sphere model to `other`, metres: the clearance when positive,
    /// minus the penetration depth when negative.
    pub distance: f64,
}

impl std::fmt::Display for Proximity {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        if self.distance < 0.0 {
            write!(
                f,
                "{}, penetration {:.1} mm",
                self.contact,
                -1e3 * self.distance
            )
        } else {
            write!(
                f,
                "{}, clearance {:.1} mm",
                self.contact,
                1e3 * self.distance
            )
        }
    }
}

/// What the fast checker has done on the calling thread since the thread started (every
/// world together): a machine-independent measure of a planner's collision-checking work, for
/// comparing planner versions on a loaded machine ([`CollisionWorld::thread_work`]).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct CheckWork {
    /// Exact configuration checks (`is_free`, `check`, and the end checks of segment checks).
    pub states: u64,
    /// Evaluations of the certified segment checks' interval search (each poses the body and
    /// bounds its clearance over an interval; about twice the cost of a state check on the
    /// MotionBenchMaker UR5 scenes).
    pub evaluations: u64,
    /// Configurations of the batched, sampled screens ([`CollisionWorld::motion_free_sampled`],
    /// [`CollisionWorld::all_free`]); eight are checked at once, so each costs a fraction of a
    /// state check.
    pub screened: u64,
}

#[inline(always)]
fn count_work(states: u64, evaluations: u64) {
    WORK.with(|w| {
        let c = w.get();
        w.set(CheckWork {
            states: c.states + states,
            evaluations: c.evaluations + evaluations,
            ..c
        });
    });
}

#[inline(always)]
fn count_screened(n: u64) {
    WORK.with(|w| {
        let c = w.get();
        w.set(CheckWork {
            screened: c.screened + n,
            ..c
        });
    });
}

/// Counters of a motion check.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct CheckStats {
    /// Configurations evaluated (exact end checks and clearance evaluations).
    pub states: u64,
}

#[derive(Clone, Debug)]
enum PrimKind {
    Box { half: DVec3 },
    Cylinder { radius: f64, half_height: f64 },
    Sphere,
    Capsule { radius: f64, half_length: f64 },
    Grid(Box<Grid>),
}

/// One object, ready for queries.
#[derive(Clone, Debug)]
struct Prim {
    /// Bounding sphere in the base frame.
    center: DVec3,
    radius: f64,
    /// `object_from_base`.
    rot: DMat3,
    trans: DVec3,
    /// `rot` is the identity (axis-aligned in the base frame): skip the rotation.
    aligned: bool,
    kind: PrimKind,
    /// Links allowed to touch it (bit per link index).
    allowed: u64,
    /// The same object in single precision, for the batched checks.
    lanes: batch::PrimLanes,
}

/// The motion bound of one link (or, restricted to the joints in between, of one
/// self-collision pair) along a segment: every sphere centre of the link stays within
/// `δ(h) = min(a·h + b·h²/2, c·h)` of where it is at the evaluated fraction, for fractions
/// within `h` of it (see the crate documentation).
#[derive(Clone, Copy, Debug, Default)]
struct Rate {
    a: f64,
    b: f64,
    c: f64,
}

impl Rate {
    /// The displacement bound `δ(h)`.
    #[inline(always)]
    fn delta(self, h: f64) -> f64 {
        (self.a * h + 0.5 * self.b * h * h).min(self.c * h)
    }

    /// The largest `h` with `δ(h) ≤ d` (`+∞` for a link that does not move).
    #[inline(always)]
    fn reach(self, d: f64) -> f64 {
        if self.c <= 0.0 {
            return f64::INFINITY;
        }
        let linear = d / self.c;
        let tight = if self.b > 0.0 {
            2.0 * d / (self.a + (self.a * self.a + 2.0 * self.b * d).sqrt())
        } else if self.a > 0.0 {
            d / self.a
        } else {
            f64::INFINITY
        };
        linear.max(tight)
    }
}

/// Per-thread scratch of a segment check: per link `l` and first joint `k`, the suffix sums
/// over joints `j ≥ k` of `|Δq_j|·R_{j,l}` (`g`) and `|Δq_j|·Σ_{i>j}|Δq_i|·R_{i,l}` (`b`),
/// fixed for the segment, and of `|Δq_j|·ρ_{j,l}` (`a`, at the evaluated configuration);
/// and the posed link bounding-sphere centres.
struct SegmentScratch {
    a: Vec<[f64; 7]>,
    b: Vec<[f64; 7]>,
    g: Vec<[f64; 7]>,
    centers: Vec<DVec3>,
    /// Per self pair `(a, b)`: the `(b, c)` coefficients of the bound with `a`'s spheres
    /// seen moving relative to `b` (fixed for the segment).
    back: Vec<(f64, f64)>,
}

impl SegmentScratch {
    const fn new() -> SegmentScratch {
        SegmentScratch {
            a: Vec::new(),
            b: Vec::new(),
            g: Vec::new(),
            centers: Vec::new(),
            back: Vec::new(),
        }
    }
}

/// `Σ_{j ∈ joints} |Δq_j|·min(ρ_j(c), lever_j)`, `ρ_j(c)` the distance from `c` to joint
/// `j`'s axis: the first-order motion bound of a sphere centre at `c`.
#[inline(always)]
fn point_rate(
    c: DVec3,
    axes: &[(DVec3, DVec3); 6],
    dq: &[f64; 6],
    lever: &[f64; 6],
    joints: std::ops::Range<usize>,
) -> f64 {
    let mut acc = 0.0;
    for j in joints {
        let (o, z) = axes[j];
        acc += dq[j] * (c - o).cross(z).length().min(lever[j]);
    }
    acc
}

/// What one evaluation of a segment check found at a fraction.
enum Evaluation {
    /// A sphere touches something there.
    Hit(usize, Hit),
    /// Free there, and free for every fraction within `reach` of it; `clearance` is the
    /// smallest clearance that limited `reach` (`+∞` when nothing did).
    Free { reach: f64, clearance: f64 },
}

#[derive(Clone, Copy, Debug, PartialEq)]
enum Hit {
    Object(usize),
    Link(usize),
}

#[inline(always)]
fn sq(x: f64) -> f64 {
    x * x
}

impl Prim {
    fn new(object: &Object) -> Prim {
        let object_from_base = object.pose.inverse();
        let (kind, local_center, radius) = match &object.shape {
            Shape::Box { size } => (
                PrimKind::Box { half: *size * 0.5 },
                DVec3::ZERO,
                object.shape.bounding_radius(),
            ),
            Shape::Cylinder { radius, height } => (
                PrimKind::Cylinder {
                    radius: *radius,
                    half_height: height * 0.5,
                },
                DVec3::ZERO,
                object.shape.bounding_radius(),
            ),
            Shape::Sphere { radius } => (PrimKind::Sphere, DVec3::ZERO, *radius),
            Shape::Capsule { radius, length } => (
                PrimKind::Capsule {
                    radius: *radius,
                    half_length: length * 0.5,
                },
                DVec3::ZERO,
                object.shape.bounding_radius(),
            ),
            Shape::Points { points, radius } => {
                let g = Grid::new(points, *radius, false);
                let (c, r) = (g.bound_center, g.bound_radius);
                (PrimKind::Grid(Box::new(g)), c, r)
            }
            Shape::Voxels {
                voxel_size,
                centers,
            } => {
                let g = Grid::new(centers, voxel_size * 0.5, true);
                let (c, r) = (g.bound_center, g.bound_radius);
                (PrimKind::Grid(Box::new(g)), c, r)
            }
        };
        let mut prim = Prim {
            center: object.pose.transform_point(local_center),
            radius: radius * (1.0 + 1e-12) + 1e-12,
            rot: object_from_base.rotation,
            trans: object_from_base.translation,
            aligned: object_from_base.rotation == DMat3::IDENTITY,
            kind,
            allowed: 0,
            lanes: batch::PrimLanes::EMPTY,
        };
        prim.lanes = batch::PrimLanes::new(&prim);
        prim
    }

    /// Whether the ball (`c` in the base frame, `r`) touches the object (distance ≤ 0).
    #[inline(always)]
    fn hits(&self, c: DVec3, r: f64) -> bool {
        if (c - self.center).length_squared() > sq(r + self.radius) {
            return false;
        }
        let p = if self.aligned {
            c + self.trans
        } else {
            self.rot * c + self.trans
        };
        match &self.kind {
            PrimKind::Sphere => true,
            PrimKind::Box { half } => (p.abs() - *half).max(DVec3::ZERO).length_squared() <= r * r,
            PrimKind::Cylinder {
                radius,
                half_height,
            } => {
                let rho2 = p.x * p.x + p.y * p.y;
                let dz = (p.z.abs() - half_height).max(0.0);
                let dr = if rho2 <= radius * radius {
                    0.0
                } else {
                    rho2.sqrt() - radius
                };
                dr * dr + dz * dz <= r * r
            }
            PrimKind::Capsule {
                radius,
                half_length,
            } => {
                let z = p.z.clamp(-half_length, *half_length);
                sq(p.x) + sq(p.y) + sq(p.z - z) <= sq(r + radius)
            }
            PrimKind::Grid(g) => g.intersects_ball(p, r),
        }
    }

    /// Signed distance from the ball to the object (exact; `limit` caps grid searches).
    fn distance(&self, c: DVec3, r: f64, limit: f64) -> f64 {
        let p = self.rot * c + self.trans;
        let d = match &self.kind {
            PrimKind::Sphere => (c - self.center).length() - self.radius,
            PrimKind::Box { half } => crate::query::distance_point_box(p, *half),
            PrimKind::Cylinder {
                radius,
                half_height,
            } => crate::query::distance_point_cylinder(p, *radius, *half_height),
            PrimKind::Capsule {
                radius,
                half_length,
            } => crate::query::distance_point_capsule(p, *radius, *half_length),
            PrimKind::Grid(g) => g.distance(p, limit + r),
        };
        d - r
    }
}

/// The fast collision checker of a robot body in a scene. `Send + Sync`; every query takes
/// `&self` and allocates nothing (except [`CollisionWorld::check`]'s names on a hit).
#[derive(Clone, Debug)]
pub struct CollisionWorld {
    body: RobotBody,
    /// The body in single precision for the batched checks (`batch.rs`).
    lanes: batch::BodyLanes,
    padding: f64,
    // Structure of arrays: the spheres of link `l` are `start[l]..start[l + 1]`, centres in
    // the link's moving frame.
    frame: Vec<usize>,
    start: Vec<usize>,
    sx: Vec<f64>,
    sy: Vec<f64>,
    sz: Vec<f64>,
    sr: Vec<f64>,
    bound_center: Vec<DVec3>,
    bound_radius: Vec<f64>,
    // Groups of up to `GROUP` consecutive spheres of one link with a bounding sphere each
    // (the middle level of the bounding hierarchy): link `l` owns groups
    // `group_start[l]..group_start[l + 1]`, group `g` owns spheres `gs[g]..gs[g + 1]`.
    group_start: Vec<usize>,
    gs: Vec<usize>,
    gc: Vec<DVec3>,
    gr: Vec<f64>,
    lever: Vec<[f64; 6]>,
    /// Per link: the largest distance from its bounding-sphere centre to a sphere centre.
    spread: Vec<f64>,
    /// Per link `l` and joint `j` at or after its frame: bound on the distance from joint
    /// `j`'s axis to any sphere centre of `l` (`l` seen as moving relative to later links).
    lever_back: Vec<[f64; 6]>,
    self_pairs: Vec<(usize, usize)>,
    objects: Vec<Object>,
    prims: Vec<Prim>,
    allowed: Vec<(String, String)>,
}

impl CollisionWorld {
    /// The world of a scene: its robot body (UR housings or URDF) and its objects, with the
    /// scene's allowed contacts (link–object, or link–link to disable a self pair).
    pub fn new(scene: &Scene) -> Result<CollisionWorld, GeometryError> {
        let body = scene.robot.body()?;
        CollisionWorld::from_body(body, &scene.objects, &scene.allowed_contacts)
    }

    /// A world from a body, objects (base frame) and allowed `(link, object-or-link)` pairs.
    pub fn from_body(
        mut body: RobotBody,
        objects: &[Object],
        allowed: &[(String, String)],
    ) -> Result<CollisionWorld, GeometryError> {
        for (link, other) in allowed {
            if body.link_index(link).is_none() {
                return Err(GeometryError::UnknownName {
                    kind: "link",
                    name: link.clone(),
                    hint: format!(
                        " in allowed contacts (links: {})",
                        body.link_names().collect::<Vec<_>>().join(", ")
                    ),
                });
            }
            if body.link_index(other).is_none() && !objects.iter().any(|o| &o.name == other) {
                return Err(GeometryError::UnknownName {
                    kind: "object",
                    name: other.clone(),
                    hint: " in allowed contacts (neither an object nor a link)".into(),
                });
            }
        }
        body.allow_self_pairs(allowed);
        let model = body.sphere_model();
        let mut w = CollisionWorld {
            frame: Vec::new(),
            start: vec![0],
            sx: Vec::new(),
            sy: Vec::new(),
            sz: Vec::new(),
            sr: Vec::new(),
            bound_center: Vec::new(),
            bound_radius: Vec::new(),
            group_start: vec![0],
            gs: vec![0],
            gc: Vec::new(),
            gr: Vec::new(),
            lever: body.lever_arms().to_vec(),
            spread: Vec::new(),
            lever_back: Vec::new(),
            self_pairs: model.self_pairs.clone(),
            objects: Vec::new(),
            prims: Vec::new(),
            allowed: allowed.to_vec(),
            padding: 0.0,
            lanes: batch::BodyLanes::default(),
            body: body.clone(),
        };
        for l in &model.links {
            w.frame.push(l.frame);
            let per_group = GROUP.max(l.spheres.len().div_ceil(MAX_GROUPS_PER_LINK));
            for chunk in l.spheres.chunks(per_group) {
                for s in chunk {
                    w.sx.push(s.center.x);
                    w.sy.push(s.center.y);
                    w.sz.push(s.center.z);
                    w.sr.push(s.radius);
                }
                let b = crate::body::bounding_sphere(chunk);
                w.gc.push(b.center);
                w.gr.push(b.radius);
                w.gs.push(w.sx.len());
            }
            w.group_start.push(w.gc.len());
            w.start.push(w.sx.len());
            w.bound_center.push(l.bound.center);
            w.bound_radius.push(l.bound.radius);
            let spread = l
                .spheres
                .iter()
                .map(|s| (s.center - l.bound.center).length())
                .fold(0.0, f64::max);
            w.spread.push(spread * (1.0 + 1e-12) + 1e-12);
            let offset = l
                .spheres
                .iter()
                .map(|s| s.center.length())
                .fold(l.bound.center.length(), f64::max);
            let axis_reach = body.axis_reach()[l.frame];
            w.lever_back.push(std::array::from_fn(|j| {
                if j >= l.frame {
                    (axis_reach[j] + offset) * (1.0 + 1e-12) + 1e-12
                } else {
                    0.0
                }
            }));
        }
        debug_assert!(w.frame.len() <= MAX_LINKS);
        w.lanes = batch::BodyLanes::new(&w);
        for o in objects {
            w.add_object(o.clone())?;
        }
        Ok(w)
    }

    /// The same world with every robot sphere grown by `padding` metres against objects
    /// (self-collision is not padded).
    pub fn with_padding(mut self, padding: f64) -> CollisionWorld {
        self.padding = if padding.is_finite() { padding } else { 0.0 };
        self
    }

    /// The padding in metres.
    pub fn padding(&self) -> f64 {
        self.padding
    }

    /// The robot body.
    pub fn body(&self) -> &RobotBody {
        &self.body
    }

    /// The objects, in insertion order.
    pub fn objects(&self) -> &[Object] {
        &self.objects
    }

    /// Adds an obstacle (e.g. from perception). Names must be unique; shapes valid.
    pub fn add_object(&mut self, object: Object) -> Result<(), GeometryError> {
        let key = format!("object `{}`", object.name);
        object
            .shape
            .validate()
            .map_err(|(k, m)| GeometryError::Invalid {
                path: "<world>".into(),
                key: format!("{key}.shape.{k}"),
                message: m,
            })?;
        if self.objects.iter().any(|o| o.name == object.name) {
            return Err(GeometryError::Invalid {
                path: "<world>".into(),
                key,
                message: "an object of that name is already in the world".into(),
            });
        }
        let mut prim = Prim::new(&object);
        for (link, other) in &self.allowed {
            if *other == object.name
                && let Some(i) = self.body.link_index(link)
            {
                prim.allowed |= 1u64 << i;
            }
        }
        self.objects.push(object);
        self.prims.push(prim);
        Ok(())
    }

    /// Removes an object by name; whether it was there.
    pub fn remove_object(&mut self, name: &str) -> bool {
        match self.objects.iter().position(|o| o.name == name) {
            Some(i) => {
                self.objects.remove(i);
                self.prims.remove(i);
                true
            }
            None => false,
        }
    }

    /// Allows `link` to touch object `object` from now on.
    pub fn allow_contact(&mut self, link: &str, object: &str) -> Result<(), GeometryError> {
        let li = self
            .body
            .link_index(link)
            .ok_or_else(|| GeometryError::UnknownName {
                kind: "link",
                name: link.into(),
                hint: String::new(),
            })?;
        let oi = self
            .objects
            .iter()
            .position(|o| o.name == object)
            .ok_or_else(|| GeometryError::UnknownName {
                kind: "object",
                name: object.into(),
                hint: String::new(),
            })?;
        self.prims[oi].allowed |= 1u64 << li;
        self.allowed.push((link.into(), object.into()));
        Ok(())
    }

    /// The core test: the first contact at the given frames (spheres grown by the padding
    /// against objects). Three levels: link bounding sphere, group bounding spheres,
    /// spheres; a link's sphere centres are posed once, and only when a group test needs
    /// them (into a per-thread scratch buffer, so no allocation after a thread's first call).
    #[inline]
    fn find_hit(&self, frames: &[Pose; 7]) -> Option<(usize, Hit)> {
        count_work(1, 0);
        POSED.with_borrow_mut(|posed| {
            if posed.len() < self.sx.len() {
                posed.resize(self.sx.len(), DVec3::ZERO);
            }
            self.find_hit_in(frames, posed)
        })
    }

    #[inline(always)]
    fn pose_link(&self, l: usize, frames: &[Pose; 7], posed: &mut [DVec3], done: &mut u64) {
        if *done & (1u64 << l) != 0 {
            return;
        }
        *done |= 1u64 << l;
        let f = &frames[self.frame[l]];
        let (x, y, z, t) = (
            f.rotation.x_axis,
            f.rotation.y_axis,
            f.rotation.z_axis,
            f.translation,
        );
        let range = self.start[l]..self.start[l + 1];
        for (((p, &sx), &sy), &sz) in posed[range.clone()]
            .iter_mut()
            .zip(&self.sx[range.clone()])
            .zip(&self.sy[range.clone()])
            .zip(&self.sz[range])
        {
            *p = x * sx + y * sy + z * sz + t;
        }
    }

    fn find_hit_in(&self, frames: &[Pose; 7], posed: &mut [DVec3]) -> Option<(usize, Hit)> {
        let nlinks = self.frame.len();
        let mut done = 0u64;
        let mut bc = [DVec3::ZERO; MAX_LINKS];
        for (l, c) in bc.iter_mut().enumerate().take(nlinks) {
            *c = frames[self.frame[l]].transform_point(self.bound_center[l]);
        }
        let obj_pad = self.padding;
        for l in 0..nlinks {
            let br = self.bound_radius[l] + obj_pad;
            let f = &frames[self.frame[l]];
            for (oi, prim) in self.prims.iter().enumerate() {
                if prim.allowed & (1u64 << l) != 0 || !prim.hits(bc[l], br) {
                    continue;
                }
                for g in self.group_start[l]..self.group_start[l + 1] {
                    let c = f.transform_point(self.gc[g]);
                    if !prim.hits(c, self.gr[g] + obj_pad) {
                        continue;
                    }
                    self.pose_link(l, frames, posed, &mut done);
                    let range = self.gs[g]..self.gs[g + 1];
                    for (&c, &r) in posed[range.clone()].iter().zip(&self.sr[range]) {
                        if prim.hits(c, r + obj_pad) {
                            return Some((l, Hit::Object(oi)));
                        }
                    }
                }
            }
        }
        let mut gcb = [DVec3::ZERO; MAX_GROUPS_PER_LINK];
        for &(a, b) in &self.self_pairs {
            if (bc[a] - bc[b]).length_squared() > sq(self.bound_radius[a] + self.bound_radius[b]) {
                continue;
            }
            let fa = &frames[self.frame[a]];
            let fb = &frames[self.frame[b]];
            let gb0 = self.group_start[b];
            let ngb = self.group_start[b + 1] - gb0;
            for (k, c) in gcb.iter_mut().enumerate().take(ngb) {
                *c = fb.transform_point(self.gc[gb0 + k]);
            }
            for ga in self.group_start[a]..self.group_start[a + 1] {
                let ca = fa.transform_point(self.gc[ga]);
                let ra = self.gr[ga];
                if (ca - bc[b]).length_squared() > sq(ra + self.bound_radius[b]) {
                    continue;
                }
                for (k, cb) in gcb.iter().enumerate().take(ngb) {
                    let gb = gb0 + k;
                    if (ca - *cb).length_squared() > sq(ra + self.gr[gb]) {
                        continue;
                    }
                    self.pose_link(a, frames, posed, &mut done);
                    self.pose_link(b, frames, posed, &mut done);
                    for i in self.gs[ga]..self.gs[ga + 1] {
                        let si = posed[i];
                        let ri = self.sr[i];
                        if (si - *cb).length_squared() > sq(ri + self.gr[gb]) {
                            continue;
                        }
                        let range = self.gs[gb]..self.gs[gb + 1];
                        for (&sj, &rj) in posed[range.clone()].iter().zip(&self.sr[range]) {
                            if (si - sj).length_squared() <= sq(ri + rj) {
                                return Some((a, Hit::Link(b)));
                            }
                        }
                    }
                }
            }
        }
        None
    }

    /// Suffix sums of `|Δq_j|·ρ_{j,l}` for link `l` at the evaluated configuration (once per
    /// evaluation: bit `l` of `done`): ρ is the distance from joint `j`'s axis to the link's
    /// bounding-sphere centre plus the spread of the sphere centres around it, never more
    /// than the configuration-independent lever arm.
    #[inline]
    fn tight_rates(
        &self,
        l: usize,
        axes: &[(DVec3, DVec3); 6],
        dq: &[f64; 6],
        bounds: &mut SegmentScratch,
        done: &mut u64,
    ) {
        if *done & (1u64 << l) != 0 {
            return;
        }
        *done |= 1u64 << l;
        let fl = self.frame[l];
        let bc = bounds.centers[l];
        let lever = &self.lever[l];
        let spread = self.spread[l];
        let mut acc = 0.0;
        let sums = &mut bounds.a[l];
        for j in (0..fl).rev() {
            let (o, z) = axes[j];
            let rho = ((bc - o).cross(z).length() + spread).min(lever[j]);
            acc += dq[j] * rho;
            sums[j] = acc;
        }
        for v in sums.iter_mut().skip(fl) {
            *v = 0.0;
        }
    }

    /// One evaluation of a segment check at the configuration whose moving frames are
    /// `frames`, for an interval of half-width `half` (in segment fraction) around it:
    /// either a contact there, or how far (in fraction) the motion stays free around it.
    ///
    /// Per link the bound `δ_l` of the crate documentation is formed from the distances of
    /// the link's bounding-sphere centre to the joint axes *at this configuration*; then the
    /// link's clearance to every object is found by branch and bound over the hierarchy —
    /// only up to `δ_l(half)`, the clearance that already certifies the whole interval, so
    /// far from obstacles the bounding spheres alone answer. Self-collision pairs likewise,
    /// with the bound of the joints between the two links.
    fn evaluate(
        &self,
        frames: &[Pose; 7],
        dq: &[f64; 6],
        half: f64,
        bounds: &mut SegmentScratch,
        posed: &mut [DVec3],
    ) -> Evaluation {
        let nlinks = self.frame.len();
        let axes = self.body.joint_axes(frames);
        let mut done = 0u64;
        let mut reach = f64::INFINITY;
        let mut limiting = f64::INFINITY;
        let obj_pad = self.padding;
        for l in 0..nlinks {
            let fl = self.frame[l];
            let f = &frames[fl];
            let bc = f.transform_point(self.bound_center[l]);
            bounds.centers[l] = bc;
        }
        // Tight per-link rates are formed only for links that need them (`tight` bit set).
        let mut tight = 0u64;
        for l in 0..nlinks {
            let fl = self.frame[l];
            let f = &frames[fl];
            let bc = bounds.centers[l];
            let br = self.bound_radius[l] + obj_pad;
            // First with the configuration-independent bound: far from every object, the
            // link needs nothing more.
            let loose = bounds.g[l][0] * half.min(reach);
            if !self
                .prims
                .iter()
                .any(|prim| prim.allowed & (1u64 << l) == 0 && prim.hits(bc, br + loose))
            {
                continue;
            }
            self.tight_rates(l, &axes, dq, bounds, &mut tight);
            let rate = Rate {
                a: bounds.a[l][0],
                b: bounds.b[l][0],
                c: bounds.g[l][0],
            };
            let lever = &self.lever[l];
            // Spheres farther than `lim` from everything cannot limit the reach below
            // `reach` (or the interval): the link's bound is above every sphere's.
            let mut lim = rate.delta(half.min(reach));
            for (oi, prim) in self.prims.iter().enumerate() {
                if prim.allowed & (1u64 << l) != 0 || !prim.hits(bc, br + lim) {
                    continue;
                }
                for g in self.group_start[l]..self.group_start[l + 1] {
                    let c = f.transform_point(self.gc[g]);
                    if !prim.hits(c, self.gr[g] + obj_pad + lim) {
                        continue;
                    }
                    self.pose_link(l, frames, posed, &mut done);
                    let range = self.gs[g]..self.gs[g + 1];
                    for (&c, &r) in posed[range.clone()].iter().zip(&self.sr[range]) {
                        if !prim.hits(c, r + obj_pad + lim) {
                            continue;
                        }
                        let d = prim.distance(c, r + obj_pad, lim);
                        if d <= 0.0 {
                            return Evaluation::Hit(l, Hit::Object(oi));
                        }
                        if d >= lim {
                            continue;
                        }
                        let sphere = Rate {
                            a: point_rate(c, &axes, dq, lever, 0..fl),
                            ..rate
                        };
                        let h = sphere.reach(d);
                        if h < half.min(reach) {
                            reach = h;
                            limiting = limiting.min(d);
                            lim = rate.delta(reach);
                        }
                    }
                }
            }
        }
        let mut gcb = [DVec3::ZERO; MAX_GROUPS_PER_LINK];
        for (p, &(a, b)) in self.self_pairs.iter().enumerate() {
            // Joints before link `a`'s frame move both links rigidly together and cannot
            // change their distance: only the joints in between count.
            let k = self.frame[a];
            let bound_gap =
                sq(self.bound_radius[a] + self.bound_radius[b] + bounds.g[b][k] * half.min(reach));
            if (bounds.centers[a] - bounds.centers[b]).length_squared() > bound_gap {
                continue;
            }
            self.tight_rates(b, &axes, dq, bounds, &mut tight);
            let bc = &bounds.centers;
            let rate = Rate {
                a: bounds.a[b][k],
                b: bounds.b[b][k],
                c: bounds.g[b][k],
            };
            let (back_b, back_c) = bounds.back[p];
            let mut lim = rate.delta(half.min(reach));
            if (bc[a] - bc[b]).length_squared()
                > sq(self.bound_radius[a] + self.bound_radius[b] + lim)
            {
                continue;
            }
            let fa = &frames[self.frame[a]];
            let fb = &frames[self.frame[b]];
            let gb0 = self.group_start[b];
            let ngb = self.group_start[b + 1] - gb0;
            for (k, c) in gcb.iter_mut().enumerate().take(ngb) {
                *c = fb.transform_point(self.gc[gb0 + k]);
            }
            let joints = self.frame[a]..self.frame[b];
            for ga in self.group_start[a]..self.group_start[a + 1] {
                let ca = fa.transform_point(self.gc[ga]);
                let ra = self.gr[ga];
                if (ca - bc[b]).length_squared() > sq(ra + self.bound_radius[b] + lim) {
                    continue;
                }
                for (k, cb) in gcb.iter().enumerate().take(ngb) {
                    let gb = gb0 + k;
                    if (ca - *cb).length_squared() > sq(ra + self.gr[gb] + lim) {
                        continue;
                    }
                    self.pose_link(a, frames, posed, &mut done);
                    self.pose_link(b, frames, posed, &mut done);
                    for i in self.gs[ga]..self.gs[ga + 1] {
                        let si = posed[i];
                        let ri = self.sr[i];
                        if (si - *cb).length_squared() > sq(ri + self.gr[gb] + lim) {
                            continue;
                        }
                        let range = self.gs[gb]..self.gs[gb + 1];
                        for (&sj, &rj) in posed[range.clone()].iter().zip(&self.sr[range]) {
                            let d2 = (si - sj).length_squared();
                            if d2 > sq(ri + rj + lim) {
                                continue;
                            }
                            let d = d2.sqrt() - ri - rj;
                            if d <= 0.0 {
                                return Evaluation::Hit(a, Hit::Link(b));
                            }
                            if d >= lim {
                                continue;
                            }
                            // The relative motion bounded both ways: b's sphere moving
                            // relative to a, or a's relative to b; either bound holds.
                            let forward = Rate {
                                a: point_rate(sj, &axes, dq, &self.lever[b], joints.clone()),
                                ..rate
                            };
                            let backward = Rate {
                                a: point_rate(si, &axes, dq, &self.lever_back[a], joints.clone()),
                                b: back_b,
                                c: back_c,
                            };
                            let h = forward.reach(d).max(backward.reach(d));
                            if h < half.min(reach) {
                                reach = h;
                                limiting = limiting.min(d);
                                lim = rate.delta(reach);
                            }
                        }
                    }
                }
            }
        }
        Evaluation::Free {
            reach,
            clearance: limiting,
        }
    }

    fn contact(&self, link: usize, hit: Hit) -> Contact {
        match hit {
            Hit::Object(o) => Contact {
                link: self.body.link_name(link).to_string(),
                other: self.objects[o].name.clone(),
                kind: ContactKind::Object,
            },
            Hit::Link(b) => Contact {
                link: self.body.link_name(link).to_string(),
                other: self.body.link_name(b).to_string(),
                kind: ContactKind::Link,
            },
        }
    }

    fn invalid_contact() -> Contact {
        Contact {
            link: String::new(),
            other: String::new(),
            kind: ContactKind::InvalidJoints,
        }
    }

    /// The calling thread's [`CheckWork`] so far (all worlds together); the difference of two
    /// readings is the work done in between.
    pub fn thread_work() -> CheckWork {
        WORK.with(|w| w.get())
    }

    /// Whether `q` is collision-free (non-finite joints are not).
    #[inline]
    pub fn is_free(&self, q: &Joints) -> bool {
        if !q.iter().all(|v| v.is_finite()) {
            return false;
        }
        self.find_hit(&self.body.frames(q)).is_none()
    }

    /// The first contact found at `q`, or `None` when free.
    pub fn check(&self, q: &Joints) -> Option<Contact> {
        if !q.iter().all(|v| v.is_finite()) {
            return Some(Self::invalid_contact());
        }
        self.find_hit(&self.body.frames(q))
            .map(|(l, h)| self.contact(l, h))
    }

    /// A lower bound on the distance between the robot's sphere model (grown by the
    /// padding) and everything it may not touch — objects and self-collision pairs —
    /// exact for the sphere model, negative when colliding, `+∞` in an empty world.
    pub fn clearance(&self, q: &Joints) -> f64 {
        if !q.iter().all(|v| v.is_finite()) {
            return f64::NEG_INFINITY;
        }
        self.closest(q).0
    }

    /// The closest pair at `q`: the link and the object (or the other link of a
    /// self-collision pair) of least signed distance between the sphere model (grown by the
    /// padding against objects) and what it may not touch, with that distance in metres —
    /// negative when they interpenetrate (its size is the penetration depth of the sphere
    /// model). The distance is [`CollisionWorld::clearance`]; `None` in an empty world or
    /// for non-finite joints.
    pub fn nearest(&self, q: &Joints) -> Option<Proximity> {
        if !q.iter().all(|v| v.is_finite()) {
            return None;
        }
        let (distance, which) = self.closest(q);
        which.map(|(l, h)| Proximity {
            contact: self.contact(l, h),
            distance,
        })
    }

    /// The least signed distance at finite `q` (`+∞` in an empty world) and the pair that
    /// has it: [`CollisionWorld::clearance`] and [`CollisionWorld::nearest`].
    fn closest(&self, q: &Joints) -> (f64, Option<(usize, Hit)>) {
        let frames = self.body.frames(q);
        let mut best = f64::INFINITY;
        let mut which: Option<(usize, Hit)> = None;
        let nlinks = self.frame.len();
        let pose = |l: usize, s: usize| {
            let f = &frames[self.frame[l]];
            f.transform_point(DVec3::new(self.sx[s], self.sy[s], self.sz[s]))
        };
        for l in 0..nlinks {
            let bc = frames[self.frame[l]].transform_point(self.bound_center[l]);
            for (oi, prim) in self.prims.iter().enumerate() {
                if prim.allowed & (1u64 << l) != 0 {
                    continue;
                }
                // Spheres lie inside the bound: skip links that cannot beat `best`.
                let lower =
                    (bc - prim.center).length() - prim.radius - self.bound_radius[l] - self.padding;
                if lower >= best {
                    continue;
                }
                for s in self.start[l]..self.start[l + 1] {
                    let d = prim.distance(pose(l, s), self.sr[s] + self.padding, best);
                    // A point or voxel set that finds nothing nearer than `best` returns about
                    // `best` (its limit plus the radius, less the radius), which can round a
                    // hair below it: only a real improvement names a new pair.
                    if d < best - 1e-12 {
                        best = d;
                        which = Some((l, Hit::Object(oi)));
                    }
                }
            }
        }
        for &(a, b) in &self.self_pairs {
            for i in self.start[a]..self.start[a + 1] {
                let ca = pose(a, i);
                for j in self.start[b]..self.start[b + 1] {
                    let d = (ca - pose(b, j)).length() - self.sr[i] - self.sr[j];
                    if d < best {
                        best = d;
                        which = Some((a, Hit::Link(b)));
                    }
                }
            }
        }
        (best, which)
    }

    /// Whether every configuration on the straight joint-space segment from `a` to `b` is
    /// free — certified, not sampled, by clearance stepping (see the crate documentation).
    /// Both ends are covered; motions that come within [`MOTION_RESOLUTION`] of a contact
    /// count as colliding.
    pub fn motion_free(&self, a: &Joints, b: &Joints) -> bool {
        let mut stats = CheckStats::default();
        self.search_motion(a, b, false, u64::MAX, &mut stats)
            .is_none()
    }

    /// [`CollisionWorld::motion_free`], counting evaluated configurations into `stats`.
    pub fn motion_free_stats(&self, a: &Joints, b: &Joints, stats: &mut CheckStats) -> bool {
        self.search_motion(a, b, false, u64::MAX, stats).is_none()
    }

    /// [`CollisionWorld::motion_free`] within a budget: `false` as well when certifying the
    /// segment would take more than `max_evaluations` configuration evaluations (a motion
    /// that grazes obstacles over a long stretch). Conservative — `true` still means every
    /// configuration is free — and bounded in time, for callers that would rather drop such a
    /// segment than pay for it (a path simplifier's shortcut candidates).
    pub fn motion_free_within(&self, a: &Joints, b: &Joints, max_evaluations: u64) -> bool {
        let mut stats = CheckStats::default();
        self.search_motion(a, b, false, max_evaluations, &mut stats)
            .is_none()
    }

    /// The earliest colliding fraction `t ∈ [0, 1]` on the segment and its contact, or
    /// `None` when [`CollisionWorld::motion_free`] would say free. Every configuration before
    /// `t` is free; at `t` the body touches (or comes within [`MOTION_RESOLUTION`] of) the
    /// reported obstacle — for a grazing motion, the obstacle of least clearance there.
    pub fn first_collision_on_motion(&self, a: &Joints, b: &Joints) -> Option<(f64, Contact)> {
        let mut stats = CheckStats::default();
        self.search_motion(a, b, true, u64::MAX, &mut stats)
            .map(|(t, hit)| match hit {
                Some((l, h)) => (t, self.contact(l, h)),
                None => (t, Self::invalid_contact()),
            })
    }

    #[allow(clippy::type_complexity)]
    fn search_motion(
        &self,
        a: &Joints,
        b: &Joints,
        earliest: bool,
        budget: u64,
        stats: &mut CheckStats,
    ) -> Option<(f64, Option<(usize, Hit)>)> {
        if !a.iter().chain(b.iter()).all(|v| v.is_finite()) {
            return Some((0.0, None));
        }
        // The start is exact only for the earliest contact's sake: the interval search
        // below certifies the closed segment, ends included, by itself.
        if earliest {
            stats.states += 1;
            if let Some(h) = self.find_hit(&self.body.frames(a)) {
                return Some((0.0, Some(h)));
            }
        }
        // The end first: a cheap rejection of most colliding segments.
        stats.states += 1;
        let found: Option<(f64, Option<(usize, Hit)>)> =
            self.find_hit(&self.body.frames(b)).map(|h| (1.0, Some(h)));
        if found.is_some() && !earliest {
            return found;
        }
        let dq: [f64; 6] = std::array::from_fn(|j| (b[j] - a[j]).abs());
        if dq.iter().all(|&d| d == 0.0) {
            return found;
        }
        BOUNDS.with_borrow_mut(|bounds| {
            POSED.with_borrow_mut(|posed| {
                if posed.len() < self.sx.len() {
                    posed.resize(self.sx.len(), DVec3::ZERO);
                }
                self.segment_bounds(&dq, bounds);
                let limit = stats.states.saturating_add(budget);
                self.search_intervals(a, b, &dq, earliest, limit, stats, bounds, posed, found)
            })
        })
    }

    /// The configuration-independent parts of the segment's motion bounds (`g`, `b` sums).
    fn segment_bounds(&self, dq: &[f64; 6], bounds: &mut SegmentScratch) {
        let nlinks = self.frame.len();
        bounds.a.resize(nlinks, [0.0; 7]);
        bounds.b.resize(nlinks, [0.0; 7]);
        bounds.g.resize(nlinks, [0.0; 7]);
        bounds.centers.resize(nlinks, DVec3::ZERO);
        for (l, lever) in self.lever.iter().enumerate() {
            let (g, bb) = (&mut bounds.g[l], &mut bounds.b[l]);
            g[6] = 0.0;
            bb[6] = 0.0;
            // `after` = Σ_{i>j} |Δq_i|·R_{i,l}.
            let mut after = 0.0;
            for j in (0..6).rev() {
                let step = dq[j] * lever[j];
                bb[j] = bb[j + 1] + dq[j] * after;
                g[j] = g[j + 1] + step;
                after += step;
            }
        }
        // Pair (a, b) seen the other way round: a's spheres move relative to b by the joints
        // in between, at most |Δq_j|·ρ_j each, and ρ_j (to joint j's axis, carried by the
        // joints before j) changes at most at Σ_{i<j} |Δq_i|·(R'_i + R'_j).
        bounds.back.clear();
        for &(a, b) in &self.self_pairs {
            let back = &self.lever_back[a];
            let (mut bb, mut c) = (0.0, 0.0);
            for j in self.frame[a]..self.frame[b] {
                c += dq[j] * back[j];
                let mut inner = 0.0;
                for i in self.frame[a]..j {
                    inner += dq[i] * (back[i] + back[j]);
                }
                bb += dq[j] * inner;
            }
            bounds.back.push((bb, c));
        }
    }

    /// The interval search of a segment check: every pending interval has free (covered)
    /// ends; its midpoint is evaluated, and what the evaluation does not cover is pushed
    /// back, earliest piece on top.
    #[allow(clippy::too_many_arguments, clippy::type_complexity)]
    fn search_intervals(
        &self,
        a: &Joints,
        b: &Joints,
        dq: &[f64; 6],
        earliest: bool,
        limit: u64,
        stats: &mut CheckStats,
        bounds: &mut SegmentScratch,
        posed: &mut [DVec3],
        mut found: Option<(f64, Option<(usize, Hit)>)>,
    ) -> Option<(f64, Option<(usize, Hit)>)> {
        let lerp = |t: f64| -> Joints { std::array::from_fn(|j| a[j] + (b[j] - a[j]) * t) };
        let mut stack = [(0.0f64, 0.0f64); MOTION_STACK];
        let mut len = 1;
        stack[0] = (0.0, 1.0);
        while len > 0 {
            len -= 1;
            let (t0, t1) = stack[len];
            let half = (t1 - t0) * 0.5;
            let tm = t0 + half;
            if stats.states >= limit {
                // Out of budget: not certified (never with `earliest`, whose budget is ∞).
                return Some((tm, None));
            }
            let frames = self.body.frames(&lerp(tm));
            stats.states += 1;
            count_work(0, 1);
            let hit = match self.evaluate(&frames, dq, half, bounds, posed) {
                Evaluation::Hit(l, h) => Some((l, h)),
                Evaluation::Free { reach, .. } if reach >= half => continue,
                Evaluation::Free { reach, clearance } => {
                    if clearance >= MOTION_RESOLUTION && len + 2 <= MOTION_STACK {
                        let (left, right) = (tm - reach, tm + reach);
                        if right < t1 {
                            stack[len] = (right, t1);
                            len += 1;
                        }
                        if left > t0 {
                            stack[len] = (t0, left);
                            len += 1;
                        }
                        continue;
                    }
                    // Grazing within the resolution (or out of stack): conservatively a
                    // collision, reported as the nearest contact the exact check sees.
                    Some(self.nearest_contact(&frames, posed))
                }
            };
            found = Some((tm, hit));
            if !earliest {
                return found;
            }
            // Everything still on the stack lies after `t1`: search only before `tm`.
            stack[0] = (t0, tm);
            len = 1;
        }
        found
    }

    /// The link and obstacle (object or link) closest to touching at `frames`, for a
    /// grazing report: the exact contact if there is one, else the pair of least clearance.
    fn nearest_contact(&self, frames: &[Pose; 7], posed: &mut [DVec3]) -> (usize, Hit) {
        if let Some(h) = self.find_hit_in(frames, posed) {
            return h;
        }
        let mut best = (f64::INFINITY, (0, Hit::Link(0)));
        let pose = |l: usize, s: usize| {
            frames[self.frame[l]].transform_point(DVec3::new(self.sx[s], self.sy[s], self.sz[s]))
        };
        for l in 0..self.frame.len() {
            for (oi, prim) in self.prims.iter().enumerate() {
                if prim.allowed & (1u64 << l) != 0 {
                    continue;
                }
                for s in self.start[l]..self.start[l + 1] {
                    let d = prim.distance(pose(l, s), self.sr[s] + self.padding, best.0);
                    if d < best.0 {
                        best = (d, (l, Hit::Object(oi)));
                    }
                }
            }
        }
        for &(a, b) in &self.self_pairs {
            for i in self.start[a]..self.start[a + 1] {
                for j in self.start[b]..self.start[b + 1] {
                    let d = (pose(a, i) - pose(b, j)).length() - self.sr[i] - self.sr[j];
                    if d < best.0 {
                        best = (d, (a, Hit::Link(b)));
                    }
                }
            }
        }
        best.1
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{RobotSpec, ToolGeometry};
    use evade_kinematics::RobotModel;

    /// A small deterministic generator (no dev-dependency needed inside the crate).
    struct Lcg(u64);

    impl Lcg {
        fn next(&mut self) -> f64 {
            self.0 = self
                .0
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (self.0 >> 11) as f64 / (1u64 << 53) as f64
        }
        fn range(&mut self, lo: f64, hi: f64) -> f64 {
            lo + (hi - lo) * self.next()
        }
    }

    fn urdf_body() -> RobotBody {
        crate::robots::UR5_ROBOTIQ85
            .body()
            .expect("the embedded UR5 URDF loads")
    }

    /// The law the certified check rests on: around an evaluated fraction `t_m`, every
    /// sphere centre stays within its bound `δ(h)` (per link, and per sphere with the
    /// configuration's distances to the joint axes), and for a self-collision pair the
    /// distance between two sphere centres changes by no more than the better of the two
    /// one-sided bounds.
    fn check_motion_bounds(world: &CollisionWorld, rng: &mut Lcg) {
        let body = &world.body;
        let mut scratch = SegmentScratch::new();
        for _ in 0..60 {
            let a: Joints = std::array::from_fn(|_| rng.range(-3.2, 3.2));
            let reach = [0.2, 1.0, 3.0][rng.0 as usize % 3];
            let b: Joints = std::array::from_fn(|j| a[j] + rng.range(-reach, reach));
            let dq: [f64; 6] = std::array::from_fn(|j| (b[j] - a[j]).abs());
            world.segment_bounds(&dq, &mut scratch);
            let lerp = |t: f64| -> Joints { std::array::from_fn(|j| a[j] + (b[j] - a[j]) * t) };
            let tm = rng.next();
            let frames = body.frames(&lerp(tm));
            let axes = body.joint_axes(&frames);
            let mut done = 0u64;
            for l in 0..world.frame.len() {
                scratch.centers[l] = frames[world.frame[l]].transform_point(world.bound_center[l]);
                world.tight_rates(l, &axes, &dq, &mut scratch, &mut done);
            }
            let at_m = body.spheres_at(&lerp(tm));
            for k in 1..=12 {
                let h = rng.next() * 0.6;
                let t = if k % 2 == 0 { tm + h } else { tm - h };
                let moved = body.spheres_at(&lerp(t));
                for (i, (p0, p)) in at_m.iter().zip(&moved).enumerate() {
                    let l = p.link;
                    let fl = world.frame[l];
                    let link = Rate {
                        a: scratch.a[l][0],
                        b: scratch.b[l][0],
                        c: scratch.g[l][0],
                    };
                    let sphere = Rate {
                        a: point_rate(p0.center, &axes, &dq, &world.lever[l], 0..fl),
                        ..link
                    };
                    let d = (p.center - p0.center).length();
                    assert!(
                        d <= link.delta(h) + 1e-9 && d <= sphere.delta(h) + 1e-9,
                        "{}: sphere {i} of {} moved {d} in {h}: bounds {} / {}",
                        body.name(),
                        body.link_name(l),
                        link.delta(h),
                        sphere.delta(h)
                    );
                }
                for (pi, &(la, lb)) in world.self_pairs.iter().enumerate() {
                    let joints = world.frame[la]..world.frame[lb];
                    let k0 = world.frame[la];
                    let forward_link = Rate {
                        a: scratch.a[lb][k0],
                        b: scratch.b[lb][k0],
                        c: scratch.g[lb][k0],
                    };
                    let (back_b, back_c) = scratch.back[pi];
                    for (i, si) in at_m.iter().enumerate().filter(|(_, s)| s.link == la) {
                        for (j, sj) in at_m.iter().enumerate().filter(|(_, s)| s.link == lb) {
                            let forward = Rate {
                                a: point_rate(
                                    sj.center,
                                    &axes,
                                    &dq,
                                    &world.lever[lb],
                                    joints.clone(),
                                ),
                                ..forward_link
                            };
                            let backward = Rate {
                                a: point_rate(
                                    si.center,
                                    &axes,
                                    &dq,
                                    &world.lever_back[la],
                                    joints.clone(),
                                ),
                                b: back_b,
                                c: back_c,
                            };
                            let before = (si.center - sj.center).length();
                            let after = (moved[i].center - moved[j].center).length();
                            let bound = forward.delta(h).min(backward.delta(h));
                            assert!(
                                (after - before).abs() <= bound + 1e-9
                                    && (after - before).abs() <= forward_link.delta(h) + 1e-9,
                                "{}: pair {} / {} changed {} in {h}: bound {bound}",
                                body.name(),
                                body.link_name(la),
                                body.link_name(lb),
                                (after - before).abs()
                            );
                        }
                    }
                }
            }
        }
    }

    #[test]
    fn motion_bounds_hold_along_segments() {
        let mut rng = Lcg(17);
        let tool = ToolGeometry {
            radius: 0.04,
            length: 0.155,
        };
        for body in [
            RobotBody::ur(&RobotModel::ur3(), Some(&tool)),
            RobotBody::ur(&RobotModel::builtin("ur10").expect("built-in model"), None),
            urdf_body(),
        ] {
            let world = CollisionWorld::from_body(body, &[], &[]).expect("an empty world");
            check_motion_bounds(&world, &mut rng);
        }
        // The scene path builds the same body as `RobotSpec::body`.
        assert!(RobotSpec::ur(RobotModel::ur3()).body().is_ok());
    }

    #[test]
    fn joint_axes_are_the_axes_the_frames_turn_about() {
        let mut rng = Lcg(3);
        for body in [RobotBody::ur(&RobotModel::ur3(), None), urdf_body()] {
            for _ in 0..20 {
                let q: Joints = std::array::from_fn(|_| rng.range(-3.0, 3.0));
                let axes = body.joint_axes(&body.frames(&q));
                for j in 0..6 {
                    // Turning joint j moves no point of its own axis, and moves frame 6.
                    let mut q2 = q;
                    q2[j] += 0.3;
                    let (f1, f2) = (body.frames(&q), body.frames(&q2));
                    let (o, z) = axes[j];
                    for k in j + 1..7 {
                        for p in [o, o + z * 0.2] {
                            let local = f1[k].inverse().transform_point(p);
                            let moved = f2[k].transform_point(local);
                            // A point fixed to frame k that lies on the axis stays put.
                            assert!(
                                (moved - p).length() < 1e-9,
                                "{} joint {j} frame {k}: {p} → {moved}",
                                body.name()
                            );
                        }
                    }
                }
            }
        }
    }
}
