"""The training problem: a run's configuration (:class:`TrainConfig`) and what it builds
(:func:`build`: the model, the task, the controller, the loss and the optimiser)."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import optax

from mjx_finger.control.controllers import make_controller
from mjx_finger.io_utils import DEFAULT_CACHE_DIR
from mjx_finger.tasks.losses import parse_loss
from mjx_finger.model.finger import load_model
from mjx_finger.control.reflex import KD_NS_M, KP_N_M, reflex_for
from mjx_finger.sim.rollout import GRADIENTS, rollout, to_mjx
from mjx_finger.tasks.thesis import default_dt_s, make_task, uses_piano_key


class TrainingError(RuntimeError):
    """Training stopped: non-finite loss/gradient, or a bad resume; the last good checkpoint is kept."""


@dataclasses.dataclass(frozen=True)
class TrainConfig:
    """One training run; written to ``config.json`` in the run folder.

    Attributes:
      task: grasp | sine | circle | step | custom.
      out: run folder (created).
      controller: spline | ctrnn (the thesis') | neural (ours: ``controllers.PhaseCTRNN``).
      loss: loss spec (see ``mjx_finger.tasks.losses.parse_loss``); default: the task's.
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
        (``mjx_finger.tasks.thesis.default_dt_s``: 1 ms, 2 ms for keystroke).
      refsafe: MuJoCo's constraint time-constant clamp (``load_model(refsafe=)``);
        False keeps the joint limits at their MJCF stiffness at a 2 ms step (0.37 vs
        1.45 mm RMSE off a 0.1 ms run, ``docs/benchmarks.md``).
      knots_per_s: spline knots per second (spline controller); None: the task's
        default (40, keystroke 100: its press and release take 0.2-0.3 s).
      init: the controller's start.  "inverse": inverse kinematics/dynamics give the
        forces for the target (``mjx_finger.control.inverse``); the spline is fitted to them by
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
      reflex: close the loop with the stretch reflex (``mjx_finger.control.reflex``) around
        the target's joint angles; the controller then gives the feedforward.
        None: the task's default (on for keystroke, whose 2 s of frictional
        contact is too rough a landscape for open-loop gradients).
      reflex_kp_n_m, reflex_kd_ns_m: the reflex's stiffness (N/m) and damping (N s/m).
      surgery: tendon modifications applied to the model (``mjx_finger.model.surgery_ops``), a
        tuple of JSON-style dicts such as ``{"op": "cut", "tendon": "FS"}``.
      gradient: how the rollout is differentiated (``mjx_finger.sim.rollout.GRADIENTS``):
        "jacobian" (default: per-step forward-mode Jacobians for all steps at once,
        then the adjoint recursion; the same gradient, faster on the CPU than reverse
        mode: ``docs/benchmarks.md``), "inline" (the same rule
        with each step's Jacobians taken inside the rollout: about half the compile
        time, twice the run time), "reverse" (JAX reverse mode through every step) or
        "remat" (reverse mode recomputing each step in the backward pass: the fastest for
        batches of ten thousand and more on a GPU, ``docs/benchmarks.md``).
      fixed_tendons: simulate with ``load_model(fixed_tendons=True)`` (default): the
        pulley-routed FS, IO, FP as MuJoCo fixed tendons, the same finger (trajectories
        to 1e-15 rad) with a cheaper step (``docs/benchmarks.md``); the video is rendered with the spatial model.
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


def make_model(config: TrainConfig, dt_s: float, piano_key: bool, surgery=None, fixed_tendons=None):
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
    metric = parse_loss(config.loss) if config.loss else None  # a malformed spec fails before any model is built
    m = make_model(config, dt_s, piano_key)
    # the movement to make is the intact finger's, whatever the surgery did to the model
    intact = make_model(config, dt_s, piano_key, surgery=()) if config.surgery else m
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
    loss_spec = config.loss or task.default_loss
    metric = metric or parse_loss(loss_spec)
    controller = make_controller(config.controller, task.n_steps, dt_s, **options)
    target = task.target
    metric(_dummy_traj(target, with_key=piano_key), target)  # fail early on a loss the task cannot support

    qpos0 = task.qpos0
    reflex = None
    if config.reflex:
        if target.q_rad is None:
            from mjx_finger.control.inverse import inverse_kinematics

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
