"""The SymPy reference (mjx_finger.model.reference) against the thesis' logs and against MuJoCo/MJX.

float64 throughout.  Figures are printed (run with ``-s`` to see them).
"""

import jax

jax.config.update("jax_enable_x64", True)

import math  # noqa: E402

import jax.numpy as jnp  # noqa: E402
import mujoco  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402

from mjx_finger.model import angles  # noqa: E402
from mjx_finger.model import constants as C  # noqa: E402
from mjx_finger.model import reference as R  # noqa: E402
from mjx_finger.model.finger import load_model  # noqa: E402

N_STATES = 128
DT = 0.001


@pytest.fixture(scope="module")
def model():
    return load_model()


@pytest.fixture(scope="module")
def params(model):
    # The parameters MuJoCo really uses (the XML stores 6 significant digits).
    return R.FingerParams.from_mjmodel(model)


def _random_states(model, n, seed, margin_rad=0.05):
    rng = np.random.default_rng(seed)
    lo, hi = model.jnt_range[:, 0] + margin_rad, model.jnt_range[:, 1] - margin_rad
    q = rng.uniform(lo, hi, size=(n, 3))
    qdot = rng.uniform(-8.0, 8.0, size=(n, 3))
    return q, qdot


def _dense_ten_j(m, d):
    J = np.zeros((m.ntendon, m.nv))
    mujoco.mju_sparse2dense(J, d.ten_J, m.ten_J_rownnz, m.ten_J_rowadr, m.ten_J_colind)
    return J


def _rel(a, b):
    """max |a - b| / max |b| per state, then the worst state."""
    a, b = np.asarray(a), np.asarray(b)
    axes = tuple(range(1, a.ndim))
    return float(np.max(np.max(np.abs(a - b), axis=axes) / np.max(np.abs(b), axis=axes)))


# --- parameters ---------------------------------------------------------------
def test_xml_parameters_match_constants(params):
    ref = R.DEFAULT_PARAMS
    for a, b in ((params.lengths_m, ref.lengths_m), (params.masses_kg, ref.masses_kg),
                 (params.inertias_kg_m2, ref.inertias_kg_m2), (params.damping_nms, ref.damping_nms)):
        np.testing.assert_allclose(a, b, rtol=1e-5)
    assert params.gravity_m_s2 == pytest.approx(C.GRAVITY_M_S2)


# --- thesis reproduction ------------------------------------------------------------
def test_thesis_full_grasp_reproduced():
    forces = R.constant_forces([0.0, 0.0, 10.0, 0.0], 1.0, DT)
    tr = R.simulate(forces, DT, variant="thesis_faithful")
    theta_end = np.asarray(angles.q_to_theta(tr.q_rad[-1]))
    err = np.abs(theta_end - np.array([0.14549, -1.86867, -3.55853]))
    print(f"\nfull grasp: final theta {theta_end}, |err| {err.max():.2e} rad")
    assert tr.time_s[-1] == pytest.approx(1.0) and tr.q_rad.shape == (1001, 3)
    # measured 2.3e-6 rad; the thesis prints 5 decimals (rounding alone: <= 5e-6). Was 1e-4
    assert err.max() < 3e-5
    # thesis: tip at (-0.0321, -0.0396), printed to 0.1 mm: the bound is that rounding, not our error
    np.testing.assert_allclose(tr.tip_xz_m[-1], [-0.0321, -0.0396], atol=1e-4)


# --- mass matrix, bias, qacc vs C MuJoCo ----------------------------------------------
def test_mass_matrix_matches_mujoco(model, params):
    d = mujoco.MjData(model)
    q, _ = _random_states(model, N_STATES, seed=0)
    mj = []
    for qi in q:
        d.qpos[:] = qi
        mujoco.mj_forward(model, d)
        M = np.zeros((model.nv, model.nv))
        mujoco.mj_fullM(model, d, M)  # mujoco 4: (m, d, dst); 3.x was (m, dst, d.qM)
        mj.append(M)
    ref = jax.jit(jax.vmap(lambda x: R.mass_matrix_q(x, params)))(jnp.asarray(q))
    err = _rel(mj, ref)
    print(f"\nmass matrix: max rel err {err:.2e} over {N_STATES} states")
    assert err < 5e-14  # measured 7.1e-16 (float64 rounding); was 1e-8


