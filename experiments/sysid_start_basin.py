"""A mechanism model fitted from another fit's values instead of the thesis': in sample and held out.

    python -m experiments.sysid_start_basin [--models stiffness+sheath+cells+gains+mcp_arms,stiffness]
        [--data ../shared/physical] [--json FILE.json]

Least squares from the thesis' values does not follow the extended-MCP recording (0MCP) with any
small mechanism model; the 42-number path fit does (in sample).  This starts each model's free
values from that fit's (every other value at the thesis') and fits it on all three recordings
(12 LM iterations), then runs leave-one-recording-out with each fold started from the 42-number
fit *of that fold* (``experiments/results/loo_path_all42_<held>_params.json``, fitted without the
held-out recording), 6 iterations each, so that no fold starts from values that saw its held-out
recording.  Errors are MJX time-free path errors (``path_rmse_m``), mm.  Writes a new
``experiments/results/sysid_start_basin-<UTC time>.json`` (command, commit, machine, the start
files' sha256) unless ``--json`` names a file (never one that exists).
"""

from __future__ import annotations

import argparse
import pathlib
import sys

import numpy as np

from mjx_finger.io_utils import (ResultsExistError, command_line, new_results_path, provenance, refuse_overwrite,
                                 sha256_file, write_json)

REPO = pathlib.Path(__file__).resolve().parents[1]
RESULTS = REPO / "experiments" / "results"
ALL_FIT = RESULTS / "all42_identified_params_path.json"


def fold_start(held: str) -> pathlib.Path:
    return RESULTS / f"loo_path_all42_{held}_params.json"


def start_vector(path, fs) -> np.ndarray:
    """The full vector: ``fs``'s free entries from the parameter file at ``path`` (clipped into the box),
    every other entry at the thesis' value."""
    from mjx_finger.real.identified import params_from_file
    from mjx_finger.sysid import freeset as F

    lo, hi = F.box()
    values = np.clip(F.full_vector(params_from_file(path)), lo, hi)
    return fs.expand(fs.pick(values), F.thesis_in_box())


def main(argv=None) -> int:
    from mjx_finger.real import recordings as D
    from mjx_finger.real.identified import SysidError
    from mjx_finger.sysid.lm import LMConfig, compile_recordings, fit_lm
    from mjx_finger.sysid.mechanisms import model_free_set, model_name, parse_options
    from mjx_finger.sysid.mjx_model import Problem
    from mjx_finger.sysid.report import shipped_options

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--models", default="stiffness+sheath+cells+gains+mcp_arms,stiffness",
                    help="comma-separated mechanism models (options joined by '+')")
    ap.add_argument("--data", default=str(REPO.parent / "shared" / "physical"), help="folder of recordings")
    ap.add_argument("--json", default=None, help="write here (default: a new experiments/results/"
                                                 "sysid_start_basin-<UTC time>.json; never an existing one)")
    args = ap.parse_args(argv)
    try:
        out = refuse_overwrite(args.json or new_results_path(RESULTS, "sysid_start_basin"))
        models = [parse_options(m) for m in args.models.split(",")]
        names = D.discover_recordings(args.data)
        recs = D.load_recordings(args.data, names)
        starts = [ALL_FIT] + [fold_start(h) for h in names]
        missing = [str(p) for p in starts if not p.is_file()]
        if missing:
            raise SysidError(f"start files not found: {missing}")
    except (ResultsExistError, SysidError, D.DataError) as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    o = shipped_options()
    ipj = D.load_ipj_coupling(pathlib.Path(args.data) / "IPJ_coupling")
    cfg = LMConfig(max_iter=12, reg_weight=o["reg_weight"], ipj_weight=o["ipj_weight"], rec_norm=o["rec_norm"],
                   n_sub=o["n_sub"])
    fold_cfg = LMConfig(**{**cfg.__dict__, "max_iter": 6})
    compiled = compile_recordings(Problem(state_mechanisms=False), recs, ipj, cfg)
    quiet = dict(log=lambda *_: None)
    rows = []
    for options in models:
        fs = model_free_set(options)
        res = fit_lm(compiled, fs, cfg, start_full=start_vector(ALL_FIT, fs), **quiet)
        row = {"model": model_name(options), "n_free": fs.size, "labels": res["labels"], "x": res["x"].tolist(),
               "fitted_mm": {n: v * 1e3 for n, v in res["path_rmse_m"].items()}, "held_out_mm": {}}
        for h in names:
            f = fit_lm(compiled, fs, fold_cfg, fit_on=[n for n in names if n != h],
                       start_full=start_vector(fold_start(h), fs), **quiet)
            row["held_out_mm"][h] = f["path_rmse_m"][h] * 1e3
        rows.append(row)
        print(f"{row['model']:44s} {fs.size:3d}  fitted " + " ".join(f"{n} {v:5.1f}" for n, v in row["fitted_mm"].items())
              + "  held out " + " ".join(f"{n} {v:5.1f}" for n, v in row["held_out_mm"].items()) + " mm", flush=True)
    write_json(out, {"provenance": provenance(command_line("experiments.sysid_start_basin", argv)),
                     "starts_sha256": {str(p.relative_to(REPO)): sha256_file(p) for p in starts},
                     "lm": {"iters": cfg.max_iter, "loo_iters": fold_cfg.max_iter, "n_sub": cfg.n_sub},
                     "models": rows})
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
