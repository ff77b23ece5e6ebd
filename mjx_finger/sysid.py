"""Identify the finger model from the physical finger's recordings, by gradient descent through MJX.

The thesis (chapter 6) proposed fitting the immeasurable parameters by gradient
descent and never did; this module does it (``docs/identification.md``).

Pieces, pure functions over pytrees in the core:

* :data:`PARAM_SPECS`: every fitted parameter with its physical bounds and the
  thesis' value.  The optimiser works on unconstrained ``raw`` values; the
  physical value is ``lo + (hi - lo) * sigmoid(raw)`` (:func:`from_raw`), so every
  iterate is inside its bounds.
* :func:`apply_params`: ``mjx.Model`` edit (damping, Coulomb friction, masses,
  CoM, per-crossing moment arms, load-cell gain/offset as actuator gain/bias,
  joint-limit softness and range, timestep), differentiable.
* :func:`make_batch` / :func:`simulate_batch`: the recordings (plus the IPJ
  coupling experiment) as one padded, ``vmap``-ed batch of rollouts.
* :func:`loss_fn`: fingertip MSE (the data README's RMSE squared) per recording +
  IPJ-coupling RMS (deg, weighted) + a regulariser toward the thesis' values.
* :func:`fit`: optax Adam on the raw values (jit of value_and_grad).
* :func:`build_spec` / :func:`write_identified`: the identified MJCF through MjSpec,
  and the JSON parameter file that :func:`load_identified_model` (and
  ``python -m mjx_finger.replay --params``) read.

CLI: ``python -m mjx_finger.sysid --data ../shared/physical --out DIR [--loo]``.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import pathlib
import sys
import time

import jax
import jax.numpy as jnp
import mujoco
import numpy as np

from mjx_finger import constraint_solve
from mjx_finger import constants as C
from mjx_finger import data as D

# --------------------------------------------------------------------------- parameters

CROSSINGS: tuple[tuple[str, str], ...] = (
    ("IO", "MCP"), ("IO", "PIP"), ("FP", "MCP"), ("FP", "PIP"), ("FP", "DIP"),
    ("ED", "MCP"), ("ED", "PIP"), ("ED", "DIP"),
)
"""Tendon-joint crossings with a fitted moment-arm scale (FS is not actuated on the real finger)."""
CELLS: tuple[str, ...] = ("IO", "FP", "ED")
"""Load cells (= actuated tendons) with a fitted gain and offset."""

MJCF_LIMIT_TIMECONST_S = 0.002
"""The MJCF's ``solreflimit`` time constant (``docs/model.md``); MuJoCo raises it to 2 steps."""


@dataclasses.dataclass(frozen=True)
class Spec:
    lo: float
    hi: float
    thesis: tuple
    unit: str
    doc: str


def _vec(v, n):
    return tuple(float(v) for _ in range(n)) if np.isscalar(v) else tuple(float(x) for x in v)


PARAM_SPECS: dict[str, Spec] = {
    "damping_nms": Spec(0.01, 3.0, tuple(C.JOINT_DAMPING_NMS[j] for j in C.JOINTS), "N m s/rad",
                        "viscous joint friction MCP, PIP, DIP"),
    "friction_nm": Spec(0.0, 0.3, _vec(0.0, 3), "N m", "Coulomb joint friction (MuJoCo frictionloss) MCP, PIP, DIP"),
    "mass_scale": Spec(0.5, 2.0, _vec(1.0, 3), "x", "phalanx mass (and inertia) multiplier proximal, middle, distal"),
    "com_fraction": Spec(0.3, 0.7, _vec(C.COM_FRACTION, 3), "of length", "CoM position along each phalanx"),
    "arm_scale": Spec(0.7, 1.3, _vec(1.0, len(CROSSINGS)), "x",
                      "moment-arm multiplier per crossing " + ", ".join(f"{t}@{j}" for t, j in CROSSINGS)),
    "gain": Spec(0.5, 1.5, _vec(1.0, 3), "x", "load-cell gain IO, FP, ED (true = gain * measured + offset)"),
    "offset_n": Spec(-3.0, 3.0, _vec(0.0, 3), "N", "load-cell offset IO, FP, ED"),
    "limit_timeconst_s": Spec(0.006, 0.2, _vec(MJCF_LIMIT_TIMECONST_S, 3), "s",
                              "joint-limit (ligament) softness: solreflimit time constant MCP, PIP, DIP"),
    "range_shift_deg": Spec(-20.0, 20.0, _vec(0.0, 6), "deg",
                            "joint-limit shift MCP lo, MCP hi, PIP lo, PIP hi, DIP lo, DIP hi"),
    "q0_deg": Spec(-20.0, 20.0, _vec(0.0, 3), "deg", "initial pose MCP, PIP, DIP (flexion +)"),
    "delay_s": Spec(0.0, 0.5, (0.0,), "s", "delay between measured force and motion"),
    "sheath_mu": Spec(0.0, 0.6, _vec(0.0, 3), "x tension",
                      "tendon-sheath (capstan) friction IO, FP, ED: Coulomb friction on the tendon "
                      "= sheath_mu * cell tension (linearised exp(mu*theta) - 1)"),
}
"""Fitted parameters: bounds ``[lo, hi]``, the thesis' (or the MJCF's) value, unit."""

OPTIONAL_PARAMS: tuple[str, ...] = ("sheath_mu",)
"""Parameters a file may omit (files written before they existed): they take their
thesis value, i.e. no sheath friction (``exp(0) = 1``)."""

START_FRACTION_MIN = 0.02
"""Where a thesis value sits at (or below) a bound, the fit starts this fraction inside it."""


def thesis_values() -> dict[str, np.ndarray]:
    return {k: np.asarray(s.thesis, dtype=np.float64) for k, s in PARAM_SPECS.items()}


START_FRACTION_NEAR = 1e-4
"""A value merely near a bound (a fitted start) is kept, at least this fraction inside it."""


