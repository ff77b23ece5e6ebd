"""Scratch measurement (stop 30, not wired into the package): trace the MJX step once with
``jax.make_jaxpr`` and hand ``scan_with_jacobian_vjp`` the jaxpr as the step, instead of
letting it trace the Python step for the primal scan, the custom VJP's forward and the two
tangent passes.  Prints trace / lower / compile seconds of the trainer's default gradient and
its run time.  ``python bench/trace_once_experiment.py plain`` vs ``... cached``."""
import pathlib
import sys
import time

ROOT = pathlib.Path(__file__).resolve().parents[1]
sys.path[:0] = [str(ROOT / "bench"), str(ROOT)]
import jax  # noqa: E402
from jax import tree_util as tu
import gradient_iteration as G
from mjx_finger import adjoint, sim
mode = sys.argv[1]
orig = adjoint.scan_with_jacobian_vjp
def cached(step, args, carry0, us, ks, **kw):
    ex = (args, carry0, us[0], ks[0])
    flat, tree = tu.tree_flatten(ex)
    def f(*leaves):
        a, c, u, k = tu.tree_unflatten(tree, leaves)
        return step(a, c, u, k)
    t = time.perf_counter()
    closed, out_shape = jax.make_jaxpr(f, return_shape=True)(*flat)
    print('make_jaxpr', round(time.perf_counter() - t, 2), 'eqns', len(closed.jaxpr.eqns), flush=True)
    out_tree = tu.tree_structure(out_shape)
    import jax.extend as je; fun = je.core.jaxpr_as_fun(closed)
    def step2(a, c, u, k):
        return tu.tree_unflatten(out_tree, fun(*tu.tree_leaves((a, c, u, k))))
    return orig(step2, args, carry0, us, ks, **kw)
if mode == 'cached':
    sim.scan_with_jacobian_vjp = cached
m, target, ctrl, p = G.grasp_problem(fixed_tendons=True)
vg = jax.jit(jax.value_and_grad(G.mjx_loss_fn(m, target, ctrl, 'jacobian')))
t = time.perf_counter(); tr = vg.trace(p); t1 = time.perf_counter(); lo = tr.lower(); t2 = time.perf_counter(); co = lo.compile(); t3 = time.perf_counter()
print(mode, 'trace', round(t1 - t, 2), 'lower', round(t2 - t1, 2), 'compile', round(t3 - t2, 2), flush=True)
r = co(p); print('loss', float(r[0]))
import numpy as np
ts = []
for _ in range(5):
    t = time.perf_counter(); jax.block_until_ready(co(p)); ts.append(time.perf_counter() - t)
print('run ms', round(1e3 * float(np.median(ts)), 1))
