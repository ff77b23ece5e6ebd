"""The trainer's controllers on the hand: "press this key, keep the neighbour's key up" by
gradients through the hand's MJX rollout, several starts at once.

``python -m train hand-press --out DIR [--controller spline|ctrnn|neural] [--starts K]
[--juncturae-n-m K] [--still-deg D] [--reach]`` (``mjx-finger hand-press``).

The problem (:func:`build`): the two-finger hand with a key under each finger
(:func:`mjx_finger.hand.tasks.task_model`, or the sideways reach's
:func:`~mjx_finger.hand.tasks.reach_model`), the task :class:`mjx_finger.hand.tasks.PressTask`.
A controller of :mod:`mjx_finger.control.controllers` with one output per live actuator gives
each actuator's tension as a fraction of its maximum; the loss is the least-squares residual of
:func:`mjx_finger.hand.tasks.optimise_press` as a mean of squares:

    loss = mean_w ((0.99 s - d_p) / s)_+^2 + mean_t (3 (d_n - 1 mm) / s)_+^2
           [+ mean_t,j (|q_j - q_j(0)| - 0.6 band)_+^2]  + 0.003^2 mean(fraction^2)

(``s`` the key's stroke, ``d_p`` the presser's key depth over the hold window ``w``, ``d_n`` the
neighbour's key depth, ``q_j`` the neighbour's flexion joints when ``--still-deg`` is given).
Its gradient is ``jax.value_and_grad`` of :func:`mjx_finger.hand.sim.rollout` (reverse mode,
the constraint solve differentiated at its solution), ``jax.vmap``-ed over the starts and
sharded over the devices (:mod:`mjx_finger.sim.parallel`), one compiled call.

The starts (:func:`start_params`): the controller's own start (``init``: the spline and the
``neural`` network near ``init_force_n``, the thesis' all-ones CTRNN), then ``random_init`` of
keys folded from ``seed``.  Each start runs the trainer's host L-BFGS (:mod:`mjx_finger.train.lbfgs`),
the starts' evaluations batched by :class:`mjx_finger.train.batched.LanePool`.  With a still
band the loss comes in two stages: the press alone (the band's term weighted 0) until the start
presses with the neighbour's key up, then the whole loss (the band at :data:`STILL_WEIGHT`), the
L-BFGS memory restarted.  After each step a
start's parameters are replayed in C MuJoCo and judged by :func:`mjx_finger.hand.tasks.assess`;
a start ends once it meets the task (or after ``steps``).  The result is the first start that
met it (else the closest: pressed with the neighbour's key up, then the stillest neighbour),
replayed step by step.
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Callable

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
from mujoco import mjx

from mjx_finger.control.controllers import CONTROLLERS, make_controller
from mjx_finger.hand import sim as hand_sim
from mjx_finger.hand import tasks
from mjx_finger.hand.model import key_qpos_index
from mjx_finger.io_utils import DEFAULT_CACHE_DIR
from mjx_finger.sim.parallel import device_mesh, shard
from mjx_finger.train.batched import LanePool, lane_lbfgs_step
from mjx_finger.train.lbfgs import HostLBFGS


STILL_WEIGHT = 1.0
"""The still band's weight in the loss (per rad^2 of excess)."""


@dataclasses.dataclass(frozen=True)
class HandTrainConfig:
    """One hand training run.

    Attributes:
      controller: spline | ctrnn | neural (:data:`mjx_finger.control.controllers.CONTROLLERS`).
      starts: starts trained together (>= 1).
      steps: most L-BFGS steps a start takes.
      seed: the random starts' PRNG seed.
      juncturae_n_m: the juncturae's stiffness between the two EDs (N/m; 0: none).
      neighbour_still_deg: the neighbour's flexion joints must stay within this many degrees of
        their start (None: only its key is watched).
      reach: the presser's key one key pitch sideways (:func:`mjx_finger.hand.tasks.reach_model`).
      timestep_s: the simulation and control step (s).
      knots_per_s: the spline's knots per second.
      init_force_n: the spline's and the ``neural`` network's starting tension (N).
      linesearch_steps: most trials per L-BFGS line search.
      devices: devices the starts are split over (None: all JAX sees).
      cache_dir: JAX's persistent compilation cache ("" off).
    """

    controller: str = "spline"
    starts: int = 4
    steps: int = 30
    seed: int = 0
    juncturae_n_m: float = 0.0
    neighbour_still_deg: float | None = None
    reach: bool = False
    timestep_s: float = 0.002
    knots_per_s: float = 10.0
    init_force_n: float = 2.0
    linesearch_steps: int = 10
    devices: int | None = None
    cache_dir: str = str(DEFAULT_CACHE_DIR)

    def validate(self) -> None:
        if self.controller not in CONTROLLERS:
            raise ValueError(f"unknown controller {self.controller!r}; choose one of {', '.join(sorted(CONTROLLERS))}")
        if self.starts < 1 or self.steps < 1 or self.linesearch_steps < 1:
            raise ValueError(f"--starts, --steps and --linesearch-steps must be >= 1, got {self.starts}, "
                             f"{self.steps}, {self.linesearch_steps}")
        for name in ("juncturae_n_m", "timestep_s", "knots_per_s", "init_force_n"):
            v = getattr(self, name)
            if not (math.isfinite(v) and (v >= 0 if name == "juncturae_n_m" else v > 0)):
                raise ValueError(f"--{name.replace('_', '-')} must be a finite number "
                                 f"{'>= 0' if name == 'juncturae_n_m' else '> 0'}, got {v}")
        if self.neighbour_still_deg is not None and not self.neighbour_still_deg > 0:
            raise ValueError(f"--still-deg must be > 0 degrees, got {self.neighbour_still_deg}")


