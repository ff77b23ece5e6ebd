"""The MJCF: moment arms against the thesis' table, MJX vs C geometry, loading errors."""

import itertools

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
import pytest
from mujoco import mjx

from mjx_finger.model import constants as C
from mjx_finger.model.finger import load_model
from mjx_finger.model.spec_edit import ModelError
from mjx_finger.model.moment_arms import moment_arms_c, moment_arms_fn


def _grid(n_per_joint=13, margin_deg=0.0, dip_range_deg=None):
    axes = []
    for j in C.JOINTS:
        lo, hi = C.JOINT_RANGE_DEG[j]
        if j == "DIP" and dip_range_deg is not None:
            lo, hi = dip_range_deg
        axes.append(np.deg2rad(np.linspace(lo - margin_deg, hi + margin_deg, n_per_joint)))
    return np.array(list(itertools.product(*axes)))


@pytest.mark.parametrize("margin_deg", [0.0, 5.0])
def test_pulley_arms_are_the_table_over_every_range(finger_model, margin_deg):
    """Every pulley-routed arm equals the thesis' value over the whole range (and 5 deg beyond)."""
    qs = _grid(margin_deg=margin_deg)
    arms = moment_arms_c(finger_model, qs)  # [N, 4 tendons, 3 joints]
    worst = 0.0
    for ji, j in enumerate(C.JOINTS):
        for ti, t in enumerate(C.TENDONS):
            if t == "ED" and j != "MCP":
                continue
            target = C.MOMENT_ARMS_M[j].get(t, 0.0)
            err = np.abs(arms[:, ti, ji] - target).max()
            worst = max(worst, err)
            assert err < 0.5e-3, f"{t}@{j}: max deviation {err * 1e3:.3f} mm"
    # The pulleys never leave their cylinders, so the arms are exact, not just within 0.5 mm.
    assert worst < 1e-9, worst


def test_ed_ipj_coupling_follows_the_thesis_formula(finger_model):
    qs = _grid(n_per_joint=17, dip_range_deg=(0.0, 60.0))
    arms = moment_arms_c(finger_model, qs)
    ed = C.TENDONS.index("ED")
    dip_target = -C.ed_dip_arm_m(qs[:, 1])  # extending -> negative
    dip_err = np.abs(arms[:, ed, 2] - dip_target).max()
    pip_err = np.abs(arms[:, ed, 1] - C.MOMENT_ARMS_M["PIP"]["ED"]).max()
    print(f"ED DIP arm max deviation {dip_err * 1e3:.3f} mm, ED PIP arm max deviation {pip_err * 1e3:.3f} mm")
    assert dip_err < 2e-3
    assert pip_err < 1e-3


def test_mjx_tendon_geometry_matches_c_and_is_finite(finger_model, finger_mjx):
    rng = np.random.default_rng(0)
    lo = np.deg2rad([C.JOINT_RANGE_DEG[j][0] for j in C.JOINTS])
    hi = np.deg2rad([C.JOINT_RANGE_DEG[j][1] for j in C.JOINTS])
    qs = np.vstack([np.zeros(3), lo, hi, rng.uniform(lo, hi, size=(40, 3))])
    arms_mjx = np.asarray(jax.jit(jax.vmap(moment_arms_fn(finger_mjx)))(jnp.asarray(qs)))  # one compile, not op by op
    assert np.all(np.isfinite(arms_mjx)), "NaN/inf tendon-length Jacobian in MJX"
    arms_c = moment_arms_c(finger_model, qs)
    np.testing.assert_allclose(arms_mjx, arms_c, atol=1e-9)


