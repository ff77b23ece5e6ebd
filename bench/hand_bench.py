"""The hand's moment-arm table and its gradient speed beside the finger's (docs/hand.md,
docs/benchmarks.md).

    python -m bench.hand_bench --arms              # the table (C MuJoCo, a grid over the ranges)
    taskset -c 0 python -m bench.hand_bench --speed --repeats 5

Speed: ``jax.grad`` (reverse mode) of a scalar of the state after 1 s (1000 steps at 1 ms) of
tendon tensions, jitted, the median of ``--repeats`` calls after the first, for the finger
(``models/finger.xml``, :func:`mjx_finger.sim.rollout`) and the hand (``models/hand.xml``, four
fingers, and the two-finger hand; :func:`mjx_finger.hand.sim.rollout`), called in turn, and C
MuJoCo's forward rollout of the same 1 s for each.

The results go to a new ``bench/results/hand_bench-<UTC time>.json`` unless ``--out`` names a file
(never one that exists), with the command, the commit and the machine.
"""

from __future__ import annotations

import argparse
import itertools
import pathlib
import statistics
import sys
import time

import numpy as np

ROOT = pathlib.Path(__file__).resolve().parents[1]

import mujoco  # noqa: E402

from mjx_finger.io_utils import (ResultsExistError, new_results_path, provenance, refuse_overwrite,  # noqa: E402
                                 write_json)

LITERATURE_MM = {
    # (tendon, joint): (low, high) human index finger, approximate ranges after An et al. (1983),
    # J Biomech 16(6) 419-425, times 2 for the 2:1 replica; + flexes / abducts (radial)
    ("FS", "MCP"): (20.0, 28.0), ("FP", "MCP"): (18.0, 26.0), ("ED", "MCP"): (-20.0, -14.0),
    ("IOr", "MCP"): (6.0, 14.0), ("IOu", "MCP"): (8.0, 18.0),
    ("IOr", "MCP_abd"): (8.0, 16.0), ("IOu", "MCP_abd"): (-14.0, -6.0),
    ("FS", "MCP_abd"): (-4.0, 4.0), ("FP", "MCP_abd"): (-4.0, 4.0), ("ED", "MCP_abd"): (-4.0, 4.0),
}


def arms_table(finger: str = "index", n: int = 9) -> list[dict]:
    from mjx_finger.hand.model import load_hand

    m = load_hand()
    d = mujoco.MjData(m)
    joints = [f"{finger}_{j}" for j in ("MCP", "MCP_abd", "PIP", "DIP")]
    axes = [np.linspace(*m.jnt_range[m.joint(j).id], n) for j in joints]
    qadr = [m.joint(j).qposadr[0] for j in joints]
    dofs = [m.joint(j).dofadr[0] for j in joints]
    tendons = [f"{finger}_{t}" for t in ("FS", "IOr", "IOu", "FP", "ED")]
    tid = [m.tendon(t).id for t in tendons]
    jac = np.zeros((m.ntendon, m.nv))
    samples = []
    for q in itertools.product(*axes):
        d.qpos[:] = 0
        d.qpos[qadr] = q
        mujoco.mj_forward(m, d)
        mujoco.mju_sparse2dense(jac, d.ten_J, m.ten_J_rownnz, m.ten_J_rowadr, m.ten_J_colind)
        samples.append(-jac[np.ix_(tid, dofs)] * 1e3)
    samples = np.array(samples)
    d.qpos[:] = 0
    mujoco.mj_forward(m, d)
    mujoco.mju_sparse2dense(jac, d.ten_J, m.ten_J_rownnz, m.ten_J_rowadr, m.ten_J_colind)
    straight = -jac[np.ix_(tid, dofs)] * 1e3
    rows = []
    for ti, t in enumerate(tendons):
        for ji, j in enumerate(joints):
            a = samples[:, ti, ji]
            if np.abs(a).max() < 1e-9:
                continue
            key = (t.split("_", 1)[1], j.split("_", 1)[1])
            lit = LITERATURE_MM.get(key)
            rows.append({"tendon": key[0], "joint": key[1], "straight_mm": float(straight[ti, ji]),
                         "min_mm": float(a.min()), "max_mm": float(a.max()), "literature_mm": lit})
    return rows


