"""The optax training loop: jitted update, progress bar, checkpoints, result files."""

from __future__ import annotations

import dataclasses
import json
import math
import pathlib
import signal
import time

import jax
import jax.numpy as jnp
import numpy as np
import optax

from mjx_finger.controllers import make_controller
from mjx_finger.io_utils import DEFAULT_CACHE_DIR, atomic_path, enable_compilation_cache, write_json  # noqa: F401 (re-exported)
from mjx_finger.losses import angle_rmse_rad, fingertip_rmse_m, parse_loss
from mjx_finger.model import load_model
from mjx_finger.reflex import KD_NS_M, KP_N_M, reflex_for
from mjx_finger.sim import GRADIENTS, rollout, rollout_c, to_mjx
from mjx_finger.tasks import default_dt_s, make_task, uses_piano_key
from mjx_finger.train.checkpoint import with_defaults



class TrainingError(RuntimeError):
    """Training stopped: non-finite loss/gradient, or a bad resume; the last good checkpoint is kept."""


@dataclasses.dataclass(frozen=True)
class TrainConfig:
    """One training run; written to ``config.json`` in the run folder.

    Attributes:
      task: grasp | sine | circle | step | custom.
      out: run folder (created).
      controller: spline | ctrnn (the thesis') | neural (ours: ``controllers.PhaseCTRNN``).
      loss: loss spec (see ``mjx_finger.losses.parse_loss``); default: the task's.
      steps: optimiser steps; None: the task's default (100, keystroke 30).
      seed: PRNG seed.
      optimizer: lbfgs (L-BFGS whose direction and line search run on the host around
        one compiled value-and-gradient, ``train.lbfgs``; default: these are smooth,
        deterministic least-squares problems, where it needs ~10x fewer steps than
        Adam) | adam (gradient clipping, warm-up + cosine schedule).
      linesearch: lbfgs' line search: "zoom" (strong Wolfe conditions) or
        "backtracking" (Armijo only: a rough contact landscape rarely satisfies the
        curvature condition anyway); each trial is one value-and-gradient call.
        None: the task's default (zoom).
      linesearch_steps: most trial steps per line search.
      lr: peak learning rate for adam (warm-up then cosine decay to lr/20).
      clip_norm: global gradient-norm clip (adam).
      dt_s: control and simulation step (s); None: the task's default
        (``mjx_finger.tasks.default_dt_s``: 1 ms, 2 ms for keystroke).
      refsafe: MuJoCo's constraint time-constant clamp (``load_model(refsafe=)``);
        False keeps the joint limits at their MJCF stiffness at a 2 ms step (0.37 vs
        1.45 mm RMSE off a 0.1 ms run, ``docs/benchmarks.md``).
      knots_per_s: spline knots per second (spline controller); None: the task's
        default (40, keystroke 100: its press and release take 0.2-0.3 s).
      init: the controller's start.  "inverse": inverse kinematics/dynamics give the
        forces for the target (``mjx_finger.inverse``); the spline is fitted to them by
        least squares, a network (ctrnn, neural) is pretrained on them as a teacher
        (``controllers.fit_to_forces``); gradients through the rollout then polish them.
        "default": the controller's own start (``init(PRNGKey(seed))``: the thesis'
        all-ones CTRNN, a random ``neural`` network, every spline tendon at 2 N).
        "constant": the spline's 2 N start (the same as "default" for the spline).
        None: the controller's default: "inverse" for the spline, "default" for the
        networks (so what they reach is learned, not the teacher's).
      reference: reference file for the custom task.
      curriculum_stages: horizon curriculum: the steps are split into this many
        stages; stage k scores only the first (k+1)/stages of the run (the rest
        is simulated but weighted 0), and the optimiser state restarts at each
        stage.  Long oscillating targets (sine, circle) need it to escape local
        minima; 1 disables it.
      tol: stop early once the loss is <= tol (loss units; 0 disables).  The
        default 5e-5 is 0.05 mm for the fingertip loss, 40x below the 2 mm target.
      stall_rtol: stop early once the best loss improved by less than this fraction
        over the last 5 steps (0 disables); None: the task's default (0, keystroke
        1e-3: its loss is mostly the effort term, which L-BFGS lowers by per mille).
      checkpoint_every: steps between checkpoints.
      video: render a video at the end (needs an OpenGL backend).
      cache_dir: JAX persistent compilation cache ("" to disable).
      piano_key: put the piano key in the model (None: the task's default, i.e.
        only for keystroke; False with keystroke trains the same fingertip path
        without the key, the unloaded comparison).
      reflex: close the loop with the stretch reflex (``mjx_finger.reflex``) around
        the target's joint angles; the controller then gives the feedforward.
        None: the task's default (on for keystroke, whose 2 s of frictional
        contact is too rough a landscape for open-loop gradients).
      reflex_kp_n_m, reflex_kd_ns_m: the reflex's stiffness (N/m) and damping (N s/m).
      surgery: tendon modifications applied to the model (``mjx_finger.surgery``), a
        tuple of JSON-style dicts such as ``{"op": "cut", "tendon": "FS"}``.
      gradient: how the rollout is differentiated (``mjx_finger.sim.GRADIENTS``):
        "jacobian" (default: per-step forward-mode Jacobians for all steps at once,
        then the adjoint recursion; the same gradient, 4.3x faster per grasp CTRNN
        gradient on the CPU, 134 vs 578 ms; ``sim.GRADIENTS``) or
        "reverse" (JAX reverse mode through every step).
      fixed_tendons: simulate with ``load_model(fixed_tendons=True)`` (default): the
        pulley-routed FS, IO, FP as MuJoCo fixed tendons, the same finger (trajectories
        to 1e-15 rad) with a cheaper step (the grasp CTRNN gradient 1.45x faster per
        core, ``docs/benchmarks.md``); the video is rendered with the spatial model.
        False: every tendon spatial.
      damping_scale, mass_scale: train on a changed finger: every joint's damping and
        every phalanx's mass (and inertia) times these factors (``load_model``; default 1,
        the nominal finger), e.g. 1.2 for the policy's robustness test
        (``docs/policy.md``: what the best open-loop profile reaches there).
    """

    task: str
    out: str
    controller: str = "spline"
    loss: str | None = None
    steps: int | None = None
    seed: int = 0
    optimizer: str = "lbfgs"
    linesearch: str | None = None
    linesearch_steps: int = 20
    lr: float | None = None
    clip_norm: float = 1.0
    dt_s: float | None = None
    refsafe: bool = True
    knots_per_s: float | None = None
    init: str | None = None
    reference: str | None = None
    curriculum_stages: int = 1
    tol: float = 5e-5
    stall_rtol: float | None = None
    checkpoint_every: int = 25
    video: bool = True
    cache_dir: str = str(DEFAULT_CACHE_DIR)
    piano_key: bool | None = None
    reflex: bool | None = None
    reflex_kp_n_m: float = KP_N_M
    reflex_kd_ns_m: float = KD_NS_M
    surgery: tuple = ()
    gradient: str = "jacobian"
    fixed_tendons: bool = True
    damping_scale: float = 1.0
    mass_scale: float = 1.0

    def validate(self) -> None:
        if self.steps is not None and self.steps < 1:
            raise ValueError(f"--steps must be >= 1, got {self.steps}")
        if self.dt_s is not None and not (self.dt_s > 0 and math.isfinite(self.dt_s)):
            raise ValueError(f"--dt must be > 0 s, got {self.dt_s}")
        if self.lr is not None and not self.lr > 0:
            raise ValueError(f"--lr must be > 0, got {self.lr}")
        if self.optimizer not in ("lbfgs", "adam"):
            raise ValueError(f"unknown optimizer {self.optimizer!r}; choose lbfgs or adam")
        if self.linesearch not in (None, "zoom", "backtracking"):
            raise ValueError(f"unknown linesearch {self.linesearch!r}; choose zoom or backtracking")
        if self.linesearch_steps < 1:
            raise ValueError(f"--linesearch-steps must be >= 1, got {self.linesearch_steps}")
        if self.gradient not in GRADIENTS:
            raise ValueError(f"unknown gradient {self.gradient!r}; choose one of {', '.join(GRADIENTS)}")
        if self.init not in (None, "inverse", "constant", "default"):
            raise ValueError(f"unknown init {self.init!r}; choose inverse, default or constant")
        if self.init == "constant" and self.controller != "spline":
            raise ValueError(f"--init constant is the spline's 2 N start; the {self.controller} controller "
                             "takes --init default (its own start) or inverse (pretrained on the inverse dynamics)")
        if not 1 <= self.curriculum_stages <= (self.steps or 10**9):
            raise ValueError(f"--curriculum-stages must be in 1..steps, got {self.curriculum_stages}")
        if not (self.reflex_kp_n_m >= 0 and self.reflex_kd_ns_m >= 0):
            raise ValueError(f"reflex gains must be >= 0, got kp {self.reflex_kp_n_m}, kd {self.reflex_kd_ns_m}")
        if self.stall_rtol is not None and not self.stall_rtol >= 0:
            raise ValueError(f"--stall-rtol must be >= 0, got {self.stall_rtol}")
        if self.checkpoint_every < 1:
            raise ValueError(f"--checkpoint-every must be >= 1, got {self.checkpoint_every}")
        for name in ("damping_scale", "mass_scale"):
            if not (getattr(self, name) > 0 and math.isfinite(getattr(self, name))):
                raise ValueError(f"--{name.replace('_', '-')} must be a factor > 0, got {getattr(self, name)}")