def test_named_elements_exist(finger_model):
    """The API's names are the finger's elements, in the API's order and wired as documented
    (a misspelled name is -1: ``id >= 0`` alone could not fail)."""
    m = finger_model
    obj = mujoco.mjtObj
    assert (m.ntendon, m.nu, m.njnt) == (4, 4, 3)
    assert [mujoco.mj_name2id(m, obj.mjOBJ_TENDON, t) for t in C.TENDONS] == [0, 1, 2, 3]
    assert [mujoco.mj_name2id(m, obj.mjOBJ_ACTUATOR, t) for t in C.TENDONS] == [0, 1, 2, 3]
    assert [mujoco.mj_name2id(m, obj.mjOBJ_JOINT, j) for j in C.JOINTS] == [0, 1, 2]
    for kind, name in ((obj.mjOBJ_TENDON, "FSS"), (obj.mjOBJ_ACTUATOR, "fp"), (obj.mjOBJ_JOINT, "MPC"),
                       (obj.mjOBJ_SITE, "fingertips")):
        assert mujoco.mj_name2id(m, kind, name) == -1, name
    # each actuator pulls its own tendon (a tendon transmission, gear -1: positive tension shortens it)
    np.testing.assert_array_equal(m.actuator_trntype, [mujoco.mjtTrn.mjTRN_TENDON] * 4)
    np.testing.assert_array_equal(m.actuator_trnid[:, 0], [m.tendon(t).id for t in C.TENDONS])
    np.testing.assert_array_equal(m.actuator_gear[:, 0], [-1.0] * 4)
    # three hinges about +y, MCP on the proximal phalanx ... DIP on the distal; the tip on the distal
    np.testing.assert_array_equal(m.jnt_type, [mujoco.mjtJoint.mjJNT_HINGE] * 3)
    np.testing.assert_array_equal(m.jnt_axis, [[0, 1, 0]] * 3)
    assert [m.body(m.jnt_bodyid[m.joint(j).id]).name for j in C.JOINTS] == list(C.BODIES)
    assert m.site_bodyid[m.site("fingertip").id] == m.body("distal").id
    np.testing.assert_allclose(m.actuator_ctrlrange, [[0, C.MAX_TENDON_FORCE_N]] * 4)


def test_inertial_parameters(finger_model):
    for i, b in enumerate(C.BODIES):
        body = finger_model.body(b)
        assert body.mass[0] == pytest.approx(C.MASSES_KG[i])
        assert body.inertia[1] == pytest.approx(C.INERTIAS_KG_M2[i])
        assert body.ipos[0] == pytest.approx(C.LENGTHS_M[i] / 2)


def test_missing_mjcf_is_a_clear_error(tmp_path):
    with pytest.raises(FileNotFoundError, match="MJCF file not found"):
        load_model(tmp_path / "nope.xml")


def test_malformed_mjcf_is_a_clear_error(tmp_path):
    bad = tmp_path / "bad.xml"
    bad.write_text("<mujoco><worldbody><body></mujoco>")
    with pytest.raises(ModelError, match="cannot parse MJCF"):
        load_model(bad)


def test_mjcf_without_the_finger_is_a_clear_error(tmp_path):
    other = tmp_path / "other.xml"
    other.write_text("<mujoco><worldbody><geom size='1'/></worldbody></mujoco>")
    with pytest.raises(ModelError, match="no tendon named 'FS'"):
        load_model(other)


def test_options_are_arguments(finger_model):
    m = load_model(damping_nms={"PIP": 0.3}, masses_kg={"distal": 0.05},
                   joint_range_deg={"DIP": (0, 90)}, max_force_n={"FS": 20.0}, timestep_s=0.002)
    assert m.dof_damping[m.joint("PIP").dofadr[0]] == pytest.approx(0.3)
    assert m.body("distal").mass[0] == pytest.approx(0.05)
    assert m.body("distal").inertia[1] == pytest.approx(2 * finger_model.body("distal").inertia[1])
    np.testing.assert_allclose(m.jnt_range[m.joint("DIP").id], np.deg2rad([0, 90]))
    assert m.actuator("FS").ctrlrange[1] == 20.0
    assert m.opt.timestep == 0.002
    # the default model is untouched: options never leak between calls
    assert load_model().dof_damping[m.joint("PIP").dofadr[0]] == pytest.approx(0.1)
    heavy = load_model(damping_scale=1.2, mass_scale=0.5)  # the whole finger at once, inertia along
    for j in C.JOINTS:
        dof = heavy.joint(j).dofadr[0]
        assert heavy.dof_damping[dof] == pytest.approx(1.2 * finger_model.dof_damping[dof])
    for b in C.BODIES:
        assert heavy.body(b).mass[0] == pytest.approx(0.5 * finger_model.body(b).mass[0])
        np.testing.assert_allclose(heavy.body(b).inertia, 0.5 * finger_model.body(b).inertia)


