"""The figures of a plain spline run, trained and untrained: the grasp and the keystroke.

    python -m experiments.trained_figures grasp|keystroke [--run DIR] [--json FILE.json]

Runs ``python -m train TASK --out DIR --no-video --quiet`` (the README's command; the video
changes no figure) in a fresh folder (``--run``, default a temporary one), then scores the run's
start, the inverse-dynamics spline (``build(TrainConfig(task=TASK))`` and its
``initial_params``), with C MuJoCo; the keystroke's start both with its stretch reflex, as the
trainer runs it, and open loop (no reflex).  For each: the fingertip RMSE, the loss and (the
keystroke) the key's deepest point, the time of the full press (>= 95 % of the stroke), the peak
key force and the key-depth RMSE.

The figures go to a new ``experiments/results/trained_<task>-<UTC time>.json`` unless ``--json``
names a file (never one that exists), with the command, the commit, the machine, the run's wall
time and the sha256 of the model file and of the trained parameters (``params.npz``).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import pathlib
import subprocess
import sys
import tempfile
import time

REPO = pathlib.Path(__file__).resolve().parents[1]
TASKS = ("grasp", "keystroke")
FIGURES = ("fingertip_rmse_m", "angle_rmse_rad", "final_loss", "max_force_n", "key_depth_max_m",
           "reached_full_stroke", "time_to_full_press_s", "full_press_duration_s", "peak_key_force_n",
           "key_depth_rmse_m")
RUN_FIGURES = ("loss", "steps", "max_steps", "wall_s", "compile_s", "init_fingertip_rmse_m", "reflex")


def train_command(task: str, run: pathlib.Path) -> list[str]:
    return [sys.executable, "-m", "train", task, "--out", str(run), "--no-video", "--quiet"]


def pick(metrics: dict, keys) -> dict:
    return {k: metrics[k] for k in keys if metrics.get(k) is not None}


def start_figures(task: str) -> dict:
    """The untrained start's figures (``reflex`` and ``open_loop`` where the task has a reflex)."""
    from mjx_finger.train.evaluate import evaluate
    from mjx_finger.train.problem import TrainConfig, build
    from mjx_finger.train.step import initial_params

    with tempfile.TemporaryDirectory() as tmp:
        setup = build(TrainConfig(task=task, out=tmp, video=False))
    params = initial_params(setup)
    cases = {"start": setup} if setup.reflex is None else {"reflex": setup,
                                                           "open_loop": dataclasses.replace(setup, reflex=None)}
    return {name: pick(evaluate(s, params, [], 0.0, 0.0)[0], FIGURES) for name, s in cases.items()}


def summary(name: str, f: dict) -> str:
    line = f"{name:24s} fingertip RMSE {1e3 * f['fingertip_rmse_m']:.3f} mm"
    if "key_depth_max_m" in f:
        press = f.get("time_to_full_press_s")
        line += (f", key {1e3 * f['key_depth_max_m']:.2f} mm (full press at "
                 f"{'-' if press is None else f'{press:.3f} s'}, peak key force {f['peak_key_force_n']:.2f} N), "
                 f"key depth RMSE {1e3 * f['key_depth_rmse_m']:.3f} mm")
    return line


def main(argv=None) -> int:
    from mjx_finger.io_utils import (ResultsExistError, command_line, new_results_path, provenance, refuse_overwrite,
                                     sha256_files, write_json)
    from mjx_finger.model.finger import FINGER_XML

    ap = argparse.ArgumentParser(prog="python -m experiments.trained_figures", description=__doc__.split("\n\n")[0])
    ap.add_argument("task", choices=TASKS)
    ap.add_argument("--run", type=pathlib.Path, help="the run folder to train into (must not exist; default: a "
                    "temporary one, removed afterwards)")
    ap.add_argument("--json", help="write the figures here (default: a new experiments/results/trained_<task>-<UTC "
                    "time>.json; never an existing one)")
    args = ap.parse_args(argv)
    try:
        out = refuse_overwrite(args.json or new_results_path(REPO / "experiments" / "results", f"trained_{args.task}"))
    except ResultsExistError as err:
        sys.exit(f"error: {err}")
    if args.run is not None and args.run.exists():
        sys.exit(f"error: {args.run} exists; the figures come from a fresh run: name a new folder")
    prov = provenance(command_line("experiments.trained_figures", argv))
    with tempfile.TemporaryDirectory() as tmp:
        run = args.run or pathlib.Path(tmp) / args.task
        cmd = train_command(args.task, run)
        shown = " ".join(["python", *cmd[1:]]).replace(str(run), "DIR")
        print(f"$ {shown}", flush=True)
        t0 = time.perf_counter()
        done = subprocess.run(cmd, cwd=REPO)
        wall_s = time.perf_counter() - t0
        if done.returncode != 0:
            print(f"error: the training exited with {done.returncode}", file=sys.stderr)
            return 2
        metrics = json.loads((run / "metrics.json").read_text())
        hashes = sha256_files([FINGER_XML])
        hashes["DIR/params.npz"] = sha256_files([run / "params.npz"], root=run)["params.npz"]
    trained = {**pick(metrics, FIGURES), **pick(metrics, RUN_FIGURES)}
    start = start_figures(args.task)
    print(summary("trained", trained))
    for name, f in start.items():
        print(summary(f"start ({name.replace('_', ' ')})" if name != "start" else "start", f))
    print(f"{trained['steps']} L-BFGS steps; the command's wall time {wall_s:.0f} s")
    write_json(out, {"task": args.task, "command": shown, "process_wall_s": round(wall_s, 1), "trained": trained,
                     "untrained_start": start, "provenance": prov, "sha256": hashes})
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
