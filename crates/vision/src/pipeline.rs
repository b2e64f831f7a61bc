//! The perception pipeline: one RGB-D frame (and, optionally, a per-pixel label image) in,
//! obstacles in the robot base frame out.
//!
//! Stages: back-project → transform into the base frame → segmentation (the label image if
//! given, else the known objects' colour models, [`crate::known`]) → crop and voxel-downsample what is not a known object →
//! structure filter (static cell, robot at its joints) → known objects fitted from their own
//! pixels → Euclidean clustering of the rest → shadow volumes of the unknown clusters (and of
//! their continuations behind whatever hides part of them).
//!
//! A known object's pixels are clustered into instances, and each instance is fitted. An
//! instance one fit does not explain (two touching objects of one class) is halved and the
//! halves fitted; fits of two classes that interpenetrate (one object whose pixels the
//! segmenter split between two classes) are one object, of the class its size says; a fit
//! whose size rules out the class it was labelled with and matches another known object is
//! re-classified (colour cannot tell a dim orange cylinder from a mahogany one, size can);
//! the known-object pixels inside a fit, and its edge pixels without depth, take the class
//! decided for the object ([`Perception::pixel_classes`]); and the known-object pixels that
//! no fit explains join the unknown candidates, so nothing the camera saw is dropped.

use std::time::Instant;

use glam::{DVec3, Vec3};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use evade_kinematics::Pose;

use crate::VisionError;
use crate::cloud::{OrganisedCloud, Pinhole, Workspace, grid_neighbours};
use crate::cluster::cluster_cells;
use crate::fit::{box_with_yaw, fit_upright_cylinder};
use crate::label::Class;
use crate::obstacle::{Obstacle, ObstacleLabel, ObstacleSet};
use crate::shadow::{
    OcclusionParams, ShadowParams, Space, cell_center, occluded_edges, shadow_cells,
};
use crate::structure::{DepthNoiseParams, Sphere, StaticBox, StructureFilter};
use crate::voxel::{downsample, key_of};

/// How an unknown object is reported.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum UnknownShape {
    /// The occupied voxels of the object and its shadow (tight; the default).
    #[default]
    Voxels,
    /// One upright box around them, aligned with the viewing direction.
    Box,
}

pub use crate::known::KnownObject;

/// The label-free recogniser: pixels that any known object's colour model holds
/// ([`crate::known::colour_masks`]) are clustered in 3-D, and each cluster is given, of the
/// known objects whose colour holds at least `min_colour_share` of its pixels, the one whose
/// radius and height its measured size matches best (none matching: its points stay unknown
/// candidates). Colour decides which objects a cluster may be — a red cylinder cannot be the
/// orange one — and size decides among those whose colours overlap (the seed's orange and
/// mahogany cylinders have one hue and differ in brightness, which the light changes).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Recogniser {
    /// Smallest share of a cluster's pixels a known object's colour model must hold for the
    /// cluster to be that object, in (0, 1].
    pub min_colour_share: f64,
}

impl Default for Recogniser {
    fn default() -> Self {
        Recogniser {
            min_colour_share: 0.3,
        }
    }
}

/// The text formats of a perception configuration file.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ConfigFormat {
    /// JSON.
    Json,
    /// TOML.
    Toml,
}

impl ConfigFormat {
    /// TOML for a `.toml` file, JSON otherwise.
    pub fn of_path(path: &std::path::Path) -> ConfigFormat {
        match path.extension().and_then(|e| e.to_str()) {
            Some(e) if e.eq_ignore_ascii_case("toml") => ConfigFormat::Toml,
            _ => ConfigFormat::Json,
        }
    }
}

/// Every tunable of the pipeline (metres unless named). `Default` is the seed cell. Read a
/// file with [`PerceptionConfig::load`] or [`PerceptionConfig::parse`] (missing fields take
/// their defaults; unknown fields and invalid values are refused, naming them).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PerceptionConfig {
    /// Region of interest in the base frame.
    pub workspace: Workspace,
    /// Depth beyond this is ignored.
    pub max_range: f64,
    /// Cell of the downsampling grid (and of clustering).
    pub voxel_size: f64,
    /// The static cell (table, wall), removed geometrically.
    pub static_boxes: Vec<StaticBox>,
    /// How close to a static box a point counts as part of it.
    pub static_tolerance: f64,
    /// Each frame's depth noise, measured behind the static boxes, widens `static_tolerance`
    /// along the viewing rays ([`crate::structure`]; `max_tolerance = 0` turns it off).
    pub depth_noise: DepthNoiseParams,
    /// Padding around the robot's collision spheres for the self-filter.
    pub self_padding: f64,
    /// Padding within which robot-labelled pixels are dropped (labels must agree with the
    /// model: a "robot" pixel far from the robot is kept as a possible obstacle). 5 cm: at
    /// 8 cm the part of an unknown box next to the arm that the segmenter took for the robot
    /// was dropped (91 % covered); at 3–5 cm no robot point became an obstacle on 560 random
    /// layouts.
    pub robot_label_padding: f64,
    /// Cells that touch within this many cells join a cluster.
    pub cluster_reach: i32,
    /// Smallest unknown cluster, in occupied cells.
    pub min_cluster_voxels: usize,
    /// Smallest unknown cluster, in points.
    pub min_cluster_points: usize,
    /// Points within this distance of a fitted known object belong to it.
    pub known_margin: f64,
    /// Hidden space assumed behind an unknown surface.
    pub shadow_depth: f64,
    /// Where an unknown object's silhouette ends at something nearer the camera, the object
    /// may go on behind it: up to this far across the view (0: off).
    pub occlusion_reach: f64,
    /// A neighbouring pixel this much nearer than an unknown object's edge hides it.
    pub occluder_step: f64,
    /// Cell of unknown obstacles.
    pub obstacle_voxel_size: f64,
    /// Output shape of unknown obstacles.
    pub unknown_shape: UnknownShape,
    /// An object whose lowest point is within this of a table top stands on it.
    pub support_gap: f64,
    /// The known objects ([`crate::known`]; default: the seed's two cylinders).
    pub known: Vec<KnownObject>,
    /// How known objects are found without a label image.
    pub recogniser: Recogniser,
    /// Drop time-of-flight flying pixels before anything else.
    pub flying_pixel_filter: bool,
}