DEFAULT_LR = {"spline": 0.1, "ctrnn": 0.05, "neural": 0.01}


def default_init(controller: str) -> str:
    """The start a controller trains from when ``--init`` is not given."""
    return "inverse" if controller == "spline" else "default"


@dataclasses.dataclass
class Setup:
    """Everything a run needs, built from a config (pure functions inside)."""

    config: TrainConfig
    task: object
    model: object
    mjx_model: object
    controller: object
    loss_spec: str
    metric: object
    loss_fn: object
    optimizer: object
    reflex: object = None


def _model(config: TrainConfig, dt_s: float, piano_key: bool, surgery=None, fixed_tendons=None):
    """The run's MuJoCo model (``surgery``, ``fixed_tendons``: None = the config's)."""
    return load_model(timestep_s=dt_s, piano_key=piano_key, refsafe=config.refsafe,
                      damping_scale=config.damping_scale, mass_scale=config.mass_scale,
                      surgery=config.surgery if surgery is None else surgery,
                      fixed_tendons=config.fixed_tendons if fixed_tendons is None else fixed_tendons)


def build(config: TrainConfig) -> Setup:
    """Everything a run needs; ``Setup.config`` is ``config`` with the task's defaults
    filled in (every ``None`` option resolved), as written to ``config.json``."""
    config.validate()
    dt_s = config.dt_s if config.dt_s is not None else default_dt_s(config.task)
    piano_key = uses_piano_key(config.task, config.piano_key)
    m = _model(config, dt_s, piano_key)
    # the movement to make is the intact finger's, whatever the surgery did to the model
    intact = _model(config, dt_s, piano_key, surgery=()) if config.surgery else m
    task = make_task(config.task, dt_s=dt_s, reference=config.reference, model=intact)
    config = dataclasses.replace(
        config, dt_s=dt_s, piano_key=piano_key,
        steps=config.steps if config.steps is not None else task.default_steps,
        knots_per_s=config.knots_per_s if config.knots_per_s is not None else task.knots_per_s,
        linesearch=config.linesearch or task.linesearch, init=config.init or default_init(config.controller),
        reflex=config.reflex if config.reflex is not None else task.uses_reflex,
        stall_rtol=config.stall_rtol if config.stall_rtol is not None else task.stall_rtol)
    config.validate()
    mx = to_mjx(m)
    options = {"knots_per_s": config.knots_per_s} if config.controller == "spline" else {}
    controller = make_controller(config.controller, task.n_steps, dt_s, **options)
    loss_spec = config.loss or task.default_loss
    metric = parse_loss(loss_spec)
    target = task.target
    metric(_dummy_traj(target, with_key=piano_key), target)  # fail early on a loss the task cannot support

    qpos0 = task.qpos0
    reflex = None
    if config.reflex:
        if target.q_rad is None:
            from mjx_finger.inverse import inverse_kinematics

            q_plan = inverse_kinematics(np.asarray(target.tip_xz_m), m=m)
        else:
            q_plan = np.asarray(target.q_rad)
        reflex = reflex_for(m, q_plan, config.reflex_kp_n_m, config.reflex_kd_ns_m)

    def loss_fn(params, weight=None):
        tr = rollout(mx, controller.forces(params), qpos0=qpos0, reflex=reflex, gradient=config.gradient)
        return metric(tr, target.replace(weight=weight))

    if config.optimizer == "lbfgs":
        # optax's L-BFGS: what the batched study (train/study.py) runs under vmap; a single
        # run uses the same algorithm with the line search on the host (make_update)
        if config.linesearch == "zoom":
            linesearch = optax.scale_by_zoom_linesearch(max_linesearch_steps=config.linesearch_steps,
                                                        initial_guess_strategy="one")  # optax.lbfgs's own default
        else:
            linesearch = optax.scale_by_backtracking_linesearch(
                max_backtracking_steps=config.linesearch_steps, store_grad=True)
        optimizer = optax.lbfgs(memory_size=20, linesearch=linesearch)
    else:
        lr = config.lr or DEFAULT_LR[config.controller]
        schedule = optax.warmup_cosine_decay_schedule(
            init_value=lr / 10, peak_value=lr, warmup_steps=min(10, config.steps),
            decay_steps=max(config.steps, 11), end_value=lr / 20)
        optimizer = optax.chain(optax.clip_by_global_norm(config.clip_norm), optax.adam(schedule))
    return Setup(config, task, m, mx, controller, loss_spec, metric, loss_fn, optimizer, reflex)


