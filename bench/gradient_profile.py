"""Where a batched gradient's time goes, per rollout step, and float32's gradient beside float64's.

The problem is ``bench.gradient_iteration``'s (the 1 s grasp, the thesis CTRNN, angle loss,
fixed tendons unless ``--spatial-tendons``), batched over ``N`` parameter sets with ``vmap``.
Each part is its own compiled program, timed as a median after a warm-up call; a part's
figure is its wall divided by ``N x T`` (nanoseconds per rollout step):

* ``forward``: the rollout's value (kinematics, dynamics, the constraint solve, integration);
* ``forward_unconstrained``: the same model with its constraints disabled (no joint limits, no
  contact: the solve skipped), so ``forward - forward_unconstrained`` is the constraint solve;
* ``jacobians``: a forward pass keeping the states, then the ``jacobian`` rule's per-step
  forward-mode Jacobians of them (``mjx_finger.sim.adjoint``, the chunking a batched study
  uses), so ``jacobians - forward`` is the Jacobians;
* ``jacobian_rule`` / ``remat_rule``: the whole value and gradient under each rule
  (``sim.rollout(..., gradient="jacobian" | "remat")``); the adjoint recursion and the loss's
  own gradient are what ``jacobian_rule`` spends beyond ``jacobians``, the backward
  pass of ``remat_rule`` (each step recomputed, then its VJP) what it spends beyond ``forward``.

``--float32-lanes K`` also computes the ``remat`` gradient of ``K`` lanes in a child process
with ``MJX_FINGER_X64=0`` (float32 throughout) and compares it with the float64 gradient and
with float64 central differences along a random direction per lane (``eps`` 1e-5 and 1e-6;
a lane *matches* where its directional derivative is within 1e-3, relative, of the difference
at 1e-6, the criterion of ``bench.gradient_check``); the child also times the float32 batch
at each ``--sizes`` entry.

    python -m bench.gradient_profile [--sizes 4096] [--float32-lanes 16 [--float32-sizes 32768]]
        [--policy-batch 512 [--policy-window 400]] [--repeats 3] [--out FILE.json]

Writes ``bench/results/gradient_profile-<UTC>.json`` (a new file each run) unless ``--out``.
"""

from __future__ import annotations

import argparse
import copy
import json
import os
import pathlib
import subprocess
import sys
import tempfile

ROOT = pathlib.Path(__file__).resolve().parents[1]

from bench import gradient_iteration as G  # noqa: E402  (float64 unless MJX_FINGER_X64=0)
import jax  # noqa: E402
import jax.numpy as jnp  # noqa: E402
import mujoco  # noqa: E402
import numpy as np  # noqa: E402
from mujoco import mjx  # noqa: E402

from mjx_finger.io_utils import (ResultsExistError, command_line, new_results_path, provenance,  # noqa: E402
                                 refuse_overwrite, write_json)
from mjx_finger.sim import adjoint  # noqa: E402
from mjx_finger.sim.rollout import (FingerIds, jacobian_chunk_for_batch, step_and_sample, tangent_groups,  # noqa: E402
                                    to_mjx)

PARTS = ("forward", "forward_unconstrained", "jacobians", "jacobian_rule", "remat_rule")


def unconstrained(m: mujoco.MjModel) -> mujoco.MjModel:
    """A copy of ``m`` with its constraints disabled (``mjDSBL_CONSTRAINT``)."""
    m2 = copy.copy(m)
    m2.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_CONSTRAINT)
    return m2


def _kept_states(mx, forces_n):
    """``(carries [T, ...], forces [T, 4], ks [T])``: the states before each step, as the
    ``jacobian`` rule keeps them, and the step the rule differentiates."""
    d0 = mjx.make_data(mx)
    ids = FingerIds.of(mx)

    def step(args, carry, ctrl, k):
        mx_, d0_ = args
        qpos, qvel, warm = carry
        d, sample = step_and_sample(mx_, d0_, ids, qpos, qvel, warm, ctrl)
        return (d.qpos, d.qvel, d.qacc_warmstart), sample

    carry0 = (d0.qpos, d0.qvel, d0.qacc_warmstart)
    ks = jnp.arange(forces_n.shape[0])
    carries = jax.lax.scan(lambda c, x: (step((mx, d0), c, *x)[0], c), carry0, (forces_n, ks))[1]
    return step, (mx, d0), carries, ks