impl Default for PerceptionConfig {
    fn default() -> Self {
        PerceptionConfig {
            workspace: Workspace::default(),
            max_range: 6.0,
            voxel_size: 0.01,
            static_boxes: vec![StaticBox::seed_table(), StaticBox::seed_wall()],
            static_tolerance: 0.015,
            depth_noise: DepthNoiseParams::default(),
            self_padding: 0.02,
            robot_label_padding: 0.05,
            cluster_reach: 1,
            min_cluster_voxels: 8,
            min_cluster_points: 30,
            known_margin: 0.025,
            shadow_depth: 0.25,
            occlusion_reach: 0.15,
            occluder_step: 0.04,
            obstacle_voxel_size: 0.02,
            unknown_shape: UnknownShape::Voxels,
            support_gap: 0.04,
            known: crate::known::seed_known_objects(),
            recogniser: Recogniser::default(),
            flying_pixel_filter: true,
        }
    }
}

impl PerceptionConfig {
    /// A configuration from the text of a file: missing fields take their defaults, and the
    /// result is [validated](PerceptionConfig::validate). Each entry of `known` is read on its
    /// own, so that an error names it (`known[1] (`obj2`): shape `box` is unknown …`).
    pub fn parse(text: &str, format: ConfigFormat) -> Result<PerceptionConfig, VisionError> {
        let bad = |what: String| VisionError::Config(what);
        let mut value: serde_json::Value = match format {
            ConfigFormat::Json => {
                serde_json::from_str(text).map_err(|e| bad(format!("not valid JSON: {e}")))?
            }
            ConfigFormat::Toml => {
                let t: toml::Table =
                    toml::from_str(text).map_err(|e| bad(format!("not valid TOML: {e}")))?;
                serde_json::to_value(t).map_err(|e| bad(format!("TOML value: {e}")))?
            }
        };
        let Some(fields) = value.as_object_mut() else {
            return Err(bad(
                "a perception configuration is a table (JSON object) of settings".into(),
            ));
        };
        let known = fields.remove("known");
        let mut config: PerceptionConfig =
            serde_json::from_value(value).map_err(|e| bad(e.to_string()))?;
        if let Some(known) = known {
            let serde_json::Value::Array(entries) = known else {
                return Err(bad("known: must be a list of known objects".into()));
            };
            config.known = entries
                .into_iter()
                .enumerate()
                .map(|(i, entry)| {
                    let name = entry
                        .get("name")
                        .and_then(|n| n.as_str())
                        .map(|n| format!(" (`{n}`)"))
                        .unwrap_or_default();
                    serde_json::from_value::<KnownObject>(entry)
                        .map_err(|e| bad(format!("known[{i}]{name}: {e}")))
                })
                .collect::<Result<_, _>>()?;
        }
        config.validate()?;
        Ok(config)
    }

    /// [`PerceptionConfig::parse`] of a file, its format by its extension
    /// ([`ConfigFormat::of_path`]); errors name the file.
    pub fn load(path: &std::path::Path) -> Result<PerceptionConfig, VisionError> {
        let text = std::fs::read_to_string(path).map_err(|source| VisionError::Io {
            path: path.display().to_string(),
            source,
        })?;
        PerceptionConfig::parse(&text, ConfigFormat::of_path(path))
            .map_err(|e| VisionError::Config(format!("{}: {e}", path.display())))
    }

    /// The configuration as TOML (what [`PerceptionConfig::parse`] reads back).
    pub fn to_toml(&self) -> Result<String, VisionError> {
        toml::to_string(self).map_err(|e| VisionError::Config(format!("as TOML: {e}")))
    }

    /// Checks the numbers make sense, and the known objects ([`crate::known::validate_known`]).
    pub fn validate(&self) -> Result<(), VisionError> {
        self.workspace.validate()?;
        let positive = [
            ("max_range", self.max_range),
            ("occluder_step", self.occluder_step),
            ("voxel_size", self.voxel_size),
            ("obstacle_voxel_size", self.obstacle_voxel_size),
        ];
        for (name, v) in positive {
            if !(v.is_finite() && v > 0.0) {
                return Err(VisionError::Config(format!(
                    "{name} must be positive, is {v}"
                )));
            }
        }
        let non_negative = [
            ("static_tolerance", self.static_tolerance),
            ("self_padding", self.self_padding),
            ("robot_label_padding", self.robot_label_padding),
            ("known_margin", self.known_margin),
            ("shadow_depth", self.shadow_depth),
            ("occlusion_reach", self.occlusion_reach),
            ("support_gap", self.support_gap),
        ];
        for (name, v) in non_negative {
            if !(v.is_finite() && v >= 0.0) {
                return Err(VisionError::Config(format!("{name} must be ≥ 0, is {v}")));
            }
        }
        let n = &self.depth_noise;
        if !(0.0..=1.0).contains(&n.quantile) {
            return Err(VisionError::Config(format!(
                "depth_noise.quantile must lie in [0, 1], is {}",
                n.quantile
            )));
        }
        if !(n.margin.is_finite() && n.margin >= 0.0) {
            return Err(VisionError::Config(format!(
                "depth_noise.margin must be ≥ 0, is {}",
                n.margin
            )));
        }
        if !(n.max_tolerance.is_finite() && n.max_tolerance >= 0.0) {
            return Err(VisionError::Config(format!(
                "depth_noise.max_tolerance must be ≥ 0, is {}",
                n.max_tolerance
            )));
        }
        let share = self.recogniser.min_colour_share;
        if !(share > 0.0 && share <= 1.0) {
            return Err(VisionError::Config(format!(
                "recogniser.min_colour_share must lie in (0, 1], is {share}"
            )));
        }
        crate::known::validate_known(&self.known)
    }

    /// The table top under a base-frame point whose lowest part is at `z_low`: the highest
    /// static top whose footprint covers `(x, y)` and that lies within `support_gap` below.
    pub fn support_under(&self, x: f64, y: f64, z_low: f64) -> Option<f64> {
        self.static_boxes
            .iter()
            .filter(|b| b.covers_xy(x, y, 0.0))
            .map(StaticBox::top_z)
            .filter(|top| *top <= z_low + self.support_gap)
            .max_by(f64::total_cmp)
    }
}

