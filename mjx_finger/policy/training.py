"""Train the closed-loop tracking policy: ``python -m train policy --out DIR [--resume]``.

One policy (:class:`mjx_finger.policy.network.TrackingPolicy`) for every movement of a
distribution (:mod:`mjx_finger.policy.movements`), in two phases:

1. **behaviour cloning** (optional, ``bc_steps``): the network learns, along the training
   movements, the forces that made them from the state and the path ahead (teacher forcing;
   no simulator).  A start, cheap; it knows nothing of its own errors.
2. **analytic policy gradients** (``steps``): batches of closed-loop MJX rollouts over
   windows of the training movements (``window_steps`` from a movement's recorded state),
   the loss their fingertip error, its gradient through the simulator
   (:func:`mjx_finger.policy.closed_loop.rollout_policy`, the ``jacobian`` rule by default), Adam.
   Each window's finger is randomised: joint damping and phalanx masses each scaled by a
   factor uniform in ``damping_scale`` / ``mass_scale`` (domain randomisation); in a share
   ``common_scale_fraction`` of the windows one factor scales all three joints (and one all
   three phalanges): the whole finger heavier or more damped, the corners of the ranges.

A held-out set (its own seed, never trained on) and the thesis' four tasks are tracked at
the end with C MuJoCo (the policy in numpy): ``metrics.json`` (median, 90th percentile and
worst fingertip RMSE; per task), ``loss.png``, ``heldout_rmse.png``; the policy itself in
``DIR/policy/`` (what ``python -m train track --policy DIR/policy`` reads).  The run
checkpoints every ``checkpoint_every`` steps (arrays in ``.npz``, the rest JSON) and
``--resume`` continues it: GPU device calls are capped at 10 minutes.
"""

from __future__ import annotations

import dataclasses
import json
import math
import pathlib
import time

import jax
import jax.numpy as jnp
import numpy as np
import optax

from mjx_finger.io_utils import write_json
from mjx_finger.policy.movements import MovementDistribution, sample_movements, windows
from mjx_finger.policy.network import TrackingPolicy, save_policy
from mjx_finger.sim.rollout import GRADIENTS
from mjx_finger.store.checkpoints import with_defaults
from mjx_finger.policy.objective import apg_loss_fn, bc_loss_fn, finger_scales, policy_model, window_batch
from mjx_finger.policy.scores import summary_mm, thesis_task_rmse_m, track_rmse_m


class PolicyTrainingError(RuntimeError):
    """Policy training stopped (bad resume, non-finite loss); the message says what to do."""


