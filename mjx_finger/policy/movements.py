"""A distribution of movements the finger can make: its own paths under random smooth forces.

A movement is what the model itself does under a random force profile: each tendon's
tension is ``max_force_n * sigmoid(spline(t))``, a Catmull-Rom spline through knots
``knots_per_s`` apart whose logits are drawn i.i.d. from ``N(logit_mean, logit_std)``
(median tension ``40 sigmoid(-1.5) = 7.3 N``; one knot in ten above 28 N).  With
probability ``rest_start_fraction`` it starts from the straight finger at rest (as the
thesis' tasks do); otherwise from the state the same forces reach after a random lead-in
of up to ``lead_in_s`` (a random posture, moving).  Durations are uniform in
``duration_s``.  Every movement is simulated with C MuJoCo on the given model, so each
is reachable by construction.

A second family, the *posture-seeking* movements (a fraction ``posture_fraction`` of the
draws), reaches the postures that independent random tensions almost never make: the
claw-like ones with the MCP extended and the PIP and DIP flexed, where the left half of
the thesis' circle lies (independent tensions come no closer than 46 mm to it; flexing
the distal joints against an extended MCP needs the four tensions balanced, not drawn
apart).  Each such movement follows a random smooth joint-space target ``q*(t)`` (a
Catmull-Rom spline through joint angles drawn uniformly inside the joint limits less
``posture_margin_deg``, ``posture_knots_per_s`` apart) under a feedback force law,
simulated with C MuJoCo step by step: each step's joint torques
``K (q* - q) + gravity(q)`` (``posture_gain_nm_per_rad``, gravity from
:func:`mjx_finger.control.inverse.quasi_static_torques`) become the tensions of least norm in
``[0, max_force_n]`` that make them with the step's moment arms
(:func:`mjx_finger.control.inverse.tension_cost`).  The finger lags its target (by ~20 deg); the
movement is the path the model makes under those tensions, so it is reachable by
construction like the first family, and its tensions are recorded the same way.

Movements are drawn from a seed; the policy trainer keeps the training seed and the
held-out seed apart (``mjx_finger.policy.training``).
"""

from __future__ import annotations

import dataclasses

import mujoco
import numpy as np

from mjx_finger.model import constants as C
from mjx_finger.control.controllers import catmull_rom_basis
from mjx_finger.model.fixed_tendons import actuator_force_columns, ctrl_from_forces


@dataclasses.dataclass(frozen=True)
class MovementDistribution:
    """How movements are drawn (see the module docstring).  Times in s, forces in N."""

    duration_s: tuple[float, float] = (0.5, 2.0)
    dt_s: float = 0.001
    knots_per_s: float = 6.0
    logit_mean: float = -1.5
    logit_std: float = 1.5
    rest_start_fraction: float = 0.25
    lead_in_s: float = 0.5
    max_force_n: float = C.MAX_TENDON_FORCE_N
    posture_fraction: float = 0.0
    posture_knots_per_s: float = 3.0
    posture_gain_nm_per_rad: tuple[float, float, float] = (1.0, 0.6, 0.3)
    posture_margin_deg: float = 5.0

    def validate(self) -> None:
        if not 0.0 <= self.posture_fraction <= 1.0:
            raise ValueError(f"posture_fraction must be in [0, 1], got {self.posture_fraction}")
        lo, hi = self.duration_s
        if not 0 < lo <= hi:
            raise ValueError(f"duration_s must be 0 < low <= high, got {self.duration_s}")
        if self.knots_per_s <= 0 or self.posture_knots_per_s <= 0:
            raise ValueError("knots_per_s and posture_knots_per_s must be > 0")


