"""Identification: bounded parameters, the identified files, the replay CLI, MJX vs C."""

import json

import numpy as np
import pytest

from conftest import REPO, SHARED
from mjx_finger.real import recordings as D
from mjx_finger.real.identified import CELLS, CROSSINGS, PARAM_SPECS, SysidError, build_spec, check_params, load_identified_model, params_from_file, thesis_values
from mjx_finger.real.tendon_drive import cell_forces_of_model, sheath_hook_c, sheath_mu_of_model, substep_forces, timed_force_rows
from mjx_finger.sysid.batch import make_batch
from mjx_finger.sysid.mjx_model import Problem, apply_params

PHYS = SHARED / "physical"
PARAMS = REPO / "models" / "identified_params.json"
XML = REPO / "models" / "finger_identified.xml"
FITTED_MM = {"grasp": 4.32, "0PIP": 9.18, "0MCP": 62.22}
"""The shipped model's fitted path errors (C replay), mm."""
needs_data = pytest.mark.skipif(not (PHYS / "grasp").is_dir(), reason="../shared/physical not present")


def test_parameter_file_errors(tmp_path):
    good = {k: list(v) for k, v in thesis_values().items()}
    p = tmp_path / "p.json"
    p.write_text(json.dumps({"params": {**good, "damping_nms": [0.1, 0.1, 9.0]}}))
    with pytest.raises(SysidError, match=r"damping_nms .* outside its bounds"):
        params_from_file(p)
    p.write_text(json.dumps({"params": {k: v for k, v in good.items() if k != "gain"}}))
    with pytest.raises(SysidError, match=r"missing \['gain'\]"):
        params_from_file(p)
    p.write_text("{not json")
    with pytest.raises(SysidError, match="not valid JSON"):
        params_from_file(p)
    with pytest.raises(SysidError, match="not found"):
        params_from_file(tmp_path / "none.json")


def test_substep_forces_alignment():
    rows = np.array([[0, 1.0, 2.0, 3.0], [0, 3.0, 4.0, 5.0]])
    zoh = substep_forces(rows, 0.1, 2, 6, linear=False)
    np.testing.assert_array_equal(zoh[:, 1], [0, 0, 1, 1, 3, 3])  # zero first row (the thesis' dummy)
    lin = np.asarray(substep_forces(rows, 0.1, 2, 6, linear=True, delay_s=0.05))
    # row j at (j + 1) dt; t - delay = -0.05, 0, 0.05, 0.1, 0.15, 0.2
    np.testing.assert_allclose(lin[:, 1], [1, 1, 1, 1, 2, 3])


@needs_data
def test_identified_files_agree_and_stay_in_bounds():
    import mujoco

    from mjx_finger.model.finger import load_model
    from mjx_finger.replay import replay

    obj = json.loads(PARAMS.read_text())
    p = check_params(obj["params"])  # raises if out of bounds
    assert set(p) == set(PARAM_SPECS)
    m_json = load_identified_model(PARAMS)
    m_xml = load_model(XML)
    assert m_xml.nq == 3 and mujoco.mj_name2id(m_xml, mujoco.mjtObj.mjOBJ_KEY, "start") >= 0
    rec = D.load_recording(PHYS / "0PIP")
    a, b = replay(m_json, rec)["errors"], replay(m_xml, rec)["errors"]
    assert a["rmse_m"] == pytest.approx(b["rmse_m"], abs=1e-6)


