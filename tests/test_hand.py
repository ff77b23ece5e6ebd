"""The hand (mjx_finger.hand): its MJCF, the one-finger regression, MJX against C, gradients
against finite differences at a joint limit and in key contact, the couplings, the tasks (the
sideways reach replayed from its committed tensions), the bounds."""

import subprocess
import sys

import numpy as np
import pytest

import jax
import mujoco
from mujoco import mjx

from conftest import REPO
from mjx_finger.hand import builder, couplings, sim, tasks
from mjx_finger.hand.bound import juncturae_bound, shared_flexor_bound
from mjx_finger.hand.model import HAND_XML, key_qpos_index, load_hand
from mjx_finger.model.finger import load_model
from mjx_finger.sim.rollout import rollout_c as finger_rollout_c
from mjx_finger.model.spec_edit import ModelError


def _smooth_ctrl(nu, T, dt, seed, top_n=20.0):
    t = np.arange(T) * dt
    knots = np.random.default_rng(seed).uniform(0.0, top_n, (6, nu))
    return np.stack([np.interp(t, np.linspace(0, t[-1], 6), knots[:, a]) for a in range(nu)], axis=1)


@pytest.fixture(scope="module")
def hand():
    return load_hand()


def test_hand_xml_is_what_the_builder_writes(tmp_path):
    out = builder.write_hand_xml(tmp_path / "hand.xml")
    assert out.read_text() == HAND_XML.read_text(), "run `python -m mjx_finger.hand.builder`"


def test_hand_structure(hand):
    fingers = [hand.body(i).name[:-5] for i in range(hand.nbody) if hand.body(i).name.endswith("_base")]
    assert fingers == ["index", "middle", "ring", "little"]
    for f in fingers:
        for j in ("MCP", "MCP_abd", "PIP", "DIP"):
            jnt = hand.joint(f"{f}_{j}")
            assert hand.jnt_limited[jnt.id] and hand.dof_damping[jnt.dofadr[0]] > 0
        assert np.allclose(hand.jnt_axis[hand.joint(f"{f}_MCP").id], [0, 1, 0])
        assert np.allclose(hand.jnt_axis[hand.joint(f"{f}_MCP_abd").id], [0, 0, 1])
        tendons = [hand.tendon(i).name for i in range(hand.ntendon) if hand.tendon(i).name.startswith(f + "_")]
        assert len(tendons) >= 4 and {f"{f}_IOr", f"{f}_IOu"} <= set(tendons)
    # the slips' ab/adduction arms: radial abducts, ulnar adducts, equal and opposite
    d = mujoco.MjData(hand)
    mujoco.mj_forward(hand, d)
    jac = np.zeros((hand.ntendon, hand.nv))
    mujoco.mju_sparse2dense(jac, d.ten_J, hand.ten_J_rownnz, hand.ten_J_rowadr, hand.ten_J_colind)
    abd = hand.joint("index_MCP_abd").dofadr[0]
    r, u = -jac[hand.tendon("index_IOr").id, abd], -jac[hand.tendon("index_IOu").id, abd]
    assert r > 0.009 and abs(r + u) < 1e-9


