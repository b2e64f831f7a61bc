//! Sampled collision checks of eight configurations at once, one per vector lane
//! ([`CollisionWorld::motion_free_sampled`], [`CollisionWorld::all_free`]).
//!
//! The certified segment check ([`CollisionWorld::motion_free`]) proves a whole segment free
//! but costs one clearance evaluation per interval it certifies, and near an obstacle the
//! intervals are short. A planner's search and shortcutting ask about many segments whose
//! answer only has to be *right often*: a sampled screen suffices there, and the certificate is
//! needed only on the path that is returned. This module is that screen, made cheap the way
//! VAMP (Thomason, Kingston & Kavraki, ICRA 2024) makes it: the forward kinematics and the
//! sphere tests of eight configurations run side by side in `f32` lanes (`[f32; 8]` arrays
//! that LLVM vectorises: one AVX2 register, chosen at run time where the CPU has it, or two
//! SSE2 registers), samples are taken in a rake order (the first batch spreads over the whole
//! segment), and a batch stops at its first contact in any lane.
//!
//! The tests are the exact checker's ([`CollisionWorld::is_free`]): the same sphere model,
//! padding, allowed contacts, object primitives and self-collision pairs, under a four-level
//! hierarchy (the bound of all links on one moving frame — the gripper's eleven links of the
//! MotionBenchMaker UR5 share one —, link bounds, sphere groups, spheres). In `f32` every
//! robot sphere is grown by [`SCREEN_MARGIN`], more than the rounding of the single-precision
//! kinematics, so a configuration the screen calls free is free for the exact checker; one it
//! calls colliding may be free by less than the margin.

// Lane loops index several arrays by the same lane (`k`) or row: the index form is the one
// that reads as the arithmetic and that LLVM vectorises.
#![allow(clippy::needless_range_loop)]

use evade_kinematics::Joints;
use glam::DVec3;

use super::{CollisionWorld, Prim, PrimKind, count_screened};
use crate::body::{ChainStep, LocalSphere};

/// Configurations per batch.
pub const LANES: usize = 8;

/// How much the screen grows every robot sphere (metres): its single-precision kinematics
/// place a sphere within a few micrometres of the double-precision pose for arms within a
/// few metres of the base, so the screen never calls a colliding configuration free.
pub const SCREEN_MARGIN: f64 = 1e-5;

type L = [f32; LANES];

/// A point in each lane.
type P8 = [L; 3];

/// A rigid transform in each lane: `m[0..3]` the rotation's columns, `m[3]` the translation
/// (each as `[x, y, z]` lanes).
#[derive(Clone, Copy)]
struct Frame8 {
    m: [P8; 4],
}

/// A constant rigid transform in single precision (columns as in [`Frame8`]), with its
/// rotation as a signed permutation where it is one (every DH step of a UR arm, and URDF
/// joint origins turned by multiples of 90°): then composing with it moves columns instead of
/// multiplying them.
#[derive(Clone, Copy, Debug)]
struct Pose32 {
    m: [[f32; 3]; 4],
    /// Per rotation column: the source column and its sign, when the rotation is a signed
    /// permutation.
    perm: Option<[(usize, f32); 3]>,
}

impl Pose32 {
    /// `p` in single precision; entries below 10⁻⁹ (the rounding residue of a rotation by a
    /// multiple of 90°) become exact zeros, which [`Frame8::then_into`] skips.
    fn new(p: &evade_kinematics::Pose) -> Pose32 {
        let e = |x: f64| if x.abs() < 1e-9 { 0.0 } else { x as f32 };
        let v = |v: DVec3| [e(v.x), e(v.y), e(v.z)];
        let m = [
            v(p.rotation.x_axis),
            v(p.rotation.y_axis),
            v(p.rotation.z_axis),
            v(p.translation),
        ];
        let unit = |col: &[f32; 3]| -> Option<(usize, f32)> {
            let nonzero: Vec<usize> = (0..3).filter(|&i| col[i] != 0.0).collect();
            match nonzero[..] {
                [i] if col[i].abs() == 1.0 => Some((i, col[i])),
                _ => None,
            }
        };
        let perm = match (unit(&m[0]), unit(&m[1]), unit(&m[2])) {
            (Some(a), Some(b), Some(c)) => Some([a, b, c]),
            _ => None,
        };
        Pose32 { m, perm }
    }
}

