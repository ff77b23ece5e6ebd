"""The MJX rollout: agreement with C MuJoCo, gradients vs finite differences, input errors."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from mjx_finger.model import angles
from mjx_finger.sim import rollout as S
from mjx_finger.model.params import ParamIndex, PhysicalParams, apply_params

DT = 0.001


def _profiles(T):
    t = np.arange(T) * DT
    grasp = np.tile([0.0, 0.0, 10.0, 0.0], (T, 1))  # drives MCP/PIP/DIP into their limits
    sine = np.stack([np.zeros(T), np.abs(2 * np.sin(2.5 * t)), np.abs(15 * np.sin(3 * t)),
                     np.abs(25 * np.sin(1.75 * t))], axis=1)
    mixed = np.stack([3 + 3 * np.sin(7 * t), 4 + 2 * np.cos(3 * t), 6 + 5 * np.sin(2 * t) ** 2,
                      5 + 4 * np.sin(5 * t + 1) ** 2], axis=1)
    return {"grasp": grasp, "sine": sine, "mixed": mixed}


@pytest.fixture(scope="module")
def rollout_1s():
    return jax.jit(S.rollout)


@pytest.mark.parametrize("name", ["grasp", "sine", "mixed"])
def test_mjx_matches_c_mujoco_after_1s(finger_model, finger_mjx, rollout_1s, name):
    forces = _profiles(1001)[name]
    tr_mjx = rollout_1s(finger_mjx, forces)
    tr_c = S.rollout_c(finger_model, forces)
    err = np.abs(np.asarray(tr_mjx.q_rad) - tr_c.q_rad).max()
    tip_err = np.abs(np.asarray(tr_mjx.tip_xz_m) - tr_c.tip_xz_m).max()
    len_err = np.abs(np.asarray(tr_mjx.tendon_length_m) - tr_c.tendon_length_m).max()
    print(f"{name}: max |q_mjx - q_c| over 1 s = {err:.2e} rad, tip {tip_err:.2e} m, tendon lengths {len_err:.2e} m")
    # measured (CPU, float64, 1001 steps): q 5.6e-16 rad (sine; 1.1e-15 at the suite's XLA -O0), tip 1.4e-16 m,
    # tendon lengths 3.9e-16 m; bounds ~50-100x those (was 1e-4 rad and 1e-5 m): a changed step, not
    # rounding, would fail them
    assert err < 5e-14
    assert tip_err < 1e-14
    assert len_err < 3e-14
    np.testing.assert_allclose(tr_mjx.tendon_force_n, forces, atol=1e-12)


def test_trajectory_conventions(finger_model, finger_mjx, rollout_1s):
    forces = _profiles(1001)["sine"]
    tr = rollout_1s(finger_mjx, forces)
    assert tr.q_rad.shape == (1001, 3) and tr.joints_xz_m.shape == (1001, 4, 2)
    assert float(tr.time_s[0]) == 0.0 and float(tr.time_s[-1]) == pytest.approx(1.0)
    np.testing.assert_allclose(tr.q_rad[0], 0.0)  # sample 0 = initial state, straight finger
    np.testing.assert_allclose(tr.tip_xz_m[0], [0.20933, 0.0], atol=1e-12)
    np.testing.assert_allclose(tr.joints_xz_m[:, 0], 0.0, atol=1e-12)  # MCP at the origin
    # fingertip from the thesis' forward kinematics in theta
    theta = angles.q_to_theta(np.asarray(tr.q_rad))
    lengths = np.array([0.09955, 0.06687, 0.04291])
    tip = np.stack([(lengths * np.sin(theta)).sum(-1), -(lengths * np.cos(theta)).sum(-1)], -1)
    np.testing.assert_allclose(tr.tip_xz_m, tip, atol=1e-12)


def test_vmap_batches_rollouts(finger_mjx, rollout_1s):
    T = 1001  # the 1 s profiles: the single rollout is the program the tests above compiled
    batch = np.stack(list(_profiles(T).values()))
    fn = jax.jit(jax.vmap(S.rollout, in_axes=(None, 0)))
    tr = fn(finger_mjx, batch)
    assert tr.q_rad.shape == (3, T, 3)
    single = rollout_1s(finger_mjx, batch[1])
    np.testing.assert_allclose(tr.q_rad[1], single.q_rad, atol=1e-12)


@pytest.fixture(scope="module")
def grad_setup(finger_model, finger_mjx):
    """Loss and its gradient w.r.t. forces, physical parameters and the initial joint angles,
    from one compiled ``value_and_grad`` (the finite differences and the limit-pose test use
    the same program): ``(forces, params, qpos0, loss, grad)``."""
    T = 150
    index = ParamIndex.from_model(finger_model)
    forces = _profiles(T)["mixed"]

    def loss(forces, params, qpos0):
        tr = S.rollout(apply_params(finger_mjx, index, params), forces, qpos0=qpos0)
        return jnp.mean((tr.tip_xz_m - jnp.array([0.15, -0.05])) ** 2) + 0.01 * jnp.mean(tr.qdot_rad_s**2)

    vg = jax.jit(jax.value_and_grad(loss, argnums=(0, 1, 2)))
    qpos0 = jnp.asarray(finger_model.qpos0)
    return (forces, PhysicalParams.nominal(finger_model), qpos0, (lambda f, p, q0=qpos0: vg(f, p, q0)[0]),
            (lambda f, p, q0=qpos0: vg(f, p, q0)[1]))


def test_gradients_are_finite_and_match_finite_differences(grad_setup):
    forces, params, _, loss, grad = grad_setup
    g_forces, g_params, _ = grad(forces, params)
    leaves = [g_forces, *jax.tree_util.tree_leaves(g_params)]
    assert all(bool(jnp.all(jnp.isfinite(x))) for x in leaves)
    rng = np.random.default_rng(1)
    worst = 0.0
    for _ in range(2):  # random directions in force space
        direction = rng.normal(size=forces.shape)
        eps = 1e-4
        fd = (loss(forces + eps * direction, params) - loss(forces - eps * direction, params)) / (2 * eps)
        an = jnp.sum(g_forces * direction)
        worst = max(worst, abs(float(fd - an)) / abs(float(fd)))
    for field in ("damping_nms", "mass_scale", "arm_scale"):
        value = getattr(params, field)
        for i in range(value.shape[0]):
            eps = 1e-5
            plus = PhysicalParams(**{**params.__dict__, field: value.at[i].add(eps)})
            minus = PhysicalParams(**{**params.__dict__, field: value.at[i].add(-eps)})
            fd = (loss(forces, plus) - loss(forces, minus)) / (2 * eps)
            an = getattr(g_params, field)[i]
            worst = max(worst, abs(float(fd - an)) / max(abs(float(fd)), 1e-8))
    print(f"worst relative error, gradient vs central differences: {worst:.2e}")
    assert worst < 1e-3


STRAIGHT_START_RTOL = 5e-8
"""About 10x the measured error of the straight-start test (1.1e-9 at q = 0, 4.3e-9 pressed into the limits)."""


def test_gradient_at_the_straight_start_pose_with_limits_active(grad_setup):
    """q = 0 (degenerate for wraps) and a pose pressed into the limits, 20 N on every tendon:
    no NaN in the gradient w.r.t. the forces, the physical parameters or the start pose, and the
    force gradient agrees with central differences there."""
    forces, params, _, loss, grad = grad_setup
    rng = np.random.default_rng(3)
    f0 = np.full(forces.shape, 20.0)
    for q0 in (np.zeros(3), np.deg2rad([84.5, 119.5, 99.5])):
        q0 = jnp.asarray(q0)  # a strong dtype: no retrace
        g = grad(f0, params, q0)
        leaves = jax.tree_util.tree_leaves(g)
        assert leaves and all(bool(jnp.all(jnp.isfinite(x))) for x in leaves)
        # and right there, not only finite: the force gradient against central differences
        direction = rng.normal(size=forces.shape)
        eps = 1e-4
        fd = (loss(f0 + eps * direction, params, q0) - loss(f0 - eps * direction, params, q0)) / (2 * eps)
        rel = abs(float(fd - jnp.sum(g[0] * direction))) / abs(float(fd))
        print(f"q0 {np.degrees(np.asarray(q0)).round(1)} deg: gradient vs central differences {rel:.2e}")
        assert rel < STRAIGHT_START_RTOL


@pytest.mark.parametrize("forces, match", [
    (np.zeros((10, 3)), r"shape \[T, 4\]"),
    (np.zeros(4), r"shape \[T, 4\]"),
    (np.zeros((0, 4)), r"T >= 1 steps\), got \(0, 4\)"),  # a horizon of 0
    (np.full((5, 4), np.nan), "NaN/inf"),
    (np.full((5, 4), np.inf), "NaN/inf"),
    (np.full((5, 4), -1.0), ">= 0 N"),
    (np.full((5, 4), 41.0), "exceeds the actuator range"),
])
def test_bad_forces_are_clear_errors(finger_model, finger_mjx, forces, match):
    with pytest.raises(S.SimulationError, match=match):
        S.rollout(finger_mjx, forces)
    with pytest.raises(S.SimulationError, match=match):
        S.rollout_c(finger_model, forces)


def test_initial_state_validation(finger_model):
    qpos, qvel = S.initial_state(finger_model, q_rad=[0.1, 0.2, 0.3])
    np.testing.assert_allclose(qpos, [0.1, 0.2, 0.3])
    with pytest.raises(S.SimulationError, match="3 finite numbers"):
        S.initial_state(finger_model, q_rad=[0.1, np.nan, 0.3])


def test_angle_conversions_round_trip():
    q = np.random.default_rng(0).uniform(-1, 2, size=(10, 3))
    np.testing.assert_allclose(angles.theta_to_q(angles.q_to_theta(q)), q, atol=1e-15)
    np.testing.assert_allclose(angles.alpha_to_q(angles.q_to_alpha(q)), q, atol=1e-15)
    np.testing.assert_allclose(angles.thetadot_to_qdot(angles.qdot_to_thetadot(q)), q, atol=1e-15)
    np.testing.assert_allclose(angles.q_to_theta(np.zeros(3)), [np.pi / 2] * 3)
    jq = jnp.asarray(q)
    np.testing.assert_allclose(angles.theta_to_q(angles.q_to_theta(jq)), q, atol=1e-15)


def test_unknown_gradient_rule_is_a_clear_error(finger_mjx):
    with pytest.raises(S.SimulationError, match="unknown gradient 'forward'"):
        S.rollout(finger_mjx, jnp.zeros((3, 4)), gradient="forward")
