//! Fuzz smoke: the parsers' fuzz entry points never panic on seeded random, truncated and
//! mutated inputs (what CI runs in place of cargo-fuzz).

use evade_geometry::{Scene, fuzz_scene_json, fuzz_scene_toml};
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};

fn mutations(seed: &[u8], rng: &mut StdRng, n: usize, f: impl Fn(&[u8])) {
    for i in 0..n {
        let mut bytes = seed.to_vec();
        match i % 4 {
            0 => bytes.truncate(rng.random_range(0..=bytes.len())),
            1 => {
                for _ in 0..rng.random_range(1..8) {
                    if bytes.is_empty() {
                        break;
                    }
                    let k = rng.random_range(0..bytes.len());
                    bytes[k] = rng.random();
                }
            }
            2 => {
                let k = rng.random_range(0..=bytes.len());
                let junk: Vec<u8> = (0..rng.random_range(1..16)).map(|_| rng.random()).collect();
                bytes.splice(k..k, junk);
            }
            _ => {
                bytes = (0..rng.random_range(0..256))
                    .map(|_| rng.random())
                    .collect()
            }
        }
        f(&bytes);
    }
}

#[test]
fn parsers_never_panic() {
    let mut rng = StdRng::seed_from_u64(99);
    let seed = Scene::seed_cell();
    mutations(seed.to_toml().as_bytes(), &mut rng, 1500, fuzz_scene_toml);
    mutations(seed.to_json().as_bytes(), &mut rng, 1000, fuzz_scene_json);
    let urdf = std::fs::read(crate::robots("ur5_robotiq85_spherized.urdf")).unwrap();
    mutations(&urdf, &mut rng, 300, evade_geometry::urdf::fuzz_urdf);
    let yaml = std::fs::read(crate::data("moveit_scene.yaml")).unwrap();
    mutations(
        &yaml,
        &mut rng,
        1500,
        evade_geometry::moveit::fuzz_planning_scene,
    );
}
