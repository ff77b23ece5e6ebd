"""Mechanism options, the autocorrelation-aware intervals, the selection rule and the prediction band."""

import numpy as np
import pytest

from conftest import SHARED
from mjx_finger.real import recordings as D
from mjx_finger.real.identified import CROSSINGS, SysidError, load_identified_model, thesis_values
from mjx_finger.sysid import freeset as F

PHYS = SHARED / "physical"
needs_data = pytest.mark.skipif(not (PHYS / "grasp").is_dir(), reason="../shared/physical not present")


def test_model_free_sets_and_bad_options():
    from mjx_finger.sysid.mechanisms import BASE, MECHANISMS, model_free_set, parse_options

    assert model_free_set(()).size == BASE.size == 6
    sizes = {o: model_free_set((o,)).size - 6 for o in MECHANISMS}
    assert sizes == {"sheath": 3, "wrap": 1, "fs": 1, "stiffness": 3, "mcp_arm": 2, "frame": 4,
                     "cells": 3, "gains": 3, "mcp_arms": 3}
    arms = model_free_set(("mcp_arms",)).groups[-3:]  # the MCP crossings of IO, FP, ED
    assert [CROSSINGS[g[1][0]] for g in arms] == [("IO", "MCP"), ("FP", "MCP"), ("ED", "MCP")]
    assert parse_options("base") == () and parse_options("frame+stiffness") == ("frame", "stiffness")
    with pytest.raises(SysidError, match="unknown mechanism"):
        parse_options("stiffness+magic")
    # every mechanism is off at its thesis value: a file without the new parameters loads as before
    thesis = thesis_values()
    assert all(not np.any(thesis[k]) for k in ("sheath_wrap_mu", "fs_pretension_n", "stiffness_nm_rad",
                                                "mcp_arm_slope", "frame_offset_mm", "frame_rot_deg"))
    assert thesis["frame_scale"].tolist() == [1.0]
    assert not np.any(thesis["offset_n"]) and np.all(thesis["gain"] == 1.0) and np.all(thesis["arm_scale"] == 1.0)


def test_capture_frame_maps_points():
    from mjx_finger.real.identified import capture_frame

    tip = np.array([[0.1, 0.0], [0.0, -0.05]])
    out = capture_frame(tip, [2.0, -1.0], 90.0, 1.1)
    np.testing.assert_allclose(out, [[0.002, 0.11 - 0.001], [0.055 + 0.002, -0.001]], atol=1e-12)


def test_ar1_sandwich_intervals_cover_under_autocorrelated_noise_where_plain_ones_do_not():
    """A linear model with AR(1) noise (rho 0.9, 80 samples): per parameter, the plain s^2 (J^T J)^-1
    intervals cover far less than 95 %, the Newey-West sandwich more but not enough, the AR(1)
    sandwich with its Student-t quantile near 95 % (measured at seed 0: 0.33 / 0.51 / 0.90)."""
    from mjx_finger.sysid.bootstrap import ar1_noise
    from mjx_finger.sysid.uncertainty import Z_95, ar1_covariance, hac_covariance

    rng = np.random.default_rng(0)
    n, reps = 80, 80
    t = np.linspace(0, 1, n)
    j = np.stack([np.ones(n), t, np.sin(3 * t)], 1)
    beta = np.array([0.5, -1.0, 2.0])
    cover = {"plain": 0.0, "hac": 0.0, "ar1": 0.0}
    series = [np.arange(n).reshape(n, 1)]
    for _ in range(reps):
        y = j @ beta + ar1_noise(rng, n, 0.1, 0.9)[:, 0]
        b, *_ = np.linalg.lstsq(j, y, rcond=None)
        r = y - j @ b
        ar1, info = ar1_covariance(j, r, series)
        assert 0.5 < info["series"][0]["rho"] < 1.0
        for k, c, q in (("plain", (r @ r) / (n - 3) * np.linalg.inv(j.T @ j), Z_95),
                        ("hac", hac_covariance(j, r, series)[0], Z_95), ("ar1", ar1, info["t95"])):
            cover[k] += np.mean(np.abs(b - beta) <= q * np.sqrt(np.diag(c))) / reps
    assert cover["plain"] < 0.45 and cover["hac"] < 0.7 and cover["ar1"] > 0.86, cover


def test_selection_rule_is_parsimonious_and_refuses_trades():
    from mjx_finger.sysid.selection import select

    def e(model, n, held):
        return {"model": model, "n_free": n, "held_out_m": dict(zip(("a", "b", "c"), held))}

    entries = [e("base", 6, (0.020, 0.014, 0.066)), e("base+small", 9, (0.010, 0.010, 0.064)),
               e("base+big", 15, (0.0095, 0.0099, 0.063)),  # 1 mm better: not worth 6 more values
               e("base+trade", 8, (0.005, 0.005, 0.090))]  # buys grasp with 0MCP: not admissible
    s = select(entries)
    assert s["model"] == "base+small" and s["best"] == "base+big" and "base+trade" not in s["admissible"]
    assert select([e("base", 6, (0.02, 0.01, 0.06))])["model"] == "base"
    with pytest.raises(SysidError, match="reference model"):
        select(entries[1:])


