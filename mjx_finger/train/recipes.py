"""The documented recipe of each task and controller: what the plain command runs.

A recipe fills the options a user did not give (starts, steps, time budget, loss), so that
``python -m train sine --controller ctrnn --out DIR`` runs what ``docs/controllers.md``
measured, and says so.  Options given on the command line always win.
"""

from __future__ import annotations

import dataclasses


@dataclasses.dataclass(frozen=True)
class Recipe:
    """Options of a multi-start run; None leaves the trainer's own default."""

    seeds: int = 1
    steps: int | None = None
    time_budget_s: float | None = None
    loss: str | None = None

    def describe(self) -> str:
        parts = [f"--seeds {self.seeds}"]
        if self.steps is not None:
            parts.append(f"--steps {self.steps}")
        if self.time_budget_s is not None:
            parts.append(f"--time-budget {self.time_budget_s:g}")
        if self.loss is not None:
            parts.append(f'--loss "{self.loss}"')
        return " ".join(parts)


_CTRNN = Recipe(seeds=8, time_budget_s=270.0)
_NEURAL = Recipe(seeds=8, steps=100, time_budget_s=270.0)

RECIPES: dict[tuple[str, str], Recipe] = {
    **{(task, "ctrnn"): _CTRNN for task in ("grasp", "sine", "circle_1s", "step")},
    ("grasp", "neural"): _NEURAL,
    ("step", "neural"): _NEURAL,
    ("sine", "neural"): Recipe(seeds=8, steps=200, time_budget_s=270.0),
    ("circle", "neural"): Recipe(seeds=1, steps=2000, time_budget_s=270.0, loss="tip+0.1*hyperextension"),
}
"""(task, controller) -> the recipe ``docs/controllers.md`` documents for it; the spline and
the combinations not listed train one start with the trainer's defaults."""


def recipe_for(task: str, controller: str) -> Recipe | None:
    return RECIPES.get((task, controller))


def apply_recipe(task: str, controller: str, *, seeds: int | None, steps: int | None, time_budget_s: float | None,
                 loss: str | None, recipe: bool = True) -> tuple[dict, str | None]:
    """``(options, note)``: the given options with the recipe's filling those left None
    (``seeds`` 1 without a recipe, or with ``recipe=False``), and a line saying what was chosen
    (None without a recipe)."""
    given = {"seeds": seeds, "steps": steps, "time_budget_s": time_budget_s, "loss": loss}
    r = recipe_for(task, controller) if recipe else None
    if r is None:
        return {**given, "seeds": 1 if seeds is None else seeds}, None
    chosen = {k: getattr(r, k) if v is None else v for k, v in given.items()}
    filled = [k for k, v in given.items() if v is None and getattr(r, k) is not None]
    note = (f"recipe for {task} with the {controller} controller: {r.describe()} (from the recipe: "
            f"{', '.join(filled)}; give an option to change it)" if filled else
            f"the recipe for {task} with the {controller} controller ({r.describe()}) not used: every option "
            "it sets was given on the command line")
    return chosen, note