fn f32x3(v: DVec3) -> [f32; 3] {
    [v.x as f32, v.y as f32, v.z as f32]
}

impl Frame8 {
    const IDENTITY: Frame8 = Frame8 {
        m: [
            [[1.0; LANES], [0.0; LANES], [0.0; LANES]],
            [[0.0; LANES], [1.0; LANES], [0.0; LANES]],
            [[0.0; LANES], [0.0; LANES], [1.0; LANES]],
            [[0.0; LANES]; 3],
        ],
    };

    /// The point `p` (in this frame) in the parent frame, in every lane.
    #[inline(always)]
    fn apply(&self, p: &[f32; 3]) -> P8 {
        let m = &self.m;
        let mut out = [[0.0; LANES]; 3];
        for (r, o) in out.iter_mut().enumerate() {
            for k in 0..LANES {
                o[k] = m[0][r][k] * p[0] + m[1][r][k] * p[1] + m[2][r][k] * p[2] + m[3][r][k];
            }
        }
        out
    }

    /// `self · c` for a constant transform `c`, into `out`; zero entries of `c` (most of a
    /// DH step's or a URDF joint origin's) are skipped.
    #[inline(always)]
    fn then_into(&self, c: &Pose32, out: &mut Frame8) {
        let m = &self.m;
        let first = match c.perm {
            Some(perm) => {
                for (j, &(i, sign)) in perm.iter().enumerate() {
                    for r in 0..3 {
                        for k in 0..LANES {
                            out.m[j][r][k] = m[i][r][k] * sign;
                        }
                    }
                }
                3
            }
            None => 0,
        };
        for j in first..4 {
            let col = &c.m[j];
            for r in 0..3 {
                let mut acc = if j == 3 { m[3][r] } else { [0.0; LANES] };
                for k in 0..LANES {
                    acc[k] += m[0][r][k] * col[0] + m[1][r][k] * col[1] + m[2][r][k] * col[2];
                }
                out.m[j][r] = acc;
            }
        }
    }

    /// `self · Rz(θ)` with `(sin θ, cos θ)` per lane.
    #[inline(always)]
    fn turn_z(&mut self, s: &L, c: &L) {
        for r in 0..3 {
            for k in 0..LANES {
                let x = self.m[0][r][k];
                let y = self.m[1][r][k];
                self.m[0][r][k] = x * c[k] + y * s[k];
                self.m[1][r][k] = y * c[k] - x * s[k];
            }
        }
    }
}

/// `(sin x, cos x)` per lane in single precision (within 2·10⁻⁷ for joint angles): the
/// reduction by π/2 in double precision (Cody–Waite, two-part constant), the minimax
/// polynomials of Cephes' `sinf`/`cosf` on `[−π/4, π/4]`, quadrants by selects.
#[inline(always)]
fn sin_cos8(x: &[f64; LANES]) -> (L, L) {
    /// 1.5·2⁵²: adding it rounds to an integer held in the low mantissa bits.
    const SHIFTER: f64 = 6_755_399_441_055_744.0;
    #[allow(clippy::excessive_precision)]
    const PIO2_HI: f64 = 1.570_796_326_734_125_614_17;
    #[allow(clippy::excessive_precision)]
    const PIO2_LO: f64 = 6.077_100_506_506_192_249_32e-11;
    let mut sin = [0.0f32; LANES];
    let mut cos = [0.0f32; LANES];
    for k in 0..LANES {
        let shifted = x[k] * std::f64::consts::FRAC_2_PI + SHIFTER;
        let quadrant = shifted.to_bits();
        let n = shifted - SHIFTER;
        let r = ((x[k] - n * PIO2_HI) - n * PIO2_LO) as f32;
        let z = r * r;
        let ps = r + r * z * (-1.666_665_5e-1 + z * (8.332_161e-3 + z * -1.951_529_6e-4));
        let pc =
            1.0 - 0.5 * z + z * z * (4.166_664_6e-2 + z * (-1.388_731_6e-3 + z * 2.443_315_7e-5));
        let (a, b) = if quadrant & 1 != 0 {
            (pc, ps)
        } else {
            (ps, pc)
        };
        sin[k] = if quadrant & 2 != 0 { -a } else { a };
        cos[k] = if quadrant.wrapping_add(1) & 2 != 0 {
            -b
        } else {
            b
        };
    }
    (sin, cos)
}

