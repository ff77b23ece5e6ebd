"""python -m train <task> [options] --out DIR : train tendon forces for a movement."""

from __future__ import annotations

import argparse
import sys

from mjx_finger.tasks.thesis import TASKS


def parse_args(argv=None, prog: str = "python -m train"):
    from mjx_finger.io_utils import DEFAULT_CACHE_DIR

    ap = argparse.ArgumentParser(prog=prog, description=__doc__.split(":")[1].strip())
    ap.add_argument("task", help=f"one of {', '.join(TASKS)} (or the commands 'policy' and 'track': "
                                 "python -m train policy --help)")
    ap.add_argument("--out", required=True, help="run folder (results, checkpoint)")
    ap.add_argument("--reference", help="reference file for task 'custom' (CSV/NPZ: time,x,z or time,mcp,pip,dip)")
    ap.add_argument("--loss", help="loss spec, e.g. tip, tip_l4, angles, positions, 'tip+0.01*joint_angles', 'tip+0.1*hyperextension' (default: the task's)")
    ap.add_argument("--controller", default="spline", choices=["spline", "ctrnn", "neural"],
                    help="spline: smooth force profile; ctrnn: the thesis' 4-neuron CTRNN; neural: ours, a "
                         "16-neuron phase-driven CTRNN with a two-layer read-out (docs/controllers.md)")
    ap.add_argument("--steps", type=int, help="maximum optimiser steps (default 100, keystroke 30)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--optimizer", default="lbfgs", choices=["lbfgs", "adam"],
                    help="lbfgs (default; L-BFGS, host-side line search around one compiled gradient) or adam (optax, clipping + cosine schedule)")
    ap.add_argument("--linesearch", choices=["zoom", "backtracking"],
                    help="L-BFGS line search (default: zoom)")
    ap.add_argument("--linesearch-steps", type=int, default=20, help="most trials per line search (default 20)")
    ap.add_argument("--lr", type=float, help="adam's peak learning rate (default 0.1 spline, 0.05 ctrnn, 0.01 neural)")
    ap.add_argument("--dt", type=float, default=None, dest="dt_s",
                    help="control/simulation step in s (default: 0.001, keystroke 0.002)")
    ap.add_argument("--no-refsafe", dest="refsafe", action="store_false",
                    help="keep the joint limits' MJCF stiffness at steps over 1 ms (MuJoCo's refsafe clamp off; "
                         "a 2 ms grasp is then 0.37 mm RMSE off a 0.1 ms run instead of 1.45 mm)")
    ap.add_argument("--knots-per-s", type=float, help="spline knots per second (default 40, keystroke 100)")
    ap.add_argument("--init", default=None, choices=["inverse", "default", "constant"],
                    help="start: inverse (the inverse-dynamics forces: the spline fitted to them, a network "
                         "pretrained on them; the spline's default), default (the controller's own: the thesis' "
                         "all-ones CTRNN, a random neural network from --seed; the networks' default) or "
                         "constant (the spline at 2 N)")
    ap.add_argument("--seeds", type=int, default=None,
                    help="multi-start: train K starts together as one batch (jax.vmap; the controller's default "
                         "start and K-1 random ones drawn from --seed) and keep the best (default: the task's "
                         "recipe, mjx_finger/train/recipes.py, else 1: one run)")
    ap.add_argument("--devices", type=int, default=None,
                    help="with --seeds: split the starts over this many devices (default: all JAX sees)")
    ap.add_argument("--time-budget", type=float, default=None, dest="time_budget_s",
                    help="with --seeds: no start begins a new step after this many seconds (compilation "
                         "included); the run then ends normally with what each start reached")
    ap.add_argument("--curriculum-stages", type=int, default=1,
                    help="horizon curriculum stages (default 1 = score the whole run from the start)")
    ap.add_argument("--tol", type=float, default=5e-5,
                    help="stop once the loss is <= TOL (loss units; default 5e-5 = 0.05 mm for 'tip'; 0 = never)")
    ap.add_argument("--stall-rtol", type=float,
                    help="stop once the loss improved by less than this fraction over 5 steps "
                         "(default 0 = never, keystroke 1e-3)")
    ap.add_argument("--checkpoint-every", type=int, default=25)
    key = ap.add_mutually_exclusive_group()
    key.add_argument("--key", dest="piano_key", action="store_const", const=True,
                     help="put the piano key in the model (default: only for keystroke)")
    key.add_argument("--no-key", dest="piano_key", action="store_const", const=False,
                     help="no piano key (keystroke: the same fingertip path, unloaded)")
    reflex = ap.add_mutually_exclusive_group()
    reflex.add_argument("--reflex", dest="reflex", action="store_const", const=True,
                        help="close the loop with the stretch reflex around the target (default: keystroke only)")
    reflex.add_argument("--no-reflex", dest="reflex", action="store_const", const=False,
                        help="open loop: the controller's forces only")
    ap.add_argument("--gradient", default="jacobian", choices=["jacobian", "inline", "reverse", "remat"],
                    help="how the rollout is differentiated: jacobian (per-step Jacobians for all steps "
                         "after the rollout + adjoint; default, the fastest to run), inline (the same, each "
                         "step's Jacobians inside the rollout: about half the compile time, twice the run "
                         "time; for short runs), reverse (JAX reverse mode) or remat (reverse mode recomputing "
                         "each step: the fastest for batches of 10^4 and more on a GPU); the same gradient")
    ap.add_argument("--spatial-tendons", dest="fixed_tendons", action="store_false",
                    help="simulate every tendon as a spatial (wrapping) tendon; default: the pulley-routed "
                         "FS, IO, FP as equivalent fixed tendons (the same finger, a cheaper step)")
    ap.add_argument("--damping-scale", type=float, default=1.0,
                    help="train on a changed finger: every joint's damping times this factor (default 1)")
    ap.add_argument("--mass-scale", type=float, default=1.0,
                    help="train on a changed finger: every phalanx's mass and inertia times this factor (default 1)")
    ap.add_argument("--no-video", action="store_true",
                    help="skip the video. Without it a failed render (no GL backend, ...) is a failure: every "
                         "other result is still written, metrics.json says video: 'failed: <reason>', and the "
                         "exit code is 3")
    ap.add_argument("--resume", action="store_true", help="continue from DIR/checkpoint.npz + checkpoint.json (arrays and JSON: "
                         "nothing in them runs on load); an older version's checkpoint.pkl is refused, unopened")
    ap.add_argument("--cache-dir", default=str(DEFAULT_CACHE_DIR),
                    help="JAX compilation cache folder ('' disables; default %(default)s)")
    ap.add_argument("--quiet", action="store_true", help="no progress bar")
    return ap.parse_args(argv)