/// One frame, borrowed: what the pipeline needs from a camera.
#[derive(Clone, Copy, Debug)]
pub struct FrameView<'a> {
    /// Intrinsics and size.
    pub camera: Pinhole,
    /// Extrinsics: `point_in_base = base_from_camera * point_in_camera`.
    pub base_from_camera: Pose,
    /// Depth, row-major, in units of `depth_scale` metres; 0 = no return.
    pub depth: &'a [u16],
    /// Metres per depth unit.
    pub depth_scale: f64,
    /// Colour registered to the depth, interleaved RGB8.
    pub rgb: &'a [u8],
    /// Per-pixel class ids (see [`Class`]), when a segmenter or ground truth gives them.
    pub labels: Option<&'a [u8]>,
    /// Per-pixel normalised ray `(x/z, y/z)` when the lens has distortion (else the pinhole
    /// model is used).
    pub rays: Option<&'a [[f32; 2]]>,
}

/// Seconds spent in each stage.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct StageTimings {
    /// Depth → cloud in the base frame (back-projection, flying-pixel filter and the move
    /// into the base frame in one pass).
    pub back_project: f64,
    /// Per-pixel classes (label image check or colour search).
    pub segmentation: f64,
    /// Workspace crop and grid-average downsampling.
    pub voxel_downsample: f64,
    /// Static cell and robot removal.
    pub self_filter: f64,
    /// Known-object fits.
    pub fitting: f64,
    /// Euclidean clustering of the rest.
    pub clustering: f64,
    /// Shadow volumes of unknown objects.
    pub shadow: f64,
    /// Everything.
    pub total: f64,
}

/// What the pipeline found, and how it got there.
#[derive(Clone, Debug)]
pub struct Perception {
    /// The obstacles (known objects first, then unknown ones, largest first).
    pub obstacles: ObstacleSet,
    /// The per-pixel classes the pipeline decided: the input labels (or the label-free
    /// recogniser's), with each fitted known object's pixels given the class decided for the
    /// whole object, and pixels of unknown obstacles marked [`Class::Unknown`].
    pub pixel_classes: Vec<u8>,
    /// The organised cloud in the base frame.
    pub cloud_in_base: OrganisedCloud,
    /// Points in the workspace that were not structure nor a known object (after the filter).
    pub candidate_voxels: usize,
    /// Stage timings.
    pub timings: StageTimings,
}

fn secs(t: Instant) -> f64 {
    t.elapsed().as_secs_f64()
}

