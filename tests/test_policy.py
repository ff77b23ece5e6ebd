"""The closed-loop tracking policy: network, closed-loop rollouts (MJX and C), its gradient
against finite differences, the movement distribution, files, the trainer and ``track``."""

import dataclasses
import json

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from jax.flatten_util import ravel_pytree

from conftest import JAX_CACHE_DIR


@pytest.fixture(scope="module")
def small_policy():
    from mjx_finger.policy.network import TrackingPolicy

    policy = TrackingPolicy(hidden=6, mlp=(8,), lookahead_steps=(0, 5, 20))
    return policy, policy.init(jax.random.PRNGKey(3))


@pytest.fixture(scope="module")
def fixed_model():
    from mjx_finger.model.finger import load_model

    return load_model(fixed_tendons=True)


def _grasp_reference(m, n):
    from mjx_finger.sim.rollout import rollout_c

    return np.asarray(rollout_c(m, np.tile([0.0, 0.0, 10.0, 0.0], (n, 1))).tip_xz_m)


def test_network_is_the_same_in_numpy_and_jax(small_policy):
    policy, params = small_policy
    rng = np.random.default_rng(0)
    window = rng.normal(0.1, 0.05, (3, 2))
    obs_j = policy.observe(jnp.array([0.3, 0.5, 0.2]), jnp.array([1.0, -2.0, 0.5]), jnp.asarray(window))
    obs_n = policy.observe(np.array([0.3, 0.5, 0.2]), np.array([1.0, -2.0, 0.5]), window, xp=np)
    np.testing.assert_allclose(obs_n, obs_j, rtol=0, atol=1e-14)
    h = rng.normal(size=policy.hidden)
    f_j, h_j = policy.apply(params, obs_j, jnp.asarray(h))
    f_n, h_n = policy.apply(jax.tree_util.tree_map(np.asarray, params), obs_n, h, xp=np)
    np.testing.assert_allclose(f_n, f_j, rtol=1e-13, atol=1e-12)  # measured 3.6e-15 N
    np.testing.assert_allclose(h_n, h_j, rtol=1e-13, atol=1e-14)
    assert np.all((f_n > 0) & (f_n < policy.max_force_n))
    # the observation's fingertip is the model's: planar kinematics vs MuJoCo at a bent posture
    from mjx_finger.policy.network import fingertip_xz_m

    np.testing.assert_allclose(fingertip_xz_m(np.array([0.5, 0.7, 0.3]), policy.segment_lengths_m, xp=np),
                               [0.11462954, -0.15285478], atol=1e-8)


def test_closed_loop_mjx_matches_c_and_its_gradient_matches_finite_differences(small_policy, fixed_model):
    """The MJX closed loop equals the C one step for step, and the ``jacobian`` rule's gradient
    (physics Jacobians in forward mode, the policy's VJP per step) is the slope of the loss
    (its ``inline`` schedule against reverse mode: ``tests/test_adjoint.py``)."""
    from mjx_finger.policy.closed_loop import rollout_policy, rollout_policy_c
    from mjx_finger.sim.rollout import to_mjx

    policy, params = small_policy
    m = fixed_model
    mx = to_mjx(m)
    ref = _grasp_reference(m, 60)
    push = np.zeros((60, m.nv))
    push[30:35, :3] = 0.05  # a 5 ms push: the closed loop must see the same perturbation in both
    flat, unravel = ravel_pytree(params)

    def loss(f, rule):
        tr = rollout_policy(mx, policy, unravel(f), ref, push_qfrc=push, gradient=rule)
        return jnp.mean(jnp.sum((tr.tip_xz_m - ref) ** 2, axis=-1)) / 1e-4, tr

    value_grad = jax.jit(jax.value_and_grad(lambda f: loss(f, "jacobian"), has_aux=True))
    (value, tr), grad = value_grad(flat)
    tr_c = rollout_policy_c(m, policy, params, ref, push_qfrc=push)
    np.testing.assert_allclose(np.asarray(tr.tip_xz_m), tr_c.tip_xz_m, rtol=0, atol=1e-12)  # measured 5.6e-17 m
    np.testing.assert_allclose(np.asarray(tr.tendon_force_n), tr_c.tendon_force_n, rtol=0, atol=1e-10)
    v = np.random.default_rng(1).normal(size=flat.size)
    v /= np.linalg.norm(v)
    f_value = lambda f: value_grad(f)[0][0]  # noqa: E731  (the same compiled program: one compile)
    fd = [(float(f_value(flat + e * v)) - float(f_value(flat - e * v))) / (2 * e) for e in (1e-5, 1e-6)]
    assert abs(fd[0] - fd[1]) <= 1e-4 * abs(fd[1])  # smooth along v
    assert float(grad @ v) == pytest.approx(fd[1], rel=1e-5)  # measured ~3e-8 relative (150 steps, scratch)
    # reverse mode recomputing each step (the accelerator's wide-batch rule): the same gradient
    grad_remat = jax.jit(jax.grad(lambda f: loss(f, "remat")[0]))(flat)
    np.testing.assert_allclose(np.asarray(grad_remat), np.asarray(grad), rtol=1e-9, atol=1e-12 * np.max(np.abs(grad)))


