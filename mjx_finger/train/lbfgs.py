"""L-BFGS driven from Python around one compiled value-and-gradient function.

``optax.lbfgs`` runs its line search inside the jitted update, so the update holds
the MJX gradient more than once (the step's own value and gradient, and the line
search's trial evaluations in a ``while_loop``): XLA compiles and loads every copy.
For the grasp that was ~110 s of a cold start against ~33 s for one
``jit(value_and_grad(loss))`` (2-core CPU).  Here the direction (the two-loop
recursion over at most ``memory_size`` pairs) and the line search run on the host
in numpy, on the flattened parameters (tens to hundreds of numbers), and every
trial point costs one call of the compiled ``value_and_grad``; the accepted trial's
gradient is the next step's, so a step whose first trial is accepted costs one call.

State (a dict of numpy arrays and Python numbers, picklable for checkpoints):
``s``/``y`` ``[m, n]`` the parameter and gradient differences of the last ``size``
accepted steps (oldest first), ``value``/``grad`` the loss and gradient at the
current parameters (``None`` until evaluated), ``evals`` calls made so far.
"""

from __future__ import annotations

import dataclasses
import math

import jax
import jax.numpy as jnp
import numpy as np
from jax.flatten_util import ravel_pytree

C1 = 1e-4
"""Sufficient-decrease (Armijo) constant."""
C2 = 0.9
"""Curvature constant of the strong Wolfe conditions (the usual quasi-Newton value)."""
BACKTRACK_FACTOR = 0.8
"""Step shrink per trial of the backtracking search (optax's default)."""


@dataclasses.dataclass(frozen=True)
class HostLBFGS:
    """optax's L-BFGS (``optax.lbfgs``: memory, first-step scaling, zoom line search)
    with the line search on the host, evaluated by ``value_and_grad(params) -> (loss,
    grads)``; or Armijo backtracking.  Two safeguards optax lacks: a curvature pair
    with ``s . y <= 0`` (only after a line search that ended without the Wolfe
    conditions) is not stored, and a direction that is not a descent direction
    restarts from the scaled gradient.

    Attributes:
      memory_size: curvature pairs kept.
      linesearch: "zoom" (strong Wolfe, c1 1e-4, c2 0.9) or "backtracking" (Armijo).
      max_linesearch_steps: most trial evaluations per step.
    """

    memory_size: int = 20
    linesearch: str = "zoom"
    max_linesearch_steps: int = 20

    def __post_init__(self):
        if self.linesearch not in ("zoom", "backtracking"):
            raise ValueError(f"unknown linesearch {self.linesearch!r}; choose zoom or backtracking")
        if self.memory_size < 1 or self.max_linesearch_steps < 1:
            raise ValueError("memory_size and max_linesearch_steps must be >= 1")

    def init(self, params) -> dict:
        n = ravel_pytree(params)[0].size
        return {"s": np.zeros((self.memory_size, n)), "y": np.zeros((self.memory_size, n)), "size": 0,
                "value": None, "grad": None, "evals": 0}

    def step(self, value_and_grad, params, state: dict):
        """One L-BFGS step from ``params``.

        Returns ``(new_params, new_state, loss, grad_norm)``: ``loss`` and ``grad_norm``
        are at ``params`` (before the step), as an optax update reports them.  A
        non-finite loss or gradient at ``params`` returns them unchanged with that loss.
        """
        x0, unravel = ravel_pytree(params)
        dtype = x0.dtype
        x0 = np.asarray(x0, dtype=np.float64)
        state = {k: (np.array(v, dtype=np.float64) if k in ("s", "y", "grad") and v is not None else v)
                 for k, v in state.items()}
        state["size"] = int(state["size"])
        evals = [0]

        def evaluate(x):
            evals[0] += 1
            loss, grads = value_and_grad(unravel(jnp.asarray(x, dtype=dtype)))
            return float(loss), np.asarray(ravel_pytree(grads)[0], dtype=np.float64)

        def settle(value, grad):
            """The state at the step's end point: its loss and gradient, the calls counted."""
            state.update(value=value, grad=grad, evals=int(state["evals"]) + evals[0])
            return state

        if state["value"] is None or state["grad"] is None:
            f0, g0 = evaluate(x0)
        else:
            f0, g0 = float(state["value"]), state["grad"]
        gnorm = float(np.linalg.norm(g0))
        if not (math.isfinite(f0) and math.isfinite(gnorm)):
            return params, settle(None, None), f0, gnorm
        if gnorm == 0.0:  # a stationary point: nothing to do
            return params, settle(f0, g0), f0, gnorm

        d = self.direction(state, g0)
        slope = -float(g0 @ d)
        if not slope < 0:  # not a descent direction: forget the curvature pairs
            state["size"], d = 0, self.direction({"size": 0}, g0)
            slope = -float(g0 @ d)
        search = zoom if self.linesearch == "zoom" else backtracking
        alpha, f1, g1 = search(lambda a: _along(evaluate, x0, d, a), f0, slope, self.max_linesearch_steps, g0=g0)
        if alpha == 0.0:  # no finite trial: stay
            return params, settle(f0, g0), f0, gnorm
        x1 = x0 - alpha * d
        self._remember(state, x1 - x0, g1 - g0)
        return unravel(jnp.asarray(x1, dtype=dtype)), settle(f1, g1), f0, gnorm

    def direction(self, state: dict, g: np.ndarray) -> np.ndarray:
        """``H g`` by the two-loop recursion; with no pairs, ``g`` scaled to norm <= 1
        (optax's first step: a unit trust region)."""
        k = int(state["size"])
        if k == 0:
            return g * min(1.0, 1.0 / max(float(np.linalg.norm(g)), 1e-300))
        s, y = state["s"][:k], state["y"][:k]
        rho = 1.0 / np.einsum("ij,ij->i", s, y)
        q, a = g.copy(), np.zeros(k)
        for i in range(k - 1, -1, -1):
            a[i] = rho[i] * (s[i] @ q)
            q -= a[i] * y[i]
        r = q * ((s[-1] @ y[-1]) / (y[-1] @ y[-1]))
        for i in range(k):
            r += s[i] * (a[i] - rho[i] * (y[i] @ r))
        return r

    def _remember(self, state: dict, s: np.ndarray, y: np.ndarray) -> None:
        if not s @ y > 1e-12 * np.linalg.norm(s) * np.linalg.norm(y):
            return  # no positive curvature (a search that ended without the Wolfe conditions): keep the old pairs
        k = state["size"]
        if k == self.memory_size:
            state["s"][:-1], state["y"][:-1] = state["s"][1:].copy(), state["y"][1:].copy()
            k -= 1
        state["s"][k], state["y"][k], state["size"] = s, y, k + 1


