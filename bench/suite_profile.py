"""Where the test suite's time goes: JAX's trace, lowering and XLA compile seconds per test.

Runs the suite as CI does (``pytest -q -n 2 --dist loadgroup``) with every Python process it
starts logging JAX's own compile events (``jax.monitoring``: ``jaxpr_trace_duration``,
``jaxpr_to_mlir_module_duration``, ``backend_compile_duration``, the compilation cache's reads)
and each worker logging when each test (its fixtures included) starts and ends.  An event falls
to the test its worker was running at that moment, also when a command the test started
logged it.  Nested events (a jit traced inside a trace) are counted once (the union of their
intervals).  Prints the tests by wall time with their trace / lower / compile seconds, the
totals, and how many programs took over 5 s to compile, and writes them (with the command, the
commit and the machine) to a new ``bench/results/suite_profile-<UTC time>.json`` unless ``--json``
names a file (never one that exists).

For CI's figures run it on a clean clone (an empty compilation cache and no stored traces):

    git clone -q . /tmp/profile && cd /tmp/profile && bash scripts/setup.sh
    CI=true python -m bench.suite_profile [--json FILE.json] [-- PYTEST ARGS]
"""

from __future__ import annotations

import argparse
import collections
import os
import pathlib
import subprocess
import sys
import tempfile
import time

ROOT = pathlib.Path(__file__).resolve().parents[1]

EVENTS = ("jaxpr_trace_duration", "jaxpr_to_mlir_module_duration", "backend_compile_duration",
          "cache_retrieval_time_sec")
COLUMNS = ("trace_s", "lower_s", "compile_s", "cache_read_s")
BIG_COMPILE_S = 5.0

SITECUSTOMIZE = '''
import os, sys, time
_dir = os.environ.get("SUITE_PROFILE_DIR")
if _dir:
    _log = open(os.path.join(_dir, f"events_{os.getpid()}.txt"), "a", buffering=1)
    _log.write(f"start {os.getppid()}\\n")
    try:
        import jax.monitoring

        def _record(name, seconds, **_):
            if name.startswith(("/jax/core/compile/", "/jax/compilation_cache/")):
                _log.write(f"event {name.rsplit('/', 1)[-1]} {time.time()} {seconds}\\n")

        jax.monitoring.register_event_duration_secs_listener(_record)
    except Exception:  # a process without JAX logs nothing
        pass
    import atexit
    atexit.register(_log.close)
'''

PLUGIN = '''
import os, time

_LOGGING = [True]

def pytest_configure(config):
    # under pytest-xdist the controller sees every worker's tests too: only the workers log
    _LOGGING[0] = hasattr(config, "workerinput") or not getattr(config.option, "numprocesses", None)

def _note(kind, nodeid):
    if not _LOGGING[0]:
        return
    with open(os.path.join(os.environ["SUITE_PROFILE_DIR"], f"tests_{os.getpid()}.txt"), "a") as f:
        f.write(f"{kind} {time.time()} {nodeid}\\n")

def pytest_runtest_logstart(nodeid, location):
    _note("begin", nodeid)

def pytest_runtest_logfinish(nodeid, location):
    _note("finish", nodeid)
'''


def read_logs(folder: pathlib.Path):
    """``(parents, events, tests)``: each process's parent pid, its ``(name, end_time, seconds)``
    events, and each worker's ``(begin, end, nodeid)`` rows."""
    parents, events, tests = {}, collections.defaultdict(list), {}
    for path in folder.glob("events_*.txt"):
        pid = int(path.stem.split("_")[1])
        for line in path.read_text().splitlines():
            kind, *rest = line.split()
            if kind == "start":
                parents[pid] = int(rest[0])
            elif kind == "event":
                events[pid].append((rest[0], float(rest[1]), float(rest[2])))
    for path in folder.glob("tests_*.txt"):
        begun, rows = {}, []
        for line in path.read_text().splitlines():
            kind, t, node = line.split(" ", 2)
            if kind == "begin":
                begun[node] = float(t)
            else:
                rows.append((begun.pop(node), float(t), node))
        tests[int(path.stem.split("_")[1])] = rows
    return parents, events, tests


def union_s(intervals) -> float:
    """Seconds covered by ``(start, end)`` intervals (nested events counted once)."""
    total, reached = 0.0, float("-inf")
    for a, b in sorted(intervals):
        if b > reached:
            total += b - max(a, reached)
            reached = b
    return total


