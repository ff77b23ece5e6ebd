"""Forward rollouts (1000 steps) and batched gradients: MJX vs C MuJoCo, CPU or GPU.

Issue #8, items 3 and 5.  In one process, on one machine:

* **C MuJoCo**: ``mj_step`` in a Python loop (one trajectory), and
  ``mujoco.rollout`` (the C rollout loop, batched over N initial states/controls,
  with 1 thread and with one thread per core);
* **MJX**: ``jax.jit(sim.rollout)`` for one trajectory and ``jax.vmap`` of it for a
  batch of N force profiles (steps/s = N * 1000 / wall);
* with ``--grad``: batched gradients, ``jax.vmap(jax.value_and_grad(loss))`` of the
  grasp CTRNN problem of ``bench/gradient_iteration.py`` (``jax.checkpoint`` per
  step; rollouts/s = N / wall).

Every figure is a median of repeats after a warm-up call (the first call's time,
compilation included, is kept as ``first_s``).  Batch sizes stop early when a call
would exceed the ``--time-budget`` or the device runs out of memory (recorded).

Usage::

    python -m bench.forward_rollout [--sizes 1,16,256,4096] [--grad --grad-sizes 1,16,256]
        [--repeats 5] [--threads N] [--time-budget 400] [--out FILE.json]

On a GPU (``python -m bench.run_all --gpu``) the sizes go to 65536.  The results go to a new
``bench/results/forward_rollout_<machine>-<UTC time>.json`` unless ``--out`` names a file (never
one that exists), with the command, the commit and the machine.
"""

from __future__ import annotations

import argparse
import pathlib
import sys
import time

ROOT = pathlib.Path(__file__).resolve().parents[1]

from bench import gradient_iteration as G  # noqa: E402  (imports mjx_finger: float64 unless MJX_FINGER_X64=0)
import jax  # noqa: E402
import jax.numpy as jnp  # noqa: E402
import mujoco  # noqa: E402
import numpy as np  # noqa: E402
from mujoco import rollout as mj_rollout  # noqa: E402

from mjx_finger.model.fixed_tendons import actuator_force_columns, ctrl_from_forces  # noqa: E402
from mjx_finger.io_utils import ResultsExistError, command_line, provenance, usable_cores, write_json  # noqa: E402
from mjx_finger.model.finger import load_model  # noqa: E402
from mjx_finger.sim.rollout import rollout, to_mjx  # noqa: E402
from mjx_finger.tasks import thesis as T  # noqa: E402

N_STEPS = 1000


def force_batch(n: int, steps: int = N_STEPS, seed: int = 0) -> np.ndarray:
    """``[n, steps, 4]`` different force profiles: the grasp (FP 10 N) plus noise, in [0, 40] N."""
    rng = np.random.default_rng(seed)
    base = T.grasp_forces(np.arange(steps) * 0.001)
    f = base[None] + rng.uniform(0.0, 5.0, size=(n, 1, 4)) + rng.uniform(0.0, 1.0, size=(n, steps, 4))
    return np.clip(f, 0.0, 40.0)


def c_step_loop(m, forces) -> float:
    """One trajectory with ``mj_step`` in a Python loop; returns wall seconds."""
    d = mujoco.MjData(m)
    forces = ctrl_from_forces(np.asarray(forces), actuator_force_columns(m))  # (the ED's twin actuator)
    t0 = time.perf_counter()
    for u in forces:
        d.ctrl[:] = u
        mujoco.mj_step(m, d)
    return time.perf_counter() - t0


def c_rollout(m, forces, nthread: int, pool) -> float:
    """``mujoco.rollout`` over a batch ``forces [N, steps, 4]``; returns wall seconds."""
    n = forces.shape[0]
    d = mujoco.MjData(m)
    state0 = np.empty(mujoco.mj_stateSize(m, mujoco.mjtState.mjSTATE_FULLPHYSICS))
    mujoco.mj_getState(m, d, state0, mujoco.mjtState.mjSTATE_FULLPHYSICS)
    init = np.tile(state0, (n, 1))
    datas = [mujoco.MjData(m) for _ in range(max(nthread, 1))]
    forces = ctrl_from_forces(np.asarray(forces), actuator_force_columns(m))
    t0 = time.perf_counter()
    pool.rollout(m, datas, init, forces)
    return time.perf_counter() - t0


def _median_of(fn, repeats):
    ts = [fn() for _ in range(repeats)]
    return float(np.median(ts)), ts


