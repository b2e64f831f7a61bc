"""VAMP's MotionBenchMaker UR5 benchmark per set, for the side-by-side figures of evade's README.

The loop of VAMP's own scripts/evaluate_mbm.py (robot ur5, planner rrtc, sampler halton, one
trial, VAMP's default planner and simplifier settings), keeping every problem's times and
writing the initial and simplified paths to JSON, so that evade can re-check them:

    python bench_mbm.py VAMP_SRC OUT.json
    cargo run --release -p evade-planner --example recheck_paths -- MBM_DIR OUT.json

VAMP_SRC is the vamp-planner sdist's directory, after
`python resources/problem_tar_to_pkl_json.py --robot ur5` there (run from resources/)."""
import json, pickle, sys, time, platform
from pathlib import Path
import numpy as np
import vamp

robot, planner, sampler_name = "ur5", "rrtc", "halton"
if len(sys.argv) != 3:
    sys.exit("usage: bench_mbm.py VAMP_SRC OUT.json")
src, out = Path(sys.argv[1]), Path(sys.argv[2])
problems = pickle.load(open(src / "resources" / robot / "problems.pkl", "rb"))

vamp_module, planner_func, plan_settings, simp_settings = vamp.configure_robot_and_planner_with_kwargs(robot, planner)
sampler = getattr(vamp_module, sampler_name)()

def settings_dict(s):
    d = {}
    for k in dir(s):
        if k.startswith("_"): continue
        v = getattr(s, k)
        if callable(v): continue
        if isinstance(v, (int, float, bool, str)): d[k] = v
        elif isinstance(v, list): d[k] = [str(x) for x in v]
        else: d[k] = settings_dict(v)
    return d

records = []
tick = time.perf_counter()
for name, pset in problems["problems"].items():
    for i, data in enumerate(pset):
        rec = {"set": name, "index": data["index"], "list_pos": i, "valid": bool(data["valid"])}
        if not data["valid"]:
            records.append(rec); continue
        env = vamp.problem_dict_to_vamp(data)
        sampler.reset(); sampler.skip(0)
        result = planner_func(data["start"], data["goals"], env, plan_settings, sampler)
        rec["solved"] = bool(result.solved)
        rec["planning_ns"] = int(result.nanoseconds)
        rec["planning_iterations"] = int(result.iterations)
        if result.solved:
            simple = vamp_module.simplify(result.path, env, simp_settings, sampler)
            rec["simplification_ns"] = int(simple.nanoseconds)
            rec["initial_path_cost"] = float(result.path.cost())
            rec["simplified_path_cost"] = float(simple.path.cost())
            rec["initial_path"] = [np.asarray(result.path[j]).astype(float).tolist() for j in range(len(result.path))]
            rec["simplified_path"] = [np.asarray(simple.path[j]).astype(float).tolist() for j in range(len(simple.path))]
            rec["start"] = list(map(float, data["start"])); rec["goals"] = [list(map(float, g)) for g in data["goals"]]
        records.append(rec)
tock = time.perf_counter()

json.dump({"robot": robot, "planner": planner, "sampler": sampler_name, "vamp_version": "0.6.4",
           "joints": problems["joints"], "plan_settings": settings_dict(plan_settings),
           "simplify_settings": settings_dict(simp_settings), "wall_s_incl_python": tock - tick,
           "note": "cylinders are planned against as capsules (VAMP problem_dict_to_vamp), except in 'box' where they are boxes",
           "records": records}, open(out, "w"))

def q(a, p): return float(np.percentile(a, p)) if len(a) else float("nan")
order = list(problems["problems"].keys())
print(f"plan settings: {json.dumps(settings_dict(plan_settings))}")
print(f"simplify settings: {json.dumps(settings_dict(simp_settings))}")
hdr = f"{'set':18s} {'solved/valid/total':>18s} | {'plan med':>9s} {'plan p95':>9s} | {'simp med':>9s} {'simp p95':>9s} | {'sum med':>9s} {'sum p95':>9s}   (microseconds)"
print(hdr); print("-" * len(hdr))
def row(label, recs):
    ok = [r for r in recs if r.get("solved")]
    pl = np.array([r["planning_ns"] for r in ok]) / 1e3
    si = np.array([r["simplification_ns"] for r in ok]) / 1e3
    tot = pl + si
    nv = sum(r["valid"] for r in recs)
    print(f"{label:18s} {f'{len(ok)}/{nv}/{len(recs)}':>18s} | {q(pl,50):9.1f} {q(pl,95):9.1f} | {q(si,50):9.1f} {q(si,95):9.1f} | {q(tot,50):9.1f} {q(tot,95):9.1f}")
for s in order: row(s, [r for r in records if r["set"] == s])
print("-" * len(hdr)); row("ALL", records)
print(f"wall time incl. Python overhead: {(tock - tick) * 1e3:.1f} ms; results + paths -> {out}")
