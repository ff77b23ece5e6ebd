"""The real-finger table: thesis parameters vs identified vs leave-one-out (issue #7).

    python -m experiments.identify_real_finger [--data ../shared/physical] [--fits DIR] [--out FILE.json]

Scores, all replayed the same way (``mjx_finger.replay``: index-aligned, the data
README's RMSE, C MuJoCo):

* the thesis' simulator: the SymPy thesis-faithful reference (``mjx_finger.model.reference``);
* the MJCF with the thesis' parameters (``models/finger.xml``, 10 steps per data row);
* the shipped identified model (``models/finger_identified.xml``, the MJCF of ``models/identified_params.json``);
* leave-one-out: the model fitted on the two other recordings
  (``experiments/results/loo_<held>_params.json``, or ``DIR/loo_<held>/identified_params.json``
  from ``python -m mjx_finger.sysid --loo --out DIR``), scored on the held-out one;
* the IPJ coupling: RMS DIP error (deg) against ``IPJ_coupling/ipj_coupling.csv``,
  the thesis' linear coupling as the baseline;
* the same models (and the sets fitted on the time-free metric: the set chosen by
  leave-one-recording-out cross-validation, ``models/identified_params.json``, and its fold
  sets ``experiments/results/loo_path_<held>_params.json``, from ``python -m mjx_finger.sysid.selection``;
  the fit of all 42 numbers on every recording: ``experiments/results/all42_*``)
  under the time-free path error (``mjx_finger.real.recordings.path_errors``): the measured rows are
  sorted by x, not by time (``x_sorted_fraction``), so the index-aligned RMSE pairs the
  time with the x-order.

Writes a new ``experiments/results/identification-<UTC time>.json`` unless ``--out`` names a file
(never one that exists), with the command, the commit, the machine and the sha256 of every
parameter set, model and recording it read, and prints markdown tables.
"""

from __future__ import annotations

import argparse
import pathlib
import sys
import time

import numpy as np

REPO = pathlib.Path(__file__).resolve().parents[1]

import mjx_finger  # noqa: E402,F401
from mjx_finger.real import recordings as D  # noqa: E402
from mjx_finger.real.identified import PARAM_SPECS, load_identified_model, params_from_file  # noqa: E402
from mjx_finger.sysid.batch import IPJ_DURATION_S, IPJ_FORCES_N, make_batch  # noqa: E402
from mjx_finger.sysid.scoring import ipj_score, thesis_ipj_rms_deg  # noqa: E402
from mjx_finger.io_utils import (ResultsExistError, command_line, new_results_path, provenance,  # noqa: E402
                                 refuse_overwrite, sha256_files, write_json)
from mjx_finger.model.finger import MODELS_DIR, load_model  # noqa: E402
from mjx_finger.replay import replay  # noqa: E402

RESULTS = REPO / "experiments" / "results"