def part_programs(m, target, ctrl, n: int) -> dict:
    """``{part: (jitted fn, inputs)}`` for the parts of :data:`PARTS` at batch ``n``."""
    chunk = jacobian_chunk_for_batch(n)
    forward = G.mjx_loss_fn(m, target, ctrl, "pipeline")
    free = G.mjx_loss_fn(unconstrained(m), target, ctrl, "pipeline")
    mx = to_mjx(m)

    def jacobians(p):
        forces = jnp.asarray(ctrl.forces(p), dtype=mx.opt.timestep.dtype)
        step, args, carries, ks = _kept_states(mx, forces)
        return adjoint._step_jacobians(adjoint.trace_once(step), args, carries, forces, ks, chunk,
                                       tangent_groups(3))

    return {"forward": jax.jit(jax.vmap(forward)),
            "forward_unconstrained": jax.jit(jax.vmap(free)),
            "jacobians": jax.jit(jax.vmap(jacobians)),
            "jacobian_rule": G.batched_value_and_grad(m, target, ctrl, "jacobian", n)[0],
            "remat_rule": G.batched_value_and_grad(m, target, ctrl, "rollout_remat", n)[0]}


def section_profile(sizes, repeats: int, fixed_tendons: bool, parts=PARTS, duration_s: float = 1.0) -> dict:
    """Per-step nanoseconds of each part at each batch size (see the module docstring)."""
    m, target, ctrl, p = G.grasp_problem(fixed_tendons=fixed_tendons, duration_s=duration_s)
    steps = ctrl.n_steps
    out = {}
    for n in sizes:
        pb = G.perturbed_params(p, n)
        programs = part_programs(m, target, ctrl, n)
        row = {"jacobian_chunk": jacobian_chunk_for_batch(n)}
        for name in parts:
            try:
                t = G.time_calls({name: lambda fn=programs[name]: fn(pb)}, repeats=repeats)[name]
            except Exception as err:  # noqa: BLE001  (out of memory: recorded, the next part goes on)
                row[name] = {"error": f"{type(err).__name__}: {str(err)[:200]}"}
                continue
            row[name] = {"median_s": t["median_s"], "first_s": t["first_s"],
                         "ns_per_rollout_step": t["median_s"] / (n * steps) * 1e9}
            print(f"  N={n} {name}: {row[name]['ns_per_rollout_step']:.1f} ns/step "
                  f"({t['median_s'] * 1e3:.1f} ms, first {t['first_s']:.1f} s)", flush=True)
        row["table_ns_per_rollout_step"] = profile_table(row)
        out[str(n)] = row
    return {"n_steps": steps, "fixed_tendons": fixed_tendons, "batched": out}


def profile_table(row: dict) -> dict:
    """The rules' time split into kinematics and dynamics, constraint solve, Jacobians,
    adjoint (ns per rollout step); absent where a part failed."""
    ns = {k: row[k]["ns_per_rollout_step"] for k in PARTS if isinstance(row.get(k), dict)
          and "ns_per_rollout_step" in row[k]}
    table = {}
    if {"forward", "forward_unconstrained"} <= ns.keys():
        table["kinematics_dynamics_integration"] = ns["forward_unconstrained"]
        table["constraint_solve"] = ns["forward"] - ns["forward_unconstrained"]
    if {"forward", "jacobians", "jacobian_rule"} <= ns.keys():
        table["jacobian_rule"] = {"forward": ns["forward"], "jacobians": ns["jacobians"] - ns["forward"],
                                  "adjoint_and_rest": ns["jacobian_rule"] - ns["jacobians"],
                                  "total": ns["jacobian_rule"]}
    if {"forward", "remat_rule"} <= ns.keys():
        table["remat_rule"] = {"forward": ns["forward"], "backward_recompute_and_vjp": ns["remat_rule"] - ns["forward"],
                               "total": ns["remat_rule"]}
    return table


