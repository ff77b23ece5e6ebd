"""A physics-based first guess of the tendon forces for a movement.

Gradient descent from a poor start gets stuck on long, oscillating targets (the
thesis' sine and circle failed).  A good start removes most of the problem:

1. joint angles for the movement: given, or from the fingertip path by damped
   least-squares inverse kinematics (redundant: 3 joints for 2 coordinates, so
   the step closest to the previous posture is taken);
2. the joint torques that produce them: MuJoCo's *discrete-time* inverse
   dynamics (``mj_inverse`` with ``mjENBL_INVDISCRETE``, so it inverts exactly
   the Euler step the forward simulation takes, joint limits included);
3. non-negative tendon tensions for those torques: a small bounded least-squares
   problem per step (4 tensions, 3 torques), regularised toward low forces.

The trainer fits its spline to these forces and polishes them with gradients
through MJX.  Everything here runs in C MuJoCo/numpy in well under a second.
"""

from __future__ import annotations

import mujoco
import numpy as np

from mjx_finger import constants as C


def planar_tip(q_rad, lengths_m=C.LENGTHS_M) -> np.ndarray:
    """Fingertip x-z (m) for joint angles ``q [..., 3]`` (flexion +)."""
    cum = np.cumsum(q_rad, axis=-1)
    lengths = np.asarray(lengths_m)
    return np.stack([(lengths * np.cos(cum)).sum(-1), -(lengths * np.sin(cum)).sum(-1)], axis=-1)


def planar_joints(q_rad, lengths_m=C.LENGTHS_M) -> np.ndarray:
    """MCP, PIP, DIP and fingertip x-z ``[..., 4, 2]`` (m) for joint angles ``q [..., 3]``."""
    cum = np.cumsum(np.asarray(q_rad, dtype=float), axis=-1)
    lengths = np.asarray(lengths_m)
    seg = np.stack([lengths * np.cos(cum), -lengths * np.sin(cum)], axis=-1)  # [..., 3, 2]
    return np.concatenate([np.zeros_like(seg[..., :1, :]), np.cumsum(seg, axis=-2)], axis=-2)


def model_lengths_m(m: mujoco.MjModel) -> np.ndarray:
    """Proximal, middle and distal lengths (m) as the model has them (joint to joint, DIP to tip)."""
    return np.array([m.body("middle").pos[0], m.body("distal").pos[0], m.site("fingertip").pos[0]])


def _tip_jacobian(q, lengths):
    cum = np.cumsum(q)
    jac = np.zeros((2, 3))
    for j in range(3):
        jac[0, j] = -(lengths[j:] * np.sin(cum[j:])).sum()
        jac[1, j] = -(lengths[j:] * np.cos(cum[j:])).sum()
    return jac


def inverse_kinematics(tip_xz_m, q0_rad=None, *, m: mujoco.MjModel | None = None, damping: float = 1e-3,
                       iterations: int = 20) -> np.ndarray:
    """Joint angles ``[T, 3]`` (rad) whose fingertip follows ``tip_xz_m [T, 2]``.

    Damped least squares from the previous sample's solution (the first from
    ``q0_rad``, default straight), with a weak pull toward that previous posture
    for the redundant direction and joint angles clipped to the model's ranges.
    """
    lengths = np.asarray(C.LENGTHS_M)
    lo = np.deg2rad([C.JOINT_RANGE_DEG[j][0] for j in C.JOINTS])
    hi = np.deg2rad([C.JOINT_RANGE_DEG[j][1] for j in C.JOINTS])
    if m is not None:
        ids = [m.joint(j).id for j in C.JOINTS]
        lo, hi = m.jnt_range[ids, 0], m.jnt_range[ids, 1]
        lengths = model_lengths_m(m)
    q = np.zeros(3) if q0_rad is None else np.array(q0_rad, dtype=float)
    out = np.empty((len(tip_xz_m), 3))
    for k, target in enumerate(np.asarray(tip_xz_m, dtype=float)):
        q_prev = q.copy()
        for _ in range(iterations):
            err = target - planar_tip(q, lengths)
            jac = _tip_jacobian(q, lengths)
            # minimise |J dq - err|^2 + damping |q + dq - q_prev|^2
            lhs = jac.T @ jac + damping * np.eye(3)
            rhs = jac.T @ err - damping * (q - q_prev)
            dq = np.linalg.solve(lhs, rhs)
            q = np.clip(q + dq, lo, hi)
            if np.abs(dq).max() < 1e-12:
                break
        out[k] = q
    return out


