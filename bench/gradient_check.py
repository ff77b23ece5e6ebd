"""The training gradients against central finite differences of the same MJX loss.

Three problems, each at its default start and at starts perturbed by 0.3 or 1.0 N(0, 1)
in the parameters the optimiser moves (a random unit direction ``v`` each):

* ``grasp``: the thesis' CTRNN on the 1 s grasp, angle loss, fixed tendons (what
  ``../shared/tools/gradient_vs_fd.py`` checks; the same starts and directions);
* ``keystroke``: the trainer's keystroke (spline + stretch reflex, the key's contact,
  2 ms), from its inverse-dynamics start;
* ``sysid``: the real-finger identification's loss (path metric, the three recordings,
  joint and sheath friction rows) w.r.t. its raw parameters, from the shipped set.

A start counts as *wrong* where the loss is smooth along ``v`` (the differences at
``eps`` 1e-5 and 1e-6 agree to 1e-3) and a rule's directional derivative is more than
1e-3 (relative) off the difference at 1e-6: the criterion of the shared tool.

    python -m bench.gradient_check --problem grasp [--starts 16] [--rules jacobian,reverse]
        [--solver converged|mjx-1iter] [--json FILE.json]

The rows go to a new ``bench/results/gradient_check_<problem>-<UTC time>.json`` unless ``--json``
names a file (never one that exists), with the command, the commit, the machine and (``sysid``)
the sha256 of the parameters and recordings it read.
"""

from __future__ import annotations

import argparse
import json
import pathlib
import sys
import time

import jax
import jax.numpy as jnp
import numpy as np
from jax.flatten_util import ravel_pytree

import mjx_finger  # noqa: F401  (float64)

EPS = (1e-5, 1e-6)
SYSID_DATA = pathlib.Path(__file__).resolve().parents[2] / "shared" / "physical"
RTOL = 1e-3


def grasp_setup(solver="converged") -> dict:
    """The grasp check's pieces: ``model`` (C, fixed tendons), ``mx``, ``target``, the thesis'
    CTRNN ``ctl``, its flat start ``flat0`` and ``unravel``."""
    from mjx_finger.control.controllers import ThesisCTRNN
    from mjx_finger.model.finger import load_model
    from mjx_finger.sim.rollout import to_mjx
    from mjx_finger.tasks.thesis import make_task

    m = load_model(fixed_tendons=True)
    if solver == "mjx-1iter":  # as before the fix: MJX's own step and solver, one Newton iteration
        from mujoco import mjx

        from mjx_finger.sim import constraint_solve

        m.opt.iterations, m.opt.ls_iterations = 1, 4
        constraint_solve.step = mjx.step
    ctl = ThesisCTRNN(n_steps=1001, dt_s=0.001)
    flat0, unravel = ravel_pytree(ctl.init())
    return {"model": m, "mx": to_mjx(m), "target": make_task("grasp", dt_s=0.001, model=m).target, "ctl": ctl,
            "flat0": flat0, "unravel": unravel}


def grasp_problem(rules, solver="converged"):
    from mjx_finger.tasks import losses as L
    from mjx_finger.sim.rollout import rollout

    g = grasp_setup(solver)

    def loss(flat, rule):
        forces = g["ctl"].forces(g["unravel"](flat))
        return L.angles_velocities_rmse(rollout(g["mx"], forces, gradient=rule), g["target"])

    return g["flat0"], {r: (lambda f, r=r: loss(f, r)) for r in rules}


def keystroke_problem(rules):
    import tempfile

    from mjx_finger.train.problem import TrainConfig, build

    from mjx_finger.train.step import initial_params

    flat0 = unravel = None
    losses = {}
    for rule in rules:
        setup = build(TrainConfig(task="keystroke", out=tempfile.mkdtemp(), gradient=rule, video=False))
        if flat0 is None:
            flat0, unravel = ravel_pytree(initial_params(setup))
        losses[rule] = lambda f, s=setup: s.loss_fn(unravel(f))
    return flat0, losses


def sysid_problem(rules, n_recordings=None):
    from mjx_finger.real import recordings as D
    from mjx_finger.real.identified import params_from_file
    from mjx_finger.sysid.batch import make_batch
    from mjx_finger.sysid.mjx_model import Problem

    if rules != ["reverse"]:
        raise SystemExit("the identification differentiates model parameters: only --rules reverse applies")
    from mjx_finger.model.finger import MODELS_DIR

    problem = Problem()
    recordings = list(D.load_recordings(SYSID_DATA).values())
    recordings = recordings[:n_recordings]  # None: all three
    from mjx_finger.sysid import freeset as F
    from mjx_finger.sysid.residuals import residual_fn

    batch = make_batch(recordings)
    residual = residual_fn(problem, batch, reg_weight=1e-4, ipj_weight=0.1)
    # the least-squares objective sum r^2, each parameter as lo + (hi - lo) sigmoid(f): every
    # perturbed start stays inside the bounds
    lo, hi = F.box()
    u = (F.full_vector(params_from_file(MODELS_DIR / "identified_params.json")) - lo) / (hi - lo)
    u = np.clip(u, 1e-4, 1 - 1e-4)
    flat0 = np.log(u) - np.log1p(-u)
    return flat0, {"reverse": lambda f: jnp.sum(residual(lo + (hi - lo) * jax.nn.sigmoid(f)) ** 2)}


