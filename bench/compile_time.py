"""Compile time: cold first call vs a fresh process with JAX's persistent cache warm.

Issue #8, item 4.  Every measurement is a fresh Python process (so nothing is
cached in memory), timed from just before the process is started:

* ``gradient``: build the grasp CTRNN problem and make the first loss + gradient
  call of the MJX gradient the trainer runs (``bench/gradient_iteration.py``'s ``jacobian``), with the
  compilation cache off (cold), then twice with a fresh cache folder (the first
  fills it, the second reads it: warm).  The child also reports the compile time
  alone (``jit(...).lower(...).compile()``).
* ``train``: ``python -m train grasp --steps 1 --no-video --quiet`` (the default
  spline controller, tip loss, L-BFGS), time from the process start to the end of
  the first optimiser step (the update call returning), cold (empty cache folder)
  and warm (the same folder again).  This is the training command's start-up.

Each warm measurement is repeated ``--repeats`` times (median).  The cache
folders are temporary (deleted afterwards); the user's default cache is not touched.

Usage::  python -m bench.compile_time [--repeats 3] [--out FILE.json]

The results go to a new ``bench/results/compile_time_<machine>-<UTC time>.json`` unless ``--out``
names a file (never one that exists), with the command, the commit and the machine.
"""

from __future__ import annotations

import argparse
import json
import os
import pathlib
import statistics
import subprocess
import sys
import tempfile
import time

ROOT = pathlib.Path(__file__).resolve().parents[1]

GRADIENT_CHILD = r"""
import json, os, sys, time
T0 = float(os.environ["BENCH_T0"])
import jax
cache = os.environ.get("BENCH_CACHE", "")
if cache:
    from mjx_finger.io_utils import enable_compilation_cache
    enable_compilation_cache(cache)
from bench import gradient_iteration as G
t_import = time.time() - T0
m, target, ctrl, p = G.grasp_problem()
f = jax.jit(jax.value_and_grad(G.mjx_loss_fn(m, target, ctrl, "jacobian")))
t1 = time.perf_counter()
compiled = f.lower(p).compile()
t_compile = time.perf_counter() - t1
jax.block_until_ready(compiled(p))
print("RESULT " + json.dumps({"to_first_grad_s": time.time() - T0, "compile_s": t_compile, "import_s": t_import,
                             "xla_flags": os.environ.get("XLA_FLAGS", "")}))
"""

TRAIN_CHILD = r"""
import os, sys, time
T0 = float(os.environ["BENCH_T0"])
import jax
import mjx_finger.train.loop as L
_orig = L.make_update
def _make_update(setup):
    update = _orig(setup)
    calls = []
    class Timed:  # the update, its first call timed (status, prefetch ... passed through)
        def __getattr__(self, name):
            return getattr(update, name)
        def __call__(self, *args):
            if not calls:
                print("FIRST_STEP_START %.6f" % (time.time() - T0), flush=True)
            out = update(*args)
            if not calls:
                jax.block_until_ready(out)
                print("FIRST_STEP_DONE %.6f" % (time.time() - T0), flush=True)
            calls.append(1)
            return out
    return Timed()
L.make_update = _make_update
from mjx_finger.train.__main__ import main
sys.exit(main(sys.argv[1:]))
"""


def _run(code: str, args=(), env_extra=None, timeout=900) -> tuple[str, float]:
    env = dict(os.environ, BENCH_ROOT=str(ROOT), PYTHONPATH=str(ROOT), **(env_extra or {}))
    env["BENCH_T0"] = repr(time.time())
    t0 = time.perf_counter()
    p = subprocess.run([sys.executable, "-c", code, *args], env=env, capture_output=True, text=True,
                       timeout=timeout, cwd=ROOT)
    wall = time.perf_counter() - t0
    if p.returncode != 0:
        raise RuntimeError(f"child failed ({p.returncode}): {p.stderr[-2000:]}")
    return p.stdout, wall


def gradient_start(cache: str) -> dict:
    out, wall = _run(GRADIENT_CHILD, env_extra={"BENCH_CACHE": cache})
    line = next(ln for ln in out.splitlines() if ln.startswith("RESULT "))
    return dict(json.loads(line[7:]), process_wall_s=wall)


def train_start(cache: str, run_dir: str) -> dict:
    out, wall = _run(TRAIN_CHILD, ["grasp", "--steps", "1", "--no-video", "--quiet", "--out", run_dir,
                                   "--cache-dir", cache])
    return dict(first_step_times(out), process_wall_s=wall)


def first_step_times(stdout: str) -> dict:
    """``to_first_step_start_s`` and ``to_first_step_s`` from :data:`TRAIN_CHILD`'s output."""
    lines = stdout.splitlines()
    start = next(ln for ln in lines if ln.startswith("FIRST_STEP_START"))
    done = next(ln for ln in lines if ln.startswith("FIRST_STEP_DONE"))
    return {"to_first_step_s": float(done.split()[1]), "to_first_step_start_s": float(start.split()[1])}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--out", help="results file (default: a new bench/results/compile_time_<machine>-<UTC time>.json; "
                                  "never an existing one)")
    ap.add_argument("--parts", default="gradient,train", help="comma-separated: gradient, train")
    args = ap.parse_args(argv)
    parts = set(args.parts.split(","))
    from bench import gradient_iteration as G
    from mjx_finger.io_utils import ResultsExistError, command_line, provenance, write_json

    info = G.machine_info()
    try:
        out = G.result_path("compile_time", info, args.out)
    except ResultsExistError as err:
        sys.exit(f"error: {err}")
    res = {"machine": info, "note": G.NOTE_CPU, "command": " ".join(["python", *sys.argv]),
           "provenance": provenance(command_line("bench.compile_time", argv))}
    with tempfile.TemporaryDirectory(prefix="mjxf_bench_cache_") as tmp:
        if "gradient" in parts:
            g_cache = os.path.join(tmp, "grad")
            print("== gradient: cold (no cache)", flush=True)
            res["gradient"] = {"cold_no_cache": gradient_start("")}
            res["gradient"]["cold_empty_cache"] = gradient_start(g_cache)
            warm = [gradient_start(g_cache) for _ in range(args.repeats)]
            res["gradient"]["warm"] = warm
            res["gradient"]["warm_median_to_first_grad_s"] = statistics.median(w["to_first_grad_s"] for w in warm)
            print(f"  cold {res['gradient']['cold_no_cache']['to_first_grad_s']:.1f} s, "
                  f"warm {res['gradient']['warm_median_to_first_grad_s']:.1f} s", flush=True)
        if "train" in parts:
            print("== python -m train grasp: cold / warm cache", flush=True)
            t_cache = os.path.join(tmp, "train")
            res["train"] = {"cold": train_start(t_cache, os.path.join(tmp, "run0"))}
            warm = [train_start(t_cache, os.path.join(tmp, f"run{i + 1}")) for i in range(args.repeats)]
            res["train"]["warm"] = warm
            res["train"]["warm_median_to_first_step_s"] = statistics.median(w["to_first_step_s"] for w in warm)
            print(f"  cold {res['train']['cold']['to_first_step_s']:.1f} s, "
                  f"warm {res['train']['warm_median_to_first_step_s']:.1f} s", flush=True)
    write_json(out, res)
    print(f"wrote {out}")
    return res


if __name__ == "__main__":
    main()
