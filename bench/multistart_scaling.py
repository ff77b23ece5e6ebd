"""Multi-start scaling: wall time and best loss at K = 1, 8, 64 starts (docs/controllers.md).

    python -m bench.multistart_scaling --out runs/scaling [--json FILE.json]

Each K is one ``python -m train TASK --controller C --seeds K --steps N --tol 0 --time-budget 86400`` run in its own
process (default: the sudden force change, the thesis' CTRNN, 20 L-BFGS steps per start), with
the persistent compilation cache (compile time reported apart).  Prints a markdown table and
writes the rows (``{"provenance": ..., "rows": [...]}``: the command, the commit, the machine) to a
new ``bench/results/multistart_scaling-<UTC time>.json`` unless ``--json`` names a file (never one
that exists).
"""

from __future__ import annotations

import argparse
import json
import pathlib
import subprocess
import sys


NO_BUDGET_S = 86400
"""The ``--time-budget`` every run gets: a day, so that the task's recipe budget (270 s) does not cut
a wide K short and every start runs its ``--steps``."""


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", required=True, type=pathlib.Path)
    ap.add_argument("--task", default="step")
    ap.add_argument("--controller", default="ctrnn")
    ap.add_argument("--starts", default="1,8,64")
    ap.add_argument("--steps", type=int, default=20)
    ap.add_argument("--devices", type=int, default=None)
    ap.add_argument("--cache-dir", default=None, help="JAX cache (default: the trainer's)")
    ap.add_argument("--json", type=pathlib.Path, help="results file (default: a new "
                    "bench/results/multistart_scaling-<UTC time>.json; never an existing one)")
    args = ap.parse_args(argv)
    from mjx_finger.io_utils import (ResultsExistError, command_line, new_results_path, provenance, refuse_overwrite,
                                     write_json)

    try:
        results = refuse_overwrite(args.json or new_results_path(pathlib.Path(__file__).resolve().parent / "results",
                                                                 "multistart_scaling"))
    except ResultsExistError as err:
        sys.exit(f"error: {err}")
    record = {"provenance": provenance(command_line("bench.multistart_scaling", argv)), "rows": []}
    rows = record["rows"]
    for k in [int(x) for x in args.starts.split(",")]:
        out = args.out / f"{args.task}_{args.controller}_k{k}"
        cmd = [sys.executable, "-m", "train", args.task, "--controller", args.controller, "--seeds", str(k),
               "--steps", str(args.steps), "--tol", "0", "--no-video", "--quiet", "--out", str(out),
               "--time-budget", str(NO_BUDGET_S)]
        if args.devices:
            cmd += ["--devices", str(args.devices)]
        if args.cache_dir is not None:
            cmd += ["--cache-dir", args.cache_dir]
        if k == 1:
            cmd += ["--devices", "1"] if not args.devices else []  # one start through the batched path too
        print(" ".join(cmd), flush=True)
        subprocess.run(cmd, check=True)
        m = json.loads((out / "metrics.json").read_text())
        rows.append({"starts": k, "wall_s": m["wall_s"], "compile_s": m["compile_s"],
                     "batched_evaluations": m["batched_evaluations"], "best_loss": min(m["per_start_final_loss"]),
                     "best_fingertip_rmse_mm": 1000 * m["fingertip_rmse_m"],
                     "median_fingertip_rmse_mm": 1000 * m["starts_fingertip_rmse_m"]["median"],
                     "devices": m["devices"], "device": m["device"], "backend": m["backend"],
                     # throughput after compilation: starts x L-BFGS steps per second (each start runs
                     # the --steps asked, --tol 0; a start whose line search fails stops earlier)
                     "start_steps_per_s": k * m["steps"] / max(m["wall_s"] - m["compile_s"], 1e-9),
                     "command": " ".join(cmd[1:])})
        write_json(results, record)  # after every K: a run cut short keeps what it measured
    print("| K | wall (s) | compile (s) | batched evaluations | starts x steps / s | best fingertip RMSE (mm) | median (mm) |")
    print("|---|---|---|---|---|---|---|")
    for r in rows:
        print(f"| {r['starts']} | {r['wall_s']:.0f} | {r['compile_s']:.0f} | {r['batched_evaluations']} | "
              f"{r['start_steps_per_s']:.2f} | {r['best_fingertip_rmse_mm']:.2f} | {r['median_fingertip_rmse_mm']:.2f} |")
    print(f"wrote {results}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