/// Runs the pipeline on one frame. `robot_spheres` are the robot's collision spheres (base
/// frame) at the joints of the capture, for the self-filter; empty if unknown.
pub fn perceive(
    frame: &FrameView<'_>,
    robot_spheres: &[Sphere],
    cfg: &PerceptionConfig,
) -> Result<Perception, VisionError> {
    cfg.validate()?;
    let start = Instant::now();
    let mut timings = StageTimings::default();
    let n = frame.camera.pixels();
    if frame.rgb.len() != 3 * n {
        return Err(VisionError::Input(format!(
            "colour image has {} bytes, camera {}x{} needs {}",
            frame.rgb.len(),
            frame.camera.width,
            frame.camera.height,
            3 * n
        )));
    }
    if let Some(l) = frame.labels
        && l.len() != n
    {
        return Err(VisionError::Input(format!(
            "label image has {} pixels, camera is {}x{}",
            l.len(),
            frame.camera.width,
            frame.camera.height
        )));
    }

    let t = Instant::now();
    frame.camera.check_depth_len(frame.depth.len())?;
    // Back-projection straight into the base frame (the transform stage is fused into it).
    let cloud = OrganisedCloud::from_depth_in_parent(
        &frame.camera,
        frame.rays,
        frame.depth,
        frame.depth_scale,
        cfg.max_range,
        if cfg.flying_pixel_filter { 3 } else { 0 },
        &frame.base_from_camera,
    )?;
    timings.back_project = secs(t);

    let t = Instant::now();
    // Label-free: which known objects' colour models hold each pixel; the pixels any holds
    // are one list ([`BAND`]), told apart by colour share and size once clustered.
    let masks: Option<Vec<u8>> = frame
        .labels
        .is_none()
        .then(|| crate::known::colour_masks(frame.rgb, &cfg.known));
    let mut classes: Vec<u8> = match (frame.labels, &masks) {
        (Some(l), _) => l.to_vec(),
        (None, m) => m
            .iter()
            .flatten()
            .map(|&m| if m != 0 { BAND } else { Class::Background.id() })
            .collect(),
    };
    timings.segmentation = secs(t);

    // Split the valid workspace pixels into known-object pixels and candidates.
    let t = Instant::now();
    let robot_by_label = StructureFilter::new(&[], 0.0, robot_spheres, cfg.robot_label_padding);
    // Label-free, all colour-model pixels go to one list, split by colour and size later.
    let known_ids: Vec<u8> = if frame.labels.is_none() {
        vec![BAND]
    } else {
        cfg.known.iter().map(|k| k.class_id).collect()
    };
    const CHUNK: usize = 1 << 15;
    let parts: Vec<(Vec<u32>, Vec<Vec<u32>>)> = cloud
        .points
        .par_chunks(CHUNK)
        .enumerate()
        .map(|(c, pts)| {
            let mut cand = Vec::new();
            let mut known: Vec<Vec<u32>> = vec![Vec::new(); known_ids.len()];
            for (j, p) in pts.iter().enumerate() {
                let i = c * CHUNK + j;
                if !cfg.workspace.contains(*p) {
                    continue;
                }
                let class = classes[i];
                if let Some(k) = known_ids.iter().position(|&id| id == class) {
                    known[k].push(i as u32);
                } else if Class::from_id(class).is_robot()
                    && frame.labels.is_some()
                    && robot_by_label.is_robot(*p)
                {
                    continue;
                } else {
                    cand.push(i as u32);
                }
            }
            (cand, known)
        })
        .collect();
    let mut candidates = Vec::new();
    let mut known_pixels: Vec<Vec<u32>> = vec![Vec::new(); known_ids.len()];
    for (c, k) in parts {
        candidates.extend(c);
        for (dst, src) in known_pixels.iter_mut().zip(k) {
            dst.extend(src);
        }
    }
    // Cell colours are not used downstream: positions and counts only.
    let mut grid = downsample(
        &cloud.points,
        None,
        Some(&candidates),
        cfg.voxel_size as f32,
    );
    timings.voxel_downsample = secs(t);

    let t = Instant::now();
    let mut structure = StructureFilter::new(
        &cfg.static_boxes,
        cfg.static_tolerance,
        robot_spheres,
        cfg.self_padding,
    );
    let noise = structure.measure_depth_noise(
        &grid.points,
        frame.base_from_camera.translation.as_vec3(),
        &cfg.depth_noise,
    );
    tracing::debug!(
        samples = noise.samples,
        coefficient = noise.coefficient,
        "depth noise behind the static cell"
    );
    let structure = structure;
    let mut kept: Vec<usize> = (0..grid.len())
        .into_par_iter()
        .filter(|&i| !structure.is_structure(grid.points[i]))
        .collect();
    timings.self_filter = secs(t);

    // Known objects: cluster their pixels, fit each instance.
    let t = Instant::now();
    let viewpoint = frame.base_from_camera.translation;
    let mut obstacles = Vec::new();
    let ctx = FitContext {
        cloud: &cloud,
        structure: &structure,
        viewpoint,
        pixel_angle: 1.0 / frame.camera.fx.max(frame.camera.fy),
        masks: masks.as_deref(),
        cfg,
    };
    let ctx = &ctx;
    let fits: Vec<KnownFit> = if known_ids == [BAND] {
        // Fits are independent: run them in parallel, collected in instance order.
        ctx.instances(&known_pixels[0], 1)
            .into_par_iter()
            .flat_map_iter(|inst| ctx.fit_split(inst, SPLIT_DEPTH, &|i| ctx.fit_by_size(i)))
            .collect()
    } else {
        let mut fits: Vec<KnownFit> = cfg
            .known
            .par_iter()
            .zip(known_pixels.par_iter())
            .flat_map(|(obj, pix)| {
                ctx.instances(pix, obj.min_points)
                    .into_par_iter()
                    .flat_map_iter(move |inst| {
                        ctx.fit_split(inst, SPLIT_DEPTH, &|i| {
                            ctx.fit(i, obj, obj.radius).map(|o| (obj, o))
                        })
                    })
            })
            .collect();
        ctx.merge_interpenetrating(&mut fits);
        ctx.reclassify_by_size(&mut fits);
        fits
    };
    // A fitted instance's pixels take its class (label-free: the class by size; with labels:
    // the class decided for the whole instance).
    for f in &fits {
        for &i in &f.instance.pixels {
            classes[i as usize] = f.object.class_id;
        }
        spread_to_unmeasured(
            &mut classes,
            &cloud,
            &f.instance.pixels,
            f.object.class_id,
            &known_ids,
        );
    }
    let fit_classes: Vec<u8> = fits.iter().map(|f| f.object.class_id).collect();
    obstacles.extend(fits.into_iter().map(|f| f.obstacle));
    // Known-object pixels outside the fitted instances (specks of another known class on an
    // object, edge pixels the instance dropped) that lie inside a fitted object are part of
    // it, and take its class. The others (an instance that fitted nothing, a part the fitted
    // shape leaves out) are ordinary candidates: nothing seen is dropped.
    let owner: Vec<(u32, Option<u8>)> = known_pixels
        .par_iter()
        .flat_map_iter(|pix| pix.iter().copied())
        .map(|i| {
            let p = cloud.points[i as usize].as_dvec3();
            let within = obstacles
                .iter()
                .position(|o| o.contains(p, cfg.known_margin));
            (i, within.map(|k| fit_classes[k]))
        })
        .collect();
    let mut extra: Vec<u32> = Vec::new();
    for (i, class) in owner {
        match class {
            Some(c) => classes[i as usize] = c,
            None => extra.push(i),
        }
    }
    if known_ids == [BAND] {
        // Branch-free, so it vectorises.
        let background = Class::Background.id();
        for c in classes.iter_mut() {
            *c = if *c == BAND { background } else { *c };
        }
    }
    if !extra.is_empty() {
        let more = downsample(&cloud.points, None, Some(&extra), cfg.voxel_size as f32);
        let base = grid.len();
        grid = merge_grids(grid, more);
        kept.extend((base..grid.len()).filter(|&i| !structure.is_structure(grid.points[i])));
        candidates.extend(extra);
    }
    // Candidate cells inside a fitted known object are part of it (edge pixels the
    // recogniser missed) — unless they hold more points than the object itself: then the
    // fit is a speck of a known class inside something else (a few pixels of an unknown box
    // labelled obj2, fitted with the class's prior radius), and absorbing the cells would
    // cut a hole, and its shadow, out of that object. They stay unknown candidates; the
    // known obstacle stays too.
    let mut absorbed = vec![false; kept.len()];
    for o in &obstacles {
        let inside: Vec<usize> = (0..kept.len())
            .filter(|&j| o.contains(grid.points[kept[j]].as_dvec3(), cfg.known_margin))
            .collect();
        let claimed: usize = inside.iter().map(|&j| grid.counts[kept[j]] as usize).sum();
        if claimed <= o.points {
            for j in inside {
                absorbed[j] = true;
            }
        }
    }
    let mut absorbed = absorbed.into_iter();
    kept.retain(|_| !absorbed.next().unwrap_or(false));
    timings.fitting = secs(t);

    let t = Instant::now();
    let keys: Vec<u64> = kept.iter().map(|&i| grid.keys[i]).collect();
    let clusters: Vec<Vec<usize>> = cluster_cells(&keys, cfg.cluster_reach)
        .into_iter()
        .map(|c| c.into_iter().map(|j| kept[j]).collect::<Vec<usize>>())
        .filter(|c| {
            let points: u64 = c.iter().map(|&i| grid.counts[i] as u64).sum();
            c.len() >= cfg.min_cluster_voxels && points >= cfg.min_cluster_points as u64
        })
        .collect();
    timings.clustering = secs(t);

    let t = Instant::now();
    let vp = viewpoint.as_vec3();
    let space = |q: Vec3| {
        if !cfg.workspace.contains(q) || structure.is_static(q) {
            Space::Stop
        } else if structure.is_robot(q) {
            Space::Robot
        } else {
            Space::Open
        }
    };
    // The highest point of each cell (`top`): a cell's average lies below the object's top
    // edge, and the shadow of a thin object's top, cast from there, would pass under the top
    // of its hidden back (a 4 cm box seen almost edge-on was 87 % covered).
    let (members, top) = cluster_members(&cloud, &candidates, &grid, &clusters, cfg.voxel_size);
    // Where each cluster may go on unseen behind something in front of it.
    let occlusion = OcclusionParams {
        viewpoint: vp,
        step: cfg.occluder_step as f32,
        reach: cfg.occlusion_reach as f32,
        focal: frame.camera.fx as f32,
        stride: 3,
    };
    let hidden = occluded_edges(
        &cloud,
        &members,
        clusters.len(),
        &occlusion,
        |p| !structure.is_static_measured(p),
        |q| space(q) == Space::Open,
    );
    for (c, hidden) in clusters.iter().zip(hidden) {
        let mut surface: Vec<Vec3> = c.iter().map(|&i| grid.points[i]).collect();
        let points: usize = c.iter().map(|&i| grid.counts[i] as usize).sum();
        let low = surface.iter().map(|p| p.z).fold(f32::MAX, f32::min) as f64;
        let mean = (surface.iter().copied().sum::<Vec3>() / surface.len() as f32).as_dvec3();
        let support = cfg.support_under(mean.x, mean.y, low);
        surface.extend(c.iter().filter_map(|&g| top[g]));
        surface.extend(hidden);
        let params = ShadowParams {
            viewpoint: vp,
            voxel_size: cfg.obstacle_voxel_size as f32,
            depth: cfg.shadow_depth as f32,
            support_z: support.map(|s| s as f32),
        };
        let supported = |x: f32, y: f32| {
            cfg.static_boxes.iter().any(|b| {
                b.covers_xy(x as f64, y as f64, 0.0)
                    && support.is_some_and(|s| (b.top_z() - s).abs() < 1e-9)
            })
        };
        let cells = shadow_cells(&surface, &params, space, supported);
        let centers: Vec<DVec3> = cells
            .iter()
            .map(|c| cell_center(*c, params.voxel_size).as_dvec3())
            .collect();
        let confidence = points as f64 / (points as f64 + 200.0);
        obstacles.push(match cfg.unknown_shape {
            UnknownShape::Voxels => Obstacle::voxels(
                ObstacleLabel::Unknown,
                cfg.obstacle_voxel_size,
                centers,
                points,
                confidence,
            ),
            UnknownShape::Box => {
                let view = mean - viewpoint;
                let yaw = view.y.atan2(view.x);
                match box_with_yaw(&centers, yaw, None, 0.0) {
                    Some(b) => Obstacle::cuboid(
                        ObstacleLabel::Unknown,
                        b.center,
                        [0.0, 0.0, b.yaw],
                        b.size + DVec3::splat(cfg.obstacle_voxel_size),
                        points,
                        confidence,
                    ),
                    None => continue,
                }
            }
        });
    }
    timings.shadow = secs(t);

    // Mark the pixels of unknown obstacles for the overlay.
    for &(i, _) in &members {
        classes[i as usize] = Class::Unknown.id();
    }
    timings.total = secs(start);
    tracing::debug!(?timings, obstacles = obstacles.len(), "perceived");
    Ok(Perception {
        obstacles: ObstacleSet { obstacles },
        pixel_classes: classes,
        cloud_in_base: cloud,
        candidate_voxels: kept.len(),
        timings,
    })
}