def test_hand_xml_runs_in_plain_mujoco_and_mjx_without_the_package_and_mjx_follows_c(tmp_path):
    """models/hand.xml in plain mujoco and mujoco.mjx (no mjx_finger imported): 1 s of smooth
    tendon tensions (some pulling the MCPs sideways), MJX's joint angles against C MuJoCo's."""
    code = f"""
import sys, numpy as np, mujoco, jax
jax.config.update("jax_enable_x64", True)
from mujoco import mjx
m = mujoco.MjModel.from_xml_path({str(HAND_XML)!r})
T = 1000
t = np.arange(T) * m.opt.timestep
knots = np.random.default_rng(0).uniform(0.0, 20.0, (6, m.nu))
ctrl = np.stack([np.interp(t, np.linspace(0, t[-1], 6), knots[:, a]) for a in range(m.nu)], axis=1)
ctrl[:, [m.actuator("index_IOr").id, m.actuator("ring_IOu").id]] += 15.0
d = mujoco.MjData(m)
qc = []
for row in ctrl:
    d.ctrl[:] = row
    mujoco.mj_step(m, d)
    qc.append(d.qpos.copy())
qc = np.array(qc)
mx = mjx.put_model(m)
d0 = mjx.make_data(mx)
def step(carry, c):
    dx = mjx.step(mx, d0.replace(qpos=carry[0], qvel=carry[1], qacc_warmstart=carry[2], ctrl=c))
    return (dx.qpos, dx.qvel, dx.qacc_warmstart), dx.qpos
_, qj = jax.jit(lambda c: jax.lax.scan(step, (d0.qpos, d0.qvel, d0.qacc_warmstart), c))(ctrl)
assert 'mjx_finger' not in sys.modules
abd = [m.joint(n).qposadr[0] for n in ("index_MCP_abd", "ring_MCP_abd")]
print(float(np.abs(qc[:, abd]).max()), float(np.abs(np.asarray(qj) - qc).max()))
"""
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=tmp_path, timeout=600)
    assert out.returncode == 0, out.stderr
    sideways_rad, mjx_vs_c_rad = map(float, out.stdout.split()[-2:])
    assert sideways_rad > 0.1  # the MCPs move sideways
    assert mjx_vs_c_rad <= 1e-8  # measured 2.2e-15 rad


def test_one_finger_with_abduction_locked_reproduces_the_finger():
    finger = load_model()
    one = load_hand(fingers=("index",), abduction="locked")
    T, dt = 1000, finger.opt.timestep
    t = np.arange(T) * dt
    forces = np.stack([5 + 5 * np.sin(2 * np.pi * t), 8.0 * (t > 0.3), 12 + 10 * np.sin(3 * t),
                       6 + 4 * np.cos(5 * t)], axis=1)
    qf = np.asarray(finger_rollout_c(finger, np.vstack([forces, forces[-1:]])).qpos)
    ctrl = np.stack([forces[:, 0], forces[:, 1] / 2, forces[:, 1] / 2, forces[:, 2], forces[:, 3]], axis=1)
    qh, _ = sim.rollout_c(one, ctrl)
    ids = [one.joint(f"index_{j}").qposadr[0] for j in ("MCP", "PIP", "DIP")]
    assert np.ptp(qf, axis=0).min() > 1.0  # every joint moves over a radian
    assert np.abs(qf - qh[:, ids]).max() < 1e-12  # measured 8.9e-16 rad
    assert np.abs(qh[:, one.joint("index_MCP_abd").qposadr[0]]).max() < 1e-12


@pytest.fixture(scope="module")
def keyed():
    return load_hand(fingers=("index", "middle"), piano_keys=True, juncturae_n_m=1000.0)


def test_gradient_matches_finite_differences_at_a_limit_and_in_key_contact(keyed):
    m = keyed
    T = 250
    names = [m.actuator(i).name for i in range(m.nu)]
    ctrl = np.zeros((T, m.nu))
    for name, value in (("index_FP", 14.0), ("index_FS", 6.0), ("middle_FP", 40.0), ("middle_FS", 40.0),
                        ("middle_ED", 3.0)):
        ctrl[:, names.index(name)] = value
    qc, _ = sim.rollout_c(m, ctrl)
    hi = m.jnt_range[:, 1]
    pip = m.joint("middle_PIP")
    assert hi[pip.id] - qc[-1, pip.qposadr[0]] < 0.01  # the middle finger rides its PIP flexion limit
    d = mujoco.MjData(m)
    d.qpos[:] = qc[-1]
    mujoco.mj_forward(m, d)
    assert d.ncon >= 1 and -qc[-1, key_qpos_index(m, "index")] > 0.003  # the index presses its key
    w = np.random.default_rng(1).normal(size=m.nq)
    v = np.random.default_rng(2).normal(size=ctrl.shape)
    mx = mjx.put_model(m)
    jvp = jax.jit(lambda c, v: jax.jvp(lambda c: sim.rollout(mx, c)[0][-1] @ w, (c,), (v,))[1])
    analytic = float(jvp(ctrl, v))
    eps = 1e-5
    fd = (sim.rollout_c(m, ctrl + eps * v)[0][-1] @ w - sim.rollout_c(m, ctrl - eps * v)[0][-1] @ w) / (2 * eps)
    assert abs(analytic - fd) <= 1e-5 * abs(fd)  # measured 4e-7 (no juncturae), the error falls with eps