@dataclasses.dataclass
class HandProblem:
    """What :func:`build` makes of a config: the C and MJX models, the task, the controller
    (fractions of each live actuator's maximum), the live actuators and the loss."""

    config: HandTrainConfig
    model: mujoco.MjModel
    mjx_model: object
    task: tasks.PressTask
    controller: object
    live: np.ndarray
    max_force_n: np.ndarray
    loss: Callable
    fractions: Callable
    """``jax.jit(controller.forces)``: each live actuator's fraction of its maximum ``[T, n_live]``."""

    def ctrl_n(self, params) -> np.ndarray:
        """The tensions ``[T, nu]`` (N) of ``params``, for C MuJoCo."""
        frac = np.asarray(self.fractions(params), dtype=float)
        ctrl = np.zeros((len(frac), self.model.nu))
        ctrl[:, self.live] = frac * self.max_force_n
        return ctrl

    def assess(self, params) -> tuple[tasks.Assessment, np.ndarray]:
        """``params`` replayed step by step in C MuJoCo: the task's assessment and the tensions."""
        ctrl = self.ctrl_n(params)
        qpos, _ = hand_sim.rollout_c(self.model, ctrl)
        return tasks.assess(self.model, self.task, qpos[:-1]), ctrl


def build(config: HandTrainConfig) -> HandProblem:
    """The problem of ``config`` (module docstring)."""
    config.validate()
    make = tasks.reach_model if config.reach else tasks.task_model
    m = make(juncturae_n_m=config.juncturae_n_m, timestep_s=config.timestep_s)
    task = tasks.PressTask(neighbour_still_deg=config.neighbour_still_deg)
    T = int(round(task.duration_s / config.timestep_s))
    live = tasks.live_actuators(m)
    upper = m.actuator_ctrlrange[live, 1].astype(float)
    options = {"knots_per_s": config.knots_per_s} if config.controller == "spline" else {}
    if config.controller != "ctrnn":
        options["init_force_n"] = config.init_force_n / float(upper.max())
    controller = make_controller(config.controller, T, config.timestep_s, max_force_n=1.0, n_outputs=len(live),
                                 **options)
    mx = mjx.put_model(m)
    stroke = -float(m.jnt_range[m.joint(f"{task.presser}_key").id][0])
    kp, kn = key_qpos_index(m, task.presser), key_qpos_index(m, task.neighbour)
    nj = jnp.asarray(tasks.flexion_qpos(m, task.neighbour))
    w0, w1 = (int(round(s / config.timestep_s)) for s in task.hold_window_s)
    band = None if config.neighbour_still_deg is None else math.radians(0.6 * config.neighbour_still_deg)
    upper_j, live_j = jnp.asarray(upper), jnp.asarray(live)

    def loss(params, still_weight=1.0):
        frac = controller.forces(params)
        ctrl = jnp.zeros((T, m.nu), frac.dtype).at[:, live_j].set(frac * upper_j)
        q = hand_sim.rollout(mx, ctrl)[0][:-1]
        short = jnp.maximum(0.0, 0.99 * stroke - (-q[w0:w1, kp])) / stroke
        up = 3.0 * jnp.maximum(0.0, -q[:, kn] - 0.001) / stroke
        total = jnp.mean(short**2) + jnp.mean(up**2) + 0.003**2 * jnp.mean(frac**2)
        if band is not None:
            excess = jnp.maximum(0.0, jnp.abs(q[:, nj] - q[:1, nj]) - band)
            total = total + still_weight * STILL_WEIGHT * jnp.mean(excess**2)
        return total

    return HandProblem(config, m, mx, task, controller, live, upper, loss, jax.jit(controller.forces))


def start_params(problem: HandProblem):
    """``config.starts`` starts on a leading axis: the controller's own, then random ones."""
    key = jax.random.PRNGKey(problem.config.seed)
    ctl = problem.controller
    starts = [ctl.init(key)] + [ctl.random_init(jax.random.fold_in(key, i)) for i in range(1, problem.config.starts)]
    return jax.tree_util.tree_map(lambda *x: jnp.stack([jnp.asarray(v, jnp.result_type(float)) for v in x]), *starts)


