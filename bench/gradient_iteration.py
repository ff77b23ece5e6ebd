"""Gradient iteration: our MJX pipeline vs the thesis' approach and vs the C-MuJoCo peer.

One run, one machine, three measurements (issue #8, items 1, 2 and 6):

1. **iteration**: loss + gradient w.r.t. the thesis CTRNN's parameters on the full
   grasp (1 s at 1 ms, the thesis' angle loss ``angles``), for
   * MJX, as the trainer runs it (``mjx_finger.sim.rollout.rollout``), and MJX variants
     (``jax.checkpoint`` per step, scan unrolling, 2 ms step);
   * the thesis' approach rebuilt in our code: the SymPy reference
     (``thesis_faithful``) integrated with JAX's adaptive ``odeint``, the same CTRNN,
     gradient by JAX (odeint's adjoint).
   Median of ``--repeats`` after a warm-up call, the variants interleaved (ABAB...)
   so that load from other jobs on the machine hits them alike.
2. **peer**: C MuJoCo ``mj_step`` with ``mjd_transitionFD`` (centred, eps 1e-6) at
   each step, then a backward (adjoint) pass over those Jacobians in numpy, then the
   CTRNN's VJP: the same loss and gradient a MuJoCo user gets without MJX.  Its
   gradient is compared with MJX's (relative error), and the batch size at which a
   vmapped MJX gradient overtakes it in trajectories/s is measured.
3. **scaling**: time per gradient iteration vs horizon (0.5, 1, 2, 4 s) and vs
   timestep (0.5, 1, 2, 5 ms), with the fingertip error each timestep costs against
   a 0.1 ms C-MuJoCo run of the same forces.
4. **fixed**: the same problem with ``load_model(fixed_tendons=True)`` (FS, IO, FP as
   fixed tendons: the same finger, a cheaper step) against the spatial model, the
   thesis' approach, the C peer on both models and the vmapped batch, all in one
   interleaved round robin (not in the default sections).
5. **solver**: the trainer's default gradient with today's step (the constraint solve
   run to convergence, differentiated at its solution: ``docs/gradients.md``) against
   MJX's own step with one Newton iteration (before that fix), interleaved (not in the
   default sections).
6. **trainer**: the trainer's real gradient (fixed tendons, ``jacobian`` rule) batched over
   ``--batch-sizes`` against the C peer on the same model and host (not in the default
   sections; what ``scripts/gpu_run.sh`` measures on the GPU).

Usage::

    python -m bench.gradient_iteration [--sections iteration,peer,scaling,fixed,solver,trainer]
        [--repeats 5] [--batch-sizes 1,4,16,64] [--out FILE.json]

The results go to a new ``bench/results/gradient_iteration_<machine>-<UTC time>.json`` unless
``--out`` names a file (never one that exists), with the command, the commit and the machine.
float32: run with ``MJX_FINGER_X64=0`` (the JSON records the dtype).  ``bench/run_all.py``
runs everything and writes ``bench/results/run_all_<machine>-<UTC time>.json``.
"""

from __future__ import annotations

import argparse
import os
import pathlib
import platform
import statistics
import sys
import time

ROOT = pathlib.Path(__file__).resolve().parents[1]


def _host_devices_from_argv(argv) -> int:
    """``--host-devices N`` must act before JAX starts: XLA:CPU splits into ``N`` devices."""
    for i, a in enumerate(argv):
        if a == "--host-devices" and i + 1 < len(argv):
            return int(argv[i + 1])
        if a.startswith("--host-devices="):
            return int(a.split("=", 1)[1])
    return 1


if __name__ == "__main__" and _host_devices_from_argv(sys.argv) > 1:
    os.environ["XLA_FLAGS"] = (os.environ.get("XLA_FLAGS", "") + " --xla_force_host_platform_device_count="
                               f"{_host_devices_from_argv(sys.argv)}").strip()

import mjx_finger  # noqa: E402,F401  (float64 unless MJX_FINGER_X64=0)
import jax  # noqa: E402
import jax.numpy as jnp  # noqa: E402
import mujoco  # noqa: E402
import numpy as np  # noqa: E402
from mujoco import mjx  # noqa: E402

from mjx_finger.model import reference as R  # noqa: E402
from mjx_finger.control.controllers import ThesisCTRNN  # noqa: E402
from mjx_finger.io_utils import (ResultsExistError, command_line, new_results_path, provenance,  # noqa: E402
                                 refuse_overwrite, usable_cores, write_json)
from mjx_finger.tasks.losses import LOSSES  # noqa: E402
from mjx_finger.model.fixed_tendons import actuator_force_columns, ctrl_from_forces  # noqa: E402
from mjx_finger.model.finger import load_model  # noqa: E402
from mjx_finger.sim.rollout import jacobian_chunk_for_batch, rollout, rollout_c, to_mjx  # noqa: E402
from mjx_finger.tasks import thesis as T  # noqa: E402

LOSS = "angles"  # the thesis' opt_angles: RMS over joint angles and velocities
NOTE_CPU = ("CPU timings are medians of repeats on a 2-core machine shared with other "
            "developers' jobs; variants are interleaved so the load hits them alike")


# ---------------------------------------------------------------------------
# machine and timing helpers (shared by the other bench scripts)
# ---------------------------------------------------------------------------
def cpu_model() -> str:
    try:
        for line in pathlib.Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def machine_info() -> dict:
    dev = jax.devices()[0]
    return {
        "cpu": cpu_model(),
        "cores": usable_cores(),
        "backend": jax.default_backend(),
        "device": str(dev.device_kind),
        "jax": jax.__version__,
        "mujoco": mujoco.__version__,
        "x64": bool(jax.config.jax_enable_x64),
        "python": platform.python_version(),
    }


def machine_name(info: dict | None = None) -> str:
    """``cpu-<model>-<n>core`` or ``gpu-<model>``, lower case, for the results file."""
    info = info or machine_info()
    if info["backend"] == "gpu":
        kind = info["device"].lower()
        for short in ("h200", "h100", "a100", "l4", "t4"):
            if short in kind:
                return f"gpu-{short}"
        return "gpu-" + "".join(c if c.isalnum() else "-" for c in kind).strip("-")
    model = info["cpu"].lower().replace("(r)", "").replace("(tm)", "").replace("cpu", "")
    model = "-".join("".join(c if c.isalnum() else " " for c in model).split())
    return f"cpu-{model}-{info['cores']}core"