def zoom(phi, f0: float, slope0: float, max_evals: int, g0=None):
    """optax's zoom line search (``optax.scale_by_zoom_linesearch``, defaults), on the host.

    Nocedal & Wright's Alg. 3.5 (bracketing by doubling from 1) and 3.6 (zoom by
    scipy-style cubic, then quadratic interpolation, then bisection), with sufficient
    decrease by Armijo or Hager and Zhang's approximate criterion (:func:`_errors`)
    and the strong curvature condition; the same decisions as optax's, step for step
    (``tests/test_lbfgs.py`` checks the iterates against ``optax.lbfgs``).  Why not
    any other valid Wolfe search: on the thesis CTRNN's rough landscape one (Hermite
    cubic, no interval threshold) ended the 30-step grasp at 19.4 mm instead of 4-5 mm.

    Args:
      phi: ``phi(alpha) -> (f, slope, g)``: the loss at the trial point, its
        derivative along the search line, and the full gradient there.
      f0, slope0: the loss and the (negative) slope at ``alpha = 0``; ``g0`` the
        gradient there.
      max_evals: most calls of ``phi``.

    Returns ``(alpha, f, g)``: the first trial meeting both conditions; when the budget
    runs out (or the bracket is below ``INTERVAL_THRESHOLD`` with a decreasing trial
    in hand), the "safe" trial (sufficient decrease, the lowest loss), else, as optax,
    the last trial, or ``(0, f0, g0)`` when that one was not finite.
    """
    safe = (0.0, f0, g0)
    prev = (0.0, f0, slope0)
    low = high = cref = None
    found = False
    for it in range(max_evals):
        if not found:  # Alg. 3.5: bracket the step
            alpha = 1.0 if it == 0 else INCREASE_FACTOR * prev[0]
            f, s, g = phi(alpha)
            dec, err = _errors(alpha, f, s, f0, slope0)
            if dec <= 0:
                safe = (alpha, f, g)
            set_high = dec > 0 or (f >= prev[1] and it > 0)
            set_low = s >= 0 and not set_high
            if set_low:
                low, high = (alpha, f, s), prev
            else:
                low, high = prev, (alpha, f, s)
            found = set_high or set_low or err <= 0
            cref = low[:2]
            prev = (alpha, f, s)
            too_small = False
        else:  # Alg. 3.6: zoom into [low, high]
            delta = abs(high[0] - low[0])
            left, right = min(high[0], low[0]), max(high[0], low[0])
            too_small = delta <= INTERVAL_THRESHOLD
            alpha = _cubicmin(*low, *high[:2], *cref)
            if not left + 0.2 * delta < alpha < right - 0.2 * delta:
                alpha = _quadmin(*low, *high[:2])
                if not left + 0.1 * delta < alpha < right - 0.1 * delta:
                    alpha = 0.5 * (low[0] + high[0])
            f, s, g = phi(alpha)
            dec, err = _errors(alpha, f, s, f0, slope0)
            if dec <= 0 and f < safe[1]:
                safe = (alpha, f, g)
            set_high_mid = dec > 0 or f >= low[1]
            set_high_low = s * (high[0] - low[0]) >= 0 and not set_high_mid
            cref = high[:2] if (set_high_mid or set_high_low) else low[:2]
            if set_high_mid:
                high = (alpha, f, s)
            if set_high_low:
                high = low
            if not set_high_mid:
                low = (alpha, f, s)
        if err <= 0:
            return alpha, f, g
        if (too_small and safe[0] > 0) or it + 1 >= max_evals:
            break
    if safe[0] > 0 or math.isinf(dec):
        return safe
    return alpha, f, g