def main(argv=None, prog: str = "python -m train") -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    args = parse_args(argv, prog)
    from mjx_finger.model.spec_edit import ModelError
    from mjx_finger.tasks.thesis import TaskError
    from mjx_finger.train.problem import TrainConfig, TrainingError
    from mjx_finger.train.run_folder import train_to_folder as train
    from mjx_finger.train.multistart import train_multistart

    from mjx_finger.train.recipes import apply_recipe

    # (a resumed run continues what it was started with: no recipe)
    chosen, note = apply_recipe(args.task, args.controller, seeds=args.seeds, steps=args.steps,
                                time_budget_s=args.time_budget_s, loss=args.loss, recipe=not args.resume)
    if note is not None:
        print(note)
    config = TrainConfig(task=args.task, out=args.out, controller=args.controller, loss=chosen["loss"],
                         steps=chosen["steps"], seed=args.seed, optimizer=args.optimizer, lr=args.lr, dt_s=args.dt_s,
                         refsafe=args.refsafe, knots_per_s=args.knots_per_s, reference=args.reference,
                         curriculum_stages=args.curriculum_stages, init=args.init, tol=args.tol,
                         checkpoint_every=args.checkpoint_every, video=not args.no_video,
                         cache_dir=args.cache_dir, piano_key=args.piano_key,
                         reflex=args.reflex, linesearch=args.linesearch,
                         linesearch_steps=args.linesearch_steps, stall_rtol=args.stall_rtol,
                         gradient=args.gradient, fixed_tendons=args.fixed_tendons,
                         damping_scale=args.damping_scale, mass_scale=args.mass_scale)
    try:
        if chosen["seeds"] != 1 or args.devices is not None or chosen["time_budget_s"] is not None:
            if args.resume:
                raise ValueError("--resume continues a single run; a multi-start run (--seeds) starts afresh")
            metrics = train_multistart(config, n_starts=chosen["seeds"], n_devices=args.devices,
                                       progress=not args.quiet, time_budget_s=chosen["time_budget_s"])
        else:
            metrics = train(config, resume=args.resume, progress=not args.quiet)
    except (TaskError, ModelError, TrainingError, ValueError) as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    if "interrupted_at_step" in metrics:
        return 130
    keys = ("fingertip_rmse_m", "angle_rmse_rad", "key_depth_max_m", "time_to_full_press_s", "peak_key_force_n",
            "fs_share_pressed", "fs_share_not_pressed", "wall_s", "compile_s", "s_per_step")
    print(" ".join(f"{k}={metrics[k]:.4g}" for k in keys if metrics.get(k) is not None))
    print(f"results in {args.out}: metrics.json, params.npz, {', '.join(metrics['files'])}")
    from mjx_finger.train.run_folder import VIDEO_FAILED_EXIT_CODE, video_failed

    if video_failed(metrics):
        print(f"error: the video was not written ({metrics['video']}); every other result is in {args.out}. "
              "Pass --no-video to train without one (python -m mjx_finger.viz.render draws it later "
              "from trajectory.npz)", file=sys.stderr)
        return VIDEO_FAILED_EXIT_CODE
    return 0


if __name__ == "__main__":
    sys.exit(main())