def _dummy_traj(target, with_key: bool = False):
    from mjx_finger.trajectory import Trajectory

    T = np.shape(target.tip_xz_m)[0]
    z = np.zeros((T, 3))
    return Trajectory(time_s=np.zeros(T), qpos=z, qvel=z, q_rad=z, qdot_rad_s=z, tip_xz_m=np.zeros((T, 2)),
                      joints_xz_m=np.zeros((T, 4, 2)), tendon_length_m=np.zeros((T, 4)),
                      tendon_force_n=np.zeros((T, 4)), key_depth_m=np.zeros(T) if with_key else None)


def update_fn(setup: Setup):
    """Adam's optimiser step, not yet jitted: ``(params, opt_state, weight[T]) -> (params,
    opt_state, loss, grad_norm)``.  (L-BFGS steps run on the host: :func:`make_update`.)"""
    value_and_grad = jax.value_and_grad(setup.loss_fn)

    def update(params, opt_state, weight):
        loss, grads = value_and_grad(params, weight)
        updates, opt_state = setup.optimizer.update(grads, opt_state, params)
        return optax.apply_updates(params, updates), opt_state, loss, optax.tree.norm(grads)

    return update


def host_lbfgs(config: TrainConfig):
    """The trainer's L-BFGS (``train.lbfgs``): direction and line search on the host."""
    from mjx_finger.train.lbfgs import HostLBFGS

    return HostLBFGS(memory_size=20, linesearch=config.linesearch, max_linesearch_steps=config.linesearch_steps)


