"""Scratch measurement (stop 31, not wired into the package): where the XLA compile time of
the trainer's default gradient goes, by compiling its pieces as separate functions: the
forward scan (the primal steps, keeping the carries) and the ``jacobian`` rule's two
forward-mode passes (qpos alone; qvel, warm start and forces together), each over all
steps (``adjoint._step_jacobians``'s chunked vmap).  Prints trace / lower / compile seconds.

    python bench/compile_parts_experiment.py full|forward|qpos|rest [--chunk 64] [--no-solver-iterations]

``--no-solver-iterations`` replaces MJX's constraint solver by "the warm start is the
solution" (values wrong, structure the same less the Newton iterations): how much of the
compile the solver's while-loops are.

Run two at a time at most on the 2-core VM (each compile is single-threaded mostly).
"""

import argparse
import pathlib
import sys
import time

ROOT = pathlib.Path(__file__).resolve().parents[1]
sys.path[:0] = [str(ROOT / "bench"), str(ROOT)]

import jax  # noqa: E402
import jax.numpy as jnp  # noqa: E402
from jax.flatten_util import ravel_pytree  # noqa: E402

import gradient_iteration as G  # noqa: E402
from mjx_finger import adjoint, sim  # noqa: E402


def timed(name, f, *args):
    t0 = time.perf_counter()
    traced = jax.jit(f).trace(*args)
    t1 = time.perf_counter()
    lowered = traced.lower()
    t2 = time.perf_counter()
    lowered.compile()
    t3 = time.perf_counter()
    print(f"{name}: trace {t1 - t0:.1f} s, lower {t2 - t1:.1f} s, compile {t3 - t2:.1f} s", flush=True)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("part", choices=["full", "forward", "qpos", "rest"])
    ap.add_argument("--chunk", type=int, default=adjoint.DEFAULT_CHUNK)
    ap.add_argument("--no-solver-iterations", action="store_true")
    args = ap.parse_args()
    if args.no_solver_iterations:
        from mjx_finger import constraint_solve as cs

        def warm_start_as_solution(m, d):
            impl = d._impl
            qacc = d.qacc_warmstart
            zones = cs._zones(d, impl.efc_J @ qacc - impl.efc_aref)
            _, force, qfrc = cs._residual_and_force(m, d, qacc, zones)
            return d.tree_replace({"qacc": qacc, "_impl.efc_force": force, "qfrc_constraint": qfrc})

        cs._solver.solve = warm_start_as_solution
    m, target, ctrl, p = G.grasp_problem(fixed_tendons=True)
    loss = G.mjx_loss_fn(m, target, ctrl, "jacobian")
    if args.part == "full":
        timed("value and gradient", jax.value_and_grad(loss), p)
        return
    seen = {}
    original = sim.scan_with_jacobian_vjp

    def capture(step, step_args, carry0, us, ks, chunk=None, tangent_groups=None):
        seen.update(step=step, args=step_args, carry0=carry0, us=us)
        return original(step, step_args, carry0, us, ks, chunk=chunk, tangent_groups=tangent_groups)

    sim.scan_with_jacobian_vjp = capture
    jax.eval_shape(loss, p)  # records the step the trainer's rollout scans
    step, step_args = seen["step"], seen["args"]
    zeros = lambda tree: jax.tree_util.tree_map(lambda x: jnp.zeros(x.shape, x.dtype), tree)  # noqa: E731
    us = zeros(seen["us"])
    ks = jnp.arange(us.shape[0])
    carry0 = zeros(seen["carry0"])

    def forward(c0, us, ks):
        def body(c, x):
            c2, s = step(step_args, c, *x)
            return c2, (s, c)
        return jax.lax.scan(body, c0, (us, ks))[1]

    if args.part == "forward":
        timed("forward scan", forward, carry0, us, ks)
        return
    carries = zeros(jax.eval_shape(forward, carry0, us, ks)[1])
    group = (0,) if args.part == "qpos" else (1, 2, 3)

    def jacobians(cs, us, ks):
        def one(inp):
            c, u, k = inp
            parts = [leaf.reshape(-1) for leaf in jax.tree_util.tree_leaves(c)] + [u]

            def of_group(sub):
                xs = list(parts)
                for i, x in zip(group, sub):
                    xs[i] = x
                c2, s = step(step_args, tuple(xs[:3]), xs[3], k)
                return ravel_pytree(c2)[0], ravel_pytree(s)[0]

            return jax.jacfwd(of_group)(tuple(parts[i] for i in group))

        return adjoint._chunked_map(one, (cs, us, ks), args.chunk)

    timed(f"jacobian pass {args.part}", jacobians, carries, us, ks)


if __name__ == "__main__":
    main()
