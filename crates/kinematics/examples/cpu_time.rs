//! Per-call CPU time of FK and IK measured with the thread's own CPU clock
//! (`/proc/thread-self/schedstat`), which stays meaningful on a loaded machine where
//! wall-clock benchmarks are not. `cargo run --release -p evade-kinematics --example cpu_time`;
//! arguments, if any, keep only the measurements whose names contain one of them
//! (`… --example cpu_time -- fk ik_all`).

use std::hint::black_box;

use evade_kinematics::{Arm, Joints, Pose, RobotModel};
use glam::DVec3;

fn cpu_ns() -> u64 {
    std::fs::read_to_string("/proc/thread-self/schedstat")
        .ok()
        .and_then(|s| s.split_whitespace().next().and_then(|v| v.parse().ok()))
        .unwrap_or(0)
}

fn main() {
    let arm = Arm::new(
        RobotModel::ur3(),
        Pose::from_translation(DVec3::new(0.0, 0.0, 0.155)),
    );
    let qs: Vec<Joints> = (0..64)
        .map(|i| {
            let f = i as f64;
            [
                (f * 0.37).sin() * 3.0,
                (f * 0.53).cos() * 2.5,
                (f * 0.71).sin() * 2.5,
                (f * 0.29).cos() * 3.0,
                (f * 0.61).sin() * 3.0,
                (f * 0.43).cos() * 3.0,
            ]
        })
        .collect();
    let poses: Vec<Pose> = qs.iter().map(|q| arm.fk(q)).collect();
    let n = 2_000_000u64;
    let filters: Vec<String> = std::env::args().skip(1).collect();
    let measure = |name: &str, f: &mut dyn FnMut(usize)| {
        if !filters.is_empty() && !filters.iter().any(|w| name.contains(w.as_str())) {
            return;
        }
        let mut best = f64::INFINITY;
        for _ in 0..5 {
            let t0 = cpu_ns();
            for i in 0..n as usize {
                f(i & 63);
            }
            best = best.min((cpu_ns() - t0) as f64 / n as f64);
        }
        println!("{name}: {best:.1} ns/call (CPU time, best of 5)");
    };
    let xs: Vec<f64> = qs.iter().map(|q| q[0]).collect();
    measure("std_sin_cos", &mut |i| {
        black_box(black_box(xs[i]).sin_cos());
    });
    measure("fast_sin_cos", &mut |i| {
        black_box(evade_kinematics::sin_cos(black_box(xs[i])));
    });
    measure("sin_cos_lanes_6", &mut |i| {
        black_box(evade_kinematics::sin_cos_lanes(black_box(&qs[i])));
    });
    measure("empty", &mut |i| {
        black_box(i);
    });
    measure("fk_tcp", &mut |i| {
        black_box(arm.fk(black_box(&qs[i])));
    });
    measure("fk_link_frames", &mut |i| {
        black_box(arm.link_frames(black_box(&qs[i])));
    });
    measure("ik_all_solutions", &mut |i| {
        black_box(arm.ik(black_box(&poses[i]), &[0.0; 6]));
    });
    measure("ik_nearest_in_limits", &mut |i| {
        black_box(arm.ik_nearest(black_box(&poses[i]), &qs[i]));
    });
}