# ---------------------------------------------------------------------------
# the policy trainer's step under each rule
# ---------------------------------------------------------------------------
def section_policy(batch: int, window_steps: int, repeats: int, rules=("jacobian", "remat"), n_movements: int = 64) -> dict:
    """The policy-gradient phase's value and gradient (``policy.objective.apg_loss_fn``, the
    shipped network and parameters) on ``batch`` windows of ``window_steps`` steps, under each
    rule: window rollouts per second, on two kinds of windows of the same shapes:

    * ``synthetic``: a 1 cm circle about the rest fingertip, from rest, nominal fingers (no
      joint limit is reached);
    * ``movements``: windows of ``n_movements`` training movements (the recipe's distribution,
      seed 0) on randomised fingers, as the trainer draws them.

    The cost depends on the windows: the constraint solver's iterations run until the
    batch's slowest lane has converged, and the movements reach the joint limits."""
    import dataclasses

    from mjx_finger.model.finger import MODELS_DIR
    from mjx_finger.model.params import ParamIndex
    from mjx_finger.policy.movements import sample_movements, windows
    from mjx_finger.policy.network import fingertip_xz_m, load_policy
    from mjx_finger.policy.objective import apg_loss_fn, finger_scales, policy_model, window_batch
    from mjx_finger.policy.recipe import SHIPPED

    m = policy_model()
    mx = to_mjx(m)
    base = dataclasses.replace(SHIPPED.stages[-1].config("", "", ""), batch=batch, window_steps=window_steps)
    policy, params, _ = load_policy(MODELS_DIR / "policy")
    if policy != base.policy():
        raise SystemExit("the shipped policy's network is not the recipe's")
    params = jax.tree_util.tree_map(jnp.asarray, params)
    look = max(policy.lookahead_steps)
    n = window_steps + look
    tip0 = np.asarray(fingertip_xz_m(np.asarray(m.qpos0[:3]), policy.segment_lengths_m, np))
    phase = 2 * np.pi * np.arange(n) / n
    ref = tip0[None] + 0.01 * np.stack([np.cos(phase) - 1.0, np.sin(phase)], axis=1)
    ones = jnp.ones((batch, 3))
    synthetic = {"q0": np.tile(m.qpos0[:3], (batch, 1)), "qd0": np.zeros((batch, 3)),
                 "ref": np.tile(ref[None], (batch, 1, 1)), "mask": np.ones((batch, window_steps))}
    moves = sample_movements(m, n_movements, 0, base.movement_distribution())
    rng = np.random.default_rng(0)
    idx, start = windows(moves, rng, batch, window_steps, look)
    drawn = window_batch(moves, idx, start, window_steps, look)
    kinds = {"synthetic": (synthetic, ones, ones),
             "movements": ({k: drawn[k] for k in synthetic}, *finger_scales(rng, base))}
    kinds = {k: jax.tree_util.tree_map(jnp.asarray, v) for k, v in kinds.items()}
    out = {"batch": batch, "window_steps": window_steps, "n_movements": n_movements, "rules": {}}
    for rule in rules:
        config = dataclasses.replace(base, gradient=rule)
        loss = apg_loss_fn(policy, mx, ParamIndex.from_model(m), config, jacobian_chunk=jacobian_chunk_for_batch(batch))
        vg = jax.jit(jax.value_and_grad(loss, has_aux=True))
        out["rules"][rule] = {}
        for kind, (b, ds, ms) in kinds.items():
            try:
                t = G.time_calls({rule: lambda vg=vg, b=b, ds=ds, ms=ms: vg(params, b, ds, ms)}, repeats=repeats)[rule]
            except Exception as err:  # noqa: BLE001
                out["rules"][rule][kind] = {"error": f"{type(err).__name__}: {str(err)[:200]}"}
                continue
            out["rules"][rule][kind] = {"median_s": t["median_s"], "first_s": t["first_s"],
                                        "window_rollouts_per_s": batch / t["median_s"]}
            print(f"  policy step ({rule}, {kind} windows, batch {batch}, {window_steps} steps): {t['median_s']:.3f} s = "
                  f"{batch / t['median_s']:.0f} window rollouts/s (first {t['first_s']:.1f} s)", flush=True)
    return out


