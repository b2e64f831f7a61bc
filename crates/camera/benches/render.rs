//! Render time of the seed cell (validation 2 at its start configuration) at half (960 × 540)
//! and full (1920 × 1080) resolution, with the Kinect-v2 sensor model, noise-free, and with
//! the renderer's randomisation (textures, specular materials, a fill light, stereo depth).
//! Targets: ≤ 50 ms and ≤ 200 ms on the project's 2-core machine.
//!
//! `cargo bench -p evade-camera --bench render`

use criterion::{Criterion, criterion_group, criterion_main};
use evade_camera::render::render;
use evade_camera::scenario::{default_camera, scene_primitives, validation_2};
use evade_camera::{DepthFamily, Materials, RenderOptions, Textures};

fn bench_render(c: &mut Criterion) {
    let scene = validation_2();
    let q = scene.start.unwrap_or([0.0; 6]);
    let primitives = scene_primitives(&scene, &q);
    let mut group = c.benchmark_group("render_seed_cell");
    group.sample_size(20);
    for (name, half) in [("960x540", true), ("1920x1080", false)] {
        let camera = default_camera(half);
        group.bench_function(format!("{name}_noise"), |b| {
            b.iter(|| render(&camera, &primitives, &RenderOptions::kinect_v2(1)))
        });
        group.bench_function(format!("{name}_exact"), |b| {
            b.iter(|| render(&camera, &primitives, &RenderOptions::exact()))
        });
        // The costly randomisation switches: textures on table and wall, specular
        // materials, the stereo depth model.
        let mut randomised = RenderOptions::kinect_v2(1);
        randomised.light.fill_diffuse = 0.3;
        randomised.textures = Some(Textures {
            seed: 1,
            contrast: 0.35,
        });
        randomised.materials = Some(Materials {
            seed: 1,
            specular: 0.35,
            shininess: [4.0, 80.0],
            diffuse: [0.8, 1.1],
        });
        if let Some(n) = randomised.noise.as_mut() {
            n.family = DepthFamily::Stereo {
                baseline: 0.05,
                subpixel: 0.1,
            };
        }
        group.bench_function(format!("{name}_randomised"), |b| {
            b.iter(|| render(&camera, &primitives, &randomised))
        });
    }
    group.finish();
}

fn bench_encode(c: &mut Criterion) {
    let scene = validation_2();
    let q = scene.start.unwrap_or([0.0; 6]);
    let camera = default_camera(false);
    let frame = render(
        &camera,
        &scene_primitives(&scene, &q),
        &RenderOptions::kinect_v2(1),
    );
    c.bench_function("encode_frame_1920x1080", |b| {
        b.iter(|| evade_camera::frame::encode_frame(&frame))
    });
}

criterion_group!(benches, bench_render, bench_encode);
criterion_main!(benches);
