//! Scene memory: what earlier frames established stays true while the camera cannot see it.
//!
//! One frame only shows the front of things. When a new object stands in front of a known one,
//! the known object's visible slivers no longer fit its model and perception reports them as
//! unknown clusters, each with a shadow volume behind it — thin walls of "unknown" that can
//! block the robot's own goal. [`SceneMemory`] keeps the known objects of earlier frames and,
//! for each new frame, classifies every remembered object against the new depth image:
//!
//! - still perceived (same label in the new frame): the new fit replaces it;
//! - its surface is now hidden behind something nearer (or partly seen, partly hidden): it is
//!   kept, and every unknown cluster whose visible surface lies on it is explained by it and
//!   dropped (with its shadow);
//! - its surface is seen *through* (the camera measures space beyond where the object was):
//!   it has gone and is forgotten.
//!
//! Unknown obstacles are never forgotten by this: a new thing keeps its full shadow, because
//! the space behind a surface that just appeared is not known to be free.
//!
//! [`WorldModel`] is the live loop's world over time, built on it: every frame's obstacles,
//! unknown space kept occupied until a frame sees it empty, known objects from the CNN when
//! they arrive, and a speed estimate per obstacle.
//!
//! What it is NOT: a probabilistic occupancy map. Free space is not accumulated across frames;
//! occupied space is dropped only when a frame sees it empty.

use evade_camera::Frame;
use evade_geometry::{Object, Shape};
use evade_kinematics::Pose;
use glam::DVec3;

use crate::obstacle::{Obstacle, ObstacleLabel, ObstacleSet, ShapeKind};

/// How a point of the base frame relates to what one depth image measured along its ray.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Visibility {
    /// The measured surface lies within the margin of the point: the point is on it.
    Surface,
    /// The measured surface lies beyond the point: the camera saw through it (free space).
    Free,
    /// The measured surface lies in front of the point: something nearer hides it.
    Hidden,
    /// Outside the image, behind the camera, or no depth reading there.
    Unknown,
}

/// A frame's depth image with the projection that goes with it, for visibility questions.
#[derive(Clone, Copy, Debug)]
pub struct DepthView<'a> {
    frame: &'a Frame,
    depth_from_base: Pose,
}

impl<'a> DepthView<'a> {
    /// The depth grid of a frame (the colour grid when registered, else the depth sensor's).
    pub fn new(frame: &'a Frame) -> DepthView<'a> {
        DepthView {
            frame,
            depth_from_base: frame.camera.base_from_depth().inverse(),
        }
    }

    /// Whether `point_in_base` projects into the image onto a pixel without a depth reading
    /// (the ray found no surface within the sensor's range).
    pub fn no_reading(&self, point_in_base: DVec3) -> bool {
        let p = self.depth_from_base.transform_point(point_in_base);
        let Some([u, v]) = self.frame.camera.project_depth(p) else {
            return false;
        };
        let depth = &self.frame.depth;
        let (u, v) = (u.round(), v.round());
        u >= 0.0
            && v >= 0.0
            && u < f64::from(depth.width)
            && v < f64::from(depth.height)
            && depth.metres(u as u32, v as u32).is_none()
    }

    /// How `point_in_base` relates to the measured surface; `margin` (metres, along the
    /// optical axis) is how close counts as on the surface.
    pub fn visibility(&self, point_in_base: DVec3, margin: f64) -> Visibility {
        let p = self.depth_from_base.transform_point(point_in_base);
        let Some([u, v]) = self.frame.camera.project_depth(p) else {
            return Visibility::Unknown;
        };
        let depth = &self.frame.depth;
        let (u, v) = (u.round(), v.round());
        if !(u >= 0.0 && v >= 0.0 && u < f64::from(depth.width) && v < f64::from(depth.height)) {
            return Visibility::Unknown;
        }
        let Some(measured) = depth.metres(u as u32, v as u32) else {
            return Visibility::Unknown;
        };
        if measured > p.z + margin {
            Visibility::Free
        } else if measured < p.z - margin {
            Visibility::Hidden
        } else {
            Visibility::Surface
        }
    }
}

/// Settings of [`SceneMemory`].
#[derive(Clone, Copy, Debug)]
pub struct MemoryConfig {
    /// How close to the measured surface a point counts as on it, metres.
    pub surface_margin: f64,
    /// A remembered object is gone when more than this fraction of its observable surface
    /// samples are seen through.
    pub gone_fraction: f64,
    /// An unknown cluster is explained by a remembered object when at least this fraction of
    /// its visible cells lie within `explain_distance` of the object.
    pub explain_fraction: f64,
    /// See `explain_fraction`, metres (beyond the cell's half diagonal).
    pub explain_distance: f64,
}

impl Default for MemoryConfig {
    fn default() -> MemoryConfig {
        MemoryConfig {
            surface_margin: 0.02,
            gone_fraction: 0.5,
            explain_fraction: 0.9,
            explain_distance: 0.02,
        }
    }
}

/// What one [`SceneMemory::update`] decided.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct MemoryUpdate {
    /// The obstacles to plan with: the frame's, less explained unknowns, plus kept memories.
    pub obstacles: ObstacleSet,
    /// Remembered known objects kept although the frame did not find them.
    pub kept: Vec<ObstacleLabel>,
    /// Remembered known objects the frame saw through (gone).
    pub forgotten: Vec<ObstacleLabel>,
    /// Unknown clusters dropped as parts of a kept object.
    pub explained_unknowns: usize,
}