def result_path(prefix: str, info: dict | None = None, out: str | None = None) -> pathlib.Path:
    """``out`` if given (never an existing file: :class:`~mjx_finger.io_utils.ResultsExistError`),
    else a new ``bench/results/<prefix>_<machine>-<UTC time>.json``."""
    if out:
        return refuse_overwrite(out)
    return new_results_path(ROOT / "bench" / "results", f"{prefix}_{machine_name(info)}")



def block(x):
    return jax.block_until_ready(x)


def time_calls(fns: dict, repeats: int = 5, warmup: int = 1) -> dict:
    """Interleaved timing: ``{name: {"median_s", "min_s", "all_s", "first_s"}}``.

    Each function is called ``warmup`` times (the first call's time, compilation
    included, is kept as ``first_s``), then the functions are called in turn,
    ``repeats`` rounds, so that background load hits all of them alike.
    """
    out = {}
    for name, fn in fns.items():
        t0 = time.perf_counter()
        block(fn())
        out[name] = {"first_s": time.perf_counter() - t0, "all_s": []}
        for _ in range(warmup - 1):
            block(fn())
    for _ in range(repeats):
        for name, fn in fns.items():
            t0 = time.perf_counter()
            block(fn())
            out[name]["all_s"].append(time.perf_counter() - t0)
    for r in out.values():
        r["median_s"] = statistics.median(r["all_s"])
        r["min_s"] = min(r["all_s"])
    return out


# ---------------------------------------------------------------------------
# the full-grasp CTRNN problem
# ---------------------------------------------------------------------------
def grasp_problem(dt_s: float = 0.001, duration_s: float = 1.0, refsafe: bool = True,
                  fixed_tendons: bool = False, split_ed: bool = True):
    """``(m, target, controller, params)``: the grasp target (our MJCF under FP = 10 N)
    for ``duration_s`` at ``dt_s`` and the thesis CTRNN at its all-ones start
    (``refsafe``, ``fixed_tendons``: see ``mjx_finger.model.finger.load_model``)."""
    m = load_model(timestep_s=dt_s, refsafe=refsafe, fixed_tendons=fixed_tendons, split_ed=split_ed)
    t = T.times_s(duration_s, dt_s)
    tr = rollout_c(m, T.grasp_forces(t))
    from mjx_finger.tasks.losses import Target

    target = Target.from_trajectory(tr, forces_n=T.grasp_forces(t))
    target = jax.tree_util.tree_map(lambda x: jnp.asarray(x, dtype=jnp.float64 if jax.config.jax_enable_x64
                                                          else jnp.float32), target)
    ctrl = ThesisCTRNN(n_steps=len(t), dt_s=dt_s)
    return m, target, ctrl, ctrl.init()


def lean_rollout(mx, remat: bool = False, unroll: int = 1, warm_grad: bool = True):
    """``forces [T, 4] -> (qpos [T, nq], qvel [T, nv])``: the same step as
    ``sim.rollout`` (same carry, same sample convention), returning only the state,
    optionally with ``jax.checkpoint`` around each step and an unrolled scan."""
    d0 = mjx.make_data(mx)

    def step(carry, ctrl):
        qpos, qvel, warm = carry
        if not warm_grad:  # the warm start as a constant (what mjd_transitionFD assumes)
            warm = jax.lax.stop_gradient(warm)
        d = mjx.step(mx, d0.replace(qpos=qpos, qvel=qvel, qacc_warmstart=warm, ctrl=ctrl))
        return (d.qpos, d.qvel, d.qacc_warmstart), (qpos, qvel)

    if remat:
        step = jax.checkpoint(step)

    def run(forces):
        forces = jnp.asarray(forces, dtype=d0.qpos.dtype)
        _, (q, qd) = jax.lax.scan(step, (d0.qpos, d0.qvel, d0.qacc_warmstart), forces, unroll=unroll)
        return q, qd

    return run


def jacobian_rollout(mx, warm_grad: bool = True):
    """``forces [T, 4] -> states [T, nq + 2 nv]`` (``qpos, qvel, qacc_warmstart`` before each
    step, as ``sim.rollout`` samples them) with a custom reverse rule.

    Reverse mode through ``mjx.step`` on the CPU costs ~16x the forward step (XLA's
    CPU scatter-adds, the transposes of MJX's many gathers, dominate).  Here the
    forward pass also takes each step's full Jacobian ``[A_k | B_k] =
    d x_{k+1} / d(x_k, u_k)`` in *forward* mode (``jax.jacfwd``: 13 tangents,
    vectorised, no scatters), and the backward pass is the adjoint recursion of the
    C peer over those exact Jacobians: ``lam_{T-1} = g_{T-1}``, ``dL/du_k =
    B_k^T lam_{k+1}``, ``lam_k = g_k + A_k^T lam_{k+1}``.  The state includes the
    solver warm start, so the gradient equals reverse mode's to rounding.
    """
    d0 = mjx.make_data(mx)
    nq, nv = mx.nq, mx.nv
    nx = nq + 2 * nv

    def f_step(z):
        x, u = z[:nx], z[nx:]
        d = mjx.step(mx, d0.replace(qpos=x[:nq], qvel=x[nq:nq + nv], qacc_warmstart=x[nq + nv:], ctrl=u))
        return jnp.concatenate([d.qpos, d.qvel, d.qacc_warmstart])

    x0 = jnp.concatenate([d0.qpos, d0.qvel, d0.qacc_warmstart])

    def plain(x, u):
        y = f_step(jnp.concatenate([x, u]))
        return y, x

    def with_jac(x, u):
        if warm_grad:
            J, y = jax.jacfwd(lambda z: (f_step(z), f_step(z)), has_aux=True)(jnp.concatenate([x, u]))
            return y, (x, J)
        # tangents only for (qpos, qvel, ctrl); the warm start is held constant (as mjd_transitionFD does)
        warm, xv = x[nq + nv:], jnp.concatenate([x[:nq + nv], u])

        def g(z):
            return f_step(jnp.concatenate([z[:nq + nv], warm, z[nq + nv:]]))

        Jr, y = jax.jacfwd(lambda z: (g(z), g(z)), has_aux=True)(xv)
        J = jnp.concatenate([Jr[:, :nq + nv], jnp.zeros((nx, nv), Jr.dtype), Jr[:, nq + nv:]], axis=1)
        return y, (x, J)

    @jax.custom_vjp
    def states(forces):
        return jax.lax.scan(plain, x0, jnp.asarray(forces, x0.dtype))[1]

    def fwd(forces):
        xs, J = jax.lax.scan(with_jac, x0, jnp.asarray(forces, x0.dtype))[1]
        return xs, J

    def bwd(J, g):
        A, B = J[:, :, :nx], J[:, :, nx:]

        def body(lam, inp):
            a, b, gk = inp
            return gk + a.T @ lam, b.T @ lam

        _, du = jax.lax.scan(body, g[-1], (A[:-1], B[:-1], g[:-1]), reverse=True)
        return (jnp.concatenate([du, jnp.zeros((1, B.shape[2]), du.dtype)]),)

    states.defvjp(fwd, bwd)
    return states


