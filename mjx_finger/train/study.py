"""python -m train.study STUDY_FILE --task keystroke --out DIR : what-if tendon surgery.

For each variant of a study file (a tendon cut, a smaller pulley, two tendons coupled,
a weaker muscle, ...; ``mjx_finger.surgery`` lists the operations) the task is
retrained from the same start (the intact finger's movement is the target of every
variant), then the study reports whether the modified finger still does it and
which tendons do the work:

* ``DIR/<variant>/``: each variant's training run (metrics.json, plots, video with ``--video``);
* ``DIR/study.md`` and ``DIR/study.csv``: one row per variant: success (the key reached
  its full stroke), key depth, final loss, peak force and force share per tendon
  while the key is pressed, the static key-force bound (``mjx_finger.key_bound``: the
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
import csv
import dataclasses
import io
import json
import math
import pathlib
import re
import sys
import time

import numpy as np

from mjx_finger import constants as C
from mjx_finger.io_utils import atomic_path, write_json
from mjx_finger.model import ModelError
from mjx_finger.train import checkpoint as ckpt

DEFAULT_STEPS = 5
"""Optimiser steps per variant for a study (the keystroke's own default is 30): the
8-variant example study must fit 15 minutes on a 2-core CPU; see docs/surgery.md."""

DEFAULT_LINESEARCH_STEPS = 8
"""Most trial steps per L-BFGS line search in a study (the trainer's default is 20).
From the inverse-dynamics start most variants' line searches find little to improve,
and a failing search costs one rollout + gradient per trial: in the example study
(``runs/surgery_v2``, 20 trials) 4 of 6 variants of the shared group ended within
0.3% of their start while each variant-step cost about 19 s.  See docs/surgery.md."""

SATURATION_FRACTION = 0.97
"""A tendon counts as saturated when its peak tension reaches this fraction of its maximum."""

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
    from mjx_finger import surgery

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
    from mjx_finger.model import load_model
    from mjx_finger.tasks import default_dt_s, make_task, uses_piano_key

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

_HARMLESS_STATIC = ("geom_rbound_hfield",)
"""Static (non-array) ``mjx.Model`` fields that may differ inside a batch: MJX uses
``geom_rbound_hfield`` only for height-field collisions, which the finger has none of
(it differs when a pulley is resized)."""


def _normalised(mx, base):
    impl = mx._impl
    changes = {f: getattr(base._impl, f) for f in _HARMLESS_STATIC
               if hasattr(impl, f) and np.shape(getattr(impl, f)) == np.shape(getattr(base._impl, f))}
    return mx.replace(_impl=impl.replace(**changes)) if changes else mx


def structure_key(setup, base_mx):
    """What must be equal for two variants to share a compiled batched step."""
    import jax

    mx = _normalised(setup.mjx_model, base_mx)
    leaves, treedef = jax.tree_util.tree_flatten(mx)
    reflex = None if setup.reflex is None else [np.shape(x) for x in jax.tree_util.tree_leaves(setup.reflex)]
    return (treedef, tuple((np.shape(x), str(np.asarray(x).dtype)) for x in leaves), reflex)


def group_variants(setups) -> list[list[int]]:
    """Indices of variants grouped by compiled-model structure (order kept)."""
    if not setups:
        return []
    base = setups[0].mjx_model
    groups: list[tuple[object, list[int]]] = []
    for i, s in enumerate(setups):
        key = structure_key(s, base)
        for k, members in groups:
            if k == key:
                members.append(i)
                break
        else:
            groups.append((key, [i]))
    return [members for _, members in groups]


def _same_task(a, b) -> bool:
    import jax

    ta, tb = a.task.target, b.task.target
    same_target = all(np.array_equal(np.asarray(x), np.asarray(y))
                      for x, y in zip(jax.tree_util.tree_leaves(ta), jax.tree_util.tree_leaves(tb)))
    return (same_target and np.array_equal(np.asarray(a.task.qpos0), np.asarray(b.task.qpos0))
            and a.loss_spec == b.loss_spec and a.controller == b.controller
            and dataclasses.replace(a.config, out="", surgery=()) == dataclasses.replace(b.config, out="", surgery=()))


def make_batched_update(setups, vmap: bool = True):
    """One jitted optimiser step for a batch of same-structure variants.

    Returns ``(update, varying)``: ``update(params[B], opt_state[B], varying, reflex[B], weight[T],
    active=None) -> (params, opt_state, loss[B], grad_norm[B])``, with ``varying`` the stacked
    ``mjx.Model`` leaves that differ between the variants (everything else is the
    first variant's, a compile-time constant).

    ``vmap=True``: one ``jax.vmap``-ed step over the batch (every lane waits for the
    slowest line search).  ``vmap=False``: one jitted single-variant step, compiled once
    and called lane by lane (the model's differing fields are arguments, so it does not
    recompile); lanes not ``active`` are skipped.
    """
    import jax
    import jax.numpy as jnp
    import optax

    from mjx_finger.sim import jacobian_chunk_for_batch, rollout

    from mjx_finger.train.loop import trace_description
    from mjx_finger.train.traced import LazyCachedJit

    s0 = setups[0]
    for s in setups[1:]:
        if not _same_task(s0, s):
            raise ValueError("batched variants must share the task, target, controller and options")
    base = s0.mjx_model
    base_leaves, treedef = jax.tree_util.tree_flatten(base)
    all_leaves = [jax.tree_util.tree_leaves(_normalised(s.mjx_model, base)) for s in setups]
    varying_idx = [k for k in range(len(base_leaves))
                   if any(not np.array_equal(np.asarray(lv[k]), np.asarray(base_leaves[k])) for lv in all_leaves[1:])]
    varying = [jnp.stack([jnp.asarray(lv[k]) for lv in all_leaves]) for k in varying_idx]
    controller, metric, target, qpos0 = s0.controller, s0.metric, s0.task.target, s0.task.qpos0
    optimizer = s0.optimizer

    def stored(fn, kind):
        """jit, with the trace stored in the compilation cache folder (train/traced.py)."""
        return LazyCachedJit(fn, name=f"study-{kind}-{s0.config.task}", cache_dir=s0.config.cache_dir,
                             description={"base": trace_description(s0.config), "varying": varying_idx})

    # Every lane uses the config's gradient rule (default "jacobian", also the faster one in
    # batches: bench 8.05 vs 6.21 trajectories/s at N = 16); batched lanes keep each
    # vectorised Jacobian batch at sim.JACOBIAN_STEPS_PER_BATCH steps (XLA:CPU hung at 4096).
    gradient = s0.config.gradient
    jacobian_chunk = jacobian_chunk_for_batch(len(setups)) if vmap else None

    def loss_one(params, fields, reflex, weight):
        leaves = list(base_leaves)
        for k, v in zip(varying_idx, fields):
            leaves[k] = v
        mx = jax.tree_util.tree_unflatten(treedef, leaves)
        tr = rollout(mx, controller.forces(params), qpos0=qpos0, reflex=reflex, gradient=gradient,
                     jacobian_chunk=jacobian_chunk)
        return metric(tr, target.replace(weight=weight))

    if not vmap:
        lbfgs = s0.config.optimizer == "lbfgs"

        def single(params, opt_state, f, r, weight):
            value_fn = lambda q: loss_one(q, f, r, weight)  # noqa: E731
            if lbfgs:
                loss, grads = optax.value_and_grad_from_state(value_fn)(params, state=opt_state)
                upd, opt_state = optimizer.update(grads, opt_state, params, value=loss, grad=grads,
                                                  value_fn=value_fn)
            else:
                loss, grads = jax.value_and_grad(value_fn)(params)
                upd, opt_state = optimizer.update(grads, opt_state, params)
            return optax.apply_updates(params, upd), opt_state, loss, optax.tree.norm(grads)

        single = stored(single, "lane")

        def update_lanes(params, opt_state, fields, reflex, weight, active=None):
            take = lambda tree, i: jax.tree_util.tree_map(lambda x: x[i], tree)  # noqa: E731
            n = len(jax.tree_util.tree_leaves(params)[0])
            outs = []
            for i in range(n):
                p, st = take(params, i), take(opt_state, i)
                if active is not None and not active[i]:
                    outs.append((p, st, jnp.asarray(jnp.inf), jnp.asarray(0.0)))
                    continue
                outs.append(single(p, st, [f[i] for f in fields], None if reflex is None else take(reflex, i),
                                   weight))
            stacked = [jax.tree_util.tree_map(lambda *x: jnp.stack(x), *[o[k] for o in outs]) for k in range(4)]
            return tuple(stacked)

        update_lanes.traced = single
        return update_lanes, varying

    from mjx_finger.train.batched import batched_optimizer_step

    step = batched_optimizer_step(lambda p, lane, w: loss_one(p, *lane, w), optimizer,
                                  lbfgs=s0.config.optimizer == "lbfgs")

    def _update(params, opt_state, fields, reflex, weight):
        return step(params, opt_state, (fields, reflex), weight)

    _update = stored(_update, "vmap")

    def update(params, opt_state, fields, reflex, weight, active=None):
        return _update(params, opt_state, fields, reflex, weight)

    update.traced = _update
    return update, varying


class StudyInterrupted(KeyboardInterrupt):
    """SIGINT/SIGTERM stopped the study; its state is saved, ``--resume`` continues it."""


def group_checkpoint_name(configs) -> str:
    """The checkpoint's stem (in the study folder) of a batch of variants: ``STEM.npz`` +
    ``STEM.json`` (:mod:`mjx_finger.train.checkpoint`)."""
    return f"checkpoint-{pathlib.Path(configs[0].out).name}-x{len(configs)}"


def train_batched(configs, progress: bool = True, label: str = "batch", setups=None,
                  vmap: bool = True, checkpoint_dir=None, resume: bool = False) -> list[dict]:
    """Train same-structure variants together (one compiled, vmapped step); write each
    variant's run folder exactly as ``train.loop.train`` does; return the metrics, each
    with ``batched_with`` (the batch's run folders) added.

    With ``checkpoint_dir``, the batch's whole state is saved there every
    ``checkpoint_every`` steps and when SIGINT/SIGTERM arrives (then
    :class:`StudyInterrupted` is raised); ``resume`` continues from that file, to
    the same final numbers as an uninterrupted run.  The file is removed once
    every variant's folder is written.
    """
    import jax
    import jax.numpy as jnp
    from tqdm import tqdm

    from mjx_finger.losses import fingertip_rmse_m
    from mjx_finger.train import loop

    loop.enable_compilation_cache(configs[0].cache_dir)
    setups = setups if setups is not None else [loop.build(c) for c in configs]
    configs = [s.config for s in setups]
    for c in configs:
        pathlib.Path(c.out).mkdir(parents=True, exist_ok=True)
    B = len(setups)
    update, fields = make_batched_update(setups, vmap=vmap)
    stack = lambda trees: jax.tree_util.tree_map(lambda *x: jnp.stack(x), *trees)  # noqa: E731
    take = lambda tree, i: jax.tree_util.tree_map(lambda x: x[i], tree)  # noqa: E731
    reflex = None if setups[0].reflex is None else stack([s.reflex for s in setups])
    opt_init = jax.vmap(setups[0].optimizer.init)
    cfg = configs[0]
    ckpt_name = group_checkpoint_name(configs)
    ckpt_dir = None if checkpoint_dir is None else pathlib.Path(checkpoint_dir)
    as_dicts = [dataclasses.asdict(c) for c in configs]

    ckpt_files = None if ckpt_dir is None else loop.checkpoint_files(ckpt_dir, ckpt_name)
    if resume and ckpt_dir is not None and (ckpt.exists(ckpt_dir, ckpt_name)
                                            or (ckpt_dir / f"{ckpt_name}.pkl").exists()):
        # an older version's .pkl is refused here, unopened
        state = loop.load_checkpoint(ckpt_dir, ckpt_name, templates={"opt_state": opt_init(stack(
            [loop._strong(s.controller.init(jax.random.PRNGKey(c.seed))) for s, c in zip(setups, configs)]))})
        if len(state["configs"]) != B or not all(loop._same_run(a, b) for a, b in zip(state["configs"], as_dicts)):
            raise loop.TrainingError(f"--resume: {ckpt_files} was written by a different study "
                                     "configuration; delete it or use another --out")
        params, opt_state = loop._strong(state["params"]), loop._strong(state["opt_state"])
        start, losses = int(state["step"]), [[float(v) for v in x] for x in state["losses"]]
        best = [(float(b), take(loop._strong(state["best_params"]), i)) for i, b in enumerate(state["best_loss"])]
        active, failure = np.asarray(state["active"], dtype=bool).copy(), list(state["failure"])
        init_rmse, compile_s, wall_before = list(state["init_rmse"]), state["compile_s"], float(state["wall_s"])
        if progress:
            print(f"resuming {label} at step {start} from {ckpt_files}", flush=True)
    else:
        params0 = [loop._strong(loop.initial_params(s)) for s in setups]
        params = stack(params0)
        opt_state = opt_init(params)
        start, losses, wall_before, compile_s = 0, [[] for _ in range(B)], 0.0, None
        best = [(math.inf, take(params, i)) for i in range(B)]
        active, failure = np.ones(B, dtype=bool), [None] * B
        init_rmse = [float(fingertip_rmse_m(loop.score(s, p)[1], s.task.target)) for s, p in zip(setups, params0)]
    t_start = time.perf_counter()

    def checkpoint(step):
        if ckpt_dir is None:
            return
        loop.save_checkpoint(ckpt_dir, {
            "configs": as_dicts, "step": step, "params": params, "opt_state": opt_state, "losses": losses,
            "best_loss": [b[0] for b in best], "best_params": stack([b[1] for b in best]), "active": active,
            "failure": failure, "init_rmse": init_rmse, "compile_s": compile_s,
            "wall_s": wall_before + time.perf_counter() - t_start}, ckpt_name)

    stalled = getattr(loop, "_stalled", lambda losses, rtol: False)
    stall_rtol = getattr(cfg, "stall_rtol", 0.0) or 0.0
    stage_of, stage_weight = loop.curriculum(cfg, setups[0].task.target.time_s)

    interrupted = None
    bar = tqdm(total=cfg.steps, initial=start, disable=not progress, unit="it", dynamic_ncols=True,
               desc=f"{label} x{B}")
    with loop.StopRequest() as stop:
        for step in range(start, cfg.steps):
            if not active.any():
                break
            stage = stage_of(step)
            if step > 0 and stage != stage_of(step - 1):
                opt_state = opt_init(params)
                best = [(math.inf, take(params, i)) for i in range(B)]
            t0 = time.perf_counter()
            new_params, new_state, loss, gnorm = update(params, opt_state, fields, reflex, stage_weight(stage),
                                                        active=active.copy())
            loss, gnorm = np.asarray(loss), np.asarray(gnorm)
            if compile_s is None:
                compile_s = time.perf_counter() - t0
            for i in np.nonzero(active)[0]:
                if not (math.isfinite(loss[i]) and math.isfinite(gnorm[i])):
                    failure[i] = f"non-finite {'loss' if not math.isfinite(loss[i]) else 'gradient'} at step {step}"
                    active[i] = False
                    continue
                losses[i].append(float(loss[i]))
                if loss[i] < best[i][0]:
                    best[i] = (float(loss[i]), take(params, i))  # the loss of the params before this update
            # lanes that are done keep their parameters (the batch still computes them)
            keep = jnp.asarray(active)
            sel = lambda new, old: jnp.where(keep.reshape((-1,) + (1,) * (new.ndim - 1)), new, old)  # noqa: E731
            params = jax.tree_util.tree_map(sel, new_params, params)
            opt_state = jax.tree_util.tree_map(sel, new_state, opt_state)
            last_stage = stage == cfg.curriculum_stages - 1
            for i in np.nonzero(active)[0]:
                if last_stage and (losses[i][-1] <= cfg.tol or stalled(losses[i], stall_rtol)):
                    active[i] = False
            finite = loss[np.isfinite(loss)] if np.isfinite(loss).any() else np.array([np.nan])
            bar.set_postfix(loss=f"{finite.min():.3e}..{finite.max():.3e}", active=int(active.sum()))
            bar.update(1)
            if stop.signal is not None:
                interrupted = step + 1
                checkpoint(step + 1)
                break
            if (step + 1) % cfg.checkpoint_every == 0:
                checkpoint(step + 1)
    bar.close()
    if interrupted is not None:
        where = f"saved in {ckpt_files}" if ckpt_dir is not None else "not saved (no checkpoint folder)"
        raise StudyInterrupted(f"{label}: interrupted by signal {stop.signal} after step {interrupted}; state {where}")
    wall_s = wall_before + time.perf_counter() - t_start
    results = []
    for i, s in enumerate(setups):
        out = pathlib.Path(s.config.out)
        if failure[i] is None:  # the params after the last update have not been scored yet
            p_last = take(params, i)
            final_loss = loop.score(s, p_last)[0]
            if math.isfinite(final_loss) and final_loss < best[i][0]:
                best[i] = (final_loss, p_last)
        write_json(out / "config.json", dataclasses.asdict(s.config))
        m = loop.finish(s, best[i][1], losses[i], wall_s, compile_s or 0.0, out, init_rmse[i],
                        extra={"trace_cache": getattr(getattr(update, "traced", None), "status", None)})
        m["batched_with"] = [c.out for c in configs]
        m["training_failure"] = failure[i]
        write_json(out / "metrics.json", m)
        results.append(m)
    if ckpt_dir is not None:
        for f in reversed(ckpt.paths(ckpt_dir, ckpt_name)):  # the JSON first: an .npz alone is no checkpoint
            f.unlink(missing_ok=True)
    return results


# --- one variant's numbers and verdict -----------------------------------------------------------


def max_forces_n(mods, dt_s: float, task: str) -> dict:
    """Each tendon's maximum force (N) in the variant (0 for a cut tendon)."""
    from mjx_finger.model import load_model
    from mjx_finger.tasks import uses_piano_key

    m = load_model(timestep_s=dt_s, piano_key=uses_piano_key(task), surgery=mods)
    out = {}
    for t in C.TENDONS:
        a = m.actuator(t)
        out[t] = 0.0 if a.gainprm[0] == 0 else float(a.ctrlrange[1])
    return out


def summarise(variant: dict, metrics: dict, max_force: dict, run_dir: pathlib.Path) -> dict:
    """The study's row for one variant (plain numbers; None where undefined)."""
    from mjx_finger.trajectory import Trajectory

    mean = metrics.get("mean_force_pressed_n") or {}
    window = "pressed"
    if not mean or metrics.get("pressed_samples", 0) == 0:  # never pressed (or no key): the whole run
        tr = Trajectory.load_npz(run_dir / "trajectory.npz")
        f = np.asarray(tr.tendon_force_n)
        mean = {t: float(f[:, i].mean()) for i, t in enumerate(C.TENDONS)}
        window = "whole run"
    total = sum(mean.get(t, 0.0) for t in C.TENDONS)
    shares = {t: (mean.get(t, 0.0) / total if total > 1e-9 else None) for t in C.TENDONS}
    peak = metrics.get("peak_force_n") or {}
    saturated = [t for t in C.TENDONS if max_force[t] > 0 and peak.get(t, 0.0) >= SATURATION_FRACTION * max_force[t]]
    stroke = metrics.get("key_stroke_m")
    has_key = metrics.get("key_depth_max_m") is not None
    success = bool(metrics.get("reached_full_stroke")) if has_key else metrics["fingertip_rmse_m"] <= 0.002
    return {
        "name": variant["name"], "slug": variant["slug"], "surgery": variant["surgery"],
        "description": _describe(variant["surgery"]),
        "success": success,
        "key_depth_max_m": metrics.get("key_depth_max_m"), "key_stroke_m": stroke,
        "full_press_depth_m": None if stroke is None else metrics.get("full_press_fraction", 0.95) * stroke,
        "time_to_full_press_s": metrics.get("time_to_full_press_s"),
        "full_press_duration_s": metrics.get("full_press_duration_s"),
        "peak_key_force_n": metrics.get("peak_key_force_n"),
        "key_depth_rmse_m": metrics.get("key_depth_rmse_m"),
        "final_loss": metrics.get("final_loss"),
        "fingertip_rmse_m": metrics.get("fingertip_rmse_m"),
        "peak_force_n": {t: peak.get(t) for t in C.TENDONS},
        "max_force_n": max_force,
        "saturated": saturated,
        "mean_force_share_window": window,
        "mean_force_n": {t: mean.get(t) for t in C.TENDONS},
        "force_share": shares,
        "steps": metrics.get("steps"), "wall_s": metrics.get("wall_s"), "compile_s": metrics.get("compile_s"),
        "batched": len(metrics.get("batched_with", [])) > 1,
        "training_failure": metrics.get("training_failure"),
        "run": str(run_dir),
    }


def _describe(mods) -> str:
    from mjx_finger.surgery import describe

    return describe(mods)


def _mm(x) -> str:
    return "-" if x is None else f"{x * 1000:.1f}"


def _pct(x) -> str:
    return "-" if x is None else f"{x:.0%}"


def verdict(row: dict, ref: dict | None) -> str:
    """One line, explained by the row's numbers (and, if given, the intact reference's)."""
    cut = [t for t in C.TENDONS if row["max_force_n"][t] == 0]
    shares = row["force_share"]
    order = sorted((t for t in C.TENDONS if shares[t] is not None), key=lambda t: -shares[t])
    lead = ", ".join(f"{t} {shares[t]:.0%}" for t in order[:3] if shares[t] >= 0.005)
    sat = row["saturated"]
    limits = sorted({f"{row['max_force_n'][t]:g}" for t in sat})
    names = ", ".join(sat[:-1]) + f" and {sat[-1]}" if len(sat) > 1 else "".join(sat)
    sat_txt = f"{names} saturated at {'/'.join(limits)} N" if sat else ""
    has_key = row["key_depth_max_m"] is not None
    window = "while pressed" if row["mean_force_share_window"] == "pressed" else "over the run"
    if row["training_failure"]:
        return f"training failed ({row['training_failure']}); best result kept"
    if has_key:
        depth = f"key depth {_mm(row['key_depth_max_m'])} mm of {_mm(row['key_stroke_m'])}"
    else:
        depth = f"fingertip RMSE {_mm(row['fingertip_rmse_m'])} mm"
    if row["success"]:
        text = f"presses: {depth}"
        if row["time_to_full_press_s"] is not None:
            text += f", full at {row['time_to_full_press_s']:.2f} s"
        text += f"; force {window}: {lead}"
        if ref is not None and ref is not row and all(ref["force_share"][t] is not None for t in C.TENDONS) \
                and all(shares[t] is not None for t in C.TENDONS):
            gain = max(C.TENDONS, key=lambda t: shares[t] - ref["force_share"][t])
            d = shares[gain] - ref["force_share"][gain]
            if d >= 0.05:
                text += f" ({gain} takes up the load: {ref['force_share'][gain]:.0%} intact -> {shares[gain]:.0%})"
        if sat:
            text += f"; {sat_txt} (no reserve)"
    elif row.get("evidence") is not None:  # the static bound decides between cannot and not found
        needed, at, best = row["key_needed_n"], row["key_bound_n"], row["key_bound_best_n"]
        posture = ", ".join(f"{a:.0f}" for a in row["key_bound_best_posture_deg"])
        if row["evidence"] == "cannot":
            text = (f"cannot press: the tendons can hold at most {best:.1f} N on the key at the bottom of its "
                    f"stroke in any pressing posture (needs {needed:.0f} N; {at:.1f} N in the intact pressed "
                    f"posture); trained: {depth}")
        else:
            where = (f"in the intact pressed posture ({at:.1f} N)" if at >= needed else
                     f"not in the intact pressed posture ({at:.1f} N) but in another (MCP, PIP, DIP {posture} deg)")
            text = (f"not found: the bound allows {best:.1f} N >= {needed:.0f} N {where}, and "
                    f"{row['steps']} optimiser steps reached {depth}")
        if sat:
            text += f", with {sat_txt}"
    else:
        text = f"cannot press: {depth}" + (f" (needs {_mm(row['full_press_depth_m'])})" if has_key else "")
        if sat:
            text += f", with {sat_txt}"
        else:
            peak = max(C.TENDONS, key=lambda t: row["peak_force_n"][t] or 0.0)
            text += (f", no tendon at its limit (highest peak {peak} {row['peak_force_n'][peak]:.1f} N): "
                     f"the remaining tendons cannot make the needed torques in this posture, or "
                     f"{row['steps']} optimiser steps did not find them")
        if lead:
            text += f"; force {window}: {lead}"
    if cut:
        text += f"; {'/'.join(cut)} cut (0 N)"
    if ref is not None and ref is not row and row["final_loss"] is not None and ref["final_loss"]:
        text += f"; loss {row['final_loss'] / ref['final_loss']:.1f}x intact"
    return text


# --- outputs ---------------------------------------------------------------------------------------


CSV_COLUMNS = (["variant", "surgery", "success", "key_depth_max_mm", "time_to_full_press_s", "peak_key_force_n",
                "final_loss", "fingertip_rmse_mm"]
               + [f"peak_{t}_n" for t in C.TENDONS] + [f"max_{t}_n" for t in C.TENDONS]
               + [f"share_{t}" for t in C.TENDONS] + [f"mean_{t}_n" for t in C.TENDONS]
               + ["share_window", "saturated", "steps", "wall_s", "batched",
                  "key_bound_n", "key_bound_best_n", "key_needed_n", "evidence", "verdict"])


def _csv_row(r: dict) -> list:
    num = lambda x, k=1.0: "" if x is None else f"{x * k:.6g}"  # noqa: E731
    return ([r["name"], r["description"], int(r["success"]), num(r["key_depth_max_m"], 1000),
             num(r["time_to_full_press_s"]), num(r["peak_key_force_n"]), num(r["final_loss"]),
             num(r["fingertip_rmse_m"], 1000)]
            + [num(r["peak_force_n"][t]) for t in C.TENDONS] + [num(r["max_force_n"][t]) for t in C.TENDONS]
            + [num(r["force_share"][t]) for t in C.TENDONS] + [num(r["mean_force_n"][t]) for t in C.TENDONS]
            + [r["mean_force_share_window"], " ".join(r["saturated"]), r["steps"], num(r["wall_s"]),
               int(r["batched"]), num(r.get("key_bound_n")), num(r.get("key_bound_best_n")),
               num(r.get("key_needed_n")), r.get("evidence") or "", r["verdict"]])


def write_table(rows: list[dict], study: dict, out: pathlib.Path) -> None:
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(CSV_COLUMNS)
    for r in rows:
        w.writerow(_csv_row(r))
    with atomic_path(out / "study.csv") as tmp:
        tmp.write_text(buf.getvalue())

    bounds = any(r.get("evidence") is not None for r in rows)
    head = ("| variant | surgery | presses? | key depth (mm) | full at (s) | final loss | "
            + " | ".join(f"peak {t} (N)" for t in C.TENDONS) + " | "
            + " | ".join(f"{t} share" for t in C.TENDONS) + " |"
            + (" key bound (N) | best bound (N) | verdict |" if bounds else ""))
    lines = [f"# {study['name']}", ""]
    if study.get("description"):
        lines += [study["description"], ""]
    searches = f" (line searches of at most {study['linesearch_steps']} trials)" if study.get("linesearch_steps") else ""
    lines += [f"Task `{study['task']}`, {study['steps']} optimiser steps per variant{searches}, dt {study['dt_s']} s; "
              f"success = the key reached {study.get('full_press_fraction', 0.95):.0%} of its stroke.  "
              f"Force share = each tendon's part of the summed tendon force while the key is pressed "
              f"(depth > 1 mm; over the whole run where it never is).  Wall time {study['wall_s']:.0f} s "
              f"({study['mode']}).", "",
              head, "|" + "---|" * (6 + 2 * len(C.TENDONS) + (3 if bounds else 0))]
    for r in rows:
        peaks = " | ".join("-" if r["peak_force_n"][t] is None else "cut" if r["max_force_n"][t] == 0 else
                           (f"**{r['peak_force_n'][t]:.1f}**" if t in r["saturated"] else f"{r['peak_force_n'][t]:.1f}")
                           + ("" if r["max_force_n"][t] == C.MAX_TENDON_FORCE_N else f" /{r['max_force_n'][t]:g}")
                           for t in C.TENDONS)
        shares = " | ".join(_pct(r["force_share"][t]) for t in C.TENDONS)
        full = "-" if r["time_to_full_press_s"] is None else f"{r['time_to_full_press_s']:.2f}"
        lines.append(f"| {r['name']} | {r['description']} | {'yes' if r['success'] else 'no'} | "
                     f"{_mm(r['key_depth_max_m'])} | {full} | {r['final_loss']:.3g} | {peaks} | {shares} |"
                     + (f" {r['key_bound_n']:.1f} | {r['key_bound_best_n']:.1f} | {r['evidence']} |"
                        if bounds and r.get("evidence") is not None else " - | - | - |" if bounds else ""))
    lines += ["", "Peak forces in **bold** are saturated (>= 97% of the tendon's maximum; `/20` marks a "
              "lowered maximum)."]
    if bounds:
        lines += ["", "Key bound = the largest key force the tendons can hold, statically, at the intact "
                  "keystroke's pressed posture; best bound = the largest over every posture that presses the key "
                  "to the bottom (`mjx_finger.key_bound`, a linear programme over the four tensions).  Verdict: "
                  "presses (training reached the full press), cannot (best bound < the key's "
                  f"{rows[0].get('key_needed_n') or 10:.0f} N at full stroke), not found (the bound allows it, "
                  "training did not get there)."]
    lines += ["", "## Verdicts", ""]
    lines += [f"* **{r['name']}**: {r['verdict']}" for r in rows]
    lines += ["", "![force shares](force_shares.png)", ""]
    with atomic_path(out / "study.md") as tmp:
        tmp.write_text("\n".join(lines))


def plot_force_shares(rows: list[dict], path, title: str = "force share per tendon while the key is pressed"):
    """Stacked horizontal bars: each tendon's share of the summed tendon force, per variant."""
    from mjx_finger.plots import TENDON_COLORS, _figure, _save

    fig = _figure(7.5, 0.55 * len(rows) + 1.6)
    ax = fig.add_subplot()
    y = np.arange(len(rows))[::-1]
    left = np.zeros(len(rows))
    for t in C.TENDONS:
        share = np.array([r["force_share"][t] or 0.0 for r in rows])
        ax.barh(y, share * 100, left=left * 100, color=TENDON_COLORS[t], label=t, height=0.7)
        for yi, li, si in zip(y, left, share):
            if si >= 0.07:
                ax.text((li + si / 2) * 100, yi, f"{si:.0%}", ha="center", va="center", fontsize=8, color="white")
        left += share
    labels = [f"{r['name']}  {'OK' if r['success'] else 'FAIL'} {_mm(r['key_depth_max_m'])} mm"
              if r["key_depth_max_m"] is not None else f"{r['name']}  {'OK' if r['success'] else 'FAIL'}"
              for r in rows]
    ax.set_yticks(y, labels, fontsize=8)
    ax.set_xlim(0, 100)
    ax.set_xlabel("share of the summed tendon force (%)")
    ax.set_title(title, fontsize=10)
    ax.legend(ncols=4, loc="upper center", bbox_to_anchor=(0.5, -0.18 if len(rows) > 3 else -0.3), fontsize=8,
              frameon=False)
    return _save(fig, path)


# --- the runner ------------------------------------------------------------------------------------


def _reusable(run: pathlib.Path, config) -> dict | None:
    """A finished run folder written by the same configuration (its metrics), else None."""
    try:
        metrics = json.loads((run / "metrics.json").read_text())
        saved = json.loads((run / "config.json").read_text())
    except (FileNotFoundError, json.JSONDecodeError):
        return None
    want = json.loads(json.dumps(dataclasses.asdict(config)))
    ignore = ("video", "cache_dir", "checkpoint_every")
    same = all(saved.get(k) == v for k, v in want.items() if k not in ignore and v is not None)
    return metrics if same else None


def run_study(study: dict, out, *, task: str = "keystroke", steps: int | None = None, dt_s: float | None = None,
              video: bool = False, progress: bool = True, sequential: bool = False, reuse: bool = False,
              cache_dir: str | None = None, optimizer: str = "lbfgs", vmap: bool | None = None,
              resume: bool = False, checkpoint_every: int | None = None,
              linesearch_steps: int | None = None, fixed_tendons: bool = True) -> dict:
    """Train every variant of ``study`` (from :func:`load_study`), write the tables and the
    chart into ``out``; return the ``study.json`` content.  ``fixed_tendons``: as in
    ``train.loop.TrainConfig`` (each variant's constant-arm tendons as fixed tendons).

    SIGINT/SIGTERM saves the running variant (or batch of variants) and raises
    :class:`StudyInterrupted`; ``resume=True`` then reuses the finished variants and
    continues the interrupted ones from their checkpoints, to the same numbers as an
    uninterrupted study.
    """
    from mjx_finger.train import loop

    import jax

    out = pathlib.Path(out)
    t0 = time.perf_counter()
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
    options = dict(task=task, steps=steps, dt_s=dt_s, video=video, optimizer=optimizer, **extra)
    loop.TrainConfig(out=str(out), **options).validate()  # bad options fail before anything is done or written
    out.mkdir(parents=True, exist_ok=True)
    variants = [dict(v, surgery=[dict(m) for m in v["surgery"]]) for v in study["variants"]]
    resolve_start_postures(variants, task, dt_s)
    reuse = reuse or resume
    configs = [loop.TrainConfig(out=str(out / v["slug"]), surgery=tuple(v["surgery"]), **options) for v in variants]
    metrics: list[dict | None] = [None] * len(variants)
    if reuse:
        for i, c in enumerate(configs):
            metrics[i] = _reusable(pathlib.Path(c.out), loop.build(c).config)
            if metrics[i] is not None and progress:
                print(f"reusing {c.out}")
    todo = [i for i in range(len(variants)) if metrics[i] is None]
    if sequential:
        groups = [[i] for i in todo]
    else:
        loop.enable_compilation_cache(configs[0].cache_dir)
        built = dict(zip(todo, (loop.build(configs[i]) for i in todo)))
        groups = [[todo[k] for k in g] for g in group_variants([built[i] for i in todo])]
    for g in groups:
        names = ", ".join(variants[i]["name"] for i in g)
        if progress:
            how = ("together (vmap)" if vmap else "with one shared compiled step") if len(g) > 1 else "alone"
            print(f"training {how}: {names}", flush=True)
        if len(g) > 1:
            batch = train_batched([configs[i] for i in g], progress=progress, label=f"{len(g)} variants",
                                  setups=[built[i] for i in g], vmap=vmap, checkpoint_dir=out, resume=resume)
            for i, m in zip(g, batch):
                metrics[i] = m
        else:
            i = g[0]
            run_dir = pathlib.Path(configs[i].out)  # (an older version's .pkl: train refuses it)
            started = resume and (ckpt.exists(run_dir, loop.CHECKPOINT) or (run_dir / f"{loop.CHECKPOINT}.pkl").exists())
            m = loop.train(configs[i], resume=started, progress=progress)
            if "interrupted_at_step" in m:
                raise StudyInterrupted(f"variant {variants[i]['name']!r} interrupted after step "
                                       f"{m['interrupted_at_step']}; its checkpoint is in {configs[i].out}")
            metrics[i] = m
    dt_used = json.loads((pathlib.Path(configs[0].out) / "config.json").read_text())["dt_s"]
    rows = [summarise(v, m, max_forces_n(v["surgery"], dt_used, task), pathlib.Path(c.out))
            for v, m, c in zip(variants, metrics, configs)]
    from mjx_finger.tasks import uses_piano_key

    if uses_piano_key(task):  # the static bound: "cannot" only when no posture can hold the key down
        from mjx_finger.key_bound import evidence_verdict, variant_bounds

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
              "videos_failed": {v["name"]: m["video"] for v, m in zip(variants, metrics) if loop.video_failed(m)}}
    write_json(out / "study.json", result)
    write_table(rows, result, out)
    plot_force_shares(rows, out / "force_shares.png")
    return result


def main(argv=None, prog: str = "python -m train.study") -> int:
    from mjx_finger.tasks import TASKS
    from mjx_finger.train import loop

    ap = argparse.ArgumentParser(prog=prog, description=__doc__.split("\n")[0].split(": ", 1)[1])
    ap.add_argument("study_file", help="JSON (or YAML, with PyYAML) study file: {name, variants: [{name, surgery}]}")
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
    ap.add_argument("--sequential", action="store_true", help="train every variant alone (no vmap batching)")
    how = ap.add_mutually_exclusive_group()
    how.add_argument("--vmap", dest="vmap", action="store_const", const=True,
                     help="same-structure variants train as one jax.vmap-ed step (default on GPU/TPU)")
    how.add_argument("--no-vmap", dest="vmap", action="store_const", const=False,
                     help="same-structure variants share one compiled single-variant step, called variant by "
                          "variant (default on CPU: no variant waits for the slowest line search)")
    ap.add_argument("--reuse", action="store_true", help="reuse finished variant folders of the same configuration")
    ap.add_argument("--resume", action="store_true",
                    help="continue an interrupted study in --out: reuse finished variants, continue the others "
                         "from their checkpoints")
    ap.add_argument("--checkpoint-every", type=int, default=None,
                    help="optimiser steps between checkpoints (default: the trainer's 25; always on a signal)")
    ap.add_argument("--cache-dir", help="JAX compilation cache folder ('' disables; default: the trainer's)")
    ap.add_argument("--quiet", action="store_true", help="no progress bars")
    args = ap.parse_args(argv)
    try:
        study = load_study(args.study_file)
    except (StudyError, FileNotFoundError) as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    task = args.task or study.get("task") or "keystroke"
    if task not in TASKS:
        print(f"error: unknown task {task!r}; choose one of {', '.join(TASKS)}", file=sys.stderr)
        return 2
    try:
        result = run_study(study, args.out, task=task, steps=args.steps, dt_s=args.dt_s, video=args.video,
                           progress=not args.quiet, sequential=args.sequential, reuse=args.reuse,
                           cache_dir=args.cache_dir, optimizer=args.optimizer, vmap=args.vmap, resume=args.resume,
                           checkpoint_every=args.checkpoint_every, linesearch_steps=args.linesearch_steps,
                           fixed_tendons=args.fixed_tendons)
    except StudyInterrupted as err:
        print(f"interrupted: {err}. Continue with the same command and --resume.", flush=True)
        return 130
    except (loop.TrainingError, ModelError, ValueError) as err:  # ValueError: TrainConfig.validate's options
        print(f"error: {err}", file=sys.stderr)
        return 2
    print((pathlib.Path(args.out) / "study.md").read_text())
    print(f"wall time {result['wall_s']:.0f} s; results in {args.out}: "
          "study.md, study.csv, study.json, force_shares.png")
    if result["videos_failed"]:
        print(f"error: video not written for {'; '.join(f'{k} ({v})' for k, v in result['videos_failed'].items())}; "
              "every other result is written. Leave out --video to run without videos", file=sys.stderr)
        return loop.VIDEO_FAILED_EXIT_CODE
    return 0


if __name__ == "__main__":
    sys.exit(main())