def test_moment_arm_scale_scales_the_arm():
    m = load_model(moment_arm_scale={("FP", "MCP"): 0.5, "FS": 1.2})
    arms = moment_arms_c(m, _grid(n_per_joint=5))
    fp, fs = C.TENDONS.index("FP"), C.TENDONS.index("FS")
    np.testing.assert_allclose(arms[:, fp, 0], 0.011, atol=1e-9)
    np.testing.assert_allclose(arms[:, fp, 1], 0.021, atol=1e-9)
    np.testing.assert_allclose(arms[:, fs, 0], 0.026 * 1.2, atol=1e-9)


@pytest.mark.parametrize("kwargs, match", [
    ({"damping_nms": {"XYZ": 1.0}}, "unknown joint"),
    ({"damping_nms": {"MCP": -1.0}}, "must be >= 0"),
    ({"masses_kg": {"proximal": 0.0}}, "must be > 0"),
    ({"joint_range_deg": {"PIP": (10, 0)}}, "lower < upper"),
    ({"moment_arm_scale": {("FS", "DIP"): 2.0}}, "does not cross joint DIP"),
    ({"moment_arm_scale": {"XX": 2.0}}, "moment_arm_scale key"),
    ({"timestep_s": 0.0}, "timestep_s must be > 0"),
    ({"damping_scale": 0.0}, "damping_scale must be a factor > 0"),
    ({"mass_scale": float("nan")}, "mass_scale must be a factor > 0"),
])
def test_bad_options_are_clear_errors(kwargs, match):
    with pytest.raises(ModelError, match=match):
        load_model(**kwargs)