def thesis_faithful(rec: D.Recording) -> dict:
    from mjx_finger.model import reference as R

    forces = np.vstack([np.zeros((1, 4)), rec.forces_n])  # the thesis' dummy row: zero force first
    tr = R.simulate(forces, rec.dt_s, variant="thesis_faithful")
    tip = np.asarray(tr.tip_xz_m)[1:]
    return {**D.tip_errors(tip, rec.tip_xz_m), **D.path_errors(tip, rec.tip_xz_m)}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--data", default=str(REPO.parent / "shared" / "physical"))
    ap.add_argument("--fits", help="a sysid --loo output folder to take the leave-one-out parameters from")
    ap.add_argument("--out", help="results file (default: a new experiments/results/identification-<UTC time>.json; "
                                  "never an existing one)")
    args = ap.parse_args(argv)
    try:
        out = refuse_overwrite(args.out or new_results_path(RESULTS, "identification"))
    except ResultsExistError as err:
        sys.exit(f"error: {err}")
    prov = provenance(command_line("experiments.identify_real_finger", argv))
    data = pathlib.Path(args.data)
    read = [data / "IPJ_coupling" / "ipj_coupling.csv", *(data / n / f"{n}{s}" for n in D.TRAJECTORIES
                                                          for s in D.RECORDING_FILES),
            MODELS_DIR / "finger.xml", MODELS_DIR / "finger_identified.xml", MODELS_DIR / "identified_params.json"]
    t0 = time.time()
    recs = D.load_recordings(args.data)
    ipj = D.load_ipj_coupling(pathlib.Path(args.data) / "IPJ_coupling")
    thesis_m = load_model()
    ident_m = load_model(MODELS_DIR / "finger_identified.xml")
    path_params = MODELS_DIR / "identified_params.json"  # the one shipped model (also finger_identified.xml)
    path_m = load_identified_model(path_params) if path_params.exists() else None
    rows = {}
    for name, rec in recs.items():
        if args.fits:
            loo_path = pathlib.Path(args.fits) / f"loo_{name}" / "identified_params.json"
        else:
            loo_path = RESULTS / f"loo_{name}_params.json"
        loo = replay(load_identified_model(loo_path), rec)["errors"] if loo_path.exists() else None
        loo_path_fit = RESULTS / f"loo_path_{name}_params.json"
        read += [loo_path, loo_path_fit]
        rows[name] = {
            "x_sorted_fraction": D.x_sorted_fraction(rec.tip_xz_m),
            "identified_path_metric": replay(path_m, rec)["errors"] if path_m is not None else None,
            "leave_one_out_path_metric": (replay(load_identified_model(loo_path_fit), rec)["errors"]
                                          if loo_path_fit.exists() else None),
            "thesis_sympy_faithful": thesis_faithful(rec),
            "thesis_mjcf": replay(thesis_m, rec)["errors"],
            "identified_joint": replay(ident_m, rec)["errors"],
            "leave_one_out": loo,
            "leave_one_out_params": str(loo_path.relative_to(REPO)) if loo is not None and loo_path.is_relative_to(REPO)
            else (str(loo_path) if loo is not None else None),
        }
    n_steps = make_batch(recs, 3).n_steps
    ipj_res = {
        "thesis_linear_rms_deg": thesis_ipj_rms_deg(ipj),
        "thesis_mjcf_rms_deg": ipj_score(thesis_m, ipj, n_steps),
        "identified_rms_deg": ipj_score(ident_m, ipj, n_steps),
        "identified_path_metric_rms_deg": ipj_score(path_m, ipj, n_steps) if path_m is not None else None,
        "experiment": f"FP {IPJ_FORCES_N[2]} N, ED {IPJ_FORCES_N[3]} N constant for {IPJ_DURATION_S} s "
                      "(the thesis' ipj_coupling.py); DIP interpolated at each measured PIP",
    }
    params = params_from_file(MODELS_DIR / "identified_params.json")
    table = {k: {"identified": v.tolist(), "thesis": list(PARAM_SPECS[k].thesis),
                 "bounds": [PARAM_SPECS[k].lo, PARAM_SPECS[k].hi], "unit": PARAM_SPECS[k].unit,
                 "doc": PARAM_SPECS[k].doc} for k, v in params.items()}
    path_table = {}
    if path_m is not None:
        path_table = {k: v.tolist() for k, v in params_from_file(path_params).items()}
    result = {"trajectories": rows, "ipj_coupling": ipj_res, "params": table, "params_path_metric": path_table,
              "wall_s": time.time() - t0,
              "alignment": "index (thesis): dt = 5 s/(N+1), row j at (j+1) dt; RMSE over x and z, m",
              "path_metric": "time-free (mjx_finger.real.recordings.path_errors): sqrt of the mean of (each measured point "
                             "to the simulated polyline)^2 and (each simulated row sample to its nearest measured "
                             "point)^2, m",
              "provenance": prov, "sha256": sha256_files(read)}
    write_json(out, result)

    def f(e):
        return "-" if e is None else f"{e['rmse_m']:.4f} ({e['mean_error_m']:.4f})"

    print("| trajectory | thesis, SymPy faithful | thesis params, MJCF | identified (joint) | leave-one-out |")
    print("|---|---|---|---|---|")
    for name, r in rows.items():
        print(f"| {name} | {f(r['thesis_sympy_faithful'])} | {f(r['thesis_mjcf'])} | "
              f"{f(r['identified_joint'])} | {f(r['leave_one_out'])} |")
    print("\nRMSE (mean Euclidean error), m.\n")

    def g(e):
        return "-" if e is None else f"{e['path_rmse_m']:.4f}"

    print("| trajectory | rows sorted by x | thesis, SymPy faithful | thesis params, MJCF | identified (index fit) | "
          "leave-one-out (index fit) | identified (path fit) | leave-one-out (path fit) |")
    print("|---|---|---|---|---|---|---|---|")
    for name, r in rows.items():
        print(f"| {name} | {r['x_sorted_fraction']:.2f} | {g(r['thesis_sympy_faithful'])} | {g(r['thesis_mjcf'])} | "
              f"{g(r['identified_joint'])} | {g(r['leave_one_out'])} | {g(r['identified_path_metric'])} | "
              f"{g(r['leave_one_out_path_metric'])} |")
    print("\nTime-free path error (path_rmse_m), m.  Index-aligned RMSE of the path-fit sets: "
          + ", ".join(f"{n} {f(r['identified_path_metric'])}" for n, r in rows.items()) + "\n")
    print(f"IPJ coupling RMS DIP error: thesis linear {ipj_res['thesis_linear_rms_deg']:.2f} deg, "
          f"thesis-parameter MJCF {ipj_res['thesis_mjcf_rms_deg']:.2f} deg, "
          f"identified {ipj_res['identified_rms_deg']:.2f} deg"
          + (f", path-fit set {ipj_res['identified_path_metric_rms_deg']:.2f} deg"
             if ipj_res["identified_path_metric_rms_deg"] is not None else "") + "\n")
    print("| parameter | identified | thesis | bounds | unit |")
    print("|---|---|---|---|---|")
    for k, v in table.items():
        print(f"| {k} | {', '.join(f'{x:.4g}' for x in v['identified'])} | "
              f"{', '.join(f'{x:.4g}' for x in v['thesis'])} | {v['bounds'][0]:g} .. {v['bounds'][1]:g} | {v['unit']} |")
    print(f"\nwrote {out} ({time.time() - t0:.0f} s)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