class HostLBFGSUpdate:
    """``update(params, opt_state, weight) -> (params, opt_state, loss, grad_norm)`` for
    L-BFGS: one stored, jitted ``value_and_grad(loss)`` (``train.traced``) called by
    the host-side line search of :class:`train.lbfgs.HostLBFGS`.  ``status`` as
    :class:`train.traced.LazyCachedJit`'s."""

    def __init__(self, setup: Setup):
        from mjx_finger.train.traced import LazyCachedJit

        self.lbfgs = host_lbfgs(setup.config)
        description = dict(trace_description(setup.config), part="value_and_grad")
        for k in ("optimizer", "linesearch", "linesearch_steps", "lr", "clip_norm", "curriculum_stages", "steps"):
            description.pop(k, None)  # the loss and its gradient do not depend on the optimiser
        self._value_and_grad = LazyCachedJit(jax.value_and_grad(setup.loss_fn), name=f"grad-{setup.config.task}",
                                             description=description, cache_dir=setup.config.cache_dir)

    @property
    def status(self):
        return self._value_and_grad.status

    def prefetch(self, params, opt_state, weight):
        """Start getting the compiled value and gradient for arguments shaped like these
        (:meth:`train.traced.LazyCachedJit.prefetch`)."""
        del opt_state  # the line search runs on the host: only the gradient is compiled
        self._value_and_grad.prefetch(params, weight)

    def __call__(self, params, opt_state, weight):
        vg = lambda p: self._value_and_grad(p, weight)  # noqa: E731
        return self.lbfgs.step(vg, params, opt_state)


