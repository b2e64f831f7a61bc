//! Scenes for the camera: turning a geometry [`Scene`] at a joint configuration into render
//! primitives, the default camera placement, the seed's three validation scenes, the seeded
//! random scene generator for segmentation datasets, and the ground truth written beside each
//! simulated frame (`truth.json`).

use std::f64::consts::PI;

use evade_geometry::{CollisionWorld, Object, Part, Scene, Shape, ur_housings};
use evade_kinematics::{Arm, Joints, Pose, rotation_from_rpy};
use glam::{DMat3, DVec3};
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};
use serde::{Deserialize, Serialize};

use crate::CameraError;
use crate::frame::CameraInfo;
use crate::frame::Frame;
use crate::labels;
use crate::randomise::{KnownColours, Randomisation};
use crate::render::{
    DepthFamily, Light, Materials, Primitive, RenderOptions, Solid, Textures, render_with_ids,
};

/// Light grey of the arm's link tubes.
pub const LINK_COLOR: [u8; 3] = [206, 208, 212];
/// Dark blue-grey of the joint housings and the flange.
pub const JOINT_CAP_COLOR: [u8; 3] = [64, 80, 104];
/// The base housing: a darker, warmer steel grey than the links, so base and arm differ.
pub const BASE_COLOR: [u8; 3] = [118, 120, 126];
/// The tool cylinder (a dark gripper).
pub const TOOL_COLOR: [u8; 3] = [44, 44, 48];

/// Names of the built-in scenes accepted by [`builtin_scene`].
pub const BUILTIN_SCENES: [&str; 4] = ["seed-cell", "validation-1", "validation-2", "validation-3"];

/// Distance of the default camera from the robot base along +y (seed §3.3), metres.
pub const CAMERA_DISTANCE: f64 = 1.75;
/// Height of the default camera above the base frame origin, metres. The seed reports the
/// base at `[0, 0.1, 1.53]` m in its camera frame, i.e. about 0.1 m below the optical axis.
pub const CAMERA_HEIGHT: f64 = 0.10;

/// The default camera pose: [`CAMERA_DISTANCE`] in front of the base on the table side (+y),
/// [`CAMERA_HEIGHT`] up, optical axis horizontal towards the base (−y), image x towards −x of the
/// base frame, image y down.
pub fn default_base_from_camera() -> Pose {
    let rotation = DMat3::from_cols(
        DVec3::new(-1.0, 0.0, 0.0),
        DVec3::new(0.0, 0.0, -1.0),
        DVec3::new(0.0, -1.0, 0.0),
    );
    Pose::new(rotation, DVec3::new(0.0, CAMERA_DISTANCE, CAMERA_HEIGHT))
}

/// The default simulated camera: Kinect-v2 colour intrinsics at [`default_base_from_camera`],
/// full (1920 × 1080) or half (960 × 540) resolution.
pub fn default_camera(half: bool) -> CameraInfo {
    let camera = CameraInfo::kinect_v2(default_base_from_camera());
    if half { camera.half() } else { camera }
}

fn solid_of(shape: &Shape) -> Vec<(Pose, Solid)> {
    match shape {
        Shape::Box { size } => vec![(Pose::IDENTITY, Solid::Box { half: *size * 0.5 })],
        Shape::Cylinder { radius, height } => vec![(
            Pose::IDENTITY,
            Solid::Cylinder {
                radius: *radius,
                half_height: height / 2.0,
            },
        )],
        Shape::Sphere { radius } => vec![(Pose::IDENTITY, Solid::Sphere { radius: *radius })],
        Shape::Capsule { radius, length } => vec![(
            Pose::IDENTITY,
            Solid::Capsule {
                radius: *radius,
                half_length: length / 2.0,
            },
        )],
        Shape::Points { points, radius } => {
            // A zero radius is a mathematical point: draw it as a 2 mm ball so it can be seen.
            let radius = radius.max(0.002);
            points
                .iter()
                .map(|p| (Pose::from_translation(*p), Solid::Sphere { radius }))
                .collect()
        }
        Shape::Voxels {
            voxel_size,
            centers,
        } => centers
            .iter()
            .map(|c| {
                (
                    Pose::from_translation(*c),
                    Solid::Box {
                        half: DVec3::splat(voxel_size / 2.0),
                    },
                )
            })
            .collect(),
    }
}

