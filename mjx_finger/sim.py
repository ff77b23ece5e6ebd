"""Roll the finger out in MJX: pure, ``jit``-able, ``vmap``-able, differentiable.

Time convention: ``forces_n[k]`` is held during ``[k*dt, (k+1)*dt)`` (zero-order
hold, one row per step) and sample ``k`` of the returned :class:`Trajectory`
is the state at ``t = k*dt`` *before* force ``k`` acts; sample 0 is the initial
state.  So a 1 s reference at 1 ms has 1001 force rows and 1001 samples, the
last one at exactly 1 s (the thesis' ``interval = arange(0, tmax + dt, dt)``).

Solver options (set in the MJCF, documented in ``docs/model.md``): Euler
integrator with implicit joint damping, Newton solver with ``iterations = 1``
(MJX's solver while-loop is not reverse-differentiable for more), float64.
The only constraint rows are the three joint limits, so one Newton iteration
solves them exactly while a single limit is active.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
from mujoco import mjx

from mjx_finger import constants as C
from mjx_finger.trajectory import Trajectory


class SimulationError(ValueError):
    """Bad rollout input (forces, state); the message names the problem and the fix."""


def to_mjx(m: mujoco.MjModel) -> mjx.Model:
    """Put a compiled ``MjModel`` on the JAX device as an ``mjx.Model`` (a pytree)."""
    if m.opt.iterations != 1:
        raise SimulationError(
            f"opt.iterations is {m.opt.iterations}; reverse-mode gradients through MJX need 1. "
            "Set <option iterations=\"1\"/> (the bundled finger does)."
        )
    return mjx.put_model(m)


def initial_state(m: mujoco.MjModel, q_rad=None, qdot_rad_s=None) -> tuple[np.ndarray, np.ndarray]:
    """``(qpos0 [nq], qvel0 [nv])`` with the finger joints set (default: straight, at rest)."""
    qpos = np.array(m.qpos0, dtype=np.float64)
    qvel = np.zeros(m.nv)
    for values, target in ((q_rad, qpos), (qdot_rad_s, qvel)):
        if values is None:
            continue
        values = np.asarray(values, dtype=np.float64)
        if values.shape != (3,) or not np.all(np.isfinite(values)):
            raise SimulationError(f"initial joint values must be 3 finite numbers (MCP, PIP, DIP), got {values}")
        for name, v in zip(C.JOINTS, values):
            j = m.joint(name)
            target[j.qposadr[0] if target is qpos else j.dofadr[0]] = v
    return qpos, qvel


def _is_concrete(x) -> bool:
    return not isinstance(x, jax.core.Tracer)


def check_forces(forces_n, max_force_n=C.MAX_TENDON_FORCE_N, nu: int = len(C.TENDONS)) -> None:
    """Raise :class:`SimulationError` unless ``forces_n`` is ``[..., T, 4]``, finite, in range.

    ``max_force_n`` may be a scalar or one value per tendon.  Only the shape is
    checked for traced values (inside ``jit``); call this outside ``jit`` to check values.
    """
    shape = jnp.shape(forces_n)
    if len(shape) < 2 or shape[-1] != nu or shape[-2] < 1:
        raise SimulationError(
            f"forces_n must have shape [T, {nu}] (columns {', '.join(C.TENDONS)}; T >= 1 steps), "
            f"got {tuple(shape)}"
        )
    if not _is_concrete(forces_n):
        return
    f = np.asarray(forces_n)
    if not np.all(np.isfinite(f)):
        bad = np.argwhere(~np.isfinite(f))[0]
        raise SimulationError(f"forces_n contains NaN/inf (first at index {tuple(bad)}); "
                              "check the controller or the force file")
    if np.any(f < 0):
        bad = np.argwhere(f < 0)[0]
        raise SimulationError(f"forces_n must be >= 0 N (tendons only pull); {f[tuple(bad)]:.4g} N at "
                              f"index {tuple(bad)}. Clip measured forces at 0.")
    upper = np.broadcast_to(np.asarray(max_force_n, dtype=float), (nu,))
    if np.any(f > upper + 1e-9):
        bad = np.argwhere(f > upper + 1e-9)[0]
        raise SimulationError(f"forces_n exceeds the actuator range (max {upper.tolist()} N): "
                              f"{f[tuple(bad)]:.4g} N at index {tuple(bad)}")


def rollout(mx: mjx.Model, forces_n: jax.Array, qpos0=None, qvel0=None) -> Trajectory:
    """Simulate ``T`` steps under tendon tensions ``forces_n [T, 4]`` (N; FS, IO, FP, ED).

    Args:
      mx: the MJX model (from :func:`to_mjx`); its array fields may be traced, so
        gradients flow to parameters such as ``dof_damping`` or ``body_mass``.
      forces_n: ``[T, 4]`` tensions, zero-order hold, one row per ``mx.opt.timestep``.
      qpos0, qvel0: initial state ``[nq]``, ``[nv]``; default: ``mx``'s qpos0, at rest.

    Returns:
      a :class:`Trajectory` of ``T`` samples (sample ``k`` at ``t = k*dt``).
    """
    check_forces(forces_n, nu=mx.nu)
    d0 = mjx.make_data(mx)
    forces_n = jnp.asarray(forces_n, dtype=d0.qpos.dtype)
    qpos0 = d0.qpos if qpos0 is None else jnp.asarray(qpos0, d0.qpos.dtype)
    qvel0 = d0.qvel if qvel0 is None else jnp.asarray(qvel0, d0.qvel.dtype)

    tip = mjx.name2id(mx, mujoco.mjtObj.mjOBJ_SITE, "fingertip")
    joint_bodies = [mjx.name2id(mx, mujoco.mjtObj.mjOBJ_BODY, b) for b in C.BODIES]
    finger_qadr = np.array([mx.jnt_qposadr[mjx.name2id(mx, mujoco.mjtObj.mjOBJ_JOINT, j)] for j in C.JOINTS])
    finger_vadr = np.array([mx.jnt_dofadr[mjx.name2id(mx, mujoco.mjtObj.mjOBJ_JOINT, j)] for j in C.JOINTS])

    def step(carry, ctrl):
        qpos, qvel, warm = carry
        d = d0.replace(qpos=qpos, qvel=qvel, qacc_warmstart=warm, ctrl=ctrl)
        d = mjx.step(mx, d)
        # After mjx.step, positions/lengths/forces are those of the forward pass at
        # the start of the step, i.e. of the input state (qpos, qvel).
        xz = jnp.concatenate([d.xpos[jnp.array(joint_bodies)], d.site_xpos[tip][None]], axis=0)[:, ::2]
        sample = (qpos, qvel, xz, d.ten_length, d.actuator_force)
        return (d.qpos, d.qvel, d.qacc_warmstart), sample

    carry0 = (qpos0, qvel0, d0.qacc_warmstart)
    _, (qpos, qvel, xz, ten_len, act_force) = jax.lax.scan(step, carry0, forces_n)
    n = forces_n.shape[0]
    return Trajectory(
        time_s=jnp.arange(n, dtype=qpos.dtype) * mx.opt.timestep,
        qpos=qpos,
        qvel=qvel,
        q_rad=qpos[:, finger_qadr],
        qdot_rad_s=qvel[:, finger_vadr],
        tip_xz_m=xz[:, -1],
        joints_xz_m=xz,
        tendon_length_m=ten_len,
        tendon_force_n=act_force,
    )


rollout_jit = jax.jit(rollout)
"""``jax.jit(rollout)``: compiled once per model structure and horizon."""


def rollout_c(m: mujoco.MjModel, forces_n, qpos0=None, qvel0=None) -> Trajectory:
    """The same rollout with C MuJoCo (``mj_step``), for checks and as a baseline."""
    check_forces(forces_n, nu=m.nu)
    f = np.asarray(forces_n, dtype=np.float64)
    d = mujoco.MjData(m)
    if qpos0 is not None:
        d.qpos[:] = qpos0
    if qvel0 is not None:
        d.qvel[:] = qvel0
    tip = m.site("fingertip").id
    bodies = [m.body(b).id for b in C.BODIES]
    qadr = [m.joint(j).qposadr[0] for j in C.JOINTS]
    vadr = [m.joint(j).dofadr[0] for j in C.JOINTS]
    out = {k: [] for k in ("qpos", "qvel", "xz", "len", "force")}
    for ctrl in f:
        d.ctrl[:] = ctrl
        qpos, qvel = d.qpos.copy(), d.qvel.copy()
        mujoco.mj_step(m, d)
        out["qpos"].append(qpos)
        out["qvel"].append(qvel)
        out["xz"].append(np.concatenate([d.xpos[bodies], d.site_xpos[tip][None]])[:, ::2])
        out["len"].append(d.ten_length.copy())
        out["force"].append(d.actuator_force.copy())
    qpos, qvel = np.array(out["qpos"]), np.array(out["qvel"])
    xz = np.array(out["xz"])
    return Trajectory(
        time_s=np.arange(len(f)) * m.opt.timestep, qpos=qpos, qvel=qvel,
        q_rad=qpos[:, qadr], qdot_rad_s=qvel[:, vadr], tip_xz_m=xz[:, -1], joints_xz_m=xz,
        tendon_length_m=np.array(out["len"]), tendon_force_n=np.array(out["force"]),
    )
