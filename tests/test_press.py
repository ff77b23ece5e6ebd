"""The press study: the search (C MuJoCo), the certificate, the evidence files and their replay
with plain MuJoCo, the muscles' shares and ranges, one variant's failure beside the others.
No JAX programs: about a minute."""

import json
import pathlib
import subprocess
import sys

import mujoco
import numpy as np
import pytest

from mjx_finger.model.finger import load_model
from mjx_finger.surgery import bound, certificate, evidence, muscles, search
from mjx_finger.surgery.posture_controller import rest_state
from mjx_finger.surgery.decide import PressStudyConfig, rest_posture_rad, run_press_study

from conftest import SHARED

FS_FP_CUT = [{"op": "cut", "tendon": "FS"}, {"op": "cut", "tendon": "FP"}]


@pytest.fixture(scope="module")
def study_out(tmp_path_factory):
    """A three-variant study run once for the module: the intact finger (presses), FS and FP cut
    (the certificate: cannot) and a stiff PIP whose range excludes the intact pressed posture."""
    out = tmp_path_factory.mktemp("press_study")
    study = {"name": "three", "variants": [
        {"name": "intact", "slug": "intact", "surgery": []},
        {"name": "FS FP cut", "slug": "fs_fp_cut", "surgery": FS_FP_CUT},
        {"name": "PIP stiff", "slug": "pip_stiff", "surgery": [{"op": "joint", "joint": "PIP", "range_deg": [60, 90]}]},
    ]}
    config = PressStudyConfig(video=False)
    return out, run_press_study(study, out, config)


def test_every_variant_is_decided_and_each_press_replays_from_its_files(study_out):
    out, result = study_out
    verdicts = {r["name"]: r for r in json.loads((out / "verdicts.json").read_text())}
    assert [verdicts[n]["verdict"] for n in ("intact", "FS FP cut", "PIP stiff")] == ["presses", "cannot", "presses"]
    for name in ("intact", "PIP stiff"):
        r = verdicts[name]
        rep = evidence.replay(out / r["folder"])
        assert rep.held_s >= search.HOLD_S and rep.held_s == pytest.approx(r["held_s"], abs=1e-9)
        assert rep.key_depth_m[-1] <= search.RELEASED_FRACTION * rep.stroke_m  # released
        assert rep.key_depth_m.max() == pytest.approx(r["key_depth_max_m"], abs=1e-6)
        for f in ("model.xml", "initial_state.json", "applied_forces.csv", "press.png", "verdict.json"):
            assert (out / r["folder"] / f).is_file()
    cut = verdicts["FS FP cut"]
    assert cut["bound_n"] < cut["need_n"] == pytest.approx(9.5)
    for f in ("report.md", "force_shares.png", "study.json"):
        assert (out / f).is_file()


def test_the_shared_checker_replays_the_study_with_mujoco_alone(study_out):
    out, _ = study_out
    tool = SHARED / "tools" / "check_verdicts.py"
    if not tool.exists():
        pytest.skip("../shared/tools/check_verdicts.py is not beside the checkout")
    res = subprocess.run([sys.executable, str(tool), str(out)], capture_output=True, text=True, timeout=120)
    assert res.returncode == 0, res.stdout + res.stderr
    assert "3 of 3 variants decided and verified" in res.stdout


def test_a_replay_fails_when_the_applied_forces_are_weakened(study_out, tmp_path):
    out, _ = study_out
    import shutil

    folder = tmp_path / "intact"
    shutil.copytree(out / "intact", folder)
    lines = (folder / "applied_forces.csv").read_text().splitlines()
    scaled = [lines[0]] + [",".join([r.split(",")[0]] + [repr(0.3 * float(x)) for x in r.split(",")[1:]])
                           for r in lines[1:]]
    (folder / "applied_forces.csv").write_text("\n".join(scaled) + "\n")
    assert evidence.replay(folder).held_s < search.HOLD_S


def test_the_model_file_is_the_model_simulated(study_out):
    out, _ = study_out
    m_file = mujoco.MjModel.from_xml_path(str(out / "pip_stiff" / "model.xml"))
    # MuJoCo writes 6 significant digits: the surgery's numbers to 1e-3 deg, and the search ran on
    # this text's model, so the record replays exactly (the tests above)
    np.testing.assert_allclose(np.degrees(m_file.jnt_range[m_file.joint("PIP").id]), [60, 90], atol=1e-3)
    assert m_file.joint("key") is not None and m_file.nu == 4


