"""The hand's moment-arm table and its gradient speed beside the finger's (docs/hand.md,
docs/benchmarks.md).

    python -m bench.hand_bench --arms              # the table (C MuJoCo, a grid over the ranges)
    taskset -c 0 python -m bench.hand_bench --speed --repeats 5
    python -m bench.hand_bench --batched 1,256,2048      # the trainer's batched hand gradient

Speed: ``jax.grad`` (reverse mode) of a scalar of the state after 1 s (1000 steps at 1 ms) of
tendon tensions, jitted, the median of ``--repeats`` calls after the first, for the finger
(``models/finger.xml``, :func:`mjx_finger.sim.rollout`) and the hand (``models/hand.xml``, four
fingers, and the two-finger hand; :func:`mjx_finger.hand.sim.rollout`), called in turn; C
MuJoCo's forward rollout of the same 1 s for each; and the C peer's gradient of the same scalar
(:func:`c_peer_gradient`: ``mj_step`` with ``mjd_transitionFD`` Jacobians and a backward pass,
one thread), with its relative difference from the MJX gradient where the tensions are inside
their range.

Batched: the hand trainer's value and gradient (:mod:`mjx_finger.hand.training`, the spline,
the independence task's 1 s at 2 ms, two fingers with keys), ``jax.vmap``-ed over N random starts
and jitted, on the default device: compile time and the median of ``--repeats`` calls, as
gradients per second; beside it the C peer's gradient of the same problem (one thread).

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


def c_peer_gradient(m, ctrl: np.ndarray, n_steps: int, qpos_dofs, eps: float = 1e-6) -> np.ndarray:
    """``d (sum of qpos[qpos_dofs] after n_steps steps) / d ctrl [T, nu]`` with C MuJoCo: each step's
    ``A_k = dx_{k+1}/dx_k``, ``B_k = dx_{k+1}/du_k`` by ``mjd_transitionFD`` (centred, ``eps``), then
    ``lam_n = g``, ``dL/du_k = B_k^T lam_{k+1}``, ``lam_k = A_k^T lam_{k+1}``.  ``qpos_dofs``: hinge or
    slide joints' dof indices (their qpos tangent is their dof); rows ``>= n_steps`` get 0."""
    d = mujoco.MjData(m)
    nx = 2 * m.nv + m.na
    A, B = np.zeros((n_steps, nx, nx)), np.zeros((n_steps, nx, m.nu))
    for k in range(n_steps):
        d.ctrl[:] = ctrl[k]
        mujoco.mjd_transitionFD(m, d, eps, 1, A[k], B[k], None, None)
        mujoco.mj_step(m, d)
    lam = np.zeros(nx)
    lam[np.asarray(qpos_dofs)] = 1.0
    grad = np.zeros((len(ctrl), m.nu))
    for k in range(n_steps - 1, -1, -1):
        grad[k] = B[k].T @ lam
        lam = A[k].T @ lam
    return grad


def _timed(fn, repeats: int = 1):
    times, value = [], None
    for _ in range(repeats):
        t0 = time.perf_counter()
        value = fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times), value