def init_opt_state(setup: Setup, params):
    """The optimiser's state at ``params`` (host L-BFGS: a dict of numpy arrays)."""
    if setup.config.optimizer == "lbfgs":
        return host_lbfgs(setup.config).init(params)
    return _strong(setup.optimizer.init(params))


TRACE_IRRELEVANT = ("out", "video", "cache_dir", "checkpoint_every", "tol", "stall_rtol")
"""Config fields that do not change the traced optimiser step."""


def trace_description(config: TrainConfig) -> dict:
    """What the traced step depends on besides the source: the configuration (less
    :data:`TRACE_IRRELEVANT`) and the digest of the reference file, if any."""
    import hashlib

    desc = {k: v for k, v in dataclasses.asdict(config).items() if k not in TRACE_IRRELEVANT}
    if config.optimizer == "lbfgs":
        desc.pop("steps")  # only Adam's schedule depends on the step count
    if config.reference:  # the file's content, not where it lies
        desc["reference"] = hashlib.sha256(pathlib.Path(config.reference).read_bytes()).hexdigest()
    return json.loads(json.dumps(desc, default=str))


def make_update(setup: Setup):
    """The optimiser step ``(params, opt_state, weight[T]) -> (params, opt_state, loss,
    grad_norm)``: for L-BFGS a :class:`HostLBFGSUpdate`, for Adam the jitted
    :func:`update_fn`; either is traced at its first call.

    With a cache folder in the config the traced step is stored there
    (``train.traced``): a later process with the same configuration and source skips
    tracing and, through the compilation cache, compilation.  After the first call
    ``update.status`` says which happened (``loaded``/``exported``/``jit``).
    """
    from mjx_finger.train.traced import LazyCachedJit

    if setup.config.optimizer == "lbfgs":
        return HostLBFGSUpdate(setup)
    return LazyCachedJit(update_fn(setup), name=f"update-{setup.config.task}",
                         description=trace_description(setup.config), cache_dir=setup.config.cache_dir)


