"""Closed-loop rollouts: the tendon forces come from a policy that sees the state each step.

* :func:`rollout_policy`: MJX, pure, ``vmap``-able, differentiable w.r.t. the policy's
  parameters (and the initial state): ``gradient="jacobian"`` (the physics' step Jacobians
  in forward mode for all steps at once plus the policy's own VJP per step,
  :func:`mjx_finger.sim.adjoint.scan_closed_loop_with_jacobian_vjp`), ``"reverse"`` or
  ``"remat"`` (reverse mode recomputing each step in the backward pass).
* :func:`rollout_policy_c`: the same with C MuJoCo and the policy in numpy (no
  compilation; what ``python -m train track`` runs).

Both take an optional push: generalised forces ``push_qfrc [T, nv]`` (N m) added during
the steps where they are non-zero (a 5 ms tap on the finger, the robustness check).
Sample ``k`` is the state at ``t = k dt`` before step ``k``'s forces act, as in
:func:`mjx_finger.sim.rollout.rollout`; ``tendon_force_n`` holds the policy's tensions.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
from mujoco import mjx

from mjx_finger.model import constants as C
from mjx_finger.sim.adjoint import scan_closed_loop_with_jacobian_vjp
from mjx_finger.policy.network import TrackingPolicy
from mjx_finger.sim.rollout import (GRADIENTS, JACOBIAN_SCHEDULES, FingerIds, SimulationError, rollout_c, step_and_sample,
                            remat_if, tangent_groups, trajectory_from_samples)


def rollout_policy(mx: mjx.Model, policy: TrackingPolicy, params, reference_xz_m, qpos0=None, qvel0=None,
                   push_qfrc=None, gradient: str = "jacobian", jacobian_chunk: int | None = None):
    """Track ``reference_xz_m [T, 2]`` (m) for ``T`` steps with ``policy(params)`` in the loop.

    Returns the :class:`~mjx_finger.trajectory.Trajectory` (``T`` samples).  ``push_qfrc``:
    ``[T, nv]`` generalised forces added to each step (None: none).  Gradients flow to
    ``params`` (and ``qpos0``, ``qvel0``), not to ``mx``, with either rule.
    """
    if gradient not in GRADIENTS:
        raise SimulationError(f"unknown gradient {gradient!r}; choose one of {GRADIENTS}")
    d0 = mjx.make_data(mx)
    dtype = d0.qpos.dtype
    ref = jnp.asarray(reference_xz_m, dtype)
    n = ref.shape[0]
    windows = policy.lookahead_window(ref)
    qpos0 = d0.qpos if qpos0 is None else jnp.asarray(qpos0, dtype)
    qvel0 = d0.qvel if qvel0 is None else jnp.asarray(qvel0, dtype)
    push = jnp.zeros((n, mx.nv), dtype) if push_qfrc is None else jnp.asarray(push_qfrc, dtype)
    ids = FingerIds.of(mx)

    def policy_step(theta, carry, h, window):
        qpos, qvel, _ = carry
        obs = policy.observe(qpos[ids.qadr], qvel[ids.vadr], window)
        forces, h2 = policy.apply(theta, obs, h)
        return forces, h2, ()

    def phys_step(args, carry, ctrl, k_push):
        mx, d0 = args
        qpos, qvel, warm = carry
        d, sample = step_and_sample(mx, d0, ids, qpos, qvel, warm, ctrl, qfrc_applied=k_push)
        return (d.qpos, d.qvel, d.qacc_warmstart), sample

    carry0 = (qpos0, qvel0, d0.qacc_warmstart)
    h0 = policy.initial_state()
    if gradient in JACOBIAN_SCHEDULES:
        samples, _ = scan_closed_loop_with_jacobian_vjp(phys_step, policy_step, (mx, d0), params, carry0, h0,
                                                        windows, push, chunk=jacobian_chunk,
                                                        tangent_groups=tangent_groups(len(carry0)),
                                                        schedule=JACOBIAN_SCHEDULES[gradient])
    else:
        def body(state, inp):
            carry, h = state
            window, k_push = inp
            u, h2, _ = policy_step(params, carry, h, window)
            carry2, s = phys_step((mx, d0), carry, u, k_push)
            return (carry2, h2), s

        samples = jax.lax.scan(remat_if(gradient, body), (carry0, h0), (windows, push))[1]
    return trajectory_from_samples(mx, ids, samples)


def rollout_policy_c(m: mujoco.MjModel, policy: TrackingPolicy, params, reference_xz_m, qpos0=None, qvel0=None,
                     push_qfrc=None):
    """:func:`rollout_policy` with C MuJoCo and the policy in numpy; raises
    :class:`~mjx_finger.sim.rollout.SimulationError` if the simulation diverges."""
    params = jax.tree_util.tree_map(np.asarray, params)
    ref = np.asarray(reference_xz_m, dtype=np.float64)
    n = ref.shape[0]
    windows = policy.lookahead_window(ref, xp=np)
    push = np.zeros((n, m.nv)) if push_qfrc is None else np.asarray(push_qfrc, dtype=np.float64)
    qadr = [m.joint(j).qposadr[0] for j in C.JOINTS]
    vadr = [m.joint(j).dofadr[0] for j in C.JOINTS]
    h = policy.initial_state(xp=np)

    def control(k, d):  # the policy's tensions for step k from the state before it
        nonlocal h
        obs = policy.observe(d.qpos[qadr], d.qvel[vadr], windows[k], xp=np)
        forces, h = policy.apply(params, obs, h, xp=np)
        d.qfrc_applied[:] = push[k]
        return forces

    return rollout_c(m, np.zeros((n, 4)), qpos0=qpos0, qvel0=qvel0, control=control)