/// The render primitives of one object (several for point and voxel sets).
pub fn object_primitives(object: &Object) -> Vec<Primitive> {
    let class = labels::class_id(object.label.as_deref(), &object.name);
    let color = object.color.unwrap_or_else(|| labels::default_color(class));
    solid_of(&object.shape)
        .into_iter()
        .map(|(object_from_solid, solid)| Primitive {
            solid,
            base_from_local: object.pose * object_from_solid,
            color,
            class,
        })
        .collect()
}

/// The render primitives of the robot at `q`: exactly the housings of
/// [`evade_geometry::ur_housings`] (the collision model's source), posed by forward kinematics,
/// in UR colours. The base is class [`labels::ROBOT_BASE`], everything else [`labels::ROBOT`].
pub fn robot_primitives(scene: &Scene, q: &Joints) -> Vec<Primitive> {
    if scene.robot.urdf.is_some() {
        tracing::warn!(
            "scene robot comes from a URDF; the camera draws the UR housings of model {}",
            scene.robot.model.name
        );
    }
    let arm = Arm::new(scene.robot.model.clone(), scene.robot.tcp);
    let frames = arm.link_frames(q);
    ur_housings(&scene.robot.model, scene.robot.tool.as_ref())
        .iter()
        .flat_map(|h| {
            let (class, color) = match h.part {
                Part::Base => (labels::ROBOT_BASE, BASE_COLOR),
                Part::Link => (labels::ROBOT, LINK_COLOR),
                Part::JointCap => (labels::ROBOT, JOINT_CAP_COLOR),
                Part::Tool => (labels::ROBOT, TOOL_COLOR),
            };
            let base_from_shape = h.pose(&frames);
            solid_of(&h.shape)
                .into_iter()
                .map(move |(shape_from_solid, solid)| Primitive {
                    solid,
                    base_from_local: base_from_shape * shape_from_solid,
                    color,
                    class,
                })
        })
        .collect()
}

/// Every primitive of a scene at robot configuration `q`.
pub fn scene_primitives(scene: &Scene, q: &Joints) -> Vec<Primitive> {
    let mut out = robot_primitives(scene, q);
    for object in &scene.objects {
        out.extend(object_primitives(object));
    }
    out
}

/// The seed's validation 1: the cell with no obstacles (table and wall only).
pub fn validation_1() -> Scene {
    let mut scene = Scene::seed_cell();
    scene
        .objects
        .retain(|o| matches!(o.label.as_deref(), Some("table" | "wall")));
    scene
}

/// Where validation 2 and 3 put the orange cylinder (obj1): on the arc the TCP sweeps from
/// start to goal, but off the camera's line of sight to the robot base, so that (as in the
/// seed's validation 2) the camera sees the base. The seed cell puts it at x = 0, in front of
/// the base.
pub const VALIDATION_OBJ1_XY: [f64; 2] = [-0.15, 0.30];

/// The seed's validation 2: the orange (obj1) and red (obj2) cylinders on the table between
/// start and goal — [`Scene::seed_cell`] with obj1 moved to [`VALIDATION_OBJ1_XY`].
pub fn validation_2() -> Scene {
    let mut scene = Scene::seed_cell();
    for o in &mut scene.objects {
        if o.label.as_deref() == Some("obj1") {
            o.pose.translation.x = VALIDATION_OBJ1_XY[0];
            o.pose.translation.y = VALIDATION_OBJ1_XY[1];
        }
    }
    scene
}

/// Name of the unknown object of validation 3.
pub const UNKNOWN_OBJECT_NAME: &str = "blue_box";

