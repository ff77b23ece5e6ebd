"""Roll the finger out in MJX: pure, ``jit``-able, ``vmap``-able, differentiable.

Time convention: ``forces_n[k]`` is held during ``[k*dt, (k+1)*dt)`` (zero-order
hold, one row per step) and sample ``k`` of the returned :class:`Trajectory`
is the state at ``t = k*dt`` *before* force ``k`` acts; sample 0 is the initial
state.  So a 1 s reference at 1 ms has 1001 force rows and 1001 samples, the
last one at exactly 1 s (the thesis' ``interval = arange(0, tmax + dt, dt)``).

Solver options (set in the MJCF, documented in ``docs/model.md``): Euler
integrator with implicit joint damping, Newton solver run to convergence
(``iterations = 4``, the finger needs at most 2), float64.  Each step is
:func:`mjx_finger.sim.constraint_solve.step`: MJX's step whose constraint solve is
differentiated at its solution (the implicit function theorem), not through the
solver's iterations, whose derivative is wrong while a joint rests on its limit
(``docs/gradients.md``).
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
from mujoco import mjx

from mjx_finger.model import constants as C
from mjx_finger.sim import constraint_solve
from mjx_finger.sim.adjoint import DEFAULT_CHUNK, scan_with_jacobian_vjp
from mjx_finger.model.fixed_tendons import (actuator_force_columns, ctrl_from_forces, finger_lengths, finger_tendon_ids,
                                      max_forces_n)
from mjx_finger.trajectory import Trajectory

KEY_JOINT = "key"
"""The piano key's slide joint (``load_model(piano_key=True)``); its depth is ``-qpos``."""


class SimulationError(ValueError):
    """Bad rollout input (forces, state) or a diverged simulation; the message names the
    problem and the fix."""


MAX_JOINT_SPEED_RAD_S = 500.0
"""A joint (or the key, in m/s) moving faster than this has diverged: the finger's fastest
movements in the thesis stay below 30 rad/s."""


def _divergence_message(t_s: float, what: str) -> str:
    return (f"the simulation diverged at t = {t_s:.4g} s: {what}. Use a shorter timestep "
            f"(timestep_s), smoother forces or less extreme model parameters")


def check_trajectory(tr: Trajectory, max_speed_rad_s: float = MAX_JOINT_SPEED_RAD_S) -> Trajectory:
    """Return ``tr`` unchanged if it is sane, else raise :class:`SimulationError` naming the
    first bad sample: a NaN/inf state or a speed above ``max_speed_rad_s``.

    MJX (under ``jit``) cannot raise, so a diverged MJX rollout comes back as numbers;
    call this on its result at the edge (:func:`rollout_checked` does)."""
    qpos, qvel = np.asarray(tr.qpos), np.asarray(tr.qvel)
    t = np.asarray(tr.time_s)
    if qpos.ndim != 2:
        raise ValueError(f"check_trajectory takes one unbatched trajectory, got qpos shape {qpos.shape}")
    bad_value = ~(np.isfinite(qpos).all(axis=1) & np.isfinite(qvel).all(axis=1))
    with np.errstate(invalid="ignore"):
        too_fast = np.nan_to_num(np.abs(qvel), nan=0.0).max(axis=1) > max_speed_rad_s
    if bad_value.any() or too_fast.any():
        k = int(np.argmax(bad_value | too_fast))
        what = ("the state became NaN or inf" if bad_value[k] else
                f"a joint moves at {np.abs(qvel[k]).max():.3g} rad/s (bound {max_speed_rad_s:g})")
        raise SimulationError(_divergence_message(float(t[k]), f"sample {k}, {what}"))
    return tr


def to_mjx(m: mujoco.MjModel) -> mjx.Model:
    """Put a compiled ``MjModel`` on the JAX device as an ``mjx.Model`` (a pytree): this
    process's first device (MJX's own default, ``jax.devices()[0]``, is process 0's in a
    multi-process run, ``mjx_finger.distributed``)."""
    return mjx.put_model(m, device=jax.local_devices()[0])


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


GRADIENTS = ("reverse", "remat", "jacobian", "inline")
"""How :func:`rollout` is differentiated: ``"reverse"`` (JAX reverse mode through every
``mjx.step``; gradients reach every input, the model's parameters included), ``"remat"``
(the same with ``jax.checkpoint`` around each step: the backward pass recomputes a step's
internals instead of storing them, so wide batches fit in an accelerator's memory; the same
gradient as ``"reverse"``),
``"jacobian"`` (:mod:`mjx_finger.sim.adjoint`: per-step forward-mode Jacobians, taken for
all steps at once after the forward pass, and the adjoint recursion; the same gradient
w.r.t. the forces and the initial state, none w.r.t. the model; on the CPU the faster one, alone and in batches:
``docs/benchmarks.md``) or ``"inline"`` (the same
rule with each step's Jacobians taken inside the forward pass, ``adjoint.SCHEDULES``:
about half the trace and compile time, about twice the run time; for short runs)."""

