"""The C peer's gradient throughput on every core of this host (one process per core).

The C peer (:class:`bench.gradient_iteration.CPeer`: ``mj_step`` with ``mjd_transitionFD``
Jacobians and a backward pass, the 1 s grasp with the thesis CTRNN) is one thread; a host runs
one per core.  Each of ``--processes`` workers builds its own peer, computes one warm-up
gradient (the controller's small JAX programs compile), waits for the others, then times
``--calls`` gradients; the throughput is the sum of the workers' calls per second.  Optionally
the batched MJX gradient on this host's accelerator in the same results file
(``--mjx-sizes``), for each of ``--mjx-variants`` (``sim.rollout``'s gradient rules as
``bench.forward_rollout --grad --grad-variant V`` names them: ``jacobian``, the trainer's default,
and ``rollout_remat``, reverse mode recomputing each step).

    python -m bench.c_peer_all_cores [--processes N] [--calls 5] [--fixed-tendons]
        [--mjx-sizes 8192,32768] [--mjx-variants jacobian,rollout_remat] [--out FILE.json]

Writes ``bench/results/c_peer_all_cores-<UTC>.json`` (a new file each run) unless ``--out``.
"""

from __future__ import annotations

import argparse
import multiprocessing
import os
import pathlib
import sys
import time

ROOT = pathlib.Path(__file__).resolve().parents[1]


def _worker(fixed_tendons: bool, calls: int, barrier, queue) -> None:
    import jax

    jax.config.update("jax_enable_x64", True)
    jax.config.update("jax_platforms", "cpu")
    from bench.gradient_iteration import CPeer, grasp_problem

    m, target, ctrl, params = grasp_problem(fixed_tendons=fixed_tendons)
    peer = CPeer(m, target, ctrl)
    loss0, _ = peer.value_and_grad(params)  # warm-up: the controller's programs compile
    barrier.wait()
    t0 = time.perf_counter()
    for _ in range(calls):
        peer.value_and_grad(params)
    queue.put({"pid": os.getpid(), "wall_s": time.perf_counter() - t0, "calls": calls, "loss": float(loss0)})


def c_peer_throughput(processes: int, calls: int, fixed_tendons: bool) -> dict:
    """``{"gradients_per_s", "per_process", ...}`` of ``processes`` C peers run at once."""
    ctx = multiprocessing.get_context("spawn")
    barrier, queue = ctx.Barrier(processes), ctx.Queue()
    workers = [ctx.Process(target=_worker, args=(fixed_tendons, calls, barrier, queue)) for _ in range(processes)]
    for w in workers:
        w.start()
    rows = [queue.get() for _ in workers]
    for w in workers:
        w.join()
    per_s = [r["calls"] / r["wall_s"] for r in rows]
    return {"processes": processes, "calls_each": calls, "fixed_tendons": fixed_tendons,
            "gradients_per_s": float(sum(per_s)), "per_process_per_s": per_s,
            "slowest_wall_s": max(r["wall_s"] for r in rows), "loss": rows[0]["loss"]}


def mjx_throughput(sizes, repeats: int, fixed_tendons: bool, variant: str = "jacobian") -> dict:
    """The batched MJX gradient of the same problem under the rule ``variant`` at ``sizes``."""
    from bench.forward_rollout import section_mjx_grad

    return section_mjx_grad(sizes, repeats, 600.0, variant=variant, fixed_tendons=fixed_tendons)


def main(argv=None) -> None:
    from mjx_finger.io_utils import (ResultsExistError, command_line, new_results_path, provenance, refuse_overwrite,
                                     write_json)

    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--processes", type=int, default=os.cpu_count() or 1)
    ap.add_argument("--calls", type=int, default=5)
    ap.add_argument("--fixed-tendons", action="store_true")
    ap.add_argument("--mjx-sizes", default="", help="also the batched MJX gradient at these batch sizes")
    ap.add_argument("--mjx-variants", default="jacobian",
                    help="comma-separated gradient rules for --mjx-sizes (jacobian, rollout_remat, pipeline)")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--out", type=pathlib.Path)
    args = ap.parse_args(argv)
    if args.processes < 1 or args.calls < 1:
        sys.exit("--processes and --calls must be >= 1")
    try:
        out = refuse_overwrite(args.out or new_results_path(ROOT / "bench" / "results", "c_peer_all_cores"))
    except ResultsExistError as err:
        sys.exit(str(err))
    res = {"provenance": provenance(command_line("bench.c_peer_all_cores", argv)),
           "c_peer": c_peer_throughput(args.processes, args.calls, args.fixed_tendons)}
    print(f"C peer on {args.processes} processes: {res['c_peer']['gradients_per_s']:.2f} gradients/s", flush=True)
    if args.mjx_sizes:
        import jax

        jax.config.update("jax_enable_x64", True)
        sizes = [int(x) for x in args.mjx_sizes.split(",")]
        peer = res["c_peer"]["gradients_per_s"]
        res["device"] = str(jax.devices()[0].device_kind)
        res["mjx_grad_by_variant"] = {}
        for variant in args.mjx_variants.split(","):
            row = mjx_throughput(sizes, args.repeats, args.fixed_tendons, variant)
            for n, r in row["batched"].items():
                if "rollouts_per_s" in r:
                    r["x_all_cores_c_peer"] = r["rollouts_per_s"] / peer
                    print(f"  {variant} N={n}: {r['rollouts_per_s']:.1f}/s = {r['x_all_cores_c_peer']:.1f}x "
                          f"the C peer on {args.processes} processes", flush=True)
            res["mjx_grad_by_variant"][variant] = row
            write_json(out, res)
    write_json(out, res)
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
