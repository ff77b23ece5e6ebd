"""The peer: MuJoCo's own system-identification toolbox (``mujoco.sysid``) on the shipped set's problem.

    python -m bench.sysid_peer [--data ../shared/physical] [--iters 12]     # needs pip install 'mujoco[sysid]'

``mujoco.sysid.optimize`` (its "mujoco" backend: ``mujoco.minimize.least_squares`` with a
finite-difference Jacobian of C-MuJoCo rollouts) and ``mujoco.sysid.calculate_intervals`` on
the objective the shipped set was refitted with (``experiments/results/selection.json``: its free
set, ridge, recording weighting and IPJ weight), all three recordings, from the thesis' values.
``mujoco.sysid``'s own residual compares time-stamped sensor series; the measured paths have
no time stamps (they are sorted by x), so the residual here is ours (the time-free path
residuals of :mod:`mjx_finger.sysid.residuals`, computed on the C replay), passed to its
optimizer as a custom ``residual_fn``.  Writes a new ``bench/results/sysid_peer-<UTC time>.json``
unless ``--out`` names a file (never one that exists), with the command, the commit, the machine
and the sha256 of the selection, the recordings and the IPJ coupling it read.
"""

from __future__ import annotations

import argparse
import json
import pathlib
import sys
import time

import numpy as np

REPO = pathlib.Path(__file__).resolve().parents[1]

from mjx_finger.real import recordings as D  # noqa: E402
from mjx_finger.real.identified import build_spec, thesis_values
from mjx_finger.sysid.batch import make_batch
from mjx_finger.sysid.scoring import ipj_score
from mjx_finger.io_utils import (ResultsExistError, command_line, new_results_path, provenance,  # noqa: E402
                                 refuse_overwrite, sha256_files, write_json)
from mjx_finger.model.spec_edit import compile_spec  # noqa: E402
from mjx_finger.replay import replay  # noqa: E402
from mjx_finger.sysid import freeset as F  # noqa: E402
from mjx_finger.sysid.lm import REL_REF_M  # noqa: E402
from mjx_finger.sysid.residuals import path_residual_vectors  # noqa: E402