def attribute(parents, events, tests) -> tuple[list[dict], int, float]:
    """Per test: wall seconds and the union of each event kind's intervals; the number of
    compiles over :data:`BIG_COMPILE_S` and their seconds."""
    def worker_of(pid):
        for _ in range(20):  # a command a test started, or one that command started
            if pid in tests or pid not in parents:
                break
            pid = parents[pid]
        return pid if pid in tests else None

    spans = collections.defaultdict(lambda: collections.defaultdict(list))
    big_n, big_s = 0, 0.0
    for pid, evs in events.items():
        rows = tests.get(worker_of(pid), [])
        for name, end, seconds in evs:
            if name == "backend_compile_duration" and seconds > BIG_COMPILE_S:
                big_n, big_s = big_n + 1, big_s + seconds
            node = next((n for a, b, n in rows if a <= end <= b + 1e-3), None)
            if node is not None and name in EVENTS:
                spans[node][name].append((end - seconds, end))
    table = []
    for rows in tests.values():
        for a, b, node in rows:
            table.append({"test": node, "wall_s": b - a,
                          **{c: union_s(spans[node][e]) for c, e in zip(COLUMNS, EVENTS)}})
    return sorted(table, key=lambda r: -r["wall_s"]), big_n, big_s


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--json", default=None, help="write the table and totals here (default: a new "
                    "bench/results/suite_profile-<UTC time>.json; never an existing one)")
    ap.add_argument("--top", type=int, default=30, help="tests to print")
    ap.add_argument("pytest_args", nargs="*", help="after --: pytest's arguments (default: CI's)")
    a = ap.parse_args()
    from mjx_finger.io_utils import (ResultsExistError, command_line, new_results_path, provenance, refuse_overwrite,
                                     write_json)

    try:
        out = refuse_overwrite(a.json or new_results_path(ROOT / "bench" / "results", "suite_profile"))
    except ResultsExistError as err:
        sys.exit(f"error: {err}")
    prov = provenance(command_line("bench.suite_profile"))
    with tempfile.TemporaryDirectory(prefix="suite_profile_") as tmp:
        folder = pathlib.Path(tmp)
        (folder / "sitecustomize.py").write_text(SITECUSTOMIZE)
        (folder / "suite_profile_plugin.py").write_text(PLUGIN)
        env = dict(os.environ, SUITE_PROFILE_DIR=tmp,
                   PYTHONPATH=os.pathsep.join([tmp, *filter(None, [os.environ.get("PYTHONPATH")])]))
        args = a.pytest_args or ["-q", "-n", "2", "--dist", "loadgroup"]
        t0 = time.perf_counter()
        rc = subprocess.call([sys.executable, "-m", "pytest", "-p", "suite_profile_plugin", *args], cwd=ROOT, env=env)
        wall_s = time.perf_counter() - t0
        table, big_n, big_s = attribute(*read_logs(folder))
    totals = {c: sum(r[c] for r in table) for c in ("wall_s", *COLUMNS)}
    print(f"\n{'wall':>7} {'trace':>7} {'lower':>7} {'compile':>7} {'cache':>6}  test (seconds)")
    for r in table[:a.top]:
        print(f"{r['wall_s']:7.1f} {r['trace_s']:7.1f} {r['lower_s']:7.1f} {r['compile_s']:7.1f} "
              f"{r['cache_read_s']:6.1f}  {r['test']}")
    print(f"{len(table)} tests, {totals['wall_s']:.0f} s in tests over all workers (pytest ran {wall_s:.0f} s): "
          f"trace {totals['trace_s']:.0f} s, lowering {totals['lower_s']:.0f} s, XLA compile "
          f"{totals['compile_s']:.0f} s, cache reads {totals['cache_read_s']:.0f} s; "
          f"{big_n} compiles over {BIG_COMPILE_S:.0f} s took {big_s:.0f} s")
    write_json(out, {"pytest_args": args, "returncode": rc, "pytest_wall_s": wall_s, "totals": totals,
                     "compiles_over_5s": big_n, "compiles_over_5s_s": big_s, "tests": table,
                     "provenance": prov})
    print(f"wrote {out}")
    return rc


if __name__ == "__main__":
    sys.exit(main())