/// The seed's validation 3: both cylinders plus an object of a kind the segmenter does not
/// know (a blue box, label `unknown`) standing on the table between the camera and the robot,
/// low enough to leave the cylinders' tops in view but hiding the robot base from the camera.
pub fn validation_3() -> Scene {
    let mut scene = validation_2();
    let table_top = -0.01;
    let size = DVec3::new(0.16, 0.08, 0.10);
    scene.objects.push(Object {
        name: UNKNOWN_OBJECT_NAME.into(),
        shape: Shape::Box { size },
        pose: Pose::from_translation(DVec3::new(0.0, 0.62, table_top + size.z / 2.0)),
        label: Some("unknown".into()),
        color: Some([40, 80, 190]),
    });
    scene
}

/// A built-in scene by name (see [`BUILTIN_SCENES`]).
pub fn builtin_scene(name: &str) -> Option<Scene> {
    match name {
        "seed-cell" => Some(Scene::seed_cell()),
        "validation-1" => Some(validation_1()),
        "validation-2" => Some(validation_2()),
        "validation-3" => Some(validation_3()),
        _ => None,
    }
}

/// One object of the ground truth.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TruthObject {
    /// Object name.
    pub name: String,
    /// The scene label string, if any.
    pub label: Option<String>,
    /// The class id its pixels carry in `labels.png`.
    pub class_id: u8,
    /// Shape and size in the object frame.
    pub shape: Shape,
    /// `base_from_object` as `[x, y, z, rx, ry, rz]`.
    pub pose: Pose,
    /// Surface colour used, RGB.
    pub color: [u8; 3],
    /// Number of pixels of the object visible in the frame.
    pub visible_pixels: u64,
}

impl TruthObject {
    /// The scene object it describes.
    pub fn object(&self) -> Object {
        Object {
            name: self.name.clone(),
            shape: self.shape.clone(),
            pose: self.pose,
            label: self.label.clone(),
            color: Some(self.color),
        }
    }
}

/// Ground truth of a simulated frame (`truth.json`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Truth {
    /// Where the scene came from (`validation-2`, `random`, a file name…).
    pub scene: String,
    /// Seed of the random scene and of the sensor noise, if any.
    pub seed: Option<u64>,
    /// Robot model name.
    pub robot_model: String,
    /// Robot joint angles, radians.
    pub joints: Joints,
    /// `base_from_tcp` at those joints.
    pub tcp: Pose,
    /// The objects.
    pub objects: Vec<TruthObject>,
    /// Pixels per class id (index = id) in `labels.png`.
    pub class_pixels: [u64; labels::CLASS_COUNT],
}

impl Truth {
    /// Parses and checks `truth.json` bytes (`path` names the file in errors): finite joints,
    /// finite poses, valid shapes.
    pub fn parse(bytes: &[u8], path: &std::path::Path) -> Result<Truth, CameraError> {
        let bad = |message: String| CameraError::TruthJson {
            path: path.to_path_buf(),
            message,
        };
        let truth: Truth = serde_json::from_slice(bytes).map_err(|e| bad(e.to_string()))?;
        if truth.joints.iter().any(|q| !q.is_finite()) {
            return Err(bad(format!("joints are not finite: {:?}", truth.joints)));
        }
        for o in &truth.objects {
            let pose = o.pose.to_ur();
            if pose.iter().any(|v| !v.is_finite()) {
                return Err(bad(format!("object `{}`: pose is not finite", o.name)));
            }
            o.shape
                .validate()
                .map_err(|(key, message)| bad(format!("object `{}`: {key}: {message}", o.name)))?;
        }
        Ok(truth)
    }

