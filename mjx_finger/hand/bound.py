"""Static bounds for the independence task with a coupling: when can the neighbour not stay still?

**Juncturae.**
With juncturae of stiffness ``k`` (:func:`mjx_finger.hand.couplings.add_juncturae`) the spring's
tension is ``J = k (a_P . q_P - a_N . q_N)``: ``a`` the EDs' length changes per radian at the
straight finger, ``q`` the flexion angles of the presser P and the neighbour N.  A neighbour at
rest has, at its MCP flexion axis, only its ED to extend it (every other tendon of the finger
flexes the MCP), so its ED must carry

    F_ED >= J + g(q_N) / r_ED

``g``: gravity's flexing torque about the neighbour's MCP, ``r_ED``: the ED's MCP arm (the
junctura's coefficient there is the same arm).  The presser's key pressed to >= 95 % of its stroke
puts its fingertip pad below a height, which bounds ``a_P . q_P`` from below (over every
posture doing so: a grid over the joint ranges refined by SLSQP).  If even the least ``F_ED`` over
the neighbour's still postures (within ``still_deg`` of straight) exceeds its maximum, the
neighbour cannot be at rest while the key is held: the verdict ``cannot`` (quasi-static: it holds
for a neighbour at rest; a moving one would leave the still band within the hold).

**A shared flexor** (:func:`mjx_finger.hand.couplings.add_shared_flexor`: one belly of tension
``T`` on the two FPs, a split of stiffness ``k`` on the difference of their excursions
``e = r_FP . q``, the FP's shortening): the neighbour's FP carries ``T/2 + k (e_P - e_N)``, so at
the still neighbour's MCP

    r_ED F_ED >= g(q_N) + r_FP,MCP (T/2 + k (e_P - e_N)),   T >= 0

and ``F_ED <= F_ED,max`` caps the neighbour's FP tension at ``(F_ED,max - g/r_ED) r_ED / r_FP,MCP``.
Pressing needs ``e_P >= e_P,min`` (the least FP excursion with the pad in the key, as above); the
still neighbour reaches at most ``e_N,max``.  When ``e_P,min <= e_N,max`` the neighbour can match
the presser's excursion inside its still band, the split then carries nothing, and no stiffness
gives ``cannot``: the bound only narrows the presser's postures to ``e_P <= e_N,max + cap / k``
with the belly slack.  Otherwise ``cannot`` above ``k* = cap / (e_P,min - e_N,max)``.

**Soft limits.**  Both presser minima sit on the PIP's or DIP's hyperextension limit, and the
limits are soft: under the key's load a joint goes a few degrees past its range (the DIP about
5 deg in the hand's presses), which lowers the presser's least excursion.  ``limit_margin_deg``
widens the presser's ranges by that much; a ``cannot`` holds for presses whose joints stay
within the widened ranges.
"""

from __future__ import annotations

import dataclasses
import itertools
import math

import mujoco
import numpy as np
import scipy.optimize

from mjx_finger.hand.builder import FINGERS
from mjx_finger.hand.couplings import straight_tendon_jacobian
from mjx_finger.hand.model import load_hand_spec

JOINTS = ("MCP", "PIP", "DIP")


@dataclasses.dataclass(frozen=True)
class JuncturaBound:
    presser_min_excursion_m: float
    """Least ``a_P . q_P`` over the presser's pressing postures (m)."""
    presser_posture_deg: tuple[float, float, float]
    neighbour_max_excursion_m: float
    ed_needed_at_zero_n: float
    """Least ED tension the still neighbour needs without juncturae (N)."""
    ed_max_n: float
    ed_per_stiffness_m: float
    """Least (over still postures) added ED tension per N/m of stiffness: ``a_P q_P - a_N q_N`` (m)."""

    def needed_n(self, stiffness_n_m: float) -> float:
        """The least ED tension the still neighbour needs at that stiffness (N)."""
        return self.ed_needed_at_zero_n + stiffness_n_m * max(0.0, self.ed_per_stiffness_m)

    def verdict(self, stiffness_n_m: float) -> str:
        return "cannot" if self.needed_n(stiffness_n_m) > self.ed_max_n else "open"

    @property
    def critical_stiffness_n_m(self) -> float:
        """The stiffness above which the verdict is ``cannot`` (N/m)."""
        if self.ed_per_stiffness_m <= 0:
            return math.inf
        return (self.ed_max_n - self.ed_needed_at_zero_n) / self.ed_per_stiffness_m