def to_raw(phys: dict) -> dict:
    """Physical values -> unconstrained raw values.  Values at (or beyond) a bound, such as
    the thesis' zero friction, start ``START_FRACTION_MIN`` inside it (where the gradient can
    still move them); values already inside (a fitted start) stay where they are, at least
    ``START_FRACTION_NEAR`` inside."""
    raw = {}
    for k, s in PARAM_SPECS.items():
        u = (np.asarray(phys[k], dtype=np.float64) - s.lo) / (s.hi - s.lo)
        at_bound = (u <= 1e-9) | (u >= 1.0 - 1e-9)
        u = np.where(at_bound, np.clip(u, START_FRACTION_MIN, 1.0 - START_FRACTION_MIN),
                     np.clip(u, START_FRACTION_NEAR, 1.0 - START_FRACTION_NEAR))
        raw[k] = jnp.asarray(np.log(u) - np.log1p(-u))
    return raw


def from_raw(raw: dict) -> dict:
    """Unconstrained raw -> physical values, each strictly inside its bounds."""
    return {k: s.lo + (s.hi - s.lo) * jax.nn.sigmoid(raw[k]) for k, s in PARAM_SPECS.items()}


def regulariser(phys: dict) -> jax.Array:
    """Sum of squared deviations from the thesis' values, each in units of its bound width."""
    total = 0.0
    for k, s in PARAM_SPECS.items():
        total = total + jnp.sum(((phys[k] - jnp.asarray(s.thesis)) / (s.hi - s.lo)) ** 2)
    return total


def check_params(phys: dict) -> dict[str, np.ndarray]:
    """Validate a parameter dict (names, shapes, bounds); returns float64 numpy arrays."""
    out = {}
    phys = {**{k: PARAM_SPECS[k].thesis for k in OPTIONAL_PARAMS if k not in phys}, **phys}
    missing = [k for k in PARAM_SPECS if k not in phys]
    unknown = [k for k in phys if k not in PARAM_SPECS]
    if missing or unknown:
        raise SysidError(f"parameters: missing {missing}, unknown {unknown}; expected exactly {list(PARAM_SPECS)}")
    for k, s in PARAM_SPECS.items():
        v = np.asarray(phys[k], dtype=np.float64).reshape(-1)
        if v.shape != (len(s.thesis),):
            raise SysidError(f"parameter {k}: {v.size} value(s), expected {len(s.thesis)} ({s.doc})")
        if not np.all(np.isfinite(v)) or np.any(v < s.lo - 1e-9) or np.any(v > s.hi + 1e-9):
            raise SysidError(f"parameter {k} = {v.tolist()} is outside its bounds [{s.lo}, {s.hi}] {s.unit}")
        out[k] = v
    return out


class SysidError(ValueError):
    """Bad identification input (parameter file, options); the message says what is wrong."""


# --------------------------------------------------------------------------- the model

def base_spec(path=None) -> mujoco.MjSpec:
    """The finger prepared for identification: every field the fit edits exists in the compiled model.

    Joint frictionloss is set (tiny) so MuJoCo/MJX allocate its constraint rows, and the
    actuators become ``gain * ctrl + bias`` (affine) with the force clipped at ``>= 0``
    (``forcerange``), so a load-cell gain/offset is an actuator parameter.
    """
    from mjx_finger.model import load_spec

    spec = load_spec(path)
    for j in C.JOINTS:
        spec.joint(j).frictionloss = 1e-9
    for t in C.TENDONS:
        a = spec.actuator(t)
        a.biastype = mujoco.mjtBias.mjBIAS_AFFINE
        a.forcelimited = mujoco.mjtLimited.mjLIMITED_TRUE
        a.forcerange = [0.0, 4 * C.MAX_TENDON_FORCE_N]
    for t in CELLS:
        spec.tendon(t).frictionloss = 1e-9  # allocate the sheath-friction rows (set per step)
    return spec


@dataclasses.dataclass(frozen=True)
class Index:
    """Static indices into the compiled model (by name; built once)."""

    dofs: np.ndarray
    jnts: np.ndarray
    qadr: np.ndarray
    bodies: np.ndarray
    acts: np.ndarray  # actuators of CELLS
    lengths: np.ndarray
    mass0: np.ndarray
    inertia0: np.ndarray
    range0: np.ndarray  # [3, 2] rad
    crossing_geoms: tuple  # per crossing: geom ids (0 or 1)
    crossing_sites: tuple  # per crossing: site ids
    crossing_anchor: tuple  # per crossing: [n, 3]

    @classmethod
    def from_model(cls, m: mujoco.MjModel) -> "Index":
        axis_x = {"MCP": 0.0, "PIP": float(m.body("middle").pos[0]), "DIP": float(m.body("distal").pos[0])}
        geoms, sites, anchors = [], [], []
        for t, j in CROSSINGS:
            g, s, a = [], [], []
            if t == "ED" and j == "DIP":
                i = 1
                while mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, f"ED_T{i}_insertion") >= 0:
                    s.append(m.site(f"ED_T{i}_insertion").id)
                    a.append([0.0, 0.0, 0.0])
                    i += 1
            else:
                g.append(m.geom(f"{t}_{j}_pulley").id)
                for part, anchor in (("in", axis_x[j]), ("side", axis_x[j]), ("out", 0.0)):
                    s.append(m.site(f"{t}_{j}_{part}").id)
                    a.append([anchor, 0.0, 0.0])
            geoms.append(np.array(g, dtype=int))
            sites.append(np.array(s, dtype=int))
            anchors.append(np.array(a, dtype=float).reshape(-1, 3))
        bodies = np.array([m.body(b).id for b in C.BODIES])
        jnts = np.array([m.joint(j).id for j in C.JOINTS])
        return cls(
            dofs=np.array([m.joint(j).dofadr[0] for j in C.JOINTS]),
            jnts=jnts,
            qadr=np.array([m.joint(j).qposadr[0] for j in C.JOINTS]),
            bodies=bodies,
            acts=np.array([m.actuator(t).id for t in CELLS]),
            lengths=np.asarray(C.LENGTHS_M),
            mass0=np.array(m.body_mass[bodies]),
            inertia0=np.array(m.body_inertia[bodies]),
            range0=np.array(m.jnt_range[jnts]),
            crossing_geoms=tuple(geoms), crossing_sites=tuple(sites), crossing_anchor=tuple(anchors),
        )


