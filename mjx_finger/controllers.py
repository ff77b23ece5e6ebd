"""Controllers: a params pytree -> tendon forces ``[T, 4]`` (N; FS, IO, FP, ED).

Every controller is a small frozen dataclass holding its *static* settings
(sizes, time step) with two pure functions:

* ``init(key) -> params`` (a pytree of arrays),
* ``forces(params) -> [T, 4]`` tensions in ``[0, max_force_n]``.

They are open-loop pattern generators, as in the thesis.
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np

from mjx_finger import constants as C

TAU_MIN_S = 0.01
"""Smallest CTRNN time constant (s): 10 control steps, so explicit Euler stays stable."""


def _softplus_inv(y):
    return np.log(np.expm1(y))


@dataclasses.dataclass(frozen=True)
class ThesisCTRNN:
    """The thesis' 4-neuron CTRNN (notes section 3), with tau kept positive.

    ``tau dy/dt = -y + W sigma(out)``, integrated with explicit Euler at ``dt_s``::

        out_0 = sigmoid(y0)
        y_{k+1} = y_k + dt / tau * (W @ out_k - y_k)
        out_{k+1} = sigmoid(gain * (y_{k+1} + bias))
        force_k = max_force_n * out_{k+1}          (neuron k -> FS, IO, FP, ED)

    Parameters (all ``[4]`` except ``W [4, 4]``): ``tau_raw`` (``tau = TAU_MIN_S +
    softplus(tau_raw)`` s), ``bias``, ``gain``, ``W``, ``y0``.  ``init`` gives the
    thesis' all-ones start (tau = 1 s).
    """

    n_steps: int
    dt_s: float = 0.001
    max_force_n: float = C.MAX_TENDON_FORCE_N
    name: str = "ctrnn"

    def init(self, key=None):
        del key  # the thesis starts from all ones
        ones = jnp.ones(4)
        return {
            "tau_raw": jnp.full(4, _softplus_inv(1.0 - TAU_MIN_S)),
            "bias": ones,
            "gain": ones,
            "W": jnp.ones((4, 4)),
            "y0": ones,
        }

    def forces(self, params):
        tau = TAU_MIN_S + jax.nn.softplus(params["tau_raw"])

        def step(carry, _):
            y, out = carry
            y = y + self.dt_s / tau * (params["W"] @ out - y)
            out = jax.nn.sigmoid(params["gain"] * (y + params["bias"]))
            return (y, out), out

        y0 = params["y0"]
        _, outs = jax.lax.scan(step, (y0, jax.nn.sigmoid(y0)), None, length=self.n_steps)
        return self.max_force_n * outs


def catmull_rom_basis(n_steps: int, n_knots: int) -> np.ndarray:
    """``[n_steps, n_knots]`` matrix mapping knot values to a C1 Catmull-Rom curve.

    Knots are uniform over the run (first at step 0, last at the final step);
    the end tangents use clamped (repeated) end knots.
    """
    if n_knots < 2:
        raise ValueError("a spline needs at least 2 knots")
    u = np.linspace(0.0, n_knots - 1, n_steps)
    seg = np.minimum(u.astype(int), n_knots - 2)
    s = u - seg
    basis = np.zeros((n_steps, n_knots))
    w = np.stack([
        -0.5 * s**3 + s**2 - 0.5 * s,
        1.5 * s**3 - 2.5 * s**2 + 1.0,
        -1.5 * s**3 + 2.0 * s**2 + 0.5 * s,
        0.5 * s**3 - 0.5 * s**2,
    ], axis=1)
    for j, offset in enumerate((-1, 0, 1, 2)):
        idx = np.clip(seg + offset, 0, n_knots - 1)
        np.add.at(basis, (np.arange(n_steps), idx), w[:, j])
    return basis


@dataclasses.dataclass(frozen=True)
class SplineForces:
    """Our controller: a smooth open-loop force profile per tendon.

    ``force(t) = max_force_n * sigmoid(spline(t))``, a Catmull-Rom spline through
    ``knots_per_s`` knots per second (default 40: one every 25 ms), so it can
    produce oscillations, steps (within 25 ms) and holds.  Parameters:
    ``logits [n_knots, 4]``; ``init`` starts every tendon at ``init_force_n``.
    """

    n_steps: int
    dt_s: float = 0.001
    knots_per_s: float = 40.0
    init_force_n: float = 2.0
    max_force_n: float = C.MAX_TENDON_FORCE_N
    name: str = "spline"

    @property
    def n_knots(self) -> int:
        duration = (self.n_steps - 1) * self.dt_s
        return max(4, int(round(duration * self.knots_per_s)) + 1)

    def init(self, key=None):
        p = self.init_force_n / self.max_force_n
        return {"logits": jnp.full((self.n_knots, 4), float(np.log(p / (1 - p))))}

    def forces(self, params):
        basis = jnp.asarray(catmull_rom_basis(self.n_steps, self.n_knots))
        return self.max_force_n * jax.nn.sigmoid(basis @ params["logits"])

    def fit(self, forces_n, floor_n: float = 0.05):
        """Params whose profile is the least-squares fit (in logit space) of ``forces_n [T, 4]``.

        Forces are clipped to ``[floor_n, max - floor_n]`` first (the sigmoid never
        reaches 0 or the maximum exactly).
        """
        f = np.clip(np.asarray(forces_n, dtype=float), floor_n, self.max_force_n - floor_n) / self.max_force_n
        logits, *_ = np.linalg.lstsq(catmull_rom_basis(self.n_steps, self.n_knots), np.log(f / (1 - f)),
                                     rcond=None)
        return {"logits": jnp.asarray(logits)}


CONTROLLERS = {"ctrnn": ThesisCTRNN, "spline": SplineForces}


def make_controller(name: str, n_steps: int, dt_s: float, **options):
    """Build a controller by name (``ctrnn`` or ``spline``)."""
    if name not in CONTROLLERS:
        raise ValueError(f"unknown controller {name!r}; choose one of {sorted(CONTROLLERS)}")
    return CONTROLLERS[name](n_steps=n_steps, dt_s=dt_s, **options)