#[inline(always)]
fn sq(x: f32) -> f32 {
    x * x
}

/// Whether two balls (centres per lane, one radius sum) overlap in any lane.
#[inline(always)]
fn overlap(a: &P8, b: &P8, r: f32) -> bool {
    let r2 = r * r;
    let mut any = false;
    for k in 0..LANES {
        let d2 = sq(a[0][k] - b[0][k]) + sq(a[1][k] - b[1][k]) + sq(a[2][k] - b[2][k]);
        any |= d2 <= r2;
    }
    any
}

/// What the lanes need of an object, in single precision.
#[derive(Clone, Debug)]
pub(super) struct PrimLanes {
    center: [f32; 3],
    radius: f32,
    /// `object_from_base` rotation as rows, and translation.
    rows: [[f32; 3]; 3],
    trans: [f32; 3],
    aligned: bool,
    kind: KindLanes,
}

#[derive(Clone, Copy, Debug)]
enum KindLanes {
    Box([f32; 3]),
    Cylinder {
        radius: f32,
        half_height: f32,
    },
    Sphere,
    Capsule {
        radius: f32,
        half_length: f32,
    },
    /// Points or voxels: the double-precision grid query, lane by lane.
    Grid,
}

impl PrimLanes {
    /// A placeholder until [`PrimLanes::new`] has the primitive.
    pub(super) const EMPTY: PrimLanes = PrimLanes {
        center: [0.0; 3],
        radius: 0.0,
        rows: [[0.0; 3]; 3],
        trans: [0.0; 3],
        aligned: true,
        kind: KindLanes::Sphere,
    };

    pub(super) fn new(prim: &Prim) -> PrimLanes {
        let r = prim.rot;
        let kind = match &prim.kind {
            PrimKind::Box { half } => KindLanes::Box(f32x3(*half)),
            PrimKind::Cylinder {
                radius,
                half_height,
            } => KindLanes::Cylinder {
                radius: *radius as f32,
                half_height: *half_height as f32,
            },
            PrimKind::Sphere => KindLanes::Sphere,
            PrimKind::Capsule {
                radius,
                half_length,
            } => KindLanes::Capsule {
                radius: *radius as f32,
                half_length: *half_length as f32,
            },
            PrimKind::Grid(_) => KindLanes::Grid,
        };
        PrimLanes {
            center: f32x3(prim.center),
            // The object's size rounded up, so that no rounding shrinks it.
            radius: (prim.radius as f32) * (1.0 + 1e-6),
            rows: [f32x3(r.row(0)), f32x3(r.row(1)), f32x3(r.row(2))],
            trans: f32x3(prim.trans),
            aligned: prim.aligned,
            kind,
        }
    }
}