def test_generated_xml_is_up_to_date(tmp_path):
    """models/finger.xml is exactly what models/build_finger.py produces."""
    import importlib.util

    from mjx_finger.model.finger import FINGER_XML, MODELS_DIR

    spec = importlib.util.spec_from_file_location("build_finger", MODELS_DIR / "build_finger.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    out = tmp_path / "finger.xml"
    module.main(out)
    assert out.read_text() == FINGER_XML.read_text(), "run `python models/build_finger.py`"


def test_piano_key_is_an_option_with_the_documented_spring():
    assert load_model().njnt == 3  # no key unless asked for
    m = load_model(piano_key=True, key_stroke_m=0.02)
    key = m.joint("key")
    stroke = -key.range[0]
    assert stroke == pytest.approx(0.02)
    assert key.stiffness[0] * stroke == pytest.approx(C.KEY_FULL_PRESS_FORCE_N)  # 10 N at full press
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    top = d.site_xpos[m.site("key_top").id]
    assert top[2] == pytest.approx(C.KEY_TOP_Z_M) and d.geom_xpos[m.geom("key_top").id][0] > C.KEY_FRONT_X_M
    with pytest.raises(ModelError, match="stroke_m must be > 0"):
        load_model(piano_key=True, key_stroke_m=0.0)


def test_pressing_the_key_mjx_matches_c(finger_mjx):
    """FP = 10 N flexes the finger onto the key and pushes it down; MJX agrees with C."""
    from mjx_finger.sim.rollout import rollout_c, rollout_jit, to_mjx

    m = load_model(piano_key=True)
    forces = np.tile([0.0, 0.0, 10.0, 0.0], (600, 1))
    tr_c = rollout_c(m, forces)
    depth = -tr_c.qpos[:, m.joint("key").qposadr[0]]
    assert depth.max() > 0.003  # the key moved down by more than 3 mm
    tr_x = rollout_jit(to_mjx(m), forces)
    # The finger lands on the key at speed and slides (friction 1, pyramidal cone): with one
    # Newton iteration per step the two solvers' line searches part slightly at the impact
    # (6e-4 rad measured).  A gentle press, as in the keystroke, agrees to 1e-9 (test_piano).
    np.testing.assert_allclose(tr_x.qpos, tr_c.qpos, atol=2e-3)
    np.testing.assert_allclose(tr_c.key_depth_m, depth)  # the Trajectory's key depth is -qpos of the key
    np.testing.assert_allclose(tr_x.key_depth_m, depth, atol=2e-3)
    assert rollout_c(load_model(), forces[:5]).key_depth_m is None


def test_refsafe_off_keeps_the_limit_stiffness_at_a_2ms_step():
    """MuJoCo raises a solref time constant to 2 timesteps; the limits' is 2 ms, so the flag
    changes nothing at 1 ms and stiffens the limits at 2 ms (MJX reads the same flag)."""
    from mjx_finger.sim.rollout import rollout_c

    forces = np.tile([0.0, 0.0, 40.0, 0.0], (300, 1))  # FP at its maximum: every joint into its limit
    for dt, same in ((0.001, True), (0.002, False)):
        tips = [np.asarray(rollout_c(load_model(timestep_s=dt, refsafe=r), forces).tip_xz_m) for r in (True, False)]
        assert np.array_equal(tips[0], tips[1]) == same, dt
    m = load_model(timestep_s=0.002, refsafe=False)
    assert m.opt.disableflags & mujoco.mjtDisableBit.mjDSBL_REFSAFE
    assert int(mjx.put_model(m).opt.disableflags) & int(mjx.DisableBit.REFSAFE)
    assert not load_model().opt.disableflags & mujoco.mjtDisableBit.mjDSBL_REFSAFE
    with pytest.warns(UserWarning, match="below the timestep 0.005 s"):
        load_model(timestep_s=0.005, refsafe=False)  # a step longer than the limits' time constant


# --- fixed tendons (load_model(fixed_tendons=True)): the same finger, a cheaper step ---------

def _fixed_and_spatial(split_ed: bool = True, **options):
    return load_model(fixed_tendons=True, split_ed=split_ed, **options), load_model(**options)


def _tendon_types(m):
    return {m.tendon(i).name: int(m.wrap_type[m.tendon_adr[i]]) == int(mujoco.mjtWrap.mjWRAP_JOINT)
            for i in range(m.ntendon)}


_SPLIT = {"FS": True, "IO": True, "FP": True, "ED": True, "ED_T": False}  # the ED split: M-string fixed


@pytest.mark.parametrize("options, fixed", [
    ({}, _SPLIT),
    ({"split_ed": False}, {"FS": True, "IO": True, "FP": True, "ED": False}),
    # no T-strings: the M-string alone, fixed, nothing to split
    ({"surgery": [{"op": "cut_t_strings"}]}, {"FS": True, "IO": True, "FP": True, "ED": True}),
    ({"surgery": [{"op": "couple", "tendons": ["FP", "FS"], "at_deg": [30, 40, 20]}], "piano_key": True}, _SPLIT),
    ({"moment_arm_scale": {"FP": 1.3, ("FS", "MCP"): 0.6, "ED": 1.2}, "timestep_s": 0.002, "refsafe": False},
     _SPLIT),
])
def test_fixed_tendons_give_the_same_finger(options, fixed):
    """Only tendons with constant arms are converted (read off the model as built), in
    their order, the ED split into its fixed M-string and its spatial T-strings (``ED_T``,
    with an actuator of its own) where that is exact; moment arms, tendon length changes
    and the 1 s grasp in C MuJoCo are those of the spatial model."""
    from mjx_finger.tasks import thesis as T
    from mjx_finger.model.fixed_tendons import ED_TWIN
    from mjx_finger.sim.rollout import rollout_c

    mf, ms = _fixed_and_spatial(**options)
    assert _tendon_types(mf) == fixed
    assert not any(_tendon_types(ms).values())
    twin = [ED_TWIN] if ED_TWIN in fixed else []
    assert [mf.tendon(i).name for i in range(mf.ntendon)] == [ms.tendon(i).name for i in range(ms.ntendon)] + twin
    assert [mf.actuator(i).name for i in range(mf.nu)] == [ms.actuator(i).name for i in range(ms.nu)] + twin
    assert [mf.actuator(i).trntype for i in range(mf.nu)] == [ms.actuator(i).trntype for i in range(ms.nu)] + [
        mujoco.mjtTrn.mjTRN_TENDON] * len(twin)
    if twin:  # the twin actuator is the ED's: same gear, range, gain and bias
        for field in ("actuator_gear", "actuator_ctrlrange", "actuator_gainprm", "actuator_biasprm"):
            np.testing.assert_array_equal(getattr(mf, field)[-1], getattr(mf, field)[C.TENDONS.index("ED")])
    qs = _grid(n_per_joint=7, margin_deg=-1.0)
    np.testing.assert_allclose(moment_arms_c(mf, qs), moment_arms_c(ms, qs), rtol=0, atol=1e-12)
    dt = ms.opt.timestep
    forces = np.asarray(T.grasp_forces(T.times_s(1.0, dt)))
    forces[:, C.TENDONS.index("ED")] += 2.0  # the ED (spatial or not) pulls too
    a, b = rollout_c(ms, forces), rollout_c(mf, forces)
    # to rounding (1e-15 rad at 1 ms; the stiff limits at 2 ms without refsafe lift it to 2e-11)
    assert np.abs(a.q_rad - b.q_rad).max() < 1e-9
    assert np.abs(a.tip_xz_m - b.tip_xz_m).max() < 1e-9
    # lengths keep their changes; converted ones are measured from a constant offset
    np.testing.assert_allclose(b.tendon_length_m - b.tendon_length_m[0], a.tendon_length_m - a.tendon_length_m[0],
                               atol=1e-12)


def test_fixed_tendons_in_mjx_match_the_spatial_model():
    """MJX, 300 steps of the grasp with the ED pulling: the converted model's trajectory is
    the spatial one's to rounding."""
    from mjx_finger.tasks import thesis as T
    from mjx_finger.sim.rollout import rollout_jit, to_mjx

    mf, ms = _fixed_and_spatial()
    forces = np.asarray(T.grasp_forces(T.times_s(0.3, 0.001)))
    forces[:, C.TENDONS.index("ED")] += 2.0
    qf = np.asarray(rollout_jit(to_mjx(mf), jnp.asarray(forces)).q_rad)
    qs = np.asarray(rollout_jit(to_mjx(ms), jnp.asarray(forces)).q_rad)
    assert np.abs(qf - qs).max() < 1e-10, np.abs(qf - qs).max()
    assert np.abs(qs[-1] - qs[0]).max() > 0.1  # it moved


def test_the_ed_is_split_only_where_that_is_exact():
    """A passive force on the ED's whole length (here a spring) or a length-dependent
    actuator bias does not split into the M-string's and the T-strings' parts: the ED then
    stays one spatial tendon with one actuator."""
    from mjx_finger.model.fixed_tendons import ED_TWIN, fix_affine_tendons, split_ed
    from mjx_finger.model.finger import load_spec
    from mjx_finger.model.spec_edit import compile_spec

    spring = load_spec()
    spring.tendon("ED").stiffness = [50.0, 0.0, 0.0]
    biased = load_spec()
    biased.actuator("ED").biasprm = [0.0, -10.0] + [0.0] * (len(biased.actuator("ED").biasprm) - 2)
    for spec in (spring, biased):
        assert not split_ed(spec)
        m = compile_spec(fix_affine_tendons(spec)[0])
        assert (m.ntendon, m.nu) == (4, 4) and mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_TENDON, ED_TWIN) == -1
    m = compile_spec(fix_affine_tendons(load_spec())[0])
    assert (m.ntendon, m.nu) == (5, 5)


def test_a_source_checkout_reads_its_own_models_folder():
    # not another checkout's editable install: the figures of a worktree are its own model's
    import pathlib

    from mjx_finger.model import finger

    root = pathlib.Path(finger.__file__).resolve().parents[2]
    assert (root / "pyproject.toml").is_file()
    assert finger.MODELS_DIR.resolve() == (root / "models").resolve()
