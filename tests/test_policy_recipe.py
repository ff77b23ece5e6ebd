"""The policy's recipe: the shipped chain as stages, run and continued by one command."""

from __future__ import annotations

import dataclasses
import json
import pathlib

import pytest

from conftest import JAX_CACHE_DIR

ROOT = pathlib.Path(__file__).resolve().parents[1]


def _lineage(meta: dict) -> list[dict]:
    """The shipped policy's stages, first one first (``meta.started_from`` nests the earlier ones)."""
    out = []
    while meta:
        out.append(meta)
        meta = meta.get("started_from")
    return out[::-1]


def test_the_shipped_recipe_is_the_chain_recorded_in_the_shipped_policy():
    from mjx_finger.policy.recipe import SHIPPED

    meta = json.loads((ROOT / "models" / "policy" / "policy.json").read_text())["meta"]
    chain = _lineage(meta)
    assert len(chain) == len(SHIPPED.stages) == 9
    for stage, run in zip(SHIPPED.stages, chain):
        options = dict(stage.options)
        recorded = run["config"]
        for name, value in options.items():
            if name == "finish_at_step":
                continue
            want = list(value) if isinstance(value, tuple) else value
            got = recorded.get(name)
            if name == "common_scale_fraction" and got is None:  # recorded before the option existed: 0
                got = 0.0
            assert got == want, (stage.name, name, got, want)
        # the step each original run reached (a wall-clock stop inside its schedule) is the stage's end
        assert run["steps"] == (options.get("finish_at_step") or options["steps"]), stage.name
        assert run["bc_steps"] == options["bc_steps"], stage.name
    # what the recipe leaves at the defaults is what the runs used
    from mjx_finger.policy.training import PolicyConfig

    defaults = PolicyConfig(out="")
    for stage, run in zip(SHIPPED.stages, chain):
        for name in ("gradient", "effort_weight", "n_test", "devices"):
            if name not in dict(stage.options):
                assert run["config"][name] == getattr(defaults, name), (stage.name, name)


TINY = dict(n_train=4, n_test=2, hidden=4, mlp=(8,), lookahead_steps=(0, 10), bc_batch=2, steps=4, batch=2,
            window_steps=30, checkpoint_every=2)
"""The sizes of ``test_policy``'s resume test (its stored policy-gradient program serves both stages)."""


def test_a_recipe_runs_in_pieces_continues_by_the_same_call_and_records_its_stages(tmp_path):
    from mjx_finger.io_utils import sha256_file
    from mjx_finger.policy.network import load_policy
    from mjx_finger.policy.recipe import Recipe, Stage, run_recipe, stage_folder

    recipe = Recipe("tiny", (Stage("first", tuple({**TINY, "bc_steps": 3, "seed": 0}.items())),
                             Stage("second", tuple({**TINY, "bc_steps": 0, "seed": 1, "finish_at_step": 2}.items()))))
    out = tmp_path / "run"
    # a budget that lets the first stage start but not the second
    first = run_recipe(recipe, out, cache_dir=JAX_CACHE_DIR, time_budget_s=1e6, min_stage_start_s=1e6 - 1,
                       progress=False, log=lambda *_: None)
    assert first == {"done": False, "stage": 2, "name": "second", "at_step": None}
    one = stage_folder(out, 0, recipe.stages[0])
    stamp = (one / "metrics.json").stat().st_mtime_ns
    assert not (out / "policy").exists()

    done = run_recipe(recipe, out, cache_dir=JAX_CACHE_DIR, progress=False, command="test", log=lambda *_: None)
    assert done["done"]
    assert (one / "metrics.json").stat().st_mtime_ns == stamp  # the finished stage was not run again
    second = json.loads((stage_folder(out, 1, recipe.stages[1]) / "metrics.json").read_text())
    assert second["apg_steps"] == 2 and second["apg_schedule_steps"] == 4 and second["bc_steps"] == 0

    policy, params, meta = load_policy(out / "policy")  # checks the weights' sha256 against policy.json
    _, params_two, meta_two = load_policy(stage_folder(out, 1, recipe.stages[1]) / "policy")
    import jax
    import numpy as np

    for a, b in zip(jax.tree_util.tree_leaves(params), jax.tree_util.tree_leaves(params_two), strict=True):
        np.testing.assert_array_equal(a, b)
    assert meta_two["started_from"] == json.loads((one / "policy" / "policy.json").read_text())["meta"]
    report = meta["recipe"]
    assert report["recipe"]["name"] == "tiny" and [s["name"] for s in report["stages"]] == ["first", "second"]
    assert set(report["provenance"]) >= {"commit", "dirty", "machine", "command"}
    assert report["provenance"]["command"] == "test"
    calls = report["calls"]  # what each call ran, with its commit
    assert len(calls) == 2 and calls[0]["stages"][0]["name"] == "first" and calls[0]["stages"][0]["from"] is None
    assert calls[1]["stages"] == [{"stage": 2, "name": "second", "from": None, "device": calls[1]["stages"][0]["device"],
                                   "to": {"phase": "apg", "step": 2, "bc_steps": 0}}]
    assert all("commit" in c["provenance"] for c in calls)
    on_disk = json.loads((out / "recipe.json").read_text())
    assert on_disk["params_sha256"] == sha256_file(out / "policy" / "policy_params.npz")


