"""Run every maintained benchmark on this machine; write a new
``bench/results/run_all_<machine>-<UTC time>.json`` and print the markdown tables.

CPU (default)::

    python -m bench.run_all [--repeats 5] [--quick]

runs, each in its own process: ``gradient_iteration.py`` (iteration, peer, scaling;
float64), its float32 MJX iteration (``MJX_FINGER_X64=0``), ``forward_rollout.py``
(C MuJoCo vs MJX, N = 1 .. 4096), ``compile_time.py`` and the fixed-tendon section
(``gradient_iteration.py --sections fixed --host-devices <cores>``).

On a GPU machine (no SymPy reference there)::

    python -m bench.run_all --gpu --out-dir $OUT

runs ``forward_rollout.py --grad`` for N = 1 .. 65536 in float64 and float32, with
C MuJoCo's single-thread rate on the same machine as the baseline, and the float64
forward with fixed tendons (C on the same model); each part's own results file lands next to
the merged one (``run_all_<machine>-<UTC time>_forward_f64.json`` ...).

``--out FILE.json`` names the merged file instead (never one that exists); the file records the
command, the commit and the machine.  ``--tables FILE.json`` only prints the tables of an
existing results file.
"""

from __future__ import annotations

import argparse
import json
import os
import pathlib
import subprocess
import sys
import tempfile
import time

ROOT = pathlib.Path(__file__).resolve().parents[1]
BENCH = ROOT / "bench"


def _child(script: str, args, out_json: str, env_extra=None, timeout=3600) -> dict:
    env = dict(os.environ, **(env_extra or {}))
    cmd = [sys.executable, "-m", f"bench.{script.removesuffix('.py')}", *args, "--out", out_json]
    print("$", " ".join(cmd[1:]), " ".join(f"{k}={v}" for k, v in (env_extra or {}).items()), flush=True)
    t0 = time.perf_counter()
    p = subprocess.run(cmd, env=env, timeout=timeout, cwd=ROOT)
    if p.returncode != 0:
        return {"error": f"{script} exited with {p.returncode}", "wall_s": time.perf_counter() - t0}
    return json.loads(pathlib.Path(out_json).read_text())


def _ms(s):
    return f"{s * 1e3:.1f} ms" if s < 10 else f"{s:.1f} s"


def _get(d, *keys, default=None):
    for k in keys:
        if not isinstance(d, dict) or k not in d:
            return default
        d = d[k]
    return d