/// The candidate pixels that belong to an unknown cluster, as `(pixel, cluster index)`, and
/// the highest of those pixels' points in each cell of `grid` (the first of equal heights;
/// `None` for a cell outside the clusters).
fn cluster_members(
    cloud: &OrganisedCloud,
    candidates: &[u32],
    grid: &crate::voxel::VoxelCloud,
    clusters: &[Vec<usize>],
    voxel_size: f64,
) -> (Vec<(u32, u32)>, Vec<Option<Vec3>>) {
    let mut top: Vec<Option<Vec3>> = vec![None; grid.len()];
    if clusters.is_empty() {
        return (Vec::new(), top);
    }
    let mut cluster_of = vec![None; grid.len()];
    for (ci, c) in clusters.iter().enumerate() {
        for &g in c {
            cluster_of[g] = Some(ci as u32);
        }
    }
    let inv = 1.0 / voxel_size as f32;
    let members = candidates
        .iter()
        .filter_map(|&i| {
            let p = cloud.points[i as usize];
            let g = grid.map.get(key_of(p, inv)?)? as usize;
            let c = cluster_of[g]?;
            if top[g].is_none_or(|t| p.z > t.z) {
                top[g] = Some(p);
            }
            Some((i, c))
        })
        .collect();
    (members, top)
}

/// Pseudo class of pixels some known object's colour model holds, before they are told apart
/// by colour share and size.
const BAND: u8 = 255;

/// How far (pixels) a fitted object's class reaches into the pixels next to it that have
/// no point (the flying-pixel filter drops a silhouette's edge pixels).
const UNMEASURED_REACH: usize = 3;

/// Gives `class` to the pixels within [`UNMEASURED_REACH`] 4-neighbour steps of `pixels`
/// (a fitted object's) that have no point and carry a known class (`known_ids`): the same
/// object's edge, whose class the object's fit decided, not the pixel's own label.
fn spread_to_unmeasured(
    classes: &mut [u8],
    cloud: &OrganisedCloud,
    pixels: &[u32],
    class: u8,
    known_ids: &[u8],
) {
    let (w, h) = (cloud.width, cloud.height);
    let mut front: Vec<usize> = pixels.iter().map(|&i| i as usize).collect();
    for _ in 0..UNMEASURED_REACH {
        let mut next = Vec::new();
        for &i in &front {
            for j in grid_neighbours(i, w, h).into_iter().flatten() {
                if classes[j] != class
                    && known_ids.contains(&classes[j])
                    && cloud.points[j].x.is_nan()
                {
                    classes[j] = class;
                    next.push(j);
                }
            }
        }
        if next.is_empty() {
            break;
        }
        front = next;
    }
}