def apply_params(mx, idx: Index, p: dict, timestep_s=None):
    """Return ``mx`` (an ``mjx.Model`` of :func:`base_spec`) with the physical parameters ``p``.

    Pure and differentiable in ``p`` (and ``timestep_s``).  Leaves compile-time
    derived constants (``dof_invweight0``, subtree masses) at their compiled values.
    """
    dofs, jnts, bodies = idx.dofs, idx.jnts, idx.bodies
    scale = p["mass_scale"]
    body_mass = mx.body_mass.at[bodies].set(jnp.asarray(idx.mass0) * scale)
    body_inertia = mx.body_inertia.at[bodies].set(jnp.asarray(idx.inertia0) * scale[:, None])
    body_ipos = mx.body_ipos.at[bodies, 0].set(p["com_fraction"] * jnp.asarray(idx.lengths))
    geom_size, site_pos = mx.geom_size, mx.site_pos
    for k in range(len(CROSSINGS)):
        s = p["arm_scale"][k]
        if idx.crossing_geoms[k].size:
            ids = idx.crossing_geoms[k]
            geom_size = geom_size.at[ids, 0].set(mx.geom_size[ids, 0] * s)
        ids = idx.crossing_sites[k]
        anchor = jnp.asarray(idx.crossing_anchor[k])
        site_pos = site_pos.at[ids].set(anchor + (mx.site_pos[ids] - anchor) * s)
    gainprm = mx.actuator_gainprm.at[idx.acts, 0].set(p["gain"])
    biasprm = mx.actuator_biasprm.at[idx.acts, 0].set(p["offset_n"])
    solref = mx.jnt_solref.at[jnts, 0].set(p["limit_timeconst_s"])
    rng = jnp.asarray(idx.range0) + jnp.deg2rad(p["range_shift_deg"]).reshape(3, 2)
    jnt_range = mx.jnt_range.at[jnts].set(rng)
    out = mx.replace(
        dof_damping=mx.dof_damping.at[dofs].set(p["damping_nms"]),
        dof_frictionloss=mx.dof_frictionloss.at[dofs].set(p["friction_nm"]),
        body_mass=body_mass, body_inertia=body_inertia, body_ipos=body_ipos,
        geom_size=geom_size, site_pos=site_pos,
        actuator_gainprm=gainprm, actuator_biasprm=biasprm, jnt_solref=solref, jnt_range=jnt_range,
    )
    out = with_invweight0(out)
    if timestep_s is not None:
        out = out.replace(opt=out.opt.replace(timestep=jnp.asarray(timestep_s, dtype=out.opt.timestep.dtype)))
    return out


def with_invweight0(mx):
    """``mx`` with ``dof_invweight0`` and ``tendon_invweight0`` recomputed for its (edited)
    masses and geometry, as MuJoCo's compiler does: ``diag(M^-1)`` and ``diag(J M^-1 J^T)``
    at ``qpos0``.  They set the friction and limit rows' regularisation, so without this
    the MJX rollout of edited parameters drifts from C MuJoCo's replay of the exported MJCF."""
    from mujoco import mjx
    from mujoco.mjx._src.support import full_m

    d = mjx.make_data(mx).replace(qpos=mx.qpos0)
    d = mjx.kinematics(mx, d)
    d = mjx.com_pos(mx, d)
    d = mjx.tendon(mx, d)
    d = mjx.crb(mx, d)
    minv = jnp.linalg.inv(full_m(mx, d))
    j = d._impl.ten_J
    return mx.replace(dof_invweight0=jnp.diag(minv), tendon_invweight0=jnp.einsum("ij,jk,ik->i", j, minv, j))


def build_spec(phys: dict, path=None, n_sub: int = 3, timed: bool = False) -> mujoco.MjSpec:
    """The identified finger as an ``MjSpec`` (edits of ``models/finger.xml``, no string templates).

    The load-cell calibration lives in the actuators (``force = gain * ctrl + offset``,
    clipped at 0), so the MJCF is driven by the *measured* forces; the initial pose is
    the keyframe ``start``; the force delay is the custom numeric ``force_delay_s``,
    ``force_interp_linear = 1`` tells the replay to interpolate the measured rows
    linearly in time and ``replay_n_sub`` is the number of MuJoCo steps per data row
    the parameters were identified with (see :func:`mjx_finger.replay.drive`).
    """
    p = check_params(phys)
    spec = base_spec(path)
    for i, j in enumerate(C.JOINTS):
        jt = spec.joint(j)
        jt.damping = [float(p["damping_nms"][i]), *jt.damping[1:]]
        jt.frictionloss = float(p["friction_nm"][i])
        jt.solref_limit = [float(p["limit_timeconst_s"][i]), float(jt.solref_limit[1])]
        lo, hi = jt.range
        jt.range = [lo + math.radians(p["range_shift_deg"][2 * i]), hi + math.radians(p["range_shift_deg"][2 * i + 1])]
    for i, b in enumerate(C.BODIES):
        body = spec.body(b)
        s = float(p["mass_scale"][i])
        body.mass = body.mass * s
        body.inertia = [v * s for v in body.inertia]
        body.ipos = [float(p["com_fraction"][i]) * C.LENGTHS_M[i], 0.0, 0.0]
    from mjx_finger.model import scale_moment_arm

    for (t, j), s in zip(CROSSINGS, p["arm_scale"]):
        scale_moment_arm(spec, t, j, float(s))
    for i, t in enumerate(CELLS):
        a = spec.actuator(t)
        a.gainprm = [float(p["gain"][i]), *a.gainprm[1:]]
        a.biasprm = [float(p["offset_n"][i]), *a.biasprm[1:]]
    qpos = np.zeros(3)
    qpos[:] = np.deg2rad(p["q0_deg"])
    spec.add_key(name="start", qpos=qpos.tolist())
    spec.add_numeric(name="force_delay_s", data=[float(p["delay_s"][0])])
    spec.add_numeric(name="force_interp_linear", data=[1.0])
    spec.add_numeric(name="replay_n_sub", data=[float(n_sub)])
    if timed:
        spec.add_numeric(name="force_time_stamps", data=[1.0])
    spec.add_numeric(name="sheath_mu", data=[float(x) for x in p["sheath_mu"]])
    return spec