JACOBIAN_SCHEDULES = {"jacobian": "batched", "inline": "inline"}
"""The gradient rules that run the adjoint recursion and the Jacobian schedule of each
(``adjoint.SCHEDULES``)."""

JACOBIAN_STEPS_PER_BATCH = 1024
"""With ``gradient="jacobian"`` under ``vmap`` over ``N`` rollouts, each vectorised Jacobian
batch holds ``N x jacobian_chunk`` steps; XLA:CPU was seen to hang (all threads parked)
at 4096 (N = 64, chunk 64) and runs at 1024-2048.  :func:`jacobian_chunk_for_batch`
keeps the product at this many on the CPU."""

JACOBIAN_STEPS_PER_BATCH_ACCELERATOR = 8192
"""The same on a GPU/TPU, where wide batches pay: on an H100 at N = 1024 chunks of 8
(8192 steps) gave 872 gradients/s against 427 with chunks of 1 (``docs/benchmarks.md``)."""


def jacobian_chunk_for_batch(n_rollouts: int, backend: str | None = None) -> int:
    """Steps per vectorised Jacobian batch for a ``vmap`` over ``n_rollouts`` rollouts (the
    ``jacobian_chunk`` of :func:`rollout`): :data:`JACOBIAN_STEPS_PER_BATCH` (CPU) or
    :data:`JACOBIAN_STEPS_PER_BATCH_ACCELERATOR` (``backend`` other than ``"cpu"``;
    None: JAX's default backend) divided by ``n_rollouts``, capped at the
    single-rollout default (``adjoint.DEFAULT_CHUNK``), at least 1."""
    backend = jax.default_backend() if backend is None else backend
    steps = JACOBIAN_STEPS_PER_BATCH if backend == "cpu" else JACOBIAN_STEPS_PER_BATCH_ACCELERATOR
    return max(1, min(DEFAULT_CHUNK, steps // max(1, int(n_rollouts))))


def rollout(mx: mjx.Model, forces_n: jax.Array, qpos0=None, qvel0=None, reflex=None,
            gradient: str = "reverse", jacobian_chunk: int | None = None) -> Trajectory:
    """Simulate ``T`` steps under tendon tensions ``forces_n [T, 4]`` (N; FS, IO, FP, ED).

    Args:
      mx: the MJX model (from :func:`to_mjx`); its array fields may be traced, so
        gradients flow to parameters such as ``dof_damping`` or ``body_mass``.
      forces_n: ``[T, 4]`` tensions, zero-order hold, one row per ``mx.opt.timestep``.
      qpos0, qvel0: initial state ``[nq]``, ``[nv]``; default: ``mx``'s qpos0, at rest.
      reflex: a :class:`mjx_finger.control.reflex.Reflex`, or None: then ``forces_n`` is the
        feedforward and the stretch reflex adds feedback (closed loop); the applied
        tensions are in the result's ``tendon_force_n``.
      gradient: ``"reverse"``, ``"remat"``, ``"jacobian"`` or ``"inline"`` (see :data:`GRADIENTS`); the
        values are identical, only the derivative rule differs.  With ``"jacobian"`` and
        ``"inline"`` no gradient flows to ``mx`` or ``reflex``.
      jacobian_chunk: with ``"jacobian"``, steps per vectorised Jacobian batch (None:
        ``adjoint.DEFAULT_CHUNK``, 64); under ``vmap`` use :func:`jacobian_chunk_for_batch`.

    Returns:
      a :class:`Trajectory` of ``T`` samples (sample ``k`` at ``t = k*dt``).
    """
    check_forces(forces_n)
    if gradient not in GRADIENTS:
        raise SimulationError(f"unknown gradient {gradient!r}; choose one of {GRADIENTS}")
    d0 = mjx.make_data(mx)
    forces_n = jnp.asarray(forces_n, dtype=d0.qpos.dtype)
    qpos0 = d0.qpos if qpos0 is None else jnp.asarray(qpos0, d0.qpos.dtype)
    qvel0 = d0.qvel if qvel0 is None else jnp.asarray(qvel0, d0.qvel.dtype)

    ids = FingerIds.of(mx)
    max_force = max_forces_n(mx)

    def step(args, carry, ctrl, k):
        mx, reflex, d0 = args
        if reflex is None:
            qpos, qvel, warm = carry
        else:
            qpos, qvel, warm, length, length_before = carry
            ctrl = reflex.tension(k, ctrl, ids.lengths(length), ids.lengths(length_before), max_force)
        d, sample = step_and_sample(mx, d0, ids, qpos, qvel, warm, ctrl)
        if reflex is None:
            return (d.qpos, d.qvel, d.qacc_warmstart), sample
        return (d.qpos, d.qvel, d.qacc_warmstart, d.ten_length, length), sample

    n = forces_n.shape[0]
    carry0 = (qpos0, qvel0, d0.qacc_warmstart)
    if reflex is not None:  # the reflex feeds back the tendon lengths of the last two steps
        carry0 = carry0 + (d0.ten_length, d0.ten_length)
    ks = jnp.arange(n)
    args = (mx, reflex, d0)  # the step's constants (no gradient to them with "jacobian")
    if gradient in JACOBIAN_SCHEDULES:
        samples = scan_with_jacobian_vjp(step, args, carry0, forces_n, ks, chunk=jacobian_chunk,
                                         tangent_groups=tangent_groups(len(carry0)),
                                         schedule=JACOBIAN_SCHEDULES[gradient])
    else:
        body = remat_if(gradient, lambda c, x: step(args, c, *x))
        samples = jax.lax.scan(body, carry0, (forces_n, ks))[1]
    return trajectory_from_samples(mx, ids, samples)


def remat_if(gradient: str, body):
    """``body`` wrapped in ``jax.checkpoint`` when ``gradient == "remat"``, else ``body``."""
    return jax.checkpoint(body) if gradient == "remat" else body


def tangent_groups(n_carry: int):
    """The ``jacobian`` rule's forward-mode passes: qpos apart (it alone drives the kinematics
    and the tendons), every other carry leaf and the forces in a second pass (1.4x faster
    than one pass on the CPU)."""
    return ((0,), tuple(range(1, n_carry + 1)))


@dataclasses.dataclass(frozen=True)
class FingerIds:
    """Static indices into an MJX model's arrays (numpy; built once per model structure)."""

    tip_site: int
    joint_bodies: np.ndarray  # MCP, PIP, DIP bodies
    qadr: np.ndarray  # finger joints' qpos addresses
    vadr: np.ndarray  # finger joints' qvel addresses
    key_qadr: int | None  # the piano key's qpos address, None without a key
    tendons: np.ndarray  # FS, IO, FP, ED tendon ids
    ed_twin: int = -1  # the ED's split-off T-string tendon (fixed_tendons.split_ed), -1 if none
    force_columns: np.ndarray | None = None  # per actuator, its tension column (None: the four in order)

    @classmethod
    def of(cls, mx: mjx.Model) -> "FingerIds":
        def jid(name):
            return mjx.name2id(mx, mujoco.mjtObj.mjOBJ_JOINT, name)

        key = jid(KEY_JOINT)
        tendons, twin = finger_tendon_ids(mx)
        return cls(
            tip_site=mjx.name2id(mx, mujoco.mjtObj.mjOBJ_SITE, "fingertip"),
            joint_bodies=np.array([mjx.name2id(mx, mujoco.mjtObj.mjOBJ_BODY, b) for b in C.BODIES]),
            qadr=np.array([mx.jnt_qposadr[jid(j)] for j in C.JOINTS]),
            vadr=np.array([mx.jnt_dofadr[jid(j)] for j in C.JOINTS]),
            key_qadr=int(mx.jnt_qposadr[key]) if key >= 0 else None,
            tendons=tendons,
            ed_twin=twin,
            force_columns=actuator_force_columns(mx),
        )

    def lengths(self, ten_length):
        """The four finger tendons' lengths ``[..., 4]`` from ``ten_length [..., ntendon]``."""
        return finger_lengths(ten_length, self.tendons, self.ed_twin)


def step_and_sample(mx, d0, ids: FingerIds, qpos, qvel, warm, ctrl, qfrc_applied=None):
    """One step from ``(qpos, qvel)`` (warm start ``warm``) under actuator controls ``ctrl``
    (N): ``(d_next, sample)``, the sample being the *input* state's ``(qpos, qvel, joints and
    tip x-z [4, 2], tendon lengths, actuator forces)`` (after the step, MJX's positions,
    lengths and forces are those of the forward pass at its start).  ``qfrc_applied``
    ``[nv]``: generalised forces applied during the step (N m; a push)."""
    d = d0.replace(qpos=qpos, qvel=qvel, qacc_warmstart=warm, ctrl=ctrl_from_forces(ctrl, ids.force_columns))
    if qfrc_applied is not None:
        d = d.replace(qfrc_applied=qfrc_applied)
    d = constraint_solve.step(mx, d)
    xz = jnp.concatenate([d.xpos[jnp.array(ids.joint_bodies)], d.site_xpos[ids.tip_site][None]], axis=0)[:, ::2]
    return d, (qpos, qvel, xz, ids.lengths(d.ten_length), d.actuator_force[:len(C.TENDONS)])


def trajectory_from_samples(mx, ids: FingerIds, samples) -> Trajectory:
    """The :class:`Trajectory` of stacked :func:`step_and_sample` samples ``[T, ...]``."""
    qpos, qvel, xz, ten_len, act_force = samples
    n = qpos.shape[0]
    return Trajectory(
        time_s=jnp.arange(n, dtype=qpos.dtype) * mx.opt.timestep,
        qpos=qpos,
        qvel=qvel,
        q_rad=qpos[:, ids.qadr],
        qdot_rad_s=qvel[:, ids.vadr],
        tip_xz_m=xz[:, -1],
        joints_xz_m=xz,
        tendon_length_m=ten_len,
        tendon_force_n=act_force,
        key_depth_m=-qpos[:, ids.key_qadr] if ids.key_qadr is not None else None,
    )


rollout_jit = jax.jit(rollout, static_argnames=("gradient", "jacobian_chunk"))
"""``jax.jit(rollout)``: compiled once per model structure and horizon."""


def rollout_checked(mx: mjx.Model, forces_n, qpos0=None, qvel0=None,
                    max_speed_rad_s: float = MAX_JOINT_SPEED_RAD_S) -> Trajectory:
    """:func:`rollout_jit` followed by :func:`check_trajectory` (one trajectory, not batched):
    a diverged simulation raises :class:`SimulationError` instead of returning numbers."""
    return check_trajectory(rollout_jit(mx, forces_n, qpos0, qvel0), max_speed_rad_s)


def rollout_c(m: mujoco.MjModel, forces_n, qpos0=None, qvel0=None,
              max_speed_rad_s: float = MAX_JOINT_SPEED_RAD_S, reflex=None, control=None) -> Trajectory:
    """The same rollout with C MuJoCo (``mj_step``), for checks and as a baseline.

    Raises :class:`SimulationError` at the step where the simulation diverges (a
    speed above ``max_speed_rad_s``, a NaN/inf state, or MuJoCo's own bad-acceleration
    reset), instead of returning the numbers.  ``reflex``: as in :func:`rollout`.
    ``control``: a closed-loop hook ``control(k, data) -> ctrl [nu]`` called before step
    ``k`` with the ``MjData`` (the state at ``t = k dt``; it may also set
    ``data.qfrc_applied``); its result (four tensions) replaces force row ``k``."""
    check_forces(forces_n)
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
    bad_qacc = int(mujoco.mjtWarning.mjWARN_BADQACC)
    tendons, twin = finger_tendon_ids(m)
    columns = actuator_force_columns(m)
    if reflex is not None:
        reflex = reflex.to_numpy()
        max_force = max_forces_n(m)
    length = length_before = np.zeros(len(tendons))
    for k, ctrl in enumerate(f):
        if reflex is not None:
            ctrl = reflex.tension(k, ctrl, length, length_before, max_force, xp=np)
        if control is not None:
            ctrl = control(k, d)
        d.ctrl[:] = ctrl_from_forces(np.asarray(ctrl), columns)
        qpos, qvel = d.qpos.copy(), d.qvel.copy()
        mujoco.mj_step(m, d)
        if d.warning[bad_qacc].number > 0:
            raise SimulationError(_divergence_message(k * m.opt.timestep, f"step {k}, MuJoCo found a "
                                                      "non-finite acceleration and reset the state"))
        speed = np.abs(d.qvel).max(initial=0.0)
        if not speed <= max_speed_rad_s:  # also catches NaN
            raise SimulationError(_divergence_message((k + 1) * m.opt.timestep, f"step {k}, a joint moves at "
                                                      f"{speed:.3g} rad/s (bound {max_speed_rad_s:g})"))
        out["qpos"].append(qpos)
        out["qvel"].append(qvel)
        out["xz"].append(np.concatenate([d.xpos[bodies], d.site_xpos[tip][None]])[:, ::2])
        length_before, length = length, finger_lengths(d.ten_length, tendons, twin)
        out["len"].append(length)
        out["force"].append(d.actuator_force[:len(C.TENDONS)].copy())
    qpos, qvel = np.array(out["qpos"]), np.array(out["qvel"])
    xz = np.array(out["xz"])
    return Trajectory(
        time_s=np.arange(len(f)) * m.opt.timestep, qpos=qpos, qvel=qvel,
        q_rad=qpos[:, qadr], qdot_rad_s=qvel[:, vadr], tip_xz_m=xz[:, -1], joints_xz_m=xz,
        tendon_length_m=np.array(out["len"]), tendon_force_n=np.array(out["force"]),
        key_depth_m=-qpos[:, m.joint(KEY_JOINT).qposadr[0]] if has_piano_key(m) else None,
    )


def has_piano_key(m: mujoco.MjModel) -> bool:
    """Whether ``m`` has the piano key's joint (``load_model(piano_key=True)``)."""
    return mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, KEY_JOINT) >= 0
