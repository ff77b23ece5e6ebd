"""The host-side L-BFGS (train/lbfgs.py) on small analytic problems (no MJX: fast)."""

import math
import pickle

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from mjx_finger.train.lbfgs import C1, C2, HostLBFGS, backtracking, zoom


def rosenbrock(p):
    x = p["x"]
    return jnp.sum(100.0 * (x[1:] - x[:-1] ** 2) ** 2 + (1.0 - x[:-1]) ** 2)


VG = jax.jit(jax.value_and_grad(rosenbrock))


def _run(opt, params, steps):
    state, losses = opt.init(params), []
    for _ in range(steps):
        params, state, loss, _ = opt.step(VG, params, state)
        losses.append(loss)
    return params, state, losses


@pytest.mark.parametrize("linesearch", ["zoom", "backtracking"])
def test_minimises_rosenbrock(linesearch):
    opt = HostLBFGS(memory_size=10, linesearch=linesearch)
    params, state, losses = _run(opt, {"x": -jnp.ones(6)}, 15)
    assert state["size"] == 10  # the memory fills and then stays at memory_size
    params, _, more = _run(opt, params, 400 if linesearch == "zoom" else 2000)  # a fresh state
    np.testing.assert_allclose(np.asarray(params["x"]), 1.0, atol=1e-4)
    losses += more
    assert all(b <= a + 1e-12 for a, b in zip(losses, losses[1:])), "the loss went up"


def test_zoom_steps_meet_the_strong_wolfe_conditions():
    def line(minimum):  # phi(alpha) = (alpha - minimum)^4 + alpha, a non-quadratic line
        def phi(a):
            f = (a - minimum) ** 4 - 4 * minimum ** 3 * a
            s = 4 * (a - minimum) ** 3 - 4 * minimum ** 3
            return f, s, np.array([s])
        return phi

    for minimum in (0.05, 0.7, 3.0, 40.0):  # needs zooming in, accepts 1, needs extrapolating
        phi = line(minimum)
        f0, s0, _ = phi(0.0)
        alpha, f, _ = zoom(phi, f0, s0, max_evals=30)
        assert f <= f0 + C1 * alpha * s0
        assert abs(phi(alpha)[1]) <= -C2 * s0


def test_non_finite_trials_count_as_too_long():
    def phi(a):  # minimum at 0.5, NaN beyond 0.8
        if a > 0.8:
            return math.nan, math.nan, np.array([math.nan])
        return (a - 0.5) ** 2, 2 * (a - 0.5), np.array([2 * (a - 0.5)])

    f0, s0, _ = phi(0.0)
    for search in (zoom, backtracking):
        alpha, f, _ = search(phi, f0, s0, max_evals=20)
        assert alpha <= 0.8 and f < f0


def test_without_decrease_the_last_trial_is_taken_and_without_a_finite_one_the_step_stays():
    # the slope lies: no trial decreases the loss; like optax, the last trial is the step
    lying = lambda a: (1.0 + a, -1.0, np.array([-1.0]))  # noqa: E731
    alpha, f, _ = zoom(lying, 1.0, -1.0, max_evals=10)
    assert 0 < alpha < 1 and f == 1.0 + alpha
    alpha, f, _ = backtracking(lying, 1.0, -1.0, max_evals=3)
    assert alpha == pytest.approx(0.64) and f == pytest.approx(1.64)
    nowhere = lambda a: (math.inf, math.nan, np.array([math.nan]))  # noqa: E731
    for search in (zoom, backtracking):
        assert search(nowhere, 1.0, -1.0, max_evals=5, g0="g0") == (0.0, 1.0, "g0")

    # every trial off the domain: the step keeps the parameters and reports their loss
    def off_domain(p):
        x = p["x"]
        inside = jnp.all(x == jnp.array([1.0, 2.0]))
        return jnp.where(inside, jnp.sum(x ** 2), jnp.nan), {"x": 2 * x}

    opt = HostLBFGS(max_linesearch_steps=5)
    params = {"x": jnp.array([1.0, 2.0])}
    new, state, loss, gnorm = opt.step(off_domain, params, opt.init(params))
    np.testing.assert_array_equal(np.asarray(new["x"]), [1.0, 2.0])
    assert loss == 5.0 and gnorm == pytest.approx(2 * math.sqrt(5)) and state["evals"] == 6


def test_follows_optax_lbfgs_step_for_step():
    """The host L-BFGS is optax's algorithm: same iterates on a smooth problem."""
    import optax

    solver = optax.lbfgs(memory_size=20, linesearch=optax.scale_by_zoom_linesearch(
        max_linesearch_steps=20, initial_guess_strategy="one"))
    value_fn = lambda p: rosenbrock(p)  # noqa: E731
    vg_state = optax.value_and_grad_from_state(value_fn)

    @jax.jit
    def optax_step(p, st):
        v, g = vg_state(p, state=st)
        u, st = solver.update(g, st, p, value=v, grad=g, value_fn=value_fn)
        return optax.apply_updates(p, u), st

    p_opt = p_host = {"x": -jnp.ones(6) + 0.1 * jnp.arange(6.0)}
    st_opt, st_host = solver.init(p_opt), HostLBFGS(memory_size=20).init(p_host)
    for k in range(25):
        p_opt, st_opt = optax_step(p_opt, st_opt)
        p_host, st_host, _, _ = HostLBFGS(memory_size=20).step(VG, p_host, st_host)
        np.testing.assert_allclose(np.asarray(p_host["x"]), np.asarray(p_opt["x"]), rtol=1e-9, atol=1e-12,
                                   err_msg=f"step {k}")


def test_approximate_decrease_accepts_a_flat_step_near_the_minimum():
    # a trial 1e-9 above the start (rounding near a minimum) with a gentler slope is accepted
    f0, s0, calls = 1.0, -1e-3, []

    def phi(a):
        calls.append(a)
        return f0 + 1e-9, -0.5e-3, np.array([0.0])

    alpha, f, _ = zoom(phi, f0, s0, max_evals=5)
    assert alpha == 1.0 and f == f0 + 1e-9 and calls == [1.0]  # Armijo alone would search on


def test_non_finite_loss_is_reported_not_stepped():
    opt = HostLBFGS()
    params = {"x": jnp.array([1.0, math.nan])}
    new, state, loss, _ = opt.step(VG, params, opt.init(params))
    assert math.isnan(loss) and new is params


def test_state_survives_a_pickle_round_trip_and_a_reused_gradient_costs_no_call():
    opt = HostLBFGS(memory_size=5)
    params, state, _ = _run(opt, {"x": -jnp.ones(4)}, 7)
    restored = pickle.loads(pickle.dumps(jax.tree_util.tree_map(np.asarray, state)))
    a = opt.step(VG, params, state)
    b = opt.step(VG, params, restored)
    np.testing.assert_array_equal(np.asarray(a[0]["x"]), np.asarray(b[0]["x"]))
    calls = []

    def counting(p):
        calls.append(1)
        return VG(p)

    new, st, _, _ = opt.step(counting, a[0], a[1])
    assert len(calls) == st["evals"] - a[1]["evals"] >= 1  # only line-search trials, not the start point
