"""How close the policy's training movements come to the thesis' tasks (docs/policy.md).

For each movement family mix, draw ``--n`` movements (``mjx_finger.policy.movements``) and report,
per task, the distance from each reference fingertip sample to the nearest fingertip sample
of any drawn movement: the median and the worst (mm).  A task whose worst distance is large
passes through postures the training never visits.

    python -m experiments.movement_coverage [--n 1024] [--shares 0,0.25,0.75] [--out FILE.json]

The figures go to a new ``experiments/results/movement_coverage-<UTC time>.json`` unless ``--out``
names a file (never one that exists), with the command, the commit and the machine.
"""

from __future__ import annotations

import argparse
import pathlib
import sys
import time

import numpy as np

ROOT = pathlib.Path(__file__).resolve().parents[1]

import mjx_finger  # noqa: E402,F401

TASKS = ("grasp", "sine", "circle", "step")


def nearest_mm(reference_xz_m: np.ndarray, points_xz_m: np.ndarray, chunk: int = 64) -> np.ndarray:
    """Per reference sample, the distance (mm) to the nearest of ``points_xz_m [N, 2]``."""
    out = []
    for i in range(0, len(reference_xz_m), chunk):
        r = reference_xz_m[i:i + chunk]
        out.append(np.sqrt(((r[:, None, :] - points_xz_m[None]) ** 2).sum(-1)).min(1))
    return 1e3 * np.concatenate(out)


def main(argv=None) -> int:
    from mjx_finger.model.finger import load_model
    from mjx_finger.policy.movements import MovementDistribution, sample_movements
    from mjx_finger.tasks.thesis import make_task

    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--n", type=int, default=1024, help="movements per mix")
    ap.add_argument("--shares", default="0,0.25,0.75", help="posture-seeking shares to compare")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", help="results file (default: a new experiments/results/movement_coverage-<UTC time>.json; "
                                  "never an existing one)")
    args = ap.parse_args(argv)
    from mjx_finger.io_utils import (ResultsExistError, command_line, new_results_path, provenance, refuse_overwrite,
                                     write_json)

    try:
        out = refuse_overwrite(args.out or new_results_path(ROOT / "experiments" / "results", "movement_coverage"))
    except ResultsExistError as err:
        sys.exit(f"error: {err}")
    m = load_model(fixed_tendons=True)
    refs = {t: np.asarray(make_task(t, dt_s=m.opt.timestep, model=m).target.tip_xz_m)[::10] for t in TASKS}
    res = {"command": " ".join(["python", *sys.argv]), "n": args.n, "seed": args.seed, "mixes": {},
           "provenance": provenance(command_line("experiments.movement_coverage", argv))}
    for share in (float(s) for s in args.shares.split(",")):
        t0 = time.perf_counter()
        moves = sample_movements(m, args.n, args.seed, MovementDistribution(posture_fraction=share))
        draw_s = time.perf_counter() - t0
        pts = np.concatenate([moves.tip_xz_m[i, :moves.n_samples[i]] for i in range(len(moves))])[::5]
        row = {"draw_s": draw_s}
        for task, ref in refs.items():
            d = nearest_mm(ref, pts)
            row[task] = {"median_mm": float(np.median(d)), "worst_mm": float(d.max())}
        res["mixes"][str(share)] = row
        print(f"posture share {share}: " + ", ".join(f"{t} {row[t]['median_mm']:.1f} / {row[t]['worst_mm']:.1f} mm"
                                                    for t in TASKS) + f" (median / worst; drawn in {draw_s:.0f} s)",
              flush=True)
    write_json(out, res)
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