def _finger_adr(m):
    from mjx_finger.model import constants as C

    qadr = np.array([m.joint(j).qposadr[0] for j in C.JOINTS])
    vadr = np.array([m.joint(j).dofadr[0] for j in C.JOINTS])
    return qadr, vadr


def angle_loss_from_state(q, qd, target, qadr, vadr):
    """The ``angles`` loss from raw state samples (same formula as ``losses.angles_velocities_rmse``)."""
    err = jnp.concatenate([q[:, qadr] - target.q_rad, qd[:, vadr] - target.qdot_rad_s], axis=-1)
    return jnp.sqrt(jnp.mean(err**2))


def batched_value_and_grad(m, target, ctrl, variant: str, n: int, chunk="auto", **jit_kwargs):
    """``(jit(vmap(value_and_grad(loss))), jacobian_chunk)`` for a batch of ``n`` parameter
    sets; the ``jacobian`` rule's chunk is ``chunk`` or, ``"auto"``,
    ``sim.jacobian_chunk_for_batch(n)`` (what a batched study uses); None for other rules.
    ``jit_kwargs`` go to ``jax.jit`` (e.g. ``out_shardings``)."""
    c = None
    if variant == "jacobian":
        c = jacobian_chunk_for_batch(n) if chunk == "auto" else int(chunk)
    return jax.jit(jax.vmap(jax.value_and_grad(mjx_loss_fn(m, target, ctrl, variant, c))), **jit_kwargs), c


def sharded_batched_value_and_grad(m, target, ctrl, n: int, mesh):
    """The ``jacobian`` rule's batched value-and-gradient with the batch of ``n`` split over
    ``mesh`` (each device runs ``n / devices`` lanes, chunked by the rule for its share):
    ``(fn, place, chunk)``, ``place(params_batch)`` puts the inputs on the mesh."""
    from jax.sharding import NamedSharding, PartitionSpec

    share = n // mesh.size
    if share * mesh.size != n:
        raise ValueError(f"batch {n} does not split over {mesh.size} devices")
    spec = NamedSharding(mesh, PartitionSpec(mesh.axis_names[0]))
    fn, chunk = batched_value_and_grad(m, target, ctrl, "jacobian", share, out_shardings=spec)
    return fn, (lambda pb: jax.device_put(pb, spec)), chunk


def mjx_loss_fn(m, target, ctrl, variant: str = "pipeline", jacobian_chunk: int | None = None):
    """``params -> loss``.  ``pipeline``: ``sim.rollout`` differentiated in reverse mode;
    ``rollout_remat``: the same with each step recomputed in the backward pass (``gradient="remat"``);
    ``jacobian``: ``sim.rollout(..., gradient="jacobian")`` (what ``python -m train`` runs:
    per-step Jacobians for all steps at once + the adjoint recursion); ``inline``: the same
    rule with the Jacobians taken inside the forward scan;
    ``lean``/``remat``/``remat_unroll4``: ``lean_rollout`` options.  ``jacobian_chunk``: steps per
    vectorised Jacobian batch of the ``jacobian`` rule (``sim.jacobian_chunk_for_batch`` under vmap)."""
    mx = to_mjx(m)
    if variant in ("pipeline", "rollout_remat", "jacobian", "inline"):  # sim.rollout's gradient rules
        metric = LOSSES[LOSS]
        gradient = {"pipeline": "reverse", "rollout_remat": "remat"}.get(variant, variant)
        return lambda p: metric(rollout(mx, ctrl.forces(p), gradient=gradient, jacobian_chunk=jacobian_chunk), target)
    if variant.startswith("fwdjac"):
        states = jacobian_rollout(mx, warm_grad="nowarm" not in variant)
        qadr, vadr = _finger_adr(m)

        columns_j = actuator_force_columns(m)

        def loss_j(p):
            f = ctrl.forces(p)
            xs = states(f if columns_j is None else f[:, columns_j])
            return angle_loss_from_state(xs[:, :m.nq], xs[:, m.nq:m.nq + m.nv], target, qadr, vadr)

        return loss_j
    remat = "remat" in variant
    unroll = int(variant.rsplit("unroll", 1)[1].split("_")[0]) if "unroll" in variant else 1
    run = lean_rollout(mx, remat=remat, unroll=unroll, warm_grad="nowarm" not in variant)
    qadr, vadr = _finger_adr(m)
    columns = actuator_force_columns(m)  # the four tensions -> the actuators (the ED's split-off T-strings)

    def loss(p):
        f = ctrl.forces(p)
        q, qd = run(f if columns is None else f[:, columns])
        return angle_loss_from_state(q, qd, target, qadr, vadr)

    return loss


def reference_loss_fn(m, target, ctrl, variant: str = "thesis_faithful"):
    """The thesis' approach: SymPy Lagrangian + adaptive ``odeint`` + the same CTRNN and loss."""
    params = R.FingerParams.from_mjmodel(m)
    metric = LOSSES[LOSS]
    dt = ctrl.dt_s

    def loss(p):
        f = ctrl.forces(p)
        ys = R.integrate_theta(f, dt, variant=variant, params=params)
        return metric(R.trajectory_from_theta(ys, f, dt, params), target)

    return loss


