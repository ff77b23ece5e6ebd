"""Faults and interruptions: random input never crashes, divergence is reported, a killed
training run resumes to the same result."""

import json
import os
import pathlib
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from mjx_finger.model import ModelError, load_model
from mjx_finger.sim import SimulationError, check_trajectory, rollout_c, rollout_jit, to_mjx

REPO = pathlib.Path(__file__).resolve().parents[1]

finite_or_not = st.one_of(st.floats(-50, 80), st.sampled_from([np.nan, np.inf, -np.inf, 0.0, 40.0, 40.0001]))


@settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    damping=st.floats(-1.0, 5.0),
    mass=st.floats(-0.01, 1.0),
    arm_scale=st.floats(-1.0, 3.0),
    timestep=st.floats(-0.001, 0.02),
    forces=st.lists(st.lists(finite_or_not, min_size=4, max_size=4), min_size=0, max_size=40),
)
def test_random_parameters_and_forces_never_crash(damping, mass, arm_scale, timestep, forces):
    """Any parameters and forces: a finite, sane trajectory or one of our documented errors."""
    try:
        m = load_model(damping_nms={"PIP": damping}, masses_kg={"middle": mass},
                       moment_arm_scale={("FP", "MCP"): arm_scale}, timestep_s=timestep)
    except ModelError as err:
        assert str(err)  # bad parameters are refused with a message
        return
    f = np.array(forces, dtype=float).reshape(-1, 4)
    try:
        tr = rollout_c(m, f)
    except SimulationError as err:
        assert str(err)
        return
    assert np.isfinite(tr.qpos).all() and np.isfinite(tr.qvel).all()
    assert len(tr.time_s) == len(f)
    check_trajectory(tr)


def test_a_diverging_simulation_is_reported_not_returned():
    m = load_model()
    m.dof_damping[:3] = -2.0  # energy injected at every step: the simulation blows up
    forces = np.tile([0.0, 0.0, 10.0, 0.0], (200, 1))
    with pytest.raises(SimulationError, match=r"diverged at t = .* s: step \d+"):
        rollout_c(m, forces)
    tr = rollout_jit(to_mjx(m), forces)  # MJX under jit cannot raise: it returns numbers ...
    with pytest.raises(SimulationError, match="diverged"):
        check_trajectory(tr)  # ... which the edge check refuses
    ok = rollout_c(load_model(), forces)
    assert check_trajectory(ok) is ok


def _train_cmd(out, reference, steps):
    return [sys.executable, "-m", "train", "custom", "--reference", str(reference), "--out", str(out),
            "--steps", str(steps), "--checkpoint-every", "1", "--tol", "0", "--no-video", "--quiet",
            "--optimizer", "adam",
            "--cache-dir", str(REPO / ".jax_cache" / "subprocess")]


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    path = tmp_path_factory.mktemp("ref") / "flex.csv"
    t = np.linspace(0, 0.06, 7)
    path.write_text("time,mcp,pip,dip\n" + "\n".join(f"{ti},{25 * ti / 0.06},{35 * ti / 0.06},{15 * ti / 0.06}"
                                                      for ti in t) + "\n")
    return path


def test_killed_training_resumes_to_the_same_result(tmp_path, reference):
    """SIGTERM mid-run in a subprocess: checkpoint saved, exit 130; --resume finishes with
    losses bit-identical to an uninterrupted run of the same command."""
    steps = 200
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    full = tmp_path / "full"
    subprocess.run(_train_cmd(full, reference, steps), check=True, cwd=REPO, env=env, capture_output=True)

    cut = tmp_path / "cut"
    proc = subprocess.Popen(_train_cmd(cut, reference, steps), cwd=REPO, env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    checkpoint = cut / "checkpoint.json"  # written after checkpoint.npz
    deadline = time.time() + 300
    while not checkpoint.exists() and proc.poll() is None and time.time() < deadline:
        time.sleep(0.01)
    proc.send_signal(signal.SIGTERM)
    out, err = proc.communicate(timeout=120)
    if proc.returncode == 0:
        pytest.skip("the run finished before the signal arrived (machine too fast for this test)")
    assert proc.returncode == 130, err
    assert "checkpoint saved at step" in out
    assert not (cut / "metrics.json").exists()
    assert not list(cut.glob(".*tmp*")), "a temporary file was left behind"

    subprocess.run(_train_cmd(cut, reference, steps) + ["--resume"], check=True, cwd=REPO, env=env,
                   capture_output=True)
    a = json.loads((full / "losses.json").read_text())
    b = json.loads((cut / "losses.json").read_text())
    assert len(a) == len(b) == steps and a == b
    ma, mb = (json.loads((d / "metrics.json").read_text()) for d in (full, cut))
    assert ma["fingertip_rmse_m"] == mb["fingertip_rmse_m"]


def test_an_empty_batch_is_a_clear_error():
    from mjx_finger.parallel import device_mesh, shard

    with pytest.raises(ValueError, match="the batch is empty"):
        shard(np.zeros((0, 10, 4)), device_mesh(1))
    with pytest.raises(ValueError, match="n_devices must be in"):
        device_mesh(0)