def inverse_dynamics_torques(m: mujoco.MjModel, q_rad) -> np.ndarray:
    """Joint torques ``[T, 3]`` (N m) that make the Euler simulation follow ``q_rad [T, 3]``.

    Row ``k`` is the torque to apply during step ``k`` (from ``q[k]`` to ``q[k+1]``);
    the last row repeats the one before.  Velocities follow MuJoCo's
    semi-implicit Euler: ``v[k+1] = (q[k+1] - q[k]) / dt``, ``v[0] = 0``.
    """
    q_rad = np.asarray(q_rad, dtype=float)
    dt = m.opt.timestep
    qadr = [m.joint(j).qposadr[0] for j in C.JOINTS]
    dofs = [m.joint(j).dofadr[0] for j in C.JOINTS]
    v = np.zeros_like(q_rad)
    v[1:] = np.diff(q_rad, axis=0) / dt
    acc = np.zeros_like(q_rad)
    acc[:-1] = np.diff(v, axis=0) / dt
    flags = m.opt.enableflags
    m.opt.enableflags = flags | mujoco.mjtEnableBit.mjENBL_INVDISCRETE
    try:
        d = mujoco.MjData(m)
        tau = np.empty_like(q_rad)
        for k in range(len(q_rad)):
            d.qpos[qadr] = q_rad[k]
            d.qvel[dofs] = v[k]
            d.qacc[dofs] = acc[k]
            mujoco.mj_inverse(m, d)
            tau[k] = d.qfrc_inverse[dofs]
    finally:
        m.opt.enableflags = flags
    if len(tau) > 1:
        tau[-1] = tau[-2]
    return tau


def tendon_forces_for_torques(m: mujoco.MjModel, q_rad, tau, *, max_force_n=None, reg: float = 1e-6,
                              iterations: int = 2000) -> np.ndarray:
    """Tensions ``[T, 4]`` in ``[0, max]`` N with ``arms(q)^T F = tau``.

    With 4 tendons and 3 joints the exact solutions form a line ``F_p + s n``
    (``n`` spans the null space of the 3 x 4 arm matrix); the smallest-norm point
    of that line inside the bounds is taken.  Where no exact solution is inside
    the bounds (a torque the tendons cannot make), ``|A F - tau|^2 + reg |F|^2``
    is minimised by projected gradient instead.
    """
    from mjx_finger.moment_arms import moment_arms_c

    upper = np.broadcast_to(np.asarray(max_force_n if max_force_n is not None else m.actuator_ctrlrange[:, 1],
                                       dtype=float), (4,))
    tau = np.asarray(tau, dtype=float)
    A = np.transpose(moment_arms_c(m, q_rad), (0, 2, 1))  # [T, 3 joints, 4 tendons]: N m per N
    F = np.empty((len(tau), 4))
    for k in range(len(tau)):
        Ak = A[k]
        fp = np.linalg.lstsq(Ak, tau[k], rcond=None)[0]
        n = np.linalg.svd(Ak)[2][-1]
        # bounds 0 <= fp + s n <= upper, per component
        with np.errstate(divide="ignore", invalid="ignore"):
            lo_s = np.where(n > 0, -fp / n, np.where(n < 0, (upper - fp) / n, -np.inf))
            hi_s = np.where(n > 0, (upper - fp) / n, np.where(n < 0, -fp / n, np.inf))
        s_lo, s_hi = lo_s.max(), hi_s.min()
        exact = np.allclose(Ak @ fp, tau[k], atol=1e-9) and s_lo <= s_hi
        if exact:
            F[k] = np.clip(fp + np.clip(-(fp @ n) / (n @ n), s_lo, s_hi) * n, 0.0, upper)
            continue
        AtA = Ak.T @ Ak + reg * np.eye(4)
        step = 1.0 / np.linalg.eigvalsh(AtA)[-1]
        f = np.clip(fp, 0.0, upper)
        for _ in range(iterations):
            f = np.clip(f - step * (AtA @ f - Ak.T @ tau[k]), 0.0, upper)
        F[k] = f
    return F


def initial_forces(m: mujoco.MjModel, target, q0_rad=None) -> tuple[np.ndarray, np.ndarray]:
    """``(forces [T, 4] N, q [T, 3] rad)``: the first guess for a :class:`~mjx_finger.losses.Target`."""
    q = np.asarray(target.q_rad) if target.q_rad is not None else inverse_kinematics(
        np.asarray(target.tip_xz_m), q0_rad, m=m)
    tau = inverse_dynamics_torques(m, q)
    return tendon_forces_for_torques(m, q, tau), q