# ---------------------------------------------------------------------------
# the C-MuJoCo peer: FD Jacobians along a C rollout + a numpy adjoint pass
# ---------------------------------------------------------------------------
class CPeer:
    """Loss + gradient w.r.t. controller params with C MuJoCo and finite-difference Jacobians.

    Forward: ``x_{k+1} = step(x_k, u_k)`` with ``mj_step``; at each step
    ``mjd_transitionFD`` (centred, ``eps``) gives ``A_k = dx_{k+1}/dx_k`` and
    ``B_k = dx_{k+1}/du_k``.  Loss ``L = sqrt(mean_k mean_i e_{k,i}^2)`` over the
    samples ``x_0 .. x_{T-1}`` (``x_k`` before force ``k``, as in ``sim.rollout``).
    Backward: ``lam_{T-1} = g_{T-1}``, ``dL/du_k = B_k^T lam_{k+1}``,
    ``lam_k = g_k + A_k^T lam_{k+1}``; ``dL/du_{T-1} = 0``.  Then the CTRNN's VJP
    (JAX, jitted) maps ``dL/du`` to the parameters.
    """

    def __init__(self, m, target, ctrl, eps: float = 1e-6):
        self.m, self.ctrl, self.eps = m, ctrl, eps
        self.d = mujoco.MjData(m)
        self.qadr, self.vadr = _finger_adr(m)
        self.q_t = np.asarray(target.q_rad, dtype=np.float64)
        self.qd_t = np.asarray(target.qdot_rad_s, dtype=np.float64)
        self.forces = jax.jit(ctrl.forces)
        self.vjp = jax.jit(lambda p, ct: jax.vjp(ctrl.forces, p)[1](ct)[0])
        nx = 2 * m.nv + m.na
        self.A = np.zeros((ctrl.n_steps, nx, nx))
        self.B = np.zeros((ctrl.n_steps, nx, m.nu))
        # the four tensions -> the actuators (the ED's split-off T-string actuator takes the ED's)
        self.columns = actuator_force_columns(m)
        self.to_forces = np.eye(4) if self.columns is None else np.eye(4)[self.columns]  # [nu, 4]

    def value_and_grad(self, params):
        m, d = self.m, self.d
        f = np.asarray(self.forces(params), dtype=np.float64)
        n = len(f)
        mujoco.mj_resetData(m, d)
        qs = np.empty((n, m.nq))
        vs = np.empty((n, m.nv))
        A, B = self.A, self.B
        for k in range(n):
            qs[k] = d.qpos
            vs[k] = d.qvel
            if k == n - 1:
                break
            d.ctrl[:] = ctrl_from_forces(f[k], self.columns)
            mujoco.mjd_transitionFD(m, d, self.eps, 1, A[k], B[k], None, None)
            mujoco.mj_step(m, d)
        err = np.concatenate([qs[:, self.qadr] - self.q_t, vs[:, self.vadr] - self.qd_t], axis=1)
        loss = float(np.sqrt(np.mean(err**2)))
        # dL/dx_k in MuJoCo's tangent state [dqpos (nv), dqvel (nv), act]
        g = np.zeros((n, A.shape[1]))
        scale = 1.0 / (err.size * loss)
        g[:, self.vadr] = err[:, :3] * scale  # hinge joints: the qpos tangent of a joint is its dof
        g[:, m.nv + self.vadr] = err[:, 3:] * scale
        dldu = np.zeros((n, m.nu))
        lam = g[n - 1].copy()
        for k in range(n - 2, -1, -1):
            dldu[k] = B[k].T @ lam
            lam = g[k] + A[k].T @ lam
        grads = self.vjp(params, jnp.asarray(dldu @ self.to_forces, dtype=jnp.result_type(float)))
        return loss, grads


def tree_rel_err(a, b) -> float:
    fa = np.concatenate([np.ravel(x) for x in jax.tree_util.tree_leaves(a)])
    fb = np.concatenate([np.ravel(x) for x in jax.tree_util.tree_leaves(b)])
    return float(np.linalg.norm(fa - fb) / max(np.linalg.norm(fb), 1e-300))


def perturbed_params(params, n: int, seed: int = 0, scale: float = 0.05):
    """``n`` parameter sets around ``params`` (a leading batch axis), all different."""
    leaves, tree = jax.tree_util.tree_flatten(params)
    keys = jax.random.split(jax.random.PRNGKey(seed), len(leaves))
    out = [x[None] + scale * jax.random.normal(k, (n, *x.shape), dtype=x.dtype) for x, k in zip(leaves, keys)]
    return jax.tree_util.tree_unflatten(tree, out)


# ---------------------------------------------------------------------------
# trajectory accuracy
# ---------------------------------------------------------------------------
def tip_error_vs_fine(dt_s: float, duration_s: float = 1.0, fine_dt_s: float = 1e-4, forces_fn=T.grasp_forces):
    """Fingertip error (m) of a C-MuJoCo run at ``dt_s`` against ``fine_dt_s``, same forces,
    compared at the coarse sample times: ``{"rmse_m", "max_m"}``."""
    coarse = rollout_c(load_model(timestep_s=dt_s), forces_fn(T.times_s(duration_s, dt_s)))
    fine = rollout_c(load_model(timestep_s=fine_dt_s), forces_fn(T.times_s(duration_s, fine_dt_s)))
    ratio = int(round(dt_s / fine_dt_s))
    a = np.asarray(coarse.tip_xz_m)
    b = np.asarray(fine.tip_xz_m)[::ratio][: len(a)]
    e = np.linalg.norm(a - b, axis=1)
    return {"rmse_m": float(np.sqrt(np.mean((a - b) ** 2))), "max_m": float(e.max())}


def ctrnn_tip_error_vs_fine(dt_s: float, fine_dt_s: float = 1e-4, duration_s: float = 1.0, refsafe: bool = True):
    """Same, for the CTRNN start's forces (resampled by zero-order hold from 0.1 ms);
    ``refsafe`` for both models (at 0.1 ms MuJoCo's clamp never acts on this finger)."""
    n_fine = T.n_samples(duration_s, fine_dt_s)
    f_fine = np.asarray(jax.jit(ThesisCTRNN(n_steps=n_fine, dt_s=fine_dt_s).forces)(
        ThesisCTRNN(n_steps=n_fine, dt_s=fine_dt_s).init()))
    ratio = int(round(dt_s / fine_dt_s))
    f_coarse = f_fine[::ratio]
    f_fine_zoh = np.repeat(f_coarse, ratio, axis=0)[:n_fine]
    coarse = rollout_c(load_model(timestep_s=dt_s, refsafe=refsafe), f_coarse)
    fine = rollout_c(load_model(timestep_s=fine_dt_s, refsafe=refsafe), f_fine_zoh)
    a = np.asarray(coarse.tip_xz_m)
    b = np.asarray(fine.tip_xz_m)[::ratio][: len(a)]
    return {"rmse_m": float(np.sqrt(np.mean((a - b) ** 2))), "max_m": float(np.linalg.norm(a - b, axis=1).max())}