    /// Reads and checks a `truth.json` file.
    pub fn read(path: &std::path::Path) -> Result<Truth, CameraError> {
        let bytes = std::fs::read(path).map_err(|source| CameraError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        Truth::parse(&bytes, path)
    }

    /// Pretty JSON with a trailing newline.
    pub fn to_json(&self) -> String {
        let mut s = serde_json::to_string_pretty(self).unwrap_or_default();
        s.push('\n');
        s
    }
}

/// A scene drawn by [`random_scene`], with everything needed to render it.
#[derive(Clone, Debug)]
pub struct SampledScene {
    /// The scene (seed cell's table and wall plus random objects).
    pub scene: Scene,
    /// A collision-free robot configuration.
    pub joints: Joints,
    /// The (jittered) camera.
    pub camera: CameraInfo,
    /// Light and noise.
    pub options: RenderOptions,
}

/// Parameters of the random scene generator.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RandomSceneParams {
    /// Largest number of objects on the table (at least 0).
    pub max_objects: usize,
    /// Probability that an object is of an unknown kind (not obj1/obj2).
    pub unknown_probability: f64,
    /// Camera position jitter (uniform per axis), metres.
    pub camera_jitter: f64,
    /// Camera rotation jitter (uniform per axis), radians.
    pub camera_rotation_jitter: f64,
    /// Half resolution (960 × 540).
    pub half: bool,
    /// Sensor noise on.
    pub noise: bool,
    /// Domain randomisation ([`crate::randomise`]; default: none).
    pub randomise: Randomisation,
    /// The known objects' colour ranges, for [`Randomisation::colours`].
    pub known_colours: KnownColours,
}

impl Default for RandomSceneParams {
    fn default() -> Self {
        RandomSceneParams {
            max_objects: 5,
            unknown_probability: 0.3,
            camera_jitter: 0.03,
            camera_rotation_jitter: 2f64.to_radians(),
            half: false,
            noise: true,
            randomise: Randomisation::NONE,
            known_colours: KnownColours::default(),
        }
    }
}

/// An sRGB colour of hue `h` (degrees), saturation `s` and value `v` in [0, 1].
fn hsv(h: f64, s: f64, v: f64) -> [u8; 3] {
    let c = v * s;
    let hp = (h.rem_euclid(360.0)) / 60.0;
    let x = c * (1.0 - (hp % 2.0 - 1.0).abs());
    let (r, g, b) = match hp as u32 {
        0 => (c, x, 0.0),
        1 => (x, c, 0.0),
        2 => (0.0, c, x),
        3 => (0.0, x, c),
        4 => (x, 0.0, c),
        _ => (c, 0.0, x),
    };
    let m = v - c;
    [r, g, b].map(|k| ((k + m) * 255.0).round().clamp(0.0, 255.0) as u8)
}

fn jitter_color(rng: &mut StdRng, c: [u8; 3], amount: f64) -> [u8; 3] {
    c.map(|k| (f64::from(k) + rng.random_range(-amount..=amount)).clamp(0.0, 255.0) as u8)
}