@dataclasses.dataclass(frozen=True)
class PolicyConfig:
    """One policy training run (written to ``config.json``).

    Attributes:
      out: run folder.
      n_train, n_test: training and held-out movements.
      seed: training seed (movements, windows, initialisation); the held-out movements
        use ``seed + 1_000_003`` (never the same stream).
      hidden, mlp, lookahead_steps: the network (:class:`TrackingPolicy`).
      bc_steps, bc_lr, bc_batch: behaviour cloning (0 steps: none).
      steps, lr, batch, window_steps: the policy-gradient phase: Adam steps, peak learning
        rate (warm-up, cosine decay to lr/20), windows per batch, window length (steps).
      finish_at_step: end the policy-gradient phase at this step, the learning-rate schedule
        still the one of ``steps`` (0: at ``steps``); a stage of a recipe
        (:mod:`mjx_finger.policy.recipe`) that ends where a longer schedule is still decaying.
      effort_weight: weight of the mean squared tension (in units of the 40 N maximum).
      damping_scale, mass_scale: domain randomisation ranges (factors on the nominal).
      common_scale_fraction: share of windows whose three damping factors are one draw
        (and their three mass factors another): the whole finger changed at once.
      posture_fraction: the share of posture-seeking movements in the training and
        held-out sets (``mjx_finger.policy.movements``; 0: random tensions only).
      gradient: the closed-loop rule, ``jacobian``, ``inline`` or ``reverse`` (``sim.GRADIENTS``).
      devices: split each batch over this many devices (None: 1; ``batch`` must be a
        multiple).
      checkpoint_every: policy-gradient steps between checkpoints.
      cache_dir: JAX compilation cache ("" disables).
      init_policy: a policy folder (``save_policy``'s; e.g. ``models/policy``) whose
        parameters start the run instead of a random initialisation ("" : random); its
        network must be this config's.  With ``bc_steps = 0`` the run continues training it.
    """

    out: str
    n_train: int = 512
    n_test: int = 64
    seed: int = 0
    hidden: int = 32
    mlp: tuple[int, ...] = (64, 64)
    lookahead_steps: tuple[int, ...] = (0, 10, 25, 50, 100)
    bc_steps: int = 1500
    bc_lr: float = 3e-3
    bc_batch: int = 64
    steps: int = 300
    lr: float = 1e-3
    batch: int = 32
    window_steps: int = 250
    effort_weight: float = 1e-3
    damping_scale: tuple[float, float] = (0.8, 1.2)
    mass_scale: tuple[float, float] = (0.8, 1.2)
    common_scale_fraction: float = 0.0
    posture_fraction: float = 0.75
    gradient: str = "jacobian"
    devices: int | None = None
    checkpoint_every: int = 25
    cache_dir: str = ""
    init_policy: str = ""
    finish_at_step: int = 0

    def validate(self) -> None:
        for name in ("n_train", "n_test", "hidden", "bc_batch", "batch", "window_steps", "checkpoint_every"):
            if getattr(self, name) < 1:
                raise ValueError(f"--{name.replace('_', '-')} must be >= 1, got {getattr(self, name)}")
        if not 0 <= self.finish_at_step <= self.steps:
            raise ValueError(f"--finish-at-step must be in [0, --steps {self.steps}], got {self.finish_at_step}")
        for name in ("bc_steps", "steps"):
            if getattr(self, name) < 0:
                raise ValueError(f"--{name.replace('_', '-')} must be >= 0, got {getattr(self, name)}")
        if not (self.lr > 0 and self.bc_lr > 0):
            raise ValueError("learning rates must be > 0")
        for name in ("damping_scale", "mass_scale"):
            lo, hi = getattr(self, name)
            if not 0 < lo <= hi:
                raise ValueError(f"{name} must be 0 < low <= high, got {(lo, hi)}")
        if self.devices is not None and (self.devices < 1 or self.batch % self.devices):
            raise ValueError(f"--batch {self.batch} must be a multiple of --devices {self.devices}")
        if not 0.0 <= self.common_scale_fraction <= 1.0:
            raise ValueError(f"--common-scale-fraction must be in [0, 1], got {self.common_scale_fraction}")
        if not 0.0 <= self.posture_fraction <= 1.0:
            raise ValueError(f"--posture-fraction must be in [0, 1], got {self.posture_fraction}")
        if self.gradient not in GRADIENTS:
            raise ValueError(f"unknown gradient {self.gradient!r}; choose one of {', '.join(GRADIENTS)}")
        if self.init_policy and not pathlib.Path(self.init_policy).is_dir():
            raise ValueError(f"--init-policy {self.init_policy}: no such folder; give a policy folder "
                             "(policy.json + policy_params.npz, e.g. models/policy)")

    @property
    def last_step(self) -> int:
        """The policy-gradient step the run ends at."""
        return self.finish_at_step or self.steps

    @property
    def test_seed(self) -> int:
        return self.seed + 1_000_003

    def movement_distribution(self) -> MovementDistribution:
        return MovementDistribution(posture_fraction=self.posture_fraction)

    def policy(self) -> TrackingPolicy:
        return TrackingPolicy(hidden=self.hidden, mlp=tuple(self.mlp), lookahead_steps=tuple(self.lookahead_steps))


# --------------------------------------------------------------------------- checkpoints

CHECKPOINT = "checkpoint"
CHECKPOINT_ARRAYS = "checkpoint.npz"
CHECKPOINT_STATE = "checkpoint.json"


_WHERE_KEPT = ("out", "cache_dir")
"""Configuration fields that say where a run is kept, not what it computes."""


def same_run(saved_config: dict, config: dict) -> bool:
    """Whether a checkpoint written under ``saved_config`` continues the run ``config`` (both
    JSON forms of a :class:`PolicyConfig`): every field equal but where it is kept (its
    folder, moved; its compilation cache, elsewhere)."""
    return {k: v for k, v in saved_config.items() if k not in _WHERE_KEPT} == \
        {k: v for k, v in config.items() if k not in _WHERE_KEPT}