def test_movements_are_reachable_reproducible_and_held_out_apart(fixed_model):
    from mjx_finger.policy.movements import MovementDistribution, sample_movements
    from mjx_finger.sim.rollout import rollout_c

    dist = MovementDistribution(duration_s=(0.1, 0.2), lead_in_s=0.1)
    a = sample_movements(fixed_model, 6, seed=4, dist=dist)
    b = sample_movements(fixed_model, 6, seed=4, dist=dist)
    c = sample_movements(fixed_model, 6, seed=5, dist=dist)
    np.testing.assert_array_equal(a.tip_xz_m, b.tip_xz_m)
    assert not np.allclose(a.tip_xz_m, c.tip_xz_m)
    assert set(a.n_samples) <= set(range(101, 202)) and a.tip_xz_m.shape == (6, 201, 2)
    assert np.all(a.forces_n >= 0) and np.all(a.forces_n <= 40)
    # each path is what the model does under its forces from its start state
    for i in range(6):
        n = a.n_samples[i]
        tr = rollout_c(fixed_model, a.forces_n[i, :n], qpos0=a.qpos0[i], qvel0=a.qvel0[i])
        np.testing.assert_allclose(tr.tip_xz_m, a.tip_xz_m[i, :n], atol=1e-12)
    # the posture-seeking family: reproducible, within the tension limits, reachable the same way
    mixed = dataclasses.replace(dist, posture_fraction=1.0, duration_s=(0.6, 0.8))
    p = sample_movements(fixed_model, 4, seed=4, dist=mixed)
    np.testing.assert_array_equal(p.tip_xz_m, sample_movements(fixed_model, 4, seed=4, dist=mixed).tip_xz_m)
    # split over two processes: the same movements to the bit
    two = sample_movements(fixed_model, 4, seed=4, dist=mixed, workers=2)
    for field in ("tip_xz_m", "q_rad", "qdot_rad_s", "forces_n", "n_samples"):
        np.testing.assert_array_equal(getattr(two, field), getattr(p, field))
    assert np.all(p.forces_n >= 0) and np.all(p.forces_n <= 40)
    for i in range(4):
        n = p.n_samples[i]
        tr = rollout_c(fixed_model, p.forces_n[i, :n], qpos0=p.qpos0[i], qvel0=p.qvel0[i])
        np.testing.assert_allclose(tr.tip_xz_m, p.tip_xz_m[i, :n], atol=1e-9)
    with pytest.raises(ValueError, match="posture_fraction"):
        sample_movements(fixed_model, 1, seed=0, dist=dataclasses.replace(dist, posture_fraction=1.5))