impl Prim {
    /// Whether the ball of radius `r` at `c` touches the object in any lane ([`Prim::hits`]
    /// lane by lane).
    #[inline(always)]
    fn hits_any(&self, c: &P8, r: f32) -> bool {
        let s = &self.lanes;
        let reach = sq(r + s.radius);
        let mut near = [false; LANES];
        let mut any = false;
        for k in 0..LANES {
            let d2 =
                sq(c[0][k] - s.center[0]) + sq(c[1][k] - s.center[1]) + sq(c[2][k] - s.center[2]);
            near[k] = d2 <= reach;
            any |= near[k];
        }
        if !any {
            return false;
        }
        if matches!(s.kind, KindLanes::Sphere) {
            return true;
        }
        // The centre in the object's frame.
        let mut p = [[0.0f32; LANES]; 3];
        if s.aligned {
            for k in 0..LANES {
                p[0][k] = c[0][k] + s.trans[0];
                p[1][k] = c[1][k] + s.trans[1];
                p[2][k] = c[2][k] + s.trans[2];
            }
        } else {
            for (r, row) in s.rows.iter().enumerate() {
                for k in 0..LANES {
                    p[r][k] = row[0] * c[0][k] + row[1] * c[1][k] + row[2] * c[2][k] + s.trans[r];
                }
            }
        }
        let r2 = r * r;
        let mut hit = false;
        match s.kind {
            KindLanes::Sphere => hit = true,
            KindLanes::Box(half) => {
                for k in 0..LANES {
                    let dx = (p[0][k].abs() - half[0]).max(0.0);
                    let dy = (p[1][k].abs() - half[1]).max(0.0);
                    let dz = (p[2][k].abs() - half[2]).max(0.0);
                    hit |= dx * dx + dy * dy + dz * dz <= r2;
                }
            }
            KindLanes::Cylinder {
                radius,
                half_height,
            } => {
                for k in 0..LANES {
                    let rho = (p[0][k] * p[0][k] + p[1][k] * p[1][k]).sqrt();
                    let dr = (rho - radius).max(0.0);
                    let dz = (p[2][k].abs() - half_height).max(0.0);
                    hit |= dr * dr + dz * dz <= r2;
                }
            }
            KindLanes::Capsule {
                radius,
                half_length,
            } => {
                let reach = sq(r + radius);
                for k in 0..LANES {
                    let z = p[2][k].clamp(-half_length, half_length);
                    hit |= sq(p[0][k]) + sq(p[1][k]) + sq(p[2][k] - z) <= reach;
                }
            }
            KindLanes::Grid => {
                if let PrimKind::Grid(g) = &self.kind {
                    // In double precision from the single-precision centre: `r` carries
                    // the screen's margin.
                    for k in 0..LANES {
                        let q = DVec3::new(p[0][k] as f64, p[1][k] as f64, p[2][k] as f64);
                        if near[k] && g.intersects_ball(q, r as f64) {
                            return true;
                        }
                    }
                }
            }
        }
        hit
    }
}

/// The robot's side of the batched checks, in single precision, every sphere grown by
/// [`SCREEN_MARGIN`]: the chain, per moving frame the bound of its links and the links, and
/// the sphere hierarchy of [`CollisionWorld`].
#[derive(Clone, Debug)]
pub(super) struct BodyLanes {
    steps: [(Option<Pose32>, bool, Option<Pose32>); 6],
    /// Per moving frame: its links (model indices), their bound's centre and radius.
    frame_links: [Vec<usize>; 7],
    frame_center: [[f32; 3]; 7],
    frame_radius: [f32; 7],
    /// Per frame: the bit mask of its links.
    frame_mask: [u64; 7],
    link_center: Vec<[f32; 3]>,
    link_radius: Vec<f32>,
    group_center: Vec<[f32; 3]>,
    group_radius: Vec<f32>,
    spheres: Vec<[f32; 4]>,
}

impl Default for BodyLanes {
    /// No links (a placeholder until [`BodyLanes::new`] has the world's spheres).
    fn default() -> BodyLanes {
        BodyLanes {
            steps: [(None, false, None); 6],
            frame_links: Default::default(),
            frame_center: [[0.0; 3]; 7],
            frame_radius: [0.0; 7],
            frame_mask: [0; 7],
            link_center: Vec::new(),
            link_radius: Vec::new(),
            group_center: Vec::new(),
            group_radius: Vec::new(),
            spheres: Vec::new(),
        }
    }
}