def params_from_file(path) -> dict[str, np.ndarray]:
    """Read an identified-parameter JSON (``models/identified_params.json``)."""
    path = pathlib.Path(path)
    if not path.exists():
        raise SysidError(f"parameter file not found: {path}")
    if not path.is_file():
        raise SysidError(f"{path} is not a file; an identified-parameter JSON is (e.g. models/identified_params.json)")
    try:
        obj = json.loads(path.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as err:
        raise SysidError(f"{path}: not valid JSON ({err})") from None
    if not isinstance(obj, dict) or "params" not in obj:
        raise SysidError(f"{path}: expected a JSON object with a 'params' object ({list(PARAM_SPECS)})")
    try:
        return check_params(obj["params"])
    except SysidError as err:
        raise SysidError(f"{path}: {err}") from None


def load_identified_model(path=None) -> mujoco.MjModel:
    """Compile the finger with identified parameters: ``path`` is a parameter JSON file
    (default ``models/identified_params.json``) or an MJCF (``.xml``, loaded as is)."""
    from mjx_finger.model import MODELS_DIR, compile_spec, load_model

    path = pathlib.Path(path) if path is not None else MODELS_DIR / "identified_params.json"
    if path.suffix.lower() == ".xml":
        return load_model(path)
    params = params_from_file(path)
    meta = json.loads(path.read_text()).get("meta", {})
    return compile_spec(build_spec(params, n_sub=int(meta.get("n_sub", 3)),
                                   timed=meta.get("force_timing", "index") == "time stamps"))


# --------------------------------------------------------------------------- forces on the step grid

def timed_force_rows(rec: D.Recording) -> tuple[np.ndarray, np.ndarray]:
    """``(times [N, 4], forces [N, 4])``: each force column sorted by its own digitised time
    stamps (the data README's "sort and resample on the time stamps"; FS, which has no file,
    keeps the index times ``(j + 1) dt``).  Ties are broken by 1 ns so the times increase."""
    times = np.tile(rec.time_s[:, None], (1, len(C.TENDONS)))
    forces = np.array(rec.forces_n, dtype=np.float64)
    for c, name in enumerate(C.TENDONS):
        if name in rec.force_time_s:
            t = np.asarray(rec.force_time_s[name], dtype=np.float64)
            order = np.argsort(t, kind="stable")
            times[:, c] = t[order] + 1e-9 * np.arange(len(t))
            forces[:, c] = rec.forces_n[order, c]
    return times, forces


def substep_forces(forces_rows, dt_s, n_sub: int, n_steps: int, *, linear: bool, delay_s=0.0, t_rows=None):
    """Measured rows -> ``[n_steps, 4]`` forces on the simulation grid ``h = dt_s / n_sub``.

    Time convention (the thesis', which reproduces its published numbers): the
    initial state is at ``t = 0`` and data row ``j`` at ``t = (j + 1) dt``.

    * ``linear=False`` (thesis): zero force during ``[0, dt)``, then row ``j`` held over
      ``[(j + 1) dt, (j + 2) dt)`` (zero-order hold).
    * ``linear=True`` (identified model): the rows interpolated linearly in time and
      delayed by ``delay_s`` (``F(t - delay)``), the first row held before its time
      and the last after.  Differentiable in ``forces_rows`` and ``delay_s``.
      ``t_rows`` (``[N, C]``, optional, linear only): each column's own row times
      (:func:`timed_force_rows`) instead of ``(j + 1) dt``.
    """
    xp = jnp if linear else np
    n = forces_rows.shape[0]
    if not linear:
        f = np.repeat(np.vstack([np.zeros((1, forces_rows.shape[1])), np.asarray(forces_rows)]), n_sub, axis=0)
        if len(f) < n_steps:
            f = np.vstack([f, np.repeat(f[-1:], n_steps - len(f), axis=0)])
        return f[:n_steps]
    h = dt_s / n_sub
    t = xp.arange(n_steps) * h - delay_s
    if t_rows is None:
        t_rows = xp.tile(((xp.arange(n) + 1.0) * dt_s)[:, None], (1, forces_rows.shape[1]))
    return xp.stack([xp.interp(t, t_rows[:, c], forces_rows[:, c]) for c in range(forces_rows.shape[1])], axis=1)


# --------------------------------------------------------------------------- tendon-sheath friction
#
# The load cells sit at the motor end of each tendon; between them and the finger the
# tendon slides through its sheath (capstan friction, ``T_far = T_near exp(mu theta)``).
# Linearised (``exp(mu theta) - 1 ~ mu theta``), that is a Coulomb friction on the
# tendon whose size is proportional to the tension: the finger sees ``T_cell - f`` while
# the motor reels the tendon in, ``T_cell + f`` while the finger pulls it out, anything in
# between while the tendon sticks, with ``f = sheath_mu * T_cell``.  MuJoCo has exactly
# that element, the tendon ``frictionloss`` (a friction constraint, solved implicitly: no
# chattering); the identified model sets it at every step from the cell tension
# ``max(gain * measured + offset, 0)``.  The MJCF carries ``sheath_mu`` as a custom numeric;
# the replay (C MuJoCo) and the fit (MJX) apply it the same way.


SHEATH_FRICTIONLOSS_FLOOR_N = 1e-9
"""Added to every sheath frictionloss: the friction rows stay allocated (C MuJoCo drops a row
whose frictionloss is 0, MJX keeps it and a zero bound there locks the tendon)."""


def sheath_frictionloss(cell_force_n, mu, xp=jnp):
    """Tendon frictionloss ``[T, 3]`` (N, CELLS order) from the cell tensions ``[T, 3]`` (N):
    ``mu * max(cell, 0) + SHEATH_FRICTIONLOSS_FLOOR_N``."""
    return xp.maximum(cell_force_n, 0.0) * mu + SHEATH_FRICTIONLOSS_FLOOR_N


def cell_forces_of_model(m: mujoco.MjModel, forces_n) -> np.ndarray:
    """The actuators' tension ``gain * measured + offset`` ``[T, 3]`` (CELLS order) of a compiled model."""
    acts = [m.actuator(t).id for t in CELLS]
    f = np.asarray(forces_n, dtype=np.float64)[:, [C.TENDONS.index(t) for t in CELLS]]
    return f * m.actuator_gainprm[acts, 0] + m.actuator_biasprm[acts, 0]


def sheath_mu_of_model(m: mujoco.MjModel) -> np.ndarray | None:
    """The numeric ``sheath_mu`` ``[3]`` of an identified MJCF, or None (absent or all zero)."""
    i = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_NUMERIC, "sheath_mu")
    if i < 0:
        return None
    mu = np.array(m.numeric_data[m.numeric_adr[i]: m.numeric_adr[i] + m.numeric_size[i]], dtype=np.float64)
    if mu.shape != (len(CELLS),):
        raise SysidError(f"numeric sheath_mu has {mu.size} values, expected {len(CELLS)} ({', '.join(CELLS)})")
    return mu if np.any(mu) else None


