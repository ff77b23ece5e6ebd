"""The ``policy`` command: ``python -m train policy --out DIR [options]`` trains one policy
(:func:`mjx_finger.policy.training.train_policy`); ``--recipe NAME`` runs a fixed chain of
trainings (:mod:`mjx_finger.policy.recipe`)."""

from __future__ import annotations

import dataclasses

from mjx_finger.policy.training import PolicyConfig, PolicyTrainingError, train_policy
from mjx_finger.sim.rollout import GRADIENTS


def _main_recipe(args, argv: list[str], fields: set, prog: str) -> int:
    """``policy --recipe NAME``: :func:`mjx_finger.policy.recipe.run_recipe`."""
    import sys

    from mjx_finger.io_utils import DEFAULT_CACHE_DIR
    from mjx_finger.policy.recipe import RECIPES, run_recipe

    if args.recipe not in RECIPES:
        print(f"error: unknown --recipe {args.recipe!r}; choose one of {', '.join(RECIPES)}", file=sys.stderr)
        return 2
    flags = {a.split("=", 1)[0] for a in argv if a.startswith("--")}
    clash = sorted(f for f in flags if f[2:].replace("-", "_") in fields | {"resume", "finish_at_time_budget",
                                                                             "stop_after_steps"})
    if clash:
        print(f"error: --recipe sets every training option of its stages; drop {', '.join(clash)} "
              "(the same command, run again, continues)", file=sys.stderr)
        return 2
    cache_dir = str(DEFAULT_CACHE_DIR) if args.cache_dir is None else args.cache_dir
    try:
        result = run_recipe(RECIPES[args.recipe], args.out, cache_dir=cache_dir, time_budget_s=args.time_budget_s,
                            progress=not args.quiet, command=" ".join([prog, *argv]))
    except (PolicyTrainingError, ValueError) as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    if not result["done"]:
        where = "" if result["at_step"] is None else f" at {result.get('phase')} step {result['at_step']}"
        print(f"stopped at the time budget in stage {result['stage']} ({result['name']}){where}; "
              f"run the same command again to continue")
        return 0
    final = result["report"]["final"]
    h = final["heldout"]
    print(f"recipe {args.recipe}: {len(result['report']['stages'])} stages; held-out fingertip RMSE (seed "
          f"{final['test_seed']}): median {h['median_mm']:.2f} mm, 90th percentile {h['p90_mm']:.2f} mm, worst "
          f"{h['worst_mm']:.2f} mm; thesis tasks (mm): "
          + ", ".join(f"{k} {v:.2f}" for k, v in final["thesis_tasks_rmse_mm"].items()))
    print(f"the policy in {args.out}/policy (params sha256 {result['report']['params_sha256'][:12]}...), "
          f"the stages' figures in {args.out}/recipe.json")
    return 0