def _finger(m, finger):
    js = [m.joint(f"{finger}_{j}") for j in JOINTS]
    return [j.qposadr[0] for j in js], [j.dofadr[0] for j in js], [m.jnt_range[j.id] for j in js]


def _two_finger_model(presser: str, neighbour: str):
    order = tuple(f for f in FINGERS if f in (presser, neighbour))
    if len(order) != 2:
        raise ValueError(f"presser and neighbour must be two fingers of {FINGERS}, got {presser!r}, {neighbour!r}")
    m, jac = straight_tendon_jacobian(load_hand_spec(fingers=order, piano_keys=True))
    return m, jac, mujoco.MjData(m)


def _presser_min_excursion(m, d, presser: str, a_p: np.ndarray, full_press_fraction: float,
                           grid: int, limit_margin_deg: float = 0.0) -> tuple[float, np.ndarray]:
    """Least ``a_p . q`` over the presser's postures with its pad >= ``full_press_fraction`` of
    the stroke into its key (a grid over the joint ranges, each widened by ``limit_margin_deg``
    at both ends, refined by SLSQP), and that posture."""
    qa_p, _, rng_p = _finger(m, presser)
    give = math.radians(limit_margin_deg)
    rng_p = [np.array([lo - give, hi + give]) for lo, hi in rng_p]
    key = m.joint(f"{presser}_key").id
    stroke = -float(m.jnt_range[key][0])
    top_z = float(m.body(f"{presser}_key").pos[2])
    pad = m.geom(f"{presser}_fingertip_pad").id
    z_max = top_z - full_press_fraction * stroke

    def pad_bottom(q):
        d.qpos[:] = 0
        d.qpos[qa_p] = q
        mujoco.mj_kinematics(m, d)
        return float(d.geom_xpos[pad, 2] - m.geom_size[pad, 0])

    axes = [np.linspace(lo, hi, grid) for lo, hi in rng_p]
    best, best_q = math.inf, None
    for q in itertools.product(*axes):
        q = np.array(q)
        if a_p @ q < best and pad_bottom(q) <= z_max:
            best, best_q = float(a_p @ q), q
    res = scipy.optimize.minimize(lambda q: a_p @ q, best_q, method="SLSQP", bounds=rng_p,
                                  constraints=[{"type": "ineq", "fun": lambda q: z_max - pad_bottom(q)}])
    if res.success and pad_bottom(res.x) <= z_max + 1e-9 and a_p @ res.x < best:
        best, best_q = float(a_p @ res.x), res.x
    return best, best_q


def _still_neighbour(m, d, neighbour: str, a_n: np.ndarray, r_ed: float, still_deg: float) -> tuple[float, float]:
    """(least ED tension (N) gravity needs at the MCP, largest ``a_n . q`` (m)) over the
    neighbour's postures within ``still_deg`` of straight (a grid of 11 a joint)."""
    qa_n, dofs_n, _ = _finger(m, neighbour)
    band = math.radians(still_deg)
    need0, exc = math.inf, -math.inf
    for q in itertools.product(*[np.linspace(-band, band, 11)] * 3):
        q = np.array(q)
        d.qpos[:] = 0
        d.qpos[qa_n] = q
        d.qvel[:] = 0
        mujoco.mj_forward(m, d)
        gflex = -float(d.qfrc_bias[dofs_n[0]])  # gravity's flexing torque at the neighbour's MCP
        need0 = min(need0, gflex / r_ed)
        exc = max(exc, float(a_n @ q))
    return need0, exc


def juncturae_bound(presser: str = "index", neighbour: str = "middle", *, still_deg: float = 5.0,
                    full_press_fraction: float = 0.95, grid: int = 41, limit_margin_deg: float = 0.0) -> JuncturaBound:
    """The juncturae bound of the module docstring for the two-finger hand with keys
    (``limit_margin_deg``: as :func:`shared_flexor_bound`'s)."""
    m, jac, d = _two_finger_model(presser, neighbour)
    _, dofs_p, _ = _finger(m, presser)
    _, dofs_n, _ = _finger(m, neighbour)
    a_p = jac[m.tendon(f"{presser}_ED").id, dofs_p]
    a_n = jac[m.tendon(f"{neighbour}_ED").id, dofs_n]
    best, best_q = _presser_min_excursion(m, d, presser, a_p, full_press_fraction, grid, limit_margin_deg)
    need0, exc = _still_neighbour(m, d, neighbour, a_n, float(a_n[0]), still_deg)
    ed_max = float(m.actuator_ctrlrange[m.actuator(f"{neighbour}_ED").id, 1])
    return JuncturaBound(presser_min_excursion_m=best, presser_posture_deg=tuple(np.degrees(best_q).round(2)),
                         neighbour_max_excursion_m=exc, ed_needed_at_zero_n=need0, ed_max_n=ed_max,
                         ed_per_stiffness_m=best - exc)


