"""Multi-start training: K starts of one controller trained together, the best kept.

``python -m train TASK --seeds K [--devices D]``.  Lane 0 is the controller's own start
(``loop.initial_params``: the thesis' all-ones CTRNN, the spline's inverse-dynamics fit,
...), lanes 1..K-1 are ``controller.random_init`` of keys drawn from ``--seed``.  One
compiled step (``train.batched``: ``jax.vmap`` of the loss's value and gradient and of
the optimiser's update) advances every lane; the lane axis is sharded over a 1-D device
mesh (``mjx_finger.parallel``), so the same code runs on one CPU, on N forced host devices
(``XLA_FLAGS=--xla_force_host_platform_device_count=N``) and on GPUs.  A K that does not
divide by D is padded with copies of the last lane, whose results are dropped.

The optimiser is the config's: optax's L-BFGS (each lane its own zoom line search, all
lanes waiting for the slowest trial count) or Adam (clipping, warm-up + cosine).  A lane
stops (its parameters frozen) once its loss reaches ``tol`` or stalls; the run ends when
every lane has, or at ``steps``.  The best lane (C-MuJoCo re-scored loss of each lane's
best parameters) is written as a normal run folder; ``metrics.json`` adds the per-start
losses and ``starts.json``/``starts.png`` every lane's loss curve.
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
from mjx_finger.losses import fingertip_rmse_m
from mjx_finger.parallel import device_mesh
from mjx_finger.sim import jacobian_chunk_for_batch, rollout
from mjx_finger.train import loop


def start_params(setup: loop.Setup, n_starts: int):
    """``n_starts`` starts stacked on a leading axis: the controller's own start
    (:func:`loop.initial_params`), then ``random_init`` of keys folded from the seed."""
    if n_starts < 1:
        raise ValueError(f"--seeds must be >= 1, got {n_starts}")
    key = jax.random.PRNGKey(setup.config.seed)
    starts = [loop.initial_params(setup)]
    starts += [setup.controller.random_init(jax.random.fold_in(key, i)) for i in range(1, n_starts)]
    return jax.tree_util.tree_map(lambda *x: jnp.stack([jnp.asarray(v) for v in x]), *starts)


def lane_loss(setup: loop.Setup, lanes_per_device: int):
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


class _Lanes:
    """The batch's optimiser: ``advance(active, weight) -> (loss[K], grad_norm[K])`` moves
    every active lane one step; ``params(i)`` a lane's current parameters.

    L-BFGS: :class:`train.batched.Lockstep` around the trainer's host L-BFGS (each lane its
    own line search, the trial points of all lanes evaluated as one batch).  Adam: the same
    batched value and gradient, then a vmapped optax update."""

    def __init__(self, setup: loop.Setup, params0, mesh):
        from jax.sharding import NamedSharding
        from jax.sharding import PartitionSpec as P

        from mjx_finger.parallel import AXIS
        from mjx_finger.train.batched import Lockstep

        self.K = jax.tree_util.tree_leaves(params0)[0].shape[0]
        self.B = -(-self.K // mesh.size) * mesh.size  # lanes padded to a multiple of the devices
        self.sharded = NamedSharding(mesh, P(AXIS))
        self.replicated = NamedSharding(mesh, P())
        self.lbfgs = setup.config.optimizer == "lbfgs"
        loss = lane_loss(setup, self.B // mesh.size)
        take = lambda tree, i: jax.tree_util.tree_map(lambda x: x[i], tree)  # noqa: E731
        # one compiled, batched value and gradient serves both optimisers (and, through the
        # persistent cache, every run of the same task, controller and batch shape)
        self.vg = jax.jit(jax.vmap(jax.value_and_grad(loss), in_axes=(0, None)))
        if self.lbfgs:
            self.host = loop.host_lbfgs(setup.config)
            self.stepper = Lockstep(self.host, self.vg, place=self.place)
            self.plist = [jax.device_get(take(params0, i)) for i in range(self.K)]
            self.states = [self.host.init(p) for p in self.plist]
        else:
            opt = setup.optimizer

            def apply(p, s, g):
                upd, s = opt.update(g, s, p)
                return optax.apply_updates(p, upd), s

            self.apply = jax.jit(jax.vmap(apply))
            self.p = self.place(params0)
            self.s = jax.device_put(loop._strong(jax.vmap(opt.init)(self.p)), self.sharded)

    def place(self, tree):
        return jax.device_put(_pad_lanes(tree, self.B), self.sharded)

    def params(self, i):
        if self.lbfgs:
            return self.plist[i]
        return jax.tree_util.tree_map(lambda x: x[i], self.p)

    def restart(self, setup):
        """A new objective (the curriculum's next stage): every lane's optimiser forgets."""
        if self.lbfgs:
            self.states = [self.host.init(p) for p in self.plist]
        else:
            self.s = jax.device_put(loop._strong(jax.vmap(setup.optimizer.init)(self.p)), self.sharded)

    def advance(self, active, weight):
        weight = jax.device_put(weight, self.replicated)
        loss, gnorm = np.full(self.K, np.nan), np.full(self.K, np.nan)
        if self.lbfgs:
            idx = [int(i) for i in np.nonzero(active)[0]]
            out = self.stepper.step([self.plist[i] for i in idx], [self.states[i] for i in idx], weight)
            for i, (p, st, v, g) in zip(idx, out):
                self.plist[i], self.states[i] = p, st
                loss[i], gnorm[i] = float(v), float(g)
            return loss, gnorm
        v, grads = self.vg(self.p, weight)
        g = jax.vmap(optax.tree.norm)(grads)
        new_p, new_s = self.apply(self.p, self.s, grads)
        keep = jnp.asarray(np.concatenate([active, np.repeat(active[-1:], self.B - self.K)]))
        sel = lambda new, old: jnp.where(keep.reshape((-1,) + (1,) * (new.ndim - 1)), new, old)  # noqa: E731
        self.p = jax.tree_util.tree_map(sel, new_p, self.p)
        self.s = jax.tree_util.tree_map(sel, new_s, self.s)
        v, g = np.asarray(v)[: self.K], np.asarray(g)[: self.K]
        loss[active], gnorm[active] = v[active], g[active]
        return loss, gnorm


def _pad_lanes(tree, n: int):
    b = jax.tree_util.tree_leaves(tree)[0].shape[0]
    if n == b:
        return tree
    return jax.tree_util.tree_map(lambda x: jnp.concatenate([jnp.asarray(x), jnp.repeat(jnp.asarray(x)[-1:], n - b,
                                                                                      axis=0)]), tree)


def train_multistart(config: loop.TrainConfig, n_starts: int, n_devices: int | None = None,
                     progress: bool = True) -> dict:
    """Train ``n_starts`` starts of ``config`` together over ``n_devices`` devices (None: all);
    write the best as ``config.out``'s run folder; return its metrics (with the per-start
    figures under ``starts``)."""
    from tqdm import tqdm

    config.validate()
    if n_starts < 1:
        raise ValueError(f"--seeds must be >= 1, got {n_starts}")
    mesh = device_mesh(n_devices)
    setup = loop.build(config)
    loop.enable_compilation_cache(config.cache_dir)
    config = setup.config
    out = pathlib.Path(config.out)
    out.mkdir(parents=True, exist_ok=True)

    K = n_starts
    t_start = time.perf_counter()
    params0 = loop._strong(start_params(setup, K))
    take = lambda tree, i: jax.tree_util.tree_map(lambda x: x[i], tree)  # noqa: E731
    init_rmse = [float(fingertip_rmse_m(loop.score(setup, take(params0, i))[1], setup.task.target))
                 for i in range(K)]
    lanes = _Lanes(setup, params0, mesh)
    stage_of, stage_weight = loop.curriculum(config, setup.task.target.time_s)

    losses = [[] for _ in range(K)]
    best = [(math.inf, take(params0, i)) for i in range(K)]
    active = np.ones(K, dtype=bool)
    failure = [None] * K
    compile_s = None
    bar = tqdm(total=config.steps, disable=not progress, unit="it", dynamic_ncols=True,
               desc=f"{config.task}/{config.controller} x{K}")
    for step in range(config.steps):
        if not active.any():
            break
        stage = stage_of(step)
        if step > 0 and stage != stage_of(step - 1):
            lanes.restart(setup)
            best = [(math.inf, lanes.params(i)) for i in range(K)]
        before = [lanes.params(i) if active[i] else None for i in range(K)]
        t0 = time.perf_counter()
        loss, gnorm = lanes.advance(active.copy(), stage_weight(stage))
        if compile_s is None:
            compile_s = time.perf_counter() - t0
        for i in np.nonzero(active)[0]:
            if not (math.isfinite(loss[i]) and math.isfinite(gnorm[i])):
                failure[i] = f"non-finite {'loss' if not math.isfinite(loss[i]) else 'gradient'} at step {step}"
                active[i] = False
                continue
            losses[i].append(float(loss[i]))
            if loss[i] < best[i][0]:
                best[i] = (float(loss[i]), before[i])  # the loss belongs to the params before this update
        if stage == config.curriculum_stages - 1:
            for i in np.nonzero(active)[0]:
                if losses[i][-1] <= config.tol or loop._stalled(losses[i], config.stall_rtol):
                    active[i] = False
        bar.set_postfix(best=f"{min(b[0] for b in best):.3e}", active=int(active.sum()))
        bar.update(1)
    bar.close()

    # each lane's best and last parameters, re-scored with C MuJoCo; the best lane is the run's result
    final, per_start = [], []
    for i in range(K):
        scored = []
        for p in (best[i][1], lanes.params(i)):
            v, tr, _ = loop.score(setup, p)
            if math.isfinite(v):
                scored.append((v, float(fingertip_rmse_m(tr, setup.task.target)), p))
        v, rmse, p = min(scored, key=lambda x: x[0]) if scored else (math.inf, math.inf, best[i][1])
        final.append((v, p))
        per_start.append({"start": "default" if i == 0 else f"random {i}", "final_loss": v,
                          "fingertip_rmse_m": rmse, "init_fingertip_rmse_m": init_rmse[i],
                          "steps": len(losses[i]), "failure": failure[i]})
    best_i = int(np.argmin([v for v, _ in final]))
    wall_s = time.perf_counter() - t_start
    write_json(out / "config.json", dataclasses.asdict(config))
    write_json(out / "starts.json", {"losses": losses, "starts": per_start})
    _plot_starts(losses, best_i, out / "starts.png", title=f"{config.task}, {config.controller}: {K} starts")
    rmse = np.array([s["fingertip_rmse_m"] for s in per_start])
    extra = {
        "starts": K, "devices": mesh.size, "device_kind": str(mesh.devices.flat[0].device_kind),
        "best_start": best_i, "batched_evaluations": getattr(getattr(lanes, "stepper", None), "rounds", None),
        "per_start_final_loss": [s["final_loss"] for s in per_start],
        "per_start_fingertip_rmse_m": rmse.tolist(),
        "starts_fingertip_rmse_m": {"best": float(rmse.min()), "median": float(np.median(rmse)),
                                     "worst": float(rmse.max())},
        "default_start_fingertip_rmse_m": float(rmse[0]),
        "per_start_init_fingertip_rmse_m": init_rmse,
    }
    m = loop.finish(setup, final[best_i][1], losses[best_i], wall_s, compile_s or 0.0, out, init_rmse[best_i],
                    extra=extra)
    m["files"] = m.get("files", []) + ["starts.json", "starts.png"]
    write_json(out / "metrics.json", m)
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