def main_policy(argv=None, prog: str = "python -m train policy") -> int:
    """The ``policy`` command."""
    import argparse
    import sys

    ap = argparse.ArgumentParser(prog=prog, description="Train the closed-loop tracking policy on random "
                                 "movements of the model (behaviour cloning, then analytic policy gradients "
                                 "through MJX); evaluate it on held-out movements and the thesis' tasks.")
    ap.add_argument("--out", required=True, help="run folder (metrics.json, plots, checkpoint, policy/)")
    ap.add_argument("--resume", action="store_true", help="continue from DIR's checkpoint")
    defaults = PolicyConfig(out="")
    helps = {
        "n_train": "training movements", "n_test": "held-out movements (their own seed, never trained on)",
        "seed": "seed of the movements, windows and initialisation", "hidden": "recurrent units",
        "bc_steps": "behaviour-cloning Adam steps (0: none)", "bc_batch": "windows per cloning batch",
        "steps": "policy-gradient Adam steps", "batch": "closed-loop windows per policy-gradient batch",
        "window_steps": "window length (control steps)", "checkpoint_every": "policy-gradient steps between checkpoints",
        "devices": "split each batch over this many devices", "bc_lr": "cloning peak learning rate",
        "lr": "policy-gradient peak learning rate", "effort_weight": "weight of the mean squared tension (per 40 N)",
        "posture_fraction": "share of posture-seeking movements (docs/policy.md; 0: random tensions only)",
        "common_scale_fraction": "share of windows whose joints (and phalanges) share one randomisation factor",
        "finish_at_step": "end the policy-gradient phase at this step, the schedule still that of --steps (0: at --steps)",
    }
    for name in ("n_train", "n_test", "seed", "hidden", "bc_steps", "bc_batch", "steps", "batch", "window_steps",
                 "checkpoint_every", "devices", "finish_at_step"):
        shown = 1 if getattr(defaults, name) is None else getattr(defaults, name)  # devices None = one
        ap.add_argument(f"--{name.replace('_', '-')}", type=int, default=getattr(defaults, name),
                        help=f"{helps[name]} (default {shown})")
    for name in ("bc_lr", "lr", "effort_weight", "posture_fraction", "common_scale_fraction"):
        ap.add_argument(f"--{name.replace('_', '-')}", type=float, default=getattr(defaults, name),
                        help=f"{helps[name]} (default {getattr(defaults, name)})")
    for name, what in (("damping_scale", "joint damping, per joint"),
                       ("mass_scale", "phalanx masses, per phalanx")):
        lo, hi = getattr(defaults, name)
        ap.add_argument(f"--{name.replace('_', '-')}", type=float, nargs=2, metavar=("LOW", "HIGH"),
                        default=(lo, hi), help=f"domain randomisation: each window's {what}, "
                        f"scaled by a factor uniform in [LOW, HIGH] (default {lo} {hi})")
    ap.add_argument("--gradient", default=defaults.gradient, choices=list(GRADIENTS),
                    help="the closed-loop gradient rule: jacobian (default), inline (half the compile, "
                         "twice the run time) or reverse")
    ap.add_argument("--time-budget", type=float, dest="time_budget_s",
                    help="stop after this many seconds with a checkpoint (continue with --resume)")
    ap.add_argument("--finish-at-time-budget", action="store_true",
                    help="when --time-budget runs out in the policy-gradient phase, write and evaluate the policy "
                         "reached so far (instead of stopping with a checkpoint to --resume)")
    ap.add_argument("--stop-after-steps", type=int, metavar="N",
                    help="stop with a checkpoint once the policy-gradient phase reaches step N (continue with --resume)")
    ap.add_argument("--init-policy", default="", metavar="DIR",
                    help="start from this policy folder's parameters (e.g. models/policy; with --bc-steps 0 the "
                         "run continues training it) instead of a random initialisation")
    ap.add_argument("--cache-dir", default=None, help="JAX compilation cache (default: the trainer's)")
    ap.add_argument("--quiet", action="store_true")
    ap.add_argument("--recipe", default=None, metavar="NAME",
                    help="run a fixed chain of trainings instead (mjx_finger.policy.recipe; 'shipped': the one "
                         "that made models/policy, about an hour on one GPU); run the same command again to "
                         "continue after --time-budget; its stages set every other option")
    from mjx_finger import distributed

    distributed.add_arguments(ap)
    argv = list(sys.argv[1:] if argv is None else argv)
    args = ap.parse_args(argv)
    from mjx_finger.io_utils import DEFAULT_CACHE_DIR

    try:
        cluster = distributed.config_from_args(args)
    except distributed.DistributedError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    if cluster.local_processes:
        from mjx_finger.local_cluster import run_local

        return run_local("policy", argv, cluster.local_processes)
    fields = {f.name for f in dataclasses.fields(PolicyConfig)} - {"cache_dir", "out"}
    if args.recipe is not None:
        return _main_recipe(args, argv, fields, prog)
    given = {k: tuple(v) if isinstance(v, list) else v for k, v in vars(args).items() if k in fields}  # nargs: lists
    try:
        with distributed.session(cluster) as run:
            out = run.output_folder(args.out)  # process 0: --out; the others: a scratch folder
            if args.resume:
                run.mirror_from_writer(args.out, out)
            config = PolicyConfig(**given, out=out,
                                  cache_dir=str(DEFAULT_CACHE_DIR) if args.cache_dir is None else args.cache_dir)
            metrics = train_policy(config, resume=args.resume, progress=not args.quiet and distributed.is_writer(),
                                   time_budget_s=args.time_budget_s, finish_at_budget=args.finish_at_time_budget,
                                   stop_after_steps=args.stop_after_steps)
    except (PolicyTrainingError, ValueError, distributed.DistributedError) as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    if "process_id" in metrics:  # one of several processes, not process 0: process 0 reports
        return 0
    if "interrupted_at_step" in metrics:
        print(f"stopped at the time budget or --stop-after-steps ({metrics['phase']} phase, step "
              f"{metrics['interrupted_at_step']}): checkpoint in {config.out}; continue with --resume")
        return 0
    h = metrics["heldout"]
    if metrics["apg_losses"]:
        print("policy-gradient losses: " + " ".join(f"{v:.17g}" for v in metrics["apg_losses"]))
    print(f"held-out fingertip RMSE: median {h['median_mm']:.2f} mm, 90th percentile {h['p90_mm']:.2f} mm, "
          f"worst {h['worst_mm']:.2f} mm; thesis tasks (mm): "
          + ", ".join(f"{k} {v:.2f}" for k, v in metrics["thesis_tasks_rmse_mm"].items()))
    print(f"results in {config.out}: metrics.json, loss.png, heldout_rmse.png, policy/")
    return 0

