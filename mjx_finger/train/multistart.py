"""Multi-start training: K starts of one controller trained together, the best kept.

``python -m train TASK --seeds K [--devices D]``.  Lane 0 is the controller's own start
(``train_step.initial_params``: the thesis' all-ones CTRNN, the spline's inverse-dynamics fit,
...), lanes 1..K-1 are ``controller.random_init`` of keys drawn from ``--seed``.  Every
value and gradient is ONE compiled, ``jax.vmap``-ed call over the lanes, whose axis is
sharded over a 1-D device mesh (``mjx_finger.sim.parallel``): the same code runs on one CPU,
on N forced host devices (``XLA_FLAGS=--xla_force_host_platform_device_count=N``) and on
GPUs.  A K that does not divide by D is padded with copies of a lane, results dropped.

Optimisers: L-BFGS (default): every lane runs the trainer's own host L-BFGS
(``train.lbfgs``: its own zoom line search and curvature pairs) in a thread, and
``train.batched.LanePool`` answers all the lanes' pending evaluations as one batch per
round, so a lane never waits for another lane's line search to end its step (lane 0
reproduces the single run, ``tests/test_multistart.py``).  Adam: all lanes in lockstep, the
batched value and gradient, then a vmapped optax update.  A lane stops once its loss
reaches ``tol`` or stalls.  Each lane's best parameters are re-scored with C MuJoCo and the
best lane is written as a normal run folder; ``metrics.json`` adds the per-start figures,
``starts.json`` / ``starts.png`` every lane's loss curve.
"""

from __future__ import annotations

import dataclasses
import math
import pathlib
import time

import jax
import jax.numpy as jnp
import numpy as np
import optax

from mjx_finger.io_utils import write_json
from mjx_finger.tasks.losses import fingertip_rmse_m
from mjx_finger.sim.parallel import device_mesh, shard
from mjx_finger.sim.rollout import jacobian_chunk_for_batch, rollout
from mjx_finger import io_utils
from mjx_finger.store import programs
from mjx_finger.train import evaluate, loop, problem, run_folder
from mjx_finger.train import step as train_step
from mjx_finger.train.batched import LanePool, lane_lbfgs_step, record_lane_losses, where_lanes


def start_params(setup: problem.Setup, n_starts: int):
    """``n_starts`` starts stacked on a leading axis: the controller's own start
    (:func:`train_step.initial_params`), then ``random_init`` of keys folded from the seed."""
    if n_starts < 1:
        raise ValueError(f"--seeds must be >= 1, got {n_starts}")
    key = jax.random.PRNGKey(setup.config.seed)
    starts = [train_step.initial_params(setup)]
    starts += [setup.controller.random_init(jax.random.fold_in(key, i)) for i in range(1, n_starts)]
    return jax.tree_util.tree_map(lambda *x: jnp.stack([jnp.asarray(v) for v in x]), *starts)


def lane_loss(setup: problem.Setup, lanes_per_device: int):
    """One lane's ``loss(params, weight[T])``: the run's loss with the Jacobian chunk sized
    for ``lanes_per_device`` rollouts under ``vmap`` (``sim.jacobian_chunk_for_batch``)."""
    cfg = setup.config
    task, controller, metric, reflex = setup.task, setup.controller, setup.metric, setup.reflex
    chunk = jacobian_chunk_for_batch(lanes_per_device) if cfg.gradient == "jacobian" else None

    def loss(params, weight):
        tr = rollout(setup.mjx_model, controller.forces(params), qpos0=task.qpos0, reflex=reflex,
                     gradient=cfg.gradient, jacobian_chunk=chunk)
        return metric(tr, task.target.replace(weight=weight))

    return loss