def speed(repeats: int) -> dict:
    import jax
    from mujoco import mjx

    import mjx_finger  # noqa: F401  (float64)
    from mjx_finger.sim import rollout as finger_sim
    from mjx_finger.hand import sim as hand_sim
    from mjx_finger.hand.model import load_hand
    from mjx_finger.model.finger import load_model
    from mjx_finger.model.fixed_tendons import actuator_force_columns, ctrl_from_forces

    out = {}
    T = 1000
    t = np.arange(T) * 1e-3
    fm = load_model()
    forces = np.stack([5 + 5 * np.sin(2 * np.pi * t), 8.0 * (t > 0.3), 12 + 10 * np.sin(3 * t), 6 + 4 * np.cos(5 * t)], 1)
    fmx = finger_sim.to_mjx(fm)
    cases = {"finger": (fm, jax.jit(jax.grad(lambda f: finger_sim.rollout(fmx, f).q_rad[-1].sum())), forces)}
    # the C peer of each case: (ctrl [T, nu], steps that reach the scalar, its dofs, dL/dctrl -> dL/darg)
    columns = actuator_force_columns(fm)
    to_forces = np.eye(4) if columns is None else np.eye(4)[columns]
    peers = {"finger": (np.stack([ctrl_from_forces(f, columns) for f in forces]), T - 1,  # q_rad[-1]: before the last force
                        [fm.joint(j).dofadr[0] for j in ("MCP", "PIP", "DIP")], lambda g: g @ to_forces)}
    for label, opts in (("hand2", {"fingers": ("index", "middle")}), ("hand4", {})):
        m = load_hand(**opts)
        mx = mjx.put_model(m)
        ctrl = np.tile(forces, (1, m.nu // 4 + 1))[:, : m.nu]
        cases[label] = (m, jax.jit(jax.grad(lambda c, mx=mx: hand_sim.rollout(mx, c)[0][-1].sum())), ctrl)
        peers[label] = (ctrl, T, list(range(m.nv)), lambda g: g)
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
    for label, (m, g, arg) in cases.items():  # the C peer, one thread: slow, so fewer calls
        ctrl, n, dofs, back = peers[label]
        peer_s, grad_c = _timed(lambda: back(c_peer_gradient(m, ctrl, n, dofs)), max(1, min(repeats, 3)))
        grad_mjx = np.asarray(g(arg))
        # compared where the tension is inside its range: at a bound (a tension 0) C MuJoCo's
        # finite differences are one-sided while jnp.clip's derivative there is half of it
        inside = (arg > 1e-9) & (arg < m.actuator_ctrlrange[: arg.shape[1], 1] - 1e-9)
        diff = np.where(inside, grad_c - grad_mjx, 0.0)
        out[label]["c_peer_ms"] = 1e3 * peer_s
        out[label]["c_peer_vs_mjx_rel_err"] = float(np.linalg.norm(diff) / np.linalg.norm(np.where(inside, grad_mjx, 0)))
    for label in cases:
        out[label]["gradient_ms"] = 1e3 * statistics.median(out[label]["gradient_s"])
        out[label]["c_forward_ms"] = 1e3 * statistics.median(out[label]["c_forward_s"])
        out[label]["gradient_vs_finger"] = out[label]["gradient_ms"] / out["finger"]["gradient_ms"]
        out[label]["c_peer_vs_gradient"] = out[label]["c_peer_ms"] / out[label]["gradient_ms"]
        print(label, {k: v for k, v in out[label].items() if not isinstance(v, list)}, flush=True)
    out["load_average"] = list(__import__("os").getloadavg())
    out["backend"] = jax.default_backend()
    out["devices"] = [f"{d.platform}: {d.device_kind}" for d in jax.devices()]
    return out


def batched(sizes: list[int], repeats: int) -> dict:
    import jax

    import mjx_finger  # noqa: F401  (float64)
    from mjx_finger.hand.training import HandTrainConfig, build

    problem = build(HandTrainConfig(controller="spline", cache_dir=""))
    vg = jax.jit(jax.vmap(jax.value_and_grad(problem.loss)))
    rows = []
    for n in sizes:
        keys = jax.random.split(jax.random.PRNGKey(0), n)
        params = jax.vmap(problem.controller.random_init)(keys)
        weight = jax.numpy.ones(n)
        t0 = time.perf_counter()
        try:
            jax.block_until_ready(vg(params, weight))
        except jax.errors.JaxRuntimeError as err:  # out of the device's memory: recorded, the larger sizes skipped
            rows.append({"n": n, "error": str(err).splitlines()[0][:300]})
            print(rows[-1], flush=True)
            break
        compile_s = time.perf_counter() - t0
        times = []
        for _ in range(repeats):
            t0 = time.perf_counter()
            value, _ = jax.block_until_ready(vg(params, weight))
            times.append(time.perf_counter() - t0)
        call_s = statistics.median(times)
        rows.append({"n": n, "compile_s": compile_s, "call_s": call_s, "gradients_per_s": n / call_s,
                     "finite": bool(np.isfinite(np.asarray(value)).all())})
        print(rows[-1], flush=True)
    # the C peer on the same problem, one thread: the first random start's tensions, all 500 steps
    ctrl = problem.ctrl_n(jax.tree_util.tree_map(lambda x: x[0], params))
    peer_s, _ = _timed(lambda: c_peer_gradient(problem.model, ctrl, len(ctrl), list(range(problem.model.nv))),
                       max(1, min(repeats, 3)))
    print({"c_peer_s": peer_s}, flush=True)
    return {"rows": rows, "c_peer_s": peer_s, "c_peer_gradients_per_s_one_thread": 1.0 / peer_s,
            "cpu_cores": __import__("os").cpu_count(), "backend": jax.default_backend(),
            "devices": [f"{d.platform}: {d.device_kind}" for d in jax.devices()]}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--arms", action="store_true")
    p.add_argument("--speed", action="store_true")
    p.add_argument("--batched", default=None, help="batch sizes of the trainer's hand gradient, e.g. 1,256,2048")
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
    if args.batched:
        record["batched"] = batched([int(x) for x in args.batched.split(",")], args.repeats)
    write_json(out, record)
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
