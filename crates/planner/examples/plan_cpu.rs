//! The MotionBenchMaker benchmark of `evade bench plan --moveit DIR` timed in *thread CPU
//! time* (`CLOCK_THREAD_CPUTIME_ID`), which time spent waiting for a core does not inflate:
//! for comparing planner versions on a machine that others load. Same problems, seeds and
//! planner as the bench (embedded UR5 + Robotiq, planner seed 1 + problem index); no dense
//! re-check (that is the bench's job).
//!
//! `cargo run --release -p evade-planner --example plan_cpu -- DIR [--every N] [--repeat N]`
//! prints per set and overall the median / p95 / max of planning + simplification (and
//! certification) in µs of CPU time (best of `--repeat` runs per problem) for the configured
//! planner and, interleaved on the same problems, for the same planner with every check
//! certified as it is made (`screen` off); the mean simplified path lengths, the screened
//! path's repaired segments and fallbacks, and the checking work (`thread_work`).

mod sweep;

use evade_geometry::{CollisionWorld, RobotSpec, UrdfSource, robots};
use evade_kinematics::RobotModel;
use evade_planner::problems::{self, Sampling};
use evade_planner::{JointSpace, PlannerConfig, Termination, plan};

fn cpu_seconds() -> f64 {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: `ts` is a valid, writable timespec; the clock id is a constant of the platform.
    let rc = unsafe { libc::clock_gettime(libc::CLOCK_THREAD_CPUTIME_ID, &mut ts) };
    assert_eq!(rc, 0, "clock_gettime(CLOCK_THREAD_CPUTIME_ID)");
    ts.tv_sec as f64 + ts.tv_nsec as f64 * 1e-9
}

