"""The adjoint rule's two Jacobian schedules on the trainer's default gradient (the 1 s grasp,
CTRNN, 1 ms, fixed tendons): ``jacobian`` (batched: the Jacobians for all stored states after
the forward scan) and ``inline`` (inside the forward scan, ``mjx_finger.adjoint.SCHEDULES``);
``jacobian_one_pass``, an experiment: the batched schedule with one forward-mode pass over all
tangents instead of the two groups of ``sim.tangent_groups`` (one copy of the step fewer in the
program).
Prints trace / lower / compile seconds of the value and gradient, its run time (median of 7)
and, for the second schedule run, the gradient's largest difference from the first, relative
to its largest entry; ``--json`` writes them.

    python bench/jacobian_inline_experiment.py [--schedules jacobian,inline,jacobian_one_pass] [--duration-s 1.0]
        [--json bench/results/NAME.json]

XLA's backend at -O0 (what the test suite compiles with): ``XLA_FLAGS=--xla_backend_optimization_level=0``.
"""

import argparse
import os
import pathlib
import platform
import sys
import time

ROOT = pathlib.Path(__file__).resolve().parents[1]
sys.path[:0] = [str(ROOT / "bench"), str(ROOT)]

import jax  # noqa: E402
import numpy as np  # noqa: E402
from jax.flatten_util import ravel_pytree  # noqa: E402

import gradient_iteration as G  # noqa: E402
from mjx_finger.io_utils import write_json  # noqa: E402


def trace_lower_compile(jitted, *args):
    """``(compiled, trace_s, lower_s, compile_s)`` of ``jitted`` (a ``jax.jit``) at ``args``."""
    t0 = time.perf_counter()
    traced = jitted.trace(*args)
    t1 = time.perf_counter()
    lowered = traced.lower()
    t2 = time.perf_counter()
    compiled = lowered.compile()
    return compiled, t1 - t0, t2 - t1, time.perf_counter() - t2


def measure(schedule: str, duration_s: float) -> dict:
    from mjx_finger import sim

    m, target, ctrl, p = G.grasp_problem(fixed_tendons=True, duration_s=duration_s)
    one_pass = schedule == "jacobian_one_pass"
    vg = jax.jit(jax.value_and_grad(G.mjx_loss_fn(m, target, ctrl, "jacobian" if one_pass else schedule)))
    groups = sim.tangent_groups
    if one_pass:  # the rollout asks for its groups while it is traced: one pass, every tangent
        sim.tangent_groups = lambda n_carry: None
    try:
        compiled, trace_s, lower_s, compile_s = trace_lower_compile(vg, p)
    finally:
        sim.tangent_groups = groups
    loss, grad = compiled(p)
    times = []
    for _ in range(7):
        t0_run = time.perf_counter()
        jax.block_until_ready(compiled(p))
        times.append(time.perf_counter() - t0_run)
    row = {"schedule": schedule, "trace_s": trace_s, "lower_s": lower_s, "compile_s": compile_s,
           "run_ms": 1e3 * float(np.median(times)), "loss": float(loss)}
    print(f"{schedule}: trace {row['trace_s']:.2f} s, lower {row['lower_s']:.2f} s, compile {row['compile_s']:.2f} s, "
          f"run {row['run_ms']:.1f} ms, loss {row['loss']!r}", flush=True)
    return row, np.asarray(ravel_pytree(grad)[0])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--schedules", default="jacobian,inline")
    ap.add_argument("--duration-s", type=float, default=1.0)
    ap.add_argument("--json", default=None)
    a = ap.parse_args()
    rows, grads = [], []
    for schedule in a.schedules.split(","):
        row, grad = measure(schedule, a.duration_s)
        if grads:
            row["grad_rel_diff_vs_first"] = float(np.max(np.abs(grad - grads[0])) / np.max(np.abs(grads[0])))
            print(f"  gradient vs {rows[0]['schedule']}: {row['grad_rel_diff_vs_first']:.1e} relative", flush=True)
        rows.append(row)
        grads.append(grad)
    if a.json:
        write_json(a.json, {"machine": platform.processor() or platform.machine(), "duration_s": a.duration_s,
                            "xla_flags": os.environ.get("XLA_FLAGS", ""), "rows": rows})


if __name__ == "__main__":
    main()