/// Known objects carried from frame to frame.
#[derive(Clone, Debug, Default)]
pub struct SceneMemory {
    known: Vec<Obstacle>,
    config: MemoryConfig,
}

impl SceneMemory {
    /// An empty memory.
    pub fn new(config: MemoryConfig) -> SceneMemory {
        SceneMemory {
            known: Vec::new(),
            config,
        }
    }

    /// The known objects remembered now.
    pub fn known(&self) -> &[Obstacle] {
        &self.known
    }

    /// Fuses the obstacles perceived in `frame` with what is remembered; returns the set to
    /// plan with and updates the memory.
    pub fn update(&mut self, frame: &Frame, perceived: &ObstacleSet) -> MemoryUpdate {
        let view = DepthView::new(frame);
        let cfg = self.config;
        let mut update = MemoryUpdate::default();
        let mut kept: Vec<(Obstacle, Object)> = Vec::new();
        for old in &self.known {
            if perceived.obstacles.iter().any(|o| o.label == old.label) {
                continue;
            }
            let object = old.to_object(old.label.name());
            let (mut free, mut observed) = (0usize, 0usize);
            for p in surface_samples(&object) {
                match view.visibility(p, cfg.surface_margin) {
                    Visibility::Free => {
                        free += 1;
                        observed += 1;
                    }
                    Visibility::Surface | Visibility::Hidden => observed += 1,
                    Visibility::Unknown => {}
                }
            }
            if observed > 0 && free as f64 > cfg.gone_fraction * observed as f64 {
                update.forgotten.push(old.label);
            } else {
                update.kept.push(old.label);
                kept.push((old.clone(), object));
            }
        }
        let mut out = Vec::with_capacity(perceived.obstacles.len() + kept.len());
        for o in &perceived.obstacles {
            if o.label == ObstacleLabel::Unknown
                && !kept.is_empty()
                && explained(o, &kept, &view, &cfg)
            {
                update.explained_unknowns += 1;
                continue;
            }
            out.push(o.clone());
        }
        out.extend(kept.iter().map(|(o, _)| o.clone()));
        self.known = out
            .iter()
            .filter(|o| o.label != ObstacleLabel::Unknown && o.shape != ShapeKind::Voxels)
            .cloned()
            .collect();
        update.obstacles = ObstacleSet { obstacles: out };
        update
    }
}

/// Whether the visible surface of an unknown cluster lies on remembered objects.
fn explained(
    unknown: &Obstacle,
    kept: &[(Obstacle, Object)],
    view: &DepthView,
    cfg: &MemoryConfig,
) -> bool {
    let object = unknown.to_object("unknown");
    let (cells, voxel) = match &object.shape {
        Shape::Voxels {
            voxel_size,
            centers,
        } => (
            centers
                .iter()
                .map(|c| object.pose.transform_point(*c))
                .collect::<Vec<_>>(),
            *voxel_size,
        ),
        _ => return false,
    };
    let half_diagonal = voxel * 0.5 * 3f64.sqrt();
    let (mut visible, mut on_kept) = (0usize, 0usize);
    for c in cells {
        if view.visibility(c, half_diagonal + cfg.surface_margin) != Visibility::Surface {
            continue;
        }
        visible += 1;
        if kept
            .iter()
            .any(|(_, k)| k.signed_distance(c) <= half_diagonal + cfg.explain_distance)
        {
            on_kept += 1;
        }
    }
    visible > 0 && on_kept as f64 >= cfg.explain_fraction * visible as f64
}

