"""The trainer's three controllers on the hand's independence task, several starts each
(docs/hand.md, "The trainer on the hand").

    python -m experiments.hand_controllers [--controllers spline,ctrnn,neural] [--starts 4]
        [--still-deg D] [--juncturae-n-m K] [--reach] [--runs DIR] [--out FILE.json]

For each controller: :func:`mjx_finger.hand.training.train_hand` (gradients through the hand's
MJX rollout, ``--starts`` starts batched), the run folder written under ``--runs`` (a new folder;
default ``runs/hand_controllers-<UTC>``) with its replayable evidence when it presses.  The
results file (a new ``experiments/results/hand_controllers-<UTC>.json`` unless ``--out``, never
over an existing file) records each run's start and trained assessment, its steps, evaluations
and wall time, with the command, commit and machine.
"""

from __future__ import annotations

import argparse
import pathlib
import sys
import time

ROOT = pathlib.Path(__file__).resolve().parents[1]

from mjx_finger.io_utils import (ResultsExistError, command_line, new_results_path, provenance,  # noqa: E402
                                 refuse_overwrite, write_json)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--controllers", default="spline,ctrnn,neural")
    p.add_argument("--starts", type=int, default=4)
    p.add_argument("--steps", type=int, default=30)
    p.add_argument("--still-deg", type=float, default=0.0,
                   help="the neighbour's flexion joints within this band of their start (deg; default 0: not asked)")
    p.add_argument("--juncturae-n-m", type=float, default=0.0)
    p.add_argument("--reach", action="store_true")
    p.add_argument("--runs", type=pathlib.Path, default=None, help="a new folder for the run folders")
    p.add_argument("--out", type=pathlib.Path, default=None)
    args = p.parse_args(argv)
    try:
        out = refuse_overwrite(args.out or new_results_path(ROOT / "experiments" / "results", "hand_controllers"))
    except ResultsExistError as err:
        sys.exit(f"error: {err}")
    runs = args.runs or ROOT / "runs" / out.stem
    if runs.exists():
        sys.exit(f"error: {runs} exists; name a new folder with --runs")
    from mjx_finger.hand.training import HandTrainConfig, train_hand
    from mjx_finger.hand.training_cli import write_run

    command = command_line("experiments.hand_controllers", argv)
    record = {"provenance": provenance(command), "runs": str(runs), "rows": []}
    for name in args.controllers.split(","):
        config = HandTrainConfig(controller=name, starts=args.starts, steps=args.steps,
                                 neighbour_still_deg=args.still_deg or None, juncturae_n_m=args.juncturae_n_m,
                                 reach=args.reach)
        t0 = time.perf_counter()
        result = train_hand(config)
        metrics = write_run(runs / name, result, command)
        s = result.starts[result.best_start]
        row = {"controller": name, "starts": args.starts, "met": result.assessment.met,
               "best_start": result.best_start, "start": s["start"], "initial": s["initial"],
               "trained": result.assessment.as_dict(), "steps": len(s["losses"]),
               "starts_met": sum(x["met_at_step"] is not None for x in result.starts),
               "initial_losses": [x["losses"][0] if x["losses"] else None for x in result.starts],
               "evaluations": result.evaluations, "compile_s": result.compile_s,
               "wall_s": time.perf_counter() - t0, "ctrl_sha256": metrics["ctrl_sha256"],
               "evidence": metrics.get("evidence", {}).get("verdict")}
        record["rows"].append(row)
        a = result.assessment
        print(f"{name:7s} x{args.starts}: start {s['start']}: key {s['initial']['presser_max_depth_mm']:.2f} -> "
              f"{a.presser_max_depth_mm:.2f} mm held {a.held_s:.3f} s, neighbour {a.neighbour_max_depth_mm:.2f} mm "
              f"{a.neighbour_max_joint_deg:.2f} deg, {'met' if a.met else 'not met'} after {row['steps']} steps, "
              f"{result.evaluations} evaluations, {row['wall_s']:.1f} s ({result.compile_s:.1f} s first call)",
              flush=True)
        write_json(out, record)
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
