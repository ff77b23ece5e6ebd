"""python -m train.study STUDY_FILE --task keystroke --out DIR : what-if tendon surgery.

For each variant of a study file (a tendon cut, a smaller pulley, two tendons coupled,
a weaker muscle, ...; ``mjx_finger.model.surgery_ops`` lists the operations) the task is
retrained from the same start (the intact finger's movement is the target of every
variant), then the study reports whether the modified finger still does it and
which tendons do the work:

* ``DIR/<variant>/``: each variant's training run (metrics.json, plots, video with ``--video``);
* ``DIR/study.md`` and ``DIR/study.csv``: one row per variant: success (the key reached
  its full stroke), key depth, final loss, peak force and force share per tendon
  while the key is pressed, the static key-force bound (``mjx_finger.surgery.bound``: the
  largest key force the tendons can hold at the bottom of the stroke, in the intact
  pressed posture and in the best pressing posture) and the verdict it gives: presses
  (training reached the full press), cannot (the best bound is below the key's 10 N),
  not found (the bound allows it, training did not get there), with a line explained by
  those numbers;
* ``DIR/study.json``: every number, the groups that were batched, the wall time;
* ``DIR/force_shares.png``: each tendon's share of the total tendon force while the key
  is pressed, one stacked bar per variant.

Variants whose compiled models have the same structure (same sizes, different
numbers: ``cut``, ``scale_arm``, ``weaken``, ``joint``) share one compilation: their
differing ``mjx.Model`` fields are arguments of the jitted optimiser step, which is
either ``jax.vmap``-ed over them (``--vmap``, default on GPU/TPU) or called variant by
variant (``--no-vmap``, default on the CPU, where the vmapped line search was slower).
The others (``couple`` adds a constraint row, ``cut_t_strings`` shortens the ED's path)
train one by one through ``train.loop.train``.  ``--sequential`` trains every variant
alone (the baseline).

Study file (JSON; YAML too if PyYAML is installed)::

    {"name": "keystroke surgery",
     "variants": [{"name": "intact", "surgery": []},
                  {"name": "FS cut", "surgery": [{"op": "cut", "tendon": "FS"}]},
                  {"name": "FP-FS coupled",
                   "surgery": [{"op": "couple", "tendons": ["FP", "FS"], "at_deg": "start"}]}]}

``"at_deg": "start"`` in a ``couple`` stands for the task's starting posture (the
adhesion formed in the posture the movement starts from).  Optional top-level keys:
``task``, ``steps`` and ``dt_s`` (the command line wins).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import pathlib
import re
import sys
import time

import numpy as np

from mjx_finger.io_utils import write_json
from mjx_finger.model.spec_edit import ModelError
from mjx_finger.store import checkpoints as ckpt
from mjx_finger.surgery.batch_training import StudyInterrupted, group_variants, train_batched
from mjx_finger.surgery.report import max_forces_n, plot_force_shares, summarise, verdict, write_table

DEFAULT_STEPS = 5
"""Optimiser steps per variant for a study (the keystroke's own default is 30): the
8-variant example study must fit 15 minutes on a 2-core CPU; see docs/surgery.md."""

DEFAULT_LINESEARCH_STEPS = 8
"""Most trial steps per L-BFGS line search in a study (the trainer's default is 20).
From the inverse-dynamics start most variants' line searches find little to improve,
and a failing search costs one rollout + gradient per trial: in the example study
(``runs/surgery_v2``, 20 trials) 4 of 6 variants of the shared group ended within
0.3% of their start while each variant-step cost about 19 s.  See docs/surgery.md."""

STUDY_FILES = ("metrics.json", "config.json")


class StudyError(ValueError):
    """A malformed study file; the message names the problem."""


# --- the study file ----------------------------------------------------------------------


def slug(name: str) -> str:
    """A folder name for a variant: lower case, ``[a-z0-9_-]`` only."""
    s = re.sub(r"[^a-z0-9]+", "_", name.lower()).strip("_")
    return s or "variant"


def load_study(path) -> dict:
    """Read and check a study file; return ``{"name", "variants": [{"name", "slug", "surgery"}], ...}``."""
    from mjx_finger.model import surgery_ops as surgery

    path = pathlib.Path(path)
    if not path.exists():
        raise FileNotFoundError(f"study file not found: {path}")
    if not path.is_file():
        raise StudyError(f"{path} is not a file; a study is a JSON (or YAML) file {{name, variants: [...]}}")
    try:
        text = path.read_text()
    except UnicodeDecodeError as err:
        raise StudyError(f"{path}: not a text file ({err}); a study is JSON (or YAML)") from None
    if path.suffix.lower() in (".yaml", ".yml"):
        try:
            import yaml
        except ImportError:
            raise StudyError(f"{path}: YAML study files need PyYAML, which is not installed; "
                             "write the study as JSON") from None
        try:
            data = yaml.safe_load(text)
        except yaml.YAMLError as err:
            raise StudyError(f"{path}: not valid YAML: {' '.join(str(err).split())}") from None
    else:
        try:
            data = json.loads(text)
        except json.JSONDecodeError as err:
            raise StudyError(f"{path}: not valid JSON: {err}") from None
    if not isinstance(data, dict):
        raise StudyError(f"{path}: a study is an object with 'name' and 'variants', got {type(data).__name__}")
    unknown = [k for k in data if k not in ("name", "description", "task", "steps", "dt_s", "variants")]
    if unknown:
        raise StudyError(f"{path}: unknown key(s) {unknown}; valid: name, description, task, steps, dt_s, variants")
    variants = data.get("variants")
    if not isinstance(variants, list) or not variants:
        raise StudyError(f"{path}: 'variants' must be a non-empty list of {{'name': ..., 'surgery': [...]}}")
    out, slugs = [], set()
    for i, v in enumerate(variants):
        if not isinstance(v, dict) or not isinstance(v.get("name"), str) or not v["name"].strip():
            raise StudyError(f"{path}: variants[{i}] needs a 'name' (a non-empty string), got {v!r}")
        bad = [k for k in v if k not in ("name", "surgery", "note")]
        if bad:
            raise StudyError(f"{path}: variants[{i}] ({v['name']}): unknown key(s) {bad}; valid: name, surgery, note")
        mods = v.get("surgery", [])
        if not isinstance(mods, list):
            raise StudyError(f"{path}: variant {v['name']!r}: 'surgery' must be a list of operations, got {mods!r}")
        resolved = [dict(m) if isinstance(m, dict) else m for m in mods]
        # "at_deg": "start" is resolved later (it needs the task); check the rest now
        probe = [{**m, "at_deg": [0, 0, 0]} if isinstance(m, dict) and m.get("at_deg") == "start" else m
                 for m in resolved]
        try:
            surgery.validate(probe)
        except ModelError as err:
            raise StudyError(f"{path}: variant {v['name']!r}: {err}") from None
        s = slug(v["name"])
        if s in slugs:
            raise StudyError(f"{path}: two variants share the folder name {s!r}; give them distinct names")
        slugs.add(s)
        out.append({"name": v["name"], "slug": s, "surgery": resolved, "note": v.get("note")})
    return {"name": data.get("name", path.stem), "description": data.get("description"), "task": data.get("task"),
            "steps": data.get("steps"), "dt_s": data.get("dt_s"), "variants": out, "file": str(path)}


def resolve_start_postures(variants: list[dict], task: str, dt_s: float | None) -> None:
    """Replace ``"at_deg": "start"`` by the task's first posture (degrees), in place."""
    if not any(m.get("at_deg") == "start" for v in variants for m in v["surgery"]):
        return
    from mjx_finger.model.finger import load_model
    from mjx_finger.tasks.thesis import default_dt_s, make_task, uses_piano_key

    dt = dt_s if dt_s is not None else default_dt_s(task)
    intact = load_model(timestep_s=dt, piano_key=uses_piano_key(task))
    target = make_task(task, dt_s=dt, model=intact).target
    if target.q_rad is None:
        raise StudyError(f"'at_deg': 'start' needs a task with joint angles; task {task!r} has none")
    start = [round(float(a), 4) for a in np.rad2deg(np.asarray(target.q_rad)[0])]
    for v in variants:
        for m in v["surgery"]:
            if m.get("at_deg") == "start":
                m["at_deg"] = start


# --- batched training ------------------------------------------------------------------------




# --- the runner ------------------------------------------------------------------------------------
def _reusable(run: pathlib.Path, config) -> dict | None:
    """A finished run folder written by the same configuration (its metrics), else None."""
    try:
        metrics = json.loads((run / "metrics.json").read_text())
        saved = json.loads((run / "config.json").read_text())
    except (FileNotFoundError, json.JSONDecodeError):
        return None
    want = json.loads(json.dumps(dataclasses.asdict(config)))
    ignore = ("video", "cache_dir", "checkpoint_every", "out")  # (a moved folder is the same run)
    same = all(saved.get(k) == v for k, v in want.items() if k not in ignore and v is not None)
    return metrics if same else None


def run_study(study: dict, out, *, task: str = "keystroke", steps: int | None = None, dt_s: float | None = None,
              video: bool = False, progress: bool = True, sequential: bool = False, reuse: bool = False,
              cache_dir: str | None = None, optimizer: str = "lbfgs", vmap: bool | None = None,
              resume: bool = False, checkpoint_every: int | None = None,
              linesearch_steps: int | None = None, fixed_tendons: bool = True,
              devices: int | None = None, gradient: str = "jacobian") -> dict:
    """Train every variant of ``study`` (from :func:`load_study`), write the tables and the
    chart into ``out``; return the ``study.json`` content.  ``fixed_tendons``, ``gradient``:
    as in ``train.loop.TrainConfig`` (each variant's constant-arm tendons as fixed tendons;
    the gradient rule, ``sim.GRADIENTS``).
    ``devices``: split each vmapped batch of variants over this many devices
    (``mjx_finger.sim.parallel``'s mesh; None or 1: one device); implies ``vmap``.

    SIGINT/SIGTERM saves the running variant (or batch of variants) and raises
    :class:`StudyInterrupted`; ``resume=True`` then reuses the finished variants and
    continues the interrupted ones from their checkpoints, to the same numbers as an
    uninterrupted study.
    """
    from mjx_finger.train import loop
    from mjx_finger import io_utils
    from mjx_finger.train import problem
    from mjx_finger.train import run_folder
    import jax

    out = pathlib.Path(out)
    t0 = time.perf_counter()
    if devices is not None and devices > 1:
        if sequential or vmap is False:
            raise ValueError(f"devices={devices} splits the vmapped batch of variants over devices; "
                             "it cannot be combined with --sequential or --no-vmap")
        vmap = True
    if vmap is None:  # see docs/surgery.md: on a CPU the vmapped line search waits for its slowest lane
        vmap = jax.default_backend() != "cpu"
    steps = steps if steps is not None else study.get("steps") or DEFAULT_STEPS
    dt_s = dt_s if dt_s is not None else study.get("dt_s")
    extra = {} if cache_dir is None else {"cache_dir": cache_dir}
    extra["linesearch_steps"] = (linesearch_steps if linesearch_steps is not None
                                 else study.get("linesearch_steps") or DEFAULT_LINESEARCH_STEPS)
    if checkpoint_every is not None:
        extra["checkpoint_every"] = checkpoint_every
    extra["fixed_tendons"] = fixed_tendons
    extra["gradient"] = gradient
    options = dict(task=task, steps=steps, dt_s=dt_s, video=video, optimizer=optimizer, **extra)
    problem.TrainConfig(out=str(out), **options).validate()  # bad options fail before anything is done or written
    out.mkdir(parents=True, exist_ok=True)
    variants = [dict(v, surgery=[dict(m) for m in v["surgery"]]) for v in study["variants"]]
    resolve_start_postures(variants, task, dt_s)
    reuse = reuse or resume
    configs = [problem.TrainConfig(out=str(out / v["slug"]), surgery=tuple(v["surgery"]), **options) for v in variants]
    metrics: list[dict | None] = [None] * len(variants)
    if reuse:
        for i, c in enumerate(configs):
            metrics[i] = _reusable(pathlib.Path(c.out), problem.build(c).config)
            if metrics[i] is not None and progress:
                print(f"reusing {c.out}")
    todo = [i for i in range(len(variants)) if metrics[i] is None]
    if sequential:
        groups = [[i] for i in todo]
    else:
        io_utils.enable_compilation_cache(configs[0].cache_dir)
        built = dict(zip(todo, (problem.build(configs[i]) for i in todo)))
        groups = [[todo[k] for k in g] for g in group_variants([built[i] for i in todo])]
    for g in groups:
        names = ", ".join(variants[i]["name"] for i in g)
        if progress:
            how = ("together (vmap)" if vmap else "with one shared compiled step") if len(g) > 1 else "alone"
            print(f"training {how}: {names}", flush=True)
        if len(g) > 1:
            batch = train_batched([configs[i] for i in g], progress=progress, label=f"{len(g)} variants",
                                  setups=[built[i] for i in g], vmap=vmap, checkpoint_dir=out, resume=resume,
                                  devices=devices)
            for i, m in zip(g, batch):
                metrics[i] = m
        else:
            i = g[0]
            run_dir = pathlib.Path(configs[i].out)  # (an older version's .pkl: train refuses it)
            started = resume and (ckpt.exists(run_dir, loop.CHECKPOINT) or (run_dir / f"{loop.CHECKPOINT}.pkl").exists())
            m = run_folder.train_to_folder(configs[i], resume=started, progress=progress)
            if "interrupted_at_step" in m:
                raise StudyInterrupted(f"variant {variants[i]['name']!r} interrupted after step "
                                       f"{m['interrupted_at_step']}; its checkpoint is in {configs[i].out}")
            metrics[i] = m
    dt_used = json.loads((pathlib.Path(configs[0].out) / "config.json").read_text())["dt_s"]
    rows = [summarise(v, m, max_forces_n(v["surgery"], dt_used, task), pathlib.Path(c.out))
            for v, m, c in zip(variants, metrics, configs)]
    from mjx_finger.tasks.thesis import uses_piano_key

    if uses_piano_key(task):  # the static bound: "cannot" only when no posture can hold the key down
        from mjx_finger.surgery.bound import evidence_verdict, variant_bounds

        for v, r in zip(variants, rows):
            r.update(variant_bounds(v["surgery"], dt_s=dt_used))
            r["evidence"] = evidence_verdict(r["success"], r["key_bound_best_n"], r["key_needed_n"])
    ref = next((r for r in rows if not r["surgery"]), None)
    for r in rows:
        r["verdict"] = verdict(r, ref)
    wall_s = time.perf_counter() - t0
    together = [g for g in groups if len(g) > 1]
    alone = [g[0] for g in groups if len(g) == 1]
    how = "batched (vmap)" if vmap else "shared compiled step, variant by variant"
    parts = [f"{how}: " + " | ".join("+".join(variants[i]["name"] for i in g) for g in together)] if together else []
    if alone:
        parts.append(("sequential: " if not together else "alone: ") + ", ".join(variants[i]["name"] for i in alone))
    reused = [v["name"] for i, v in enumerate(variants) if i not in todo]
    if reused:
        parts.append("reused from earlier runs: " + ", ".join(reused))
    mode = "; ".join(parts)
    result = {"name": study["name"], "description": study.get("description"), "study_file": study.get("file"),
              "task": task, "steps": steps, "linesearch_steps": configs[0].linesearch_steps, "dt_s": dt_used,
              "wall_s": round(wall_s, 1), "mode": mode,
              "groups": [[variants[i]["name"] for i in g] for g in groups],
              "full_press_fraction": (metrics[0] or {}).get("full_press_fraction", 0.95),
              "command": (" ".join(["python -m train.study", *sys.argv[1:]])
                          if sys.argv[0].endswith("study.py") else None),
              "variants": rows,
              # variants whose asked-for video failed (their other results are written): main exits 3
              "videos_failed": {v["name"]: m["video"] for v, m in zip(variants, metrics) if run_folder.video_failed(m)}}
    write_json(out / "study.json", result)
    write_table(rows, result, out)
    plot_force_shares(rows, out / "force_shares.png")
    return result


def main(argv=None, prog: str = "python -m train.study") -> int:
    from mjx_finger.tasks.thesis import TASKS
    from mjx_finger.train import loop
    from mjx_finger import io_utils
    from mjx_finger.train import problem
    from mjx_finger.train import run_folder
    ap = argparse.ArgumentParser(prog=prog, description=__doc__.split("\n")[0].split(": ", 1)[1])
    ap.add_argument("study_file", help="JSON (or YAML, with PyYAML) study file: {name, variants: [{name, surgery}]}")
    ap.add_argument("--mode", choices=["press", "like-before"], default="press",
                    help="press (default): can each variant press the key at all, in any posture? -- a verdict per "
                         "variant (presses / cannot / undecided) with replayable evidence; like-before: retrain each "
                         "variant toward the intact finger's movement (can it press *like before*?)")
    ap.add_argument("--no-video", dest="press_video", action="store_false",
                    help="press mode: no video per variant")
    ap.add_argument("--step-budget", type=int, default=None,
                    help="press mode: most simulated mj_step calls of search per variant, the same on any machine "
                         "(default: mjx_finger.surgery.search.SearchConfig's)")
    ap.add_argument("--key-contact", choices=["firm", "soft"], default="firm",
                    help="press mode: the pad's friction on the key: firm (default; MuJoCo's elliptic cone with "
                         "friction impedance x10, so a still pad holds by static friction as the bound assumes) or "
                         "soft (the finger model's pyramidal cone, under which a pad pushed sideways creeps)")
    ap.add_argument("--time-budget", type=float, default=None,
                    help="press mode: most seconds of search per variant, a cap for a slow machine (default: "
                         "mjx_finger.surgery.search.SearchConfig's)")
    ap.add_argument("--task", help=f"one of {', '.join(TASKS)} (default: the study's, else keystroke)")
    ap.add_argument("--out", required=True, help="output folder")
    ap.add_argument("--steps", type=int,
                    help=f"optimiser steps per variant (default: the study's, else {DEFAULT_STEPS})")
    ap.add_argument("--dt", type=float, dest="dt_s", help="control step (s; default: the task's, keystroke 0.002)")
    ap.add_argument("--optimizer", default="lbfgs", choices=["lbfgs", "adam"], help="the trainer's optimiser")
    ap.add_argument("--linesearch-steps", type=int, default=None,
                    help=f"most trials per L-BFGS line search (default: the study's, else {DEFAULT_LINESEARCH_STEPS})")
    ap.add_argument("--video", action="store_true",
                    help="render a video per variant; a failed render makes the exit code 3 (the other results "
                         "are written, the variant's metrics.json says video: 'failed: <reason>')")
    ap.add_argument("--spatial-tendons", dest="fixed_tendons", action="store_false",
                    help="every tendon spatial (default: constant-arm tendons as fixed tendons, the same finger)")
    ap.add_argument("--gradient", default="jacobian", choices=["jacobian", "inline", "reverse", "remat"],
                    help="the gradient rule (as python -m train's --gradient; inline: half the compile time, "
                         "twice the run time)")
    ap.add_argument("--sequential", action="store_true", help="train every variant alone (no vmap batching)")
    how = ap.add_mutually_exclusive_group()
    how.add_argument("--vmap", dest="vmap", action="store_const", const=True,
                     help="same-structure variants train as one jax.vmap-ed step (default on GPU/TPU)")
    how.add_argument("--no-vmap", dest="vmap", action="store_const", const=False,
                     help="same-structure variants share one compiled single-variant step, called variant by "
                          "variant (default on CPU: no variant waits for the slowest line search)")
    ap.add_argument("--devices", type=int, default=None,
                    help="split each vmapped batch of variants over this many devices (GPUs, or XLA:CPU "
                         "host devices with XLA_FLAGS=--xla_force_host_platform_device_count=N); implies --vmap")
    ap.add_argument("--reuse", action="store_true", help="reuse finished variant folders of the same configuration")
    ap.add_argument("--resume", action="store_true",
                    help="continue an interrupted study in --out: reuse finished variants, continue the others "
                         "from their checkpoints")
    ap.add_argument("--checkpoint-every", type=int, default=None,
                    help="optimiser steps between checkpoints (default: the trainer's 25; always on a signal)")
    ap.add_argument("--cache-dir", help="JAX compilation cache folder ('' disables; default: the trainer's)")
    ap.add_argument("--quiet", action="store_true", help="no progress bars")
    from mjx_finger import distributed

    distributed.add_arguments(ap)
    args = ap.parse_args(argv)
    args.argv = argv
    try:
        cluster = distributed.config_from_args(args)
    except distributed.DistributedError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    if (cluster.enabled or cluster.local_processes) and args.mode == "press":
        print("error: --mode press decides its variants with C MuJoCo on one host (one process per core); "
              "several processes (--coordinator, --local-processes) train with --mode like-before", file=sys.stderr)
        return 2
    if cluster.local_processes:
        from mjx_finger.local_cluster import run_local

        return run_local("study", list(sys.argv[1:] if argv is None else argv), cluster.local_processes)
    try:
        study = load_study(args.study_file)
    except (StudyError, FileNotFoundError) as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    if args.mode == "press":
        return _main_press(args, study)
    task = args.task or study.get("task") or "keystroke"
    if task not in TASKS:
        print(f"error: unknown task {task!r}; choose one of {', '.join(TASKS)}", file=sys.stderr)
        return 2
    try:
        with distributed.session(cluster) as run:
            out = run.output_folder(args.out)  # process 0: --out; the others: a scratch folder
            devices, vmap = args.devices, args.vmap
            if run.active:  # every variant batch split over all the processes' devices
                import jax

                if args.sequential or args.vmap is False:
                    raise ValueError("several processes split the vmapped batch of variants; leave out "
                                     "--sequential and --no-vmap")
                devices, vmap = len(jax.devices()), True
                if args.resume or args.reuse:
                    run.mirror_from_writer(args.out, out)
            result = run_study(study, out, task=task, steps=args.steps, dt_s=args.dt_s, video=args.video,
                               progress=not args.quiet and distributed.is_writer(), sequential=args.sequential,
                               reuse=args.reuse, cache_dir=args.cache_dir, optimizer=args.optimizer, vmap=vmap,
                               resume=args.resume, checkpoint_every=args.checkpoint_every,
                               linesearch_steps=args.linesearch_steps, fixed_tendons=args.fixed_tendons,
                               devices=devices, gradient=args.gradient)
            if not distributed.is_writer():
                return 0
    except StudyInterrupted as err:
        print(f"interrupted: {err}. Continue with the same command and --resume.", flush=True)
        return 130
    except (problem.TrainingError, ModelError, ValueError, distributed.DistributedError) as err:
        print(f"error: {err}", file=sys.stderr)  # ValueError: TrainConfig.validate's options
        return 2
    print((pathlib.Path(args.out) / "study.md").read_text())
    print(f"wall time {result['wall_s']:.0f} s; results in {args.out}: "
          "study.md, study.csv, study.json, force_shares.png")
    if result["videos_failed"]:
        print(f"error: video not written for {'; '.join(f'{k} ({v})' for k, v in result['videos_failed'].items())}; "
              "every other result is written. Leave out --video to run without videos", file=sys.stderr)
        return run_folder.VIDEO_FAILED_EXIT_CODE
    return 0


def _main_press(args, study: dict) -> int:
    from mjx_finger.surgery import search
    from mjx_finger.surgery.decide import PressStudyConfig, run_press_study

    if (args.task or study.get("task") or "keystroke") != "keystroke":
        print("error: --mode press decides the piano keystroke; use --mode like-before for other tasks",
              file=sys.stderr)
        return 2
    search_config = search.SearchConfig()
    if args.time_budget is not None:
        if not args.time_budget > 0:
            print(f"error: --time-budget must be > 0 s, got {args.time_budget}", file=sys.stderr)
            return 2
        search_config = dataclasses.replace(search_config, time_budget_s=args.time_budget)
    if args.step_budget is not None:
        if not args.step_budget > 0:
            print(f"error: --step-budget must be > 0 steps, got {args.step_budget}", file=sys.stderr)
            return 2
        search_config = dataclasses.replace(search_config, step_budget=args.step_budget)
    try:  # "at_deg": "start" is the keystroke's start posture, where every variant starts from
        resolve_start_postures(study["variants"], "keystroke", study.get("dt_s"))
    except (StudyError, ModelError) as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    config = PressStudyConfig(search_config=search_config, video=args.press_video, resume=args.resume,
                              key_contact=args.key_contact)
    say = None if args.quiet else (lambda s: print(s, flush=True))
    result = run_press_study(study, args.out, config, progress_fn=say,
                             command=" ".join(["python -m train.study", *(sys.argv[1:] if args.argv is None else args.argv)]))
    print((pathlib.Path(args.out) / "report.md").read_text())
    decided = sum(r["verdict"] != "undecided" for r in result["variants"])
    print(f"{decided} of {len(result['variants'])} variants decided in {result['wall_s']:.0f} s; results in "
          f"{args.out}: verdicts.json, report.md, force_shares.png, one folder per variant")
    return 0


if __name__ == "__main__":
    sys.exit(main())