/// Points on the surface of a primitive object (base frame), a few centimetres apart.
fn surface_samples(object: &Object) -> Vec<DVec3> {
    let mut local = Vec::new();
    match &object.shape {
        Shape::Cylinder { radius, height } => {
            for k in 0..=6 {
                let z = (k as f64 / 6.0 - 0.5) * height;
                for i in 0..24 {
                    let a = i as f64 / 24.0 * std::f64::consts::TAU;
                    local.push(DVec3::new(radius * a.cos(), radius * a.sin(), z));
                }
            }
            for r in [0.0, 0.5, 1.0] {
                for i in 0..12 {
                    let a = i as f64 / 12.0 * std::f64::consts::TAU;
                    local.push(DVec3::new(
                        r * radius * a.cos(),
                        r * radius * a.sin(),
                        height / 2.0,
                    ));
                }
            }
        }
        Shape::Box { size } => {
            let h = *size * 0.5;
            for axis in 0..3 {
                for sign in [-1.0, 1.0] {
                    for i in 0..=4 {
                        for j in 0..=4 {
                            let (s, t) = (i as f64 / 2.0 - 1.0, j as f64 / 2.0 - 1.0);
                            let mut p = DVec3::ZERO;
                            p[axis] = sign * h[axis];
                            p[(axis + 1) % 3] = s * h[(axis + 1) % 3];
                            p[(axis + 2) % 3] = t * h[(axis + 2) % 3];
                            local.push(p);
                        }
                    }
                }
            }
        }
        Shape::Sphere { radius } => {
            // Fibonacci sphere.
            let n = 100;
            for i in 0..n {
                let z = 1.0 - 2.0 * (i as f64 + 0.5) / n as f64;
                let r = (1.0 - z * z).sqrt();
                let a = i as f64 * 2.399_963_229_728_653;
                local.push(*radius * DVec3::new(r * a.cos(), r * a.sin(), z));
            }
        }
        _ => {}
    }
    local
        .into_iter()
        .map(|p| object.pose.transform_point(p))
        .collect()
}

/// Settings of [`WorldModel`].
#[derive(Clone, Copy, Debug)]
pub struct WorldConfig {
    /// The known-object memory inside.
    pub memory: MemoryConfig,
    /// An obstacle of a frame continues one of the previous frame when their centres are
    /// within this, metres (else it is a new obstacle).
    pub track_gate: f64,
    /// Speed estimates are clamped to this, m/s.
    pub max_speed: f64,
    /// A speed is the centre's displacement over (at least) this long, s: one frame's
    /// centre jitter over a long baseline is a small speed.
    pub speed_window: f64,
    /// Centre jitter subtracted from a displacement before it counts as motion, m.
    pub centre_noise: f64,
    /// A remembered unknown cell is dropped when the robot's body (its spheres at the frame's
    /// joints, grown by this) holds it, metres.
    pub robot_clearance: f64,
    /// A pixel without a depth reading clears the remembered cells on its ray: the sensor
    /// returns nothing beyond its range (a Kinect v2 or the simulated camera looking past the
    /// wall). Set it false for a sensor that also loses returns on dark or shiny surfaces.
    pub no_return_clears: bool,
}

impl Default for WorldConfig {
    fn default() -> WorldConfig {
        WorldConfig {
            memory: MemoryConfig::default(),
            track_gate: 0.35,
            max_speed: 2.5,
            speed_window: 0.25,
            centre_noise: 0.02,
            robot_clearance: 0.02,
            no_return_clears: true,
        }
    }
}

/// One obstacle of the world model with what is known of its motion.
#[derive(Clone, Debug, PartialEq)]
pub struct TrackedObstacle {
    /// The obstacle (base frame).
    pub obstacle: Obstacle,
    /// Track id: the same object keeps its id from frame to frame.
    pub id: u64,
    /// Estimated speed of its centre, m/s: its displacement over the speed window less the
    /// centre noise (0 for a first sighting and for remembered space).
    pub speed: f64,
    /// Stamp of the first frame that saw it, s.
    pub first_seen: f64,
}