class SheathHookC:
    """Per-step hook for :func:`mjx_finger.sim.rollout_c` (its ``reflex=`` argument): before
    step ``k`` it sets the model's tendon frictionloss to ``frictionloss_n[k]`` and passes the
    tension through unchanged.  It edits ``m`` in place (give it a copy)."""

    def __init__(self, m: mujoco.MjModel, frictionloss_n):
        self.m = m
        self.fl = np.asarray(frictionloss_n, dtype=np.float64)
        self.ids = [m.tendon(t).id for t in CELLS]

    def to_numpy(self):
        return self

    def tension(self, k, ff_n, *_, xp=np):
        self.m.tendon_frictionloss[self.ids] = self.fl[min(k, len(self.fl) - 1)]
        return ff_n


def sheath_hook_c(m: mujoco.MjModel, forces_n) -> SheathHookC | None:
    """The :class:`SheathHookC` for replaying ``forces_n [T, 4]`` on ``m`` (a copy), or None."""
    mu = sheath_mu_of_model(m)
    if mu is None:
        return None
    return SheathHookC(m, sheath_frictionloss(cell_forces_of_model(m, forces_n), mu, xp=np))


def rollout_samples(mx, forces_n, frictionloss_n, qpos0, ten_ids):
    """MJX rollout with a per-step tendon frictionloss; ``(tip_xz [T, 2], qpos [T, nq])``,
    sample ``k`` = the state at ``t = k h`` (as :func:`mjx_finger.sim.rollout`)."""
    from mujoco import mjx

    d0 = mjx.make_data(mx)
    tip = mjx.name2id(mx, mujoco.mjtObj.mjOBJ_SITE, "fingertip")
    ten_ids = jnp.asarray(ten_ids)

    def step(carry, x):
        qpos, qvel, warm = carry
        ctrl, fl = x
        mk = mx.replace(tendon_frictionloss=mx.tendon_frictionloss.at[ten_ids].set(fl))
        d = constraint_solve.step(mk, d0.replace(qpos=qpos, qvel=qvel, qacc_warmstart=warm, ctrl=ctrl))
        return (d.qpos, d.qvel, d.qacc_warmstart), (d.site_xpos[tip][::2], qpos)

    carry0 = (jnp.asarray(qpos0, d0.qpos.dtype), d0.qvel, d0.qacc_warmstart)
    _, (tip_xz, qpos) = jax.lax.scan(step, carry0, (jnp.asarray(forces_n, d0.qpos.dtype), frictionloss_n))
    return tip_xz, qpos


# --------------------------------------------------------------------------- batches

IPJ_FORCES_N = (0.0, 0.0, 7.5, 2.0)
"""The thesis' IPJ-coupling experiment (notes 7.4): FP = 7.5 N and ED = 2 N, constant, 3 s."""
IPJ_DURATION_S = 3.0


@dataclasses.dataclass(frozen=True)
class Batch:
    """Padded recordings (+ optionally the IPJ experiment as the last element), ready to ``vmap``."""

    names: tuple
    forces_rows: np.ndarray  # [B, Nmax, 4]
    n_rows: np.ndarray  # [B]
    dt_s: np.ndarray  # [B] row spacing
    tip_ref: np.ndarray  # [B, Nmax, 2]
    mask: np.ndarray  # [B, Nmax] (all 0 for the IPJ element)
    n_sub: int
    n_steps: int
    ipj: np.ndarray | None  # [K, 2] measured (PIP, DIP) deg, or None
    t_rows: np.ndarray | None = None  # [B, Nmax, 4] per-column row times (time-stamp resampling), or None


def make_batch(recordings, n_sub: int = 3, ipj=None, timed: bool = False) -> Batch:
    """Stack recordings (padded with their last row) and, with ``ipj``, the IPJ experiment
    (``IPJ_FORCES_N`` for ``IPJ_DURATION_S``, on the same number of rows).  ``timed``: the
    forces sit at their own sorted time stamps (:func:`timed_force_rows`), not at ``(j + 1) dt``."""
    recs = list(recordings.values()) if isinstance(recordings, dict) else list(recordings)
    if not recs:
        raise SysidError("no recordings to fit")
    nmax = max(r.n for r in recs)
    B = len(recs) + (ipj is not None)
    forces = np.zeros((B, nmax, 4))
    tip = np.zeros((B, nmax, 2))
    mask = np.zeros((B, nmax))
    n_rows = np.zeros(B, dtype=int)
    dt = np.zeros(B)
    t_rows = np.tile(((np.arange(nmax) + 1.0))[None, :, None], (B, 1, 4))  # x dt below
    for b, r in enumerate(recs):
        fr = r.forces_n
        t_rows[b] *= r.dt_s
        if timed:
            tr, fr = timed_force_rows(r)
            t_rows[b, : r.n] = tr
            t_rows[b, r.n:] = tr[-1] + (np.arange(1, nmax - r.n + 1) * r.dt_s)[:, None]
        forces[b, : r.n] = fr
        forces[b, r.n:] = fr[-1]
        tip[b, : r.n] = r.tip_xz_m
        mask[b, : r.n] = 1.0
        n_rows[b], dt[b] = r.n, r.dt_s
    names = tuple(r.name for r in recs)
    if ipj is not None:
        forces[-1] = IPJ_FORCES_N
        n_rows[-1], dt[-1] = nmax, IPJ_DURATION_S / (nmax + 1)
        t_rows[-1] *= dt[-1]
        names += ("IPJ_coupling",)
    return Batch(names=names, forces_rows=forces, n_rows=n_rows, dt_s=dt, tip_ref=tip, mask=mask, n_sub=n_sub,
                 n_steps=(nmax + 1) * n_sub, ipj=None if ipj is None else np.asarray(ipj, dtype=np.float64),
                 t_rows=t_rows if timed else None)


