//! # evade-geometry
//!
//! Everything evade knows about *space*: the cell the robot works in, the robot's own body as
//! collision geometry, and the questions the planner, the simulated controller and perception
//! ask of them ("is this configuration free?", "is every configuration on this segment free?",
//! "how far is the arm from everything?").
//!
//! - [`Scene`] (TOML, JSON accepted; [`Scene::seed_cell`] is the seed's cell): the robot
//!   ([`RobotSpec`]: a UR model or a URDF + SRDF, base pose, TCP, tool) and named [`Object`]s
//!   with a [`Shape`] (box, cylinder, sphere, capsule, point set, voxel set), plus the
//!   allowed-contact list (the base stands on the table).
//! - [`housing`]: the UR link housings as primitives attached to the DH frames
//!   ([`ur_housings`]), with the dimensions used for each model documented there. The camera
//!   renders exactly these.
//! - [`RobotBody`]: a robot as a kinematic chain plus a [`SphereModel`] — per link a set of
//!   spheres that encloses the housings (a test samples housing surfaces densely to show it)
//!   and one bounding sphere per link — and its self-collision pairs. Built from a UR model
//!   ([`RobotBody::ur`]: spheres generated from the housing cylinders by [`body::cover`],
//!   reaching at most [`body::UR_MODEL_EXCESS`] = 5 mm beyond them, an exact bound) or from a
//!   URDF + SRDF ([`RobotBody::from_urdf`]).
//! - [`CollisionWorld`]: the fast checker. [`CollisionWorld::is_free`] (structure-of-arrays
//!   sphere data, per-link bounding-sphere early exit, no allocation), [`CollisionWorld::check`]
//!   (which pair touches), [`CollisionWorld::clearance`], [`CollisionWorld::nearest`]
//!   (the closest pair and its signed distance: penetration depth, or clearance) and the certified segment checks
//!   [`CollisionWorld::motion_free`] / [`CollisionWorld::first_collision_on_motion`]
//!   (clearance stepping with configuration-dependent motion bounds, below);
//!   [`CollisionWorld::thread_work`] counts the state checks, certified-search
//!   evaluations and screened configurations made on the calling thread ([`CheckWork`]), a
//!   load-independent measure of a planner's checking work.
//! - The batched screen ([`CollisionWorld::motion_free_sampled`], [`CollisionWorld::all_free`]):
//!   eight configurations at once in `f32` vector lanes (AVX2 chosen at run time), the same
//!   model and tests as `is_free` with every sphere grown by [`world::SCREEN_MARGIN`], so a
//!   screened-free configuration is free. *Sampled, not certified*: a planner searches with it
//!   and certifies what it returns with `motion_free` (evade-planner's screening). Written by
//!   hand, like VAMP's (no maintained crate vectorises forward kinematics and sphere tests
//!   across configurations); `std::simd` is not stable.
//! - [`validate`]: a brute-force dense validator written separately (exact distances,
//!   tiny steps) to check the fast checker and every planned path.
//! - [`moveit`]: MoveIt `PlanningScene` YAML to scene objects and allowed contacts.
//! - [`tightness`]: how far a UR sphere model reaches beyond the housings it encloses, per
//!   link, sampled and as the exact bound (`evade robot tightness`).
//!
//! ```
//! use evade_geometry::{CollisionWorld, Scene};
//! let scene = Scene::seed_cell();
//! let world = CollisionWorld::new(&scene).expect("the seed cell is valid");
//! let (start, goal) = (scene.start.unwrap(), scene.goal.unwrap());
//! assert!(world.is_free(&start) && world.is_free(&goal));
//! // The straight joint motion sweeps through the cylinders: a plan must go around.
//! let (t, contact) = world.first_collision_on_motion(&start, &goal).unwrap();
//! assert!(t > 0.0 && t < 1.0);
//! println!("first contact at {t:.3}: {contact}");
//! ```
//!
//! What it is not: no planner (that is `evade-planner`), no rendering, no perception; it
//! reads files (scenes, URDF, SRDF, MoveIt YAML) but opens no sockets.
//!
//! ## The motion guarantee
//!
//! [`CollisionWorld::motion_free`]`(a, b)` returns `true` only if **every** configuration
//! `a + t·(b − a)`, `t ∈ [0, 1]`, is free for the sphere model (with the world's padding) —
//! not only sampled ones. It steps by the clearance found at each evaluated configuration.
//!
//! *The bound.* Along a straight joint-space segment the velocity of a point `p` fixed to
//! link `l` is `Σ_j ω_j × (p − o_j)·Δq_j`, of size at most `Σ_j |Δq_j|·ρ_j`, with `ρ_j` the
//! distance from `p` to joint `j`'s axis. `ρ_j` depends only on the joints after `j`, so
//! within `|t − t_m| ≤ h` of an evaluated fraction `t_m` it is at most
//! `ρ_j(t_m) + h·Σ_{i>j} |Δq_i|·R_{i,l}`, where `R_{i,l}` is a configuration-independent bound
//! on the distance from joint `i`'s axis to the link's sphere centres
//! ([`RobotBody::lever_arms`]). Integrating, every sphere centre stays within
//! `δ(h) = min(A·h + B·h²/2, C·h)` of where it is at `t_m`, with `A = Σ_j |Δq_j|·ρ_j(t_m)`
//! (measured at `t_m`: per link from its bounding-sphere centre plus the spread of its sphere
//! centres, per sphere from the sphere's own centre), `B = Σ_j |Δq_j|·Σ_{i>j} |Δq_i|·R_{i,l}`
//! and `C = Σ_j |Δq_j|·R_{j,l}`. A sphere whose clearance at `t_m` is `d > 0` is therefore
//! free for every `t` with `δ(|t − t_m|) < d`. For a self-collision pair (links `a`, `b`,
//! `b` further down the chain) only the joints between the two frames change their
//! distance; the pair's bound is the better of two: `b`'s spheres moving relative to `a`, or
//! `a`'s relative to `b` (distances from `a`'s sphere centres to the later joints' axes,
//! bounded with [`RobotBody::axis_reach`]) — the second is what makes a link that carries
//! the next joint's motor, centred on that joint's axis, cheap to certify against the links
//! beyond it. A unit test samples segments on UR3, UR10 and the UR5 URDF to check the law.
//!
//! *The search.* An interval `[t₀, t₁]` is certified by one evaluation at its midpoint: the
//! posed spheres' clearances to every object and across every self pair, found by branch
//! and bound over the hierarchy (link bounding sphere, groups, spheres) only up to the
//! clearance `δ(h)` that would already cover the whole interval — far from obstacles the
//! bounding spheres alone answer, so one test of the whole segment's swept bound certifies
//! it. What the evaluation's reach does not cover is searched again (earliest piece first).
//! A configuration with a contact ends the search (a collision); so does one within
//! [`MOTION_RESOLUTION`] (1 µm) of contact — the motion grazes an obstacle, reported as a
//! collision, which is conservative. Far from obstacles one evaluation certifies a segment;
//! near them the steps shrink with the clearance, and a free segment never needs more than
//! its swept length over its clearance. The end `b` is checked exactly first (most
//! colliding segments end in collision, which is cheap to reject).
//!
//! The sphere model itself encloses the link housings of [`housing`], so "free for the sphere
//! model" implies "free for the housings".
//!
//! ## Design decision
//!
//! The collision model is spheres only, on the robot side. Sphere–primitive tests are a few
//! multiply-adds, spheres can be laid out as structure-of-arrays and inflated exactly for the
//! motion bound above, and a sphere model is what published microsecond planners use. A
//! general-purpose crate (parry) would bring GJK/EPA and mesh machinery that evade does not
//! need and would make the certified motion bound harder to state; the handful of exact
//! distance functions here are short and tested against each other. Segments are certified
//! by clearance stepping rather than by sampling at a fixed joint step (a widely used planner
//! samples edges at 1/32 rad, and about 7 % of its simplified paths on its own benchmark
//! collide between samples): the certified check costs a handful of state checks per
//! segment, about what sampling costs, and cannot miss a thin obstacle.

