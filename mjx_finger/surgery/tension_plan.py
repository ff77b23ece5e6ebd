"""A keystroke found by optimising the tensions themselves, from an attempt that nearly pressed.

The posture controller (:mod:`controller`) chooses its tensions step by step; where a weak finger
saturates on the way, it stalls short of the bottom.  Here the tensions are the unknowns: each
tendon's tension at ``knots`` times over the attempt's duration (linear in between, within
``0 .. max force``), started from what the attempt applied, and moved by bounded least squares
(:func:`mujoco.minimize.least_squares`, a finite-difference Jacobian of C-MuJoCo rollouts) to

* keep the key at ``target_fraction`` of its stroke over a window of ``window_s`` around where
  the attempt went deepest,
* have it back above 15 % of its stroke over the last 0.1 s,
* with a small cost on every tension (as a fraction of its maximum).

Stages lengthen the window (a short hold first, then the whole ``hold_s``).  Each rollout is an
open-loop replay of the tensions, so the record is exactly what was applied; the first one that
presses ends the optimisation.  The Jacobian's rollouts run together in C
(:func:`mujoco.rollout.rollout`, the same steps as a Python loop of ``mj_step``).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable

import mujoco
import mujoco.minimize
import numpy as np
from mujoco import rollout

from mjx_finger.surgery.bound import max_ctrl_n
from mjx_finger.surgery.posture_controller import PressRecord


@dataclasses.dataclass(frozen=True)
class TrajectoryConfig:
    """Options of :func:`optimise_tensions` (the defaults are the recipe)."""

    knots: int = 16
    """Tension values per tendon over the attempt's duration."""
    target_fraction: float = 0.99
    """The key depth asked for over the window, as a fraction of its stroke."""
    windows_s: tuple = (0.12, 0.26)
    """The hold windows of the stages (s), in order."""
    max_iter: int = 60
    """Least-squares iterations per stage."""
    fd_step: float = 1e-3
    """Finite-difference step (fraction of a tendon's maximum)."""
    effort_weight: float = 0.003
    released_fraction: float = 0.15
    """The key depth asked for over the last 0.1 s, as a fraction of its stroke."""
    after_deepest_s: float = 0.8
    """The seed is cut this long after it went deepest (time for the hold and the release)."""
    threads: int = 1
    """Threads of the batched rollouts (a study already runs one variant per core)."""


HOLD_FLOOR = 0.9
"""Rollouts shallower than this fraction of the stroke are not checked for a press."""


class _Found(Exception):
    def __init__(self, record):
        self.record = record


def open_loop(m: mujoco.MjModel, qpos0, qvel0, ctrl_n: np.ndarray) -> PressRecord:
    """Replay ``ctrl_n [T, nu]`` from ``(qpos0, qvel0)``: ``mj_forward``, then per step the
    control is set and ``mj_step`` called (as :func:`controller.simulate_press` records)."""
    d = mujoco.MjData(m)
    d.qpos[:] = qpos0
    d.qvel[:] = qvel0
    mujoco.mj_forward(m, d)
    key = m.joint("key")
    adr = m.jnt_qposadr[key.id]
    T = len(ctrl_n)
    qpos = np.zeros((T, m.nq))
    for i in range(T):
        d.ctrl[:] = ctrl_n[i]
        mujoco.mj_step(m, d)
        qpos[i] = d.qpos
    return PressRecord(time_s=(np.arange(T) + 1) * m.opt.timestep, ctrl_n=np.asarray(ctrl_n, dtype=float), qpos=qpos,
                       key_depth_m=-qpos[:, adr], stroke_m=float(-m.jnt_range[key.id][0]))


