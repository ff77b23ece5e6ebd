"""``python -m train hand-press --out DIR``: the hand's independence task trained by the trainer's
controllers (:mod:`mjx_finger.hand.training`), the run written as files a person reads.

The folder (never over an existing one): ``config.json``; ``metrics.json`` (the chosen start's
assessment beside every start's initial and final one, the command, commit and machine, the
sha256 of the tensions); ``ctrl_n.npz`` (the tensions ``[T, nu]`` in N, the actuators' names:
``python media/make_hand_video.py DIR/ctrl_n.npz --out DIR/press.mp4`` draws it);
``params.npz`` (the controller's parameters); ``starts.png`` (every start's loss); and, when the
chosen start meets the task, ``evidence/`` (``verdicts.json`` and ``press/``:
:func:`mjx_finger.hand.evidence.write_press`'s ``model.xml``, initial state and tensions,
replayable with plain MuJoCo: ``python -m mjx_finger.hand.evidence DIR/evidence``,
``python ../shared/tools/check_verdicts.py DIR/evidence``).
"""

from __future__ import annotations

import argparse
import dataclasses
import hashlib
import pathlib
import sys

import jax
import numpy as np

from mjx_finger.io_utils import command_line, provenance, write_json, write_npz
from mjx_finger.hand.training import HandTrainConfig, HandTrainResult, train_hand


def write_run(out: pathlib.Path, result: HandTrainResult, command: str) -> dict:
    """Write ``result`` into the new folder ``out`` (module docstring); return ``metrics.json``'s dict."""
    from mjx_finger.hand import evidence

    out.mkdir(parents=True, exist_ok=False)
    problem, config = result.problem, result.problem.config
    m = problem.model
    names = [m.actuator(i).name for i in range(m.nu)]
    write_npz(out / "ctrl_n.npz", ctrl_n=result.ctrl_n, actuators=np.array(names))
    # the finger's run folder's format (mjx_finger.train.run_folder): the controller's name, its arrays by path
    write_npz(out / "params.npz", controller=config.controller,
              **{"/".join(str(k.key) for k in path): np.asarray(v)
                 for path, v in jax.tree_util.tree_flatten_with_path(result.params)[0]})
    write_json(out / "config.json", dataclasses.asdict(config))
    metrics = {
        "provenance": provenance(command),
        "task": {**dataclasses.asdict(problem.task), "reach": config.reach, "juncturae_n_m": config.juncturae_n_m},
        "met": result.assessment.met, "assessment": result.assessment.as_dict(),
        "best_start": result.best_start, "starts": result.starts,
        "batched_evaluations": result.evaluations, "compile_s": result.compile_s, "wall_s": result.wall_s,
        "ctrl_sha256": hashlib.sha256(np.ascontiguousarray(result.ctrl_n).tobytes()).hexdigest(),
    }
    if result.assessment.met:
        key_offsets = None
        if config.reach:
            from mjx_finger.hand.tasks import REACH_OFFSETS_M

            key_offsets = REACH_OFFSETS_M
        row = {"name": f"{out.name}: {config.controller}, juncturae {config.juncturae_n_m:g} N/m"
                       + (", reach" if config.reach else ""),
               "verdict": "presses", "juncturae_n_m": config.juncturae_n_m, "controller": config.controller}
        metrics["evidence"] = evidence.write_press(out / "evidence" / "press", config.juncturae_n_m, problem.task,
                                                   result.ctrl_n, row, key_offsets_m=key_offsets)
        write_json(out / "evidence" / "verdicts.json", [metrics["evidence"]])
    _plot_starts(result, out / "starts.png")
    write_json(out / "metrics.json", metrics)
    return metrics


