//! The MotionBenchMaker benchmark of `evade bench plan --moveit DIR` timed in *thread CPU
//! time* (`CLOCK_THREAD_CPUTIME_ID`), which time spent waiting for a core does not inflate:
//! for comparing planner versions on a machine that others load. Same problems, seeds and
//! planner as the bench (embedded UR5 + Robotiq, planner seed 1 + problem index); no dense
//! re-check (that is the bench's job).
//!
//! `cargo run --release -p evade-planner --example plan_cpu -- DIR [--every N] [--repeat N]`
//! prints per set and overall the median / p95 / max of planning + simplification in µs of
//! CPU time (best of `--repeat` runs per problem) and the mean simplified path length.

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
    let mut by_set: std::collections::BTreeMap<String, (Vec<f64>, f64, usize)> = Default::default();
    let mut unsolved = 0;
    let mut work_by_set: std::collections::BTreeMap<String, [u64; 4]> = Default::default();
    for (i, p) in set.iter().enumerate() {
        let world = CollisionWorld::new(&p.scene)?;
        let space = JointSpace::from_limits(&world.body().position_limits());
        let mut c = base;
        c.rrt.seed = base.rrt.seed.wrapping_add(i as u64);
        let goal = p.planner_goal();
        let mut best = f64::INFINITY;
        let mut length = 0.0;
        let mut solved = false;
        // The collision-checking work of the search alone, then of search + simplification
        // (deterministic: the same on any machine).
        let work = |c: &PlannerConfig| {
            let w0 = CollisionWorld::thread_work();
            let ok = plan(&world, &space, None, &p.start, &goal, c).is_ok();
            let w1 = CollisionWorld::thread_work();
            (ok, w1.states - w0.states, w1.evaluations - w0.evaluations)
        };
        let mut search_only = c;
        search_only.simplifier = None;
        let (ok, s_states, s_evals) = work(&search_only);
        let (_, t_states, t_evals) = work(&c);
        if ok {
            let e = work_by_set.entry(p.set.clone()).or_default();
            e[0] += s_states;
            e[1] += s_evals;
            e[2] += t_states - s_states;
            e[3] += t_evals - s_evals;
        }
        for _ in 0..repeat.max(1) {
            let t0 = cpu_seconds();
            let r = plan(&world, &space, None, &p.start, &goal, &c);
            let t = cpu_seconds() - t0;
            match r {
                Ok(r) => {
                    solved = true;
                    length = r.path.length();
                    best = best.min(t);
                }
                Err(evade_planner::PlanError::InvalidStart { .. })
                | Err(evade_planner::PlanError::InvalidGoal { .. }) => break,
                Err(e) => {
                    eprintln!("{}: {e}", p.name);
                    unsolved += 1;
                    break;
                }
            }
        }
        if solved {
            let e = by_set.entry(p.set.clone()).or_default();
            e.0.push(best * 1e6);
            e.1 += length;
            e.2 += 1;
        }
    }
    let mut all = Vec::new();
    let mut all_length = 0.0;
    let row = |name: &str, t: &mut Vec<f64>, length: f64| {
        t.sort_by(f64::total_cmp);
        println!(
            "{name:<22} solved {:>3}  cpu µs median {:>8.1} p95 {:>8.1} max {:>9.1}  mean length {:.3} rad",
            t.len(),
            quantile(t, 0.5),
            quantile(t, 0.95),
            t.last().copied().unwrap_or(f64::NAN),
            length / t.len().max(1) as f64
        );
    };
    let mut work_all = [0u64; 4];
    for (name, (t, length, n)) in &mut by_set {
        all.extend_from_slice(t);
        all_length += *length;
        row(name, t, *length);
        let w = work_by_set.get(name).copied().unwrap_or_default();
        for k in 0..4 {
            work_all[k] += w[k];
        }
        let per = |v: u64| v as f64 / (*n).max(1) as f64;
        println!(
            "{:<22} per problem: search {:.0} states {:.0} evaluations, simplify {:.0} states {:.0} evaluations",
            "",
            per(w[0]),
            per(w[1]),
            per(w[2]),
            per(w[3])
        );
    }
    let n = all.len().max(1) as f64;
    row("all", &mut all, all_length);
    println!(
        "{:<22} per problem: search {:.0} states {:.0} evaluations, simplify {:.0} states {:.0} evaluations",
        "",
        work_all[0] as f64 / n,
        work_all[1] as f64 / n,
        work_all[2] as f64 / n,
        work_all[3] as f64 / n
    );
    println!("unsolved {unsolved}");
    Ok(())
}
