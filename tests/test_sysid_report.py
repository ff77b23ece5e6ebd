"""The identification report (``python -m mjx_finger.sysid``): any recording names, C-replay scores, the band."""

import json

import numpy as np
import pytest

from conftest import JAX_CACHE_DIR, SHARED
from mjx_finger.real import recordings as D

PHYS = SHARED / "physical"
needs_data = pytest.mark.skipif(not (PHYS / "grasp").is_dir(), reason="../shared/physical not present")
N_ROWS = 40
"""Data rows kept of each copied recording: a short rollout, the same compile."""


def _copy_recording(src_name: str, dst_root, dst_name: str, n_rows: int) -> None:
    """``PHYS/<src_name>`` -> ``dst_root/<dst_name>/<dst_name>_*.csv``: the dummy row + the first ``n_rows``."""
    dst = dst_root / dst_name
    dst.mkdir(parents=True)
    for suffix in D.RECORDING_FILES:
        lines = (PHYS / src_name / f"{src_name}{suffix}").read_text().splitlines()
        (dst / f"{dst_name}{suffix}").write_text("\n".join(lines[: n_rows + 1]) + "\n")


def test_discover_recordings_errors(tmp_path):
    (tmp_path / "IPJ_coupling").mkdir()
    (tmp_path / "IPJ_coupling" / "ipj_coupling.csv").write_text("0,0\n")
    with pytest.raises(D.DataError, match=r"no recording folder found.*<name>_ED\.csv.*<name>_xz\.csv"):
        D.discover_recordings(tmp_path)
    (tmp_path / "half").mkdir()
    (tmp_path / "half" / "half_ED.csv").write_text("0.,0.\n")
    with pytest.raises(D.DataError, match=r"incomplete recording folder.*half_FP\.csv"):
        D.discover_recordings(tmp_path)
    with pytest.raises(D.DataError, match="data folder not found"):
        D.discover_recordings(tmp_path / "nowhere")


def test_report_cli_refuses_a_folder_without_recordings(tmp_path, capsys):
    from mjx_finger.sysid.cli import main  # python -m mjx_finger.sysid --report

    assert main(["--report", "--data", str(tmp_path), "--out", str(tmp_path / "out"), "--cache-dir", ""]) == 2
    err = capsys.readouterr().err
    assert "no recording folder found" in err and str(tmp_path) in err
    assert not (tmp_path / "out" / "report.md").exists()


@needs_data
def test_report_on_renamed_recordings(tmp_path, capsys):
    """Two real recordings under new names, no IPJ folder, the 2-value set, 2 LM iterations: the report
    names both recordings and every parameter, draws non-trivial PNGs, and its path errors are the
    C replay of the files it wrote."""
    from mjx_finger.real.identified import load_identified_model
    from mjx_finger.replay import replay
    from mjx_finger.sysid import freeset as F
    from mjx_finger.sysid.report import main

    data, out = tmp_path / "data", tmp_path / "out"
    _copy_recording("grasp", data, "alpha_run", N_ROWS)
    _copy_recording("0PIP", data, "beta-2", N_ROWS)
    assert D.discover_recordings(data) == ["alpha_run", "beta-2"]
    assert main(["--data", str(data), "--out", str(out), "--free-set", "a_shared_joint", "--mechanisms", "",
                 "--iters", "2", "--loo-iters", "1", "--band-samples", "4", "--band-refits", "3",
                 "--cache-dir", JAX_CACHE_DIR]) == 0
    printed = capsys.readouterr().out
    assert "fit on all" in printed and "fit without alpha_run" in printed and "fit without beta-2" in printed

    md = (out / "report.md").read_text()
    rep = json.loads((out / "report.json").read_text())
    labels = F.CANDIDATES["a_shared_joint"].labels()
    assert rep["recordings"] == ["alpha_run", "beta-2"] and rep["ipj"] is False and rep["loo"] is True
    assert {"commit", "dirty", "machine", "versions"} <= set(rep["provenance"])  # how the file was made
    for name in rep["recordings"]:
        assert f"| {name} |" in md
    for label in labels:
        assert f"| {label} |" in md
    # the band: the parameter file is a distribution, the report names its coverage per recording
    from mjx_finger.real.identified import distribution_from_file

    dist = distribution_from_file(out / "identified_params.json")
    assert len(dist["samples"]) == 4 and dist["discrepancy_m"] > 0
    assert dist["kind"].startswith("parametric bootstrap") and len(rep["band"]["refit_values"]) == 3
    assert "95 % bootstrap" in md
    for name in rep["recordings"]:
        assert 0.0 <= rep["band"]["coverage"][name] <= 1.0
        assert rep["band"]["halfwidth_m"][name] >= 2.4 * dist["discrepancy_m"]
    for png in ["loss.png"] + [f"path_{n}.png" for n in rep["recordings"]] + [f"band_{n}.png" for n in rep["recordings"]]:
        assert (out / png).stat().st_size > 10_000, png  # a drawn figure, not an empty canvas
        assert f"]({png})" in md

    recs = D.load_recordings(data, rep["recordings"])
    m_fit = load_identified_model(out / "identified_params.json")
    for name, rec in recs.items():
        fitted = rep["path_rmse_m"]["fitted"][name]
        held = rep["path_rmse_m"]["held_out"][name]
        assert np.isfinite(fitted) and np.isfinite(held) and fitted > 0
        assert replay(m_fit, rec)["errors"]["path_rmse_m"] == pytest.approx(fitted, abs=1e-9)
        m_fold = load_identified_model(out / f"loo_{name}" / "identified_params.json")
        assert replay(m_fold, rec)["errors"]["path_rmse_m"] == pytest.approx(held, abs=1e-9)
    assert [p["label"] for p in rep["parameters"]] == labels
    for p in rep["parameters"]:
        assert p["lo95"] <= p["value"] <= p["hi95"] and p["bounds"][0] <= p["value"] <= p["bounds"][1]
        assert p["boot_lo95"] <= p["value"] <= p["boot_hi95"] and p["boot_rmse"] > 0
    assert set(rep["loss_history"]) == {"fit on all", "held out alpha_run", "held out beta-2"}
    assert all(len(h) >= 1 for h in rep["loss_history"].values())