def section_c(sizes, repeats, threads, fixed_tendons: bool = False) -> dict:
    m = load_model(fixed_tendons=fixed_tendons)
    out = {"step_loop": {}, "rollout_1thread": {}, f"rollout_{threads}threads": {}}
    f1 = force_batch(1)[0]
    c_step_loop(m, f1)
    med, ts = _median_of(lambda: c_step_loop(m, f1), repeats)
    out["step_loop"] = {"median_s": med, "all_s": ts, "steps_per_s": N_STEPS / med}
    for nthread, key in ((1, "rollout_1thread"), (threads, f"rollout_{threads}threads")):
        with mj_rollout.Rollout(nthread=nthread if nthread > 1 else 0) as pool:
            for n in sizes:
                f = force_batch(n)
                c_rollout(m, f[: min(n, 4)], nthread, pool)
                med, ts = _median_of(lambda: c_rollout(m, f, nthread, pool), max(3, repeats // 2))
                out[key][str(n)] = {"median_s": med, "steps_per_s": n * N_STEPS / med}
                if med * repeats > 60:
                    break
    return out


def section_mjx_forward(sizes, repeats, budget_s, fixed_tendons: bool = False) -> dict:
    m = load_model(fixed_tendons=fixed_tendons)
    mx = to_mjx(m)
    fwd = jax.jit(jax.vmap(lambda f: rollout(mx, f).qpos))
    single = jax.jit(lambda f: rollout(mx, f).qpos)
    out = {"single": None, "batched": {}}
    f1 = jnp.asarray(force_batch(1)[0])
    t = G.time_calls({"s": lambda: single(f1)}, repeats=repeats)["s"]
    out["single"] = {"median_s": t["median_s"], "first_s": t["first_s"], "steps_per_s": N_STEPS / t["median_s"]}
    t_start = time.perf_counter()
    for n in sizes:
        if time.perf_counter() - t_start > budget_s:
            out["batched"][str(n)] = {"skipped": "time budget"}
            continue
        f = jnp.asarray(force_batch(n))
        try:
            t = G.time_calls({"b": lambda: fwd(f)}, repeats=max(3, repeats // 2))["b"]
        except Exception as err:  # noqa: BLE001 - out of memory on the device: record and stop
            out["batched"][str(n)] = {"error": f"{type(err).__name__}: {str(err)[:200]}"}
            break
        out["batched"][str(n)] = {"median_s": t["median_s"], "first_s": t["first_s"],
                                  "steps_per_s": n * N_STEPS / t["median_s"]}
        print(f"  MJX forward N={n}: {n * N_STEPS / t['median_s']:.3g} steps/s "
              f"({t['median_s'] * 1e3:.1f} ms, first {t['first_s']:.1f} s)", flush=True)
    return out


def section_mjx_grad(sizes, repeats, budget_s, variant="remat", chunk="auto", fixed_tendons: bool = False) -> dict:
    """Batched gradients; with ``variant="jacobian"`` the Jacobian batches hold ``chunk``
    steps of every rollout (``"auto"``: ``sim.jacobian_chunk_for_batch(N)``, the
    rule a batched study uses)."""
    m, target, ctrl, p = G.grasp_problem(fixed_tendons=fixed_tendons)
    out = {"variant": variant, "chunk": chunk, "batched": {}}
    t_start = time.perf_counter()
    for n in sizes:
        if time.perf_counter() - t_start > budget_s:
            out["batched"][str(n)] = {"skipped": "time budget"}
            continue
        pb = G.perturbed_params(p, n)
        bvg, c = G.batched_value_and_grad(m, target, ctrl, variant, n, chunk)
        try:
            t = G.time_calls({"b": lambda: bvg(pb)}, repeats=max(3, repeats // 2))["b"]
        except Exception as err:  # noqa: BLE001
            out["batched"][str(n)] = {"error": f"{type(err).__name__}: {str(err)[:200]}"}
            break
        out["batched"][str(n)] = {"median_s": t["median_s"], "first_s": t["first_s"], "jacobian_chunk": c,
                                  "rollouts_per_s": n / t["median_s"]}
        print(f"  MJX gradient N={n}: {n / t['median_s']:.3g} rollouts/s "
              f"({t['median_s'] * 1e3:.1f} ms, first {t['first_s']:.1f} s)", flush=True)
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", default="1,16,256,4096")
    ap.add_argument("--c-sizes", default=None, help="batch sizes for mujoco.rollout (default: --sizes)")
    ap.add_argument("--grad", action="store_true", help="also batched gradients")
    ap.add_argument("--grad-sizes", default="1,16,256")
    ap.add_argument("--grad-variant", default="remat", help="remat | jacobian | pipeline | fwdjac ...")
    ap.add_argument("--grad-chunk", default="auto",
                    help="jacobian variant: steps per Jacobian batch (auto: sim.jacobian_chunk_for_batch)")
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--threads", type=int, default=usable_cores())
    ap.add_argument("--time-budget", type=float, default=400.0, help="seconds per MJX sweep")
    ap.add_argument("--no-c", action="store_true")
    ap.add_argument("--no-forward", action="store_true")
    ap.add_argument("--fixed-tendons", action="store_true",
                    help="every part (C and MJX) on load_model(fixed_tendons=True): FS, IO, FP as fixed tendons")
    ap.add_argument("--out", help="results file (default: a new bench/results/forward_rollout_<machine>-<UTC time>.json; "
                                  "never an existing one)")
    args = ap.parse_args(argv)
    info = G.machine_info()
    try:
        out = G.result_path("forward_rollout", info, args.out)
    except ResultsExistError as err:
        sys.exit(f"error: {err}")
    res = {"machine": info, "note": G.NOTE_CPU if info["backend"] == "cpu" else "GPU: medians after warm-up",
           "command": " ".join(["python", *sys.argv]), "provenance": provenance(command_line("bench.forward_rollout", argv)),
           "n_steps": N_STEPS, "fixed_tendons": args.fixed_tendons}
    fixed = args.fixed_tendons
    sizes = [int(x) for x in args.sizes.split(",")]
    if not args.no_c:
        print("== C MuJoCo", flush=True)
        res["c"] = section_c([int(x) for x in (args.c_sizes or args.sizes).split(",")], args.repeats, args.threads,
                              fixed)
        print(f"  mj_step loop: {res['c']['step_loop']['steps_per_s']:.3g} steps/s", flush=True)
        write_json(out, res)
    if not args.no_forward:
        print("== MJX forward", flush=True)
        res["mjx_forward"] = section_mjx_forward(sizes, args.repeats, args.time_budget, fixed)
        write_json(out, res)
    if args.grad:
        print("== MJX batched gradient", flush=True)
        res["mjx_grad"] = section_mjx_grad([int(x) for x in args.grad_sizes.split(",")], args.repeats,
                                           args.time_budget, args.grad_variant, args.grad_chunk, fixed)
    write_json(out, res)
    print(f"wrote {out}")
    return res


if __name__ == "__main__":
    main()
