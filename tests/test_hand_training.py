"""The trainer's controllers on the hand (mjx_finger.hand.training): shapes, options, and one
multi-start run that must take the independence task from a start that fails it to a press
that replays from its files."""

import jax
import numpy as np
import pytest

from conftest import JAX_CACHE_DIR
from mjx_finger.control.controllers import CONTROLLERS, make_controller
from mjx_finger.hand import evidence
from mjx_finger.hand import training, training_cli


@pytest.mark.parametrize("name", sorted(CONTROLLERS))
def test_every_controller_drives_any_number_of_actuators(name):
    four = make_controller(name, 20, 0.002)
    options = {} if name == "ctrnn" else {"init_force_n": 0.05}
    ten = make_controller(name, 20, 0.002, n_outputs=10, max_force_n=1.0, **options)
    assert np.shape(four.forces(four.init(jax.random.PRNGKey(0)))) == (20, 4)  # the finger's default
    f = np.asarray(ten.forces(ten.random_init(jax.random.PRNGKey(1))))
    assert f.shape == (20, 10) and f.min() >= 0.0 and f.max() <= 1.0
    if name != "ctrnn":
        with pytest.raises(ValueError, match="init_force_n"):
            make_controller(name, 20, 0.002, max_force_n=1.0)  # the finger's 2 N start above a 1 N maximum


def test_bad_options_fail_with_one_line(tmp_path):
    for bad, match in ((dict(controller="pid"), "unknown controller"), (dict(starts=0), "must be >= 1"),
                       (dict(juncturae_n_m=-1.0), "juncturae"), (dict(neighbour_still_deg=0.0), "still")):
        with pytest.raises(ValueError, match=match):
            training.HandTrainConfig(**bad).validate()
    (tmp_path / "taken").mkdir()
    assert training_cli.main(["--out", str(tmp_path / "taken")]) == 2


def test_spline_multistart_presses_from_a_failing_start_and_its_evidence_replays(tmp_path):
    config = training.HandTrainConfig(controller="spline", starts=2, steps=6, cache_dir=JAX_CACHE_DIR)
    seen = []
    result = training.train_hand(config, progress_fn=lambda step, steps, info: seen.append(info["loss"]))
    assert not any(s["initial"]["met"] for s in result.starts)  # the starts fail the task
    assert result.assessment.met and result.assessment.neighbour_max_depth_mm <= 2.0
    assert result.assessment.held_s >= 0.2
    s = result.starts[result.best_start]
    assert s["losses"][-1] < 0.2 * s["losses"][0]  # measured 0.78 -> 0.06 in one step
    assert seen and seen[-1] <= seen[0]
    metrics = training_cli.write_run(tmp_path / "run", result, "test")
    assert metrics["evidence"]["verdict"] == "presses"
    assert evidence.check(tmp_path / "run" / "evidence") == 0
    rep = evidence.replay(tmp_path / "run" / "evidence" / "press")
    assert rep.met and abs(rep.held_s - result.assessment.held_s) <= 0.01
    # the same tensions at 30 % do not press: the replay is judged, not assumed
    weak = tmp_path / "weak"
    row = {"name": "weak", "verdict": "presses", "juncturae_n_m": 0.0}
    assert evidence.write_press(weak, 0.0, result.problem.task, 0.3 * result.ctrl_n, row)["verdict"] == "undecided"
