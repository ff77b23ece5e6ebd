"""The hand's independence task and the juncturae sweep (docs/hand.md).

1. "press the index's key, keep the middle finger's key up (<= 2 mm)", the intact two-finger
   hand, trained from every tension 0;
2. the sweep: juncturae of each stiffness (none to strong), the neighbour also held still
   (within 5 deg), each strength started from the previous strength's tensions, then (if that
   does not press) from every tension 0, within ``--budget-s``; its verdict
   ``presses`` (the replayed rollout meets the task), ``cannot`` (the static bound,
   :mod:`mjx_finger.hand.bound`) or ``undecided``.

Writes ``--out`` (a new ``experiments/results/hand_independence-<UTC>.json`` unless given) and, per
strength that presses, ``<out stem>_<k>.npz`` with its tensions; never over an existing file.
With ``--evidence DIR`` the sweep also writes the surgery study's files (:mod:`mjx_finger.hand.evidence`):
``DIR/verdicts.json`` and a folder per strength, each press replayable with plain MuJoCo
(``python ../shared/tools/check_verdicts.py DIR`` for the presser's key,
``python -m mjx_finger.hand.evidence DIR`` for the whole task).
"""

from __future__ import annotations

import argparse
import hashlib
import pathlib
import sys
import time

import numpy as np

ROOT = pathlib.Path(__file__).resolve().parents[1]

from mjx_finger.hand import tasks  # noqa: E402
from mjx_finger.hand.bound import juncturae_bound  # noqa: E402
from mjx_finger.io_utils import (ResultsExistError, new_results_path, provenance, refuse_overwrite,  # noqa: E402
                                 write_json, write_npz)


def save_ctrl(path: pathlib.Path, ctrl: np.ndarray) -> str:
    """Write the tensions ``ctrl [T, nu]`` (N) as ``path`` (``ctrl_n``; never over a file); their sha256."""
    refuse_overwrite(path)
    write_npz(path, ctrl_n=ctrl)
    return hashlib.sha256(ctrl.tobytes()).hexdigest()


def _evidence_row(folder: pathlib.Path, k: float, task, verdict: str, bound, result) -> dict:
    """The strength's row of the evidence's ``verdicts.json``, its folder written."""
    from mjx_finger.hand import evidence

    row = {"name": f"juncturae {k:g} N/m", "juncturae_n_m": k, "verdict": verdict,
           "need_n": round(bound.needed_n(k), 6), "bound_n": bound.ed_max_n,
           "evidence": (f"the neighbour's ED needs {bound.needed_n(k):.2f} N to keep it still, above its "
                        f"{bound.ed_max_n:.0f} N" if verdict == "cannot" else None)}
    sub = folder / f"juncturae_{int(k)}"
    if verdict == "presses":
        return evidence.write_press(sub, k, task, result.ctrl_n, row)
    return evidence.write_unpressed(sub, row)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--stiffness", default="0,1000,2000,4000,6000,8000,16000",
                   help="juncturae stiffnesses (N/m), comma separated, in the order run")
    p.add_argument("--budget-s", type=float, default=90.0, help="optimiser time per strength (s)")
    p.add_argument("--task-budget-s", type=float, default=540.0, help="time for the intact task (s)")
    p.add_argument("--still-deg", type=float, default=5.0)
    p.add_argument("--skip-sweep", action="store_true")
    p.add_argument("--out", type=pathlib.Path, default=None)
    p.add_argument("--evidence", type=pathlib.Path, default=None,
                   help="a new folder for the sweep's verdicts.json and per-strength replay files")
    args = p.parse_args(argv)
    if args.evidence is not None and args.evidence.exists():
        sys.exit(f"error: {args.evidence} exists; name a new folder for the evidence")
    if args.evidence is not None:
        args.evidence.mkdir(parents=True)
    try:
        out = refuse_overwrite(args.out or new_results_path(ROOT / "experiments" / "results", "hand_independence"))
    except ResultsExistError as err:
        sys.exit(f"error: {err}")
    record = {"provenance": provenance(" ".join(["python -m experiments.hand_independence", *(argv or sys.argv[1:])]))}

    m = tasks.task_model(0.0)
    t0 = time.perf_counter()
    r = tasks.optimise_press(m, tasks.PressTask(), tasks.OptimiserConfig(time_budget_s=args.task_budget_s))
    record["task"] = {"start": r.start.as_dict(), "trained": r.assessment.as_dict(), "wall_s": time.perf_counter() - t0,
                      "iterations": r.iterations, "rollouts": r.rollouts,
                      "ctrl_sha256": save_ctrl(out.with_name(out.stem + "_task.npz"), r.ctrl_n)}
    print("task: start", r.start, "\n      trained", r.assessment, f"{record['task']['wall_s']:.1f} s", flush=True)

    if not args.skip_sweep:
        bound = juncturae_bound(still_deg=args.still_deg)
        record["bound"] = {**{k: (list(v) if isinstance(v, tuple) else v) for k, v in vars(bound).items()},
                           "critical_stiffness_n_m": bound.critical_stiffness_n_m}
        task = tasks.PressTask(neighbour_still_deg=args.still_deg)
        x0, rows, evidence_rows = None, [], []
        for k in (float(s) for s in args.stiffness.split(",")):
            mk = tasks.task_model(k)
            t_k, starts = time.perf_counter(), 0
            for start in ([x0, None] if x0 is not None else [None]):  # the previous press, then every tension 0
                left = args.budget_s - (time.perf_counter() - t_k)
                if starts and left <= 0:
                    break
                r = tasks.optimise_press(mk, task, tasks.OptimiserConfig(time_budget_s=left), x0=start)
                starts += 1
                if r.assessment.met:
                    break
            a = r.assessment
            verdict = "presses" if a.met else ("cannot" if bound.verdict(k) == "cannot" else "undecided")
            if a.met and bound.verdict(k) == "cannot":
                verdict = "contradiction"
            row = {"stiffness_n_m": k, "verdict": verdict, "bound_ed_needed_n": bound.needed_n(k),
                   "assessment": a.as_dict(), "wall_s": time.perf_counter() - t_k, "iterations": r.iterations,
                   "starts": starts}
            if a.met:
                row["ctrl_sha256"] = save_ctrl(out.with_name(f"{out.stem}_k{int(k)}.npz"), r.ctrl_n)
                x0 = r.x
            rows.append(row)
            if args.evidence is not None:
                evidence_rows.append(_evidence_row(args.evidence, k, task, verdict, bound, r))
            print(f"k {k:8.0f} N/m  {verdict:10s} ED needed >= {bound.needed_n(k):6.2f} N  held {a.held_s:.3f} s  "
                  f"neighbour {a.neighbour_max_depth_mm:.2f} mm {a.neighbour_max_joint_deg:.2f} deg  "
                  f"{row['wall_s']:.1f} s, {starts} start(s)",
                  flush=True)
        record["sweep"] = rows
        if args.evidence is not None:
            write_json(args.evidence / "verdicts.json", evidence_rows)
            record["evidence"] = {"folder": str(args.evidence),
                                  "verdicts": {r["name"]: r["verdict"] for r in evidence_rows}}
    write_json(out, record)
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