def save_checkpoint(out: pathlib.Path, params, opt_state, state: dict) -> None:
    """Arrays (params, optimiser state) to ``checkpoint.npz``, the rest to ``checkpoint.json``:
    nothing that runs code on load (:mod:`mjx_finger.store.checkpoints`)."""
    from mjx_finger.store import checkpoints as checkpoint

    checkpoint.save(out, {"params": params, "opt_state": opt_state, "state": state}, CHECKPOINT)


def load_checkpoint(out: pathlib.Path, params_template, opt_template):
    """``(params, opt_state, state)`` from :func:`save_checkpoint`'s files, on the templates' structures."""
    from mjx_finger.store import checkpoints as checkpoint

    if not checkpoint.exists(out, CHECKPOINT) and not (pathlib.Path(out) / f"{CHECKPOINT}.pkl").exists():
        raise PolicyTrainingError(f"--resume: no checkpoint in {out} ({CHECKPOINT_ARRAYS} + {CHECKPOINT_STATE}); "
                                  "run without --resume to start")
    try:
        saved = checkpoint.load(out, CHECKPOINT, templates={"params": params_template, "opt_state": opt_template})
    except checkpoint.CheckpointError as err:
        raise PolicyTrainingError(f"--resume: {err}") from None
    # plain-dict params come back as numpy arrays: check them against the template too
    leaves_t = jax.tree_util.tree_leaves(params_template)
    if (jax.tree_util.tree_structure(saved["params"]) != jax.tree_util.tree_structure(params_template)
            or any(np.shape(a) != np.shape(t) for a, t in zip(jax.tree_util.tree_leaves(saved["params"]), leaves_t))):
        raise PolicyTrainingError(f"--resume: the checkpoint in {out} does not match this configuration "
                                  "(network sizes or optimiser); use another --out")
    cast = lambda tree, template: jax.tree_util.tree_map(  # noqa: E731
        lambda a, t: jnp.asarray(a, dtype=jnp.asarray(t).dtype), tree, template)
    return cast(saved["params"], params_template), cast(saved["opt_state"], opt_template), saved["state"]


# --------------------------------------------------------------------------- training


_NOT_IN_PROGRAM = ("out", "cache_dir", "checkpoint_every", "init_policy", "finish_at_step", "seed", "n_train",
                   "n_test", "bc_steps", "bc_lr", "bc_batch", "posture_fraction", "damping_scale", "mass_scale",
                   "common_scale_fraction")
"""Configuration fields that do not shape the policy-gradient step's program (its stored trace's key)."""


def _schedule(lr: float, steps: int):
    return optax.warmup_cosine_decay_schedule(lr / 10, lr, min(20, max(steps, 1)), max(steps, 21), lr / 20)