def test_shares_ranges_contain_the_lp_tensions_and_bound_the_work():
    m = load_model(piano_key=True)
    q = np.radians([34.9, -15.6, -5.0])
    ranges = muscles.share_ranges(m, q, 9.5)
    t = bound.tensions_for_key_force(m, q, 12.0)
    shares = t / t.sum()
    for i, name in enumerate(["FS", "IO", "FP", "ED"]):
        lo, hi = ranges[name]["share"]
        assert lo - 1e-6 <= shares[i] <= hi + 1e-6
        tlo, thi = ranges[name]["tension_n"]
        assert 0 <= tlo <= t[i] + 1e-6 and t[i] <= thi + 1e-6 <= 40 + 1e-5
    # the FS is necessary there (least share > 0), the ED optional (least 0)
    assert ranges["FS"]["share"][0] > 0.05 and ranges["ED"]["share"][0] == pytest.approx(0, abs=1e-9)


def test_the_press_shares_and_margin(study_out):
    out, _ = study_out
    r = {v["name"]: v for v in json.loads((out / "verdicts.json").read_text())}["intact"]
    assert sum(r["work_share"].values()) == pytest.approx(1.0, abs=1e-3)
    assert sum(r["force_share"].values()) == pytest.approx(1.0, abs=1e-3)
    assert all(v is None or 0 <= v <= 1 + 1e-9 for v in r["peak_fraction"].values())
    assert r["margin_n"] == pytest.approx(r["hold_posture_bound_n"] - r["need_n"], abs=1e-3)


COARSE = certificate.CertificateConfig(contact_step_m=0.005, distal_step_deg=4.0, depth_levels=2)
"""A coarser grid than the recipe's (a quarter of its LPs): the same verdicts, for the suite's time."""


def test_the_certificate_separates_an_unable_finger_from_an_able_one():
    cut = certificate.certify(load_model(piano_key=True, surgery=FS_FP_CUT), config=COARSE)
    assert cut.proven and cut.bound_n < cut.need_n and cut.postures > 300 and cut.spacing_deg > 0
    intact = certificate.certify(load_model(piano_key=True), config=COARSE)
    assert not intact.proven and intact.bound_n > 2 * intact.need_n


def test_a_weak_finger_is_not_certified_where_a_press_exists():
    # all maxima x0.05 (2 N): the grid's bound is below the 9.5 N need: cannot
    weak = certificate.certify(load_model(piano_key=True, surgery=[{"op": "weaken", "tendon": "all", "scale": 0.05}]),
                               config=COARSE)
    assert weak.proven
    # x0.5 (20 N): some posture holds it
    half = certificate.certify(load_model(piano_key=True, surgery=[{"op": "weaken", "tendon": "all", "scale": 0.5}]),
                               config=COARSE)
    assert not half.proven and half.bound_n > half.need_n


def test_a_variant_that_cannot_be_evaluated_is_reported_beside_the_others(tmp_path, monkeypatch):
    from mjx_finger.surgery import decide as press_study

    real = press_study.variant_spec

    def broken(surgery, key_contact="firm"):
        if surgery and surgery[0].get("tendon") == "IO":
            raise RuntimeError("this variant's model does not compile")
        return real(surgery, key_contact)

    monkeypatch.setattr(press_study, "variant_spec", broken)
    study = {"name": "two", "variants": [
        {"name": "IO cut", "slug": "io_cut", "surgery": [{"op": "cut", "tendon": "IO"}]},
        {"name": "FS FP cut", "slug": "fs_fp_cut", "surgery": FS_FP_CUT}]}
    result = run_press_study(study, tmp_path, PressStudyConfig(video=False, jobs=1))
    rows = {r["name"]: r for r in result["variants"]}
    assert rows["IO cut"]["verdict"] == "undecided" and "does not compile" in rows["IO cut"]["error"]
    assert rows["FS FP cut"]["verdict"] == "cannot"
    assert "does not compile" in (tmp_path / "report.md").read_text()


def test_resume_reuses_the_decided_variants(study_out, monkeypatch):
    out, first = study_out
    from mjx_finger.surgery import decide as press_study

    def must_not_run(*a, **k):
        raise AssertionError("a decided variant was decided again")

    monkeypatch.setattr(press_study, "decide_variant", must_not_run)
    study = {"name": "three", "variants": [{"name": r["name"], "slug": r["folder"], "surgery": r["surgery"]}
                                           for r in first["variants"]]}
    again = run_press_study(study, out, PressStudyConfig(video=False, resume=True, jobs=1))
    assert [r["verdict"] for r in again["variants"]] == [r["verdict"] for r in first["variants"]]


def test_the_search_starts_from_rest_within_the_variants_ranges():
    m = load_model(piano_key=True, surgery=[{"op": "joint", "joint": "PIP", "range_deg": [60, 90]}])
    qpos, qvel = rest_state(m, rest_posture_rad())
    pip = m.joint("PIP")
    assert np.radians(60) <= qpos[pip.qposadr[0]] <= np.radians(90) and not qvel.any()


