"""Two keys under two fingers: "press this key, keep the neighbour's key up".

The hand (:func:`mjx_finger.hand.model.load_hand` with two fingers and a key under each) starts
at rest, straight, 75 mm above its keys.  The *presser* must hold its key at >= 95 % of the
stroke for >= ``hold_s`` within ``duration_s``; the *neighbour*'s key may go down at most
``neighbour_max_mm`` (2 mm) at any time; with ``neighbour_still_deg`` the neighbour's flexion
joints must also stay within that many degrees of their start (it stays where it was, ready).

:func:`optimise_press` finds the tensions: each actuator's tension at ``knots`` times (linear in
between, within ``0 .. max force``) moved by bounded least squares
(:func:`mujoco.minimize.least_squares`, a finite-difference Jacobian of C-MuJoCo rollouts run
together by :func:`mujoco.rollout.rollout`) from a start (default: every tension 0, so both
fingers drop onto their keys).  The residuals: the presser's key short of 99 % of its stroke over
the hold window, the neighbour's key below 1 mm, the neighbour's joints beyond 60 % of the still
band (when asked), a small cost on every tension.  Every candidate rollout is checked with
:func:`assess`; the first that meets the task ends the search and is replayed step by step
(:func:`mjx_finger.hand.sim.rollout_c`).

The sideways reach (:func:`reach_model`) is the same task with the presser's key one key pitch
away from the neighbour; its start (:func:`reach_start`) swings the finger over that key, since
from every tension 0 the pad misses it and the residual has no gradient.
"""

from __future__ import annotations

import dataclasses
import math
import time

import mujoco
import mujoco.minimize
import numpy as np
from mujoco import rollout as mj_rollout

from mjx_finger.hand.model import finger_joints, key_qpos_index, load_hand
from mjx_finger.hand.sim import rollout_c

FULL_PRESS_FRACTION = 0.95


@dataclasses.dataclass(frozen=True)
class PressTask:
    """The independence task (module docstring)."""

    presser: str = "index"
    neighbour: str = "middle"
    duration_s: float = 1.0
    hold_s: float = 0.2
    hold_window_s: tuple[float, float] = (0.55, 0.80)
    """Where the optimiser asks for the press (s); :func:`assess` accepts a hold anywhere."""
    neighbour_max_mm: float = 2.0
    neighbour_still_deg: float | None = None


@dataclasses.dataclass(frozen=True)
class OptimiserConfig:
    """Options of :func:`optimise_press`."""

    knots: int = 9
    max_iter: int = 40
    fd_step: float = 1e-3
    effort_weight: float = 0.003
    neighbour_weight: float = 3.0
    threads: int = 2
    time_budget_s: float = 540.0


@dataclasses.dataclass(frozen=True)
class Assessment:
    pressed: bool
    neighbour_up: bool
    neighbour_still: bool | None
    held_s: float
    presser_max_depth_mm: float
    neighbour_max_depth_mm: float
    neighbour_max_joint_deg: float

    @property
    def met(self) -> bool:
        return self.pressed and self.neighbour_up and self.neighbour_still is not False

    def as_dict(self) -> dict:
        return {**dataclasses.asdict(self), "met": self.met}


def task_model(juncturae_n_m: float = 0.0, *, timestep_s: float = 0.002, surgery=(),
               fingers: tuple[str, str] = ("index", "middle"), key_offsets_m=None) -> mujoco.MjModel:
    """The two-finger hand with a key under each finger (ab/adduction free), a key moved
    sideways by ``key_offsets_m`` (:func:`mjx_finger.hand.model.key_y_m`)."""
    return load_hand(fingers=fingers, piano_keys=True, timestep_s=timestep_s, juncturae_n_m=juncturae_n_m,
                     surgery=surgery, key_offsets_m=key_offsets_m)


REACH_OFFSETS_M = {"index": 0.047}
"""The sideways reach: the index's key one key pitch (the MCP spacing) away from the middle finger,
on its radial side."""
REACH_SLIP = "index_IOr"
"""The index's radial slip, on its side away from the middle finger (+y in ``models/hand.xml``)."""


