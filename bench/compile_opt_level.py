"""XLA:CPU compile time and run time of the trainer's value and gradient at several
compiler options, all from one lowering (so tracing is paid once), and the gradient's
difference from the first variant's.

    python bench/compile_opt_level.py [--task grasp] [--controller ctrnn]
        [--variants ";xla_backend_optimization_level=0;xla_backend_optimization_level=1"]
        [--repeats 5] [--json FILE]

A variant is ``key=value[,key=value]`` of XLA debug options (empty: the defaults); each
compiles the same lowered program (``Lowered.compile(compiler_options=...)``), then runs it
``--repeats`` times (median).  No persistent cache.  Why the test suite compiles at -O0
(``tests/conftest.py``): docs/benchmarks.md, "CPU, stop 33".
"""

from __future__ import annotations

import argparse
import json
import pathlib
import sys
import time

import numpy as np

ROOT = pathlib.Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))


def parse_variant(text: str) -> dict:
    opts = {}
    for item in filter(None, text.split(",")):
        key, _, value = item.partition("=")
        if value in ("true", "false"):
            opts[key] = value == "true"
        else:
            opts[key] = int(value) if value.lstrip("-").isdigit() else value
    return opts


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--task", default="grasp")
    ap.add_argument("--controller", default="ctrnn")
    ap.add_argument("--variants", default=";xla_backend_optimization_level=0;xla_backend_optimization_level=1")
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--json", help="write the figures here")
    args = ap.parse_args(argv)

    import jax

    import mjx_finger  # noqa: F401
    from mjx_finger.train.loop import TrainConfig, build, initial_params

    setup = build(TrainConfig(task=args.task, out="/tmp/compile_opt_level", controller=args.controller,
                              video=False, cache_dir=""))
    params = initial_params(setup)
    t0 = time.perf_counter()
    lowered = jax.jit(jax.value_and_grad(setup.loss_fn)).trace(params).lower()
    rows = {"task": args.task, "controller": args.controller, "trace_lower_s": time.perf_counter() - t0,
            "device": jax.devices()[0].device_kind, "variants": []}
    print(f"trace + lower {rows['trace_lower_s']:.1f} s", flush=True)
    first = None
    for text in args.variants.split(";"):
        opts = parse_variant(text)
        t0 = time.perf_counter()
        exe = lowered.compile(compiler_options=opts) if opts else lowered.compile()
        compile_s = time.perf_counter() - t0
        value, grad = jax.block_until_ready(exe(params))
        times = []
        for _ in range(args.repeats):
            t0 = time.perf_counter()
            jax.block_until_ready(exe(params))
            times.append(time.perf_counter() - t0)
        g = np.concatenate([np.ravel(x) for x in jax.tree_util.tree_leaves(grad)])
        first = g if first is None else first
        rel = float(np.linalg.norm(g - first) / np.linalg.norm(first))
        row = {"options": text or "default", "compile_s": compile_s, "run_ms": 1e3 * float(np.median(times)),
               "loss": float(value), "grad_rel_diff_vs_first": rel}
        rows["variants"].append(row)
        print(f"{row['options']}: compile {compile_s:.1f} s, run {row['run_ms']:.1f} ms, loss {row['loss']:.12g}, "
              f"gradient vs the first {rel:.1e}", flush=True)
    if args.json:
        from mjx_finger.io_utils import write_json

        write_json(args.json, rows)
    return 0


if __name__ == "__main__":
    sys.exit(main())