def sysid_inputs() -> list:
    """The files the ``sysid`` problem reads: the shipped parameters and the recordings."""
    from mjx_finger.model.finger import MODELS_DIR
    from mjx_finger.real import recordings as D

    return [MODELS_DIR / "identified_params.json",
            *(SYSID_DATA / n / f"{n}{s}" for n in D.TRAJECTORIES for s in D.RECORDING_FILES)]


PROBLEMS = {"grasp": grasp_problem, "keystroke": keystroke_problem, "sysid": sysid_problem}
DEFAULT_RULES = {"grasp": "jacobian,reverse", "keystroke": "jacobian", "sysid": "reverse"}


def starts_and_directions(flat0, starts: int):
    """Yield ``(k, flat, v)``: start ``k``'s parameters and its random unit direction (the
    shared tool's: start 0 unperturbed, 1-7 by 0.3 N(0, 1), 8+ by 1.0 N(0, 1), seed 0)."""
    rs = np.random.RandomState(0)
    for k in range(starts):
        flat = np.asarray(flat0) + (0 if k == 0 else (0.3 if k < 8 else 1.0) * rs.randn(flat0.size))
        v = rs.randn(flat.size)
        yield k, flat, v / np.linalg.norm(v)


def check(flat0, losses, starts: int, log=print) -> dict:
    rules = list(losses)
    grads = {r: jax.jit(jax.grad(losses[r])) for r in rules}
    value = jax.jit(losses[rules[0]])
    rows, wrong = [], 0
    for k, flat, v in starts_and_directions(flat0, starts):
        t0 = time.perf_counter()
        g = {r: float(np.asarray(grads[r](jnp.asarray(flat))) @ v) for r in rules}
        fd = [(float(value(jnp.asarray(flat + e * v))) - float(value(jnp.asarray(flat - e * v)))) / (2 * e)
              for e in EPS]
        smooth = abs(fd[0] - fd[1]) <= RTOL * max(abs(fd[1]), 1e-12)
        err = {r: abs(g[r] - fd[1]) / max(abs(fd[1]), 1e-12) for r in rules}
        bad = smooth and max(err.values()) > RTOL
        wrong += bad
        rows.append({"start": k, "directional": g, "fd": dict(zip(map(str, EPS), fd)), "smooth": smooth,
                     "rel_err": err, "wrong": bool(bad)})
        log(f"start {k:2d}: " + " ".join(f"{r} {g[r]:+.6g}" for r in rules) + f" FD {fd[1]:+.6g} "
            f"({'smooth' if smooth else 'not smooth'}; worst rel. err {max(err.values()):.1e}, "
            f"{time.perf_counter() - t0:.0f} s){'  <-- wrong' if bad else ''}")
    log(f"{wrong} of {starts} starts: a gradient rule off by > {RTOL:g} relative where the loss is smooth")
    return {"starts": starts, "wrong": wrong, "rules": rules, "rows": rows}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--problem", default="grasp", choices=sorted(PROBLEMS))
    ap.add_argument("--starts", type=int, default=16)
    ap.add_argument("--rules", help="comma-separated rules (default: the problem's: "
                    + "; ".join(f"{k} {v}" for k, v in DEFAULT_RULES.items()) + ")")
    ap.add_argument("--solver", default="converged", choices=["converged", "mjx-1iter"],
                    help="grasp only: the project's step (converged solve, implicit derivative; default) or "
                         "MJX's own step with one Newton iteration (what the trainer ran before the fix)")
    ap.add_argument("--json", help="write the rows here (default: a new bench/results/gradient_check_<problem>-<UTC "
                                   "time>.json; never an existing one)")
    args = ap.parse_args(argv)
    rules = (args.rules or DEFAULT_RULES[args.problem]).split(",")
    if args.solver != "converged" and args.problem != "grasp":
        ap.error("--solver applies to --problem grasp only")
    from mjx_finger.io_utils import (ResultsExistError, command_line, new_results_path, provenance, refuse_overwrite,
                                     sha256_files, write_json)

    try:
        out = refuse_overwrite(args.json or new_results_path(pathlib.Path(__file__).resolve().parent / "results",
                                                             f"gradient_check_{args.problem}"))
    except ResultsExistError as err:
        sys.exit(f"error: {err}")
    flat0, losses = (grasp_problem(rules, args.solver) if args.problem == "grasp" else PROBLEMS[args.problem](rules))
    result = check(flat0, losses, args.starts, log=lambda s: print(s, flush=True))
    result.update(problem=args.problem, solver=args.solver, backend=jax.default_backend(), device=jax.devices()[0].device_kind,
                  provenance=provenance(command_line("bench.gradient_check", argv)))
    if args.problem == "sysid":
        result["sha256"] = sha256_files(sysid_inputs())
    write_json(out, result)
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