# ---------------------------------------------------------------------------
# float32 against float64
# ---------------------------------------------------------------------------
def _child_float32(params_npz: str, sizes, repeats: int, fixed_tendons: bool, out_npz: str,
                   duration_s: float = 1.0) -> None:
    """In a ``MJX_FINGER_X64=0`` process: the ``remat`` gradients of the lanes in
    ``params_npz`` and the float32 batch's timing at ``sizes`` (to ``out_npz`` + stdout JSON)."""
    if jax.config.jax_enable_x64:
        sys.exit("error: the float32 child needs MJX_FINGER_X64=0")
    m, target, ctrl, p = G.grasp_problem(fixed_tendons=fixed_tendons, duration_s=duration_s)
    flat = dict(np.load(params_npz))
    leaves, tree = jax.tree_util.tree_flatten(p)
    lanes = jax.tree_util.tree_unflatten(tree, [jnp.asarray(flat[f"p{i}"], jnp.float32) for i in range(len(leaves))])
    k = jax.tree_util.tree_leaves(lanes)[0].shape[0]
    vg = G.batched_value_and_grad(m, target, ctrl, "rollout_remat", k)[0]
    loss, grad = vg(lanes)
    np.savez(out_npz, loss=np.asarray(loss), **{f"g{i}": np.asarray(x) for i, x in
                                                enumerate(jax.tree_util.tree_leaves(grad))})
    timing = {}
    for n in sizes:
        pb = G.perturbed_params(p, n)
        bvg = G.batched_value_and_grad(m, target, ctrl, "rollout_remat", n)[0]
        try:
            t = G.time_calls({"b": lambda: bvg(pb)}, repeats=repeats)["b"]
        except Exception as err:  # noqa: BLE001
            timing[str(n)] = {"error": f"{type(err).__name__}: {str(err)[:200]}"}
            break
        timing[str(n)] = {"median_s": t["median_s"], "first_s": t["first_s"], "rollouts_per_s": n / t["median_s"]}
        print(f"  float32 remat N={n}: {n / t['median_s']:.1f} rollouts/s", file=sys.stderr, flush=True)
    print(json.dumps({"float32_timing": timing}))