def test_juncturae_drag_the_neighbour_and_vanish_at_zero():
    T = 300
    runs = {}
    for k in (0.0, 5000.0):
        m = load_hand(fingers=("index", "middle"), juncturae_n_m=k)
        ctrl = np.zeros((T, m.nu))
        ctrl[:, m.actuator("index_FP").id] = 20.0
        ctrl[:, m.actuator("middle_ED").id] = 14.0
        runs[k] = (m, sim.rollout_c(m, ctrl)[0])
    m0, q0 = runs[0.0]
    plain = load_hand(fingers=("index", "middle"))
    assert m0.ntendon == plain.ntendon  # stiffness 0: no junctura at all
    m5, q5 = runs[5000.0]
    mid = m5.joint("middle_MCP").qposadr[0]
    assert q5[-1, mid] - q0[-1, mid] > 0.05  # flexing the index pulls the middle finger into flexion
    with pytest.raises(ModelError):
        load_hand(fingers=("index", "middle"), juncturae_n_m=-1.0)


def test_shared_flexor_splits_one_tension_between_two_fps():
    m = load_hand(fingers=("index", "middle"), surgery=[{"op": "shared_flexor", "fingers": ["index", "middle"]}])
    assert m.actuator_gainprm[m.actuator("index_FP").id, 0] == 0.0
    d = mujoco.MjData(m)
    d.ctrl[m.actuator("FP_shared").id] = 30.0
    mujoco.mj_forward(m, d)
    ref = load_hand(fingers=("index", "middle"))
    dr = mujoco.MjData(ref)
    dr.ctrl[ref.actuator("index_FP").id] = 15.0
    dr.ctrl[ref.actuator("middle_FP").id] = 15.0
    mujoco.mj_forward(ref, dr)
    assert np.abs(d.qfrc_actuator - dr.qfrc_actuator).max() < 1e-12


def test_couple_across_fingers_locks_the_two_lengths():
    m = load_hand(fingers=("index", "middle"), surgery=[{"op": "couple", "tendons": ["index_FS", "middle_FS"]}])
    assert m.neq == 1
    ctrl = np.zeros((400, m.nu))
    ctrl[:, m.actuator("index_FS").id] = 20.0
    d = mujoco.MjData(m)
    for row in ctrl:
        d.ctrl[:] = row
        mujoco.mj_step(m, d)
    dl = d.ten_length - m.tendon_length0
    a, b = m.tendon("index_FS").id, m.tendon("middle_FS").id
    assert abs(dl[a]) > 0.01 and abs(dl[a] - dl[b]) < 0.05 * abs(dl[a])
    with pytest.raises(ModelError, match="no tendon"):
        load_hand(fingers=("index", "middle"), surgery=[{"op": "couple", "tendons": ["index_FS", "thumb_FS"]}])


def test_independence_task_trains_from_its_start():
    m = tasks.task_model(0.0)
    r = tasks.optimise_press(m, tasks.PressTask(), tasks.OptimiserConfig(time_budget_s=120.0))
    assert not r.start.met and r.assessment.met
    assert r.assessment.neighbour_max_depth_mm <= 2.0 and r.assessment.held_s >= 0.2


def test_juncturae_bound_turns_at_a_stiffness():
    b = juncturae_bound(still_deg=5.0, grid=21)
    assert b.verdict(0.0) == "open" and b.verdict(4000.0) == "open" and b.verdict(16000.0) == "cannot"
    assert 4000.0 < b.critical_stiffness_n_m < 16000.0