class Problem:
    """The compiled base model, its MJX twin and the index: what the pure functions close over."""

    def __init__(self, path=None):
        from mjx_finger.model import compile_spec
        from mjx_finger.sim import to_mjx

        self.m = compile_spec(base_spec(path))
        self.mx = to_mjx(self.m)
        self.idx = Index.from_model(self.m)
        self.ten_ids = np.array([self.m.tendon(t).id for t in CELLS])
        assert tuple(C.TENDONS[1:]) == CELLS  # forces columns FS, IO, FP, ED

    def qpos0(self, p):
        return jnp.asarray(self.m.qpos0).at[self.idx.qadr].set(jnp.deg2rad(p["q0_deg"]))

    def simulate_batch(self, p: dict, batch: Batch):
        """``(tip [B, Nmax, 2], q [B, Nmax + 1, 3])`` under ``p``: the fingertip at the data
        rows (sample ``(j + 1) n_sub``) and the joint angles at ``t = 0`` and every row."""
        from mjx_finger.sim import rollout

        n_sub, n_steps = batch.n_sub, batch.n_steps
        qpos0 = self.qpos0(p)
        nmax = batch.forces_rows.shape[1]

        def one(forces_rows, dt_s, t_rows):
            f = substep_forces(forces_rows, dt_s, n_sub, n_steps, linear=True, delay_s=p["delay_s"][0],
                               t_rows=None if batch.t_rows is None else t_rows)
            mx = apply_params(self.mx, self.idx, p, dt_s / n_sub)
            fl = sheath_frictionloss(f[:, 1:] * p["gain"] + p["offset_n"], p["sheath_mu"])
            tip, qpos = rollout_samples(mx, f, fl, qpos0, self.ten_ids)
            return tip[n_sub::n_sub][:nmax], qpos[::n_sub, self.idx.qadr][: nmax + 1]

        t_rows = batch.t_rows if batch.t_rows is not None else np.zeros(batch.forces_rows.shape)
        return jax.vmap(one)(jnp.asarray(batch.forces_rows), jnp.asarray(batch.dt_s), jnp.asarray(t_rows))


def ipj_rms_deg(q_sim_rad, ipj_deg):
    """RMS DIP-angle error (deg) of a simulated (PIP, DIP) path against measured (PIP, DIP) points.

    The simulated DIP is interpolated at each measured PIP along the simulated path
    sorted by PIP (measured PIPs outside the simulated range take the end value).
    Works on numpy and JAX arrays (differentiable in the simulated path).
    """
    xp = jnp if isinstance(q_sim_rad, jax.Array) else np
    pip = xp.rad2deg(q_sim_rad[:, 1])
    dip = xp.rad2deg(q_sim_rad[:, 2])
    order = xp.argsort(pip)
    dip_at = xp.interp(xp.asarray(ipj_deg[:, 0]), pip[order], dip[order])
    return xp.sqrt(xp.mean((dip_at - xp.asarray(ipj_deg[:, 1])) ** 2))


@dataclasses.dataclass(frozen=True)
class FitConfig:
    steps: int = 200
    lr: float = 0.05
    n_sub: int = 3
    reg_weight: float = 1e-4
    ipj_weight: float = 1.0
    """IPJ term = ipj_weight * (rms_deg * 1 mm/deg)^2, i.e. 1 deg counts like 1 mm of tip error."""
    seed: int = 0
    freeze: tuple = ()
    """Parameter names held at their start value (exactly; no gradient)."""
    timed: bool = False
    """Forces at their own sorted time stamps (:func:`timed_force_rows`) instead of ``(j + 1) dt``."""
    metric: str = "index"
    """The tip term of the loss: ``"index"`` (the data README's index-aligned MSE, the issue's
    metric) or ``"path"`` (the time-free :func:`mjx_finger.data.path_errors`, squared: the
    measured rows are sorted by x, not by time, so only their shape is data)."""


METRICS = ("index", "path")


def loss_fn(problem: Problem, batch: Batch, cfg: FitConfig, fixed: dict | None = None):
    """``loss(raw) -> (value, aux)``; ``fixed``: physical values replacing ``from_raw`` for those names."""
    fixed = {k: jnp.asarray(v, dtype=float) for k, v in (fixed or {}).items()}
    mask = jnp.asarray(batch.mask)
    ref = jnp.asarray(batch.tip_ref)
    n_rows = jnp.asarray(batch.n_rows, dtype=float)

    if cfg.metric not in METRICS:
        raise SysidError(f"unknown metric {cfg.metric!r}; choose one of {METRICS}")
    n_rec = len(batch.names) - (batch.ipj is not None)
    bool_mask = jnp.asarray(batch.mask[:n_rec] > 0)

    def loss(raw):
        p = {**from_raw(raw), **fixed}
        tips, q = problem.simulate_batch(p, batch)
        mse = (jnp.sum(mask[..., None] * (tips - ref) ** 2, axis=(1, 2)) / (2 * n_rows))[:n_rec]
        a, b = jax.vmap(D.path_errors_sq)(tips[:n_rec], ref[:n_rec], bool_mask, bool_mask)
        path_ms = (a + b) / 2
        total = jnp.mean(mse if cfg.metric == "index" else path_ms) + cfg.reg_weight * regulariser(p)
        ipj = jnp.zeros(())
        if batch.ipj is not None:
            ipj = ipj_rms_deg(q[-1], batch.ipj)
            total = total + cfg.ipj_weight * (ipj * 1e-3) ** 2
        return total, {"rmse_m": jnp.sqrt(mse), "path_rmse_m": jnp.sqrt(path_ms), "ipj_rms_deg": ipj}

    return loss