def test_bias_and_qacc_match_mujoco(model, params):
    d = mujoco.MjData(model)
    q, qdot = _random_states(model, N_STATES, seed=1)
    rng = np.random.default_rng(2)
    tau = rng.uniform(-0.3, 0.3, size=(N_STATES, 3))
    bias_mj, qacc_mj = [], []
    for qi, vi, ti in zip(q, qdot, tau):
        d.qpos[:], d.qvel[:], d.ctrl[:], d.qfrc_applied[:] = qi, vi, 0.0, ti
        mujoco.mj_forward(model, d)
        assert d.nefc == 0  # no limit active: qacc is unconstrained
        bias_mj.append(d.qfrc_bias - d.qfrc_passive)
        qacc_mj.append(d.qacc.copy())
    b_ref = jax.jit(jax.vmap(lambda x, v: R.bias_q(x, v, params)))(q, qdot)
    a_ref = jax.jit(jax.vmap(lambda x, v, t: R.qacc(x, v, tau_q=t, params=params)))(q, qdot, tau)
    eb, ea = _rel(bias_mj, b_ref), _rel(qacc_mj, a_ref)
    print(f"\nbias: max rel err {eb:.2e}; qacc (random joint torques): {ea:.2e}")
    assert eb < 5e-14  # measured 7.3e-16; was 1e-6
    # measured 8.9e-15, 9.4e-15 at the suite's XLA -O0 (the solve through M adds its condition number); was 1e-6
    assert ea < 5e-13


def test_qacc_under_tendon_forces_matches_mujoco(model, params):
    """Actuator sign and arm mapping: tendon forces FS, IO, FP (ED = 0)."""
    d = mujoco.MjData(model)
    q, qdot = _random_states(model, N_STATES, seed=3)
    forces = np.random.default_rng(4).uniform(0, 10, size=(N_STATES, 4))
    forces[:, 3] = 0.0
    qacc_mj = []
    for qi, vi, fi in zip(q, qdot, forces):
        d.qpos[:], d.qvel[:], d.ctrl[:], d.qfrc_applied[:] = qi, vi, fi, 0.0
        mujoco.mj_forward(model, d)
        assert d.nefc == 0
        qacc_mj.append(d.qacc.copy())
    a_ref = jax.jit(jax.vmap(lambda x, v, f: R.qacc(x, v, forces_n=f, params=params)))(q, qdot, forces)
    err = _rel(qacc_mj, a_ref)
    print(f"\nqacc (tendon forces, ED = 0): max rel err {err:.2e}")
    assert err < 5e-13  # measured 1.2e-14; was 1e-6


# --- moment arms ------------------------------------------------------------------
def test_moment_arms_match_mjcf(model):
    d = mujoco.MjData(model)
    q, _ = _random_states(model, 300, seed=5, margin_rad=0.0)
    mj, ref = [], []
    for qi in q:
        d.qpos[:] = qi
        mujoco.mj_forward(model, d)
        mj.append(-_dense_ten_j(model, d))
        ref.append(np.asarray(R.moment_arms_m(qi)))
    dev = np.abs(np.array(mj) - np.array(ref))  # [n, tendon, joint]
    ed = C.TENDONS.index("ED")
    const = dev.copy()
    const[:, ed, 1:] = 0.0  # ED at PIP and DIP: the fitted T-string geometry
    typical = np.degrees(q[:, 2]) <= 50.0  # DIP up to 50 deg flexion
    ed_pip, ed_dip = dev[:, ed, 1].max(), dev[:, ed, 2].max()
    ed_dip_typ = dev[typical, ed, 2].max()
    print(f"\nmoment arms: constant arms max dev {const.max():.2e} m; ED-PIP max dev {ed_pip * 1e3:.2f} mm; "
          f"ED-DIP max dev {ed_dip * 1e3:.2f} mm (full range), {ed_dip_typ * 1e3:.2f} mm with DIP <= 50 deg")
    # Deterministic (300 fixed states).  The constant arms are exact (measured 2.8e-17 m, was 1e-6);
    # the ED arms are a model difference (the fitted T-string geometry), not rounding, so their
    # bounds sit just above the measured deviations: a refit that makes them worse fails.
    assert const.max() < 1e-15
    assert ed_pip < 3e-3  # measured 2.85 mm
    assert ed_dip_typ < 2.2e-3  # measured 1.83 mm with DIP <= 50 deg; was 3 mm
    assert ed_dip < 5e-3  # measured 4.40 mm on an arm of up to 7.7 mm: the T-strings go slack at deep
    #                       DIP flexion (see docs/reference.md); was 6 mm