def train_policy(config: PolicyConfig, resume: bool = False, progress: bool = True, time_budget_s: float | None = None,
                 stop_after_steps: int | None = None, finish_at_budget: bool = False) -> dict:
    """Run (or continue) a policy training; write the run folder; return the metrics.

    ``time_budget_s``: stop once this much wall time has passed (checked between steps,
    counted from this call; e.g. inside a capped GPU call), ``stop_after_steps``: once the
    policy-gradient phase reaches this step; either writes the checkpoint and returns
    ``{"interrupted_at_step": N, "phase": ...}``: continue with ``resume=True``.
    ``finish_at_budget``: when the budget runs out in the policy-gradient phase, finish
    there instead (write the policy, evaluate it; ``metrics["stopped_at_time_budget"]``)."""
    from tqdm import tqdm

    from mjx_finger.model.params import ParamIndex
    from mjx_finger.sim.rollout import jacobian_chunk_for_batch, to_mjx
    from mjx_finger.io_utils import enable_compilation_cache
    from mjx_finger.store.programs import strong_dtypes

    config.validate()
    out = pathlib.Path(config.out)
    out.mkdir(parents=True, exist_ok=True)
    enable_compilation_cache(config.cache_dir)
    t_start = time.perf_counter()
    m = policy_model()
    if m.nq != 3:
        raise PolicyTrainingError("the policy is trained on the bare finger (3 joints)")
    mx = to_mjx(m)
    policy = config.policy()
    dist = config.movement_distribution()
    train_moves = sample_movements(m, config.n_train, config.seed, dist, progress=progress)
    test_moves = sample_movements(m, config.n_test, config.test_seed, dist, progress=progress)
    lookahead = max(policy.lookahead_steps)
    data_s = time.perf_counter() - t_start

    bc_opt = optax.chain(optax.clip_by_global_norm(1.0), optax.adam(_schedule(config.bc_lr, config.bc_steps)))
    opt = optax.chain(optax.clip_by_global_norm(1.0), optax.adam(_schedule(config.lr, config.steps)))
    params, started_from = initial_policy_params(policy, config)
    bc_state, opt_state = bc_opt.init(params), opt.init(params)
    config_json = json.loads(json.dumps(dataclasses.asdict(config)))  # tuples as lists, as a checkpoint reads back
    state = {"phase": "bc", "step": 0, "bc_losses": [], "losses": [], "window_rmse_mm": [], "apg_step_s": [], "wall_s": 0.0,
             "config": config_json}
    if resume:
        params, both, saved = load_checkpoint(out, params, (bc_state, opt_state))
        bc_state, opt_state = both
        saved_config = json.loads(json.dumps(with_defaults(saved["config"], PolicyConfig)))
        if not same_run(saved_config, config_json):
            raise PolicyTrainingError("--resume: the checkpoint was written by a different configuration; "
                                      "use another --out")
        state = saved
    # fixed dtypes, committed to the device: else jit compiles the step a second time for the
    # strong-typed, committed arrays its first call returns (5 min here)
    from mjx_finger import distributed

    multi = distributed.is_multiprocess()  # one of several processes: every one runs this, process 0 writes
    params, bc_state, opt_state = jax.device_put(strong_dtypes((params, bc_state, opt_state)), jax.local_devices()[0])

    def checkpoint():
        state["wall_s"] = wall_before + time.perf_counter() - t_start
        arrays = distributed.to_host((params, (bc_state, opt_state))) if multi else (params, (bc_state, opt_state))
        save_checkpoint(out, *arrays, state)

    wall_before = state["wall_s"]

    def out_of_time():  # several processes stop where process 0's clock says
        late = time_budget_s is not None and time.perf_counter() - t_start > time_budget_s
        return distributed.agree(late) if multi and time_budget_s is not None else late

    def interrupted():
        checkpoint()
        return {"interrupted_at_step": state["step"], "phase": state["phase"], "bc_steps": len(state["bc_losses"])}

    # phase 1: behaviour cloning
    bc_loss = bc_loss_fn(policy, config.window_steps)
    bc_update = jax.jit(lambda p, s, b: _adam_step(bc_loss, bc_opt, p, s, b))
    done_bc = len(state["bc_losses"])
    if state["phase"] == "bc" and done_bc < config.bc_steps:
        bar = tqdm(total=config.bc_steps, initial=done_bc, disable=not progress, desc="policy/clone", unit="it")
        for i in range(done_bc, config.bc_steps):
            if out_of_time():
                bar.close()
                return interrupted()
            rng = np.random.default_rng([config.seed, 0, i])  # each step's draw from its index: resumable
            idx, start = windows(train_moves, rng, config.bc_batch, config.window_steps, lookahead)
            batch = jax.tree_util.tree_map(jnp.asarray, window_batch(train_moves, idx, start, config.window_steps,
                                                                     lookahead))
            params, bc_state, loss = bc_update(params, bc_state, batch)
            state["bc_losses"].append(float(loss))
            bar.set_postfix(force_rmse_n=f"{policy.max_force_n * math.sqrt(float(loss)):.2f}")
            bar.update(1)
        bar.close()
    state["phase"] = "apg"
    bc_s = time.perf_counter() - t_start - data_s

    # phase 2: analytic policy gradients through MJX
    chunk = jacobian_chunk_for_batch(config.batch)
    apg = apg_loss_fn(policy, mx, ParamIndex.from_model(m), config, jacobian_chunk=chunk)
    value_and_grad = jax.value_and_grad(apg, has_aux=True)

    def update(p, s, batch, ds, ms):
        (loss, rmse), g = value_and_grad(p, batch, ds, ms)
        upd, s = opt.update(g, s, p)
        return optax.apply_updates(p, upd), s, loss, rmse, optax.tree.norm(g)

    place = _batch_placement(config.devices)
    if multi:  # the batch split over every process's devices, the parameters replicated on them
        from mjx_finger.sim.parallel import device_mesh

        mesh = device_mesh()
        if config.batch % mesh.size:
            raise ValueError(f"--batch {config.batch} must be a multiple of the {mesh.size} devices of the "
                             f"{jax.process_count()} processes")
        place = lambda tree: distributed.put_global(tree, mesh)  # noqa: E731
        params, opt_state = distributed.put_global(distributed.to_host((params, opt_state)), mesh, batched=False)
        update = jax.jit(update)
    elif config.devices and config.devices > 1:
        update = jax.jit(update)
    else:  # one device: the trace is stored with the compilation cache, a resumed run skips it
        from mjx_finger.store.programs import LazyCachedJit

        # the step's program depends on the network, the schedule, the batch and the loss; not
        # on the movements, the randomisation draws (made outside it), the cloning or the end step
        program = {k: v for k, v in config_json.items() if k not in _NOT_IN_PROGRAM}
        update = LazyCachedJit(update, name="policy-update", description=program | {"jacobian_chunk": chunk},
                               cache_dir=config.cache_dir)
    bar = tqdm(total=config.last_step, initial=state["step"], disable=not progress, desc="policy/apg", unit="it")
    compile_s = None
    stopped_early = False
    t_apg = time.perf_counter()
    n_rollouts = 0
    while state["step"] < config.last_step:
        rng = np.random.default_rng([config.seed, 1, state["step"]])
        idx, start = windows(train_moves, rng, config.batch, config.window_steps, lookahead)
        batch = window_batch(train_moves, idx, start, config.window_steps, lookahead)
        ds, ms = finger_scales(rng, config)
        if not multi:
            batch, ds, ms = jax.tree_util.tree_map(jnp.asarray, (batch, ds, ms))
        batch, ds, ms = place((batch, ds, ms))
        t0 = time.perf_counter()
        new_params, new_state, loss, rmse, gnorm = update(params, opt_state, batch, ds, ms)
        loss = float(loss)
        if compile_s is None:
            compile_s = time.perf_counter() - t0
            t_apg = time.perf_counter()
        else:
            n_rollouts += config.batch
            state["apg_step_s"].append(time.perf_counter() - t0)
        if not (math.isfinite(loss) and math.isfinite(float(gnorm))):
            checkpoint()
            raise PolicyTrainingError(f"non-finite loss or gradient at step {state['step']}; the checkpoint "
                                      f"before it is in {out}; try a lower --lr")
        params, opt_state = new_params, new_state
        state["losses"].append(loss)
        state["window_rmse_mm"].append(1e3 * float(jnp.median(rmse)))
        state["step"] += 1
        bar.set_postfix(loss=f"{loss:.3e}", rmse_mm=f"{state['window_rmse_mm'][-1]:.2f}")
        bar.update(1)
        if state["step"] % config.checkpoint_every == 0:
            checkpoint()
        if state["step"] < config.last_step and finish_at_budget and out_of_time():
            stopped_early = True
            break
        if state["step"] < config.last_step and (out_of_time() or state["step"] == stop_after_steps):
            bar.close()
            return interrupted()
    bar.close()
    apg_s = time.perf_counter() - t_apg
    if multi:
        params, opt_state = distributed.to_host((params, opt_state))
    checkpoint()
    if multi and not distributed.is_writer():  # process 0 evaluates and writes the results
        return {"process_id": jax.process_index(), "apg_steps": state["step"], "losses": state["losses"]}
    meta = {"trained_by": "python -m train policy", "config": state["config"], "steps": state["step"],
            "bc_steps": len(state["bc_losses"])}
    if started_from is not None:  # the lineage: how the starting policy was trained
        meta["started_from"] = started_from
    save_policy(out / "policy", policy, params, meta=meta)
    return finish(config, m, policy, params, state, test_moves, out,
                  timing={"data_s": data_s, "bc_s": bc_s, "apg_compile_s": compile_s, "apg_s": apg_s,
                          "apg_window_rollouts_per_s": n_rollouts / apg_s if apg_s > 0 and n_rollouts else None,
                          "apg_steps_timed": max(0, state["step"] - 1)},
                  stopped_at_time_budget=stopped_early, trace_cache=getattr(update, "status", "jit"))