impl BodyLanes {
    pub(super) fn new(world: &CollisionWorld) -> BodyLanes {
        let grow = |r: f64| (r + SCREEN_MARGIN) as f32;
        let steps = world.body.chain_steps().map(|s: ChainStep| {
            (
                (!s.pre_identity).then(|| Pose32::new(&s.pre)),
                s.turns,
                (!s.post_identity).then(|| Pose32::new(&s.post)),
            )
        });
        let mut frame_links: [Vec<usize>; 7] = Default::default();
        let mut frame_mask = [0u64; 7];
        for (l, &f) in world.frame.iter().enumerate() {
            frame_links[f].push(l);
            frame_mask[f] |= 1u64 << l;
        }
        let mut frame_center = [[0.0f32; 3]; 7];
        let mut frame_radius = [0.0f32; 7];
        for (f, links) in frame_links.iter().enumerate() {
            if links.is_empty() {
                continue;
            }
            let bounds: Vec<LocalSphere> = links
                .iter()
                .map(|&l| LocalSphere {
                    center: world.bound_center[l],
                    radius: world.bound_radius[l],
                })
                .collect();
            let b = crate::body::bounding_sphere(&bounds);
            frame_center[f] = f32x3(b.center);
            frame_radius[f] = grow(b.radius);
        }
        BodyLanes {
            steps,
            frame_links,
            frame_center,
            frame_radius,
            frame_mask,
            link_center: world.bound_center.iter().map(|c| f32x3(*c)).collect(),
            link_radius: world.bound_radius.iter().map(|&r| grow(r)).collect(),
            group_center: world.gc.iter().map(|c| f32x3(*c)).collect(),
            group_radius: world.gr.iter().map(|&r| grow(r)).collect(),
            spheres: (0..world.sx.len())
                .map(|s| {
                    [
                        world.sx[s] as f32,
                        world.sy[s] as f32,
                        world.sz[s] as f32,
                        grow(world.sr[s]),
                    ]
                })
                .collect(),
        }
    }
}

/// Per-thread scratch of a batch: posed link-bound centres (one per link) and sphere centres
/// (one per sphere), each computed once per batch when first needed.
struct Scratch {
    frames: [Frame8; 7],
    turned: Frame8,
    links: Vec<P8>,
    spheres: Vec<P8>,
}

impl Default for Scratch {
    fn default() -> Scratch {
        Scratch {
            frames: [Frame8::IDENTITY; 7],
            turned: Frame8::IDENTITY,
            links: Vec::new(),
            spheres: Vec::new(),
        }
    }
}

thread_local! {
    static SCRATCH: std::cell::RefCell<Scratch> = std::cell::RefCell::new(Scratch::default());
}

impl CollisionWorld {
    /// The seven moving frames of eight configurations (`q[j][k]`: joint `j` of lane `k`).
    #[inline(always)]
    fn frames8(&self, q: &[[f64; LANES]; 6], f: &mut [Frame8; 7], g: &mut Frame8) {
        f[0] = Frame8::IDENTITY;
        for (i, (pre, turns, post)) in self.lanes.steps.iter().enumerate() {
            let (done, rest) = f.split_at_mut(i + 1);
            let (from, to) = (&done[i], &mut rest[0]);
            // to = from · pre · Rz(q_i) · post, through `g` only where a constant follows.
            let turned: &mut Frame8 = if post.is_some() { &mut *g } else { &mut *to };
            match pre {
                Some(p) => from.then_into(p, turned),
                None => *turned = *from,
            }
            if *turns {
                let (s, c) = sin_cos8(&q[i]);
                turned.turn_z(&s, &c);
            }
            if let Some(p) = post {
                g.then_into(p, to);
            }
        }
    }