#![deny(missing_docs)]

pub mod body;
pub mod housing;
pub mod moveit;
pub mod query;
pub mod robots;
mod scene;
mod shape;
pub mod tightness;
pub mod urdf;
pub mod validate;
pub mod world;

pub use body::{CollisionModel, LocalSphere, PosedSphere, RobotBody, SphereLink, SphereModel};
pub use housing::{Housing, HousingDims, Link, Part, ur_housings};
pub use scene::{
    PoseSpec, RobotSpec, Scene, ToolGeometry, UrdfSource, fuzz_scene_json, fuzz_scene_toml,
};
pub use shape::{Object, Shape};
pub use validate::{DenseValidator, validate_path_dense};
pub use world::{
    CheckStats, CheckWork, CollisionWorld, Contact, ContactKind, MOTION_RESOLUTION, Proximity,
};

/// Errors of this crate.
#[derive(Debug, thiserror::Error)]
pub enum GeometryError {
    /// A file that cannot be read.
    #[error("cannot read {path}: {message}")]
    Io {
        /// The file.
        path: String,
        /// The OS error.
        message: String,
    },
    /// A file that is not valid TOML/JSON/YAML/XML for what was expected.
    #[error("cannot parse {path}: {message}")]
    Parse {
        /// The file (or `<input>`).
        path: String,
        /// What the parser said.
        message: String,
    },
    /// A value that is syntactically fine but impossible.
    #[error("{path}: {key}: {message}")]
    Invalid {
        /// The file (or `<scene>` for a scene built in code).
        path: String,
        /// The key, e.g. `objects[2].shape.radius`.
        key: String,
        /// What is wrong, including the value.
        message: String,
    },
    /// A robot description that cannot be used (URDF chain, SRDF, sphere counts).
    #[error("robot description {path}: {message}")]
    Robot {
        /// The file or model name.
        path: String,
        /// What is wrong.
        message: String,
    },
    /// A link or object name that does not exist.
    #[error("unknown {kind} `{name}`{hint}")]
    UnknownName {
        /// `link` or `object`.
        kind: &'static str,
        /// The name.
        name: String,
        /// Extra help, e.g. the known names.
        hint: String,
    },
    /// A model error from the kinematics crate.
    #[error(transparent)]
    Kinematics(#[from] evade_kinematics::KinematicsError),
}