# --- trajectories: MJX vs the joint-torque reference ---------------------------------
def _t(n):
    return np.arange(n) * DT


CONSTANT = np.tile([0.0, 0.0, 1.5, 0.25], (1000, 1))
_tt = _t(1000)
TIME_VARYING = np.stack([
    np.zeros_like(_tt),
    1.0 * (1 + np.sin(5 * _tt + 1)),
    1.5 * (1 + 0.5 * np.sin(4 * _tt)),
    0.25 * (1 + np.sin(6 * _tt + 2)),
], axis=1)


_integrate = jax.jit(lambda f, y0, p: R.integrate_theta(f, DT, y0, "joint_torque", p))


@pytest.fixture(scope="module")
def mjx_rollout(model):
    from mjx_finger.sim.rollout import rollout_jit, to_mjx

    mx = to_mjx(model)
    return lambda forces, q0=None: rollout_jit(mx, jnp.asarray(forces), qpos0=jnp.zeros(3) if q0 is None else q0)


@pytest.mark.parametrize(
    "name,forces,q0_deg",
    [("constant", CONSTANT, None), ("time_varying", TIME_VARYING, (20.0, 30.0, 10.0))],
)
def test_trajectory_matches_joint_torque_reference(model, params, mjx_rollout, name, forces, q0_deg):
    """Little ED (<= 0.5 N): the MJCF's approximate ED-DIP arm stays a small effect."""
    q0 = None if q0_deg is None else np.radians(q0_deg)
    sim = mjx_rollout(forces, q0)
    y0 = None
    if q0 is not None:
        y0 = jnp.concatenate([angles.q_to_theta(jnp.asarray(q0)), jnp.zeros(3)])
    if y0 is None:
        y0 = jnp.concatenate([jnp.asarray(C.INITIAL_THETA_RAD), jnp.zeros(3)])
    ys = _integrate(jnp.asarray(forces), y0, params)
    # align by time (reference rows are at t = k dt, k = 0..T)
    idx = np.rint(np.asarray(sim.time_s) / DT).astype(int)
    q_ref = np.asarray(angles.theta_to_q(ys[idx, :3]))
    q_sim = np.asarray(sim.q_rad)
    lo, hi = model.jnt_range[:, 0], model.jnt_range[:, 1]
    margin = np.degrees(min((q_sim - lo).min(), (hi - q_sim).min()))
    err = np.degrees(np.abs(q_sim - q_ref).max(axis=0))
    print(f"\n{name}: max joint-angle error MCP/PIP/DIP {err.round(3)} deg; closest to a limit {margin:.1f} deg")
    assert margin > 1.0
    # measured 0.065 deg (constant, PIP) and 0.060 deg (time-varying, DIP): a model difference (the
    # MJCF's approximate ED-DIP arm, the integrators), deterministic, so ~2x, not 10x (was 0.5 deg)
    assert err.max() < 0.15