/// Appends the cells of `b` to `a` (cells present in both are averaged by count).
fn merge_grids(
    mut a: crate::voxel::VoxelCloud,
    b: crate::voxel::VoxelCloud,
) -> crate::voxel::VoxelCloud {
    for i in 0..b.len() {
        let (slot, new) = a.map.get_or_insert(b.keys[i], a.points.len() as u32);
        if new {
            a.keys.push(b.keys[i]);
            a.points.push(b.points[i]);
            a.counts.push(b.counts[i]);
            if let Some(c) = b.colors.get(i) {
                a.colors.push(*c);
            }
        } else {
            let s = slot as usize;
            let (na, nb) = (a.counts[s] as f32, b.counts[i] as f32);
            a.points[s] = (a.points[s] * na + b.points[i] * nb) / (na + nb);
            a.counts[s] += b.counts[i];
        }
    }
    a
}

/// One instance of a known class: its pixels and their base-frame points.
struct Instance {
    pixels: Vec<u32>,
    points: Vec<DVec3>,
}

/// A fitted known object: what it is, the instance it was fitted to, the obstacle.
struct KnownFit<'a> {
    object: &'a KnownObject,
    instance: Instance,
    obstacle: Obstacle,
}

impl<'a> KnownFit<'a> {
    /// The instance with its one fit, if it has one.
    fn from_whole(whole: Option<(&'a KnownObject, Obstacle)>, instance: Instance) -> Vec<Self> {
        whole
            .map(|(object, obstacle)| KnownFit {
                object,
                instance,
                obstacle,
            })
            .into_iter()
            .collect()
    }
}

/// How many times an instance may be halved when one fit does not explain it (up to
/// 2^`SPLIT_DEPTH` touching objects of one class).
const SPLIT_DEPTH: usize = 2;

/// A point farther than this outside a fitted cylinder is not explained by it (the fit
/// describes the visible surface: side and cap points lie on it within the depth noise).
const EXPLAIN_MARGIN: f64 = 0.015;

/// Two fitted cylinders whose horizontal overlap is deeper than this are one object (two
/// solids cannot interpenetrate): an instance whose pixels were given two classes.
const INTERPENETRATION: f64 = 0.02;

struct FitContext<'a> {
    cloud: &'a OrganisedCloud,
    structure: &'a StructureFilter,
    viewpoint: DVec3,
    pixel_angle: f64,
    /// Label-free: the known objects whose colour models hold each pixel (bit k: `known[k]`).
    masks: Option<&'a [u8]>,
    cfg: &'a PerceptionConfig,
}

impl<'a> FitContext<'a> {
    /// Splits pixels into spatial instances (clusters on the voxel grid), dropping structure
    /// points, instances under `min_points` and specks under a twentieth of the largest.
    fn instances(&self, pixels: &[u32], min_points: usize) -> Vec<Instance> {
        let pix: Vec<u32> = pixels
            .iter()
            .copied()
            .filter(|&i| !self.structure.is_structure(self.cloud.points[i as usize]))
            .collect();
        if pix.len() < min_points.max(10) {
            return Vec::new();
        }
        let s = self.cfg.voxel_size as f32;
        let grid = downsample(&self.cloud.points, None, Some(&pix), s);
        let clusters = cluster_cells(&grid.keys, self.cfg.cluster_reach.max(2));
        let mut cluster_of = vec![usize::MAX; grid.len()];
        for (ci, c) in clusters.iter().enumerate() {
            for &j in c {
                cluster_of[j] = ci;
            }
        }
        let mut out: Vec<Instance> = (0..clusters.len())
            .map(|_| Instance {
                pixels: Vec::new(),
                points: Vec::new(),
            })
            .collect();
        for &i in &pix {
            let p = self.cloud.points[i as usize];
            if let Some(k) = key_of(p, 1.0 / s)
                && let Some(j) = grid.map.get(k)
            {
                let inst = &mut out[cluster_of[j as usize]];
                inst.pixels.push(i);
                inst.points.push(p.as_dvec3());
            }
        }
        let largest = out.iter().map(|i| i.points.len()).max().unwrap_or(0);
        out.retain(|i| i.points.len() >= min_points.max(10) && i.points.len() * 20 >= largest);
        out
    }

    /// The support under an instance and whether it stands on it: it does when its lowest
    /// points come within `support_gap` of the table top, or when the camera cannot see a
    /// gap under it (the pixels just below its lower edge are nearer than it — the table in
    /// front, or an occluder — or have no reading).
    fn bottom(&self, inst: &Instance) -> (Option<f64>, f64) {
        let mut z: Vec<f64> = inst.points.iter().map(|p| p.z).collect();
        let low = crate::fit::quantile(&mut z, 0.01).unwrap_or(0.0);
        let mean = inst.points.iter().copied().sum::<DVec3>() / inst.points.len().max(1) as f64;
        let Some(top) = self
            .cfg
            .static_boxes
            .iter()
            .filter(|b| b.covers_xy(mean.x, mean.y, 0.0))
            .map(StaticBox::top_z)
            .filter(|t| *t <= low + self.cfg.support_gap)
            .max_by(f64::total_cmp)
        else {
            return (None, low);
        };
        if low - top <= self.cfg.support_gap {
            return (Some(top), low);
        }
        // Look under each column's lowest pixel.
        let w = self.cloud.width;
        let mut lowest: std::collections::HashMap<usize, usize> = std::collections::HashMap::new();
        for &i in &inst.pixels {
            let (u, v) = (i as usize % w, i as usize / w);
            let e = lowest.entry(u).or_insert(v);
            *e = (*e).max(v);
        }
        let (mut gap, mut hidden) = (0usize, 0usize);
        for (&u, &v) in &lowest {
            let own = self.cloud.points[v * w + u]
                .as_dvec3()
                .distance(self.viewpoint);
            let below = (v + 1..(v + 4).min(self.cloud.height))
                .map(|vv| self.cloud.points[vv * w + u])
                .find(|p| !p.x.is_nan());
            match below {
                Some(p) if p.as_dvec3().distance(self.viewpoint) > own + 0.03 => gap += 1,
                _ => hidden += 1,
            }
        }
        if hidden > gap {
            (Some(top), low)
        } else {
            (None, low)
        }
    }

    fn fit(&self, inst: &Instance, obj: &KnownObject, radius: Option<f64>) -> Option<Obstacle> {
        let (support, _) = self.bottom(inst);
        let fit = fit_upright_cylinder(
            &inst.points,
            self.viewpoint,
            support,
            f64::INFINITY,
            radius,
            self.pixel_angle,
        )?;
        let nf = fit.points as f64;
        let confidence = nf / (nf + 100.0) * (-(fit.rms / 0.01).powi(2)).exp();
        Some(Obstacle::cylinder(
            obj.label(),
            fit.center,
            [0.0; 3],
            fit.radius,
            fit.height,
            fit.points,
            confidence,
        ))
    }