@needs_data
def test_shipped_model_is_the_selected_distribution():
    """The one shipped model (models/identified_params.json, the replay's default; its MJCF
    models/finger_identified.xml): inside its bounds, its parameters outside the model's free set
    at the thesis' values, JSON and MJCF replay alike, a distribution of parameter draws, and its
    fitted path errors the measured ones (C replay, deterministic: FITTED_MM; the bounds sit 10 %
    above, so a worse model or replay fails)."""
    from mjx_finger.model.finger import load_model
    from mjx_finger.replay import DEFAULT_PARAMS, replay
    from mjx_finger.sysid import freeset as F
    from mjx_finger.sysid.mechanisms import model_free_set

    assert PARAMS.name == DEFAULT_PARAMS
    obj = json.loads(PARAMS.read_text())
    p = check_params(obj["params"])
    meta = obj["meta"]
    assert meta["metric"] == "path"
    fs = model_free_set(meta["mechanisms"], base=F.CANDIDATES[meta["base_free_set"]])
    frozen = fs.matrix().sum(axis=1) == 0
    np.testing.assert_allclose(F.full_vector(p)[frozen], F.thesis_in_box()[frozen], rtol=1e-12)
    from mjx_finger.real.identified import distribution_from_file

    dist = distribution_from_file(PARAMS)
    assert len(dist["samples"]) >= 16 and dist["discrepancy_m"] > 0
    spread = np.std([F.full_vector(d) for d in dist["samples"]], axis=0)
    assert dist["kind"].startswith("parametric bootstrap")  # the recipe's band: drawn from the refits
    lo, hi = F.box(0.0)
    interior = ~frozen & (np.minimum(F.full_vector(p) - lo, hi - F.full_vector(p)) > 0.01 * (hi - lo))
    assert np.all(spread[frozen] < 1e-15) and np.all(spread[interior] > 1e-6)  # the free values vary, nothing else
    m_json, m_xml = load_identified_model(PARAMS), load_model(XML)
    for name, rec in D.load_recordings(PHYS).items():
        e = replay(m_json, rec)["errors"]["path_rmse_m"]
        assert e == pytest.approx(replay(m_xml, rec)["errors"]["path_rmse_m"], abs=1e-6)
        assert e < 1.1 * FITTED_MM[name] * 1e-3, (name, e)