def fit(problem: Problem, recordings, ipj=None, cfg: FitConfig = FitConfig(), start=None, log=print) -> dict:
    """Fit the parameters on ``recordings`` (and the IPJ curve); returns a result dict."""
    import optax

    batch = make_batch(recordings, cfg.n_sub, ipj, timed=cfg.timed)
    start = check_params(start) if start is not None else thesis_values()
    unknown = [k for k in cfg.freeze if k not in PARAM_SPECS]
    if unknown:
        raise SysidError(f"cannot freeze unknown parameters {unknown}; known: {list(PARAM_SPECS)}")
    fixed = {k: start[k] for k in cfg.freeze}
    raw = to_raw(start)
    loss = loss_fn(problem, batch, cfg, fixed)
    vg = jax.jit(jax.value_and_grad(loss, has_aux=True))
    sched = optax.warmup_cosine_decay_schedule(cfg.lr * 0.1, cfg.lr, min(10, cfg.steps), cfg.steps, cfg.lr * 0.05)
    opt = optax.chain(optax.clip_by_global_norm(10.0), optax.adam(sched))
    state = opt.init(raw)
    history, best = [], (math.inf, raw, None)
    t0 = time.time()
    for step in range(cfg.steps):
        (value, aux), g = vg(raw)
        value = float(value)
        rmse = np.asarray(aux["rmse_m"]).tolist()
        path = np.asarray(aux["path_rmse_m"]).tolist()
        history.append({"step": step, "loss": value, "rmse_m": rmse, "path_rmse_m": path,
                        "ipj_rms_deg": float(aux["ipj_rms_deg"])})
        if np.isfinite(value) and value < best[0]:
            best = (value, raw, history[-1])
        if step == 0:
            log(f"  compiled + first step in {time.time() - t0:.1f} s")
        if step % 10 == 0 or step == cfg.steps - 1:
            log(f"  step {step:4d} loss {value:.3e} rmse {['%.4f' % r for r in rmse]} "
                f"path {['%.4f' % r for r in path]} "
                f"ipj {float(aux['ipj_rms_deg']):.2f} deg  ({time.time() - t0:.0f} s)")
        if not all(np.all(np.isfinite(np.asarray(x))) for x in jax.tree_util.tree_leaves(g)):
            log("  non-finite gradient; stopping at the best iterate")
            break
        updates, state = opt.update(g, state, raw)
        raw = optax.apply_updates(raw, updates)
    phys = {k: np.asarray(v) for k, v in {**from_raw(best[1]), **fixed}.items()}
    return {"params": phys, "best": best[2], "history": history, "wall_s": time.time() - t0,
            "names": batch.names}


# --------------------------------------------------------------------------- files

def params_json(phys: dict, meta: dict | None = None) -> dict:
    p = check_params(phys)
    return {
        "format": "mjx_finger identified parameters v1",
        "params": {k: v.tolist() for k, v in p.items()},
        "thesis": {k: list(s.thesis) for k, s in PARAM_SPECS.items()},
        "bounds": {k: [s.lo, s.hi] for k, s in PARAM_SPECS.items()},
        "units": {k: s.unit for k, s in PARAM_SPECS.items()},
        "docs": {k: s.doc for k, s in PARAM_SPECS.items()},
        "crossings": [f"{t}@{j}" for t, j in CROSSINGS],
        **({"meta": meta} if meta else {}),
    }


def write_identified(phys: dict, params_path, xml_path=None, meta=None, n_sub: int = 3, timed: bool = False) -> None:
    """Write the parameter JSON and (optionally) the identified MJCF, atomically."""
    from mjx_finger.io_utils import atomic_path, write_json

    write_json(params_path, params_json(phys, {"n_sub": n_sub, "force_timing": "time stamps" if timed else "index",
                                               **(meta or {})}))
    if xml_path is not None:
        spec = build_spec(phys, n_sub=n_sub, timed=timed)
        spec.compile()
        with atomic_path(xml_path) as tmp:
            pathlib.Path(tmp).write_text(spec.to_xml())


# --------------------------------------------------------------------------- scoring (C MuJoCo)

def score(m: mujoco.MjModel, recordings, n_sub: int | None = None) -> dict:
    """Replay each recording on ``m`` with C MuJoCo; ``{name: {rmse_m, mean_error_m, ...}}``."""
    from mjx_finger.replay import replay

    return {r.name: replay(m, r, n_sub=n_sub)["errors"] for r in (recordings.values()
                                                                  if isinstance(recordings, dict) else recordings)}


def ipj_score(m: mujoco.MjModel, ipj_deg, n_steps: int = 621) -> float:
    """IPJ-coupling RMS DIP error (deg) of a compiled model (C MuJoCo)."""
    from mjx_finger.replay import start_state
    from mjx_finger.sim import rollout_c

    mm = _with_timestep(m, IPJ_DURATION_S / n_steps)
    qpos0, _ = start_state(mm)
    f = np.tile(IPJ_FORCES_N, (n_steps, 1))
    tr = rollout_c(mm, f, qpos0, reflex=sheath_hook_c(mm, f))
    return float(ipj_rms_deg(np.asarray(tr.q_rad), np.asarray(ipj_deg)))


def _with_timestep(m: mujoco.MjModel, h: float) -> mujoco.MjModel:
    import copy

    mm = copy.copy(m)
    mm.opt.timestep = h
    return mm