def batched_rollout_fn(m: mujoco.MjModel, datas, qpos0, qvel0, ctrl: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(qpos [B, T, nq], key depth [B, T])`` of the open-loop rollouts of ``ctrl [B, T, nu]``."""
    d = datas[0]
    d.qpos[:] = qpos0
    d.qvel[:] = qvel0
    d.time = 0.0
    mujoco.mj_forward(m, d)
    spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
    state0 = np.zeros(mujoco.mj_stateSize(m, spec))
    mujoco.mj_getState(m, d, state0, spec)
    states, _ = rollout.rollout(m, datas, state0[None], ctrl)
    qpos = states[:, :, 1:1 + m.nq]  # FULLPHYSICS: time, qpos, qvel, act, ...
    return qpos, -qpos[:, :, m.jnt_qposadr[m.joint("key").id]]


def optimise_tensions(m: mujoco.MjModel, qpos0, qvel0, seed: PressRecord, is_pressed: Callable[[PressRecord], bool],
                      config: TrajectoryConfig = TrajectoryConfig(), budget=None,
                      progress_fn: Callable[[PressRecord], None] | None = None) -> tuple[PressRecord, bool]:
    """``(record, pressed)``: the first rollout for which ``is_pressed(record)`` holds, else the
    deepest one, optimising from ``seed``'s tensions (the module docstring).  ``budget``: a
    :class:`search.Budget` (``spend(steps)``, ``exhausted()``): every rollout's steps are spent
    from it, and it stops with what it has once the budget is exhausted.  ``progress_fn`` after
    each stage."""
    dt = m.opt.timestep
    upper = max_ctrl_n(m)
    live = np.where(upper > 0)[0]
    T = min(len(seed.ctrl_n), int(np.argmax(seed.key_depth_m)) + int(round(config.after_deepest_s / dt)))
    times = (np.arange(T) + 1) * dt
    knot_t = np.linspace(times[0], times[-1], config.knots)
    stroke = seed.stroke_m
    datas = [mujoco.MjData(m) for _ in range(max(1, config.threads))]

    def ctrl_of(X):  # [n, B] -> [B, T, nu]
        values = X.T.reshape(X.shape[1], config.knots, len(live)) * upper[live]
        ctrl = np.zeros((X.shape[1], T, m.nu))
        for j, a in enumerate(live):
            for b in range(X.shape[1]):
                ctrl[b, :, a] = np.interp(times, knot_t, values[b, :, j])
        return ctrl

    def record(ctrl, qpos, depth) -> PressRecord:
        return PressRecord(time_s=times.copy(), ctrl_n=ctrl, qpos=qpos, key_depth_m=depth, stroke_m=stroke)

    x = np.clip(np.stack([np.interp(knot_t, times, seed.ctrl_n[:T, a]) / upper[a] for a in live], axis=1), 0.0, 1.0).ravel()
    best = record(seed.ctrl_n[:T], seed.qpos[:T], seed.key_depth_m[:T])
    current = best
    tail = max(1, int(round(0.1 / dt)))
    for window_s in config.windows_s:
        n_win = max(1, int(round(window_s / dt)))
        deepest = int(np.argmax(current.key_depth_m))
        start = int(np.clip(deepest - n_win // 2, 0, max(0, T - n_win - tail)))

        def residual(X, start=start, n_win=n_win):
            nonlocal best
            if budget is not None and budget.exhausted():
                raise TimeoutError
            ctrl = ctrl_of(X)
            qpos, depth = batched_rollout_fn(m, datas, qpos0, qvel0, ctrl)
            if budget is not None:
                budget.spend(ctrl.shape[0] * ctrl.shape[1])
            for b in np.argsort(-depth.max(axis=1)):
                rec = record(ctrl[b], qpos[b], depth[b])
                if is_pressed(rec):
                    raise _Found(rec)
                if rec.key_depth_m.max() > best.key_depth_m.max():
                    best = rec
                if depth[b].max() < HOLD_FLOOR * stroke:
                    break  # the rest are shallower still: none presses
            out = [np.maximum(0.0, config.target_fraction * stroke - depth[:, start:start + n_win]) / stroke,
                   np.maximum(0.0, depth[:, -tail:] - config.released_fraction * stroke) / stroke,
                   config.effort_weight * X.T]
            return np.concatenate(out, axis=1).T

        try:
            x, _ = mujoco.minimize.least_squares(x, residual, bounds=(np.zeros_like(x), np.ones_like(x)),
                                                 eps=config.fd_step, max_iter=config.max_iter, verbose=0)
        except _Found as found:
            return _exact(m, qpos0, qvel0, found.record, is_pressed)
        except TimeoutError:
            return best, False
        ctrl = ctrl_of(x[:, None])
        qpos, depth = batched_rollout_fn(m, datas, qpos0, qvel0, ctrl)
        current = record(ctrl[0], qpos[0], depth[0])
        if progress_fn is not None:
            progress_fn(current)
    return best, False



def _exact(m, qpos0, qvel0, rec: PressRecord, is_pressed) -> tuple[PressRecord, bool]:
    """The press replayed step by step in Python (as a reader of its files does), and whether it
    still presses there."""
    again = open_loop(m, qpos0, qvel0, rec.ctrl_n)
    return again, bool(is_pressed(again))