def section_float32(lanes: int, sizes, repeats: int, fixed_tendons: bool, duration_s: float = 1.0) -> dict:
    """The float32 ``remat`` gradient of ``lanes`` perturbed starts against float64's and
    against float64 central differences (see the module docstring)."""
    m, target, ctrl, p = G.grasp_problem(fixed_tendons=fixed_tendons, duration_s=duration_s)
    batch = G.perturbed_params(p, lanes)
    leaves = jax.tree_util.tree_leaves(batch)
    loss64_fn = jax.jit(jax.vmap(G.mjx_loss_fn(m, target, ctrl, "pipeline")))
    loss64, grad64 = G.batched_value_and_grad(m, target, ctrl, "rollout_remat", lanes)[0](batch)
    with tempfile.TemporaryDirectory(prefix="gradient_float32_") as tmp:
        params_npz, out_npz = os.path.join(tmp, "params.npz"), os.path.join(tmp, "grad32.npz")
        np.savez(params_npz, **{f"p{i}": np.asarray(x) for i, x in enumerate(leaves)})
        env = dict(os.environ, MJX_FINGER_X64="0", PYTHONPATH=os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")]))
        cmd = [sys.executable, "-m", "bench.gradient_profile", "--float32-child", params_npz, out_npz,
               "--sizes", ",".join(map(str, sizes)), "--repeats", str(repeats), "--duration-s", str(duration_s)]
        if not fixed_tendons:
            cmd.append("--spatial-tendons")
        done = subprocess.run(cmd, env=env, cwd=ROOT, capture_output=True, text=True)
        sys.stderr.write(done.stderr[-4000:])
        if done.returncode:
            return {"error": f"the float32 process failed (exit {done.returncode}): {done.stderr.strip()[-300:]}"}
        timing = json.loads(done.stdout.strip().splitlines()[-1])["float32_timing"]
        got = np.load(out_npz)
        grad32 = [got[f"g{i}"] for i in range(len(leaves))]
        loss32 = got["loss"]
    g64 = np.concatenate([np.asarray(x).reshape(lanes, -1) for x in jax.tree_util.tree_leaves(grad64)], axis=1)
    g32 = np.concatenate([x.reshape(lanes, -1).astype(np.float64) for x in grad32], axis=1)
    rng = np.random.default_rng(0)
    v = rng.normal(size=g64.shape)
    v /= np.linalg.norm(v, axis=1, keepdims=True)
    rows = []
    for eps in (1e-5, 1e-6):
        def shifted(sign, eps=eps):
            off, out = 0, []
            for x in leaves:
                size = int(np.prod(x.shape[1:]))
                out.append(np.asarray(x) + sign * eps * v[:, off:off + size].reshape(x.shape))
                off += size
            return jax.tree_util.tree_unflatten(jax.tree_util.tree_structure(batch), [jnp.asarray(o) for o in out])
        rows.append((np.asarray(loss64_fn(shifted(+1))) - np.asarray(loss64_fn(shifted(-1)))) / (2 * eps))
    fd5, fd6 = rows
    smooth = np.abs(fd5 - fd6) <= 1e-3 * np.maximum(np.abs(fd6), 1e-12)
    dd32, dd64 = np.sum(g32 * v, axis=1), np.sum(g64 * v, axis=1)
    rel32 = np.abs(dd32 - fd6) / np.maximum(np.abs(fd6), 1e-12)
    rel64 = np.abs(dd64 - fd6) / np.maximum(np.abs(fd6), 1e-12)
    return {"lanes": lanes, "loss_rel_err_32_vs_64": float(np.max(np.abs(loss32 - np.asarray(loss64)) / np.abs(loss64))),
            "grad_rel_err_32_vs_64": [float(x) for x in np.linalg.norm(g32 - g64, axis=1) / np.linalg.norm(g64, axis=1)],
            "smooth_lanes": int(smooth.sum()),
            "directional_rel_err_vs_fd": {"float32": [float(x) for x in rel32], "float64": [float(x) for x in rel64]},
            "float32_matches_fd": int(np.sum(smooth & (rel32 <= 1e-3))),
            "float64_matches_fd": int(np.sum(smooth & (rel64 <= 1e-3))),
            "float32_timing": timing}


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--sizes", default="4096", help="batch sizes (comma-separated)")
    ap.add_argument("--parts", default=",".join(PARTS))
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--float32-lanes", type=int, default=0, help="also float32 against float64 on this many lanes")
    ap.add_argument("--float32-sizes", default="", help="batch sizes the float32 batch is timed at (default: --sizes)")
    ap.add_argument("--no-profile", action="store_true", help="skip the per-part profile")
    ap.add_argument("--policy-batch", type=int, default=0,
                    help="also the policy trainer's step under the jacobian and remat rules at this batch, on synthetic "
                         "windows and on the training movements' windows")
    ap.add_argument("--policy-window", type=int, default=400, help="the policy step's window (steps)")
    ap.add_argument("--policy-rules", default="jacobian,remat", help="the gradient rules the policy step is timed under")
    ap.add_argument("--spatial-tendons", action="store_true", help="the spatial-tendon model (default: fixed tendons)")
    ap.add_argument("--duration-s", type=float, default=1.0, help="the grasp's length (s; 1 s: 1000 steps)")
    ap.add_argument("--float32-child", nargs=2, metavar=("PARAMS_NPZ", "OUT_NPZ"), help=argparse.SUPPRESS)
    ap.add_argument("--table", type=pathlib.Path, metavar="RESULTS.json",
                    help="print the profile table of a results file's part timings and stop")
    ap.add_argument("--out", type=pathlib.Path)
    args = ap.parse_args(argv)
    if args.table:
        try:
            rows = json.loads(args.table.read_text())["profile"]["batched"]
        except (OSError, ValueError, KeyError) as err:
            sys.exit(f"error: {args.table} holds no profile ({type(err).__name__}: {err}); give a gradient_profile "
                     f"results file")
        print(json.dumps({n: profile_table(row) for n, row in rows.items()}, indent=1))
        return
    sizes = [int(x) for x in args.sizes.split(",") if x]
    fixed = not args.spatial_tendons
    if args.float32_child:
        _child_float32(args.float32_child[0], sizes, args.repeats, fixed, args.float32_child[1], args.duration_s)
        return
    unknown = set(args.parts.split(",")) - set(PARTS)
    if unknown:
        sys.exit(f"error: unknown --parts {sorted(unknown)}; choose from {', '.join(PARTS)}")
    try:
        out = refuse_overwrite(args.out or new_results_path(ROOT / "bench" / "results", "gradient_profile"))
    except ResultsExistError as err:
        sys.exit(f"error: {err}")
    res = {"provenance": provenance(command_line("bench.gradient_profile", argv)), "machine": G.machine_info(),
           "device": str(jax.devices()[0].device_kind), "x64": bool(jax.config.jax_enable_x64)}
    if not args.no_profile:
        res["profile"] = section_profile(sizes, args.repeats, fixed, tuple(args.parts.split(",")), args.duration_s)
        write_json(out, res)
    if args.policy_batch:
        res["policy_step"] = section_policy(args.policy_batch, args.policy_window, args.repeats,
                                            rules=tuple(args.policy_rules.split(",")))
        write_json(out, res)
    if args.float32_lanes:
        sizes32 = [int(x) for x in args.float32_sizes.split(",") if x] or sizes
        res["float32"] = section_float32(args.float32_lanes, sizes32, args.repeats, fixed, args.duration_s)
        f32 = res["float32"]
        if "error" not in f32:
            print(f"float32: {f32['float32_matches_fd']}/{f32['smooth_lanes']} smooth lanes match FD "
                  f"(float64 {f32['float64_matches_fd']}); gradient vs float64 up to "
                  f"{max(f32['grad_rel_err_32_vs_64']):.2e}", flush=True)
    write_json(out, res)
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