def test_the_evidence_reader_names_a_missing_file(tmp_path):
    with pytest.raises(evidence.EvidenceError, match="model.xml is missing"):
        evidence.replay(tmp_path)


def test_the_study_command_writes_the_verdicts(tmp_path):
    study = tmp_path / "s.json"
    study.write_text(json.dumps({"name": "one", "variants": [{"name": "FS FP cut", "surgery": FS_FP_CUT}]}))
    res = subprocess.run([sys.executable, "-m", "train.study", str(study), "--out", str(tmp_path / "out"), "--no-video"],
                         capture_output=True, text=True, timeout=300, cwd=pathlib.Path(__file__).resolve().parents[1])
    assert res.returncode == 0, res.stderr
    rows = json.loads((tmp_path / "out" / "verdicts.json").read_text())
    assert rows[0]["verdict"] == "cannot" and rows[0]["folder"] == "fs_fp_cut"
    assert "1 of 1 variants decided" in res.stdout


def test_the_batched_rollouts_are_the_replays_steps_and_the_tension_optimiser_goes_deeper():
    """The tension optimisation's batched C rollouts give exactly the steps of the replay's Python
    loop (so a press it finds replays from its files), and a few iterations from a weak start
    push the key further down."""
    import mujoco

    from mjx_finger.model.finger import load_model
    from mjx_finger.surgery import tension_plan as trajectory
    from mjx_finger.surgery.posture_controller import rest_state
    from mjx_finger.surgery.decide import rest_posture_rad

    m = load_model(piano_key=True)
    qpos0, qvel0 = rest_state(m, rest_posture_rad())
    T = 300
    ctrl = np.tile([4.0, 4.0, 4.0, 1.0], (T, 1))
    seed = trajectory.open_loop(m, qpos0, qvel0, ctrl)
    qpos, depth = trajectory.batched_rollout_fn(m, [mujoco.MjData(m)], qpos0, qvel0, np.stack([ctrl, 2 * ctrl]))
    np.testing.assert_array_equal(qpos[0], seed.qpos)
    np.testing.assert_array_equal(depth[0], seed.key_depth_m)
    config = trajectory.TrajectoryConfig(knots=4, windows_s=(0.1,), max_iter=3, after_deepest_s=0.6)
    rec, pressed = trajectory.optimise_tensions(m, qpos0, qvel0, seed, lambda r: False, config)
    assert not pressed and rec.key_depth_m.max() > seed.key_depth_m.max() + 1e-3
    assert np.all(rec.ctrl_n >= 0) and np.all(rec.ctrl_n <= 40.0 + 1e-9)


def test_the_static_hold_tells_a_marginal_finger_from_an_able_one():
    from mjx_finger.surgery import static_hold

    def measure(surgery):
        m = load_model(piano_key=True, surgery=surgery)
        cert = certificate.certify(m, config=COARSE)
        frictionless = static_hold.frictionless_bounds(m, np.array([b.q_rad for b in cert.ranked]))
        hold = static_hold.settled_hold(m, static_hold.hold_candidates(cert.ranked, frictionless, 60))
        return cert, frictionless[0].force_n, hold

    cert, f0, hold = measure([])
    assert f0 > cert.need_n and hold.fraction >= 0.95 and hold.rollouts > 100
    # every tendon at half its maximum: the bound (with the key's friction) allows the press, the
    # normal force alone does not, and held still the key stays short of 95 % of its stroke
    cert, f0, hold = measure([{"op": "weaken", "tendon": "all", "scale": 0.5}])
    assert cert.bound_n > cert.need_n > f0 and 0.5 < hold.fraction < 0.95


def test_the_search_is_bounded_by_simulated_steps_and_repeats_itself():
    m = load_model(piano_key=True, surgery=[{"op": "weaken", "tendon": "all", "scale": 0.5}])
    cert = certificate.certify(m, config=COARSE)
    qpos0, qvel0 = rest_state(m, rest_posture_rad())
    config = search.SearchConfig(postures=3, step_budget=6000, time_budget_s=600.0)
    runs = [search.search_press(m, qpos0, qvel0, cert.need_n, config, ranked=cert.ranked) for _ in range(2)]
    for r in runs:
        assert r.pressed is None and r.stopped_by == "steps" and r.steps >= 6000
    assert runs[0].attempts == runs[1].attempts and runs[0].steps == runs[1].steps
    assert runs[0].best.depth_max_m == runs[1].best.depth_max_m