# ---------------------------------------------------------------------------
# sections
# ---------------------------------------------------------------------------
def section_iteration(repeats: int, variants=("pipeline", "jacobian", "remat", "fwdjac")) -> dict:
    m, target, ctrl, p = grasp_problem()
    fns = {}
    for v in variants:
        fns[f"mjx_{v}"] = jax.jit(jax.value_and_grad(mjx_loss_fn(m, target, ctrl, v)))
    fns["thesis_reference"] = jax.jit(jax.value_and_grad(reference_loss_fn(m, target, ctrl)))
    # 2 ms step: its own problem (1 s = 501 samples), target from the 2 ms model
    m2, target2, ctrl2, p2 = grasp_problem(dt_s=0.002)
    g2 = jax.jit(jax.value_and_grad(mjx_loss_fn(m2, target2, ctrl2, "jacobian")))
    # ... and with the joint limits kept at their MJCF stiffness (refsafe off, load_model)
    m3, target3, ctrl3, p3 = grasp_problem(dt_s=0.002, refsafe=False)
    g3 = jax.jit(jax.value_and_grad(mjx_loss_fn(m3, target3, ctrl3, "jacobian")))
    calls = {k: (lambda f=f: f(p)) for k, f in fns.items()}
    calls["mjx_jacobian_dt2ms"] = lambda: g2(p2)
    calls["mjx_jacobian_dt2ms_norefsafe"] = lambda: g3(p3)
    times = time_calls(calls, repeats=repeats)
    ref = times["thesis_reference"]["median_s"]
    values = {k: float(fns[k](p)[0]) for k in fns}
    grads = {k: fns[k](p)[1] for k in fns}
    out = {
        "setup": "full grasp target (our MJCF, FP = 10 N), 1 s at 1 ms, thesis CTRNN all-ones start, "
                 f"loss '{LOSS}'",
        "times": times,
        "loss_values": values,
        "grad_rel_err_vs_pipeline": {k: tree_rel_err(grads[k], grads["mjx_pipeline"]) for k in grads},
        "speedup_vs_thesis": {k: ref / v["median_s"] for k, v in times.items() if k != "thesis_reference"},
    }
    # trajectories for the CTRNN start: MJX (1 ms, 2 ms) vs 0.1 ms, and vs the thesis' model
    out["tip_error_vs_0.1ms_m"] = {"1ms": ctrnn_tip_error_vs_fine(0.001), "2ms": ctrnn_tip_error_vs_fine(0.002),
                                   "2ms_norefsafe": ctrnn_tip_error_vs_fine(0.002, refsafe=False)}
    f = np.asarray(jax.jit(ctrl.forces)(p))
    mj = rollout_c(m, f)
    params = R.FingerParams.from_mjmodel(m)
    for variant in ("thesis_faithful", "joint_torque"):
        ref_tr = R.simulate(f, ctrl.dt_s, variant=variant, params=params)
        out.setdefault("tip_rmse_vs_reference_model_m", {})[variant] = float(
            np.sqrt(np.mean((np.asarray(mj.tip_xz_m) - np.asarray(ref_tr.tip_xz_m)) ** 2)))
    return out


def section_iteration_mjx(repeats: int, variants=("pipeline", "jacobian", "fwdjac")) -> dict:
    """MJX only (no reference): for the float32 run (``MJX_FINGER_X64=0``).  Also the
    fingertip error of this precision against C MuJoCo (float64) for the same forces
    and whether the gradient is finite."""
    m, target, ctrl, p = grasp_problem()
    fns = {f"mjx_{v}": jax.jit(jax.value_and_grad(mjx_loss_fn(m, target, ctrl, v))) for v in variants}
    times = time_calls({k: (lambda f=f: f(p)) for k, f in fns.items()}, repeats=repeats)
    f = jax.jit(ctrl.forces)(p)
    tr = jax.jit(lambda f: rollout(to_mjx(m), f).tip_xz_m)(f)
    ref = rollout_c(m, np.asarray(f, dtype=np.float64))
    grads = {k: fns[k](p)[1] for k in fns}
    return {"times": times, "dtype": str(jnp.result_type(float)),
            "tip_rmse_vs_c_float64_m": float(np.sqrt(np.mean((np.asarray(tr, dtype=np.float64)
                                                              - np.asarray(ref.tip_xz_m)) ** 2))),
            "grad_finite": {k: bool(all(np.all(np.isfinite(np.asarray(x))) for x in jax.tree_util.tree_leaves(g)))
                            for k, g in grads.items()}}


