"""Controllers: a params pytree -> tendon forces ``[T, n_outputs]`` (N; the finger's four:
FS, IO, FP, ED; the hand's: one per actuator it drives, :mod:`mjx_finger.hand.training`).

Every controller is a small frozen dataclass holding its *static* settings
(sizes, time step) with three pure functions:

* ``init(key) -> params`` (a pytree of arrays): the controller's own default start,
* ``random_init(key) -> params``: a random start drawn from ``key`` (the multi-start
  trainer's other lanes, ``mjx_finger.train.multistart``),
* ``forces(params) -> [T, n_outputs]`` tensions in ``[0, max_force_n]`` (``n_outputs``: 4 for
  the finger, the default).

They are open-loop pattern generators, as in the thesis: ``ctrnn`` (the thesis' 4-neuron
CTRNN), ``neural`` (ours: a phase-driven CTRNN with a multi-layer read-out) and ``spline``.
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np

from mjx_finger.model import constants as C

TAU_MIN_S = 0.01
"""Smallest CTRNN time constant (s): 10 control steps, so explicit Euler stays stable."""


def _check_start_force(controller) -> None:
    """A start whose sigmoid output is ``init_force_n / max_force_n`` must lie inside (0, 1)."""
    if not 0 < controller.init_force_n < controller.max_force_n:
        raise ValueError(f"init_force_n must lie inside (0, max_force_n = {controller.max_force_n:g}), "
                         f"got {controller.init_force_n:g}")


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

    Parameters (all ``[n_outputs]`` except ``W [n_outputs, n_outputs]``; four for the finger):
    ``tau_raw`` (``tau = TAU_MIN_S + softplus(tau_raw)`` s), ``bias``, ``gain``, ``W``, ``y0``.
    ``init`` gives the thesis' all-ones start (tau = 1 s).
    """

    n_steps: int
    dt_s: float = 0.001
    max_force_n: float = C.MAX_TENDON_FORCE_N
    n_outputs: int = 4
    """Neurons, one per tendon (the thesis' four)."""
    name: str = "ctrnn"

    def init(self, key=None):
        del key  # the thesis starts from all ones
        n = self.n_outputs
        ones = jnp.ones(n)
        return {
            "tau_raw": jnp.full(n, _softplus_inv(1.0 - TAU_MIN_S)),
            "bias": ones,
            "gain": ones,
            "W": jnp.ones((n, n)),
            "y0": ones,
        }

    def random_init(self, key):
        """A random start: ``W ~ N(0, 1)``, ``bias, y0 ~ N(0, 1)``, ``gain ~ U(0.5, 2)``,
        ``tau`` log-uniform in 0.02 .. 1 s."""
        n = self.n_outputs
        k = jax.random.split(key, 5)
        tau = jnp.exp(jax.random.uniform(k[0], (n,), minval=np.log(0.02), maxval=0.0))
        return {
            "tau_raw": jnp.log(jnp.expm1(tau - TAU_MIN_S)),
            "bias": jax.random.normal(k[1], (n,)),
            "gain": jax.random.uniform(k[2], (n,), minval=0.5, maxval=2.0),
            "W": jax.random.normal(k[3], (n, n)),
            "y0": jax.random.normal(k[4], (n,)),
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
    ``logits [n_knots, n_outputs]``; ``init`` starts every tendon at ``init_force_n``.
    """

    n_steps: int
    dt_s: float = 0.001
    knots_per_s: float = 40.0
    init_force_n: float = 2.0
    max_force_n: float = C.MAX_TENDON_FORCE_N
    n_outputs: int = 4
    name: str = "spline"

    def __post_init__(self):
        _check_start_force(self)

    @property
    def n_knots(self) -> int:
        duration = (self.n_steps - 1) * self.dt_s
        return max(4, int(round(duration * self.knots_per_s)) + 1)

    def init(self, key=None):
        p = self.init_force_n / self.max_force_n
        return {"logits": jnp.full((self.n_knots, self.n_outputs), float(np.log(p / (1 - p))))}

    def random_init(self, key, spread: float = 1.0):
        """The constant start with ``N(0, spread^2)`` added to every knot's logit."""
        base = self.init()["logits"]
        return {"logits": base + spread * jax.random.normal(key, base.shape)}

    def forces(self, params):
        basis = jnp.asarray(catmull_rom_basis(self.n_steps, self.n_knots))
        return self.max_force_n * jax.nn.sigmoid(basis @ params["logits"])

    def fit(self, forces_n, floor_n: float = 0.05):
        """Params whose profile is the least-squares fit (in logit space) of ``forces_n [T, n_outputs]``.

        Forces are clipped to ``[floor_n, max - floor_n]`` first (the sigmoid never
        reaches 0 or the maximum exactly).
        """
        f = np.clip(np.asarray(forces_n, dtype=float), floor_n, self.max_force_n - floor_n) / self.max_force_n
        logits, *_ = np.linalg.lstsq(catmull_rom_basis(self.n_steps, self.n_knots), np.log(f / (1 - f)),
                                     rcond=None)
        return {"logits": jnp.asarray(logits)}


@dataclasses.dataclass(frozen=True)
class PhaseCTRNN:
    """Ours (``neural``): a CTRNN driven by a clock, read out by a two-layer network.

    The thesis found that its 4-neuron CTRNN cannot make oscillations and proposed "a neural
    network with multiple layers".  This one has ``n_neurons`` recurrent neurons fed by a
    phase input (the clock), and a hidden layer between them and the four tendons::

        phi(t) = [sin(2 pi j t / D), cos(2 pi j t / D) for j = 1..n_harmonics, t / D]
                                                  (D = the run's duration, s)
        tau dh/dt = -h + W tanh(h) + U phi(t) + b          (explicit Euler at dt_s)
        z = tanh(A1 [tanh(h); phi(t)] + c1)                (n_hidden units)
        force = max_force_n * sigmoid(A2 z + c2)           (N; FS, IO, FP, ED)

    Every number the gradient learns is a network weight (``W [n, n]``, ``U [n, p]``,
    ``b, h0, tau_raw [n]``, ``A1 [n_hidden, n + p]``, ``c1 [n_hidden]``, ``A2 [n_outputs, n_hidden]``,
    ``c2 [n_outputs]``; ``tau = TAU_MIN_S + softplus(tau_raw)`` s): no per-step table.  ``init(key)``
    is a random start (scaled Gaussian weights, tau log-uniform in 0.02 .. 0.2 s, the
    forces near ``init_force_n``); ``random_init`` (the multi-start's other starts) also draws
    each tendon's starting force level.
    """

    n_steps: int
    dt_s: float = 0.001
    n_neurons: int = 16
    n_hidden: int = 32
    n_harmonics: int = 4
    init_force_n: float = 2.0
    max_force_n: float = C.MAX_TENDON_FORCE_N
    n_outputs: int = 4
    name: str = "neural"

    def __post_init__(self):
        _check_start_force(self)

    @property
    def n_phase(self) -> int:
        return 2 * self.n_harmonics + 1

    def phase(self):
        """The clock input ``phi [n_steps, n_phase]`` (dimensionless)."""
        t = np.arange(self.n_steps) * self.dt_s
        s = t / max((self.n_steps - 1) * self.dt_s, self.dt_s)
        j = np.arange(1, self.n_harmonics + 1)
        ang = 2 * np.pi * s[:, None] * j[None, :]
        return np.concatenate([np.sin(ang), np.cos(ang), s[:, None]], axis=1)

    def init(self, key=None):
        key = jax.random.PRNGKey(0) if key is None else key
        n, p, h = self.n_neurons, self.n_phase, self.n_hidden
        k = jax.random.split(key, 7)
        tau = jnp.exp(jax.random.uniform(k[0], (n,), minval=np.log(0.02), maxval=np.log(0.2)))
        q = self.init_force_n / self.max_force_n
        return {
            "tau_raw": jnp.log(jnp.expm1(tau - TAU_MIN_S)),
            "W": jax.random.normal(k[1], (n, n)) / np.sqrt(n),
            "U": jax.random.normal(k[2], (n, p)) / np.sqrt(p),
            "b": jnp.zeros(n),
            "h0": 0.1 * jax.random.normal(k[3], (n,)),
            "A1": jax.random.normal(k[4], (h, n + p)) / np.sqrt(n + p),
            "c1": jnp.zeros(h),
            "A2": 0.3 * jax.random.normal(k[5], (self.n_outputs, h)) / np.sqrt(h),
            "c2": jnp.full(self.n_outputs, float(np.log(q / (1 - q)))),
        }

    def random_init(self, key, force_range_n: tuple[float, float] | None = None):
        """A random start as :meth:`init`, but each tendon's starting force level drawn
        log-uniformly from ``force_range_n`` (N; default 2.5 % to 30 % of ``max_force_n``: 1 to
        12 N for the finger) instead of ``init_force_n`` for all of them: starts that begin with
        different tendons dominant begin in different postures (e.g. the FP ahead: the DIP
        flexed), so a multi-start covers more than one branch."""
        k_init, k_level = jax.random.split(key)
        params = self.init(k_init)
        fractions = (0.025, 0.3) if force_range_n is None else tuple(f / self.max_force_n for f in force_range_n)
        if not 0 < fractions[0] <= fractions[1] < 1:
            raise ValueError(f"force_range_n must lie inside (0, {self.max_force_n:g}) N, got {force_range_n}")
        lo, hi = (np.log(f) for f in fractions)
        q = jnp.exp(jax.random.uniform(k_level, (self.n_outputs,), minval=lo, maxval=hi))
        return {**params, "c2": jnp.log(q / (1 - q))}

    def forces(self, params):
        tau = TAU_MIN_S + jax.nn.softplus(params["tau_raw"])
        phi = jnp.asarray(self.phase())

        def step(h, ph):
            h = h + self.dt_s / tau * (params["W"] @ jnp.tanh(h) + params["U"] @ ph + params["b"] - h)
            z = jnp.tanh(params["A1"] @ jnp.concatenate([jnp.tanh(h), ph]) + params["c1"])
            return h, jax.nn.sigmoid(params["A2"] @ z + params["c2"])

        _, outs = jax.lax.scan(step, params["h0"], phi)
        return self.max_force_n * outs


def fit_to_forces(controller, params, forces_n, steps: int = 1500, lr: float = 0.01, floor_n: float = 0.05):
    """Pretraining on a teacher: ``params`` moved by Adam so that ``controller.forces``
    matches ``forces_n [T, n_outputs]`` (N; e.g. the inverse-dynamics forces), in logit space (the
    sigmoid's inverse, forces clipped to ``[floor_n, max - floor_n]``).  No simulation:
    a few seconds on the CPU.  Returns the fitted params."""
    import optax

    f = np.clip(np.asarray(forces_n, dtype=float), floor_n, controller.max_force_n - floor_n) / controller.max_force_n
    target = jnp.asarray(np.log(f / (1 - f)))
    if target.shape != (controller.n_steps, controller.n_outputs):
        raise ValueError(f"the teacher's forces must be [{controller.n_steps}, {controller.n_outputs}], "
                         f"got {target.shape}")

    def loss(p):
        g = jnp.clip(controller.forces(p) / controller.max_force_n, 1e-9, 1 - 1e-9)
        return jnp.mean((jnp.log(g / (1 - g)) - target) ** 2)

    opt = optax.chain(optax.clip_by_global_norm(1.0), optax.adam(optax.cosine_decay_schedule(lr, steps, 0.05)))

    @jax.jit
    def run(p):
        def body(carry, _):
            p, s = carry
            v, g = jax.value_and_grad(loss)(p)
            u, s = opt.update(g, s, p)
            return (optax.apply_updates(p, u), s), v

        (p, _), _ = jax.lax.scan(body, (p, opt.init(p)), None, length=steps)
        return p

    return run(params)


CONTROLLERS = {"ctrnn": ThesisCTRNN, "neural": PhaseCTRNN, "spline": SplineForces}


def make_controller(name: str, n_steps: int, dt_s: float, **options):
    """Build a controller by name (``ctrnn``, ``neural`` or ``spline``)."""
    if name not in CONTROLLERS:
        raise ValueError(f"unknown controller {name!r}; choose one of {sorted(CONTROLLERS)}")
    return CONTROLLERS[name](n_steps=n_steps, dt_s=dt_s, **options)