def _batch(setup: problem.Setup, K: int, mesh):
    """``(vg, place, B)``: the jitted batched ``value_and_grad(loss)(params[B], weight[B, T])``,
    the function that pads a lane-stacked tree to ``B`` lanes and shards it over ``mesh``
    (``parallel.shard``), and ``B``."""
    from mjx_finger.train.step import without_optimiser
    from mjx_finger.store.programs import LazyCachedJit

    B = -(-K // mesh.size) * mesh.size  # lanes, padded to a multiple of the devices
    # traced once per configuration, lane count and mesh, and stored beside the compilation
    # cache (train/traced.py): L-BFGS and Adam share it, and a later run skips the trace
    vg = LazyCachedJit(jax.vmap(jax.value_and_grad(lane_loss(setup, B // mesh.size))),
                       name=f"multistart-{setup.config.task}", cache_dir=setup.config.cache_dir,
                       description={"config": without_optimiser(train_step.trace_description(setup.config)),
                                    "what": "batched value_and_grad", "lanes": B, "devices": mesh.size})
    return vg, (lambda tree: shard(tree, mesh)[0]), B


def _lbfgs_lanes(setup: problem.Setup, params0, mesh, bar, out_of_time):
    """Every lane's own host L-BFGS run (``train_step.host_lbfgs``), its evaluations batched by
    :class:`train.batched.LanePool`.  Returns ``(losses, best, last, failure, compile_s, rounds,
    trace_cache)`` (``trace_cache``: the batched step's :class:`train.traced.LazyCachedJit` status)."""
    config = setup.config
    K = jax.tree_util.tree_leaves(params0)[0].shape[0]
    vg, place, _ = _batch(setup, K, mesh)
    host = train_step.host_lbfgs(config)
    stage_of, stage_weight = train_step.curriculum(config, setup.task.target.time_s)
    weights = [np.asarray(stage_weight(k)) for k in range(config.curriculum_stages)]
    take = lambda tree, i: jax.tree_util.tree_map(lambda x: np.asarray(x[i]), tree)  # noqa: E731
    losses = [[] for _ in range(K)]
    best = [(math.inf, take(params0, i)) for i in range(K)]
    last = [take(params0, i) for i in range(K)]
    failure = [None] * K
    timing = {"t0": time.perf_counter(), "compile_s": None}

    def program(i):
        def run(vg_lane):
            p, state = last[i], host.init(last[i])
            for step in range(config.steps):
                if out_of_time():
                    return
                stage = stage_of(step)
                if step > 0 and stage != stage_of(step - 1):  # new objective: this lane's optimiser forgets
                    state, best[i] = host.init(p), (math.inf, p)
                taken = lane_lbfgs_step(host, vg_lane, weights[stage], p, state, step, i, losses, best, failure)
                if taken is None:
                    return
                new_p, state, loss = taken
                p = last[i] = new_p
                if stage == config.curriculum_stages - 1 and (loss <= config.tol
                                                              or loop.stalled(losses[i], config.stall_rtol)):
                    return

        return run

    def on_round():
        if timing["compile_s"] is None:
            timing["compile_s"] = time.perf_counter() - timing["t0"]
        done = [len(x) for x in losses]
        bar.n = int(np.mean(done))
        bar.set_postfix(best=f"{min(b[0] for b in best):.3e}", slowest=min(done), refresh=True)

    pool = LanePool(vg, place=place, on_round=on_round)
    pool.run([program(i) for i in range(K)], pads=[(last[i], weights[0]) for i in range(K)])
    return losses, best, last, failure, timing["compile_s"], pool.rounds, vg.status


def _adam_lanes(setup: problem.Setup, params0, mesh, bar, out_of_time):
    """Adam on every lane in lockstep: the batched value and gradient, then a vmapped optax
    update.  Returns what :func:`_lbfgs_lanes` returns."""
    config = setup.config
    K = jax.tree_util.tree_leaves(params0)[0].shape[0]
    vg, place, B = _batch(setup, K, mesh)
    opt = setup.optimizer

    def apply(p, s, g):
        upd, s = opt.update(g, s, p)
        return optax.apply_updates(p, upd), s

    apply = jax.jit(jax.vmap(apply))
    take = lambda tree, i: jax.tree_util.tree_map(lambda x: np.asarray(x[i]), tree)  # noqa: E731
    params = place(params0)
    state = place(programs.strong_dtypes(jax.vmap(opt.init)(params0)))
    stage_of, stage_weight = train_step.curriculum(config, setup.task.target.time_s)
    losses = [[] for _ in range(K)]
    best = [(math.inf, take(params0, i)) for i in range(K)]
    active = np.ones(K, dtype=bool)
    failure = [None] * K
    compile_s = None
    rounds = 0
    for step in range(config.steps):
        if not active.any() or out_of_time():
            break
        stage = stage_of(step)
        if step > 0 and stage != stage_of(step - 1):
            state = place(programs.strong_dtypes(jax.vmap(opt.init)(params)))
            best = [(math.inf, take(params, i)) for i in range(K)]
        t0 = time.perf_counter()
        weight = stage_weight(stage)
        value, grads = vg(params, place(jnp.broadcast_to(weight, (K,) + weight.shape)))
        new_params, new_state = apply(params, state, grads)
        value = np.asarray(value)[:K]
        gnorm = np.asarray(jax.vmap(optax.tree.norm)(grads))[:K]
        rounds += 1
        if compile_s is None:
            compile_s = time.perf_counter() - t0
        record_lane_losses(value, gnorm, step, active, losses, best, failure, lambda i: take(params, i))
        keep = np.concatenate([active, np.repeat(active[-1:], B - K)])  # the padding follows lane K-1
        params = where_lanes(keep, new_params, params)
        state = where_lanes(keep, new_state, state)
        if stage == config.curriculum_stages - 1:
            for i in np.nonzero(active)[0]:
                if losses[i][-1] <= config.tol or loop.stalled(losses[i], config.stall_rtol):
                    active[i] = False
        bar.set_postfix(best=f"{min(b[0] for b in best):.3e}", active=int(active.sum()))
        bar.update(1)
    return losses, best, [take(params, i) for i in range(K)], failure, compile_s, rounds, vg.status


def train_multistart(config: problem.TrainConfig, n_starts: int, n_devices: int | None = None,
                     progress: bool = True, time_budget_s: float | None = None) -> dict:
    """Train ``n_starts`` starts of ``config`` together over ``n_devices`` devices (None: all);
    write the best as ``config.out``'s run folder; return its metrics (with the per-start
    figures under ``per_start_*``).  ``time_budget_s``: no lane starts a new step after this
    much wall time (s, counted from the start, compilation included); the run then finishes
    normally with what every lane has (``metrics["stopped_at_time_budget"]``)."""
    from tqdm import tqdm

    config.validate()
    if n_starts < 1:
        raise ValueError(f"--seeds must be >= 1, got {n_starts}")
    if time_budget_s is not None and not time_budget_s > 0:
        raise ValueError(f"--time-budget must be > 0 s, got {time_budget_s}")
    mesh = device_mesh(n_devices)
    setup = problem.build(config)
    io_utils.enable_compilation_cache(config.cache_dir)
    config = setup.config
    out = pathlib.Path(config.out)
    out.mkdir(parents=True, exist_ok=True)

    K = n_starts
    t_start = time.perf_counter()
    params0 = programs.strong_dtypes(start_params(setup, K))
    take = lambda tree, i: jax.tree_util.tree_map(lambda x: x[i], tree)  # noqa: E731
    init_rmse = [float(fingertip_rmse_m(evaluate.score(setup, take(params0, i))[1], setup.task.target))
                 for i in range(K)]
    bar = tqdm(total=config.steps, disable=not progress, unit="it", dynamic_ncols=True,
               desc=f"{config.task}/{config.controller} x{K}")
    stopped = []

    def out_of_time():
        if time_budget_s is not None and time.perf_counter() - t_start > time_budget_s:
            stopped.append(True)
            return True
        return False

    run_lanes = _lbfgs_lanes if config.optimizer == "lbfgs" else _adam_lanes
    losses, best, last, failure, compile_s, rounds, trace_cache = run_lanes(setup, params0, mesh, bar, out_of_time)
    bar.close()

    # each lane's best and last parameters, re-scored with C MuJoCo; the best lane is the run's result
    final, per_start = [], []
    for i in range(K):
        scored = []
        for p in (best[i][1], last[i]):
            v, tr, _ = evaluate.score(setup, p)
            if math.isfinite(v):
                scored.append((v, float(fingertip_rmse_m(tr, setup.task.target)), p))
        v, rmse, p = min(scored, key=lambda x: x[0]) if scored else (math.inf, math.inf, best[i][1])
        final.append((v, p))
        per_start.append({"start": "default" if i == 0 else f"random {i}", "final_loss": v,
                          "fingertip_rmse_m": rmse, "init_fingertip_rmse_m": init_rmse[i],
                          "steps": len(losses[i]), "failure": failure[i]})
    best_i = int(np.argmin([v for v, _ in final]))
    wall_s = time.perf_counter() - t_start
    write_json(out / "starts.json", {"losses": losses, "starts": per_start})
    _plot_starts(losses, best_i, out / "starts.png", title=f"{config.task}, {config.controller}: {K} starts")
    rmse = np.array([s["fingertip_rmse_m"] for s in per_start])
    extra = {
        "starts": K, "devices": mesh.size, "device_kind": str(mesh.devices.flat[0].device_kind),
        "best_start": best_i, "batched_evaluations": rounds, "stopped_at_time_budget": bool(stopped),
        "trace_cache": trace_cache,  # the batched value and gradient: "loaded" (a stored trace), "exported", "jit"
        "time_budget_s": time_budget_s,
        "per_start_final_loss": [s["final_loss"] for s in per_start],
        "per_start_fingertip_rmse_m": rmse.tolist(),
        "starts_fingertip_rmse_m": {"best": float(rmse.min()), "median": float(np.median(rmse)),
                                     "worst": float(rmse.max())},
        "default_start_fingertip_rmse_m": float(rmse[0]),
        "per_start_init_fingertip_rmse_m": init_rmse,
    }
    m = run_folder.evaluate_and_write(setup, final[best_i][1], losses[best_i], wall_s, compile_s or 0.0, init_rmse[best_i],
                    extra=extra, extra_files=("starts.json", "starts.png"))
    return m


def _plot_starts(losses, best_i: int, path, title: str) -> None:
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        return
    from mjx_finger.io_utils import atomic_path

    fig, ax = plt.subplots(figsize=(6, 4))
    for i, ls in enumerate(losses):
        if ls:
            ax.semilogy(ls, color="C3" if i == best_i else "0.6", lw=2 if i == best_i else 0.8,
                        label="best start" if i == best_i else None, zorder=3 if i == best_i else 1)
    ax.set_xlabel("optimiser step")
    ax.set_ylabel("loss")
    ax.set_title(title)
    ax.legend()
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png", dpi=120)
    plt.close(fig)