def section_peer(repeats: int, batch_sizes) -> dict:
    m, target, ctrl, p = grasp_problem()
    peer = CPeer(m, target, ctrl)
    mjx_vg = jax.jit(jax.value_and_grad(mjx_loss_fn(m, target, ctrl, "jacobian")))
    pipe_vg = jax.jit(jax.value_and_grad(mjx_loss_fn(m, target, ctrl, "pipeline")))
    times = time_calls({"c_peer": lambda: peer.value_and_grad(p)[0], "mjx_jacobian": lambda: mjx_vg(p),
                        "mjx_pipeline": lambda: pipe_vg(p)}, repeats=repeats)
    lc, gc = peer.value_and_grad(p)
    lm, gm = pipe_vg(p)
    # agreement on several parameter sets (the all-ones start and perturbed ones)
    agree = [tree_rel_err(gc, gm)]
    agree_jac = [tree_rel_err(gc, mjx_vg(p)[1])]  # the jacobian rule (forward-mode step Jacobians)
    ps = perturbed_params(p, 3, seed=1, scale=0.3)
    for i in range(3):
        pi = jax.tree_util.tree_map(lambda x: x[i], ps)
        g_peer = peer.value_and_grad(pi)[1]
        agree.append(tree_rel_err(g_peer, pipe_vg(pi)[1]))
        agree_jac.append(tree_rel_err(g_peer, mjx_vg(pi)[1]))
    out = {"times": times, "loss_c": lc, "loss_mjx": float(lm), "grad_rel_err": agree,
           "grad_rel_err_jacobian": agree_jac,
           "c_peer_traj_per_s": 1.0 / times["c_peer"]["median_s"], "batched": {}, "batched_variant": "jacobian",
           "batched_reverse": {}}
    # batched MJX gradients (vmap over parameter sets) on this machine: the jacobian rule (what
    # a batched study runs), reverse mode for comparison up to N = 16
    one_device = {}  # the unsplit batch's (values, gradients), to check the split one against
    for n in batch_sizes:
        pb = perturbed_params(p, n)
        rules = {"batched": "jacobian"}
        if n <= 16:
            rules["batched_reverse"] = "pipeline"
        for key, variant in rules.items():
            bvg, chunk = batched_value_and_grad(m, target, ctrl, variant, n)
            t = time_calls({"b": lambda: bvg(pb)}, repeats=max(3, repeats // 2))["b"]
            if key == "batched":
                one_device[n] = bvg(pb)
            out[key][str(n)] = {"median_s": t["median_s"], "first_s": t["first_s"], "jacobian_chunk": chunk,
                                "traj_per_s": n / t["median_s"],
                                "vs_c_peer": (n / t["median_s"]) / out["c_peer_traj_per_s"]}
            print(f"  batched MJX gradient ({variant}) N={n}: {n / t['median_s']:.1f} traj/s", flush=True)
    if jax.device_count() > 1:
        # the same rule with the batch split over the devices (on the CPU: --host-devices N,
        # one XLA:CPU device per core, data parallelism instead of XLA's intra-op threads)
        from mjx_finger.sim.parallel import device_mesh

        mesh = device_mesh()
        out["batched_sharded"] = {}
        for n in batch_sizes:
            if n % mesh.size:
                continue
            pb = perturbed_params(p, n)
            fn, place, chunk = sharded_batched_value_and_grad(m, target, ctrl, n, mesh)
            pbs = place(pb)
            # interleaved with the C peer (ABAB...), so that the VM's load swings hit both alike
            tt = time_calls({"b": lambda: fn(pbs), "c": lambda: peer.value_and_grad(p)[0]}, repeats=repeats)
            t, c_same_run = tt["b"], 1.0 / tt["c"]["median_s"]
            v_split, g_split = fn(pbs)
            v_one, g_one = one_device[n]
            out["batched_sharded"][str(n)] = {
                "max_abs_value_diff_vs_one_device": float(jnp.max(jnp.abs(v_split - v_one))),
                "grad_rel_err_vs_one_device": tree_rel_err(g_one, g_split),
                "median_s": t["median_s"], "first_s": t["first_s"], "devices": mesh.size, "jacobian_chunk": chunk,
                "traj_per_s": n / t["median_s"], "c_peer_traj_per_s_interleaved": c_same_run,
                "vs_c_peer": (n / t["median_s"]) / c_same_run}
            print(f"  batched MJX gradient (jacobian, {mesh.size} devices) N={n}: {n / t['median_s']:.1f} traj/s, "
                  f"C peer interleaved {c_same_run:.1f}/s: {out['batched_sharded'][str(n)]['vs_c_peer']:.2f}x", flush=True)
    return out


def section_fixed(repeats: int, batch_sizes) -> dict:
    """Spatial vs fixed tendons (``load_model(fixed_tendons=True)``: FS, IO, FP as fixed
    tendons, the same finger), everything timed interleaved in one round robin: the
    thesis' approach, the C peer on both models, MJX's ``jacobian`` rule on both (1 ms;
    2 ms with refsafe off), and the vmapped batch on the fixed model (split over the
    devices with ``--host-devices``)."""
    problems = {"spatial": grasp_problem(), "fixed": grasp_problem(fixed_tendons=True),
                "spatial_dt2ms_norefsafe": grasp_problem(dt_s=0.002, refsafe=False),
                "fixed_dt2ms_norefsafe": grasp_problem(dt_s=0.002, refsafe=False, fixed_tendons=True)}
    m, target, ctrl, p = problems["spatial"]
    mf, target_f, _, _ = problems["fixed"]
    vg = {k: jax.jit(jax.value_and_grad(mjx_loss_fn(mm, tt, c, "jacobian"))) for k, (mm, tt, c, _) in problems.items()}
    peers = {"spatial": CPeer(m, target, ctrl), "fixed": CPeer(mf, target_f, ctrl)}
    thesis = jax.jit(jax.value_and_grad(reference_loss_fn(m, target, ctrl)))
    calls = {"thesis_reference": lambda: thesis(p),
             **{f"c_peer_{k}": (lambda pr=pr: pr.value_and_grad(p)[0]) for k, pr in peers.items()},
             **{f"mjx_jacobian_{k}": (lambda f=f, pp=problems[k][3]: f(pp)) for k, f in vg.items()}}
    mesh = None
    if jax.device_count() > 1:
        from mjx_finger.sim.parallel import device_mesh

        mesh = device_mesh()
    batches = {}  # n -> (jacobian chunk, devices the batch is split over)
    for n in batch_sizes:
        pb = perturbed_params(p, n)
        if mesh is not None and n % mesh.size == 0:
            fn, place, chunk = sharded_batched_value_and_grad(mf, target_f, ctrl, n, mesh)
            pb, devices = place(pb), mesh.size
        else:
            (fn, chunk), devices = batched_value_and_grad(mf, target_f, ctrl, "jacobian", n), 1
        batches[n] = (chunk, devices)
        calls[f"batched_fixed_{n}"] = lambda fn=fn, pb=pb: fn(pb)
    times = time_calls(calls, repeats=repeats)
    med = {k: v["median_s"] for k, v in times.items()}
    value_grad = {k: f(problems[k][3]) for k, f in vg.items()}
    values = {k: float(v) for k, (v, _) in value_grad.items()}
    grads = {k: g for k, (_, g) in value_grad.items()}
    out = {
        "setup": "full grasp target, 1 s at 1 ms (and 2 ms, refsafe off), thesis CTRNN all-ones start, "
                 f"loss '{LOSS}'; every entry timed in one interleaved round robin",
        "times": times,
        "speedup_vs_thesis": {k: med["thesis_reference"] / v for k, v in med.items() if k.startswith("mjx_")},
        "fixed_vs_spatial": {"mjx_1ms": med["mjx_jacobian_spatial"] / med["mjx_jacobian_fixed"],
                             "mjx_2ms_norefsafe": med["mjx_jacobian_spatial_dt2ms_norefsafe"]
                             / med["mjx_jacobian_fixed_dt2ms_norefsafe"],
                             "c_peer": med["c_peer_spatial"] / med["c_peer_fixed"]},
        "loss_values": values,
        "grad_rel_err_fixed_vs_spatial": {"1ms": tree_rel_err(grads["fixed"], grads["spatial"]),
                                          "2ms_norefsafe": tree_rel_err(grads["fixed_dt2ms_norefsafe"],
                                                                        grads["spatial_dt2ms_norefsafe"])},
        "grad_rel_err_vs_c_peer_fixed": tree_rel_err(grads["fixed"], peers["fixed"].value_and_grad(p)[1]),
        "c_peer_traj_per_s": {k: 1.0 / med[f"c_peer_{k}"] for k in peers},
        "mjx_single_traj_per_s": {k: 1.0 / med[f"mjx_jacobian_{k}"] for k in ("spatial", "fixed")},
        "batched_fixed": {},
    }
    for n, (chunk, devices) in batches.items():
        rate = n / med[f"batched_fixed_{n}"]
        out["batched_fixed"][str(n)] = {
            "median_s": med[f"batched_fixed_{n}"], "devices": devices, "jacobian_chunk": chunk, "traj_per_s": rate,
            "vs_c_peer_spatial": rate * med["c_peer_spatial"], "vs_c_peer_fixed": rate * med["c_peer_fixed"]}
    for k, v in med.items():
        print(f"  {k}: {v * 1e3:.1f} ms", flush=True)
    print(f"  fixed vs spatial: {out['fixed_vs_spatial']}; speedup vs thesis: {out['speedup_vs_thesis']}", flush=True)
    for n, r in out["batched_fixed"].items():
        print(f"  batched fixed N={n} ({r['devices']} device(s)): {r['traj_per_s']:.1f} traj/s = "
              f"{r['vs_c_peer_fixed']:.2f}x the C peer on the fixed model, {r['vs_c_peer_spatial']:.2f}x on the spatial",
              flush=True)
    return out


def section_edsplit(repeats: int) -> dict:
    """The ED split (``load_model(fixed_tendons=True)``'s ``split_ed``: the M-string a fixed
    tendon, the T-strings a spatial tendon with their own actuator) on the trainer's default
    gradient (1 s grasp, CTRNN, 1 ms, ``jacobian`` rule), in one interleaved round robin with
    the thesis' approach and the C peer on both models; the two MJX gradients' difference."""
    problems = {"fixed_nosplit": grasp_problem(fixed_tendons=True, split_ed=False),
                "fixed_split": grasp_problem(fixed_tendons=True)}
    m, target, ctrl, p = grasp_problem()
    vg = {k: jax.jit(jax.value_and_grad(mjx_loss_fn(mm, tt, c, "jacobian"))) for k, (mm, tt, c, _) in problems.items()}
    peers = {k: CPeer(mm, tt, c) for k, (mm, tt, c, _) in problems.items()}
    thesis = jax.jit(jax.value_and_grad(reference_loss_fn(m, target, ctrl)))
    calls = {"thesis_reference": lambda: thesis(p),
             **{f"c_peer_{k}": (lambda pr=pr: pr.value_and_grad(p)[0]) for k, pr in peers.items()},
             **{f"mjx_jacobian_{k}": (lambda f=f: f(p)) for k, f in vg.items()}}
    times = time_calls(calls, repeats=repeats)
    med = {k: v["median_s"] for k, v in times.items()}
    grads = {k: f(p)[1] for k, f in vg.items()}
    best_peer = min(med["c_peer_fixed_nosplit"], med["c_peer_fixed_split"])
    out = {"setup": "full grasp target, 1 s at 1 ms, thesis CTRNN all-ones start, fixed tendons with and without "
                    f"the ED split, loss '{LOSS}'; every entry timed in one interleaved round robin",
           "times": times, "ms_per_gradient": {k: 1e3 * v for k, v in med.items()},
           "x_thesis": {k: med["thesis_reference"] / med[f"mjx_jacobian_{k}"] for k in problems},
           "x_best_c_peer": {k: best_peer / med[f"mjx_jacobian_{k}"] for k in problems},
           "grad_rel_diff_split_vs_nosplit": tree_rel_err(grads["fixed_split"], grads["fixed_nosplit"]),
           "grad_rel_err_split_vs_c_peer": tree_rel_err(grads["fixed_split"], peers["fixed_nosplit"].value_and_grad(p)[1])}
    for k, v in out["ms_per_gradient"].items():
        print(f"  {k}: {v:.1f} ms", flush=True)
    print(f"  x thesis {out['x_thesis']}; x best C peer {out['x_best_c_peer']}; gradient split vs not "
          f"{out['grad_rel_diff_split_vs_nosplit']:.2e}, vs the C peer {out['grad_rel_err_split_vs_c_peer']:.2e}",
          flush=True)
    return out


def section_solver(repeats: int) -> dict:
    """The trainer's default gradient (1 s grasp, CTRNN, 1 ms, fixed tendons, ``jacobian`` rule)
    with the step it runs now (``constraint_solve.step``: the solve run to convergence, its
    derivative at the solution) against MJX's own step with one Newton iteration (what it
    ran before ``docs/gradients.md``'s fix), in one interleaved round robin, and the two
    gradients' relative difference (they differ: the old one is wrong at limit-riding states)."""
    from mujoco import mjx as _mjx

    from mjx_finger.sim import constraint_solve

    calls, grads = {}, {}
    for name in ("mjx_1iter", "converged_implicit"):
        m, target, ctrl, p = grasp_problem(fixed_tendons=True)
        saved = constraint_solve.step
        if name == "mjx_1iter":
            m.opt.iterations, m.opt.ls_iterations = 1, 4
            constraint_solve.step = _mjx.step
        try:  # traced (with the step in force) at this first call; jit keeps that trace
            fn = jax.jit(jax.value_and_grad(mjx_loss_fn(m, target, ctrl, "jacobian")))
            grads[name] = block(fn(p))[1]
        finally:
            constraint_solve.step = saved
        calls[name] = lambda fn=fn, p=p: fn(p)
    t = time_calls(calls, repeats=repeats)
    med = {k: v["median_s"] for k, v in t.items()}
    out = {"times": t, "ms_per_gradient": {k: 1e3 * v for k, v in med.items()},
           "converged_vs_1iter_cost": med["converged_implicit"] / med["mjx_1iter"],
           "grad_rel_diff": tree_rel_err(grads["converged_implicit"], grads["mjx_1iter"])}
    print(f"  ms per gradient: {out['ms_per_gradient']}; cost ratio {out['converged_vs_1iter_cost']:.3f}", flush=True)
    return out


def section_scaling(repeats: int, horizons=(0.5, 1.0, 2.0, 4.0), timesteps=(0.0005, 0.001, 0.002, 0.005)) -> dict:
    out = {"horizon": {}, "timestep": {}}
    for variant in ("jacobian",):
        for h in horizons:
            m, target, ctrl, p = grasp_problem(0.001, h)
            g = jax.jit(jax.value_and_grad(mjx_loss_fn(m, target, ctrl, variant)))
            t = time_calls({"g": lambda: g(p)}, repeats=max(3, repeats // 2))["g"]
            out["horizon"].setdefault(variant, {})[str(h)] = {"median_s": t["median_s"], "first_s": t["first_s"]}
            print(f"  horizon {h} s ({variant}): {t['median_s'] * 1e3:.0f} ms", flush=True)
    for dt in timesteps:
        m, target, ctrl, p = grasp_problem(dt, 1.0)
        g = jax.jit(jax.value_and_grad(mjx_loss_fn(m, target, ctrl, "jacobian")))
        t = time_calls({"g": lambda: g(p)}, repeats=max(3, repeats // 2))["g"]
        out["timestep"][str(dt)] = {"median_s": t["median_s"], "first_s": t["first_s"],
                                    "grasp_tip_error_vs_0.1ms_m": tip_error_vs_fine(dt),
                                    "ctrnn_tip_error_vs_0.1ms_m": ctrnn_tip_error_vs_fine(dt)}
        print(f"  dt {dt * 1e3:g} ms (jacobian): {t['median_s'] * 1e3:.0f} ms", flush=True)
    return out


def section_trainer(repeats: int, batch_sizes, reverse_sizes=()) -> dict:
    """The trainer's real gradient (``python -m train``'s defaults: 1 s grasp, thesis CTRNN,
    1 ms, fixed tendons, the ``jacobian`` rule through ``sim.rollout``'s converged constraint
    solve) batched over ``batch_sizes`` parameter sets, against the C peer on the same model
    and host (one thread); reverse mode (``sim.rollout(gradient="reverse")``) at
    ``reverse_sizes`` beside it.  Written for the GPU (``scripts/gpu_run.sh``); runs anywhere."""
    m, target, ctrl, p = grasp_problem(fixed_tendons=True)
    peer = CPeer(m, target, ctrl)
    t_peer = time_calls({"c_peer": lambda: peer.value_and_grad(p)[0]}, repeats=repeats)["c_peer"]
    out = {"model": "fixed_tendons", "c_peer": t_peer, "c_peer_traj_per_s": 1.0 / t_peer["median_s"],
           "jacobian": {}, "reverse": {}}
    print(f"  C peer (fixed tendons, one thread) {out['c_peer_traj_per_s']:.2f} traj/s", flush=True)
    for key, variant, sizes in (("jacobian", "jacobian", batch_sizes), ("reverse", "pipeline", reverse_sizes)):
        for n in sizes:
            pb = perturbed_params(p, n)
            t0 = time.perf_counter()
            bvg, chunk = batched_value_and_grad(m, target, ctrl, variant, n)
            values, grads = block(bvg(pb))
            compile_and_first_s = time.perf_counter() - t0
            t = time_calls({"b": lambda: bvg(pb)}, repeats=repeats, warmup=0)["b"]
            g0 = jax.tree_util.tree_map(lambda x: x[0], grads)
            p0 = jax.tree_util.tree_map(lambda x: x[0], pb)
            rel = tree_rel_err(peer.value_and_grad(p0)[1], g0) if n <= 4096 else None
            out[key][str(n)] = {"median_s": t["median_s"], "compile_and_first_s": compile_and_first_s,
                                "jacobian_chunk": chunk, "traj_per_s": n / t["median_s"],
                                "vs_c_peer": (n / t["median_s"]) / out["c_peer_traj_per_s"],
                                "grad_rel_err_vs_c_peer_lane0": rel,
                                "finite": bool(np.all(np.isfinite(np.asarray(values))))}
            print(f"  {key} N={n}: {n / t['median_s']:.1f} traj/s ({out[key][str(n)]['vs_c_peer']:.0f}x the C peer), "
                  f"compile+first {compile_and_first_s:.1f} s, lane-0 gradient vs C peer {rel}", flush=True)
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sections", default="iteration,peer,scaling")
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--batch-sizes", default="1,4,16,64")
    ap.add_argument("--reverse-sizes", default="", help="trainer section: batch sizes for reverse mode too")
    ap.add_argument("--out", help="JSON file (default: a new bench/results/gradient_iteration_<machine>-<UTC time>.json; "
                                  "never an existing one)")
    ap.add_argument("--host-devices", type=int, default=1,
                    help="split XLA:CPU into N devices (set before JAX starts; the peer section then also "
                         "times the batch split over them, one device per core)")
    args = ap.parse_args(argv)
    info = machine_info()
    try:
        out = result_path("gradient_iteration", info, args.out)
    except ResultsExistError as err:
        sys.exit(f"error: {err}")
    res = {"machine": info, "note": NOTE_CPU, "command": " ".join(["python", *sys.argv]),
           "provenance": provenance(command_line("bench.gradient_iteration", argv)),
           "jax_devices": [str(d) for d in jax.devices()]}
    for s in args.sections.split(","):
        t0 = time.perf_counter()
        print(f"== {s}", flush=True)
        if s == "iteration":
            res[s] = section_iteration(args.repeats)
        elif s == "iteration_mjx":
            res[s] = section_iteration_mjx(args.repeats)
        elif s == "peer_c":  # the C peer alone (e.g. on the GPU machine's CPU, as its baseline)
            m, target, ctrl, p = grasp_problem()
            mf, target_f, _, _ = grasp_problem(fixed_tendons=True)
            peer, peer_f = CPeer(m, target, ctrl), CPeer(mf, target_f, ctrl)
            t = time_calls({"c_peer": lambda: peer.value_and_grad(p)[0],
                            "c_peer_fixed": lambda: peer_f.value_and_grad(p)[0]}, repeats=args.repeats)
            res[s] = {"times": t, "c_peer_traj_per_s": 1.0 / t["c_peer"]["median_s"],
                      "c_peer_fixed_traj_per_s": 1.0 / t["c_peer_fixed"]["median_s"]}
            print(f"  C peer {res[s]['c_peer_traj_per_s']:.2f}/s, on the fixed-tendon model "
                  f"{res[s]['c_peer_fixed_traj_per_s']:.2f}/s", flush=True)
        elif s == "peer":
            res[s] = section_peer(args.repeats, [int(x) for x in args.batch_sizes.split(",")])
        elif s == "scaling":
            res[s] = section_scaling(args.repeats)
        elif s == "fixed":
            res[s] = section_fixed(args.repeats, [int(x) for x in args.batch_sizes.split(",")])
        elif s == "solver":
            res[s] = section_solver(args.repeats)
        elif s == "edsplit":
            res[s] = section_edsplit(args.repeats)
        elif s == "trainer":
            res[s] = section_trainer(args.repeats, [int(x) for x in args.batch_sizes.split(",")],
                                     [int(x) for x in args.reverse_sizes.split(",") if x])
        else:
            raise SystemExit(f"unknown section {s}")
        res[s]["section_wall_s"] = time.perf_counter() - t0
    write_json(out, res)
    print(f"wrote {out}")
    return res


if __name__ == "__main__":
    main()