def curriculum(config: TrainConfig, time_s):
    """``(stage_of, stage_weight)`` of the horizon curriculum: the stage of an optimiser
    step, and a stage's sample weights ``[T]`` (1 up to its cut-off time, else 0)."""
    time_s = np.asarray(time_s)

    def stage_of(step):
        return min(config.curriculum_stages - 1, step * config.curriculum_stages // config.steps)

    def stage_weight(stage):
        cut = time_s[-1] * (stage + 1) / config.curriculum_stages
        return jnp.asarray((time_s <= cut + 1e-9).astype(float))

    return stage_of, stage_weight


def initial_params(setup: Setup):
    """The controller's start (``TrainConfig.init``): with "inverse" the spline's
    least-squares fit to the inverse-dynamics forces, or a network pretrained on them."""
    config = setup.config
    params = setup.controller.init(jax.random.PRNGKey(config.seed))
    if config.init != "inverse":
        return params
    forces = teacher_forces(setup)
    if config.controller == "spline":
        return setup.controller.fit(forces)
    from mjx_finger.controllers import fit_to_forces

    return fit_to_forces(setup.controller, params, forces)


def teacher_forces(setup: Setup):
    """The inverse-dynamics forces ``[T, 4]`` (N) for the run's target (``mjx_finger.inverse``)."""
    if setup.task.initial_forces is not None:
        return setup.task.initial_forces(setup.model, setup.task.target)
    from mjx_finger.inverse import initial_forces

    return initial_forces(setup.model, setup.task.target)[0]


def _strong(tree):
    """Arrays with fixed (not weak) dtypes, so the jitted update never retraces."""
    from mjx_finger.train.traced import strong_dtypes

    return strong_dtypes(tree)


CHECKPOINT = "checkpoint"
"""The checkpoint's stem: ``checkpoint.npz`` (arrays) + ``checkpoint.json`` (the rest), see
:mod:`mjx_finger.train.checkpoint`."""


def save_checkpoint(out: pathlib.Path, state: dict, name: str = CHECKPOINT) -> None:
    """``state`` to ``out/name.npz`` + ``out/name.json`` (no pickle), atomically."""
    from mjx_finger.train import checkpoint

    checkpoint.save(out, state, name)


def load_checkpoint(out: pathlib.Path, name: str = CHECKPOINT, templates: dict | None = None) -> dict:
    """The state :func:`save_checkpoint` wrote; ``templates`` rebuild its optimiser states
    (:func:`mjx_finger.train.checkpoint.load`).  An older version's ``name.pkl`` is refused, unopened."""
    from mjx_finger.train import checkpoint

    try:
        return checkpoint.load(out, name, templates)
    except checkpoint.CheckpointError as err:
        raise TrainingError(f"--resume: {err}") from None


def checkpoint_files(out: pathlib.Path, name: str = CHECKPOINT) -> str:
    """``out/name.{npz,json}``, for messages."""
    return f"{pathlib.Path(out) / name}.{{npz,json}}"


class StopRequest:
    """Turns SIGINT/SIGTERM into a flag the loop checks between steps."""

    def __init__(self):
        self.signal = None

    def __enter__(self):
        self._old = {s: signal.signal(s, self._handle) for s in (signal.SIGINT, signal.SIGTERM)}
        return self

    def _handle(self, signum, frame):
        self.signal = signum

    def __exit__(self, *exc):
        for s, h in self._old.items():
            signal.signal(s, h)


RESUMABLE_CHANGES = ("steps", "video", "cache_dir", "checkpoint_every", "tol", "stall_rtol")
"""Config fields that may differ between a checkpoint and the run that resumes it."""


def _same_run(a: dict, b: dict) -> bool:
    # compared as JSON: a checkpoint's config comes back from JSON (tuples as lists)
    strip = lambda d: json.loads(json.dumps({k: v for k, v in d.items() if k not in RESUMABLE_CHANGES},  # noqa: E731
                                            default=str))
    return strip(with_defaults(a, TrainConfig)) == strip(b)


STALL_WINDOW = 5
"""Steps over which ``stall_rtol`` measures the relative improvement."""


def _stalled(losses: list[float], rtol: float) -> bool:
    """Whether the loss improved by less than ``rtol`` (relative) over the last ``STALL_WINDOW`` steps."""
    if rtol <= 0 or len(losses) <= STALL_WINDOW:
        return False
    before, now = min(losses[:-STALL_WINDOW]), min(losses[-STALL_WINDOW:])
    return now > before * (1 - rtol)


def train(config: TrainConfig, resume: bool = False, progress: bool = True) -> dict:
    """Run (or, with ``resume``, continue) training; write the run folder; return the metrics."""
    from tqdm import tqdm

    config.validate()  # before anything is written
    setup = build(config)  # bad input (task, reference, surgery) fails here, before any global change
    enable_compilation_cache(config.cache_dir)
    out = pathlib.Path(config.out)
    out.mkdir(parents=True, exist_ok=True)
    config = setup.config  # the task's defaults filled in
    stage_of, stage_weight = curriculum(config, setup.task.target.time_s)
    update = make_update(setup)
    template = _strong(setup.controller.init(jax.random.PRNGKey(config.seed)))  # the params' structure
    # the step's program is loaded (or traced and compiled) in the background while the
    # start below is computed: a warm start's executable read overlaps the inverse dynamics
    # (an update without ``prefetch``, e.g. a test's stand-in, is traced at its first call)
    if hasattr(update, "prefetch"):
        update.prefetch(template, init_opt_state(setup, template), stage_weight(0))

    if resume:
        state = load_checkpoint(out, templates={"opt_state": init_opt_state(setup, template)})
        if not _same_run(state["config"], dataclasses.asdict(config)):
            raise TrainingError("--resume: the checkpoint in this folder was written by a different run "
                                "configuration (task, controller, loss, seed, lr ...); use another --out")
        params = _strong(state["params"])
        opt_state = state["opt_state"] if config.optimizer == "lbfgs" else _strong(state["opt_state"])
        start, losses, wall_before = int(state["step"]), [float(x) for x in state["losses"]], float(state["wall_s"])
        best = (float(state["best_loss"]), _strong(state["best_params"]))
    else:
        params = _strong(initial_params(setup))
        opt_state = init_opt_state(setup, params)
        start, losses, wall_before = 0, [], 0.0
        best = (math.inf, params)

    def checkpoint(step):
        save_checkpoint(out, {"config": dataclasses.asdict(config), "step": step, "params": params,
                              "opt_state": opt_state, "losses": losses, "best_loss": best[0],
                              "best_params": best[1], "wall_s": wall_before + time.perf_counter() - t_start})

    t_start = time.perf_counter()
    init_rmse = float(fingertip_rmse_m(score(setup, params)[1], setup.task.target)) if not resume else None
    compile_s = None
    stopped = None
    bar = tqdm(total=config.steps, initial=start, disable=not progress, unit="it", dynamic_ncols=True,
               desc=f"{config.task}/{config.controller}")

    with StopRequest() as stop:
        for step in range(start, config.steps):
            stage = stage_of(step)
            if step > 0 and stage != stage_of(step - 1):
                opt_state = init_opt_state(setup, params)  # new objective: restart the optimiser
                best = (math.inf, params)  # losses of different stages are not comparable
            t0 = time.perf_counter()
            new_params, new_opt_state, loss, gnorm = update(params, opt_state, stage_weight(stage))
            loss = float(loss)
            if compile_s is None:
                compile_s = time.perf_counter() - t0
            if not (math.isfinite(loss) and math.isfinite(float(gnorm))):
                checkpoint(step)
                bar.close()
                raise TrainingError(
                    f"non-finite {'loss' if not math.isfinite(loss) else 'gradient'} at step {step} "
                    f"(loss {loss}); stopped. The last good state (step {step}) is in {checkpoint_files(out)}; "
                    "try a lower --lr or a shorter --dt.")
            losses.append(loss)
            if loss < best[0]:
                best = (loss, params)  # the loss belongs to the params *before* this update
            params, opt_state = new_params, new_opt_state
            bar.set_postfix(loss=f"{loss:.3e}", stage=f"{stage + 1}/{config.curriculum_stages}")
            bar.update(1)
            if (step + 1) % config.checkpoint_every == 0:
                checkpoint(step + 1)
            last_stage = stage == config.curriculum_stages - 1
            if last_stage and (loss <= config.tol or _stalled(losses, config.stall_rtol)):
                checkpoint(step + 1)
                break
            if stop.signal is not None:
                stopped = step + 1
                checkpoint(step + 1)
                break
    bar.close()
    if stopped is not None:
        print(f"interrupted by signal {stop.signal}: checkpoint saved at step {stopped} in {checkpoint_files(out)}; "
              f"continue with --resume")
        return {"interrupted_at_step": stopped}
    # the params after the last update have not been scored yet: score them too
    final_loss = score(setup, params)[0]
    if math.isfinite(final_loss) and final_loss < best[0]:
        best = (final_loss, params)
    checkpoint(len(losses))
    write_json(out / "config.json", dataclasses.asdict(config))
    wall_s = wall_before + time.perf_counter() - t_start
    return finish(setup, best[1], losses, wall_s, compile_s or 0.0, out, init_rmse,
                  extra={"trace_cache": getattr(update, "status", None)})


def score(setup: Setup, params):
    """``(loss, trajectory, forces)`` for ``params``, simulated with C MuJoCo; ``forces``
    are the applied tensions ``[T, 4]`` (N: the feedforward plus the reflex, if any).

    C MuJoCo and the MJX rollout agree to ~1e-15 rad (tests/test_sim.py); using C
    here avoids compiling a second MJX function just for the final evaluation.
    """
    forces = np.asarray(jax.jit(setup.controller.forces)(params))
    tr = rollout_c(setup.model, np.clip(forces, 0.0, None), qpos0=setup.task.qpos0, reflex=setup.reflex)
    return float(setup.metric(tr, setup.task.target)), tr, np.asarray(tr.tendon_force_n)


def finish(setup: Setup, params, losses, wall_s, compile_s, out: pathlib.Path, init_rmse=None,
           extra: dict | None = None, extra_files: tuple = ()) -> dict:
    """Final rollout with the best parameters; write params, metrics, plots and video.
    ``extra`` is merged into the metrics; ``extra_files`` are result files the caller has
    written, listed first in ``metrics["files"]``."""
    final_loss, tr, forces = score(setup, params)
    target = setup.task.target
    metrics = {
        "task": setup.config.task,
        "controller": setup.config.controller,
        "loss": setup.loss_spec,
        "steps": len(losses),
        "max_steps": setup.config.steps,
        "wall_s": round(wall_s, 3),
        "compile_s": round(compile_s, 3),
        "s_per_step": round((wall_s - compile_s) / max(len(losses) - 1, 1), 4),
        "final_loss": final_loss,
        "fingertip_rmse_m": float(fingertip_rmse_m(tr, target)),
        "init_fingertip_rmse_m": init_rmse,
        "init": setup.config.init,
        "optimizer": setup.config.optimizer,
        "fingertip_mean_error_m": float(jnp.mean(jnp.linalg.norm(tr.tip_xz_m - target.tip_xz_m, axis=-1))),
        "angle_rmse_rad": float(angle_rmse_rad(tr, target)) if target.q_rad is not None else None,
        "max_force_n": float(jnp.max(forces)),
        "backend": jax.default_backend(),
        "device": str(jax.devices()[0].device_kind),
        "piano_key": tr.key_depth_m is not None,
        "reflex": None if setup.reflex is None else {"kp_n_m": setup.config.reflex_kp_n_m,
                                                       "kd_ns_m": setup.config.reflex_kd_ns_m},
    }
    metrics.update(extra or {})
    if setup.task.key_stroke_m is not None:
        from mjx_finger.piano import keystroke_metrics

        metrics.update(keystroke_metrics(setup.model, tr, forces, target, setup.task.key_stroke_m))
    with atomic_path(out / "params.npz") as tmp:
        flat = {"/".join(str(k.key) for k in path): np.asarray(v)
                for path, v in jax.tree_util.tree_flatten_with_path(params)[0]}
        with open(tmp, "wb") as f:
            np.savez(f, controller=setup.config.controller, **flat)
    tr.save_npz(out / "trajectory.npz")
    with atomic_path(out / "losses.json") as tmp:
        tmp.write_text(json.dumps(losses))
    metrics["files"] = list(extra_files) + write_figures(setup, tr, losses, out)
    if not setup.config.video:
        metrics["video"] = "off (--no-video)"
    else:  # last, after every other result: a broken renderer loses nothing
        metrics["video"] = write_video(setup, tr, out)
        if metrics["video"] == "written":
            metrics["files"].append("video.mp4")
    write_json(out / "metrics.json", metrics)
    return metrics


VIDEO_FAILED_EXIT_CODE = 3
"""The trainer's exit code when every result but the asked-for video was written."""


def video_failed(metrics: dict) -> bool:
    """Whether the run asked for a video and rendering it failed (``metrics["video"]``)."""
    return str(metrics.get("video", "")).startswith("failed")


def write_video(setup: Setup, tr, out: pathlib.Path) -> str:
    """Render ``out/video.mp4``; ``"written"``, or ``"failed: <reason>"`` when rendering
    fails (no GL backend, a broken encoder ...): the caller reports it, the run's other
    results stay."""
    target = setup.task.target
    ref = target.to_trajectory() if target.q_rad is not None else None
    try:
        from mjx_finger import render

        cfg = setup.config  # fixed tendons are not drawn: render the same finger with spatial ones
        shown = _model(cfg, cfg.dt_s, cfg.piano_key, fixed_tendons=False) if cfg.fixed_tendons else setup.model
        render.render_video(shown, tr, out / "video.mp4", reference=ref if ref is not None else target)
    except Exception as err:  # noqa: BLE001 - whatever broke, the training result is kept and the failure reported
        reason = " ".join(str(err).split()) or type(err).__name__
        return f"failed: {type(err).__name__}: {reason}"
    return "written"


def write_figures(setup: Setup, tr, losses, out: pathlib.Path) -> list[str]:
    """loss.png, forces.png, trajectory.png, angles.png (and keystroke.png); the video is
    :func:`write_video`'s."""
    files = []
    target = setup.task.target
    ref = target.to_trajectory() if target.q_rad is not None else None
    try:
        from mjx_finger import plots
    except ImportError:  # plotting is optional for the loop
        return files
    trn = tr
    plots.plot_loss(losses, out / "loss.png")
    plots.plot_forces(trn, out / "forces.png", reference=ref)
    plots.plot_trajectory(trn, out / "trajectory.png", reference=ref if ref is not None else target)
    files += ["loss.png", "forces.png", "trajectory.png"]
    if ref is not None:
        plots.plot_joint_angles(trn, out / "angles.png", reference=ref)
        files.append("angles.png")
    if setup.task.key_stroke_m is not None:
        plots.plot_keystroke(trn, out / "keystroke.png", target=target, stroke_m=setup.task.key_stroke_m)
        files.append("keystroke.png")
    return files