def _plot_starts(result: HandTrainResult, path: pathlib.Path) -> None:
    from mjx_finger.viz.plots import new_figure, save_figure

    fig = new_figure(6.0, 4.0)
    ax = fig.add_subplot()
    for i, s in enumerate(result.starts):
        if s["losses"]:
            chosen = i == result.best_start
            ax.semilogy(range(1, len(s["losses"]) + 1), s["losses"], "o-", ms=3,
                        color="C3" if chosen else "0.6", lw=2 if chosen else 0.8,
                        label=f"{s['start']} (chosen)" if chosen else None, zorder=3 if chosen else 1)
    ax.set_xlabel("L-BFGS step")
    ax.set_ylabel("loss")
    ax.set_title(f"hand press, {result.problem.config.controller}: {len(result.starts)} starts")
    if result.starts[result.best_start]["losses"]:  # the chosen start trained: its curve is labelled
        ax.legend()
    save_figure(fig, path)


def parse_args(argv=None, prog: str = "python -m train hand-press") -> argparse.Namespace:
    d = HandTrainConfig()
    ap = argparse.ArgumentParser(prog=prog, description=__doc__.split("\n")[0].split(": ", 1)[1])
    ap.add_argument("--out", required=True, type=pathlib.Path, help="a new run folder")
    ap.add_argument("--controller", default=d.controller, choices=["spline", "ctrnn", "neural"])
    ap.add_argument("--starts", type=int, default=d.starts, help=f"starts trained together (default {d.starts})")
    ap.add_argument("--steps", type=int, default=d.steps, help=f"most L-BFGS steps a start (default {d.steps})")
    ap.add_argument("--seed", type=int, default=d.seed)
    ap.add_argument("--juncturae-n-m", type=float, default=d.juncturae_n_m,
                    help="the juncturae's stiffness between the EDs (N/m; default 0: none)")
    ap.add_argument("--still-deg", type=float, default=None, dest="neighbour_still_deg",
                    help="the neighbour's flexion joints within this many degrees of their start (default: not asked)")
    ap.add_argument("--reach", action="store_true", help="the index's key one key pitch sideways")
    ap.add_argument("--knots-per-s", type=float, default=d.knots_per_s)
    ap.add_argument("--devices", type=int, default=None)
    ap.add_argument("--cache-dir", default=d.cache_dir)
    ap.add_argument("--no-progress", dest="progress", action="store_false")
    return ap.parse_args(argv)


def main(argv=None, prog: str = "python -m train hand-press") -> int:
    args = parse_args(argv, prog)
    if args.out.exists():
        print(f"error: {args.out} exists; name a new run folder", file=sys.stderr)
        return 2
    config = HandTrainConfig(controller=args.controller, starts=args.starts, steps=args.steps, seed=args.seed,
                             juncturae_n_m=args.juncturae_n_m, neighbour_still_deg=args.neighbour_still_deg,
                             reach=args.reach, knots_per_s=args.knots_per_s, devices=args.devices,
                             cache_dir=args.cache_dir)
    try:
        config.validate()
    except ValueError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    from tqdm import tqdm

    bar = tqdm(total=config.steps, unit="it", dynamic_ncols=True, disable=not args.progress,
               desc=f"hand-press/{config.controller} x{config.starts}")

    def progress(step, steps, info):
        bar.n = step
        bar.set_postfix(loss=f"{info['loss']:.3e}", met=info["met"], refresh=True)

    result = train_hand(config, progress_fn=progress)
    bar.close()
    metrics = write_run(args.out, result, command_line("train hand-press", argv))
    a = result.assessment
    first = result.starts[result.best_start]["initial"]
    print(f"start {result.best_start} ({result.starts[result.best_start]['start']}): key "
          f"{first['presser_max_depth_mm']:.2f} mm -> {a.presser_max_depth_mm:.2f} mm, held {a.held_s:.3f} s, "
          f"neighbour {a.neighbour_max_depth_mm:.2f} mm {a.neighbour_max_joint_deg:.2f} deg: "
          f"{'met' if a.met else 'not met'} in {result.wall_s:.1f} s ({result.compile_s:.1f} s the first call)")
    if "evidence" in metrics:
        print(f"evidence: {args.out / 'evidence'} ({metrics['evidence']['verdict']})")
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