@needs_data
def test_replay_cli_json(capsys, tmp_path):
    from mjx_finger.replay import main

    assert main([str(PHYS / "0PIP"), "--json", "--out", str(tmp_path), "--no-video"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["recording"] == "0PIP" and out["rows"] == 159
    assert 0 < out["rmse_m"] < out["mean_error_m"] * 2 and out["mean_error_m"] > 0
    # the time-free path error of the shipped model on 0PIP (C MuJoCo, deterministic): a fit quality,
    # not rounding: the bound sits 10 % above the measured figure, so a worse model or replay fails
    assert 0.001 < out["path_rmse_m"] < 1.1 * FITTED_MM["0PIP"] * 1e-3
    # the band of the shipped distribution: the fraction of measured points inside, its median half-width
    assert 0.0 <= out["path_band_coverage"] <= 1.0 and out["band_samples"] >= 16
    assert out["path_band_halfwidth_m"] >= 2.4 * out["band_discrepancy_m"]
    assert (tmp_path / "tip_band.png").stat().st_size > 10_000
    assert (tmp_path / "tip_path.png").stat().st_size > 1000
    assert json.loads((tmp_path / "replay.json").read_text())["rmse_m"] == out["rmse_m"]
    # the thesis' MJCF, text output
    assert main([str(PHYS / "0PIP"), "--model", str(REPO / "models" / "finger.xml")]) == 0
    assert "fingertip RMSE" in capsys.readouterr().out
    assert main([str(PHYS / "0PIP"), "--params", str(PARAMS), "--no-band"]) == 0
    assert "time-free path error" in capsys.readouterr().out
    # bad input: a clear error, exit code 2
    assert main([str(tmp_path / "nope")]) == 2
    assert "recording folder not found" in capsys.readouterr().err
    assert main([str(PHYS / "0PIP"), "--params", str(tmp_path / "none.json")]) == 2
    assert "parameter file not found" in capsys.readouterr().err


@needs_data
def test_mjx_batch_matches_c_replay_of_identified_mjcf():
    """What the fit optimised (MJX, apply_params) is what the exported MJCF does (C MuJoCo)."""
    import jax

    from mjx_finger.model.finger import load_model
    from mjx_finger.replay import replay

    p = {k: np.asarray(v) for k, v in params_from_file(PARAMS).items()}
    recs = D.load_recordings(PHYS)
    meta = json.loads(PARAMS.read_text())["meta"]
    n_sub = int(meta["n_sub"])
    problem = Problem()
    batch = make_batch(recs, n_sub, timed=meta.get("force_timing") == "time stamps")
    sim = jax.jit(lambda q: problem.simulate_batch(q, batch))
    tips, _ = sim(p)
    m = load_model(XML)
    for b, (name, rec) in enumerate(recs.items()):
        mjx_rmse = D.tip_rmse_m(np.asarray(tips[b, : rec.n]), rec.tip_xz_m)
        c_rmse = replay(m, rec)["errors"]["rmse_m"]
        # the same model step for step; rounding differences (XLA vs C) grow through stick-slip at the
        # PIP's 0.017 N m friction: measured 1.05e-4 m on 0PIP (fit-time path errors: MJX 9.125, C 9.177 mm)
        assert abs(mjx_rmse - c_rmse) < 3e-4, (name, mjx_rmse, c_rmse)
    # every mechanism option on (the same compiled rollout) at the thesis' values (no joint friction: no
    # stick-slip to amplify rounding): the C replay of the exported model follows (measured on 0PIP:
    # <= 1.5e-8 m apart for each option alone, except the wrap friction, whose stick-slip onsets split
    # MJX and C by up to 0.35 mm; it is off here)
    mech = {**_thesis_inside_bounds(), "sheath_mu": np.array([0.05, 0.1, 0.1]), "fs_pretension_n": np.array([1.0]),
            "stiffness_nm_rad": np.array([0.02, 0.01, 0.005]), "mcp_arm_slope": np.array([-0.3, 0.2]),
            "frame_offset_mm": np.array([3.0, -2.0]), "frame_rot_deg": np.array([2.0]), "frame_scale": np.array([1.03])}
    tips, _ = sim(mech)
    from mjx_finger.model.spec_edit import compile_spec

    m = compile_spec(build_spec(mech, n_sub=n_sub))
    diffs = {name: float(np.abs(np.asarray(tips[b, : rec.n]) - replay(m, rec)["tip_xz_m"]).max())
             for b, (name, rec) in enumerate(recs.items())}
    print("MJX - C with the mechanisms on, max tip difference (m):", diffs)
    # measured 3.9e-5 / 2.1e-9 / 1.9e-5 m (grasp / 0PIP / 0MCP: the sheath friction's stick-slip); the frame's 3 mm offset
    # alone, missing on one side, would be 3e-3 m
    assert max(diffs.values()) < 5e-4, diffs


def _thesis_inside_bounds() -> dict:
    """The thesis' values moved inside the bounds (its 2 ms limit time constant is below them)."""
    from mjx_finger.sysid import freeset as F

    return {k: np.asarray(v) for k, v in F.full_dict(F.thesis_in_box()).items()}


def test_sheath_friction_parameter_and_hook(tmp_path):
    """The tendon-sheath friction: optional in old files, carried by the MJCF, applied per step."""
    import mujoco

    from mjx_finger.model.spec_edit import compile_spec

    old = {k: list(v) for k, v in _thesis_inside_bounds().items() if k != "sheath_mu"}
    p = tmp_path / "old.json"
    p.write_text(json.dumps({"params": old}))
    assert params_from_file(p)["sheath_mu"].tolist() == [0.0, 0.0, 0.0]  # files from before: no friction
    assert sheath_mu_of_model(load_identified_model(p)) is None
    p.write_text(json.dumps({"params": {**old, "sheath_mu": [0.1, 0.2, 0.9]}}))
    with pytest.raises(SysidError, match="sheath_mu .* outside its bounds"):
        params_from_file(p)

    phys = {**_thesis_inside_bounds(), "sheath_mu": np.array([0.1, 0.2, 0.3]),
            "gain": np.array([1.0, 2.0 / 3.0, 1.2]), "offset_n": np.array([0.5, 0.0, -1.0])}
    m = compile_spec(build_spec(phys))
    np.testing.assert_allclose(sheath_mu_of_model(m), [0.1, 0.2, 0.3])
    forces = np.array([[0.0, 2.0, 3.0, 0.5], [0.0, 4.0, 6.0, 10.0]])  # FS, IO, FP, ED
    cell = cell_forces_of_model(m, forces)
    np.testing.assert_allclose(cell, [[2.5, 2.0, -0.4], [4.5, 4.0, 11.0]])
    hook = sheath_hook_c(m, forces)
    np.testing.assert_allclose(hook.fl, [[0.25, 0.4, 0.0], [0.45, 0.8, 3.3]], atol=2e-9)  # mu * max(cell, 0)
    assert hook.fl.min() > 0  # never exactly 0: the friction rows stay (MJX allocates them statically)
    ctrl = hook.tension(1, forces[1], None, None, None)
    np.testing.assert_array_equal(ctrl, forces[1])  # the tension passes through; the friction sits on the tendon
    ids = [m.tendon(t).id for t in CELLS]
    np.testing.assert_allclose(m.tendon_frictionloss[ids], [0.45, 0.8, 3.3])
    assert m.tendon_frictionloss[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_TENDON, "FS")] == 0.0


def test_apply_params_recomputes_invweight0_like_the_compiler():
    """dof/tendon invweight0 (the friction rows' regularisation) follow the edited masses and arms."""
    import jax
    import jax.numpy as jnp

    from mjx_finger.model.spec_edit import compile_spec

    phys = {**_thesis_inside_bounds(), "mass_scale": np.array([1.5, 0.6, 1.9]),
            "arm_scale": np.linspace(0.75, 1.25, len(CROSSINGS)), "com_fraction": np.array([0.4, 0.6, 0.35])}
    problem = Problem()
    # jitted: one compile, not one per operation (the eager version took ~30 s)
    mx = jax.jit(lambda p: apply_params(problem.mx, problem.idx, p))({k: jnp.asarray(v) for k, v in phys.items()})
    m = compile_spec(build_spec(phys))
    np.testing.assert_allclose(np.asarray(mx.dof_invweight0), m.dof_invweight0, rtol=1e-6)
    np.testing.assert_allclose(np.asarray(mx.tendon_invweight0), m.tendon_invweight0, rtol=1e-6)
    assert np.abs(problem.m.tendon_invweight0 - m.tendon_invweight0).max() > 1e-3  # the edit matters


def test_timed_force_rows_sort_each_column_by_its_stamps():
    """--force-times: each force file at its own (sorted) digitised time stamps; the path stays indexed."""
    import pathlib

    forces = np.array([[0.0, 1.0, 10.0, 5.0], [0.0, 2.0, 20.0, 6.0], [0.0, 3.0, 30.0, 7.0]])
    stamps = {"IO": np.array([0.5, 0.4, 3.0]), "FP": np.array([1.0, 2.0, 3.0]), "ED": np.array([2.0, 2.0, 1.0])}
    rec = D.Recording(name="x", folder=pathlib.Path("."), forces_n=forces, tip_xz_m=np.zeros((3, 2)),
                      force_time_s=stamps)
    t, f = timed_force_rows(rec)
    np.testing.assert_allclose(t[:, 0], rec.time_s)  # FS: no file, index times
    np.testing.assert_allclose(t[:, 1], [0.4, 0.5, 3.0], atol=1e-8)
    np.testing.assert_allclose(f[:, 1], [2.0, 1.0, 3.0])
    np.testing.assert_allclose(f[:, 3], [7.0, 5.0, 6.0])  # sorted by time, ties kept in file order
    assert np.all(np.diff(t, axis=0) > 0)
    g = np.asarray(substep_forces(f, rec.dt_s, 1, 4, linear=True, t_rows=t))
    # steps at t = 0, 1.25, 2.5, 3.75 s; FP interpolated on its stamps 1, 2, 3 s
    np.testing.assert_allclose(g[:, 2], [10.0, 12.5, 25.0, 30.0])
    batch = make_batch([rec], 1, timed=True)
    np.testing.assert_allclose(batch.t_rows[0], t)
    assert make_batch([rec], 1).t_rows is None