/// What one [`WorldModel::update`] did.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct WorldUpdate {
    /// The obstacles to check and plan against now.
    pub obstacles: Vec<TrackedObstacle>,
    /// Ids of obstacles this frame saw for the first time.
    pub new_ids: Vec<u64>,
    /// Unknown cells of earlier frames kept because this frame did not see their space.
    pub remembered_cells: usize,
    /// Unknown cells of earlier frames dropped because this frame saw their space empty.
    pub carved_cells: usize,
    /// The known-object memory's decisions.
    pub memory: MemoryUpdate,
}

#[derive(Clone, Debug)]
struct Track {
    id: u64,
    label: ObstacleLabel,
    center: DVec3,
    /// Recent (stamp, centre), oldest first, spanning about the speed window.
    past: std::collections::VecDeque<(f64, DVec3)>,
    speed: f64,
    first_seen: f64,
}

/// The world model over time: the one place that fuses frames.
///
/// - Every frame's obstacles are in it from that frame on (with their shadow volumes: hidden
///   space is occupied).
/// - Unknown space seen occupied stays occupied until a frame sees it **empty**: each
///   remembered unknown voxel cell is kept while later frames see it hidden (behind something
///   nearer, behind the arm) or not at all (out of view), and dropped when a frame measures
///   space beyond it (seen through), finds no return on its ray (with
///   [`WorldConfig::no_return_clears`]), or measures a surface there that perception did not
///   call an obstacle (the table where a box stood), or when the robot's body holds it.
/// - Known objects (the CNN's fits, [`WorldModel::adopt_known`]) are carried by a
///   [`SceneMemory`]: hidden ones are kept, seen-through ones forgotten.
/// - Each obstacle is tracked by its centre from frame to frame (nearest centre of the same
///   label within [`WorldConfig::track_gate`]) and gets a speed estimate, which the watcher's
///   separation margin uses.
#[derive(Clone, Debug)]
pub struct WorldModel {
    memory: SceneMemory,
    config: WorldConfig,
    /// Unknown cells of earlier frames (centre, voxel size).
    remembered: Vec<(DVec3, f64)>,
    tracks: Vec<Track>,
    next_id: u64,
}

impl WorldModel {
    /// An empty world model.
    pub fn new(config: WorldConfig) -> WorldModel {
        WorldModel {
            memory: SceneMemory::new(config.memory),
            config,
            remembered: Vec::new(),
            tracks: Vec::new(),
            next_id: 1,
        }
    }

    /// The known objects held now.
    pub fn known(&self) -> &[Obstacle] {
        self.memory.known()
    }

    /// Adopts known-object fits (the CNN's, which arrive later than the frame they came
    /// from): each replaces the remembered object of its label; from the next frame on, the
    /// unknown slivers a kept known object explains are dropped.
    pub fn adopt_known(&mut self, fits: &[Obstacle]) {
        for fit in fits.iter().filter(|f| f.label != ObstacleLabel::Unknown) {
            self.memory.known.retain(|k| k.label != fit.label);
            self.memory.known.push(fit.clone());
        }
    }