/// Draws one random object resting on the table top at `(x, y)`; returns it with its footprint
/// radius.
fn random_object(rng: &mut StdRng, index: usize, unknown_probability: f64) -> (Object, f64) {
    let table_top = -0.01;
    let r: f64 = rng.random();
    let yaw = rng.random_range(-PI..PI);
    let standing = |height: f64| DVec3::new(0.0, 0.0, table_top + height / 2.0);
    if r >= unknown_probability {
        // A seed cylinder, size and colour varied a little.
        let obj1 = rng.random_bool(0.5);
        let (label, base_color, radius, height) = if obj1 {
            ("obj1", labels::ORANGE, 0.08, 0.20)
        } else {
            ("obj2", labels::MAHOGANY, 0.04, 0.08)
        };
        let scale = rng.random_range(0.8..1.2);
        let radius = radius * scale;
        let height = height * rng.random_range(0.85..1.15);
        let object = Object {
            name: format!("{label}_{index}"),
            shape: Shape::Cylinder { radius, height },
            pose: Pose::from_translation(standing(height)),
            label: Some(label.into()),
            color: Some(jitter_color(rng, base_color, 12.0)),
        };
        return (object, radius);
    }
    // Unknown: hue away from the seed's orange and red (which lie within 0°–40°).
    let hue = rng.random_range(70.0..330.0);
    let color = hsv(
        hue,
        rng.random_range(0.3..0.9),
        rng.random_range(0.35..0.95),
    );
    let kind = rng.random_range(0..4);
    let (shape, pose, footprint) = match kind {
        0 => {
            let size = DVec3::new(
                rng.random_range(0.04..0.18),
                rng.random_range(0.04..0.18),
                rng.random_range(0.03..0.22),
            );
            let rot = DMat3::from_rotation_z(yaw);
            (
                Shape::Box { size },
                Pose::new(rot, standing(size.z)),
                0.5 * (size.x * size.x + size.y * size.y).sqrt(),
            )
        }
        1 => {
            let radius = rng.random_range(0.025..0.09);
            (
                Shape::Sphere { radius },
                Pose::from_translation(DVec3::new(0.0, 0.0, table_top + radius)),
                radius,
            )
        }
        2 => {
            let radius = rng.random_range(0.02..0.05);
            let length = rng.random_range(0.04..0.16);
            // Lying on its side.
            let rot = DMat3::from_rotation_z(yaw) * DMat3::from_rotation_x(PI / 2.0);
            (
                Shape::Capsule { radius, length },
                Pose::new(rot, DVec3::new(0.0, 0.0, table_top + radius)),
                length / 2.0 + radius,
            )
        }
        _ => {
            // A bottle-like cylinder.
            let radius = rng.random_range(0.02..0.06);
            let height = rng.random_range(0.06..0.25);
            (
                Shape::Cylinder { radius, height },
                Pose::from_translation(standing(height)),
                radius,
            )
        }
    };
    let object = Object {
        name: format!("unknown_{index}"),
        shape,
        pose,
        label: Some("unknown".into()),
        color: Some(color),
    };
    (object, footprint)
}

/// Places `object` (footprint radius `footprint`) on a free spot of the table, by rejection
/// sampling (50 tries); false when there was none.
fn place_on_table(
    rng: &mut StdRng,
    object: &mut Object,
    footprint: f64,
    placed: &mut Vec<(f64, f64, f64)>,
) -> bool {
    for _ in 0..50 {
        let x = rng.random_range(-0.5 + footprint..0.5 - footprint);
        let y = rng.random_range(footprint..0.75 - footprint);
        let clear_of_base = (x * x + y * y).sqrt() > footprint + 0.12;
        let clear_of_others = placed.iter().all(|&(px, py, pr)| {
            ((x - px).powi(2) + (y - py).powi(2)).sqrt() > pr + footprint + 0.01
        });
        if clear_of_base && clear_of_others {
            object.pose.translation.x = x;
            object.pose.translation.y = y;
            placed.push((x, y, footprint));
            return true;
        }
    }
    false
}

