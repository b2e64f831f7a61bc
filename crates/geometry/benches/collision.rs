//! Criterion benchmarks of the fast checker: state checks, clearance and certified segment
//! checks on the seed cell; exact state checks against the batched screen (eight
//! configurations in vector lanes) on the seed cell and a MotionBenchMaker scene (UR5 +
//! Robotiq URDF, rotated boxes).

use criterion::{Criterion, black_box, criterion_group, criterion_main};
use evade_geometry::{CollisionWorld, Scene};
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};

fn random_joints(rng: &mut StdRng) -> [f64; 6] {
    std::array::from_fn(|_| rng.random_range(-std::f64::consts::PI..std::f64::consts::PI))
}

fn bench(c: &mut Criterion) {
    let scene = Scene::seed_cell();
    let world = CollisionWorld::new(&scene).expect("seed cell loads");
    let mut rng = StdRng::seed_from_u64(7);
    let states: Vec<[f64; 6]> = (0..1024).map(|_| random_joints(&mut rng)).collect();
    let free: Vec<[f64; 6]> = states
        .iter()
        .copied()
        .filter(|q| world.is_free(q))
        .collect();
    let mut i = 0;
    c.bench_function("is_free/seed_cell/random", |b| {
        b.iter(|| {
            i = (i + 1) & 1023;
            black_box(world.is_free(black_box(&states[i])))
        })
    });
    let mut k = 0;
    c.bench_function("is_free/seed_cell/free_states", |b| {
        b.iter(|| {
            k = (k + 1) % free.len();
            black_box(world.is_free(black_box(&free[k])))
        })
    });
    c.bench_function("clearance/seed_cell", |b| {
        b.iter(|| {
            k = (k + 1) % free.len();
            black_box(world.clearance(black_box(&free[k])))
        })
    });
    // Short segments (0.1 rad per joint at most) from free states, as an RRT extends.
    let segments: Vec<([f64; 6], [f64; 6])> = free
        .iter()
        .map(|a| {
            let b: [f64; 6] = std::array::from_fn(|j| a[j] + rng.random_range(-0.1..0.1));
            (*a, b)
        })
        .collect();
    c.bench_function("motion_free/seed_cell/short", |b| {
        b.iter(|| {
            k = (k + 1) % segments.len();
            let (a, e) = &segments[k];
            black_box(world.motion_free(black_box(a), black_box(e)))
        })
    });
    if let (Some(start), Some(goal)) = (scene.start, scene.goal) {
        c.bench_function("motion_free/seed_cell/start_goal", |b| {
            b.iter(|| black_box(world.motion_free(black_box(&start), black_box(&goal))))
        });
    }
}

/// The same free configurations checked one by one (`is_free`) and eight at a time
/// (`all_free`); the batched figure is per batch of eight.
fn bench_batched(c: &mut Criterion) {
    let mbm = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/tests/data/motionbenchmaker/table_pick_ur5/scene0001.yaml"
    );
    let mbm = evade_geometry::moveit::read_planning_scene(std::path::Path::new(mbm))
        .and_then(|ps| {
            ps.to_scene(evade_geometry::RobotSpec {
                urdf: Some(evade_geometry::UrdfSource::Builtin(
                    &evade_geometry::robots::UR5_ROBOTIQ85,
                )),
                ..evade_geometry::RobotSpec::ur(
                    evade_kinematics::RobotModel::builtin("ur5").expect("built-in model"),
                )
            })
        })
        .expect("the sample MotionBenchMaker scene loads");
    for (name, scene) in [("seed_cell", Scene::seed_cell()), ("mbm_table_pick", mbm)] {
        let world = CollisionWorld::new(&scene).expect("scene loads");
        let mut rng = StdRng::seed_from_u64(9);
        let free: Vec<[f64; 6]> = (0..20_000)
            .map(|_| random_joints(&mut rng))
            .filter(|q| world.is_free(q))
            .take(1024)
            .collect();
        let mut k = 0;
        c.bench_function(&format!("is_free/{name}/free_states"), |b| {
            b.iter(|| {
                k = (k + 1) % free.len();
                black_box(world.is_free(black_box(&free[k])))
            })
        });
        c.bench_function(&format!("all_free/{name}/8_free_states"), |b| {
            b.iter(|| {
                k = (k + 8) % (free.len() - 8);
                black_box(world.all_free(black_box(&free[k..k + 8])))
            })
        });
    }
}

criterion_group!(benches, bench, bench_batched);
criterion_main!(benches);