@dataclasses.dataclass(frozen=True)
class HandTrainResult:
    """What :func:`train_hand` returns.

    Attributes:
      params: the chosen start's parameters.
      ctrl_n: their tensions ``[T, nu]`` (N), the rows :func:`mjx_finger.hand.sim.rollout_c` steps.
      assessment: their C-MuJoCo replay judged by the task.
      best_start: the chosen start's index.
      starts: one dict a start: ``start`` (default / random i), ``losses`` (per step),
        ``initial`` and ``final`` (the assessments, as dicts), ``met_at_step``, ``failure``.
      evaluations: batched value-and-gradient calls.
      compile_s: the first batched call's wall time (compilation included, s).
      wall_s: the whole run (s).
      problem: the problem trained.
    """

    params: object
    ctrl_n: np.ndarray
    assessment: tasks.Assessment
    best_start: int
    starts: list
    evaluations: int
    compile_s: float
    wall_s: float
    problem: HandProblem


def train_hand(config: HandTrainConfig, progress_fn: Callable[[int, int, dict], None] | None = None) -> HandTrainResult:
    """Train ``config.starts`` starts on the hand's task (module docstring).  ``progress_fn(step,
    steps, {"loss", "met"})`` is called after each batched evaluation (``step``: the mean steps
    taken, ``loss``: the best so far, ``met``: starts that met the task)."""
    from mjx_finger.io_utils import enable_compilation_cache

    t_start = time.perf_counter()
    enable_compilation_cache(config.cache_dir)
    problem = build(config)
    mesh = device_mesh(config.devices)
    K = config.starts
    params0 = start_params(problem)
    take = lambda tree, i: jax.tree_util.tree_map(lambda x: np.asarray(x[i]), tree)  # noqa: E731
    initial = [problem.assess(take(params0, i))[0] for i in range(K)]
    vg = jax.jit(jax.vmap(jax.value_and_grad(problem.loss)))

    host = HostLBFGS(memory_size=20, linesearch="zoom", max_linesearch_steps=config.linesearch_steps)
    losses = [[] for _ in range(K)]
    best = [(math.inf, take(params0, i)) for i in range(K)]
    met = [None] * K  # (step, params, assessment) once a start meets the task
    failure = [None] * K
    stage_two = [None] * K  # the step a start's second stage began at
    timing = {"t0": time.perf_counter(), "compile_s": None}

    staged = config.neighbour_still_deg is not None

    def program(i):
        def run(vg_lane):
            p, state = best[i][1], host.init(best[i][1])
            if initial[i].met:  # the start meets the task already: nothing to train
                met[i] = (0, p, initial[i])
                return
            weight = 0.0 if staged else 1.0  # stage 1 (with a still band): the press alone
            for step in range(config.steps):
                if any(x is not None for x in met):  # another start met the task: no need to go on
                    return
                taken = lane_lbfgs_step(host, vg_lane, weight, p, state, step, i, losses, best, failure)
                if taken is None:
                    return
                p, state, _ = taken
                if not all(np.isfinite(x).all() for x in jax.tree_util.tree_leaves(p)):
                    failure[i] = f"non-finite parameters after step {step}"
                    return
                a, _ = problem.assess(p)
                if a.met:
                    met[i] = (step + 1, p, a)
                    return
                if weight == 0.0 and a.pressed and a.neighbour_up:  # pressed: stage 2 holds the neighbour too
                    weight, state, best[i] = 1.0, host.init(p), (math.inf, p)
                    stage_two[i] = step + 1

        return run

    def on_round():
        if timing["compile_s"] is None:
            timing["compile_s"] = time.perf_counter() - timing["t0"]
        if progress_fn is not None:
            progress_fn(int(np.mean([len(x) for x in losses])), config.steps,
                        {"loss": min(b[0] for b in best), "met": sum(x is not None for x in met)})

    pool = LanePool(vg, place=lambda tree: shard(tree, mesh)[0], on_round=on_round)  # padded to the mesh
    pool.run([program(i) for i in range(K)], pads=[(best[i][1], 1.0) for i in range(K)])

    finals = []
    for i in range(K):
        if met[i] is not None:
            finals.append((met[i][1], met[i][2]))
        else:
            finals.append((best[i][1], problem.assess(best[i][1])[0]))
    chosen = next((i for i in range(K) if met[i] is not None), None)
    if chosen is None:  # the closest: pressed with the neighbour's key up, then the stillest, then the deepest
        chosen = max(range(K), key=lambda i: (finals[i][1].pressed and finals[i][1].neighbour_up,
                                              -finals[i][1].neighbour_max_joint_deg, finals[i][1].presser_max_depth_mm))
    params, assessment = finals[chosen]
    ctrl = problem.ctrl_n(params)  # the tensions the assessment replayed
    starts = [{"start": "default" if i == 0 else f"random {i}", "losses": losses[i],
               "initial": initial[i].as_dict(), "final": finals[i][1].as_dict(),
               "met_at_step": None if met[i] is None else met[i][0], "still_stage_from_step": stage_two[i],
               "failure": failure[i]} for i in range(K)]
    return HandTrainResult(params=params, ctrl_n=ctrl, assessment=assessment, best_start=chosen, starts=starts,
                           evaluations=pool.rounds, compile_s=timing["compile_s"] or 0.0,
                           wall_s=time.perf_counter() - t_start, problem=problem)
