"""Scratch measurement (stop 30; stop 34): trace the MJX step once with ``jax.make_jaxpr``
and hand ``scan_with_jacobian_vjp`` the jaxpr as the step, instead of letting it trace the
Python step for the custom VJP's forward scan and the two tangent passes.  Prints trace /
lower / compile seconds of the trainer's default gradient and its run time.

Since stop 34 the package does this itself (``mjx_finger.adjoint.trace_once``), so ``plain``
measures the package as it is; run ``plain`` in a checkout before that commit for the old
figure.  ``jit`` wraps the step in its own ``jax.jit`` instead (JAX's trace cache): slower to
trace (20.4 s against 14.4 s plain, stop 34), because the jit's jaxpr is transformed again
for every tangent pass.  ``python bench/trace_once_experiment.py plain|cached|jit``."""

import pathlib
import sys
import time

ROOT = pathlib.Path(__file__).resolve().parents[1]
sys.path[:0] = [str(ROOT / "bench"), str(ROOT)]

import jax  # noqa: E402
import jax.extend as jex  # noqa: E402
import numpy as np  # noqa: E402
from jax import tree_util as tu  # noqa: E402

import gradient_iteration as G  # noqa: E402
from jacobian_inline_experiment import trace_lower_compile  # noqa: E402
from mjx_finger import adjoint, sim  # noqa: E402


def scan_with_step_traced_once(step, args, carry0, us, ks, **kw):
    """:func:`adjoint.scan_with_jacobian_vjp` with ``step`` replaced by its jaxpr."""
    flat, tree = tu.tree_flatten((args, carry0, us[0], ks[0]))

    def flat_step(*leaves):
        return step(*tu.tree_unflatten(tree, leaves))

    t0 = time.perf_counter()
    closed, out_shape = jax.make_jaxpr(flat_step, return_shape=True)(*flat)
    print(f"make_jaxpr {time.perf_counter() - t0:.2f} s, {len(closed.jaxpr.eqns)} equations", flush=True)
    out_tree, run_jaxpr = tu.tree_structure(out_shape), jex.core.jaxpr_as_fun(closed)

    def step_from_jaxpr(a, c, u, k):
        return tu.tree_unflatten(out_tree, run_jaxpr(*tu.tree_leaves((a, c, u, k))))

    return adjoint.scan_with_jacobian_vjp(step_from_jaxpr, args, carry0, us, ks, **kw)


def main(mode: str) -> None:
    if mode == "cached":
        sim.scan_with_jacobian_vjp = scan_with_step_traced_once
    elif mode == "jit":  # the step under its own jit: JAX traces its Python once per signature
        plain = adjoint.scan_with_jacobian_vjp
        sim.scan_with_jacobian_vjp = lambda step, *a, **kw: plain(jax.jit(step), *a, **kw)
    m, target, ctrl, p = G.grasp_problem(fixed_tendons=True)
    vg = jax.jit(jax.value_and_grad(G.mjx_loss_fn(m, target, ctrl, "jacobian")))
    compiled, trace_s, lower_s, compile_s = trace_lower_compile(vg, p)
    print(f"{mode}: trace {trace_s:.2f} s, lower {lower_s:.2f} s, compile {compile_s:.2f} s", flush=True)
    print("loss", float(compiled(p)[0]))
    times = []
    for _ in range(5):
        t0 = time.perf_counter()
        jax.block_until_ready(compiled(p))
        times.append(time.perf_counter() - t0)
    print(f"run {1e3 * float(np.median(times)):.1f} ms")


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else "plain")