/// A seeded random cell for segmentation datasets: the seed cell's table and wall, up to
/// `max_objects` objects (seed cylinders or unknown boxes, spheres, capsules and bottles of
/// random size and colour) resting on the table without overlapping each other or the robot
/// base, a random collision-free robot configuration, a random light and a jittered camera,
/// with the domain randomisation `params.randomise` asks for ([`crate::randomise`]).
/// The same seed always gives the same scene.
pub fn random_scene(seed: u64, params: &RandomSceneParams) -> SampledScene {
    let mut rng = StdRng::seed_from_u64(seed);
    // The randomisation's own generator: switches off leave the scene as it was.
    let mut dr = StdRng::seed_from_u64(crate::render::mix64(seed ^ 0xd0_0a11_5eed_0001));
    let randomise = params.randomise;
    let mut scene = validation_1();
    scene.start = None;
    scene.goal = None;
    let count = rng.random_range(0..=params.max_objects);
    let mut placed: Vec<(f64, f64, f64)> = Vec::new();
    for index in 0..count {
        let (mut object, footprint) = random_object(&mut rng, index, params.unknown_probability);
        if place_on_table(&mut rng, &mut object, footprint, &mut placed) {
            scene.objects.push(object);
        }
    }
    if randomise.colours {
        for o in &mut scene.objects {
            let class = labels::class_id(o.label.as_deref(), &o.name);
            if let Some(c) = params.known_colours.draw(class, &mut dr) {
                o.color = Some(c);
            }
        }
    }
    if randomise.clutter {
        for k in 0..dr.random_range(1..=5) {
            let (mut object, footprint) = random_object(&mut dr, count + k, 1.0);
            object.name = format!("distractor_{k}");
            if place_on_table(&mut dr, &mut object, footprint, &mut placed) {
                scene.objects.push(object);
            }
        }
    }

    // A collision-free configuration with the arm above the table and in the camera's half.
    let world = CollisionWorld::new(&scene).ok();
    let mut joints = Scene::seed_cell()
        .start
        .unwrap_or([0.0, -PI / 2.0, 0.0, -PI / 2.0, 0.0, 0.0]);
    for _ in 0..200 {
        let q = [
            rng.random_range(-PI..PI),
            rng.random_range(-PI..0.0),
            rng.random_range(-2.8..2.8),
            rng.random_range(-PI..PI),
            rng.random_range(-PI..PI),
            rng.random_range(-PI..PI),
        ];
        if world.as_ref().is_some_and(|w| w.is_free(&q)) {
            joints = q;
            break;
        }
    }

    // Light from the upper hemisphere.
    let azimuth = rng.random_range(-PI..PI);
    let elevation: f64 = rng.random_range(0.35..1.45);
    let light = Light {
        direction_in_base: DVec3::new(
            elevation.cos() * azimuth.cos(),
            elevation.cos() * azimuth.sin(),
            elevation.sin(),
        ),
        ambient: rng.random_range(0.3..0.55),
        diffuse: rng.random_range(0.45..0.75),
        ..Light::default()
    };
    let light = if randomise.light {
        let direction = |rng: &mut StdRng, low: f64| {
            let azimuth = rng.random_range(-PI..PI);
            let elevation: f64 = rng.random_range(low..1.5);
            DVec3::new(
                elevation.cos() * azimuth.cos(),
                elevation.cos() * azimuth.sin(),
                elevation.sin(),
            )
        };
        Light {
            direction_in_base: direction(&mut dr, 0.1),
            ambient: dr.random_range(0.12..0.65),
            diffuse: dr.random_range(0.3..1.0),
            fill_direction_in_base: direction(&mut dr, -0.3),
            fill_diffuse: dr.random_range(0.0..0.45),
        }
    } else {
        light
    };

    // Jittered camera.
    let j = params.camera_jitter;
    let a = params.camera_rotation_jitter;
    let nominal = default_base_from_camera();
    let offset = DVec3::new(
        rng.random_range(-j..=j),
        rng.random_range(-j..=j),
        rng.random_range(-j..=j),
    );
    let tilt = rotation_from_rpy([
        rng.random_range(-a..=a),
        rng.random_range(-a..=a),
        rng.random_range(-a..=a),
    ]);
    let pose = Pose::new(nominal.rotation * tilt, nominal.translation + offset);
    let mut camera = CameraInfo::kinect_v2(pose);
    if params.half {
        camera = camera.half();
    }
    if randomise.camera {
        let (j, a) = (0.03, 2f64.to_radians());
        let offset = DVec3::new(
            dr.random_range(-j..=j),
            dr.random_range(-j..=j),
            dr.random_range(-j..=j),
        );
        let tilt = rotation_from_rpy([
            dr.random_range(-a..=a),
            dr.random_range(-a..=a),
            dr.random_range(-a..=a),
        ]);
        let p = camera.base_from_camera;
        camera.base_from_camera = Pose::new(p.rotation * tilt, p.translation + offset);
    }
    let noise_seed = rng.random();
    let mut options = if params.noise {
        RenderOptions::kinect_v2(noise_seed)
    } else {
        RenderOptions::exact()
    };
    options.light = light;
    if randomise.light {
        let grey = dr.random_range(10.0..120.0);
        options.background = [0, 1, 2].map(|_| (grey * dr.random_range(0.85..1.15)) as u8);
    }
    if randomise.material {
        options.materials = Some(Materials {
            seed: dr.random(),
            specular: 0.35,
            shininess: [4.0, 80.0],
            diffuse: [0.8, 1.1],
        });
    }
    if randomise.texture {
        options.textures = Some(Textures {
            seed: dr.random(),
            contrast: 0.35,
        });
    }
    if randomise.depth
        && let Some(noise) = options.noise.as_mut()
    {
        noise.dropout = dr.random_range(0.001..0.01);
        if dr.random_bool(0.5) {
            noise.depth_sigma_at_1m *= dr.random_range(0.6..2.0);
            noise.flying = dr.random_range(0.2..0.9);
            noise.edge_jump = dr.random_range(0.02..0.05);
            noise.multipath = dr.random_range(0.5..3.0);
            noise.multipath_reach = dr.random_range(4..=12);
        } else {
            noise.depth_sigma_at_1m = dr.random_range(0.0005..0.002);
            noise.family = DepthFamily::Stereo {
                baseline: dr.random_range(0.04..0.095),
                subpixel: dr.random_range(0.05..0.2),
            };
        }
    }
    SampledScene {
        scene,
        joints,
        camera,
        options,
    }
}