def test_policy_files_round_trip_and_bad_folders_are_clear_errors(small_policy, tmp_path):
    from mjx_finger.policy.network import PolicyError, TrackingPolicy, load_policy, save_policy

    policy, params = small_policy
    save_policy(tmp_path / "p", policy, params, meta={"note": "test"})
    policy2, params2, meta = load_policy(tmp_path / "p")
    assert policy2 == policy and meta == {"note": "test"}
    for a, b in zip(jax.tree_util.tree_leaves(params), jax.tree_util.tree_leaves(params2)):
        np.testing.assert_array_equal(np.asarray(a), b)
    with pytest.raises(PolicyError, match="not a policy folder"):
        load_policy(tmp_path)
    # the weights are tied to their policy.json by a hash: other weights of the same shapes are refused
    save_policy(tmp_path / "q", policy, jax.tree_util.tree_map(lambda x: x + 1.0, params))
    (tmp_path / "q" / "policy_params.npz").replace(tmp_path / "p" / "policy_params.npz")
    with pytest.raises(PolicyError, match="sha256 differs"):
        load_policy(tmp_path / "p")
    save_policy(tmp_path / "p", policy, params, meta={"note": "test"})
    cfg = json.loads((tmp_path / "p" / "policy.json").read_text())
    cfg["hidden"] = 7
    (tmp_path / "p" / "policy.json").write_text(json.dumps(cfg))
    with pytest.raises(PolicyError, match="shape"):
        load_policy(tmp_path / "p")
    with pytest.raises(PolicyError, match="not a TrackingPolicy"):
        TrackingPolicy.from_config({"kind": "Other"})


def test_a_run_can_start_from_a_policy_folder_of_the_same_network(small_policy, tmp_path):
    from mjx_finger.policy.network import save_policy
    from mjx_finger.policy.training import PolicyConfig, initial_policy_params

    policy, params = small_policy
    save_policy(tmp_path / "p", policy, params, meta={"note": "the start"})
    sizes = dict(hidden=policy.hidden, mlp=policy.mlp, lookahead_steps=policy.lookahead_steps)
    start, started_from = initial_policy_params(policy, PolicyConfig(out="", init_policy=str(tmp_path / "p"), **sizes))
    for a, b in zip(jax.tree_util.tree_leaves(params), jax.tree_util.tree_leaves(start)):
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b))
    assert started_from == {"note": "the start"}
    assert initial_policy_params(policy, PolicyConfig(out="", **sizes))[1] is None
    other = PolicyConfig(out="", init_policy=str(tmp_path / "p"), **{**sizes, "hidden": policy.hidden + 1})
    with pytest.raises(ValueError, match="--init-policy .* not this run's"):
        initial_policy_params(other.policy(), other)
    with pytest.raises(ValueError, match="--init-policy .*: no such folder"):
        PolicyConfig(out="", init_policy=str(tmp_path / "missing")).validate()


def test_domain_randomisation_draws_each_factor_in_its_range_and_whole_fingers_on_request():
    from mjx_finger.policy.training import PolicyConfig, finger_scales

    plain = PolicyConfig(out="", batch=40, damping_scale=(0.7, 1.3), mass_scale=(0.9, 1.25))
    ds, ms = finger_scales(np.random.default_rng(5), plain)
    assert ds.shape == ms.shape == (40, 3)
    assert 0.7 <= ds.min() and ds.max() <= 1.3 and 0.9 <= ms.min() and ms.max() <= 1.25
    assert np.all(np.ptp(ds, axis=1) > 0)  # independent per joint
    rng = np.random.default_rng(5)  # fraction 0 draws exactly what earlier runs drew
    np.testing.assert_array_equal(ds, rng.uniform(0.7, 1.3, size=(40, 3)))
    whole = dataclasses.replace(plain, common_scale_fraction=0.25)
    ds, ms = finger_scales(np.random.default_rng(5), whole)
    assert np.all(np.ptp(ds[:10], axis=1) == 0) and np.all(np.ptp(ms[:10], axis=1) == 0)
    assert np.all(np.ptp(ds[10:], axis=1) > 0)
    for bad in (dict(common_scale_fraction=1.5), dict(damping_scale=(1.2, 0.8))):
        with pytest.raises(ValueError, match="common-scale-fraction|damping_scale"):
            dataclasses.replace(plain, **bad).validate()