def initial_policy_params(policy: TrackingPolicy, config: PolicyConfig) -> tuple[dict, dict | None]:
    """``(params, started_from)``: a random initialisation from the seed (``started_from``
    None), or ``config.init_policy``'s parameters (checked to be this network's) and that
    folder's meta (how it was trained)."""
    if not config.init_policy:
        return policy.init(jax.random.PRNGKey(config.seed)), None
    from mjx_finger.policy.network import load_policy

    start, params, meta = load_policy(config.init_policy)
    if start != policy:
        raise ValueError(f"--init-policy {config.init_policy}: its network {start.config()} is not this run's "
                         f"{policy.config()}; pass the same --hidden (and sizes) or another policy")
    return jax.tree_util.tree_map(jnp.asarray, params), meta


def _batch_placement(devices: int | None):
    """``place(tree)``: the batch's leading axis split over the first ``devices`` devices
    (``mjx_finger.sim.parallel``'s mesh; jit then runs each device's share), or as is (None / 1)."""
    if not devices or devices == 1:
        return lambda tree: tree
    from jax.sharding import NamedSharding
    from jax.sharding import PartitionSpec as P

    from mjx_finger.sim.parallel import AXIS, device_mesh

    sharding = NamedSharding(device_mesh(devices), P(AXIS))
    return lambda tree: jax.device_put(tree, sharding)


