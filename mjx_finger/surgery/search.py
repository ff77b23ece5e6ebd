"""The search for a keystroke a (surgically altered) finger can make, in its own model.

"Presses" means: from the resting finger, the key held at >= ``HOLD_FRACTION`` of its stroke
for >= ``HOLD_S`` and released (back above ``RELEASED_FRACTION`` of its stroke at the end), with
every tension within its actuator's limits.  The posture
and the muscles are the search's to choose:

1. **Where to press**: the certificate's pressing postures (the pad on the key top with the
   key at 95-100 % of its stroke, within the variant's joint ranges), best first, kept at least
   ``min_separation_deg`` apart, those whose bound is below the key's need dropped.
2. **How**: for each posture, controller settings from :data:`CONFIGS` (approach over a lift or
   straight, posture or key-force control on the key, gains); each a C-MuJoCo rollout of
   :func:`controller.simulate_press` (about 0.5-3 s of CPU), stopped at the first press.  The
   first ``first_approaches`` settings at every posture come first.
3. **Caught holds**: if none pressed, the deepest attempts up to their deepest key, then the
   tensions of a hold the model's finger keeps still there (:mod:`catch`, :mod:`static_hold`),
   then a release: a posture that holds the key only with the help of friction is held where the
   finger comes to rest on its way down.
4. **Tensions**: if none pressed, the tensions themselves optimised (:mod:`trajectory`: bounded
   least squares over a few knots per tendon), from the deepest attempts at different postures
   (``tension_seeds`` of them): where a weak finger's controller saturates on the way, another
   schedule of the same tendons may still get to the bottom.
5. The other settings of :data:`CONFIGS` at every posture, then the caught holds again from
   all the attempts.
6. **Refine**: if still none pressed, a random local search around the best controller attempt
   (posture, key force, gains, how far the reference leans past the key), scored by the longest
   hold, then the deepest key.

Everything here is C MuJoCo and small linear programmes: no compilation, so a variant costs
seconds to a few minutes, and the press found is a record of the tensions actually applied.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable

import mujoco
import numpy as np

from mjx_finger.control import inverse
from mjx_finger.surgery import bound, catch
from mjx_finger.surgery import tension_plan as trajectory
from mjx_finger.surgery.posture_controller import (PressPlan, PressRecord, PressTiming, longest_hold_s, simulate_press)

HOLD_FRACTION = 0.95
"""The key counts as pressed at this fraction of its stroke."""
HOLD_S = 0.2
"""...for at least this long (s), consecutively."""
RELEASED_FRACTION = 0.25
"""The key counts as released when it is back above this fraction of its stroke at the end (a
finger without its extensor rests its weight on the key: about 2.4 mm down with the ED cut)."""


@dataclasses.dataclass(frozen=True)
class Approach:
    """One way of making the keystroke (the controller's settings besides the posture)."""

    lift: bool
    """Lift the fingertip above the start posture first."""
    contact_mode: bool
    """On the key: key-force control (see :class:`controller.PressPlan`)."""
    kp_1_s2: float
    high_m: float
    """How high above the key the fingertip comes over the pressing point (m)."""
    min_pace: float = 0.25
    """The reference's slowest pace while the finger lags (1: no waiting, the nominal timing)."""


CONFIGS = (
    Approach(lift=True, contact_mode=False, kp_1_s2=1600.0, high_m=0.03),
    Approach(lift=False, contact_mode=False, kp_1_s2=1600.0, high_m=0.02, min_pace=1.0),
    Approach(lift=False, contact_mode=True, kp_1_s2=2500.0, high_m=0.03),
    Approach(lift=False, contact_mode=False, kp_1_s2=10000.0, high_m=0.03),
    Approach(lift=True, contact_mode=True, kp_1_s2=10000.0, high_m=0.04),
    Approach(lift=False, contact_mode=False, kp_1_s2=1600.0, high_m=0.04, min_pace=1.0),
)
"""The approaches tried at each pressing posture, in order."""


@dataclasses.dataclass(frozen=True)
class SearchConfig:
    """Options of :func:`search_press` (the defaults are the recipe)."""

    postures: int = 8
    """How many of the best pressing postures to try."""
    min_separation_deg: float = 15.0
    first_approaches: int = 2
    """The approaches of :data:`CONFIGS` tried at every posture before the tensions are optimised
    (the rest come after)."""
    catch_config: catch.CatchConfig | None = catch.CatchConfig()
    """The settled holds' stage (:mod:`catch`); None: skipped."""
    tension_seeds: int = 3
    """How many of the deepest attempts (at different postures) the tension optimisation starts from."""
    trajectory_config: trajectory.TrajectoryConfig = trajectory.TrajectoryConfig()
    refine_rounds: int = 12
    """Rounds of the local search after the first pass (4 rollouts a round)."""
    step_budget: int = 24_000_000
    """Stop searching this variant after this many simulated ``mj_step`` calls (every rollout's,
    the tension optimisation's included): the search's extent, the same on any machine and load,
    so a study's verdicts do not depend on how busy the CPU was."""
    time_budget_s: float = 900.0
    """...or after this long (s of wall time), whichever comes first: a cap for a slow machine."""
    seed: int = 0
    hold_margin_s: float = 0.0005
    """A press must hold this much longer than ``HOLD_S`` in the search (half a step: replays are
    exact, the margin is against rounding in a reader's count of steps times the timestep)."""
    timing: PressTiming = PressTiming(hold_s=0.6)


@dataclasses.dataclass(frozen=True)
class Attempt:
    """One rollout of the search."""

    plan: PressPlan
    record: PressRecord
    held_s: float
    depth_max_m: float
    released: bool
    key_force_target_n: float
    stage: str
    """``"posture"`` (the first pass over postures and approaches), ``"caught"`` (an attempt
    caught in a settled hold, :mod:`catch`), ``"tensions"`` (the tensions optimised) or ``"refine"``."""

    @property
    def hold_posture_rad(self) -> np.ndarray:
        """``[3]`` the finger's posture in the middle of the longest hold (else where the key went
        deepest)."""
        full = self.record.key_depth_m >= HOLD_FRACTION * self.record.stroke_m
        best = (0, int(np.argmax(self.record.key_depth_m)))
        run = 0
        for i, f in enumerate(full):
            run = run + 1 if f else 0
            if run > best[0]:
                best = (run, i - run // 2)
        return self.record.qpos[best[1], :3].copy()

    @property
    def score(self) -> float:
        return min(self.held_s, 0.3) * 10.0 + self.depth_max_m / self.record.stroke_m + 0.5 * self.released


@dataclasses.dataclass(frozen=True)
class SearchResult:
    pressed: Attempt | None
    """The first attempt that pressed and released the key, or None."""
    best: Attempt | None
    """The best attempt (the press, else the one with the longest hold / deepest key)."""
    attempts: int
    wall_s: float
    steps: int = 0
    """``mj_step`` calls simulated (:attr:`SearchConfig.step_budget`)."""
    stopped_by: str | None = None
    """``"steps"`` or ``"time"`` where a budget ended the search, else None."""


class Budget:
    """The search's allowance: ``mj_step`` calls and wall time (:class:`SearchConfig`)."""

    def __init__(self, steps: int, seconds: float):
        self.steps_left, self.deadline = int(steps), time.perf_counter() + float(seconds)
        self.spent = 0

    def spend(self, steps: int) -> None:
        self.spent += int(steps)
        self.steps_left -= int(steps)

    def exhausted(self) -> str | None:
        if self.steps_left <= 0:
            return "steps"
        return "time" if time.perf_counter() > self.deadline else None


def is_press(held_s: float, released: bool, margin_s: float = 0.0) -> bool:
    return held_s >= HOLD_S + margin_s and released


def lifted_posture(m: mujoco.MjModel, q_rad, lift_m: float):
    """The posture ``[3]`` with the fingertip ``lift_m`` higher and the distal phalanx at the same
    angle (clipped into the joint ranges), or None out of reach."""
    lengths = inverse.model_lengths_m(m)
    q_rad = np.asarray(q_rad, dtype=float)
    tip = inverse.planar_tip(q_rad, lengths)
    elbow = 1 if q_rad[1] >= 0 else -1
    q = bound.planar_ik_distal(lengths, tip + np.array([0.0, lift_m]), float(q_rad.sum()), elbow)
    if q is None:
        return None
    return np.clip(q, *bound.finger_range_rad(m))


def approach_waypoints(m: mujoco.MjModel, q_rest, q_press, how: Approach, descent_points: int = 6):
    """``([K, 3] waypoints, descent_points)`` for :class:`controller.PressPlan`, or None.  The
    descent starts ``how.high_m`` above the pressing posture, or lower where the finger cannot
    reach that high with the distal phalanx at the same angle (down to a quarter of it)."""
    for high_m in how.high_m * np.array([1.0, 0.75, 0.5, 0.25]):
        way = []
        if how.lift:
            up = lifted_posture(m, q_rest, high_m)
            if up is not None:
                way.append(up)
        descent = [lifted_posture(m, q_press, high_m * (1 - i / descent_points)) for i in range(descent_points)]
        if all(q is not None for q in descent):
            return np.array(way + descent), descent_points
    return None


def limit_sides(m: mujoco.MjModel, q_rad, tol_rad: float = 1e-4) -> np.ndarray:
    lo, hi = bound.finger_range_rad(m)
    q_rad = np.asarray(q_rad, dtype=float)
    return np.where(q_rad <= lo + tol_rad, -1.0, np.where(q_rad >= hi - tol_rad, 1.0, 0.0))


def key_force_target_n(bound_n: float, need_n: float) -> float:
    """The key force a plan aims for: well above the need, with room below the posture's bound."""
    return float(min(0.95 * bound_n, max(1.3 * need_n, 0.5 * (need_n + min(bound_n, 4 * need_n)))))


def best_postures(m: mujoco.MjModel, need_n: float, count: int, min_separation_deg: float,
                  ranked=None) -> list[bound.KeyBound]:
    """The best pressing postures' bounds (largest key force first), at least
    ``min_separation_deg`` apart (max over joints), those below ``need_n`` left out.
    ``ranked``: bounds already computed (e.g. the certificate's); default: the pressing grid's."""
    if ranked is None:
        ranked = [bound.key_force_bound(m, q) for q in bound.pressing_postures(m)]
    bounds = sorted(ranked, key=lambda b: -b.force_n)
    out: list[bound.KeyBound] = []
    for b in bounds:
        if b.force_n < need_n or len(out) >= count:
            break
        if all(np.degrees(np.abs(b.q_rad - o.q_rad)).max() >= min_separation_deg for o in out):
            out.append(b)
    return out


def held_and_released(m: mujoco.MjModel, rec: PressRecord) -> tuple[float, bool]:
    """``(held_s, released)`` of a record, as :func:`is_press` takes them."""
    return _held_released(m, rec.key_depth_m, rec.stroke_m)


def _held_released(m: mujoco.MjModel, depth_m, stroke_m: float) -> tuple[float, bool]:
    held = longest_hold_s(depth_m, stroke_m, m.opt.timestep, HOLD_FRACTION)
    released = bool(len(depth_m)) and depth_m[-1] <= RELEASED_FRACTION * stroke_m
    return held, released


def _judge(m, plan: PressPlan, rec: PressRecord, force_n: float, stage: str) -> Attempt:
    held, released = held_and_released(m, rec)
    return Attempt(plan, rec, held, float(rec.key_depth_m.max(initial=0.0)), released, force_n, stage)


def _rollout(m, qpos0, qvel0, plan: PressPlan, force_n: float, stage: str) -> Attempt:
    def hold(q):
        t = bound.tensions_for_key_force(m, q, force_n)
        if t is None:
            b = bound.key_force_bound(m, q)
            t = b.tensions_n if b.feasible else None
        return t

    return _judge(m, plan, simulate_press(m, plan, qpos0, qvel0, hold_tensions=hold), force_n, stage)


def make_plan(m, q_rest, b: bound.KeyBound, how: Approach, timing: PressTiming, **changes) -> PressPlan | None:
    """The plan pressing at ``b``'s posture with the bound's tensions there as its feed-forward,
    or None where no approach reaches it."""
    way = approach_waypoints(m, q_rest, b.q_rad, how)
    if way is None:
        return None
    return PressPlan(q_press_rad=b.q_rad, tensions_press_n=b.tensions_n, approach_rad=way[0], descent_points=way[1],
                     limit_side=limit_sides(m, b.q_rad), kp_1_s2=how.kp_1_s2, kd_1_s=2.0 * np.sqrt(how.kp_1_s2),
                     contact_mode=how.contact_mode, min_pace=how.min_pace, timing=timing, **changes)


def _tension_seeds(attempts: list[Attempt], count: int) -> list[Attempt]:
    """The deepest attempts, one per pressing posture, deepest first."""
    per_posture: dict = {}
    for a in attempts:
        k = tuple(np.round(a.plan.q_press_rad, 4))
        if k not in per_posture or a.depth_max_m > per_posture[k].depth_max_m:
            per_posture[k] = a
    return sorted(per_posture.values(), key=lambda a: -a.depth_max_m)[:count]


def search_press(m: mujoco.MjModel, qpos0, qvel0, need_n: float, config: SearchConfig = SearchConfig(),
                 progress_fn: Callable[[int, Attempt], None] | None = None, ranked=None) -> SearchResult:
    """Look for a keystroke of model ``m`` (the variant, with the key) from ``(qpos0, qvel0)``.

    ``need_n``: the key force that holds it at ``HOLD_FRACTION`` of its stroke (postures whose
    bound is below it are not tried); ``ranked``: the pressing postures' bounds, if computed.  ``progress_fn(attempt_index, attempt)`` after each rollout.
    Returns the first press found (``pressed``) or None, and the best attempt either way.
    """
    t0 = time.perf_counter()
    q_rest = np.asarray(qpos0)[bound.finger_qpos(m)]
    best: Attempt | None = None
    n = 0

    attempts: list[Attempt] = []

    budget = Budget(config.step_budget, config.time_budget_s)

    def consider(a: Attempt) -> bool:
        nonlocal best, n
        n += 1
        if a.stage not in ("tensions", "caught"):  # these stages count their own rollouts
            budget.spend(len(a.record.key_depth_m))
        if a.stage == "posture":
            attempts.append(a)
        if best is None or a.score > best.score:
            best = a
        if progress_fn is not None:
            progress_fn(n, a)
        return is_press(a.held_s, a.released, config.hold_margin_s)

    def out_of_time() -> bool:
        return budget.exhausted() is not None

    candidates = best_postures(m, need_n, config.postures, config.min_separation_deg, ranked)
    found: dict | None = None

    def posture_pass(approaches) -> Attempt | None:
        nonlocal found
        for how in approaches:
            for b in candidates:
                if out_of_time():
                    return None
                force = key_force_target_n(b.force_n, need_n)
                plan = make_plan(m, q_rest, b, how, config.timing)
                if plan is None:
                    continue
                a = _rollout(m, qpos0, qvel0, plan, force, "posture")
                if consider(a):
                    return a
                if found is None or a.score > found["score"]:
                    found = {"score": a.score, "bound": b, "how": how, "force": force}
        return None

    def done(a: Attempt | None) -> SearchResult:
        return SearchResult(a, a if a is not None else best, n, time.perf_counter() - t0, budget.spent,
                            None if a is not None else budget.exhausted())

    pressed = posture_pass(CONFIGS[:config.first_approaches])
    if pressed is not None or out_of_time() or found is None:
        return done(pressed)
    caught_patterns: np.ndarray | None = None
    caught_seeds: set = set()

    def caught() -> Attempt | None:
        """The catch stage over the deepest posture attempts not caught before (the patterns
        measured once)."""
        nonlocal caught_patterns
        if config.catch_config is None or out_of_time():
            return None
        if caught_patterns is None:
            caught_patterns, steps = catch.hold_patterns(m, ranked or candidates, config.catch_config)
            budget.spend(steps)
        seeds = [a for a in sorted(attempts, key=lambda a: -a.depth_max_m) if id(a) not in caught_seeds]
        seeds = seeds[:config.catch_config.seeds]
        caught_seeds.update(id(a) for a in seeds)
        if not seeds:
            return None
        stroke = seeds[0].record.stroke_m
        rec = catch.catch_press(m, qpos0, qvel0, [s.record for s in seeds], caught_patterns, config.catch_config,
                                lambda depth: is_press(*_held_released(m, depth, stroke), config.hold_margin_s),
                                budget)
        if rec is None:
            return None
        a = _judge(m, seeds[0].plan, rec, need_n, "caught")
        return a if consider(a) else None

    pressed = caught()
    if pressed is not None or out_of_time():
        return done(pressed)
    for seed in _tension_seeds(attempts, config.tension_seeds):
        if out_of_time():
            return done(None)
        record, _ = trajectory.optimise_tensions(
            m, qpos0, qvel0, seed.record, lambda r: is_press(*held_and_released(m, r), config.hold_margin_s),
            config.trajectory_config, budget=budget)
        a = _judge(m, seed.plan, record, seed.key_force_target_n, "tensions")
        if consider(a):
            return done(a)
    pressed = posture_pass(CONFIGS[config.first_approaches:])
    if pressed is None and not out_of_time():
        pressed = caught()
    if pressed is not None or out_of_time():
        return done(pressed)
    rng = np.random.default_rng(config.seed)
    centre = dict(found)
    centre_score = found["score"]
    for _ in range(config.refine_rounds):
        improved = None
        for _ in range(4):
            if out_of_time():
                return done(None)
            b = centre["bound"]
            force = float(np.clip(centre["force"] * np.exp(rng.normal(0, 0.15)), need_n, max(b.force_n, need_n)))
            how = dataclasses.replace(centre["how"], kp_1_s2=float(np.clip(centre["how"].kp_1_s2 * 2 ** rng.normal(0, 0.7),
                                                                          200.0, 4e4)))
            plan = make_plan(m, q_rest, b, how, config.timing, press_extra_rad=float(abs(rng.normal(0, 0.05))),
                             limit_push_rad=float(abs(rng.normal(0.05, 0.03))))
            if plan is None:
                continue
            a = _rollout(m, qpos0, qvel0, plan, force, "refine")
            if consider(a):
                return done(a)
            if a.score > centre_score and (improved is None or a.score > improved[0]):
                improved = (a.score, {"bound": b, "how": how, "force": force})
        if improved is not None:
            centre_score, centre = improved[0], {**improved[1], "score": improved[0]}
    return done(None)