def reach_model(**options) -> mujoco.MjModel:
    """:func:`task_model` with the index's key moved by :data:`REACH_OFFSETS_M`."""
    return task_model(key_offsets_m=REACH_OFFSETS_M, **options)


def reach_start(m: mujoco.MjModel, slip_n: float, knots: int = 9) -> np.ndarray:
    """Knot values for :func:`optimise_press` with :data:`REACH_SLIP` at ``slip_n`` at every knot,
    every other tension 0: from every tension 0 the pad misses the offset key and the residual
    has no gradient; the slip swings the finger over it."""
    live = list(live_actuators(m))
    a = m.actuator(REACH_SLIP).id
    x0 = np.zeros((knots, len(live)))
    x0[:, live.index(a)] = slip_n / m.actuator_ctrlrange[a, 1]
    return x0.ravel()


def flexion_qpos(m: mujoco.MjModel, finger: str) -> np.ndarray:
    """Indices into ``qpos`` of ``finger``'s flexion joints (MCP, PIP, DIP; not the ab/adduction)."""
    return np.array([m.joint(j).qposadr[0] for j in finger_joints(m, finger) if not j.endswith("_abd")])


def longest_run_s(mask: np.ndarray, dt_s: float) -> float:
    """Length (s) of the longest run of True in ``mask``."""
    best = run = 0
    for v in mask:
        run = run + 1 if v else 0
        best = max(best, run)
    return best * dt_s


def assess(m: mujoco.MjModel, task: PressTask, qpos: np.ndarray) -> Assessment:
    """Whether the trajectory ``qpos [T, nq]`` meets ``task``."""
    stroke = -float(m.jnt_range[m.joint(f"{task.presser}_key").id][0])
    dp = -qpos[:, key_qpos_index(m, task.presser)]
    dn = -qpos[:, key_qpos_index(m, task.neighbour)]
    held = longest_run_s(dp >= FULL_PRESS_FRACTION * stroke, m.opt.timestep)
    nj = flexion_qpos(m, task.neighbour)
    dev_deg = float(np.degrees(np.abs(qpos[:, nj] - qpos[0, nj]).max()))
    still = None if task.neighbour_still_deg is None else dev_deg <= task.neighbour_still_deg
    return Assessment(pressed=held >= task.hold_s - 1e-9, neighbour_up=float(dn.max()) <= task.neighbour_max_mm * 1e-3,
                      neighbour_still=still, held_s=held, presser_max_depth_mm=1e3 * float(dp.max()),
                      neighbour_max_depth_mm=1e3 * float(dn.max()), neighbour_max_joint_deg=dev_deg)


def live_actuators(m: mujoco.MjModel) -> np.ndarray:
    """The actuators the knots move (gain != 0: a cut one transmits nothing), in order."""
    return np.where(m.actuator_ctrlrange[:, 1] * (m.actuator_gainprm[:, 0] != 0) > 0)[0]


def _knots(m: mujoco.MjModel, knots: int, duration_s: float):
    """(live actuators, their maxima, the interpolation weights ``[T, knots]``) of the knot tensions."""
    T = int(round(duration_s / m.opt.timestep))
    weights = np.stack([np.interp(np.arange(T) * m.opt.timestep, np.linspace(0.0, duration_s, knots), e)
                        for e in np.eye(knots)], axis=1)
    return live_actuators(m), m.actuator_ctrlrange[:, 1], weights


def knot_ctrl(m: mujoco.MjModel, X: np.ndarray, knots: int = 9, duration_s: float = 1.0) -> np.ndarray:
    """Tensions ``[T, nu]`` (or ``[B, T, nu]`` for ``X [n, B]``) of knot values ``X``: each live
    actuator's fraction of its maximum at ``knots`` times (knot-major), linear in between."""
    live, upper, weights = _knots(m, knots, duration_s)
    X = np.asarray(X, float)
    one = X.ndim == 1
    X = X[:, None] if one else X
    vals = X.T.reshape(X.shape[1], knots, len(live)) * upper[live]
    ctrl = np.zeros((X.shape[1], len(weights), m.nu))
    ctrl[:, :, live] = np.einsum("tk,bka->bta", weights, vals)
    return ctrl[0] if one else ctrl