def _adam_step(loss_fn, opt, params, opt_state, batch):
    loss, grads = jax.value_and_grad(loss_fn)(params, batch)
    updates, opt_state = opt.update(grads, opt_state, params)
    return optax.apply_updates(params, updates), opt_state, loss


def finish(config, m, policy, params, state, test_moves, out: pathlib.Path, timing: dict,
           stopped_at_time_budget: bool = False, trace_cache: str | None = None) -> dict:
    """Evaluate on the held-out set and the thesis tasks; write metrics and figures."""
    from mjx_finger.viz import plots

    t0 = time.perf_counter()
    heldout = track_rmse_m(m, policy, params, test_moves)
    tasks = thesis_task_rmse_m(m, policy, params)
    eval_s = time.perf_counter() - t0
    metrics = {
        "heldout": summary_mm(heldout), "heldout_rmse_mm": (1e3 * heldout).tolist(),
        "thesis_tasks_rmse_mm": {k: 1e3 * v for k, v in tasks.items()},
        "bc_steps": len(state["bc_losses"]), "apg_steps": state["step"], "apg_steps_planned": config.last_step,
        "apg_schedule_steps": config.steps,
        "stopped_at_time_budget": stopped_at_time_budget,
        "trace_cache": trace_cache,  # the policy-gradient step: "loaded" (a stored trace), "exported", "jit"
        "final_bc_force_rmse_n": policy.max_force_n * math.sqrt(state["bc_losses"][-1]) if state["bc_losses"] else None,
        "final_window_rmse_mm": state["window_rmse_mm"][-1] if state["window_rmse_mm"] else None,
        "apg_losses": list(state["losses"]),
        "timing_s": {**timing, "eval_s": eval_s, "wall_s": state["wall_s"]},
        "backend": jax.default_backend(), "device": str(jax.devices()[0].device_kind),
        "n_train": config.n_train, "n_test": config.n_test, "seed": config.seed, "test_seed": config.test_seed,
        "randomised": {"damping_scale": list(config.damping_scale), "mass_scale": list(config.mass_scale),
                       "common_scale_fraction": config.common_scale_fraction},
        "policy_folder": str(out / "policy"),
    }
    write_json(out / "metrics.json", metrics)
    write_json(out / "config.json", state["config"])
    curves = {"policy gradient (window RMSE, mm)": state["window_rmse_mm"]}
    plots.plot_loss(curves, out / "loss.png", title="policy training: median window fingertip RMSE (mm)")
    if state["bc_losses"]:
        plots.plot_loss({"force RMSE (N)": policy.max_force_n * np.sqrt(state["bc_losses"])}, out / "clone_loss.png",
                        title="behaviour cloning: force RMSE (N)")
    plots.plot_histogram(1e3 * heldout, out / "heldout_rmse.png", xlabel="fingertip RMSE (mm)",
                         title=f"held-out movements (n = {len(heldout)}): median {metrics['heldout']['median_mm']:.2f} mm")
    return metrics