def test_track_runs_a_policy_folder_and_writes_its_results(small_policy, tmp_path):
    """``track --policy DIR`` on the grasp with C MuJoCo in the loop (no compilation).  The
    policy here is untrained: this checks the command, the metrics and the files, not the
    tracking quality (the shipped policy has its own test below)."""
    from mjx_finger.policy.network import save_policy
    from mjx_finger.policy.track import main

    policy, params = small_policy
    save_policy(tmp_path / "p", policy, params)
    assert main(["--reference", "grasp", "--policy", str(tmp_path / "p"), "--out", str(tmp_path / "t"),
                 "--no-video", "--quiet"]) == 0
    metrics = json.loads((tmp_path / "t" / "metrics.json").read_text())
    assert metrics["max_error_m"] >= metrics["fingertip_rmse_m"] > 0
    assert metrics["zero_shot_fingertip_rmse_m"] == metrics["fingertip_rmse_m"]  # no fine-tuning asked
    assert metrics["duration_s"] == pytest.approx(1.0)
    for f in ("trajectory.npz", "trajectory.png", "forces.png"):
        assert (tmp_path / "t" / f).stat().st_size > 0


def test_track_with_the_shipped_policy_reaches_its_documented_grasp_figure(tmp_path):
    """``track --reference grasp`` with the shipped policy (the default), C MuJoCo in the loop:
    measured 0.288 mm RMSE, 1.11 mm worst (README, docs/policy.md: 0.29 mm); the bounds, 1.5x,
    fail the untrained policy above (tens of mm) and a policy twice as bad."""
    from mjx_finger.policy.track import main

    assert main(["--reference", "grasp", "--out", str(tmp_path / "t"), "--no-video", "--quiet"]) == 0
    metrics = json.loads((tmp_path / "t" / "metrics.json").read_text())
    assert 0.0 < metrics["fingertip_rmse_m"] < 0.43e-3, metrics["fingertip_rmse_m"]
    assert metrics["max_error_m"] < 1.7e-3, metrics["max_error_m"]


FINE_TUNED_GRASP_M = 0.180e-3
"""The grasp after 20 fine-tuning steps of the shipped policy (``bench/policy_eval.py
--fine-tune 20``: ``bench/results/policy_eval-20261225T081039Z.json``, README); zero-shot 0.288 mm."""


def test_fine_tuning_the_shipped_policy_reaches_its_documented_grasp_figure(tmp_path):
    """``track --reference grasp --fine-tune 20`` with the shipped policy: 20 Adam steps through
    MJX, scored with C MuJoCo: measured 0.1802 mm.  The bounds, within 10 % of the documented
    0.180 mm either way, fail a fine-tuning that stops short (10 steps: 0.271 mm), one whose
    gradient has the wrong sign (every step undone: the zero-shot 0.288 mm) and one that no
    longer reaches the documented figure (a tenth of the learning rate: 0.128 mm)."""
    from mjx_finger.policy.track import main

    assert main(["--reference", "grasp", "--fine-tune", "20", "--out", str(tmp_path / "t"), "--no-video",
                 "--quiet"]) == 0
    metrics = json.loads((tmp_path / "t" / "metrics.json").read_text())
    tuned, zero_shot = metrics["fingertip_rmse_m"], metrics["zero_shot_fingertip_rmse_m"]
    print(f"\ngrasp: zero-shot {1e3 * zero_shot:.4f} mm, after 20 fine-tuning steps {1e3 * tuned:.4f} mm")
    assert zero_shot == pytest.approx(0.288e-3, rel=0.02), zero_shot
    assert 0.9 * FINE_TUNED_GRASP_M < tuned < 1.1 * FINE_TUNED_GRASP_M, tuned


