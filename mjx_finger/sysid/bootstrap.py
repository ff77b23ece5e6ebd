"""Parametric-bootstrap intervals of a fit: refits on recordings simulated from the fit itself.

The Jacobian intervals (:mod:`mjx_finger.sysid.uncertainty`) linearise the model at the
optimum.  At the real residuals' level the fit is not linear: the estimates are biased by up to
about one standard deviation and spread two to three times wider than the sandwich says.  A
parametric bootstrap sees both, at the price of refits:

1. simulate the fitted model's paths (:func:`synthetic_reference`: in the recordings' order,
   sorted by x) and add AR(1) noise whose refits leave residuals shaped like the fit's
   (:func:`matched_noise`: the residuals show about half the noise behind them, so noise of
   their own level would make the refits' spread too narrow);
2. refit each of ``n`` such recordings from the fit, with the same LM configuration;
3. the interval of each value, two ways: the bias-corrected centre ``2 x - mean(x*)`` plus or
   minus Student's ``t(0.975, n - 1)`` times the refits' standard deviation
   (:func:`interval_from_refits`), or the fit plus or minus ``t(0.975, n - 1)`` times the refits'
   root-mean-square error about it, bias included (:func:`rmse_interval_from_refits`), whose
   covariance (:func:`rmse_covariance_from_refits`) the identification's prediction band draws from.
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


def matched_noise(compiled: Compiled, fs: F.FreeSet, cfg: LMConfig, fit: dict, clean: np.ndarray, rng,
                  rounds: int = 3) -> dict:
    """Per recording: ``(sigma_m, rho)`` of the AR(1) noise whose refit leaves residuals shaped like
    ``fit``'s (:func:`residual_shape`).

    The residuals show less than the noise behind them: the time-free path error sees only the
    noise across the path, and the fit absorbs the slow part of it.  So the generator starts at
    the residuals' shape and, ``rounds`` times, refits one synthetic recording from ``fit`` and
    scales each recording's ``sigma`` by observed / refitted residual level and moves its ``rho``
    by their difference."""
    target = residual_shape(compiled, fit["full"])
    gen = dict(target)
    for _ in range(rounds):
        c = compiled.with_reference(synthetic_reference(compiled, clean, gen, rng))
        seen = residual_shape(c, fit_lm(c, fs, cfg, log=lambda *_: None, start_full=fit["full"])["full"])
        gen = {name: (sigma * target[name][0] / max(seen[name][0], 1e-12),
                      float(np.clip(rho + target[name][1] - seen[name][1], 0.0, 0.995)))
               for name, (sigma, rho) in gen.items()}
    return gen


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


def path_simulator(problem, compiled: Compiled):
    """``simulate(full) -> [B, Nmax, 2]`` (jitted): the fingertip paths of ``compiled``'s batch under
    ``problem`` (a :class:`~mjx_finger.sysid.mjx_model.Problem`) at a full vector, as :func:`refits` takes."""
    import jax

    return jax.jit(lambda v: problem.simulate_batch(F.full_dict(v), compiled.batch)[0])


def refits(compiled: Compiled, fs: F.FreeSet, cfg: LMConfig, fit: dict, simulate, n: int, rng,
           progress_fn=None) -> tuple[np.ndarray, dict]:
    """``(x [n, fs.size], noise)``: the free values refitted on ``n`` recordings simulated from
    ``fit`` (a :func:`~mjx_finger.sysid.lm.fit_lm` result on ``compiled``) with the noise of
    :func:`matched_noise` (returned: ``{recording: (sigma_m, rho)}``); ``simulate(full) ->
    [B, Nmax, 2]`` the model's paths.  ``progress_fn(done, n)``, if given, after each refit."""
    clean = np.asarray(simulate(fit["full"]))
    shape = matched_noise(compiled, fs, cfg, fit, clean, rng)
    out = np.empty((n, fs.size))
    for k in range(n):
        c = compiled.with_reference(synthetic_reference(compiled, clean, shape, rng))
        out[k] = fit_lm(c, fs, cfg, log=lambda *_: None, start_full=fit["full"])["x"]
        if progress_fn is not None:
            progress_fn(k + 1, n)
    return out, shape


def interval_from_refits(x: np.ndarray, x_refits: np.ndarray, level: float = 0.95) -> dict:
    """``{centre, std, quantile, lo, hi}`` (each ``[n_free]`` but the quantile): the bias-corrected
    bootstrap interval of the fitted values ``x [n_free]`` from ``x_refits [B, n_free]``."""
    x, xs, q = _refit_arrays(x, x_refits, level)
    centre = 2.0 * x - xs.mean(axis=0)
    std = xs.std(axis=0, ddof=1)
    return {"centre": centre, "std": std, "quantile": q, "lo": centre - q * std, "hi": centre + q * std}


def rmse_interval_from_refits(x: np.ndarray, x_refits: np.ndarray, level: float = 0.95) -> dict:
    """``{centre, std, bias, rmse, quantile, lo, hi}``: the interval of the fitted values ``x``
    from the refits' estimate of the estimator's root-mean-square error: centred on ``x``, half-width
    ``t(0.975, B - 1) sqrt(std^2 + bias^2)`` with ``bias = mean(x*) - x``.

    Where the bias correction's own error is as large as the bias (a nonlinear fit whose bias
    changes across the parameters' range), moving the centre by it does not help; counting the
    bias as error does."""
    x, xs, q = _refit_arrays(x, x_refits, level)
    rmse = np.sqrt(np.diag(rmse_covariance_from_refits(x, xs)))
    return {"centre": x, "std": xs.std(axis=0, ddof=1), "bias": xs.mean(axis=0) - x, "rmse": rmse, "quantile": q,
            "lo": x - q * rmse, "hi": x + q * rmse}


def rmse_covariance_from_refits(x: np.ndarray, x_refits: np.ndarray) -> np.ndarray:
    """``[n_free, n_free]``: the refits' covariance about the fit ``x``, ``cov(x*) + b b^T`` with
    ``b = mean(x*) - x`` (``cov`` with ``B - 1`` in the denominator): its diagonal is the square of
    :func:`rmse_interval_from_refits`'s ``rmse``, so draws from ``N(x, (t / 1.96)^2 C)`` have its
    intervals as their 95 % marginals, with the refits' correlations between the values."""
    x, xs, _ = _refit_arrays(x, x_refits, 0.95)
    bias = xs.mean(axis=0) - x
    return np.atleast_2d(np.cov(xs, rowvar=False, ddof=1)) + np.outer(bias, bias)


def _refit_arrays(x, x_refits, level: float):
    x = np.asarray(x, dtype=np.float64)
    xs = np.asarray(x_refits, dtype=np.float64)
    if xs.shape[0] < 2:
        raise ValueError(f"a bootstrap interval needs at least 2 refits, got {xs.shape[0]}")
    return x, xs, float(student_t.ppf(0.5 + level / 2, xs.shape[0] - 1))
