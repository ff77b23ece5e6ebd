"""Parametric-bootstrap intervals of a fit: refits on recordings simulated from the fit itself.

The Jacobian intervals (:mod:`mjx_finger.sysid.uncertainty`) linearise the model at the
optimum.  At the real residuals' level the fit is not linear: the estimates are biased by up to
about one standard deviation and spread two to three times wider than the sandwich says.  A
parametric bootstrap sees both, at the price of refits:

1. simulate the fitted model's paths (:func:`synthetic_reference`: in the recordings' order,
   sorted by x) and add AR(1) noise with each recording's error level and lag-1
   autocorrelation as the AR(1) sandwich estimates them (:func:`error_shape`: the residuals'
   level and correlation, corrected for what the fit itself absorbed; the fitted residuals
   alone would make the refits' noise too weak and too short-lived);
2. refit each of ``n`` such recordings from the fit, with the same LM configuration;
3. the interval of each value: the bias-corrected centre ``2 x - mean(x*)`` plus or minus
   Student's ``t(0.975, n - 1)`` times the refits' standard deviation (:func:`interval_from_refits`).
"""

from __future__ import annotations

import numpy as np
from scipy.stats import t as student_t

from mjx_finger.sysid import freeset as F
from mjx_finger.sysid.lm import Compiled, LMConfig, fit_lm
from mjx_finger.sysid.uncertainty import lag1_autocorrelation


def residual_shape(compiled: Compiled, full: np.ndarray) -> dict:
    """Per recording: ``(sigma_m, rho1)`` of the measured points' residuals at ``full`` (per
    coordinate RMS and lag-1 autocorrelation along the measured rows)."""
    r = np.asarray(compiled.residual(full))
    per = compiled.batch.tip_ref.shape[1] * 2
    out = {}
    for b, name in enumerate(compiled.rec_names):
        n_b = int(compiled.batch.n_rows[b])
        # the unit-weight residual rows carry sqrt(1 / (2 n_b)); undone here: metres
        rv = r[b * per: b * per + 2 * n_b].reshape(n_b, 2) * np.sqrt(2 * n_b)
        out[name] = (float(np.sqrt(np.mean(rv ** 2))), lag1_autocorrelation(rv))
    return out


def error_shape(compiled: Compiled, fit: dict, ar1_info: dict) -> dict:
    """Per recording: ``(sigma_m, rho)`` of the errors behind ``fit``'s residuals, from the AR(1)
    sandwich's estimate (``ar1_info``: :func:`mjx_finger.sysid.uncertainty.ar1_covariance`'s info on
    ``compiled.series()``): the measured residual level (:func:`residual_shape`) times that
    series' ``sigma`` over its residuals' RMS, and its corrected ``rho``."""
    measured = residual_shape(compiled, fit["full"])
    series = compiled.series()  # recording b's first path half is series b
    r = np.asarray(fit["residual"], dtype=np.float64)
    out = {}
    for b, name in enumerate(compiled.rec_names):
        info = ar1_info["series"][b]
        rms = float(np.sqrt(np.mean(r[series[b]] ** 2)))
        factor = info["sigma"] / rms if rms > 0 else 1.0
        out[name] = (measured[name][0] * factor, float(info["rho"]))
    return out


def ar1_noise(rng, n: int, sigma: float, rho: float) -> np.ndarray:
    """``[n, 2]`` stationary AR(1) noise, standard deviation ``sigma`` per coordinate."""
    e = rng.standard_normal((n, 2)) * sigma * np.sqrt(1 - rho ** 2)
    x = np.zeros((n, 2))
    x[0] = rng.standard_normal(2) * sigma
    for t in range(1, n):
        x[t] = rho * x[t - 1] + e[t]
    return x


def synthetic_reference(compiled: Compiled, clean: np.ndarray, shape: dict, rng, noise_scale: float = 1.0) -> np.ndarray:
    """Measured paths ``[B, Nmax, 2]`` (m): the simulated paths ``clean [B, Nmax, 2]`` of each
    recording, in the measured order (sorted by x, as the recordings), plus AR(1) noise of
    ``shape`` (:func:`residual_shape`) times ``noise_scale``."""
    ref = np.array(compiled.batch.tip_ref)
    for b, name in enumerate(compiled.rec_names):
        n_b = int(compiled.batch.n_rows[b])
        sigma, rho = shape[name]
        path = clean[b, :n_b]
        order = np.argsort(path[:, 0])
        ref[b, :n_b] = path[order] + ar1_noise(rng, n_b, noise_scale * sigma, rho)
    return ref


def refits(compiled: Compiled, fs: F.FreeSet, cfg: LMConfig, fit: dict, shape: dict, simulate, n: int,
           rng) -> np.ndarray:
    """``[n, fs.size]`` free values refitted on ``n`` recordings simulated from ``fit`` (a
    :func:`~mjx_finger.sysid.lm.fit_lm` result on ``compiled``) with noise of ``shape``
    (:func:`error_shape`); ``simulate(full) -> [B, Nmax, 2]`` the model's paths."""
    clean = np.asarray(simulate(fit["full"]))
    out = np.empty((n, fs.size))
    for k in range(n):
        c = compiled.with_reference(synthetic_reference(compiled, clean, shape, rng))
        out[k] = fit_lm(c, fs, cfg, log=lambda *_: None, start_full=fit["full"])["x"]
    return out


def interval_from_refits(x: np.ndarray, x_refits: np.ndarray, level: float = 0.95) -> dict:
    """``{centre, std, quantile, lo, hi}`` (each ``[n_free]`` but the quantile): the bias-corrected
    bootstrap interval of the fitted values ``x [n_free]`` from ``x_refits [B, n_free]``."""
    x = np.asarray(x, dtype=np.float64)
    xs = np.asarray(x_refits, dtype=np.float64)
    b = xs.shape[0]
    if b < 2:
        raise ValueError(f"a bootstrap interval needs at least 2 refits, got {b}")
    centre = 2.0 * x - xs.mean(axis=0)
    std = xs.std(axis=0, ddof=1)
    q = float(student_t.ppf(0.5 + level / 2, b - 1))
    return {"centre": centre, "std": std, "quantile": q, "lo": centre - q * std, "hi": centre + q * std}