INCREASE_FACTOR = 2.0
"""Step growth per bracketing trial (optax's default)."""
INTERVAL_THRESHOLD = 1e-5
"""A bracket narrower than this (in step units) ends the zoom once a decreasing trial
exists (optax's ``stepsize_precision``)."""
APPROX_DEC_RTOL = 1e-6
"""Hager and Zhang's approximate decrease: a trial whose loss is at most this fraction
(of ``|f0|``) above the start and whose slope is not much steeper counts (optax's default)."""


def _errors(alpha, f, s, f0, slope0):
    """optax's ``(decrease_error, max(decrease_error, curvature_error))``: 0 where a
    condition holds, its violation otherwise, ``inf`` for a non-finite trial."""
    if math.isnan(f) or math.isnan(s):
        return math.inf, math.inf
    dec = f - f0 - C1 * alpha * slope0  # Armijo
    approx = max(s - (2.0 * C1 - 1.0) * slope0, f - f0 - APPROX_DEC_RTOL * abs(f0))  # Hager-Zhang eq. 23
    dec = max(min(dec, approx), 0.0)
    curv = max(abs(s) - C2 * abs(slope0), 0.0)
    return dec, max(dec, curv)


def _cubicmin(a, fa, fpa, b, fb, c, fc) -> float:
    """The critical point of the cubic through (a, fa) with slope fpa, (b, fb) and
    (c, fc); NaN when there is none (scipy's and optax's formula)."""
    with np.errstate(all="ignore"):
        db, dc = b - a, c - a
        denom = (db * dc) ** 2 * (db - dc)
        r1, r2 = fb - fa - fpa * db, fc - fa - fpa * dc
        A = (dc ** 2 * r1 - db ** 2 * r2) / np.float64(denom)
        B = (-(dc ** 3) * r1 + db ** 3 * r2) / np.float64(denom)
        return float(a + (-B + np.sqrt(np.float64(B * B - 3.0 * A * fpa))) / (3.0 * A))


def _quadmin(a, fa, fpa, b, fb) -> float:
    """The critical point of the parabola through (a, fa) with slope fpa and (b, fb)."""
    with np.errstate(all="ignore"):
        B = (fb - fa - fpa * (b - a)) / np.float64((b - a) ** 2)
        return float(a - fpa / (2.0 * B))


def backtracking(phi, f0: float, slope0: float, max_evals: int, g0=None):
    """The first of ``alpha = 1, 0.8, 0.64, ...`` meeting Armijo's sufficient decrease;
    ``phi`` as for :func:`zoom`.  When the budget runs out: the last finite trial,
    else ``(0, f0, g0)``."""
    alpha, last = 1.0, (0.0, f0, g0)
    for _ in range(max_evals):
        f, s, g = phi(alpha)
        if math.isfinite(f) and math.isfinite(s):
            if f <= f0 + C1 * alpha * slope0:
                return alpha, f, g
            last = (alpha, f, g)
        alpha *= BACKTRACK_FACTOR
    return last


def _along(evaluate, x0, d, alpha):
    f, g = evaluate(x0 - alpha * d)
    return f, -float(g @ d), g