def thesis_ipj_rms_deg(ipj_deg) -> float:
    """The thesis' linear coupling (its simulator, thesis-faithful reference) on the IPJ experiment."""
    from mjx_finger import reference as R

    dt = 0.01
    tr = R.simulate(R.constant_forces(IPJ_FORCES_N, IPJ_DURATION_S, dt), dt, variant="thesis_faithful")
    return float(ipj_rms_deg(np.asarray(tr.q_rad), np.asarray(ipj_deg)))


# --------------------------------------------------------------------------- CLI

def main(argv=None, prog: str = "python -m mjx_finger.sysid") -> int:
    ap = argparse.ArgumentParser(prog=prog, description=__doc__.split("\n\n")[0])
    ap.add_argument("--data", required=True, help="folder holding grasp/, 0PIP/, 0MCP/, IPJ_coupling/")
    ap.add_argument("--out", required=True, help="output folder (params, MJCF, fit history)")
    ap.add_argument("--steps", type=int, default=FitConfig.steps)
    ap.add_argument("--lr", type=float, default=FitConfig.lr)
    ap.add_argument("--n-sub", type=int, default=FitConfig.n_sub, help="simulation steps per data row")
    ap.add_argument("--reg", type=float, default=FitConfig.reg_weight)
    ap.add_argument("--ipj-weight", type=float, default=FitConfig.ipj_weight)
    ap.add_argument("--loo", action="store_true", help="also run the three leave-one-out fits")
    ap.add_argument("--no-joint", action="store_true", help="skip the joint fit (with --loo)")
    ap.add_argument("--held", default="", help="with --loo: only these held-out recordings (comma-separated; "
                                               "default all three)")
    ap.add_argument("--start", help="start the joint fit from this parameter JSON (default: the thesis' values; "
                                    "leave-one-out fits always start from the thesis' values)")
    ap.add_argument("--loo-start", help="start each leave-one-out fit from this parameter JSON; '{held}' in the "
                                        "path is replaced by the held-out recording (default: the thesis' values)")
    ap.add_argument("--force-times", action="store_true",
                    help="place each force row at its own (sorted) digitised time stamp instead of (j + 1) dt "
                         "(the path stays index-aligned)")
    ap.add_argument("--metric", choices=METRICS, default=FitConfig.metric,
                    help="tip term of the loss: index (the data README's index-aligned RMSE) or path "
                         "(time-free: the measured rows are sorted by x, not time; data.path_errors)")
    ap.add_argument("--freeze", default="", help="comma-separated parameter names held at their start value")
    ap.add_argument("--cache-dir", default=str(pathlib.Path.home() / ".cache" / "mjx_finger" / "jax"))
    args = ap.parse_args(argv)
    if args.steps < 1 or args.n_sub < 1:
        ap.error("--steps and --n-sub must be >= 1")
    if args.cache_dir:
        pathlib.Path(args.cache_dir).mkdir(parents=True, exist_ok=True)
        jax.config.update("jax_compilation_cache_dir", args.cache_dir)
        jax.config.update("jax_persistent_cache_min_compile_time_secs", 1.0)
    from mjx_finger.io_utils import write_json

    try:
        recs = D.load_recordings(args.data)
        ipj = D.load_ipj_coupling(pathlib.Path(args.data) / "IPJ_coupling")
    except D.DataError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    out = pathlib.Path(args.out)
    cfg = FitConfig(steps=args.steps, lr=args.lr, n_sub=args.n_sub, reg_weight=args.reg,
                    ipj_weight=args.ipj_weight, freeze=tuple(x for x in args.freeze.split(",") if x),
                    timed=args.force_times, metric=args.metric)
    problem = Problem()
    try:
        S_start = params_from_file(args.start) if args.start else None
    except SysidError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    summary = {"config": dataclasses.asdict(cfg), "device": str(jax.devices()[0]), "fits": {}}
    runs = [] if args.no_joint else [("joint", list(D.TRAJECTORIES))]
    if args.loo:
        held_out = [h for h in args.held.split(",") if h] if args.held else list(D.TRAJECTORIES)
        unknown = [h for h in held_out if h not in D.TRAJECTORIES]
        if unknown:
            ap.error(f"--held {unknown}: not a recording; choose from {','.join(D.TRAJECTORIES)}")
        runs += [(f"loo_{held}", [n for n in D.TRAJECTORIES if n != held]) for held in held_out]
    for label, names in runs:
        print(f"fit {label}: {names} + IPJ coupling")
        start, start_label = (S_start, args.start) if label == "joint" and S_start is not None else (None, None)
        if label.startswith("loo_") and args.loo_start:
            start_label = args.loo_start.replace("{held}", label[4:])
            start = params_from_file(start_label)
        try:
            res = fit(problem, {n: recs[n] for n in names}, ipj, cfg, start=start)
        except SysidError as err:
            print(f"error: {err}", file=sys.stderr)
            return 2
        sub = out / label
        write_identified(res["params"], sub / "identified_params.json", sub / "finger_identified.xml",
                         meta={"fit_on": names, "steps": cfg.steps, "wall_s": res["wall_s"],
                               "start": start_label if start is not None else "thesis values",
                               "freeze": list(cfg.freeze), "metric": cfg.metric},
                         n_sub=cfg.n_sub, timed=cfg.timed)
        m = load_identified_model(sub / "identified_params.json")
        scores = score(m, recs)
        entry = {"fit_on": names, "wall_s": res["wall_s"], "best_step": res["best"],
                 "replay_c": scores, "ipj_rms_deg": ipj_score(m, ipj, make_batch(recs, cfg.n_sub).n_steps),
                 "params": {k: v.tolist() for k, v in res["params"].items()}}
        summary["fits"][label] = entry
        write_json(sub / "history.json", res["history"])
        print(f"  replay (C MuJoCo): " + ", ".join(f"{n} {s['rmse_m']:.4f} m (path {s['path_rmse_m']:.4f})"
                                                   for n, s in scores.items())
              + f"; IPJ {entry['ipj_rms_deg']:.2f} deg; {res['wall_s']:.0f} s")
    write_json(out / "summary.json", summary)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