def tables(res: dict) -> str:
    """Markdown tables of a merged results dict (CPU or GPU)."""
    lines = []
    mach = res.get("machine", {})
    lines.append(f"Machine: {mach.get('cpu')} ({mach.get('cores')} cores), device {mach.get('device')}, "
                 f"JAX {mach.get('jax')}, MuJoCo {mach.get('mujoco')}. {res.get('note', '')}")
    lines.append("")
    it = res.get("iteration")
    if it and "times" in it:
        lines += ["### 1. Gradient iteration (full grasp, CTRNN, 1 s at 1 ms, angle loss)", "",
                  "| method | median per iteration | first call (compile) | speed-up vs thesis | grad rel. err vs pipeline |",
                  "|---|---|---|---|---|"]
        for k, t in it["times"].items():
            sp = it["speedup_vs_thesis"].get(k)
            ge = it["grad_rel_err_vs_pipeline"].get(k)
            lines.append(f"| {k} | {_ms(t['median_s'])} | {t['first_s']:.1f} s | "
                         f"{'1 (baseline)' if sp is None else f'{sp:.1f}x'} | "
                         f"{'-' if ge is None else f'{ge:.1e}'} |")
        f32 = res.get("iteration_f32", {}).get("iteration_mjx")
        if f32 and "times" in f32:
            for k, t in f32["times"].items():
                if k == "thesis_reference":
                    continue
                sp = it["times"]["thesis_reference"]["median_s"] / t["median_s"]
                lines.append(f"| {k} (float32, other process) | {_ms(t['median_s'])} | {t['first_s']:.1f} s | "
                             f"{sp:.1f}x (vs the float64 thesis run) | finite: {f32['grad_finite'].get(k)} |")
            lines += ["", f"float32 fingertip vs C float64 (CTRNN start): RMSE {f32['tip_rmse_vs_c_float64_m'] * 1e3:.4f} mm"]
        e = it.get("tip_error_vs_0.1ms_m", {})
        lines += ["", "Trajectory of the CTRNN start's forces, fingertip vs a 0.1 ms run (C MuJoCo = MJX to 1e-15): "
                  + ", ".join(f"{k}: RMSE {v['rmse_m'] * 1e3:.3f} mm, max {v['max_m'] * 1e3:.3f} mm"
                              for k, v in e.items()),
                  "MuJoCo model vs the thesis' model for the same forces (fingertip RMSE; a model "
                  "difference, docs/reference.md): "
                  + ", ".join(f"{k} {v * 1e3:.1f} mm" for k, v in it.get("tip_rmse_vs_reference_model_m", {}).items()),
                  ""]
    pe = res.get("peer")
    if pe and "times" in pe:
        lines += ["### 2. The C peer (mj_step + mjd_transitionFD centred + numpy adjoint + CTRNN VJP)", "",
                  "| method | median per gradient | trajectories/s |", "|---|---|---|"]
        for k, t in pe["times"].items():
            lines.append(f"| {k} | {_ms(t['median_s'])} | {1 / t['median_s']:.2f} |")
        for key, default in (("batched", pe.get("batched_variant", "fwdjac")), ("batched_reverse", "pipeline")):
            for n, b in sorted(pe.get(key, {}).items(), key=lambda kv: int(kv[0])):
                lines.append(f"| MJX vmap N={n} ({default}) | {_ms(b['median_s'])} per batch | {b['traj_per_s']:.2f} "
                             f"({b['vs_c_peer']:.2f}x the C peer) |")
        for n, b in sorted(pe.get("batched_sharded", {}).items(), key=lambda kv: int(kv[0])):
            lines.append(f"| MJX vmap N={n} (jacobian, split over {b['devices']} devices) | {_ms(b['median_s'])} per batch "
                         f"| {b['traj_per_s']:.2f} ({b['vs_c_peer']:.2f}x the C peer timed alongside) |")
        lines += ["", "Gradient agreement C peer vs MJX reverse mode (relative error, 4 parameter sets): "
                  + ", ".join(f"{x:.1e}" for x in pe["grad_rel_err"])]
        if "grad_rel_err_jacobian" in pe:
            lines += ["C peer vs MJX `jacobian` rule, same sets: " + ", ".join(f"{x:.1e}" for x in pe["grad_rel_err_jacobian"])]
        lines += [""]
    fw = res.get("forward")
    if fw and "mjx_forward" in fw:
        lines += ["### 3. Forward rollout, 1000 steps (steps/s; wall per call)", "",
                  "| N | MJX jit+vmap | mujoco.rollout 1 thread | mujoco.rollout all threads |", "|---|---|---|---|"]
        c = fw.get("c", {})
        thr = next((k for k in c if k.startswith("rollout_") and k != "rollout_1thread"), None)
        single = fw["mjx_forward"]["single"]
        lines.append(f"| 1 (no vmap) | {single['steps_per_s']:.3g} ({_ms(single['median_s'])}) | "
                     f"mj_step Python loop: {_get(c, 'step_loop', 'steps_per_s', default=float('nan')):.3g} | |")
        sizes = sorted({*fw["mjx_forward"]["batched"], *_get(c, "rollout_1thread", default={}),
                        *(_get(c, thr, default={}) if thr else {})}, key=int)
        for n in sizes:
            b = fw["mjx_forward"]["batched"].get(n)

            def cell(r):
                return f"{r['steps_per_s']:.3g} ({_ms(r['median_s'])})" if r and "steps_per_s" in r else \
                    (next(iter(r.values())) if r else "-")
            lines.append(f"| {n} | {cell(b)} | {cell(_get(c, 'rollout_1thread', n))} | "
                         f"{cell(_get(c, thr, n)) if thr else '-'} |")
        g = fw.get("mjx_grad")
        if g:
            lines += ["", f"Batched MJX gradients ({g['variant']}):", "", "| N | rollouts/s | wall per batch | first call |",
                      "|---|---|---|---|"]
            for n in sorted(g["batched"], key=int):
                b = g["batched"][n]
                if "rollouts_per_s" in b:
                    lines.append(f"| {n} | {b['rollouts_per_s']:.3g} | {_ms(b['median_s'])} | {b['first_s']:.1f} s |")
                else:
                    lines.append(f"| {n} | {next(iter(b.values()))} | | |")
        lines.append("")
    pc = res.get("peer_c")
    fwd = res.get("forward", {})
    c1 = _get(fwd, "c", "rollout_1thread", "1", "steps_per_s")
    if c1:
        lines += ["### MJX vs C MuJoCo on the same machine", "",
                  f"C MuJoCo single thread (mujoco.rollout, 1 trajectory): {c1:.3g} steps/s; "
                  f"mj_step Python loop {_get(fwd, 'c', 'step_loop', 'steps_per_s'):.3g} steps/s"
                  + (f"; the C peer gradient {pc['c_peer_traj_per_s']:.2f} trajectories/s" if pc else ""), "",
                  "| precision | N | forward steps/s | x C 1-thread | gradient rollouts/s | x C peer |",
                  "|---|---|---|---|---|---|"]
        for key, prec in (("forward", "float64"), ("forward_f32", "float32")):
            fr = res.get(key)
            if not fr:
                continue
            for n in sorted({*_get(fr, "mjx_forward", "batched", default={}), *_get(fr, "mjx_grad", "batched", default={})},
                            key=int):
                a = _get(fr, "mjx_forward", "batched", n, "steps_per_s")
                b = _get(fr, "mjx_grad", "batched", n, "rollouts_per_s")
                lines.append(f"| {prec} | {n} | {'-' if a is None else f'{a:.3g}'} | {'-' if a is None else f'{a / c1:.1f}x'} | "
                             f"{'-' if b is None else f'{b:.3g}'} | "
                             f"{'-' if (b is None or not pc) else format(b / pc['c_peer_traj_per_s'], '.1f') + 'x'} |")
        lines.append("")
    for key, title in (("forward_f32", "float32 (MJX_FINGER_X64=0)"),):
        fw = res.get(key)
        if fw and "mjx_forward" in fw:
            lines += [f"#### {title}", "", "| N | MJX forward steps/s | MJX gradient rollouts/s |", "|---|---|---|"]
            sizes = sorted({*fw["mjx_forward"]["batched"], *_get(fw, "mjx_grad", "batched", default={})}, key=int)
            for n in sizes:
                a = _get(fw, "mjx_forward", "batched", n, "steps_per_s")
                b = _get(fw, "mjx_grad", "batched", n, "rollouts_per_s")
                lines.append(f"| {n} | {'-' if a is None else f'{a:.3g}'} | {'-' if b is None else f'{b:.3g}'} |")
            lines.append("")
    ct = res.get("compile")
    if ct and "gradient" in ct:
        gr, tr = ct["gradient"], ct["train"]
        lines += ["### 4. Compile time (fresh processes)", "", "| what | cold | warm persistent cache |", "|---|---|---|",
                  f"| MJX gradient (grasp CTRNN): process start to first gradient | "
                  f"{gr['cold_no_cache']['to_first_grad_s']:.1f} s (compile {gr['cold_no_cache']['compile_s']:.1f} s) | "
                  f"{gr['warm_median_to_first_grad_s']:.1f} s (compile {statistics_median([w['compile_s'] for w in gr['warm']]):.1f} s) |",
                  f"| `python -m train grasp`: process start to end of step 1 | {tr['cold']['to_first_step_s']:.1f} s | "
                  f"{tr['warm_median_to_first_step_s']:.1f} s |", ""]
    sc = res.get("scaling")
    if sc and "horizon" in sc:
        lines += ["### 6. Scaling (MJX gradient iteration, grasp CTRNN)", "", "| horizon | " +
                  " | ".join(sc["horizon"]) + " |", "|---|" + "---|" * len(sc["horizon"])]
        hs = list(next(iter(sc["horizon"].values())))
        for h in hs:
            lines.append(f"| {h} s | " + " | ".join(_ms(sc["horizon"][v][h]["median_s"]) for v in sc["horizon"]) + " |")
        lines += ["", "| timestep | gradient (jacobian) | grasp tip error vs 0.1 ms: RMSE / max | CTRNN-start tip error: RMSE / max |",
                  "|---|---|---|---|"]
        for dt, r in sc["timestep"].items():
            a, b = r["grasp_tip_error_vs_0.1ms_m"], r["ctrnn_tip_error_vs_0.1ms_m"]
            lines.append(f"| {float(dt) * 1e3:g} ms | {_ms(r['median_s'])} | {a['rmse_m'] * 1e3:.3f} / {a['max_m'] * 1e3:.3f} mm | "
                         f"{b['rmse_m'] * 1e3:.3f} / {b['max_m'] * 1e3:.3f} mm |")
        lines.append("")
    fx = res.get("fixed")
    if fx and "times" in fx:
        lines += ["### Fixed tendons (`load_model(fixed_tendons=True)`) vs spatial, one interleaved round robin", "",
                  "| what | median | x the thesis' approach |", "|---|---|---|"]
        for k, t in fx["times"].items():
            if not k.startswith("batched_"):
                x = fx["speedup_vs_thesis"].get(k)
                lines.append(f"| {k} | {_ms(t['median_s'])} | {'' if x is None else f'{x:.1f}x'} |")
        for n, b in sorted(fx.get("batched_fixed", {}).items(), key=lambda kv: int(kv[0])):
            lines.append(f"| MJX vmap N={n}, fixed ({b['devices']} device(s)) | {_ms(b['median_s'])} per batch | "
                         f"{b['traj_per_s']:.2f}/s = {b['vs_c_peer_fixed']:.2f}x the fixed C peer |")
        lines += ["", "fixed vs spatial: " + ", ".join(f"{k} {v:.2f}x" for k, v in fx["fixed_vs_spatial"].items())
                  + "; gradient agreement " + ", ".join(f"{k} {v:.1e}" for k, v in
                                                        fx["grad_rel_err_fixed_vs_spatial"].items()), ""]
    ff = res.get("forward_fixed")
    if ff and "mjx_forward" in ff:
        c1 = _get(ff, "c", "rollout_1thread", default={})
        c1 = max(v["steps_per_s"] for v in c1.values()) if c1 else None
        lines += ["### Forward, fixed tendons (C on the same model)", "", "| N | MJX steps/s | x C 1-thread |", "|---|---|---|"]
        for n, b in sorted(ff["mjx_forward"]["batched"].items(), key=lambda kv: int(kv[0])):
            if "steps_per_s" in b:
                ratio = "-" if not c1 else f"{b['steps_per_s'] / c1:.0f}x"
                lines.append(f"| {n} | {b['steps_per_s']:.3g} | {ratio} |")
        lines.append("")
    return "\n".join(lines)