@dataclasses.dataclass(frozen=True)
class Movements:
    """A padded batch of ``B`` movements of at most ``T`` samples (sample ``k`` at ``k dt``).

    Attributes:
      n_samples: ``[B]`` each movement's samples (its rows past that repeat the last one).
      qpos0, qvel0: ``[B, nq]``, ``[B, nv]`` start states.
      tip_xz_m: ``[B, T, 2]`` fingertip paths (m), the references to track.
      q_rad: ``[B, T, 3]``, qdot_rad_s ``[B, T, 3]`` the joint states along them.
      forces_n: ``[B, T, 4]`` the tensions that made them (N; FS, IO, FP, ED).
      dt_s: the step (s).
    """

    n_samples: np.ndarray
    qpos0: np.ndarray
    qvel0: np.ndarray
    tip_xz_m: np.ndarray
    q_rad: np.ndarray
    qdot_rad_s: np.ndarray
    forces_n: np.ndarray
    dt_s: float

    def __len__(self) -> int:
        return len(self.n_samples)

    @property
    def mask(self) -> np.ndarray:
        """``[B, T]`` 1 on each movement's own samples, 0 on the padding."""
        return (np.arange(self.tip_xz_m.shape[1])[None, :] < self.n_samples[:, None]).astype(float)

    def take(self, idx) -> "Movements":
        idx = np.asarray(idx)
        return dataclasses.replace(self, **{f.name: getattr(self, f.name)[idx] for f in dataclasses.fields(self)
                                            if f.name != "dt_s"})


def random_forces(rng: np.random.Generator, n_steps: int, dist: MovementDistribution) -> np.ndarray:
    """One random smooth force profile ``[n_steps, 4]`` (N)."""
    n_knots = max(4, int(round((n_steps - 1) * dist.dt_s * dist.knots_per_s)) + 1)
    logits = rng.normal(dist.logit_mean, dist.logit_std, size=(n_knots, 4))
    return dist.max_force_n / (1.0 + np.exp(-catmull_rom_basis(n_steps, n_knots) @ logits))


def random_joint_targets(rng: np.random.Generator, m: mujoco.MjModel, n_steps: int,
                         dist: MovementDistribution) -> np.ndarray:
    """One random smooth joint-space target ``[n_steps, 3]`` (rad) inside the finger's joint
    limits less ``dist.posture_margin_deg`` (the posture-seeking family's ``q*``)."""
    jnt = [m.joint(j).id for j in C.JOINTS]
    margin = np.radians(dist.posture_margin_deg)
    lo, hi = m.jnt_range[jnt, 0] + margin, m.jnt_range[jnt, 1] - margin
    n_knots = max(4, int(round((n_steps - 1) * dist.dt_s * dist.posture_knots_per_s)) + 1)
    knots = rng.uniform(lo, hi, size=(n_knots, 3))
    return np.clip(catmull_rom_basis(n_steps, n_knots) @ knots, lo, hi)


def posture_seeking_rollout(m: mujoco.MjModel, q_target_rad: np.ndarray, dist: MovementDistribution):
    """Simulate ``B`` movements under the posture-seeking force law (module docstring) from the
    straight finger at rest, all in lockstep with C MuJoCo: ``(qpos [B, T, nq], qvel [B, T, nv],
    forces [B, T, 4])``, sample ``k`` the state at ``k dt`` and the tensions applied during step ``k``.

    ``q_target_rad``: ``[B, T, 3]`` joint-space targets (rad)."""
    from mjx_finger.control.inverse import quasi_static_torques, tension_cost
    from mjx_finger.model.moment_arms import moment_arms_of_data

    n_moves, n_steps, _ = q_target_rad.shape
    qadr = [m.joint(j).qposadr[0] for j in C.JOINTS]
    columns = actuator_force_columns(m)
    gain = np.asarray(dist.posture_gain_nm_per_rad, dtype=float)
    arms_of = moment_arms_of_data(m)
    datas = [mujoco.MjData(m) for _ in range(n_moves)]
    qpos = np.empty((n_moves, n_steps, m.nq))
    qvel = np.empty((n_moves, n_steps, m.nv))
    forces = np.empty((n_moves, n_steps, len(C.TENDONS)))
    arms = np.empty((n_moves, len(C.JOINTS), len(C.TENDONS)))  # N m per N
    for k in range(n_steps):
        for i, d in enumerate(datas):
            mujoco.mj_step1(m, d)  # positions and velocities: the tendon Jacobian at this state
            arms[i] = arms_of(d).T
            qpos[i, k], qvel[i, k] = d.qpos, d.qvel
        q = qpos[:, k][:, qadr]
        tau = gain * (q_target_rad[:, k] - q) + quasi_static_torques(q, np.zeros_like(q))
        f, _ = tension_cost(arms, tau, max_force_n=dist.max_force_n)
        forces[:, k] = np.clip(f, 0.0, dist.max_force_n)
        ctrl = ctrl_from_forces(forces[:, k], columns)
        for i, d in enumerate(datas):
            d.ctrl[:] = ctrl[i]
            mujoco.mj_step2(m, d)  # with these tensions: the rest of the step (mj_step1 + mj_step2 = mj_step)
    return qpos, qvel, forces


