"""The task x controller table of docs/training.md: run (or collect) multi-start training runs.

Each row is one ``python -m train TASK --controller C --seeds K --time-budget S`` run with a
cold compilation cache (``--cache-dir ""``: the wall time includes compiling), written to
``RUNS/TASK_C[_teacher]``.  ``--collect`` only reads the folders' ``metrics.json``.  Either way
the table is printed (markdown) and written (``{"provenance": ..., "sha256": ..., "rows": [...]}``:
the command, the commit, the machine, the sha256 of each row's ``metrics.json`` and of the
reference path it read) to a new ``experiments/results/controllers-<UTC time>.json`` unless
``--json`` names a file (never one that exists).

    python -m experiments.controller_table --runs runs/table --stream 0 --streams 2   # half the rows
    python -m experiments.controller_table --runs runs/table --collect [--json FILE.json]

With ``--streams 2`` two processes share the rows, each pinned to one core (``taskset``).
"""

from __future__ import annotations

import argparse
import json
import os
import pathlib
import subprocess
import sys

REPO = pathlib.Path(__file__).resolve().parents[1]

ROWS = [  # (task, controller, extra arguments)
    ("step", "ctrnn", []), ("sine", "ctrnn", []), ("circle_1s", "ctrnn", []), ("grasp", "ctrnn", []),
    ("step", "neural", []), ("sine", "neural", []), ("circle", "neural", []), ("grasp", "neural", []),
    ("circle", "ctrnn", []), ("circle", "spline", []),
    ("sine", "neural", ["--init", "inverse"]), ("circle", "neural", ["--init", "inverse"]),
    ("step", "spline", ["--init", "constant"]), ("sine", "spline", ["--init", "constant"]),
    ("custom", "neural", ["--reference", "bench/references/unseen_tip_path.csv"]),
    ("keystroke", "neural", []),
    ("step", "ctrnn", ["--optimizer", "adam", "--lr", "0.05"]),
    ("sine", "neural", ["--curriculum-stages", "4"]),
    ("circle", "neural", ["--curriculum-stages", "4"]), ("sine", "neural", ["--curriculum-stages", "8"]),
]


def run_dir(runs: pathlib.Path, task: str, controller: str, extra: list[str]) -> pathlib.Path:
    tag = {"inverse": "_teacher", "constant": "_constant"}.get(extra[1], "") if extra else ""
    if task == "custom":
        tag = "_" + pathlib.Path(extra[1]).stem
    if extra and extra[0] == "--optimizer":
        tag = "_" + extra[1]
    if extra and extra[0] == "--curriculum-stages":
        tag = f"_curriculum{extra[1]}"
    return runs / f"{task}_{controller}{tag}"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--runs", required=True, type=pathlib.Path)
    ap.add_argument("--seeds", type=int, default=8)
    ap.add_argument("--time-budget", type=float, default=270.0)
    ap.add_argument("--stream", type=int, default=0)
    ap.add_argument("--streams", type=int, default=1)
    ap.add_argument("--collect", action="store_true")
    ap.add_argument("--json", type=pathlib.Path, help="results file (default: a new "
                    "experiments/results/controllers-<UTC time>.json; never an existing one)")
    args = ap.parse_args(argv)
    from mjx_finger.io_utils import (ResultsExistError, command_line, new_results_path, provenance, refuse_overwrite,
                                     sha256_files, write_json)

    try:
        results = refuse_overwrite(args.json or new_results_path(REPO / "experiments" / "results", "controllers"))
    except ResultsExistError as err:
        sys.exit(f"error: {err}")
    prov = provenance(command_line("experiments.controller_table", argv))
    if not args.collect:
        for k, (task, ctrl, extra) in enumerate(ROWS):
            if k % args.streams != args.stream:
                continue
            out = run_dir(args.runs, task, ctrl, extra)
            if (out / "metrics.json").exists():
                continue
            cmd = [sys.executable, "-m", "train", task, "--controller", ctrl, *extra, "--seeds", str(args.seeds),
                   "--time-budget", str(args.time_budget), "--no-video", "--quiet", "--cache-dir", "",
                   "--out", str(out)]
            if args.streams > 1:
                cmd = ["taskset", "-c", str(args.stream), *cmd]
            print(" ".join(cmd), flush=True)
            subprocess.run(cmd, check=False, env=dict(os.environ))
    rows, read = [], []
    for task, ctrl, extra in ROWS:
        f = run_dir(args.runs, task, ctrl, extra) / "metrics.json"
        if not f.exists():
            continue
        read += [f, *(REPO / a for a in extra if a.endswith(".csv"))]
        m = json.loads(f.read_text())
        cfg = json.loads((f.parent / "config.json").read_text())
        rows.append({"optimizer": m.get("optimizer"), "curriculum_stages": cfg.get("curriculum_stages", 1), "key_depth_max_mm": None if m.get("key_depth_max_m") is None else 1000 * m["key_depth_max_m"],
                     "task": task, "controller": ctrl, "init": m.get("init"), "starts": m.get("starts"),
                     "fingertip_rmse_mm": 1000 * m["fingertip_rmse_m"],
                     "start_rmse_mm": 1000 * m["init_fingertip_rmse_m"],
                     "default_start_mm": 1000 * m.get("default_start_fingertip_rmse_m", float("nan")),
                     "starts_mm": {k: 1000 * v for k, v in m.get("starts_fingertip_rmse_m", {}).items()},
                     "steps_best_start": m["steps"], "wall_s": m["wall_s"], "compile_s": m["compile_s"],
                     "stopped_at_time_budget": m.get("stopped_at_time_budget"), "device": m.get("device"),
                     "command": f"python -m train {task} --controller {ctrl} {' '.join(extra)} --seeds "
                                f"{m.get('starts')} --time-budget {m.get('time_budget_s')} --cache-dir ''".replace("  ", " ")})
    print("| task | controller | start | K | fingertip RMSE (mm) | its start (mm) | starts best/median/worst (mm) | steps | wall (s) | compile (s) |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        s = r["starts_mm"]
        opt = "" if r["optimizer"] == "lbfgs" else f" ({r['optimizer']})"
        opt += f" ({r['curriculum_stages']}-stage curriculum)" if r.get("curriculum_stages", 1) > 1 else ""
        print(f"| {r['task']} | {r['controller']}{opt} | {r['init']} | {r['starts']} | **{r['fingertip_rmse_mm']:.2f}** | "
              f"{r['start_rmse_mm']:.1f} | {s.get('best', float('nan')):.2f} / {s.get('median', float('nan')):.2f} / "
              f"{s.get('worst', float('nan')):.1f} | {r['steps_best_start']} | {r['wall_s']:.0f} | {r['compile_s']:.0f} |")
    write_json(results, {"provenance": prov, "sha256": sha256_files(read), "rows": rows})
    print(f"wrote {results}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