    /// Fits an instance with `fit`. When the fit leaves more than a tenth of the instance's
    /// points unexplained — two touching objects of one class form one instance, and one
    /// cylinder fitted across both covers neither — the instance is halved across its
    /// horizontal extent (2-means on x, y) and each half is fitted the same way, up to `depth`
    /// times; the halves are kept when they leave at most half as many points unexplained.
    fn fit_split(
        &self,
        inst: Instance,
        depth: usize,
        fit: &(dyn Fn(&Instance) -> Option<(&'a KnownObject, Obstacle)> + Sync),
    ) -> Vec<KnownFit<'a>> {
        let whole = fit(&inst);
        let left = whole
            .as_ref()
            .map_or(inst.points.len(), |(_, o)| unexplained(&inst.points, o));
        let n = inst.points.len();
        if left * 10 <= n || depth == 0 {
            return KnownFit::from_whole(whole, inst);
        }
        let Some((a, b)) = halve(&inst) else {
            return KnownFit::from_whole(whole, inst);
        };
        let mut parts = self.fit_split(a, depth - 1, fit);
        parts.extend(self.fit_split(b, depth - 1, fit));
        let left_parts = inst
            .points
            .iter()
            .filter(|p| {
                !parts
                    .iter()
                    .any(|f| f.obstacle.contains(**p, EXPLAIN_MARGIN))
            })
            .count();
        tracing::debug!(
            points = n,
            unexplained_whole = left,
            unexplained_parts = left_parts,
            parts = parts.len(),
            "instance not explained by one fit: halved"
        );
        if !parts.is_empty() && left_parts * 2 <= left {
            parts
        } else {
            KnownFit::from_whole(whole, inst)
        }
    }

    /// Merges fitted objects of different classes that interpenetrate (one object whose
    /// pixels the segmentation split between two classes, e.g. a mahogany cylinder half
    /// taken for the orange one): their instances are joined and the joined instance is
    /// fitted as the one of their classes its measured size matches best (as
    /// [`FitContext::fit_by_size`]), else as the class of most of its points.
    fn merge_interpenetrating(&self, fits: &mut Vec<KnownFit<'a>>) {
        let overlap = |a: &Obstacle, b: &Obstacle| {
            let (Some(ra), Some(rb), Some(ha), Some(hb)) = (a.radius, b.radius, a.height, b.height)
            else {
                return false;
            };
            let (ca, cb) = (DVec3::from_array(a.center), DVec3::from_array(b.center));
            (ca.truncate() - cb.truncate()).length() < ra + rb - INTERPENETRATION
                && (ca.z - cb.z).abs() < 0.5 * (ha + hb)
        };
        // Each merge removes a fit, so this ends.
        'search: loop {
            for i in 0..fits.len() {
                for j in i + 1..fits.len() {
                    if std::ptr::eq(fits[i].object, fits[j].object)
                        || !overlap(&fits[i].obstacle, &fits[j].obstacle)
                    {
                        continue;
                    }
                    let b = fits.swap_remove(j);
                    let a = fits.swap_remove(i);
                    let majority = if a.instance.points.len() >= b.instance.points.len() {
                        a.object
                    } else {
                        b.object
                    };
                    let candidates = [a.object, b.object];
                    let mut joined = a.instance;
                    joined.pixels.extend(b.instance.pixels);
                    joined.points.extend(b.instance.points);
                    let object = self.class_by_size(&joined, &candidates).unwrap_or(majority);
                    tracing::debug!(
                        classes = ?[&a.object.name, &b.object.name],
                        chosen = %object.name,
                        "interpenetrating fits merged"
                    );
                    if let Some(obstacle) = self.fit(&joined, object, object.radius) {
                        fits.push(KnownFit {
                            object,
                            instance: joined,
                            obstacle,
                        });
                    }
                    continue 'search;
                }
            }
            break;
        }
    }

    /// Re-fits, as the known object its size says, every fit whose measured size rules out
    /// its own class and matches another (a whole mahogany cylinder labelled orange under dim
    /// light: colour cannot tell them apart there, their sizes — half the radius, 40 % of the
    /// height — can). Occlusion only makes an object look smaller across the view, and its
    /// height is measured down to the support it stands on, so a partly hidden large object
    /// still does not match the small one.
    fn reclassify_by_size(&self, fits: &mut [KnownFit<'a>]) {
        let known: Vec<&'a KnownObject> = self.cfg.known.iter().collect();
        for f in fits.iter_mut() {
            let Some((width, height)) = self.measured_size(&f.instance) else {
                continue;
            };
            if size_mismatch(f.object, width, height) < SIZE_MATCH {
                continue;
            }
            let Some(object) = class_of_size((width, height), f.instance.points.len(), &known)
            else {
                continue;
            };
            if std::ptr::eq(object, f.object) {
                continue;
            }
            if let Some(obstacle) = self.fit(&f.instance, object, object.radius) {
                tracing::debug!(
                    labelled = %f.object.name,
                    chosen = %object.name,
                    width,
                    height,
                    "known object re-classified by its size"
                );
                f.object = object;
                f.obstacle = obstacle;
            }
        }
    }

    /// The visible width (across the view) and height of an instance.
    fn measured_size(&self, inst: &Instance) -> Option<(f64, f64)> {
        let (support, low) = self.bottom(inst);
        let mut z: Vec<f64> = inst.points.iter().map(|p| p.z).collect();
        let top = crate::fit::quantile(&mut z, 0.995)?;
        let height = top - support.unwrap_or(low);
        let mean = inst.points.iter().copied().sum::<DVec3>() / inst.points.len() as f64;
        let view = (mean - self.viewpoint).truncate().normalize_or_zero();
        let across = glam::DVec2::new(-view.y, view.x);
        let mut a: Vec<f64> = inst
            .points
            .iter()
            .map(|p| p.truncate().dot(across))
            .collect();
        let width = crate::fit::quantile(&mut a, 0.99)? - crate::fit::quantile(&mut a, 0.01)?;
        Some((width, height))
    }

    /// Of `candidates`, the known object whose radius and height match the instance's
    /// measured size best, if any matches at all.
    fn class_by_size(
        &self,
        inst: &Instance,
        candidates: &[&'a KnownObject],
    ) -> Option<&'a KnownObject> {
        let size = self.measured_size(inst)?;
        class_of_size(size, inst.points.len(), candidates)
    }

    /// Label-free: which known object an instance is — of those whose colour model holds at
    /// least [`Recogniser::min_colour_share`] of its pixels, the one its visible width
    /// (across the view) and height match best — then the fit with that object's radius.
    fn fit_by_size(&self, inst: &Instance) -> Option<(&'a KnownObject, Obstacle)> {
        let known: Vec<&'a KnownObject> = match self.masks {
            Some(masks) => {
                let mut held = [0usize; 8];
                for &i in &inst.pixels {
                    let m = masks[i as usize];
                    for (k, n) in held.iter_mut().enumerate() {
                        *n += usize::from(m >> k & 1);
                    }
                }
                let need = self.cfg.recogniser.min_colour_share * inst.pixels.len() as f64;
                self.cfg
                    .known
                    .iter()
                    .zip(held)
                    .filter(|(_, n)| *n as f64 >= need)
                    .map(|(k, _)| k)
                    .collect()
            }
            None => self.cfg.known.iter().collect(),
        };
        let obj = self.class_by_size(inst, &known)?;
        self.fit(inst, obj, obj.radius).map(|o| (obj, o))
    }
}