def _seeking_in_processes(m: mujoco.MjModel, q_target_rad: np.ndarray, dist: MovementDistribution, workers: int):
    """:func:`posture_seeking_rollout` with the movements split over ``workers`` fresh
    processes (spawned: nothing of the caller's threads or devices is inherited).  Each
    movement's arithmetic is its own (row-wise numpy, one ``MjData`` each), so the result
    is the one-process result to the bit."""
    import concurrent.futures
    import multiprocessing

    chunks = np.array_split(q_target_rad, workers)
    with concurrent.futures.ProcessPoolExecutor(workers, mp_context=multiprocessing.get_context("spawn")) as pool:
        parts = list(pool.map(posture_seeking_rollout, [m] * workers, chunks, [dist] * workers))
    return tuple(np.concatenate([p[i] for p in parts]) for i in range(3))


def movement_workers(n_seeking: int, movements_per_worker: int = 64, max_workers: int = 16) -> int:
    """How many processes :func:`sample_movements` uses by default for ``n_seeking``
    posture-seeking movements: one per core (at most ``max_workers``), each with at least
    ``movements_per_worker`` movements (fewer are not worth a process's start-up)."""
    from mjx_finger.io_utils import usable_cores

    return max(1, min(usable_cores(), max_workers, n_seeking // movements_per_worker))


def sample_movements(m: mujoco.MjModel, n: int, seed: int, dist: MovementDistribution = MovementDistribution(),
                     progress: bool = False, workers: int | None = None) -> Movements:
    """``n`` movements drawn from ``dist`` with ``seed``, simulated with C MuJoCo on ``m``
    (the random-tension family with ``mujoco.rollout``, all of them in one call per round;
    the posture-seeking family step by step in lockstep).  A draw whose simulation
    diverges (none at the defaults) is drawn again.  With ``posture_fraction`` 0 the
    draws are those of the random-tension family alone (the same stream as before the
    second family existed).

    ``workers``: processes for the posture-seeking family (None: :func:`movement_workers`);
    the movements do not depend on it."""
    from mujoco import rollout

    from mjx_finger.policy.network import fingertip_xz_m
    from mjx_finger.sim.rollout import MAX_JOINT_SPEED_RAD_S

    dist.validate()
    if abs(m.opt.timestep - dist.dt_s) > 1e-12:
        raise ValueError(f"the model's timestep {m.opt.timestep} s differs from the distribution's {dist.dt_s} s")
    if m.nq != 3:
        raise ValueError("movements are drawn for the bare finger (3 joints, no piano key)")
    rng = np.random.default_rng(seed)
    lo, hi = dist.duration_s
    t_max = int(round(hi / dist.dt_s)) + 1
    lengths = (float(m.body("middle").pos[0]), float(m.body("distal").pos[0]), float(m.site("fingertip").pos[0]))
    data = mujoco.MjData(m)
    spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
    state0 = np.zeros(mujoco.mj_stateSize(m, spec))
    mujoco.mj_getState(m, data, state0, spec)
    rows = []
    while len(rows) < n:
        draws = []  # (n_lead, n_move, forces or None, joint targets or None)
        for _ in range(n - len(rows)):
            n_move = int(round(rng.uniform(lo, hi) / dist.dt_s)) + 1
            n_lead = 0 if rng.random() < dist.rest_start_fraction else int(rng.integers(1, int(dist.lead_in_s / dist.dt_s)))
            if dist.posture_fraction > 0 and rng.random() < dist.posture_fraction:
                draws.append((n_lead, n_move, None, random_joint_targets(rng, m, n_lead + n_move, dist)))
            else:
                draws.append((n_lead, n_move, random_forces(rng, n_lead + n_move, dist), None))
        width = max(a + b for a, b, *_ in draws)
        qpos = np.empty((len(draws), width, m.nq))
        qvel = np.empty((len(draws), width, m.nv))
        forces = np.empty((len(draws), width, len(C.TENDONS)))
        tension = [j for j, dr in enumerate(draws) if dr[2] is not None]
        seeking = [j for j, dr in enumerate(draws) if dr[3] is not None]
        if tension:
            ctrl = np.stack([np.concatenate([f, np.repeat(f[-1:], width - len(f), axis=0)])
                             for *_, f, _ in (draws[j] for j in tension)])
            states, _ = rollout.rollout(m, data, np.repeat(state0[None], len(tension), axis=0),
                                        ctrl_from_forces(ctrl, actuator_force_columns(m)))
            # states[:, k] is the state after step k; prepend the start: sample k = the state at k dt
            qpos[tension] = np.concatenate([np.repeat(state0[None, None, 1:1 + m.nq], len(tension), 0),
                                            states[:, :-1, 1:1 + m.nq]], 1)
            qvel[tension] = np.concatenate([np.repeat(state0[None, None, 1 + m.nq:1 + m.nq + m.nv], len(tension), 0),
                                            states[:, :-1, 1 + m.nq:1 + m.nq + m.nv]], 1)
            forces[tension] = ctrl
        if seeking:
            targets = np.stack([np.concatenate([q, np.repeat(q[-1:], width - len(q), axis=0)])
                                for *_, q in (draws[j] for j in seeking)])
            k = movement_workers(len(seeking)) if workers is None else max(1, min(workers, len(seeking)))
            qpos[seeking], qvel[seeking], forces[seeking] = (
                posture_seeking_rollout(m, targets, dist) if k == 1 else _seeking_in_processes(m, targets, dist, k))
        for j, (n_lead, n_move, *_) in enumerate(draws):
            s = slice(n_lead, n_lead + n_move)
            q, qd = qpos[j, s], qvel[j, s]
            if not (np.all(np.isfinite(q)) and np.all(np.abs(qd) <= MAX_JOINT_SPEED_RAD_S)):
                continue  # diverged: drawn again
            rows.append((n_move, q[0], qd[0], fingertip_xz_m(q, lengths, xp=np), q, qd, forces[j, s]))
    rows = rows[:n]

    def pad(x):
        return np.concatenate([x, np.repeat(x[-1:], t_max - len(x), axis=0)])

    return Movements(
        n_samples=np.array([r[0] for r in rows]),
        qpos0=np.stack([r[1] for r in rows]), qvel0=np.stack([r[2] for r in rows]),
        tip_xz_m=np.stack([pad(r[3]) for r in rows]), q_rad=np.stack([pad(r[4]) for r in rows]),
        qdot_rad_s=np.stack([pad(r[5]) for r in rows]), forces_n=np.stack([pad(r[6]) for r in rows]),
        dt_s=dist.dt_s)


def windows(moves: Movements, rng: np.random.Generator, n: int, window_steps: int, lookahead_steps: int):
    """``n`` random training windows: ``(movement index [n], start sample [n])``, each window
    ``window_steps`` long inside its movement (movements shorter than that start at 0);
    the reference a window needs runs ``lookahead_steps`` further (clamped to the movement)."""
    i = rng.integers(0, len(moves), size=n)
    last_start = np.maximum(moves.n_samples[i] - window_steps, 0)
    s = (rng.random(n) * (last_start + 1)).astype(int)
    return i, s
