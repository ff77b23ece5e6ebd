"""A policy trained by a fixed chain of runs: ``python -m train policy --recipe shipped --out DIR``.

A recipe is a list of stages; each stage is one :class:`~mjx_finger.policy.training.PolicyConfig`
(fixed steps, seeds and options) that starts from the last stage's policy (the first from its
own initialisation).  :func:`run_recipe` runs the stages in order into ``DIR/NN-name/``:

* a stage whose folder holds its policy and ``metrics.json`` is done and skipped;
* a stage with a checkpoint continues from it;
* ``time_budget_s`` stops the call with a checkpoint (a stage starts only with at least
  ``min_stage_start_s`` left), so the same command, run again, continues: pieces of a capped
  GPU call each.

Each call appends to ``DIR/calls.json`` what it ran (stages, the steps each ended at) with its
command, commit and machine (:func:`mjx_finger.io_utils.provenance`).  At the end
``DIR/policy/`` holds the last stage's weights and a ``policy.json`` that records the recipe,
every stage's figures, the calls and the weights' sha256; ``DIR/recipe.json`` the same report.

:data:`SHIPPED` is the chain that made ``models/policy`` (its ``policy.json`` records every
stage as ``meta.started_from``): the wall-clock stops of the original GPU calls are here fixed
step counts (``finish_at_step``) inside the same 1000-step schedules.
"""

from __future__ import annotations

import dataclasses
import json
import pathlib
import time

from mjx_finger.policy.training import CHECKPOINT_STATE, PolicyConfig, train_policy


@dataclasses.dataclass(frozen=True)
class Stage:
    """One run of a recipe: a name and the :class:`PolicyConfig` fields it sets (the rest default)."""

    name: str
    options: tuple[tuple[str, object], ...]

    def config(self, out: str, init_policy: str, cache_dir: str) -> PolicyConfig:
        return PolicyConfig(out=out, init_policy=init_policy, cache_dir=cache_dir, **dict(self.options))

    def to_json(self) -> dict:
        return {"name": self.name, "options": {k: list(v) if isinstance(v, tuple) else v for k, v in self.options}}


@dataclasses.dataclass(frozen=True)
class Recipe:
    name: str
    stages: tuple[Stage, ...]

    def to_json(self) -> dict:
        return {"name": self.name, "stages": [s.to_json() for s in self.stages]}


def _stage(name: str, **options) -> Stage:
    return Stage(name, tuple(options.items()))


_GPU = dict(n_train=1024, n_test=64, batch=512, window_steps=400, checkpoint_every=50, hidden=32, mlp=(64, 64),
            lookahead_steps=(0, 10, 25, 50, 100), effort_weight=1e-3, bc_lr=3e-3, bc_batch=64)
_CONTINUE = dict(_GPU, bc_steps=0, steps=1000, lr=5e-4, posture_fraction=0.9)

SHIPPED = Recipe("shipped", (
    _stage("mixed", **_GPU, seed=0, bc_steps=1000, steps=600, lr=1e-3, posture_fraction=0.75),
    _stage("continue-1", **_CONTINUE, seed=0, finish_at_step=670),
    _stage("continue-2", **_CONTINUE, seed=1, finish_at_step=773),
    _stage("continue-3", **_CONTINUE, seed=2, finish_at_step=767),
    _stage("small-batch", **dict(_CONTINUE, n_train=512, batch=64, steps=800, lr=3e-4), seed=3),
    _stage("continue-4", **_CONTINUE, seed=4, finish_at_step=655),
    _stage("whole-finger-1", **_CONTINUE, seed=5, finish_at_step=620, common_scale_fraction=0.5,
           damping_scale=(0.8, 1.25), mass_scale=(0.8, 1.25)),
    _stage("whole-finger-2", **_CONTINUE, seed=6, finish_at_step=395, common_scale_fraction=0.75,
           damping_scale=(0.8, 1.3), mass_scale=(0.8, 1.3)),
    _stage("whole-finger-3", **_CONTINUE, seed=7, finish_at_step=423, common_scale_fraction=0.75,
           damping_scale=(0.8, 1.3), mass_scale=(0.8, 1.3)),
))
"""The chain that made ``models/policy``: a mixed-movement run with behaviour cloning (seed 0),
then eight continuations, each on fresh movements (seeds 0-7)."""

