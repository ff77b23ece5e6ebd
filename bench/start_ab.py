"""Start-up of ``python -m train grasp`` for two checkouts, interleaved (A/B).

Each run is a fresh process of ``bench/compile_time.py``'s training child (process start
to the end of L-BFGS step 1) from the checkout's own folder, the two alternated (A B, B A,
...) so that the shared VM's drift hits both alike.  ``--warm`` (default): each side
fills its own cache folder once, then every run reads it; ``--cold``: the side's cache
folder is emptied before every run.  Medians and every figure go to ``--out``.

    python bench/start_ab.py --before ../wt_head --after . [--before-pythonpath DIR]
        [--before-args "..."] [--after-args "..."] [--cold] [--runs 5] [--out FILE.json]

``--before-args`` / ``--after-args``: more options of ``python -m train grasp`` for that side
(e.g. ``--after . --after-args "--gradient inline"`` compares two options of one checkout).

``--before-pythonpath`` puts a folder first on the before side's ``PYTHONPATH`` (e.g. a
``pip install --target`` of another ``ml_dtypes``), so a dependency's version can be
compared too; each side's ``ml_dtypes`` version and package path are recorded.
"""

from __future__ import annotations

import argparse
import os
import pathlib
import shlex
import shutil
import statistics
import subprocess
import sys
import tempfile
import time

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))
from compile_time import TRAIN_CHILD, first_step_times  # noqa: E402

WHO = "import ml_dtypes, sys, mjx_finger; print('WHO', ml_dtypes.__version__, mjx_finger.__file__, file=sys.stderr)\n"


def run_once(root: pathlib.Path, cache: pathlib.Path, out_dir: pathlib.Path, pythonpath: str | None, cold: bool,
             extra_args: tuple[str, ...] = ()) -> dict:
    if cold:
        shutil.rmtree(cache, ignore_errors=True)
    env = dict(os.environ, BENCH_ROOT=str(root), PYTHONPATH=os.pathsep.join(filter(None, [pythonpath, str(root)])))
    env["BENCH_T0"] = repr(time.time())
    p = subprocess.run([sys.executable, "-c", WHO + TRAIN_CHILD, "grasp", "--steps", "1", "--no-video", "--quiet",
                        "--out", str(out_dir), "--cache-dir", str(cache), *extra_args], env=env, capture_output=True, text=True,
                       cwd=root, timeout=900)
    if p.returncode != 0:
        raise RuntimeError(f"run in {root} failed ({p.returncode}): {p.stderr[-2000:]}")
    who = next(ln for ln in p.stderr.splitlines() if ln.startswith("WHO")).split()
    return dict(first_step_times(p.stdout), ml_dtypes=who[1], package=who[2])


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--before", required=True, help="checkout A (its folder)")
    ap.add_argument("--after", required=True, help="checkout B (its folder)")
    ap.add_argument("--before-pythonpath", help="a folder put first on A's PYTHONPATH")
    ap.add_argument("--after-pythonpath", help="a folder put first on B's PYTHONPATH")
    ap.add_argument("--before-args", default="", help="more options of python -m train grasp for A")
    ap.add_argument("--after-args", default="", help="more options of python -m train grasp for B")
    ap.add_argument("--cold", action="store_true", help="empty each side's cache before every run")
    ap.add_argument("--runs", type=int, default=5, help="runs per side (default 5)")
    ap.add_argument("--out", help="write the figures here (JSON)")
    args = ap.parse_args(argv)
    sides = {"before": (pathlib.Path(args.before).resolve(), args.before_pythonpath),
             "after": (pathlib.Path(args.after).resolve(), args.after_pythonpath)}
    extra = {"before": tuple(shlex.split(args.before_args)), "after": tuple(shlex.split(args.after_args))}
    for name, (root, _) in sides.items():
        if not (root / "mjx_finger" / "__init__.py").exists():
            ap.error(f"--{name} {root}: not a checkout of this repository (no mjx_finger/__init__.py)")
    work = pathlib.Path(tempfile.mkdtemp(prefix="start_ab_"))
    try:
        results = {name: [] for name in sides}
        if not args.cold:
            for name, (root, pp) in sides.items():  # fill each side's cache
                run_once(root, work / f"cache_{name}", work / f"run_{name}", pp, cold=False, extra_args=extra[name])
        for i in range(args.runs):
            for name in (list(sides) if i % 2 == 0 else list(sides)[::-1]):
                root, pp = sides[name]
                r = run_once(root, work / f"cache_{name}", work / f"run_{name}", pp, cold=args.cold, extra_args=extra[name])
                results[name].append(r)
                print(f"{name}: start of step 1 {r['to_first_step_start_s']:.2f} s, end {r['to_first_step_s']:.2f} s "
                      f"(ml_dtypes {r['ml_dtypes']})", flush=True)
        summary = {"mode": "cold" if args.cold else "warm", "command": " ".join(["python", *sys.argv]), "sides": {}}
        for name, runs in results.items():
            summary["sides"][name] = {
                "checkout": str(sides[name][0]), "pythonpath_first": sides[name][1], "args": list(extra[name]),
                "runs": runs,
                "median_to_first_step_s": statistics.median(r["to_first_step_s"] for r in runs),
                "median_to_first_step_start_s": statistics.median(r["to_first_step_start_s"] for r in runs)}
            s = summary["sides"][name]
            print(f"{name}: median {s['median_to_first_step_s']:.2f} s to the end of step 1 "
                  f"({s['median_to_first_step_start_s']:.2f} s to its start)")
        if args.out:
            sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1]))
            from mjx_finger.io_utils import write_json

            write_json(args.out, summary)
    finally:
        shutil.rmtree(work, ignore_errors=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