/// Reads a scene: a built-in name ([`BUILTIN_SCENES`]) or a scene file (TOML or JSON).
pub fn load_scene(spec: &str) -> Result<Scene, CameraError> {
    if let Some(scene) = builtin_scene(spec) {
        return Ok(scene);
    }
    let path = std::path::Path::new(spec);
    if !path.exists() {
        return Err(CameraError::InvalidArgument(format!(
            "scene `{spec}` is neither a built-in scene ({}) nor an existing file",
            BUILTIN_SCENES.join(", ")
        )));
    }
    Scene::from_file(path).map_err(|e| CameraError::InvalidArgument(e.to_string()))
}

/// Renders `scene` at `q` with `camera` and returns the frame with its ground truth (object
/// poses and shapes, joints, visible pixels per object and per class).
pub fn render_scene(
    scene_name: &str,
    seed: Option<u64>,
    scene: &Scene,
    q: &Joints,
    camera: &CameraInfo,
    options: &RenderOptions,
) -> (Frame, Truth) {
    let mut primitives = robot_primitives(scene, q);
    let mut owner: Vec<Option<usize>> = vec![None; primitives.len()];
    for (k, object) in scene.objects.iter().enumerate() {
        let p = object_primitives(object);
        owner.extend(std::iter::repeat_n(Some(k), p.len()));
        primitives.extend(p);
    }
    let rendered = render_with_ids(camera, &primitives, options);
    let mut visible = vec![0u64; scene.objects.len()];
    for &id in &rendered.primitive_ids {
        if let Some(Some(k)) = owner.get(id as usize) {
            visible[*k] += 1;
        }
    }
    let mut class_pixels = [0u64; labels::CLASS_COUNT];
    if let Some(l) = &rendered.frame.labels {
        for &c in &l.data {
            if let Some(n) = class_pixels.get_mut(c as usize) {
                *n += 1;
            }
        }
    }
    let arm = Arm::new(scene.robot.model.clone(), scene.robot.tcp);
    let truth = Truth {
        scene: scene_name.into(),
        seed,
        robot_model: scene.robot.model.name.clone(),
        joints: *q,
        tcp: arm.fk(q),
        objects: scene
            .objects
            .iter()
            .zip(&visible)
            .map(|(o, &visible_pixels)| {
                let class_id = labels::class_id(o.label.as_deref(), &o.name);
                TruthObject {
                    name: o.name.clone(),
                    label: o.label.clone(),
                    class_id,
                    shape: o.shape.clone(),
                    pose: o.pose,
                    color: o.color.unwrap_or_else(|| labels::default_color(class_id)),
                    visible_pixels,
                }
            })
            .collect(),
        class_pixels,
    };
    (rendered.frame, truth)
}
