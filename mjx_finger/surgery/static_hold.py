"""How deep the variant's own model holds the key *still*: what an undecided variant is short of.

The certificate's bound (:mod:`certificate`) lets the pad use the key's friction up to its
coefficient.  Friction is statically indeterminate: where the tendons, the key's push and its
friction can balance in many ways, the bound takes the most favourable one, while MuJoCo's
contact resolves the same posture and tensions one way (its constraint solver's), and friction
near its cone is reached mostly while the pad slides.  So a variant can have a bound well above
the key's need and still not hold the key down.  Two figures say how far off it is:

* ``frictionless_bound_n``: the same bound with the normal force alone (friction 0), the
  largest over the certificate's pressing grid (:func:`frictionless_bounds`);
* the **settled hold**: the grid's best postures by either bound (:func:`hold_candidates`), the
  key just above the hold band, the tensions held constant (the bound's tensions with friction
  0 and with the key's own, and every tendon at its maximum except the extensor), simulated for ``duration_s`` in the variant's model
  (:func:`mujoco.rollout.rollout`); the deepest key among those that end still (every finger
  joint slower than ``still_rad_s`` over the last ``window_s``).  Not a proof (other tensions
  and postures exist), but a measured depth the model's finger holds.

Both are reported beside an undecided verdict; neither decides it.
"""

from __future__ import annotations

import dataclasses

import mujoco
import numpy as np
from mujoco import rollout

from mjx_finger.surgery import bound


@dataclasses.dataclass(frozen=True)
class StaticHoldConfig:
    """Options of :func:`settled_hold` (the defaults are the recipe)."""

    duration_s: float = 0.5
    window_s: float = 0.1
    """The last stretch of each rollout over which the key depth is taken (its smallest) and the
    finger must be still."""
    still_rad_s: float = 0.05
    start_fraction: float = 0.925
    """The key's depth at the start of each rollout, as a fraction of its stroke."""
    chunk: int = 512
    """Rollouts run together (memory: chunk x steps x state)."""


@dataclasses.dataclass(frozen=True)
class StaticHold:
    """The result of :func:`settled_hold`."""

    depth_m: float
    """The deepest key held still (m); 0 if no rollout ended still on the key."""
    fraction: float
    """``depth_m`` over the stroke."""
    posture_rad: list | None
    """``[3]`` where the finger settled in that rollout (MCP, PIP, DIP)."""
    tensions_n: list | None
    rollouts: int

    def to_json(self) -> dict:
        return {"static_hold_depth_m": round(self.depth_m, 6), "static_hold_fraction": round(self.fraction, 4),
                "static_hold_posture_deg": None if self.posture_rad is None else
                np.degrees(self.posture_rad).round(2).tolist(),
                "static_hold_tensions_n": None if self.tensions_n is None else np.round(self.tensions_n, 3).tolist(),
                "static_hold_rollouts": self.rollouts}


def frictionless_bounds(m: mujoco.MjModel, postures) -> list[bound.KeyBound]:
    """The bound of each of ``postures [N, 3]`` with the normal force alone, largest first."""
    bounds = [bound.key_force_bound(m, q, friction=0.0) for q in np.asarray(postures, dtype=float).reshape(-1, 3)]
    return sorted(bounds, key=lambda b: -b.force_n)


def hold_candidates(ranked, frictionless, count: int) -> list[tuple[np.ndarray, list[np.ndarray]]]:
    """``[(q [3], [tensions [nu], ...]), ...]``: the ``count`` best postures by each bound
    (``ranked``: the certificate's, with the key's friction; ``frictionless``:
    :func:`frictionless_bounds` of the same postures), without repeats, each with the tensions of
    its two bounds where feasible (friction 0 first): the bounds already solved, not solved again."""
    def key(b):
        return tuple(np.round(b.q_rad, 6))

    with_friction = {key(b): b for b in ranked}
    without = {key(b): b for b in frictionless}
    seen, out = set(), []
    for b in list(ranked[:count]) + list(frictionless[:count]):
        k = key(b)
        if k in seen:
            continue
        seen.add(k)
        pair = [without.get(k), with_friction.get(k)]
        out.append((b.q_rad, [c.tensions_n for c in pair if c is not None and c.feasible]))
    return out


def flexors_at_max(m: mujoco.MjModel) -> np.ndarray:
    """``[nu]`` every tendon but the extensor at its maximum: the third tension pattern tried."""
    flexors = bound.max_ctrl_n(m).copy()
    names = [m.actuator(i).name for i in range(m.nu)]
    if "ED" in names:
        flexors[names.index("ED")] = 0.0
    return flexors


def rollout_count(candidates) -> int:
    """How many rollouts :func:`settled_holds` runs from ``candidates``: each posture's bound
    tensions and every flexor at its maximum."""
    return sum(len(patterns) + 1 for _, patterns in candidates)


def settled_holds(m: mujoco.MjModel, candidates, config: StaticHoldConfig = StaticHoldConfig()) -> list[StaticHold]:
    """Every rollout from ``candidates`` (:func:`hold_candidates`: each posture with its bounds'
    tensions; every flexor at its maximum is tried too; the module docstring) that ends still on
    the key, deepest first, one per rollout."""
    qa, dofs = bound.finger_qpos(m), bound.finger_dofs(m)
    key = m.joint("key")
    kadr, stroke = m.jnt_qposadr[key.id], float(-m.jnt_range[key.id][0])
    spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
    size = mujoco.mj_stateSize(m, spec)
    d = mujoco.MjData(m)
    flexors = flexors_at_max(m)
    starts, ctrls = [], []
    for q, patterns in candidates:
        d.qpos[:] = m.qpos0
        d.qpos[qa] = q
        d.qpos[kadr] = -config.start_fraction * stroke
        d.qvel[:] = 0.0
        d.time = 0.0
        mujoco.mj_forward(m, d)
        s = np.zeros(size)
        mujoco.mj_getState(m, d, s, spec)
        for t in [*patterns, flexors]:
            starts.append(s)
            ctrls.append(t)
    steps = max(1, int(round(config.duration_s / m.opt.timestep)))
    tail = max(1, int(round(config.window_s / m.opt.timestep)))
    held: list[StaticHold] = []
    datas = [mujoco.MjData(m)]
    for i in range(0, len(starts), config.chunk):
        s0 = np.array(starts[i:i + config.chunk])
        u = np.repeat(np.array(ctrls[i:i + config.chunk])[:, None, :], steps, axis=1)
        states, _ = rollout.rollout(m, datas, s0, u)
        qpos = states[:, -tail:, 1:1 + m.nq]
        qvel = states[:, -tail:, 1 + m.nq:1 + m.nq + m.nv]
        depth = (-qpos[:, :, kadr]).min(axis=1)
        still = np.abs(qvel[:, :, dofs]).max(axis=(1, 2)) < config.still_rad_s
        for j in np.flatnonzero(still & (depth > 0)):
            held.append(StaticHold(float(depth[j]), float(depth[j] / stroke), qpos[j, -1, qa].tolist(),
                                   np.asarray(ctrls[i + j]).tolist(), len(starts)))
    return sorted(held, key=lambda h: -h.depth_m)


def settled_hold(m: mujoco.MjModel, candidates, config: StaticHoldConfig = StaticHoldConfig()) -> StaticHold:
    """The deepest key the finger holds still from ``candidates`` (:func:`settled_holds`), or a
    depth of 0 where none ends still on the key."""
    holds = settled_holds(m, candidates, config)
    return holds[0] if holds else StaticHold(0.0, 0.0, None, None, rollout_count(candidates))