# --- API details -------------------------------------------------------------------
def test_trajectory_fields_and_sample_convention():
    forces = R.constant_forces([0.0, 1.0, 2.0, 0.5], 0.02, DT)
    tr = R.simulate(forces, DT)
    assert tr.q_rad.shape == (21, 3) and tr.joints_xz_m.shape == (21, 4, 2)
    assert tr.time_s[0] == 0.0 and tr.time_s[1] == pytest.approx(DT)  # sample k at k*dt
    np.testing.assert_allclose(tr.q_rad[0], 0.0)  # sample 0 is the initial state
    np.testing.assert_allclose(tr.joints_xz_m[:, 0], 0.0)
    np.testing.assert_allclose(tr.joints_xz_m[:, 3], tr.tip_xz_m)
    seg = np.linalg.norm(np.diff(np.asarray(tr.joints_xz_m), axis=1), axis=-1)
    np.testing.assert_allclose(seg, np.broadcast_to(C.LENGTHS_M, seg.shape), rtol=1e-12)
    # callable forces = the same constant
    tr2 = R.simulate(lambda t: jnp.asarray([0.0, 1.0, 2.0, 0.5]), DT, num_steps=21)
    np.testing.assert_allclose(tr2.q_rad, tr.q_rad, atol=1e-9)


def test_thesis_tendon_torques_and_piano_key():
    """The thesis' tau formulas (notes 1.4) and the piano load is an argument."""
    theta = jnp.asarray([1.2, 0.9, 0.5])
    F = jnp.asarray([1.0, 2.0, 3.0, 4.0])
    alpha2 = angles.q_to_alpha(angles.theta_to_q(theta))[1]
    tau_thesis = np.array([
        -0.026 * 1 - 0.012 * 2 - 0.022 * 3 + 0.018 * 4,
        -0.017 * 1 + 0.010 * 2 - 0.021 * 3 + 0.010 * 4,
        -0.012 * 3 + 0.18 * C.LENGTHS_M[2] * (alpha2 - math.radians(60)) / math.radians(160) * 4,
    ])
    q = R.generalized_force(theta, F, "thesis_faithful", ligaments=False)
    np.testing.assert_allclose(q, tau_thesis, atol=1e-12)
    # at the thesis' start pose the load is already 0.0325 N*m at the MCP (notes 1.6)
    start = jnp.asarray(C.INITIAL_THETA_RAD)
    load = R.generalized_force(start, jnp.zeros(4), "thesis_faithful", piano_key=True)
    assert float(load[0]) == pytest.approx(0.0325, abs=5e-4)
    np.testing.assert_allclose(R.generalized_force(start, jnp.zeros(4), "thesis_faithful"), 0.0)


ODEINT_RTOL = 4e-6
"""About 8x the measured worst error of ``test_gradient_through_odeint`` (4.7e-7 at the suite's XLA
-O0, 7.3e-7 compiled as a user's run).  At the solver tolerance 1e-10 and a difference step of
1e-4 the differences are 1e-3 off the adjoint (the adaptive steps' own noise), and a bound
there passes a gradient 1e-4 off; this one fails one 1e-5 off."""


def test_gradient_through_odeint():
    forces = R.constant_forces([0.0, 0.5, 2.0, 0.5], 0.02, DT)

    def loss(f):
        ys = R.integrate_theta(f, DT, None, "joint_torque", rtol=1e-12, atol=1e-12)
        return jnp.sum(ys[-1, :3] ** 2)

    loss = jax.jit(loss)
    g = jax.jit(jax.grad(loss))(forces)
    h = 1e-2  # N, on forces of 0.5-2 N: the truncation error stays below the solver's noise (which grows as h falls)
    worst = 0.0
    rng = np.random.default_rng(0)
    for e in [jnp.zeros_like(forces).at[5, 2].set(1.0), jnp.zeros_like(forces).at[2, 0].set(1.0),
              jnp.asarray(rng.normal(size=forces.shape))]:
        fd = (loss(forces + h * e) - loss(forces - h * e)) / (2 * h)
        worst = max(worst, abs(float(jnp.sum(g * e) - fd)) / abs(float(fd)))
    # the adjoint vs central differences of two adaptive solves, two entries and a random direction
    print(f"odeint adjoint vs central differences: worst relative error {worst:.2e}")
    assert worst < ODEINT_RTOL