    /// Whether any of the eight configurations touches something (the exact checker's test,
    /// lane by lane, with the screen's margin).
    /// `scratch` holds at least one entry per link and per sphere.
    #[inline(always)]
    ///
    /// With `skip_base` the links on the base frame (which no joint moves, so that their
    /// contacts with objects are the same in every configuration) are not tested against
    /// objects: a caller that has tested them once in the same world.
    fn any_hit8(&self, q: &[[f64; LANES]; 6], scratch: &mut Scratch, skip_base: bool) -> bool {
        let Scratch {
            frames,
            turned,
            links,
            spheres,
        } = scratch;
        self.frames8(q, frames, turned);
        self.any_hit8_in(frames, links, spheres, skip_base)
    }

    /// The spheres of link `l` posed into `spheres` (once per batch: bit `l` of `done`).
    #[inline(always)]
    fn pose_spheres8(&self, l: usize, frame: &Frame8, spheres: &mut [P8], done: &mut u64) {
        if *done & (1u64 << l) != 0 {
            return;
        }
        *done |= 1u64 << l;
        let range = self.start[l]..self.start[l + 1];
        for (out, s) in spheres[range.clone()]
            .iter_mut()
            .zip(&self.lanes.spheres[range])
        {
            *out = frame.apply(&[s[0], s[1], s[2]]);
        }
    }

    #[inline(always)]
    fn any_hit8_in(
        &self,
        frames: &[Frame8; 7],
        centers: &mut [P8],
        spheres: &mut [P8],
        skip_base: bool,
    ) -> bool {
        let b = &self.lanes;
        let pad = self.padding as f32;
        let mut posed = 0u64;
        let mut posed_spheres = 0u64;
        let mut frame_centers = [[[0.0f32; LANES]; 3]; 7];
        for f in 0..7 {
            if !b.frame_links[f].is_empty() {
                frame_centers[f] = frames[f].apply(&b.frame_center[f]);
            }
        }
        for f in usize::from(skip_base)..7 {
            let links = &b.frame_links[f];
            if links.is_empty() {
                continue;
            }
            let frame = &frames[f];
            let fr = b.frame_radius[f] + pad;
            for prim in &self.prims {
                if prim.allowed & b.frame_mask[f] == b.frame_mask[f]
                    || !prim.hits_any(&frame_centers[f], fr)
                {
                    continue;
                }
                for &l in links {
                    if prim.allowed & (1u64 << l) != 0 {
                        continue;
                    }
                    if posed & (1u64 << l) == 0 {
                        centers[l] = frame.apply(&b.link_center[l]);
                        posed |= 1u64 << l;
                    }
                    if !prim.hits_any(&centers[l], b.link_radius[l] + pad) {
                        continue;
                    }
                    let groups = self.group_start[l]..self.group_start[l + 1];
                    let single = groups.len() == 1;
                    for g in groups {
                        if !single
                            && !prim
                                .hits_any(&frame.apply(&b.group_center[g]), b.group_radius[g] + pad)
                        {
                            continue;
                        }
                        self.pose_spheres8(l, frame, spheres, &mut posed_spheres);
                        let range = self.gs[g]..self.gs[g + 1];
                        for (c, s) in spheres[range.clone()].iter().zip(&b.spheres[range]) {
                            if prim.hits_any(c, s[3] + pad) {
                                return true;
                            }
                        }
                    }
                }
            }
        }
        // Self pairs: frames first (whether the bounds of two frames' links meet), then as
        // the exact checker.
        let mut frame_near = [[0u8; 7]; 7];
        for &(la, lb) in &self.self_pairs {
            let (fa, fb) = (self.frame[la], self.frame[lb]);
            if frame_near[fa][fb] == 0 {
                let near = overlap(
                    &frame_centers[fa],
                    &frame_centers[fb],
                    b.frame_radius[fa] + b.frame_radius[fb],
                );
                frame_near[fa][fb] = if near { 1 } else { 2 };
            }
            if frame_near[fa][fb] == 2 {
                continue;
            }
            for l in [la, lb] {
                if posed & (1u64 << l) == 0 {
                    centers[l] = frames[self.frame[l]].apply(&b.link_center[l]);
                    posed |= 1u64 << l;
                }
            }
            let (ca, cb) = (&centers[la], &centers[lb]);
            if !overlap(ca, cb, b.link_radius[la] + b.link_radius[lb]) {
                continue;
            }
            let (ta, tb) = (&frames[fa], &frames[fb]);
            for ga in self.group_start[la]..self.group_start[la + 1] {
                let pa = ta.apply(&b.group_center[ga]);
                let ra = b.group_radius[ga];
                if !overlap(&pa, cb, ra + b.link_radius[lb]) {
                    continue;
                }
                for gb in self.group_start[lb]..self.group_start[lb + 1] {
                    let pb = tb.apply(&b.group_center[gb]);
                    if !overlap(&pa, &pb, ra + b.group_radius[gb]) {
                        continue;
                    }
                    self.pose_spheres8(la, ta, spheres, &mut posed_spheres);
                    self.pose_spheres8(lb, tb, spheres, &mut posed_spheres);
                    for i in self.gs[ga]..self.gs[ga + 1] {
                        let ri = b.spheres[i][3];
                        if !overlap(&spheres[i], &pb, ri + b.group_radius[gb]) {
                            continue;
                        }
                        for j in self.gs[gb]..self.gs[gb + 1] {
                            if overlap(&spheres[i], &spheres[j], ri + b.spheres[j][3]) {
                                return true;
                            }
                        }
                    }
                }
            }
        }
        false
    }

