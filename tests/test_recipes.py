"""The plain training command runs the documented recipe of its task and controller."""

from mjx_finger.train.__main__ import parse_args
from mjx_finger.train.recipes import RECIPES, apply_recipe


def test_the_plain_command_gets_the_recipe_and_says_so():
    args = parse_args(["sine", "--controller", "ctrnn", "--out", "x"])
    chosen, note = apply_recipe(args.task, args.controller, seeds=args.seeds, steps=args.steps,
                                time_budget_s=args.time_budget_s, loss=args.loss)
    assert chosen == {"seeds": 8, "steps": None, "time_budget_s": 270.0, "loss": None}
    assert "--seeds 8 --time-budget 270" in note and "seeds, time_budget_s" in note
    chosen, _ = apply_recipe("circle", "neural", seeds=None, steps=None, time_budget_s=None, loss=None)
    assert chosen == {"seeds": 1, "steps": 2000, "time_budget_s": 270.0, "loss": "tip+0.1*hyperextension"}


def test_options_given_win_over_the_recipe_and_the_spline_has_none():
    chosen, note = apply_recipe("sine", "neural", seeds=2, steps=5, time_budget_s=None, loss="tip")
    assert chosen == {"seeds": 2, "steps": 5, "time_budget_s": 270.0, "loss": "tip"}
    assert "time_budget_s" in note and "seeds," not in note
    chosen, note = apply_recipe("sine", "neural", seeds=2, steps=5, time_budget_s=9.0, loss="tip")
    assert chosen == {"seeds": 2, "steps": 5, "time_budget_s": 9.0, "loss": "tip"}
    assert "not used" in note and "from the recipe" not in note  # says the recipe did not apply
    chosen, note = apply_recipe("sine", "spline", seeds=None, steps=None, time_budget_s=None, loss=None)
    assert chosen == {"seeds": 1, "steps": None, "time_budget_s": None, "loss": None} and note is None
    assert all(r.seeds >= 1 and (r.time_budget_s or 0) <= 270 for r in RECIPES.values())
