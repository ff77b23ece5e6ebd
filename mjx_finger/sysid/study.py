"""Leave-one-recording-out of mechanism options, and the synthetic calibration of the intervals.

``python -m mjx_finger.sysid.study mechanisms --data FOLDER --out FILE [--models base,base+frame,...]``
fits every model (:func:`mjx_finger.sysid.mechanisms.model_free_set`) on all recordings and in
each leave-one-out fold and writes the held-out path errors, the fitted values and their
intervals (plain and autocorrelation-aware).

``python -m mjx_finger.sysid.study calibrate --data FOLDER --out FILE [--models base] [--draws 100]
[--seed 0] [--bootstrap 19] [--processes 16]`` makes synthetic recordings from known parameters
(the model fitted on the real recordings) plus AR(1) noise with each recording's real residual
level and lag-1 autocorrelation, re-identifies each, and counts how often each 95 % interval
(plain Jacobian, the autocorrelation-aware sandwiches and, with ``--bootstrap N``, the
parametric bootstrap of N refits, :mod:`mjx_finger.sysid.bootstrap`) covers the true value.
``--processes P`` spreads the draws over P processes of this host, one core each.
"""

from __future__ import annotations

import argparse
import pathlib
import sys
import time

import numpy as np

from mjx_finger.sysid import freeset as F
from mjx_finger.sysid.bootstrap import (interval_from_refits, path_simulator, refits, residual_shape,
                                        rmse_interval_from_refits, synthetic_reference)
from mjx_finger.sysid.lm import Compiled, LMConfig, compile_recordings, fit_lm
from mjx_finger.sysid.mechanisms import STATE_DEPENDENT, model_free_set, parse_options
from mjx_finger.sysid.uncertainty import Z_95, ar1_covariance, hac_covariance


KINDS = ("plain", "hac", "ar1")
"""The interval kinds compared: plain Jacobian, Newey-West sandwich, AR(1) sandwich."""
BOOT_KINDS = ("boot", "boot_rmse")
"""With ``--bootstrap``: the bias-corrected and the root-mean-square-error bootstrap intervals."""


def covariances(compiled: Compiled, res: dict) -> dict:
    """``{plain, hac, ar1}`` covariances of a fit's free values (:mod:`mjx_finger.sysid.uncertainty`)."""
    n_data = res["n_data_residuals"]
    j, r = res["jacobian"], res["residual"]
    dof = max(n_data - j.shape[1], 1)
    s2 = float(r[:n_data] @ r[:n_data]) / dof
    plain = s2 * np.linalg.pinv(j.T @ j)
    hac, info = hac_covariance(j, r, compiled.series())
    ar1, ar1_info = ar1_covariance(j, r, compiled.series())
    return {"plain": plain, "hac": hac, "hac_info": info, "ar1": ar1, "ar1_info": ar1_info}


def loo(compiled: Compiled, fs: F.FreeSet, cfg: LMConfig, log=print) -> dict:
    """Held-out path error (m, MJX) of each recording, fitted on the others."""
    out = {}
    for held in compiled.rec_names:
        res = fit_lm(compiled, fs, cfg, fit_on=[n for n in compiled.rec_names if n != held], log=lambda *_: None)
        out[held] = {"held_out_m": res["path_rmse_m"][held], "x": res["x"].tolist(), "wall_s": res["wall_s"],
                     "ipj_rms_deg": res["ipj_rms_deg"]}
        log(f"    without {held}: held out {res['path_rmse_m'][held] * 1e3:.1f} mm ({res['wall_s']:.0f} s)")
    return out