def test_the_recipe_command_refuses_options_its_stages_set(tmp_path, capsys):
    from mjx_finger.policy.training_cli import main_policy

    assert main_policy(["--recipe", "shipped", "--out", str(tmp_path / "r"), "--steps", "5"]) == 2
    assert "drop --steps" in capsys.readouterr().err
    assert main_policy(["--recipe", "nonsense", "--out", str(tmp_path / "r")]) == 2
    assert "unknown --recipe 'nonsense'" in capsys.readouterr().err


@pytest.mark.parametrize("finish", [-1, 5])
def test_finish_at_step_outside_the_schedule_is_refused(finish):
    from mjx_finger.policy.training import PolicyConfig

    with pytest.raises(ValueError, match="--finish-at-step must be in"):
        PolicyConfig(out="", steps=4, finish_at_step=finish).validate()


def test_the_committed_run_of_the_shipped_recipe_is_its_first_stages_and_can_be_continued():
    """``experiments/results/policy_recipe_shipped``: the stages run so far (GPU calls), each stage
    folder with the configuration its recipe stage gives, its weights tied to its policy.json,
    and each stage started from the last one's policy."""
    from mjx_finger.policy.network import load_policy
    from mjx_finger.policy.recipe import SHIPPED, stage_folder

    run = ROOT / "experiments" / "results" / "policy_recipe_shipped"
    folders = sorted(p.name for p in run.iterdir() if p.is_dir())
    assert folders and folders == [stage_folder(run, k, s).name for k, s in enumerate(SHIPPED.stages[:len(folders)])]
    done = [f for f in folders if (run / f / "metrics.json").is_file()]
    assert done == folders[:len(done)] and len(folders) - len(done) <= 1  # at most the last one under way

    def stage_config(config: dict, stage) -> tuple[dict, dict]:
        """A run's configuration and its recipe stage's, both without where the run is kept and
        what it started from."""
        config, want = dict(config), json.loads(json.dumps(dataclasses.asdict(stage.config("x", "", ""))))
        for field in ("out", "init_policy", "cache_dir"):
            config.pop(field), want.pop(field)
        return config, want

    previous_meta = None
    for k, name in enumerate(done):
        stage = SHIPPED.stages[k]
        config, want = stage_config(json.loads((run / name / "config.json").read_text()), stage)
        assert config == want, name
        metrics = json.loads((run / name / "metrics.json").read_text())
        assert metrics["apg_steps"] == (dict(stage.options).get("finish_at_step") or dict(stage.options)["steps"])
        _, _, meta = load_policy(run / name / "policy")  # refuses weights other than policy.json's
        assert meta.get("started_from") == previous_meta, name
        previous_meta = meta
    calls = json.loads((run / "calls.json").read_text())
    ended = {(p["stage"], p["to"]["step"]) for c in calls for p in c["stages"] if p.get("to")}
    for k, name in enumerate(done):
        assert (k + 1, json.loads((run / name / "metrics.json").read_text())["apg_steps"]) in ended
    if len(folders) > len(done):  # the stage under way: its checkpoint, of its recipe stage, where a call left it
        k, stage = len(done), SHIPPED.stages[len(done)]
        state = json.loads((run / folders[k] / "checkpoint.json").read_text())["state"]["state"]
        assert pathlib.PurePath(state["config"]["init_policy"]).parent.name == done[-1]
        config, want = stage_config(state["config"], stage)
        assert config == want, folders[k]
        assert (k + 1, state["step"]) in ended and state["step"] < stage.config("x", "", "").last_step