fn quantile(sorted: &[f64], q: f64) -> f64 {
    if sorted.is_empty() {
        return f64::NAN;
    }
    let i = ((sorted.len() - 1) as f64 * q).round() as usize;
    sorted[i]
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().collect();
    let dir = args
        .get(1)
        .ok_or("usage: plan_cpu DIR [--every N] [--repeat N]")?;
    let value = |name: &str| -> Option<&str> {
        args.iter()
            .position(|a| a == name)
            .and_then(|i| args.get(i + 1))
            .map(String::as_str)
    };
    let every: usize = value("--every").map_or(Ok(1), str::parse)?;
    let repeat: usize = value("--repeat").map_or(Ok(1), str::parse)?;
    // `--only`: the configured planner twice instead of beside the certified one (for
    // counting its instructions alone).
    let only = args.iter().any(|a| a == "--only");
    let robot = RobotSpec {
        urdf: Some(UrdfSource::Builtin(&robots::UR5_ROBOTIQ85)),
        ..RobotSpec::ur(RobotModel::builtin("ur5")?)
    };
    let set = problems::moveit_dir(
        std::path::Path::new(dir),
        &robot,
        Sampling { every, limit: None },
    )?;
    let mut base = PlannerConfig::seeded(1);
    base.termination = Termination::seconds(5.0, u64::MAX);
    sweep::apply(&mut base, value)?;
    // The same planner with every check certified as it is made (no screen): the planner
    // before screening, timed interleaved with `base` on the same problems.
    let mut certified = base;
    certified.screen = None;
    #[derive(Default)]
    struct SetRow {
        new: Vec<f64>,
        old: Vec<f64>,
        length: f64,
        old_length: f64,
        repairs: u64,
        fallbacks: u64,
        certify_us: Vec<f64>,
        plan_us: Vec<f64>,
        simplify_us: Vec<f64>,
        iterations: Vec<f64>,
        work: [u64; 3],
    }
    let mut by_set: std::collections::BTreeMap<String, SetRow> = Default::default();
    let mut unsolved = 0;
    for (i, p) in set.iter().enumerate() {
        let world = CollisionWorld::new(&p.scene)?;
        let space = JointSpace::from_limits(&world.body().position_limits());
        let seed = base.rrt.seed.wrapping_add(i as u64);
        let (mut c, mut c_old) = (base, certified);
        c.rrt.seed = seed;
        c_old.rrt.seed = seed;
        let goal = p.planner_goal();
        let (mut best, mut best_old) = (f64::INFINITY, f64::INFINITY);
        let mut done = None;
        let mut done_old = None;
        let mut work = [0u64; 3];
        for _ in 0..repeat.max(1) {
            let w0 = CollisionWorld::thread_work();
            let t0 = cpu_seconds();
            let r = plan(&world, &space, None, &p.start, &goal, &c);
            let t = cpu_seconds() - t0;
            let w1 = CollisionWorld::thread_work();
            work = [
                w1.states - w0.states,
                w1.evaluations - w0.evaluations,
                w1.screened - w0.screened,
            ];
            let t1 = cpu_seconds();
            let r_old = if only {
                plan(&world, &space, None, &p.start, &goal, &c)
            } else {
                plan(&world, &space, None, &p.start, &goal, &c_old)
            };
            let t_old = cpu_seconds() - t1;
            match (r, r_old) {
                (Ok(r), Ok(r_old)) => {
                    best = best.min(t);
                    best_old = best_old.min(t_old);
                    done = Some(r);
                    done_old = Some(r_old);
                }
                (Err(evade_planner::PlanError::InvalidStart { .. }), _)
                | (Err(evade_planner::PlanError::InvalidGoal { .. }), _) => break,
                (r, r_old) => {
                    eprintln!(
                        "{}: screened {:?}, certified {:?}",
                        p.name,
                        r.err().map(|e| e.to_string()),
                        r_old.err().map(|e| e.to_string())
                    );
                    unsolved += 1;
                    break;
                }
            }
        }
        if let (Some(r), Some(r_old)) = (done, done_old) {
            let e = by_set.entry(p.set.clone()).or_default();
            e.new.push(best * 1e6);
            e.old.push(best_old * 1e6);
            e.length += r.path.length();
            e.old_length += r_old.path.length();
            e.repairs += u64::from(r.stats.screen_repairs);
            e.certify_us.push(r.stats.certify_us);
            e.plan_us.push(r.stats.plan_us);
            e.simplify_us.push(r.stats.simplify_us);
            e.iterations.push(r.stats.iterations as f64);
            e.fallbacks += u64::from(r.stats.screen_fallback);
            for (total, w) in e.work.iter_mut().zip(work) {
                *total += w;
            }
        }
    }
    let row = |name: &str, r: &mut SetRow| {
        r.new.sort_by(f64::total_cmp);
        r.old.sort_by(f64::total_cmp);
        r.certify_us.sort_by(f64::total_cmp);
        r.plan_us.sort_by(f64::total_cmp);
        r.simplify_us.sort_by(f64::total_cmp);
        r.iterations.sort_by(f64::total_cmp);
        let n = r.new.len().max(1) as f64;
        println!(
            "{name:<22} solved {:>3}  cpu µs median / p95 / max: screened {:>7.1} / {:>8.1} / {:>9.1}, certified {:>8.1} / {:>8.1} / {:>9.1}  median ratio {:>5.2}",
            r.new.len(),
            quantile(&r.new, 0.5),
            quantile(&r.new, 0.95),
            r.new.last().copied().unwrap_or(f64::NAN),
            quantile(&r.old, 0.5),
            quantile(&r.old, 0.95),
            r.old.last().copied().unwrap_or(f64::NAN),
            quantile(&r.old, 0.5) / quantile(&r.new, 0.5),
        );
        println!(
            "{:<22} mean length {:.3} rad (certified {:.3}); wall µs median search {:.0}, simplify {:.0}, certification {:.0}; iterations median {:.0}; repaired segments {}, fallbacks {}; per problem (screened mode): {:.0} states, {:.0} evaluations, {:.0} screened",
            "",
            r.length / n,
            r.old_length / n,
            quantile(&r.plan_us, 0.5),
            quantile(&r.simplify_us, 0.5),
            quantile(&r.certify_us, 0.5),
            quantile(&r.iterations, 0.5),
            r.repairs,
            r.fallbacks,
            r.work[0] as f64 / n,
            r.work[1] as f64 / n,
            r.work[2] as f64 / n,
        );
    };
    let mut all = SetRow::default();
    for (name, r) in &mut by_set {
        row(name, r);
        all.new.extend_from_slice(&r.new);
        all.old.extend_from_slice(&r.old);
        all.length += r.length;
        all.old_length += r.old_length;
        all.repairs += r.repairs;
        all.certify_us.extend_from_slice(&r.certify_us);
        all.plan_us.extend_from_slice(&r.plan_us);
        all.simplify_us.extend_from_slice(&r.simplify_us);
        all.iterations.extend_from_slice(&r.iterations);
        all.fallbacks += r.fallbacks;
        for (total, w) in all.work.iter_mut().zip(r.work) {
            *total += w;
        }
    }
    row("all", &mut all);
    println!("unsolved {unsolved}");
    Ok(())
}