RECIPES = {SHIPPED.name: SHIPPED}


def stage_folder(out, index: int, stage: Stage) -> pathlib.Path:
    return pathlib.Path(out) / f"{index + 1:02d}-{stage.name}"


def _done(folder: pathlib.Path) -> bool:
    return (folder / "metrics.json").is_file() and (folder / "policy" / "policy.json").is_file()


def _stage_report(index: int, stage: Stage, folder: pathlib.Path) -> dict:
    m = json.loads((folder / "metrics.json").read_text())
    return {"stage": index + 1, "name": stage.name, "folder": folder.name, "apg_steps": m["apg_steps"],
            "bc_steps": m["bc_steps"], "heldout": m["heldout"], "test_seed": m["test_seed"],
            "thesis_tasks_rmse_mm": m["thesis_tasks_rmse_mm"], "wall_s": m["timing_s"]["wall_s"],
            "device": m.get("device"), "backend": m.get("backend")}


CALLS = "calls.json"


def _state_step(folder: pathlib.Path) -> dict | None:
    path = folder / CHECKPOINT_STATE
    if not path.is_file():
        return None
    state = json.loads(path.read_text())["state"]["state"]  # the checkpoint's tree: {params, opt_state, state}
    return {"phase": state["phase"], "step": state["step"], "bc_steps": len(state["bc_losses"])}


def _record_call(out: pathlib.Path, entry: dict) -> list:
    from mjx_finger.io_utils import write_json

    path = out / CALLS
    calls = json.loads(path.read_text()) if path.is_file() else []
    calls.append(entry)
    write_json(path, calls)
    return calls


def run_recipe(recipe: Recipe, out, *, cache_dir: str = "", time_budget_s: float | None = None,
               min_stage_start_s: float = 180.0, progress: bool = True, command: str | None = None,
               log=print) -> dict:
    """Run (or continue) ``recipe`` into ``out``; return ``{"done": True, "report": ...}`` or, when
    the time budget stops it, ``{"done": False, "stage": N, "name": ..., "at_step": ...}``."""
    from mjx_finger.io_utils import provenance, sha256_file, write_json
    from mjx_finger.policy.network import load_policy, save_policy

    out = pathlib.Path(out)
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    call = {"provenance": provenance(command), "stages": []}
    previous = ""
    reports = []
    for k, stage in enumerate(recipe.stages):
        folder = stage_folder(out, k, stage)
        if not _done(folder):
            left = None if time_budget_s is None else time_budget_s - (time.perf_counter() - t0)
            resume = (folder / CHECKPOINT_STATE).is_file()
            if left is not None and left < min_stage_start_s:  # its movements alone take a minute or two
                _record_call(out, call | {"wall_s": time.perf_counter() - t0})
                return {"done": False, "stage": k + 1, "name": stage.name, "at_step": None}
            log(f"stage {k + 1}/{len(recipe.stages)} {stage.name}" + (" (resumed)" if resume else ""))
            piece = {"stage": k + 1, "name": stage.name, "from": _state_step(folder)}
            call["stages"].append(piece)
            metrics = train_policy(stage.config(str(folder), previous, cache_dir), resume=resume, progress=progress,
                                   time_budget_s=left)
            piece["to"] = _state_step(folder)
            if "interrupted_at_step" in metrics:
                _record_call(out, call | {"wall_s": time.perf_counter() - t0})
                return {"done": False, "stage": k + 1, "name": stage.name, "at_step": metrics["interrupted_at_step"],
                        "phase": metrics["phase"]}
            piece["device"] = metrics.get("device")
        reports.append(_stage_report(k, stage, folder))
        previous = str(folder / "policy")
    calls = _record_call(out, call | {"wall_s": time.perf_counter() - t0})
    policy, params, meta = load_policy(previous)
    report = {"recipe": recipe.to_json(), "stages": reports, "final": reports[-1], "calls": calls,
              "provenance": call["provenance"]}
    save_policy(out / "policy", policy, params, meta={**meta, "recipe": report})
    report["params_sha256"] = sha256_file(out / "policy" / "policy_params.npz")
    write_json(out / "recipe.json", report)
    return {"done": True, "report": report}