    /// The sampled segment screen: whether the configurations `a + (k/n)·(b − a)`,
    /// `k = 1..=n`, are all free. `b` is one of them; `a` is assumed checked.
    #[inline(always)]
    fn screen_kernel(&self, a: &Joints, b: &Joints, n: usize, scratch: &mut Scratch) -> bool {
        // Rake order: batch j holds steps n − j, n − j − stride, … (lane k:
        // n − j − k·stride), so the first batch already spans the segment; a lane past the
        // start repeats `b`.
        let stride = n.div_ceil(LANES);
        let inv = 1.0 / n as f64;
        for j in 0..stride {
            let mut q = [[0.0; LANES]; 6];
            for k in 0..LANES {
                let step = n as isize - (j + k * stride) as isize;
                let t = if step >= 1 { step as f64 * inv } else { 1.0 };
                for (i, qi) in q.iter_mut().enumerate() {
                    qi[k] = a[i] + (b[i] - a[i]) * t;
                }
            }
            if self.any_hit8(&q, scratch, j > 0) {
                return false;
            }
        }
        true
    }

    #[inline(always)]
    fn batch_kernel(&self, qs: &[Joints], scratch: &mut Scratch) -> bool {
        for (j, chunk) in qs.chunks(LANES).enumerate() {
            let mut q = [[0.0; LANES]; 6];
            for k in 0..LANES {
                let c = &chunk[k.min(chunk.len() - 1)];
                for (i, qi) in q.iter_mut().enumerate() {
                    qi[k] = c[i];
                }
            }
            if self.any_hit8(&q, scratch, j > 0) {
                return false;
            }
        }
        true
    }

    /// A *sampled*, not certified, screen of the straight joint-space segment `a → b`:
    /// whether every configuration at steps of at most `resolution` radians (joint-space
    /// Euclidean distance) from `a` to `b`, `b` included, is free. `false` says a sample
    /// collides (or comes within [`SCREEN_MARGIN`] of it); `true` proves nothing between the
    /// samples — a planner screens candidate segments with it and certifies the path it
    /// returns with [`CollisionWorld::motion_free`]. `a` itself is not checked (it is a tree
    /// node or a path waypoint, checked already). Eight configurations are checked at a time
    /// in vector lanes, in an order that finds an obstacle across the middle of the segment
    /// first.
    pub fn motion_free_sampled(&self, a: &Joints, b: &Joints, resolution: f64) -> bool {
        if !a.iter().chain(b.iter()).all(|v| v.is_finite()) {
            return false;
        }
        let d = (0..6)
            .map(|i| (b[i] - a[i]) * (b[i] - a[i]))
            .sum::<f64>()
            .sqrt();
        let n = if resolution > 0.0 {
            ((d / resolution).ceil() as usize).max(1)
        } else {
            1
        };
        count_screened(n as u64);
        screen(self, a, b, n)
    }