def test_hand_video_frames_show_the_hand(tmp_path):
    from mjx_finger.hand.render import hand_frames, write_hand_video

    m = tasks.task_model(0.0)
    ctrl = np.zeros((60, m.nu))
    ctrl[:, m.actuator("index_ED").id] = 40.0  # the ED (blue in the model) at its maximum: drawn red
    qpos, _ = sim.rollout_c(m, ctrl)
    frames = list(hand_frames(m, qpos[:-1], ctrl, fps=50.0, slowmo=1.0, width=320, height=240))
    assert len(frames) == 6 and frames[0].shape == (240, 320, 3)

    def red(img):
        img = img.astype(int)
        return int(((img[..., 0] > 150) & (img[..., 1] < 90) & (img[..., 2] < 90)).sum())

    slack = next(hand_frames(m, qpos[:-1], 0 * ctrl, fps=50.0, slowmo=1.0, width=320, height=240))
    assert red(frames[-1]) > 20 and red(slack) < 5  # coloured by tension, not the model's colours
    assert (frames[-1].astype(int).sum(axis=2) > 300).sum() > 2000  # the white keys
    rgba = m.tendon_rgba.copy()
    assert write_hand_video(m, qpos[:-1], ctrl, tmp_path / "hand.mp4", slowmo=1.0, width=320, height=240) == 6
    assert np.array_equal(m.tendon_rgba, rgba)  # the model's colours are left as they were


REACH_RESULTS = REPO / "experiments" / "results" / "hand_reach-20261224T203404Z"
"""``python -m experiments.hand_reach --task reach``'s results (docs/hand.md)."""
SHARED_FLEXOR_RESULTS = REPO / "experiments" / "results" / "hand_reach-20261225T013305Z"
"""``python -m experiments.hand_reach --task shared_flexor``'s results (docs/hand.md)."""


def test_reach_key_sits_one_pitch_over_and_bad_offsets_fail():
    m = tasks.reach_model()
    index_y, middle_y = (float(m.body(f"{f}_base").pos[1]) for f in ("index", "middle"))
    assert m.body("index_key").pos[1] == pytest.approx(index_y + builder.FINGER_SPACING_M, abs=1e-12)
    assert m.body("middle_key").pos[1] == pytest.approx(middle_y, abs=1e-12)  # the neighbour's key stays put
    plain = tasks.task_model()
    assert np.allclose(m.body("index_key").pos[[0, 2]], plain.body("index_key").pos[[0, 2]])
    two = dict(fingers=("index", "middle"), piano_keys=True)
    for offsets, message in (({"index": -0.01}, "overlap"), ({"ring": 0.047}, "has no key"),
                             ({"index": float("nan")}, "finite"), ({"index": "far"}, "finite")):
        with pytest.raises(ModelError, match=message):
            load_hand(**two, key_offsets_m=offsets)
    with pytest.raises(ModelError, match="needs keys"):
        load_hand(fingers=("index", "middle"), key_offsets_m={"index": 0.047})


def test_reach_replayed_from_its_tensions_meets_the_task_and_its_start_does_not():
    m = tasks.reach_model()
    abd = m.joint("index_MCP_abd").qposadr[0]
    start = tasks.knot_ctrl(m, tasks.reach_start(m, 10.0))
    a0 = tasks.assess(m, tasks.PressTask(), sim.rollout_c(m, start)[0][:-1])
    assert not a0.pressed and a0.presser_max_depth_mm < 5.0  # measured 3.36 mm, held 0 s
    for suffix, task in (("_reach.npz", tasks.PressTask()), ("_reach_still.npz", tasks.PressTask(neighbour_still_deg=5.0))):
        ctrl = np.load(REACH_RESULTS.with_name(REACH_RESULTS.name + suffix))["ctrl_n"]
        qpos = sim.rollout_c(m, ctrl)[0][:-1]
        a = tasks.assess(m, task, qpos)
        assert a.met and a.held_s >= 0.2 and a.neighbour_max_depth_mm <= 2.0, (suffix, a)
        assert np.degrees(qpos[:, abd].max()) > 15.0  # the MCP abducts radially, away from the middle finger