def study_model(compiled: Compiled, options, cfg: LMConfig, loo_iters: int, log=print) -> dict:
    fs = model_free_set(options)
    log(f"  model {fs.name} ({fs.size} values)")
    res = fit_lm(compiled, fs, cfg, log=lambda *_: None)
    cov = covariances(compiled, res)
    folds = loo(compiled, fs, LMConfig(**{**cfg.__dict__, "max_iter": loo_iters}), log)
    ho = [f["held_out_m"] for f in folds.values()]
    return {"model": "+".join(("base",) + tuple(options)), "free_set": fs.name, "labels": fs.labels(),
            "n_free": fs.size, "fitted_m": res["path_rmse_m"], "ipj_rms_deg": res["ipj_rms_deg"],
            "x": res["x"].tolist(), "full": res["full"].tolist(),
            "plain_std": np.sqrt(np.maximum(np.diag(cov["plain"]), 0)).tolist(),
            "hac_std": np.sqrt(np.maximum(np.diag(cov["hac"]), 0)).tolist(), "hac_info": cov["hac_info"],
            "ar1_std": np.sqrt(np.maximum(np.diag(cov["ar1"]), 0)).tolist(), "ar1_info": cov["ar1_info"],
            "ar1_t95": cov["ar1_info"]["t95"],
            "objective": res["objective"], "wall_s": res["wall_s"],
            "folds": folds, "held_out_m": {k: f["held_out_m"] for k, f in folds.items()},
            "mean_held_out_m": float(np.mean(ho)), "worst_held_out_m": float(np.max(ho))}


def _problem_for(models):
    from mjx_finger.sysid.mjx_model import Problem

    return Problem(state_mechanisms=any(o in STATE_DEPENDENT for m in models for o in m))


def calibrate(compiled: Compiled, problem, options, cfg: LMConfig, draws: int, seed: int,
              noise_scale: float = 1.0, log=print, on_draw=None, start: str = "truth", bootstrap: int = 0,
              first_draw: int = 0) -> dict:
    """Coverage of the 95 % intervals over ``draws`` synthetic re-identifications (see the module);
    ``on_draw(result so far)`` after each draw.  ``start``: each re-identification starts from the
    true values (``"truth"``: the intervals of the converged estimate are tested, not the
    optimiser's progress) or the thesis' (``"thesis"``).  ``bootstrap``: refits per draw for the
    parametric-bootstrap interval (:mod:`mjx_finger.sysid.bootstrap`; 0: none).  Draw ``k``'s
    noise comes from the seed ``(seed, k)``, so draws ``first_draw .. first_draw + draws - 1``
    of one seed can be spread over several processes."""
    fs = model_free_set(options)
    truth = fit_lm(compiled, fs, cfg, log=lambda *_: None)
    shape = residual_shape(compiled, truth["full"])
    sim = path_simulator(problem, compiled)
    clean = np.asarray(sim(truth["full"]))
    x_true = truth["x"]
    kinds = KINDS + (BOOT_KINDS if bootstrap else ())
    rows = []
    for k in range(first_draw, first_draw + draws):
        t0 = time.time()
        rng = np.random.default_rng([seed, k])
        c = compiled.with_reference(synthetic_reference(compiled, clean, shape, rng, noise_scale))
        res = fit_lm(c, fs, cfg, log=lambda *_: None, start_full=truth["full"] if start == "truth" else None)
        cov = covariances(c, res)
        row = {"draw": k, "x": res["x"].tolist(), "lm_iterations": res["iterations"], "start": start}
        for kind in KINDS:
            sd = np.sqrt(np.maximum(np.diag(cov[kind]), 0))
            q = cov["ar1_info"]["t95"] if kind == "ar1" else Z_95
            row[f"{kind}_std"] = sd.tolist()
            row[f"{kind}_quantile"] = q
            row[f"{kind}_covers"] = (np.abs(res["x"] - x_true) <= q * sd).tolist()
        if bootstrap:
            xs, noise = refits(c, fs, cfg, res, sim, bootstrap, np.random.default_rng([seed, k, 1]))
            iv = interval_from_refits(res["x"], xs)
            row.update(boot_noise=noise, boot_centre=iv["centre"].tolist(), boot_std=iv["std"].tolist(),
                       boot_quantile=iv["quantile"], boot_refits=bootstrap,
                       boot_covers=_covers(iv, x_true))
            iv = rmse_interval_from_refits(res["x"], xs)
            row.update(boot_rmse=iv["rmse"].tolist(), boot_rmse_covers=_covers(iv, x_true))
        row["wall_s"] = time.time() - t0
        rows.append(row)
        if on_draw is not None:
            on_draw(_summary(fs, x_true, shape, noise_scale, seed, rows, kinds))
        log(f"    draw {k}: " + ", ".join(f"{kind} {np.mean(row[kind + '_covers']):.2f}" for kind in kinds)
            + f" ({row['wall_s']:.0f} s)")
    return _summary(fs, x_true, shape, noise_scale, seed, rows, kinds)