    /// Whether every configuration of `qs` is free, eight at a time in vector lanes, stopping
    /// at the first batch with a contact: [`CollisionWorld::is_free`] of each, except that a
    /// configuration within [`SCREEN_MARGIN`] of a contact may count as colliding.
    pub fn all_free(&self, qs: &[Joints]) -> bool {
        if qs.is_empty() {
            return true;
        }
        if !qs.iter().flatten().all(|v| v.is_finite()) {
            return false;
        }
        count_screened(qs.len() as u64);
        batch(self, qs)
    }
}

/// Whether this CPU runs the AVX2 builds of the kernels.
#[inline(always)]
fn has_avx2() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        std::arch::is_x86_feature_detected!("avx2")
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
    }
}

// The kernels compiled twice: for AVX2 (wider lanes, three-operand instructions; the same
// arithmetic, no FMA contraction, so the same answers) and for the baseline target. Everything
// they call is `#[inline(always)]`, so that it is compiled for the same target.

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
#[inline(never)]
fn screen_avx2(w: &CollisionWorld, a: &Joints, b: &Joints, n: usize, c: &mut Scratch) -> bool {
    w.screen_kernel(a, b, n, c)
}

#[inline(never)]
fn screen_baseline(w: &CollisionWorld, a: &Joints, b: &Joints, n: usize, c: &mut Scratch) -> bool {
    w.screen_kernel(a, b, n, c)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
#[inline(never)]
fn batch_avx2(w: &CollisionWorld, qs: &[Joints], c: &mut Scratch) -> bool {
    w.batch_kernel(qs, c)
}

#[inline(never)]
fn batch_baseline(w: &CollisionWorld, qs: &[Joints], c: &mut Scratch) -> bool {
    w.batch_kernel(qs, c)
}

/// Runs `kernel` with this thread's scratch, large enough for `w`.
fn with_scratch(w: &CollisionWorld, kernel: impl FnOnce(&mut Scratch) -> bool) -> bool {
    SCRATCH.with_borrow_mut(|scratch| {
        if scratch.links.len() < w.frame.len() {
            scratch.links.resize(w.frame.len(), [[0.0; LANES]; 3]);
        }
        if scratch.spheres.len() < w.sx.len() {
            scratch.spheres.resize(w.sx.len(), [[0.0; LANES]; 3]);
        }
        kernel(scratch)
    })
}

fn screen(w: &CollisionWorld, a: &Joints, b: &Joints, n: usize) -> bool {
    with_scratch(w, |c| {
        #[cfg(target_arch = "x86_64")]
        if has_avx2() {
            // SAFETY: the CPU has AVX2 (checked just above).
            return unsafe { screen_avx2(w, a, b, n, c) };
        }
        screen_baseline(w, a, b, n, c)
    })
}

fn batch(w: &CollisionWorld, qs: &[Joints]) -> bool {
    with_scratch(w, |c| {
        #[cfg(target_arch = "x86_64")]
        if has_avx2() {
            // SAFETY: the CPU has AVX2 (checked just above).
            return unsafe { batch_avx2(w, qs, c) };
        }
        batch_baseline(w, qs, c)
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn single_precision_sin_cos_follows_the_double_precision_one() {
        let mut worst = 0.0f64;
        for i in 0..20_000 {
            let x0 = -13.0 + 26.0 * i as f64 / 20_000.0;
            let x: [f64; LANES] = std::array::from_fn(|k| x0 + k as f64 * 1e-4);
            let (s, c) = sin_cos8(&x);
            for k in 0..LANES {
                worst = worst
                    .max((s[k] as f64 - x[k].sin()).abs())
                    .max((c[k] as f64 - x[k].cos()).abs());
            }
        }
        assert!(worst < 2e-7, "worst error {worst}");
    }
}