def test_firm_contact_sets_the_solver_options_and_rejects_bad_values():
    from mjx_finger.model.finger import ModelError, firm_contact, load_spec
    from mjx_finger.surgery.decide import variant_spec

    m = variant_spec([], "firm").compile()
    assert m.opt.cone == mujoco.mjtCone.mjCONE_ELLIPTIC and m.opt.impratio == pytest.approx(10.0)
    assert m.opt.noslip_iterations == 10 and m.opt.iterations >= 50
    soft = variant_spec([], "soft").compile()
    assert soft.opt.cone == mujoco.mjtCone.mjCONE_PYRAMIDAL and soft.opt.noslip_iterations == 0
    for kwargs, match in (({"impratio": 0.5}, "impratio"), ({"iterations": 0}, "iterations"),
                          ({"noslip_iterations": -1}, "noslip_iterations")):
        with pytest.raises(ModelError, match=match):
            firm_contact(load_spec(piano_key=True), **kwargs)
    with pytest.raises(ModelError, match="key contact must be one of"):
        variant_spec([], "sticky")


def test_firm_contact_holds_a_weak_finger_deeper_than_soft_contact():
    """Every tendon at half its maximum: under soft contact the pad creeps off the key under the
    bound's tensions; under firm contact the same postures and tensions hold it deeper."""
    from mjx_finger.surgery import static_hold
    from mjx_finger.surgery.decide import variant_spec

    weak = [{"op": "weaken", "tendon": "all", "scale": 0.5}]
    holds = {}
    for contact in ("soft", "firm"):
        m = variant_spec(weak, contact).compile()
        cert = certificate.certify(m, config=COARSE)
        frictionless = static_hold.frictionless_bounds(m, np.array([b.q_rad for b in cert.ranked]))
        holds[contact] = static_hold.settled_hold(m, static_hold.hold_candidates(cert.ranked, frictionless, 20))
    assert holds["firm"].fraction > holds["soft"].fraction + 0.01


def test_resume_decides_again_when_the_key_contact_differs(study_out, monkeypatch):
    out, first = study_out
    from mjx_finger.surgery import decide as press_study

    calls = []

    def record(variant, folder, config, *a, **k):
        calls.append(variant["name"])
        raise RuntimeError("decided again")

    monkeypatch.setattr(press_study, "decide_variant", record)
    study = {"name": "one", "variants": [{"name": "intact", "slug": "intact", "surgery": []}]}
    import shutil
    copy = out.parent / (out.name + "_contact")
    shutil.copytree(out, copy, dirs_exist_ok=True)
    again = run_press_study(study, copy, PressStudyConfig(video=False, resume=True, jobs=1, key_contact="soft"))
    assert calls == ["intact"] and again["variants"][0]["verdict"] == "undecided"


def test_a_caught_hold_is_a_schedule_from_rest_that_replays():
    """The catch stage: the seed's tensions up to its deepest key, then a settled hold's held
    constant, ramped to zero, zero; the schedule accepted is returned as its own replay."""
    from mjx_finger.surgery import catch
    from mjx_finger.surgery import tension_plan as trajectory

    m = load_model(piano_key=True)
    qpos0, qvel0 = rest_state(m, rest_posture_rad())
    seed = trajectory.open_loop(m, qpos0, qvel0, np.tile([6.0, 6.0, 6.0, 1.0], (300, 1)))
    k = int(np.argmax(seed.key_depth_m))
    patterns = np.array([[0.0, 0.0, 0.0, 0.0], [12.0, 12.0, 12.0, 0.0]])
    config = catch.CatchConfig(seeds=1, lead_steps=(0,), hold_s=0.1, release_s=0.05, rest_s=0.05)
    ctrl = catch.caught_schedules(seed.ctrl_n[:k + 1], patterns, m.opt.timestep, config)
    n_hold = int(round(0.1 / m.opt.timestep))
    assert ctrl.shape[:2] == (2, k + 1 + n_hold + 2 * int(round(0.05 / m.opt.timestep)))
    np.testing.assert_array_equal(ctrl[1, :k + 1], seed.ctrl_n[:k + 1])
    assert np.all(ctrl[1, k + 1:k + 1 + n_hold] == patterns[1]) and not ctrl[:, -1].any()

    rec = catch.catch_press(m, qpos0, qvel0, [seed], patterns, config,
                            lambda depth: depth.max() > seed.key_depth_m.max() + 1e-4)
    assert rec is not None and np.array_equal(rec.ctrl_n, ctrl[1])
    np.testing.assert_array_equal(rec.key_depth_m, trajectory.open_loop(m, qpos0, qvel0, ctrl[1]).key_depth_m)
    assert catch.catch_press(m, qpos0, qvel0, [seed], patterns, config, lambda depth: False) is None