def _covers(interval: dict, x_true) -> list:
    return ((interval["lo"] <= x_true) & (x_true <= interval["hi"])).tolist()


def _coverage(rows, kinds) -> dict:
    cover = {kind: np.mean([r[f"{kind}_covers"] for r in rows], axis=0).tolist() for kind in kinds}
    return {"coverage": cover, "mean_coverage": {k: float(np.mean(v)) for k, v in cover.items()}}


def _summary(fs, x_true, shape, noise_scale, seed, rows, kinds=KINDS) -> dict:
    return {"model": fs.name, "labels": fs.labels(), "x_true": np.asarray(x_true).tolist(), "residual_shape": shape,
            "noise_scale": noise_scale, "seed": seed, "draws": rows, **_coverage(rows, kinds)}


def main(argv=None, prog: str = "python -m mjx_finger.sysid.study") -> int:
    from mjx_finger.real import recordings as D
    from mjx_finger.io_utils import DEFAULT_CACHE_DIR, enable_compilation_cache, provenance, refuse_overwrite, write_json

    ap = argparse.ArgumentParser(prog=prog, description=__doc__.split("\n\n")[0])
    ap.add_argument("what", choices=("mechanisms", "calibrate"))
    ap.add_argument("--data", required=True)
    ap.add_argument("--out", required=True, help="results JSON")
    ap.add_argument("--models", default="base", help="comma-separated models, e.g. base,base+frame,base+sheath+frame")
    ap.add_argument("--iters", type=int, default=12, help="LM iterations of the fit on all")
    ap.add_argument("--loo-iters", type=int, default=8, help="LM iterations per fold")
    ap.add_argument("--draws", type=int, default=100)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--noise-scale", type=float, default=1.0)
    ap.add_argument("--start", choices=("truth", "thesis"), default="truth",
                    help="calibrate: where each re-identification starts")
    ap.add_argument("--bootstrap", type=int, default=0, metavar="N",
                    help="calibrate: N parametric-bootstrap refits per draw (0: none)")
    ap.add_argument("--processes", type=int, default=1, help="calibrate: spread the draws over this many "
                    "processes of this host, one core each")
    ap.add_argument("--first-draw", type=int, default=0, help=argparse.SUPPRESS)
    ap.add_argument("--pin-cpu", type=int, default=None, help=argparse.SUPPRESS)
    ap.add_argument("--n-sub", type=int, default=LMConfig.n_sub, help="simulation steps per data row")
    ap.add_argument("--cache-dir", default=str(DEFAULT_CACHE_DIR))
    argv = list(sys.argv[1:] if argv is None else argv)
    args = ap.parse_args(argv)
    if args.bootstrap == 1 or args.bootstrap < 0 or args.processes < 1 or args.draws < 1:
        ap.error("--bootstrap must be 0 or >= 2, --processes and --draws >= 1")
    if args.pin_cpu is not None:
        import os

        os.sched_setaffinity(0, {args.pin_cpu})
    if args.what == "calibrate" and args.processes > 1:
        return _calibrate_in_processes(argv, args, prog)
    try:
        models = [parse_options(m) for m in args.models.split(",") if m]
    except F.SysidError as err:
        ap.error(str(err))
    enable_compilation_cache(args.cache_dir)
    from mjx_finger.sysid.batch import load_fit_data

    try:
        recs, ipj = load_fit_data(args.data)
    except D.DataError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    t0 = time.time()
    problem = _problem_for(models)
    cfg = LMConfig(max_iter=args.iters, n_sub=args.n_sub)
    compiled = compile_recordings(problem, recs, ipj, cfg)
    compiled.residual(F.thesis_in_box())
    refuse_overwrite(args.out)
    out = {"meta": provenance(" ".join(["python -m mjx_finger.sysid.study"] + argv)),
           "config": {**cfg.__dict__, "loo_iters": args.loo_iters}, "compile_s": time.time() - t0}
    if args.what == "mechanisms":
        out["models"] = [study_model(compiled, m, cfg, args.loo_iters) for m in models]
    else:
        cfg_re = LMConfig(max_iter=args.loo_iters, n_sub=args.n_sub)

        def partial(res):
            write_json(args.out + ".partial", {**out, "calibration": [res]})

        out["calibration"] = [calibrate(compiled, problem, m, cfg_re, args.draws, args.seed, args.noise_scale,
                                        on_draw=partial, start=args.start, bootstrap=args.bootstrap,
                                        first_draw=args.first_draw) for m in models]
    out["wall_s"] = time.time() - t0
    write_json(args.out, out)
    pathlib.Path(args.out + ".partial").unlink(missing_ok=True)
    print(f"wrote {args.out} ({out['wall_s']:.0f} s)")
    return 0