def test_shipped_policy_tracks_held_out_movements_and_the_step_task():
    """The shipped policy (models/policy), zero-shot with C MuJoCo in the loop, no compilation:
    on 16 of its held-out movements (its own stream: the posture-seeking share of its
    config) and on the thesis' sudden force change.  Measured when it was shipped
    (docs/policy.md): median 0.30 mm over these 16 (0.33 mm over all 64), the step
    task 1.15 mm; the bounds, 1 mm and 1.6 mm, fail an untrained policy (15-70 mm) and the
    earlier policy it was trained on from (1.96 mm over its 16, the step 1.82 mm)."""
    from mjx_finger.policy.movements import MovementDistribution, sample_movements
    from mjx_finger.policy.network import load_policy
    from mjx_finger.policy.scores import track_rmse_m
    from mjx_finger.policy.track import SHIPPED_POLICY, Perturbation, reference_of
    from mjx_finger.policy.closed_loop import rollout_policy_c

    policy, params, meta = load_policy(SHIPPED_POLICY)
    m = Perturbation().model()
    seed = meta["config"]["seed"] + 1_000_003  # the held-out stream
    dist = MovementDistribution(posture_fraction=meta["config"]["posture_fraction"])
    rmse = track_rmse_m(m, policy, params, sample_movements(m, 16, seed, dist))
    assert float(np.median(rmse)) < 1e-3, np.sort(rmse)
    target, qpos0 = reference_of("step", m)
    ref = np.asarray(target.tip_xz_m)
    tr = rollout_policy_c(m, policy, params, ref, qpos0=qpos0)
    step_rmse = float(np.sqrt(np.mean(np.sum((np.asarray(tr.tip_xz_m) - ref) ** 2, axis=-1))))
    assert step_rmse < 1.6e-3, step_rmse


def _task_rmse_m(policy, params, task, perturbation, push=False):
    from mjx_finger.policy.closed_loop import rollout_policy_c
    from mjx_finger.policy.track import Perturbation, reference_of

    m = perturbation.model()
    target, qpos0 = reference_of(task, m)
    ref = np.asarray(target.tip_xz_m)
    qfrc = None
    if push:
        qfrc = Perturbation(push_at_s=0.5 * float(target.time_s[-1]), push_nm=0.3).push_qfrc(m, len(ref))
    tr = rollout_policy_c(m, policy, params, ref, qpos0=qpos0, push_qfrc=qfrc)
    return float(np.sqrt(np.mean(np.sum((np.asarray(tr.tip_xz_m) - ref) ** 2, axis=-1))))


def test_shipped_policy_on_the_sine_the_circle_and_a_perturbed_finger():
    """Zero-shot, C MuJoCo in the loop.  Measured (bench/policy_eval.py, docs/policy.md): sine
    0.169 mm, circle (1.5 s) 4.05 mm; the grasp with damping and masses 20 % down 0.424 mm, up
    0.245 mm; the sine 20 % down 0.306 mm; the grasp pushed mid-movement (0.3 N m, 5 ms) 0.326 mm.
    The limits are 1.5x those: a policy with 10 % weight noise is 1.12 mm on the grasp."""
    from mjx_finger.policy.network import load_policy
    from mjx_finger.policy.track import SHIPPED_POLICY, Perturbation

    policy, params, _ = load_policy(SHIPPED_POLICY)
    nominal, lighter = Perturbation(), Perturbation(damping_scale=0.8, mass_scale=0.8)
    heavier = Perturbation(damping_scale=1.2, mass_scale=1.2)
    figures = {"sine": (_task_rmse_m(policy, params, "sine", nominal), 0.169e-3),
               "circle": (_task_rmse_m(policy, params, "circle", nominal), 4.05e-3),
               "grasp -20 %": (_task_rmse_m(policy, params, "grasp", lighter), 0.424e-3),
               "grasp +20 %": (_task_rmse_m(policy, params, "grasp", heavier), 0.245e-3),
               "sine -20 %": (_task_rmse_m(policy, params, "sine", lighter), 0.306e-3),
               "grasp pushed": (_task_rmse_m(policy, params, "grasp", nominal, push=True), 0.326e-3)}
    for name, (got, measured) in figures.items():
        assert got < 1.5 * measured, (name, got, measured)


def test_a_checkpoint_continues_its_run_moved_or_with_another_cache_but_not_with_other_options():
    import dataclasses
    import json

    from mjx_finger.policy.training import PolicyConfig, same_run

    def as_json(c):
        return json.loads(json.dumps(dataclasses.asdict(c)))

    saved = as_json(PolicyConfig(out="runs/a", cache_dir="/root/.cache/x", steps=10))
    assert same_run(saved, as_json(PolicyConfig(out="elsewhere/a", cache_dir="runs/cache", steps=10)))
    assert not same_run(saved, as_json(PolicyConfig(out="runs/a", cache_dir="/root/.cache/x", steps=11)))
    assert not same_run(saved, as_json(PolicyConfig(out="runs/a", cache_dir="/root/.cache/x", steps=10, seed=1)))