@dataclasses.dataclass(frozen=True)
class SharedFlexorBound:
    """The shared flexor's bound (module docstring); excursions are the FP's shortening (m)."""

    presser_min_excursion_m: float
    """Least ``e_P`` over the presser's pressing postures (m)."""
    presser_posture_deg: tuple[float, float, float]
    neighbour_max_excursion_m: float
    """Largest ``e_N`` of the still neighbour (m)."""
    ed_needed_at_zero_n: float
    """Least ED tension gravity alone needs at the still neighbour's MCP (N)."""
    ed_max_n: float
    fp_per_ed_arm: float
    """``r_FP,MCP / r_ED`` of the neighbour."""

    @property
    def neighbour_fp_max_n(self) -> float:
        """The largest FP tension the still neighbour's ED can hold at its MCP (N)."""
        return (self.ed_max_n - self.ed_needed_at_zero_n) / self.fp_per_ed_arm

    def needed_n(self, stiffness_n_m: float) -> float:
        """The least ED tension the still neighbour needs while the presser presses (N)."""
        gap = self.presser_min_excursion_m - self.neighbour_max_excursion_m
        return self.ed_needed_at_zero_n + self.fp_per_ed_arm * stiffness_n_m * max(0.0, gap)

    def verdict(self, stiffness_n_m: float) -> str:
        return "cannot" if self.needed_n(stiffness_n_m) > self.ed_max_n else "open"

    @property
    def critical_stiffness_n_m(self) -> float:
        """The split stiffness above which the verdict is ``cannot`` (N/m; inf: none)."""
        gap = self.presser_min_excursion_m - self.neighbour_max_excursion_m
        if gap <= 0:
            return math.inf
        return (self.ed_max_n - self.ed_needed_at_zero_n) / (self.fp_per_ed_arm * gap)

    def presser_max_excursion_m(self, stiffness_n_m: float) -> float:
        """The largest ``e_P`` with the belly slack (``T = 0``) the still neighbour can hold (m)."""
        if stiffness_n_m <= 0:
            return math.inf
        return self.neighbour_max_excursion_m + self.neighbour_fp_max_n / stiffness_n_m


def shared_flexor_bound(presser: str = "index", neighbour: str = "middle", *, still_deg: float = 5.0,
                        full_press_fraction: float = 0.95, grid: int = 41,
                        limit_margin_deg: float = 0.0) -> SharedFlexorBound:
    """The shared flexor's bound of the module docstring for the two-finger hand with keys (the
    split's spring is linear in the joint angles, so the excursions are exact).

    ``limit_margin_deg`` widens the presser's joint ranges: the limits are soft, and under the
    key's load the presser's PIP and DIP go past their hyperextension limits (module docstring)."""
    m, jac, d = _two_finger_model(presser, neighbour)
    _, dofs_p, _ = _finger(m, presser)
    _, dofs_n, _ = _finger(m, neighbour)
    a_p = -jac[m.tendon(f"{presser}_FP").id, dofs_p]
    a_n = -jac[m.tendon(f"{neighbour}_FP").id, dofs_n]
    r_ed = float(jac[m.tendon(f"{neighbour}_ED").id, dofs_n[0]])
    best, best_q = _presser_min_excursion(m, d, presser, a_p, full_press_fraction, grid, limit_margin_deg)
    need0, exc = _still_neighbour(m, d, neighbour, a_n, r_ed, still_deg)
    ed_max = float(m.actuator_ctrlrange[m.actuator(f"{neighbour}_ED").id, 1])
    return SharedFlexorBound(presser_min_excursion_m=best, presser_posture_deg=tuple(np.degrees(best_q).round(2)),
                             neighbour_max_excursion_m=exc, ed_needed_at_zero_n=need0, ed_max_n=ed_max,
                             fp_per_ed_arm=float(a_n[0]) / r_ed)