    /// Fuses one frame's perceived obstacles (taken at `stamp`, with the robot's collision
    /// spheres at the frame's joints in `robot`).
    pub fn update(
        &mut self,
        frame: &Frame,
        stamp: f64,
        perceived: &ObstacleSet,
        robot: &[crate::Sphere],
    ) -> WorldUpdate {
        let view = DepthView::new(frame);
        let memory = self.memory.update(frame, perceived);
        // This frame's unknown cells, keyed on a grid to find remembered ones it repeats.
        let key = |c: DVec3, s: f64| {
            let k = c / s;
            (k.x.round() as i64, k.y.round() as i64, k.z.round() as i64)
        };
        let mut now = std::collections::HashSet::new();
        let mut cells_now: Vec<(DVec3, f64)> = Vec::new();
        for o in &memory.obstacles.obstacles {
            if let (ShapeKind::Voxels, Some(s), Some(centers)) =
                (o.shape, o.voxel_size, o.centers.as_ref())
            {
                for c in centers {
                    let c = DVec3::from_array(*c);
                    now.insert(key(c, s));
                    cells_now.push((c, s));
                }
            }
        }
        let margin = self.config.memory.surface_margin;
        let clearance = self.config.robot_clearance;
        let mut carved = 0usize;
        let mut unseen = 0usize;
        let mut kept_cells = Vec::new();
        for &(c, s) in &self.remembered {
            if now.contains(&key(c, s)) {
                continue;
            }
            let in_robot = robot
                .iter()
                .any(|sp| (c - sp.center).length() < sp.radius + clearance + 0.5 * s);
            let visibility = view.visibility(c, margin);
            let seen_empty = match visibility {
                Visibility::Free | Visibility::Surface => true,
                Visibility::Hidden | Visibility::Unknown => false,
            };
            let seen_empty = seen_empty
                || (visibility == Visibility::Unknown
                    && self.config.no_return_clears
                    && view.no_reading(c));
            if visibility == Visibility::Unknown && !seen_empty {
                unseen += 1;
            }
            if in_robot || seen_empty {
                carved += 1;
            } else {
                kept_cells.push((c, s));
            }
        }
        let obstacles = memory.obstacles.obstacles.clone();
        let remembered_cells = kept_cells.len();
        tracing::debug!(
            remembered_cells,
            carved,
            unseen,
            "world model: remembered unknown space"
        );
        let remembered_space = (!kept_cells.is_empty()).then(|| {
            let size = kept_cells.iter().map(|c| c.1).fold(0.0, f64::max);
            Obstacle::voxels(
                ObstacleLabel::Unknown,
                size,
                kept_cells.iter().map(|c| c.0).collect(),
                0,
                0.0,
            )
        });
        self.remembered = cells_now;
        self.remembered.extend(kept_cells);
        // Tracks: the nearest previous centre of the same label within the gate.
        let mut tracks = Vec::with_capacity(obstacles.len());
        let mut used = vec![false; self.tracks.len()];
        let mut out = Vec::with_capacity(obstacles.len());
        let mut new_ids = Vec::new();
        for o in obstacles {
            let center = DVec3::from_array(o.center);
            let best = self
                .tracks
                .iter()
                .enumerate()
                .filter(|(k, t)| !used[*k] && t.label == o.label)
                .map(|(k, t)| (k, (t.center - center).length()))
                .filter(|(_, d)| *d <= self.config.track_gate)
                .min_by(|a, b| a.1.total_cmp(&b.1));
            let track = match best {
                Some((k, _)) => {
                    used[k] = true;
                    let t = &self.tracks[k];
                    let mut past = t.past.clone();
                    past.push_back((stamp, center));
                    // Keep the newest entry that is at least the window old, and all after it.
                    while past.len() > 2 && stamp - past[1].0 >= self.config.speed_window {
                        past.pop_front();
                    }
                    let (t0, c0) = past[0];
                    let dt = stamp - t0;
                    let speed = if dt > 1e-6 {
                        ((center - c0).length() - self.config.centre_noise).max(0.0) / dt
                    } else {
                        t.speed
                    };
                    Track {
                        id: t.id,
                        label: o.label,
                        center,
                        past,
                        speed: speed.min(self.config.max_speed),
                        first_seen: t.first_seen,
                    }
                }
                None => {
                    let id = self.next_id;
                    self.next_id += 1;
                    new_ids.push(id);
                    Track {
                        id,
                        label: o.label,
                        center,
                        past: std::collections::VecDeque::from([(stamp, center)]),
                        speed: 0.0,
                        first_seen: stamp,
                    }
                }
            };
            out.push(TrackedObstacle {
                obstacle: o,
                id: track.id,
                speed: track.speed,
                first_seen: track.first_seen,
            });
            tracks.push(track);
        }
        self.tracks = tracks;
        // Space remembered from earlier frames: not a tracked object (id 0), at rest.
        if let Some(obstacle) = remembered_space {
            out.push(TrackedObstacle {
                obstacle,
                id: 0,
                speed: 0.0,
                first_seen: stamp,
            });
        }
        WorldUpdate {
            obstacles: out,
            new_ids,
            remembered_cells,
            carved_cells: carved,
            memory,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use evade_camera::{CameraInfo, DepthImage, RgbImage};

    /// A camera at (0, -1, 0.5) looking along +y (base), registered, 160×120, whose depth
    /// image is a flat wall at `wall` metres, with a nearer patch at `near` over the columns
    /// `cols`.
    fn frame(wall: f64, near: Option<(f64, std::ops::Range<u32>)>) -> Frame {
        let (w, h) = (160u32, 120u32);
        // camera z (forward) = base +y, camera x (right) = base +x, camera y (down) = base -z
        let rot = glam::DMat3::from_cols(
            DVec3::new(1.0, 0.0, 0.0),
            DVec3::new(0.0, 0.0, -1.0),
            DVec3::new(0.0, 1.0, 0.0),
        );
        let base_from_camera = Pose {
            rotation: rot,
            translation: DVec3::new(0.0, -1.0, 0.5),
        };
        let mut camera = CameraInfo::kinect_v2(base_from_camera);
        camera.width = w;
        camera.height = h;
        camera.fx = 100.0;
        camera.fy = 100.0;
        camera.cx = 79.5;
        camera.cy = 59.5;
        camera.depth_scale = 0.001;
        let mut depth = vec![(wall * 1000.0) as u16; (w * h) as usize];
        if let Some((z, cols)) = near {
            for v in 0..h {
                for u in cols.clone() {
                    depth[(v * w + u) as usize] = (z * 1000.0) as u16;
                }
            }
        }
        Frame {
            camera,
            color: RgbImage {
                width: w,
                height: h,
                data: vec![0; (3 * w * h) as usize],
            },
            depth: DepthImage {
                width: w,
                height: h,
                data: depth,
                scale: 0.001,
            },
            labels: None,
        }
    }

    fn cylinder(label: ObstacleLabel, at: [f64; 3]) -> Obstacle {
        Obstacle {
            label,
            shape: ShapeKind::Cylinder,
            center: at,
            rpy: [0.0; 3],
            radius: Some(0.04),
            height: Some(0.1),
            size: None,
            voxel_size: None,
            centers: None,
            points: 100,
            confidence: 0.9,
        }
    }

    fn voxels(centers: Vec<[f64; 3]>) -> Obstacle {
        Obstacle {
            label: ObstacleLabel::Unknown,
            shape: ShapeKind::Voxels,
            center: centers[0],
            rpy: [0.0; 3],
            radius: None,
            height: None,
            size: None,
            voxel_size: Some(0.02),
            centers: Some(centers),
            points: 10,
            confidence: 0.5,
        }
    }

    #[test]
    fn visibility_classifies_against_the_measured_depth() {
        let f = frame(2.0, None);
        let view = DepthView::new(&f);
        // on the optical axis: camera at y = -1, wall at y = 1
        assert_eq!(
            view.visibility(DVec3::new(0.0, 0.0, 0.5), 0.02),
            Visibility::Free
        );
        assert_eq!(
            view.visibility(DVec3::new(0.0, 1.0, 0.5), 0.02),
            Visibility::Surface
        );
        assert_eq!(
            view.visibility(DVec3::new(0.0, 1.5, 0.5), 0.02),
            Visibility::Hidden
        );
        assert_eq!(
            view.visibility(DVec3::new(0.0, -2.0, 0.5), 0.02),
            Visibility::Unknown,
            "behind the camera"
        );
        assert_eq!(
            view.visibility(DVec3::new(50.0, 1.0, 0.5), 0.02),
            Visibility::Unknown,
            "outside the image"
        );
    }

    #[test]
    fn an_occluded_known_object_is_kept_and_explains_its_slivers() {
        let mut memory = SceneMemory::new(MemoryConfig::default());
        // obj1's axis 2 m in front of the camera; its front at depth 1.96 m, columns 77–82
        let obj1 = cylinder(ObstacleLabel::Obj1, [0.0, 1.0, 0.5]);
        let first = ObstacleSet {
            obstacles: vec![obj1.clone()],
        };
        let u = memory.update(&frame(3.0, None), &first);
        assert_eq!(u.obstacles, first);
        assert_eq!(memory.known().len(), 1);
        // second frame: a new thing at depth 1.5 m hides columns 70..80; columns 80..83 still
        // show the cylinder's right edge (depth 1.974 m at x = 0.03), which perception reported
        // as an unknown sliver; the wall at 3 m elsewhere
        let mut second_frame = frame(3.0, Some((1.5, 70..80)));
        for v in 0..120u32 {
            for u in 80..83u32 {
                second_frame.depth.data[(v * 160 + u) as usize] = 1974;
            }
        }
        let sliver = voxels(vec![[0.03, 0.97, 0.5], [0.03, 0.97, 0.52]]);
        let new_thing = voxels(vec![[-0.03, 0.5, 0.5], [-0.03, 0.5, 0.52]]);
        let second = ObstacleSet {
            obstacles: vec![sliver, new_thing.clone()],
        };
        let u = memory.update(&second_frame, &second);
        assert_eq!(u.kept, vec![ObstacleLabel::Obj1]);
        assert!(u.forgotten.is_empty());
        assert_eq!(u.explained_unknowns, 1, "{u:?}");
        assert_eq!(u.obstacles.obstacles, vec![new_thing, obj1]);
    }

    #[test]
    fn a_known_object_seen_through_is_forgotten() {
        let mut memory = SceneMemory::new(MemoryConfig::default());
        let obj2 = cylinder(ObstacleLabel::Obj2, [0.0, 1.0, 0.5]);
        memory.update(
            &frame(2.0, None),
            &ObstacleSet {
                obstacles: vec![obj2],
            },
        );
        // the wall at 3 m is measured where the cylinder was: it has gone
        let u = memory.update(&frame(3.0, None), &ObstacleSet::default());
        assert_eq!(u.forgotten, vec![ObstacleLabel::Obj2]);
        assert!(u.obstacles.obstacles.is_empty());
        assert!(memory.known().is_empty());
    }

    #[test]
    fn a_refound_object_takes_the_new_fit() {
        let mut memory = SceneMemory::new(MemoryConfig::default());
        memory.update(
            &frame(2.0, None),
            &ObstacleSet {
                obstacles: vec![cylinder(ObstacleLabel::Obj1, [0.0, 1.0, 0.5])],
            },
        );
        let moved = cylinder(ObstacleLabel::Obj1, [0.1, 1.0, 0.5]);
        let u = memory.update(
            &frame(2.0, None),
            &ObstacleSet {
                obstacles: vec![moved.clone()],
            },
        );
        assert_eq!(u.obstacles.obstacles, vec![moved.clone()]);
        assert_eq!(memory.known(), &[moved]);
    }
    /// The world model keeps unknown space until a frame sees it empty, and tracks speed.
    #[test]
    fn world_model_drops_space_only_when_seen_empty() {
        let mut world = WorldModel::new(WorldConfig::default());
        let thing = ObstacleSet {
            obstacles: vec![voxels(vec![[0.0, 0.5, 0.5], [0.02, 0.5, 0.5]])],
        };
        let u = world.update(&frame(3.0, None), 0.0, &thing, &[]);
        assert_eq!(u.obstacles.len(), 1);
        assert_eq!(u.new_ids.len(), 1);
        // Hidden behind something nearer (1 m, all columns): kept, not re-perceived.
        let hidden = frame(1.0, None);
        let u = world.update(&hidden, 0.1, &ObstacleSet::default(), &[]);
        assert_eq!(u.remembered_cells, 2, "{u:?}");
        assert_eq!(u.obstacles.len(), 1);
        // The robot's body holds one cell: that one goes.
        let arm = [crate::Sphere {
            center: DVec3::new(-0.03, 0.5, 0.5),
            radius: 0.005,
        }];
        let u = world.update(&hidden, 0.2, &ObstacleSet::default(), &arm);
        assert_eq!((u.remembered_cells, u.carved_cells), (1, 1));
        // Seen through (the wall at 3 m measured behind it): dropped.
        let u = world.update(&frame(3.0, None), 0.3, &ObstacleSet::default(), &[]);
        assert_eq!((u.remembered_cells, u.carved_cells), (0, 1));
        assert!(u.obstacles.is_empty());
    }

    #[test]
    fn world_model_tracks_a_moving_obstacle() {
        let mut world = WorldModel::new(WorldConfig::default());
        let at = |x: f64| ObstacleSet {
            obstacles: vec![cylinder(ObstacleLabel::Unknown, [x, 0.5, 0.5])],
        };
        let f = frame(3.0, None);
        let first = world.update(&f, 0.0, &at(0.0), &[]);
        let second = world.update(&f, 0.1, &at(0.1), &[]);
        assert_eq!(first.obstacles[0].id, second.obstacles[0].id);
        // 0.1 m in 0.1 s, less the 2 cm of centre noise.
        assert!((second.obstacles[0].speed - 0.8).abs() < 1e-6);
        // Jitter below the noise is no motion.
        let still = world.update(&f, 0.15, &at(0.105), &[]);
        assert!(still.obstacles[0].speed < 0.8);
        assert_eq!(second.obstacles[0].first_seen, 0.0);
        // Beyond the gate: a new object.
        let third = world.update(&f, 0.25, &at(1.0), &[]);
        assert_ne!(third.obstacles[0].id, first.obstacles[0].id);
    }
}