def test_shared_flexor_bound_never_rules_out_a_still_neighbour_at_5_deg():
    b = shared_flexor_bound(still_deg=5.0)
    assert b.presser_min_excursion_m < b.neighbour_max_excursion_m  # measured 3.02 < 4.80 mm
    assert b.critical_stiffness_n_m == float("inf") and b.verdict(1e6) == "open"
    assert 20.0 < b.neighbour_fp_max_n < 23.0  # (40 N - 13.64 N) x 18 / 22 mm
    caps = [b.presser_max_excursion_m(k) for k in (1e3, 1e4, 1e5)]
    assert caps[0] > caps[1] > caps[2] > b.neighbour_max_excursion_m
    # a stiff split's press (the sweep's committed tensions) is flat: its FP excursion inside the window
    m = tasks.task_model(surgery=[{"op": "shared_flexor", "fingers": ["index", "middle"],
                                   "split_stiffness_n_m": 100000.0}])
    qpos = sim.rollout_c(m, np.load(SHARED_FLEXOR_RESULTS.with_name(SHARED_FLEXOR_RESULTS.name + "_sf100000.npz"))["ctrl_n"])[0][:-1]
    assert tasks.assess(m, tasks.PressTask(neighbour_still_deg=5.0), qpos).met
    ip = [m.joint(f"index_{j}").qposadr[0] for j in ("MCP", "PIP", "DIP")]
    assert (qpos[:, ip] @ np.array([0.022, 0.021, 0.012])).max() <= caps[2]
    # a tighter band gives a stiffness only with hard limits; the limits' give (5 deg) removes it
    tight = shared_flexor_bound(still_deg=2.0)  # grid 41: 21 misses the minimum (4.45 mm, not 3.02)
    assert 10000.0 < tight.critical_stiffness_n_m < 30000.0
    assert shared_flexor_bound(still_deg=2.0, limit_margin_deg=5.0).critical_stiffness_n_m == float("inf")


JUNCTURAE_ZERO_PRESS = REPO / "experiments" / "results" / "hand_independence-20261225T003423Z_k0.npz"


def test_a_hand_press_is_written_as_the_surgery_studys_files_and_replays(tmp_path):
    """The evidence of a press (the neighbour still within 5 deg, no juncturae): the shared
    checker replays the presser's key, the hand's checker the whole task; weakened tensions and a
    neighbour band the press does not keep are refused."""
    import json

    from conftest import SHARED
    from mjx_finger.hand import evidence

    ctrl = np.load(JUNCTURAE_ZERO_PRESS)["ctrl_n"]
    task = tasks.PressTask(neighbour_still_deg=5.0)
    row = {"name": "juncturae 0 N/m", "verdict": "presses", "need_n": 13.64, "bound_n": 40.0}
    good = evidence.write_press(tmp_path / "j0", 0.0, task, ctrl, row)
    m = tasks.task_model(0.0)
    expected = tasks.assess(m, task, tasks.rollout_c(m, ctrl)[0][:-1])
    assert good["verdict"] == "presses" and expected.met
    assert good["held_s"] == pytest.approx(expected.held_s, abs=2 * m.opt.timestep)
    assert good["neighbour_max_joint_deg"] == pytest.approx(expected.neighbour_max_joint_deg, abs=0.05)
    assert mujoco.MjModel.from_xml_path(str(tmp_path / "j0" / "model.xml")).joint("key").type == mujoco.mjtJoint.mjJNT_SLIDE
    weak = evidence.write_press(tmp_path / "weak", 0.0, task, 0.5 * ctrl, row)
    tight = evidence.write_press(tmp_path / "tight", 0.0, tasks.PressTask(neighbour_still_deg=1.0), ctrl, row)
    assert weak["verdict"] == "undecided" and tight["verdict"] == "undecided"
    cannot = evidence.write_unpressed(tmp_path / "j8000", {"name": "juncturae 8000 N/m", "verdict": "cannot",
                                                          "need_n": 48.28, "bound_n": 40.0})
    (tmp_path / "verdicts.json").write_text(json.dumps([good, cannot]))
    assert evidence.check(tmp_path) == 0
    tool = SHARED / "tools" / "check_verdicts.py"
    if tool.exists():
        res = subprocess.run([sys.executable, str(tool), str(tmp_path)], capture_output=True, text=True, timeout=120)
        assert res.returncode == 0 and "2 of 2 variants decided and verified" in res.stdout, res.stdout
    (tmp_path / "verdicts.json").write_text(json.dumps([good, {**tight, "verdict": "presses"}]))
    assert evidence.check(tmp_path) == 1
