"""Identification: bounded parameters, the identified files, the replay CLI, MJX vs C."""

import json

import numpy as np
import pytest

from conftest import REPO, SHARED
from mjx_finger import data as D
from mjx_finger import sysid as S

PHYS = SHARED / "physical"
PARAMS = REPO / "models" / "identified_params.json"
XML = REPO / "models" / "finger_identified.xml"
needs_data = pytest.mark.skipif(not (PHYS / "grasp").is_dir(), reason="../shared/physical not present")


def test_reparametrisation_stays_in_bounds():
    thesis = S.thesis_values()
    back = S.from_raw(S.to_raw(thesis))
    for k, s in S.PARAM_SPECS.items():
        width = s.hi - s.lo
        inside = np.clip(thesis[k], s.lo + S.START_FRACTION_MIN * width, s.hi - S.START_FRACTION_MIN * width)
        np.testing.assert_allclose(np.asarray(back[k]), inside, rtol=1e-9, atol=1e-12)
        for r in (-60.0, 60.0):
            v = np.asarray(S.from_raw({**S.to_raw(thesis), k: np.full(len(s.thesis), r)})[k])
            assert np.all(v >= s.lo) and np.all(v <= s.hi)
    assert float(S.regulariser({k: np.asarray(v) for k, v in thesis.items()})) == 0.0


def test_parameter_file_errors(tmp_path):
    good = {k: list(v) for k, v in S.thesis_values().items()}
    p = tmp_path / "p.json"
    p.write_text(json.dumps({"params": {**good, "damping_nms": [0.1, 0.1, 9.0]}}))
    with pytest.raises(S.SysidError, match=r"damping_nms .* outside its bounds"):
        S.params_from_file(p)
    p.write_text(json.dumps({"params": {k: v for k, v in good.items() if k != "gain"}}))
    with pytest.raises(S.SysidError, match=r"missing \['gain'\]"):
        S.params_from_file(p)
    p.write_text("{not json")
    with pytest.raises(S.SysidError, match="not valid JSON"):
        S.params_from_file(p)
    with pytest.raises(S.SysidError, match="not found"):
        S.params_from_file(tmp_path / "none.json")


def test_substep_forces_alignment():
    rows = np.array([[0, 1.0, 2.0, 3.0], [0, 3.0, 4.0, 5.0]])
    zoh = S.substep_forces(rows, 0.1, 2, 6, linear=False)
    np.testing.assert_array_equal(zoh[:, 1], [0, 0, 1, 1, 3, 3])  # zero first row (the thesis' dummy)
    lin = np.asarray(S.substep_forces(rows, 0.1, 2, 6, linear=True, delay_s=0.05))
    # row j at (j + 1) dt; t - delay = -0.05, 0, 0.05, 0.1, 0.15, 0.2
    np.testing.assert_allclose(lin[:, 1], [1, 1, 1, 1, 2, 3])


@needs_data
def test_identified_files_agree_and_stay_in_bounds():
    import mujoco

    from mjx_finger.model import load_model
    from mjx_finger.replay import replay

    obj = json.loads(PARAMS.read_text())
    p = S.check_params(obj["params"])  # raises if out of bounds
    assert set(p) == set(S.PARAM_SPECS)
    m_json = S.load_identified_model(PARAMS)
    m_xml = load_model(XML)
    assert m_xml.nq == 3 and mujoco.mj_name2id(m_xml, mujoco.mjtObj.mjOBJ_KEY, "start") >= 0
    rec = D.load_recording(PHYS / "0PIP")
    a, b = replay(m_json, rec)["errors"], replay(m_xml, rec)["errors"]
    assert a["rmse_m"] == pytest.approx(b["rmse_m"], abs=1e-6)


@needs_data
def test_shipped_identified_beats_thesis_parameters():
    from mjx_finger.model import load_model
    from mjx_finger.replay import replay

    thesis, ident = load_model(), load_model(XML)
    for name, rec in D.load_recordings(PHYS).items():
        e_thesis = replay(thesis, rec)["errors"]["rmse_m"]
        e_ident = replay(ident, rec)["errors"]["rmse_m"]
        assert e_ident < 0.6 * e_thesis, (name, e_ident, e_thesis)


@needs_data
def test_replay_cli_json(capsys, tmp_path):
    from mjx_finger.replay import main

    assert main([str(PHYS / "0PIP"), "--json", "--out", str(tmp_path), "--no-video"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["recording"] == "0PIP" and out["rows"] == 159
    assert 0 < out["rmse_m"] < out["mean_error_m"] * 2 and out["mean_error_m"] > 0
    assert (tmp_path / "tip_path.png").stat().st_size > 1000
    assert json.loads((tmp_path / "replay.json").read_text())["rmse_m"] == out["rmse_m"]
    # the thesis' MJCF, text output
    assert main([str(PHYS / "0PIP"), "--model", str(REPO / "models" / "finger.xml")]) == 0
    assert "fingertip RMSE" in capsys.readouterr().out
    # bad input: a clear error, exit code 2
    assert main([str(tmp_path / "nope")]) == 2
    assert "recording folder not found" in capsys.readouterr().err
    assert main([str(PHYS / "0PIP"), "--params", str(tmp_path / "none.json")]) == 2
    assert "parameter file not found" in capsys.readouterr().err


@needs_data
def test_mjx_batch_matches_c_replay_of_identified_mjcf():
    """What the fit optimised (MJX, apply_params) is what the exported MJCF does (C MuJoCo)."""
    import jax

    from mjx_finger.model import load_model
    from mjx_finger.replay import replay

    p = {k: np.asarray(v) for k, v in S.params_from_file(PARAMS).items()}
    recs = D.load_recordings(PHYS)
    n_sub = int(json.loads(PARAMS.read_text())["meta"]["n_sub"])
    problem = S.Problem()
    batch = S.make_batch(recs, n_sub)
    tips, _ = jax.jit(lambda q: problem.simulate_batch(q, batch))(p)
    m = load_model(XML)
    for b, (name, rec) in enumerate(recs.items()):
        mjx_rmse = D.tip_rmse_m(np.asarray(tips[b, : rec.n]), rec.tip_xz_m)
        c_rmse = replay(m, rec)["errors"]["rmse_m"]
        assert abs(mjx_rmse - c_rmse) < 2e-3, (name, mjx_rmse, c_rmse)