/// Of `candidates`, the known object (with at most `points` as its fewest points) whose
/// diameter and height a measured `(width, height)` matches best, if any matches at all.
fn class_of_size<'a>(
    (width, height): (f64, f64),
    points: usize,
    candidates: &[&'a KnownObject],
) -> Option<&'a KnownObject> {
    let obj = candidates
        .iter()
        .copied()
        .filter(|k| points >= k.min_points)
        .map(|k| (k, size_mismatch(k, width, height)))
        .filter(|(_, score)| *score < SIZE_MATCH)
        .min_by(|a, b| a.1.total_cmp(&b.1))?
        .0;
    tracing::debug!(
        label = %obj.name,
        width,
        height,
        "recognised by size"
    );
    Some(obj)
}

/// Below this [`size_mismatch`], a measured size matches a known object.
const SIZE_MATCH: f64 = 0.5;

/// The size tolerance [`SIZE_MATCH`] was chosen for (the seed's objects, ±25 %).
const SEED_SIZE_TOLERANCE: f64 = 0.25;

/// How far a measured visible width and height are from a known object's diameter and
/// height: the sum of the squared relative errors (a dimension the object does not know
/// counts as matching), in units of the object's tolerance (scaled by
/// `(SEED_SIZE_TOLERANCE / size_tolerance)²`: at the seed's ±25 % the plain sum).
fn size_mismatch(k: &KnownObject, width: f64, height: f64) -> f64 {
    let dw = k.radius.map_or(0.0, |r| (width - 2.0 * r) / (2.0 * r));
    let dh = k.height.map_or(0.0, |h| (height - h) / h);
    let scale = SEED_SIZE_TOLERANCE / k.size_tolerance;
    (dw * dw + dh * dh) * scale * scale
}

/// How many of `points` lie farther than [`EXPLAIN_MARGIN`] outside `fitted`.
fn unexplained(points: &[DVec3], fitted: &Obstacle) -> usize {
    points
        .iter()
        .filter(|p| !fitted.contains(**p, EXPLAIN_MARGIN))
        .count()
}

/// Halves an instance by 2-means on the points' horizontal positions (seeded with the point
/// farthest from the mean and the point farthest from that one); `None` when a half would
/// hold under a tenth of the points (not two objects side by side).
fn halve(inst: &Instance) -> Option<(Instance, Instance)> {
    let xy: Vec<glam::DVec2> = inst.points.iter().map(|p| p.truncate()).collect();
    let n = xy.len();
    if n < 20 {
        return None;
    }
    let mean = xy.iter().copied().sum::<glam::DVec2>() / n as f64;
    let far = |from: glam::DVec2| {
        xy.iter().copied().max_by(|a, b| {
            a.distance_squared(from)
                .total_cmp(&b.distance_squared(from))
        })
    };
    let mut ca = far(mean)?;
    let mut cb = far(ca)?;
    let mut side = vec![false; n];
    for _ in 0..10 {
        for (s, p) in side.iter_mut().zip(&xy) {
            *s = p.distance_squared(cb) < p.distance_squared(ca);
        }
        let (mut sa, mut sb, mut na, mut nb) =
            (glam::DVec2::ZERO, glam::DVec2::ZERO, 0usize, 0usize);
        for (s, p) in side.iter().zip(&xy) {
            if *s {
                sb += *p;
                nb += 1;
            } else {
                sa += *p;
                na += 1;
            }
        }
        if na == 0 || nb == 0 {
            return None;
        }
        ca = sa / na as f64;
        cb = sb / nb as f64;
    }
    let nb = side.iter().filter(|s| **s).count();
    if nb * 10 < n || (n - nb) * 10 < n {
        return None;
    }
    let mut a = Instance {
        pixels: Vec::with_capacity(n - nb),
        points: Vec::with_capacity(n - nb),
    };
    let mut b = Instance {
        pixels: Vec::with_capacity(nb),
        points: Vec::with_capacity(nb),
    };
    for ((s, &px), &p) in side.iter().zip(&inst.pixels).zip(&inst.points) {
        let dst = if *s { &mut b } else { &mut a };
        dst.pixels.push(px);
        dst.points.push(p);
    }
    Some((a, b))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn size_tests_scale_with_the_tolerance() {
        let seed = KnownObject::seed_obj2();
        // 30 % wide: a match at the seed's ±25 % (0.09 < 0.5), not at ±5 %.
        let (w, h) = (0.08 * 1.3, 0.08);
        assert!((size_mismatch(&seed, w, h) - 0.09).abs() < 1e-12);
        let strict = KnownObject {
            size_tolerance: 0.05,
            ..seed.clone()
        };
        assert!(size_mismatch(&strict, w, h) > SIZE_MATCH);
        assert!(class_of_size((w, h), 100, &[&seed]).is_some());
        assert!(class_of_size((w, h), 100, &[&strict]).is_none());
        // Too few points for the object: no match whatever the size.
        assert!(class_of_size((0.08, 0.08), 10, &[&seed]).is_none());
    }
}