def _calibrate_in_processes(argv: list[str], args, prog: str) -> int:
    """``calibrate --processes P``: P child processes (one core each, draws split in contiguous
    blocks), their rows merged into one results file in draw order."""
    import os
    import subprocess
    import tempfile

    from mjx_finger.io_utils import provenance, refuse_overwrite, write_json
    from mjx_finger.local_cluster import strip_flag

    refuse_overwrite(args.out)
    meta = provenance(" ".join([prog] + argv))  # the tree the children run, not the one at the end
    p = min(args.processes, args.draws)
    cpus = sorted(os.sched_getaffinity(0))
    bounds = np.linspace(0, args.draws, p + 1).astype(int)
    t0 = time.time()
    base = argv  # the parent's options, less the ones each child gets its own of
    for flag in ("--processes", "--out", "--draws", "--first-draw", "--pin-cpu"):
        base = strip_flag(base, flag)
    with tempfile.TemporaryDirectory(dir=str(pathlib.Path(args.out).resolve().parent)) as tmp:
        parts, procs = [], []
        for i in range(p):
            part = str(pathlib.Path(tmp) / f"part{i}.json")
            cmd = [sys.executable, "-m", "mjx_finger.sysid.study", *base, "--out", part,
                   "--first-draw", str(args.first_draw + bounds[i]), "--draws", str(bounds[i + 1] - bounds[i]),
                   "--pin-cpu", str(cpus[i % len(cpus)])]
            one_thread = " --xla_cpu_multi_thread_eigen=false intra_op_parallelism_threads=1"
            env = dict(os.environ, PYTHONUNBUFFERED="1", XLA_FLAGS=(os.environ.get("XLA_FLAGS", "") + one_thread).strip())
            log = open(pathlib.Path(tmp) / f"part{i}.log", "w")
            procs.append((subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT, env=env), log))
            parts.append(part)
        failed = []
        for i, (proc, log) in enumerate(procs):
            proc.wait()
            log.close()
            if proc.returncode != 0:
                tail = (pathlib.Path(tmp) / f"part{i}.log").read_text().strip().splitlines()[-1:]
                failed.append(f"process {i} (exit {proc.returncode}): {tail[0] if tail else ''}")
        if failed:
            print("error: " + "; ".join(failed), file=sys.stderr)
            return 2
        import json

        results = [json.loads(pathlib.Path(f).read_text()) for f in parts]
    merged = []
    for m, first in enumerate(results[0]["calibration"]):
        rows = [r for res in results for r in res["calibration"][m]["draws"]]
        kinds = tuple(k for k in KINDS + BOOT_KINDS if f"{k}_covers" in rows[0])
        merged.append({**first, **_coverage(rows, kinds), "draws": rows})
    out = {"meta": meta, "config": results[0]["config"],
           "processes": p, "compile_s": max(r["compile_s"] for r in results), "calibration": merged,
           "wall_s": time.time() - t0}
    write_json(args.out, out)
    print(f"wrote {args.out} ({out['wall_s']:.0f} s, {p} processes): " + "; ".join(
        f"{c['model']} " + ", ".join(f"{k} {v:.3f}" for k, v in c["mean_coverage"].items()) for c in merged))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