def statistics_median(xs):
    import statistics

    return statistics.median(xs)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--gpu", action="store_true")
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--quick", action="store_true", help="fewer sizes (a smoke test)")
    ap.add_argument("--out-dir", default=str(BENCH / "results"), help="folder of the new results file")
    ap.add_argument("--out", help="the merged results file (default: a new OUT_DIR/run_all_<machine>-<UTC time>.json; "
                                  "never an existing one)")
    ap.add_argument("--sizes", help="override the forward sizes")
    ap.add_argument("--grad-sizes", help="override the gradient sizes")
    ap.add_argument("--time-budget", type=float, default=None)
    ap.add_argument("--skip", default="", help="comma list of parts to skip (gradient,fixed,f32,forward,compile)")
    ap.add_argument("--tables", help="print the tables of this results file and exit")
    args = ap.parse_args(argv)
    if args.tables:
        print(tables(json.loads(pathlib.Path(args.tables).read_text())))
        return
    from bench import gradient_iteration as G
    from mjx_finger.io_utils import (ResultsExistError, command_line, new_results_path, provenance, refuse_overwrite,
                                     usable_cores, write_json)

    info = G.machine_info()
    name = G.machine_name(info)
    try:
        out = refuse_overwrite(args.out or new_results_path(args.out_dir, f"run_all_{name}"))
    except ResultsExistError as err:
        sys.exit(f"error: {err}")
    res = {"machine": info, "note": G.NOTE_CPU if info["backend"] == "cpu" else "GPU: medians after warm-up",
           "command": " ".join(["python", *sys.argv]), "provenance": provenance(command_line("bench.run_all", argv))}
    skip = set(args.skip.split(",")) - {""}
    t0 = time.perf_counter()

    def part(label):  # a GPU part's own results file, kept next to the merged one
        return out.with_name(f"{out.stem}_{label}.json")

    with tempfile.TemporaryDirectory() as tmp:
        rep = ["--repeats", str(args.repeats)]
        if args.gpu:
            sizes = args.sizes or ("1,256,4096" if args.quick else "1,16,256,1024,4096,16384,65536")
            gsizes = args.grad_sizes or ("1,256" if args.quick else "1,16,256,1024,4096,16384,65536")
            budget = str(args.time_budget or (60 if args.quick else 200))
            common = ["--grad", "--sizes", sizes, "--grad-sizes", gsizes, "--time-budget", budget, "--c-sizes", "1,16"]
            res["forward"] = _child("forward_rollout.py", [*common, *rep], str(part("forward_f64")))
            if "f32" not in skip:
                res["forward_f32"] = _child("forward_rollout.py", [*common, "--no-c", *rep],
                                            str(part("forward_f32")),
                                            env_extra={"MJX_FINGER_X64": "0"})
            if "fixed" not in skip:  # float64 forward with FS, IO, FP as fixed tendons, C on the same model
                res["forward_fixed"] = _child("forward_rollout.py", ["--sizes", sizes, "--c-sizes", "256", "--fixed-tendons",
                                                                     "--time-budget", budget, *rep],
                                              str(part("forward_fixed")))
        else:
            if "gradient" not in skip:
                bs = "1,4" if args.quick else "1,4,16,64"
                secs = "iteration,peer" if args.quick else "iteration,peer,scaling"
                g = _child("gradient_iteration.py", ["--sections", secs, "--batch-sizes", bs, *rep], f"{tmp}/g.json")
                res.update({k: v for k, v in g.items() if k not in ("machine", "note", "command", "provenance")})
            if "fixed" not in skip:  # spatial vs fixed tendons, the batch split over one device per core
                res["fixed"] = _child("gradient_iteration.py", ["--sections", "fixed", "--batch-sizes", "4,16",
                                                                "--host-devices", str(usable_cores()), *rep],
                                      f"{tmp}/fx.json")["fixed"]
            if "f32" not in skip:
                res["iteration_f32"] = _child("gradient_iteration.py", ["--sections", "iteration_mjx", *rep],
                                              f"{tmp}/g32.json", env_extra={"MJX_FINGER_X64": "0"})
            if "forward" not in skip:
                sizes = args.sizes or ("1,16" if args.quick else "1,16,256,4096")
                res["forward"] = _child("forward_rollout.py", ["--sizes", sizes, *rep], f"{tmp}/f.json")
            if "compile" not in skip:
                res["compile"] = _child("compile_time.py", ["--repeats", "1" if args.quick else "3"], f"{tmp}/c.json")
    res["wall_s"] = time.perf_counter() - t0
    write_json(out, res)
    print()
    print(tables(res))
    print(f"\nwrote {out}")


if __name__ == "__main__":
    main()