def test_track_bad_input_is_one_line_error(tmp_path, capsys):
    from mjx_finger.policy.track import main

    assert main(["--reference", "nonsense", "--out", str(tmp_path / "a"), "--no-video"]) == 2
    assert "neither a file nor one of grasp" in capsys.readouterr().err
    assert main(["--reference", "grasp", "--out", str(tmp_path / "b"), "--policy", str(tmp_path), "--no-video"]) == 2
    assert "not a policy folder" in capsys.readouterr().err


def test_policy_training_runs_checkpoints_and_resumes_to_the_same_result(tmp_path):
    from mjx_finger.policy.training import PolicyConfig, train_policy

    options = dict(n_train=4, n_test=2, hidden=4, mlp=(8,), lookahead_steps=(0, 10), bc_steps=3, bc_batch=2,
                   steps=4, batch=2, window_steps=30, checkpoint_every=2, cache_dir=JAX_CACHE_DIR)
    full = train_policy(PolicyConfig(out=str(tmp_path / "full"), **options), progress=False)
    half = PolicyConfig(out=str(tmp_path / "half"), **options)
    assert train_policy(half, progress=False, stop_after_steps=2)["interrupted_at_step"] == 2
    resumed = train_policy(half, resume=True, progress=False)
    assert resumed["heldout_rmse_mm"] == full["heldout_rmse_mm"]
    assert full["trace_cache"] in ("exported", "loaded")  # "loaded" where the suite's cache already holds it
    assert resumed["trace_cache"] == "loaded"  # the resume skipped the trace
    assert resumed["apg_steps"] == 4 and resumed["bc_steps"] == 3
    for f in ("metrics.json", "loss.png", "heldout_rmse.png", "checkpoint.npz", "checkpoint.json",
              "policy/policy.json", "policy/policy_params.npz"):
        assert (tmp_path / "full" / f).stat().st_size > 0, f
    assert set(full["thesis_tasks_rmse_mm"]) == {"grasp", "sine", "circle", "circle_1s", "step"}


def test_fine_tune_keeps_the_best_and_backs_off_a_step_that_overshoots(small_policy, fixed_model):
    """``track.fine_tune``: the first entry of its history is the zero-shot closed-loop RMSE
    (MJX), the returned parameters score the best entry (C MuJoCo agrees with MJX to 1e-9 m),
    and a learning rate far too large cannot make the result worse than the start: every
    overshooting step is undone and the rate halved."""
    from mjx_finger.policy.closed_loop import rollout_policy_c
    from mjx_finger.policy.track import fine_tune

    policy, params = small_policy
    ref = _grasp_reference(fixed_model, 60)
    qpos0 = np.array(fixed_model.qpos0)

    def c_rmse(p):
        tr = rollout_policy_c(fixed_model, policy, p, ref, qpos0=qpos0)
        return float(np.sqrt(np.mean(np.sum((np.asarray(tr.tip_xz_m) - ref) ** 2, axis=-1))))

    zero_shot = c_rmse(params)
    tuned, history = fine_tune(fixed_model, policy, params, ref, qpos0, steps=5, progress=False)
    assert history[0] == pytest.approx(zero_shot, rel=1e-6)
    assert c_rmse(tuned) == pytest.approx(min(history), rel=1e-6) and min(history) < 0.9 * zero_shot
    wild, wild_history = fine_tune(fixed_model, policy, params, ref, qpos0, steps=5, lr=1e3, progress=False)
    assert c_rmse(wild) <= zero_shot * (1 + 1e-9) and len(wild_history) == 5
    # the overshoot is undone: the next evaluation is at the start again (plain Adam would go on from there)
    assert wild_history[1] > wild_history[0] and wild_history[2] == pytest.approx(wild_history[0], rel=1e-12)
    from mjx_finger.policy.track import fine_tune_program

    assert fine_tune_program(policy)[1]._cache_size() == 1  # both calls ran one compiled step
    with pytest.raises(ValueError, match="learning rate"):
        fine_tune(fixed_model, policy, params, ref, qpos0, steps=1, lr=0.0, progress=False)