def main(argv=None) -> int:
    try:
        import mujoco.sysid as ms

        ms.ParameterDict  # noqa: B018  (absent when the optional dependencies are)
    except (ImportError, AttributeError) as err:
        print(f"error: mujoco.sysid is unusable ({err!r}); install its optional dependencies: "
              "pip install 'mujoco[sysid]'", file=sys.stderr)
        return 2

    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--data", default=str(REPO.parent / "shared" / "physical"))
    ap.add_argument("--iters", type=int, default=12)
    ap.add_argument("--selection", default=str(REPO / "experiments" / "results" / "selection.json"))
    ap.add_argument("--out", help="results file (default: a new bench/results/sysid_peer-<UTC time>.json; "
                                  "never an existing one)")
    args = ap.parse_args(argv)
    try:
        out = refuse_overwrite(args.out or new_results_path(REPO / "bench" / "results", "sysid_peer"))
    except ResultsExistError as err:
        sys.exit(f"error: {err}")
    prov = provenance(command_line("bench.sysid_peer", argv))
    data = pathlib.Path(args.data)
    inputs = sha256_files([args.selection, data / "IPJ_coupling" / "ipj_coupling.csv",
                           *(data / n / f"{n}{s}" for n in D.TRAJECTORIES for s in D.RECORDING_FILES)])
    sel = json.loads(pathlib.Path(args.selection).read_text())["selected"]
    fs = F.CANDIDATES[sel["free_set"]]
    recs = D.load_recordings(args.data)
    ipj = D.load_ipj_coupling(pathlib.Path(args.data) / "IPJ_coupling")
    base = F.thesis_in_box()
    thesis = F.full_vector({k: np.asarray(v) for k, v in thesis_values().items()})
    n_steps = make_batch(recs, 3).n_steps

    def model_of(x):
        return compile_spec(build_spec(F.full_dict(fs.expand(np.asarray(x, dtype=float), base))))

    def path_vectors(rs, m):
        out = {}
        for n, rec in rs.items():
            tip = replay(m, rec)["tip_xz_m"]
            rv, sv = path_residual_vectors(tip, rec.tip_xz_m, np.ones(rec.n, dtype=bool))
            out[n] = (np.asarray(rv), np.asarray(sv))
        return out

    def rmse(vecs):
        return {n: float(np.sqrt((np.sum(rv ** 2) + np.sum(sv ** 2)) / (2 * len(rv)))) for n, (rv, sv) in vecs.items()}

    e_thesis = rmse(path_vectors(recs, model_of(fs.pick(base))))
    a = fs.matrix()
    w_reg = np.sqrt(sel["reg_weight"]) / F.widths()
    lo, hi = fs.box()

    def fit(fit_on):
        w = {n: (1.0 / len(fit_on) if n in fit_on else 0.0)
             * ((REL_REF_M / e_thesis[n]) ** 2 if sel["rec_norm"] == "thesis" else 1.0) for n in recs}
        n_evals = [0]

        def residual_fn(x, params):
            x = np.asarray(params.as_vector() if x is None else x, dtype=float)
            if x.ndim == 2:  # mujoco.minimize evaluates a batch of points (columns) for its finite differences
                cols = [residual_fn(x[:, k], params)[0] for k in range(x.shape[1])]
                return [np.stack([c[i] for c in cols], axis=1) for i in range(len(cols[0]))], None, None
            n_evals[0] += 1
            m = model_of(x)
            vecs = path_vectors({n: recs[n] for n in fit_on}, m)
            parts = [np.concatenate([rv.ravel(), sv.ravel()]) * np.sqrt(w[n] / (2 * len(rv)))
                     for n, (rv, sv) in vecs.items()]
            parts.append(np.array([np.sqrt(sel["ipj_weight"]) * 1e-3 * ipj_score(m, ipj, n_steps)]))
            parts.append((fs.expand(x, base) - thesis) * w_reg)
            return parts, None, None

        params = ms.ParameterDict()
        for label, v, l, h in zip(fs.labels(), fs.pick(base), lo, hi):
            params.add(ms.Parameter(label, float(np.clip(v, l, h)), float(l), float(h)))
        t0 = time.time()
        opt, res = ms.optimize(params, residual_fn, optimizer="mujoco", verbose=False, max_iters=args.iters,
                               x_scale=fs.widths())
        wall = time.time() - t0
        x = np.asarray(opt.as_vector())
        r, _, _ = residual_fn(x, opt)
        _, half = ms.calculate_intervals(r, np.asarray(res.jac))
        m = model_of(x)
        return {"fit_on": list(fit_on), "labels": fs.labels(), "x": x.tolist(),
                "interval_half_width_95": np.asarray(half).tolist(),
                "objective": float(np.concatenate(r) @ np.concatenate(r)), "wall_s": wall,
                "residual_evals": n_evals[0], "path_rmse_m_c": rmse(path_vectors(recs, m)),
                "ipj_rms_deg_c": ipj_score(m, ipj, n_steps)}

    joint = fit(list(recs))
    folds = {held: fit([n for n in recs if n != held]) for held in recs}
    result = {"free_set": fs.name, "objective_of": {k: sel[k] for k in ("free_set", "reg_weight", "rec_norm", "ipj_weight")},
              "joint": joint, "folds": folds,
              "held_out_m": {h: f["path_rmse_m_c"][h] for h, f in folds.items()},
              "wall_s": joint["wall_s"] + sum(f["wall_s"] for f in folds.values()),
              "provenance": prov, "sha256": inputs}
    write_json(out, result)
    print(f"mujoco.sysid, all three: {joint['wall_s']:.0f} s, {joint['residual_evals']} residual evaluations, "
          f"objective {joint['objective']:.4e}; " + ", ".join(f"{n} {v * 1e3:.1f} mm" for n, v in joint["path_rmse_m_c"].items())
          + f"; IPJ {joint['ipj_rms_deg_c']:.2f} deg")
    for lab, v, h in zip(fs.labels(), joint["x"], joint["interval_half_width_95"]):
        print(f"  {lab}: {v:.4g} +- {h:.2g}")
    print("held out: " + ", ".join(f"{n} {v * 1e3:.1f} mm" for n, v in result["held_out_m"].items())
          + f"; total {result['wall_s']:.0f} s")
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
