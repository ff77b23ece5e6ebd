"""Pressing into a settled hold: a press made of an attempt's way down and a hold the finger keeps still.

A weak finger may reach the bottom of the stroke on its way down and hold the key there by
static friction, yet never come to rest there from above: the equilibria a friction contact
allows depend on the path (:mod:`static_hold`).  This stage takes the search's deepest attempts
up to the step where their key is deepest, then holds the tensions of a settled hold constant
(each of :func:`hold_patterns`, tried together as batched C rollouts), then lets go: the
tensions ramp to zero and the key springs back.  Every candidate is a complete open-loop tension
schedule from rest, simulated from the start, so the press found replays from its files.
"""

from __future__ import annotations

import dataclasses

import mujoco
import numpy as np
from mujoco import rollout

from mjx_finger.surgery import static_hold
from mjx_finger.surgery import tension_plan as trajectory
from mjx_finger.surgery.posture_controller import PressRecord, longest_hold_s


@dataclasses.dataclass(frozen=True)
class CatchConfig:
    """Options of :func:`catch_press` (the defaults are the recipe)."""

    seeds: int = 4
    """How many of the deepest attempts are caught."""
    lead_steps: tuple[int, ...] = (0, 20)
    """Switch to the hold this many steps before the seed's deepest key (each tried)."""
    hold_s: float = 0.35
    """How long the hold's tensions are kept constant (s)."""
    release_s: float = 0.4
    """The tensions' linear ramp to zero (s)."""
    rest_s: float = 0.2
    """Zero tension at the end (s): the key back up."""
    hold_fraction: float = 0.95
    """The schedules are ranked by their longest hold at this fraction of the stroke."""
    patterns: int = 128
    """At most this many distinct tension patterns of settled holds, deepest hold first."""
    candidates: int = 200
    """The best postures by each bound the settled holds start from (:func:`static_hold.hold_candidates`)."""
    static_hold_config: static_hold.StaticHoldConfig = static_hold.StaticHoldConfig()


def hold_patterns(m: mujoco.MjModel, ranked, config: CatchConfig = CatchConfig()) -> tuple[np.ndarray, int]:
    """``(patterns [P, nu], steps)``: the distinct tensions (N, to 0.01 N) of the settled holds
    (:func:`static_hold.settled_holds`) from the pressing postures ``ranked`` (their bounds),
    deepest hold first, and the ``mj_step`` calls measuring them took."""
    frictionless = static_hold.frictionless_bounds(m, np.array([b.q_rad for b in ranked]))
    candidates = static_hold.hold_candidates(sorted(ranked, key=lambda b: -b.force_n), frictionless, config.candidates)
    holds = static_hold.settled_holds(m, candidates, config.static_hold_config)
    steps = static_hold.rollout_count(candidates) * int(round(config.static_hold_config.duration_s / m.opt.timestep))
    patterns: list[np.ndarray] = []
    for h in holds:
        t = np.round(np.asarray(h.tensions_n, dtype=float), 2)
        if not any(np.array_equal(t, p) for p in patterns):
            patterns.append(t)
        if len(patterns) >= config.patterns:
            break
    return np.array(patterns).reshape(-1, m.nu), steps


def caught_schedules(prefix_n: np.ndarray, patterns: np.ndarray, dt_s: float, config: CatchConfig) -> np.ndarray:
    """``[P, T, nu]`` the tension schedules: ``prefix_n [K, nu]``, then each pattern held for
    ``hold_s``, ramped to zero over ``release_s``, zero for ``rest_s``."""
    def n(s):
        return max(1, int(round(s / dt_s)))

    hold = np.repeat(patterns[:, None, :], n(config.hold_s), axis=1)
    ramp = np.linspace(1.0, 0.0, n(config.release_s))[None, :, None] * patterns[:, None, :]
    rest = np.zeros((len(patterns), n(config.rest_s), patterns.shape[1]))
    head = np.repeat(np.asarray(prefix_n, dtype=float)[None], len(patterns), axis=0)
    return np.concatenate([head, hold, ramp, rest], axis=1)


def state_after(m: mujoco.MjModel, qpos0, qvel0, ctrl_n: np.ndarray) -> np.ndarray:
    """The full physics state (``mjSTATE_FULLPHYSICS``) after replaying ``ctrl_n [K, nu]`` from
    ``(qpos0, qvel0)`` as :func:`tension_plan.open_loop` does."""
    d = mujoco.MjData(m)
    d.qpos[:] = qpos0
    d.qvel[:] = qvel0
    mujoco.mj_forward(m, d)
    for u in ctrl_n:
        d.ctrl[:] = u
        mujoco.mj_step(m, d)
    spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
    state = np.zeros(mujoco.mj_stateSize(m, spec))
    mujoco.mj_getState(m, d, state, spec)
    return state


def catch_press(m: mujoco.MjModel, qpos0, qvel0, seeds: list[PressRecord], patterns: np.ndarray,
                config: CatchConfig, is_press, budget=None) -> PressRecord | None:
    """The record of the first caught schedule whose key depths ``is_press(depth_m [T]) -> bool``
    accepts (the longest hold first), replayed from ``(qpos0, qvel0)``; None if none.
    ``seeds``: the attempts' records (each a replay from that state), deepest first; the
    schedules' tails are simulated together from the seed's state at the switch, and the one
    accepted is replayed whole and judged again.  ``budget``: spends every simulated step, and
    the search stops when it is exhausted."""
    if not len(patterns):
        return None
    dt = m.opt.timestep
    datas = [mujoco.MjData(m)]
    kadr = 1 + m.jnt_qposadr[m.joint("key").id]  # FULLPHYSICS: time, qpos, ...
    for seed in seeds[:config.seeds]:
        deepest = int(np.argmax(seed.key_depth_m))
        for lead in config.lead_steps:
            if budget is not None and budget.exhausted():
                return None
            k = max(0, deepest - lead)
            ctrl = caught_schedules(seed.ctrl_n[:k + 1], patterns, dt, config)
            state = state_after(m, qpos0, qvel0, seed.ctrl_n[:k + 1])
            states, _ = rollout.rollout(m, datas, np.repeat(state[None], len(patterns), axis=0), ctrl[:, k + 1:])
            if budget is not None:
                budget.spend(k + 1 + len(patterns) * (ctrl.shape[1] - k - 1))
            depth = np.concatenate([np.repeat(seed.key_depth_m[None, :k + 1], len(patterns), axis=0),
                                    -states[:, :, kadr]], axis=1)
            held = np.array([longest_hold_s(dp, seed.stroke_m, dt, config.hold_fraction) for dp in depth])
            for j in np.argsort(-held, kind="stable"):
                if is_press(depth[j]):
                    rec = trajectory.open_loop(m, qpos0, qvel0, ctrl[j])
                    if budget is not None:
                        budget.spend(len(rec.key_depth_m))
                    if is_press(rec.key_depth_m):
                        return rec
    return None