@needs_data
def test_band_counts_points_inside():
    """The band: a measured path equal to the mean prediction is inside it; one 30 mm away is
    outside a band of ~2.4 mm half-width and inside one of ~49 mm."""
    from mjx_finger.replay import RADIAL_95, band, replay

    m = load_identified_model()
    rec = D.load_recording(PHYS / "0PIP")
    mean = replay(m, rec)["tip_xz_m"]
    same = D.Recording(name="x", folder=None, forces_n=rec.forces_n, tip_xz_m=mean, force_time_s={}, n_clipped=0)
    b = band([m, m], same, mean, 0.001)
    assert b["path_band_coverage"] == 1.0 and b["path_band_halfwidth_m"] == pytest.approx(RADIAL_95 * 0.001)
    far = D.Recording(name="x", folder=None, forces_n=rec.forces_n, tip_xz_m=mean + [0.0, 0.03], force_time_s={},
                      n_clipped=0)
    assert band([m, m], far, mean, 0.001)["path_band_coverage"] < 0.05
    assert band([m, m], far, mean, 0.02)["path_band_coverage"] > 0.95


def test_the_bootstrap_interval_is_the_bias_corrected_centre_plus_minus_t_times_the_refits_spread():
    from scipy.stats import t as student_t

    from mjx_finger.sysid.bootstrap import interval_from_refits

    x = np.array([1.0, 5.0])
    refits = np.array([[1.2, 5.0], [1.4, 4.0], [1.0, 6.0], [1.2, 5.0]])  # mean (1.2, 5.0)
    iv = interval_from_refits(x, refits)
    np.testing.assert_allclose(iv["centre"], [0.8, 5.0])  # 2 x - mean: the refits' bias removed
    np.testing.assert_allclose(iv["std"], refits.std(axis=0, ddof=1))
    assert iv["quantile"] == pytest.approx(student_t.ppf(0.975, 3))
    np.testing.assert_allclose(iv["hi"] - iv["lo"], 2 * iv["quantile"] * iv["std"])
    with pytest.raises(ValueError, match="at least 2 refits"):
        interval_from_refits(x, refits[:1])


def test_the_rmse_bootstrap_interval_counts_the_refits_bias_as_error():
    from scipy.stats import t as student_t

    from mjx_finger.sysid.bootstrap import rmse_interval_from_refits

    x = np.array([1.0, 5.0])
    refits = np.array([[1.2, 5.0], [1.4, 4.0], [1.0, 6.0], [1.2, 5.0]])  # mean (1.2, 5.0)
    iv = rmse_interval_from_refits(x, refits)
    np.testing.assert_allclose(iv["centre"], x)
    np.testing.assert_allclose(iv["bias"], [0.2, 0.0], atol=1e-15)
    std = refits.std(axis=0, ddof=1)
    np.testing.assert_allclose(iv["rmse"], np.sqrt(std ** 2 + [0.04, 0.0]))
    np.testing.assert_allclose(iv["hi"] - x, student_t.ppf(0.975, 3) * iv["rmse"])
    np.testing.assert_allclose(x - iv["lo"], iv["hi"] - x)
    with pytest.raises(ValueError, match="at least 2 refits"):
        rmse_interval_from_refits(x, refits[:1])


def test_the_band_covariance_from_refits_has_the_rmse_intervals_as_its_marginals():
    from mjx_finger.sysid.bootstrap import rmse_covariance_from_refits, rmse_interval_from_refits

    x = np.array([1.0, 5.0])
    refits = np.array([[1.2, 5.0], [1.4, 4.0], [1.0, 6.0], [1.2, 5.0]])
    c = rmse_covariance_from_refits(x, refits)
    np.testing.assert_allclose(np.sqrt(np.diag(c)), rmse_interval_from_refits(x, refits)["rmse"])
    d = refits - refits.mean(axis=0)
    assert c[0, 1] == pytest.approx((d[:, 0] @ d[:, 1]) / 3)  # the refits' correlation kept (no bias on value 2)
    np.testing.assert_allclose(c, c.T)


def test_the_calibration_command_refuses_a_one_refit_bootstrap(capsys):
    from mjx_finger.sysid.study import main

    with pytest.raises(SystemExit):
        main(["calibrate", "--data", "x", "--out", "y", "--bootstrap", "1"])
    assert "--bootstrap must be 0 or >= 2" in capsys.readouterr().err