def _c_rollout_s(m, ctrl, repeats):
    d = mujoco.MjData(m)
    times = []
    for _ in range(repeats):
        mujoco.mj_resetData(m, d)
        t0 = time.perf_counter()
        for row in ctrl:
            d.ctrl[:] = row
            mujoco.mj_step(m, d)
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def speed(repeats: int) -> dict:
    import jax
    from mujoco import mjx

    import mjx_finger  # noqa: F401  (float64)
    from mjx_finger.sim import rollout as finger_sim
    from mjx_finger.hand import sim as hand_sim
    from mjx_finger.hand.model import load_hand
    from mjx_finger.model.finger import load_model

    out = {}
    T = 1000
    t = np.arange(T) * 1e-3
    fm = load_model()
    forces = np.stack([5 + 5 * np.sin(2 * np.pi * t), 8.0 * (t > 0.3), 12 + 10 * np.sin(3 * t), 6 + 4 * np.cos(5 * t)], 1)
    fmx = finger_sim.to_mjx(fm)
    cases = {"finger": (fm, jax.jit(jax.grad(lambda f: finger_sim.rollout(fmx, f).q_rad[-1].sum())), forces)}
    for label, opts in (("hand2", {"fingers": ("index", "middle")}), ("hand4", {})):
        m = load_hand(**opts)
        mx = mjx.put_model(m)
        ctrl = np.tile(forces, (1, m.nu // 4 + 1))[:, : m.nu]
        cases[label] = (m, jax.jit(jax.grad(lambda c, mx=mx: hand_sim.rollout(mx, c)[0][-1].sum())), ctrl)
    for label, (m, g, arg) in cases.items():
        t0 = time.perf_counter()
        g(arg).block_until_ready()
        out[label] = {"nu": m.nu, "nv": m.nv, "compile_s": time.perf_counter() - t0, "gradient_s": [], "c_forward_s": []}
        print(label, "compiled", round(out[label]["compile_s"], 1), flush=True)
    for _ in range(repeats):  # interleaved: the machine's load hits every case alike
        for label, (m, g, arg) in cases.items():
            t0 = time.perf_counter()
            g(arg).block_until_ready()
            out[label]["gradient_s"].append(time.perf_counter() - t0)
            out[label]["c_forward_s"].append(_c_rollout_s(m, arg, 1))
    for label in cases:
        out[label]["gradient_ms"] = 1e3 * statistics.median(out[label]["gradient_s"])
        out[label]["c_forward_ms"] = 1e3 * statistics.median(out[label]["c_forward_s"])
        out[label]["gradient_vs_finger"] = out[label]["gradient_ms"] / out["finger"]["gradient_ms"]
        print(label, {k: v for k, v in out[label].items() if not isinstance(v, list)}, flush=True)
    out["load_average"] = list(__import__("os").getloadavg())
    out["backend"] = jax.default_backend()
    out["devices"] = [f"{d.platform}: {d.device_kind}" for d in jax.devices()]
    return out


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--arms", action="store_true")
    p.add_argument("--speed", action="store_true")
    p.add_argument("--repeats", type=int, default=5)
    p.add_argument("--out", type=pathlib.Path, default=None)
    args = p.parse_args(argv)
    try:
        out = refuse_overwrite(args.out or new_results_path(ROOT / "bench" / "results", "hand_bench"))
    except ResultsExistError as err:
        sys.exit(f"error: {err}")
    record = {"provenance": provenance(" ".join(["python -m bench.hand_bench", *(argv or sys.argv[1:])]))}
    if args.arms:
        rows = arms_table()
        record["arms"] = rows
        print("| tendon | joint | straight (mm) | min (mm) | max (mm) | literature (mm, 2:1) |")
        print("|---|---|---|---|---|---|")
        for r in rows:
            lit = "" if r["literature_mm"] is None else f"{r['literature_mm'][0]:+.0f} .. {r['literature_mm'][1]:+.0f}"
            print(f"| {r['tendon']} | {r['joint']} | {r['straight_mm']:+.2f} | {r['min_mm']:+.2f} | {r['max_mm']:+.2f} | {lit} |")
    if args.speed:
        record["speed"] = speed(args.repeats)
    write_json(out, record)
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