@dataclasses.dataclass(frozen=True)
class PressResult:
    x: np.ndarray
    """The knot values (fractions of each live actuator's maximum) of ``ctrl_n``."""
    ctrl_n: np.ndarray
    qpos: np.ndarray
    assessment: Assessment
    start: Assessment
    iterations: int
    rollouts: int
    wall_s: float


def optimise_press(m: mujoco.MjModel, task: PressTask = PressTask(), config: OptimiserConfig = OptimiserConfig(),
                   x0: np.ndarray | None = None) -> PressResult:
    """Tensions for ``task`` by least squares over tension knots (module docstring)."""
    t_start = time.perf_counter()
    dt = m.opt.timestep
    live, _, _ = _knots(m, config.knots, task.duration_s)
    stroke = -float(m.jnt_range[m.joint(f"{task.presser}_key").id][0])
    kp, kn = key_qpos_index(m, task.presser), key_qpos_index(m, task.neighbour)
    nj = flexion_qpos(m, task.neighbour)
    w0, w1 = (int(round(s / dt)) for s in task.hold_window_s)
    datas = [mujoco.MjData(m) for _ in range(max(1, config.threads))]
    d = datas[0]
    mujoco.mj_resetData(m, d)
    mujoco.mj_forward(m, d)
    kind = mujoco.mjtState.mjSTATE_FULLPHYSICS
    state0 = np.zeros(mujoco.mj_stateSize(m, kind))
    mujoco.mj_getState(m, d, state0, kind)
    counts = {"rollouts": 0, "iterations": 0}

    def ctrl_of(X):  # [n, B] -> [B, T, nu]
        return knot_ctrl(m, X, config.knots, task.duration_s)

    def qpos_of(ctrl):
        states, _ = mj_rollout.rollout(m, datas, state0[None], ctrl)
        counts["rollouts"] += len(ctrl)
        return np.concatenate([np.broadcast_to(state0[1:1 + m.nq], (len(ctrl), 1, m.nq)),
                               states[:, :-1, 1:1 + m.nq]], axis=1)

    class Found(Exception):
        pass

    def residual(X):
        if time.perf_counter() - t_start > config.time_budget_s:
            raise TimeoutError
        ctrl = ctrl_of(X)
        q = qpos_of(ctrl)
        for b in range(len(q)):
            if assess(m, task, q[b]).met:
                raise Found(ctrl[b], X[:, b])
        dp, dn = -q[:, :, kp], -q[:, :, kn]
        out = [np.maximum(0.0, 0.99 * stroke - dp[:, w0:w1]) / stroke,
               config.neighbour_weight * np.maximum(0.0, dn - 0.001) / stroke]
        if task.neighbour_still_deg is not None:
            band = math.radians(0.6 * task.neighbour_still_deg)
            out.append(np.maximum(0.0, np.abs(q[:, :, nj] - q[:, :1, nj]) - band).reshape(len(q), -1))
        out.append(config.effort_weight * X.T)
        counts["iterations"] += 1
        return np.concatenate(out, axis=1).T

    x = np.zeros(config.knots * len(live)) if x0 is None else np.asarray(x0, float)
    start_q = qpos_of(ctrl_of(x[:, None]))[0]
    start = assess(m, task, start_q)
    best_ctrl = ctrl_of(x[:, None])[0]
    try:
        x, _ = mujoco.minimize.least_squares(x, residual, bounds=(np.zeros_like(x), np.ones_like(x)),
                                             eps=config.fd_step, max_iter=config.max_iter, verbose=0)
        best_ctrl = ctrl_of(x[:, None])[0]
    except Found as found:
        best_ctrl, x = found.args
        x = np.asarray(x)
    except TimeoutError:
        pass
    qpos, _ = rollout_c(m, best_ctrl)  # replayed step by step: what a reader of the files gets
    qpos = qpos[:-1]
    return PressResult(x=x, ctrl_n=best_ctrl, qpos=qpos, assessment=assess(m, task, qpos), start=start,
                       iterations=counts["iterations"], rollouts=counts["rollouts"],
                       wall_s=time.perf_counter() - t_start)
