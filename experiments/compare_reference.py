"""The thesis' experiments through the MuJoCo model and the SymPy references.

Prints a markdown table of fingertip RMSEs (sqrt of the mean over samples and both
coordinates of the squared difference, metres) and writes a new
``experiments/results/compare_reference-<UTC time>.json`` unless ``--out`` names a file (never one
that exists), with the command, the commit and the machine.

Columns: the headline ``MuJoCo vs thesis_faithful``, then a decomposition along the
chain  thesis_faithful -> (no ligaments) -> joint_torque -> MuJoCo:
  * ligaments: thesis_faithful vs thesis_faithful without its sigmoid ligaments;
  * abs->joint torques: thesis_faithful without ligaments vs joint_torque
    (tendon torques on the absolute angles without reactions vs joint torques);
  * joint_torque vs MuJoCo: the MJCF's fitted ED routing (ED-PIP/DIP arms), the
    joint-limit constraints, and the Euler step.

All runs use the same zero-order-hold force array at 1 ms (the thesis' sine was
continuous in t; the difference from sampling it is negligible here).

Usage:  python -m experiments.compare_reference [--mjx] [--out FILE.json]
"""

from __future__ import annotations

import argparse
import pathlib
import sys
import time

import jax

jax.config.update("jax_enable_x64", True)

import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402

ROOT = pathlib.Path(__file__).resolve().parents[1]

from mjx_finger.model import reference as R  # noqa: E402
from mjx_finger.io_utils import (ResultsExistError, command_line, new_results_path, provenance,  # noqa: E402
                                 refuse_overwrite, write_json)
from mjx_finger.tasks import thesis as T  # noqa: E402
from mjx_finger.model.finger import load_model  # noqa: E402

DT = 0.001


# the thesis' force profiles, defined once in mjx_finger.tasks.thesis (vectorised over time)
EXPERIMENTS = {"full_grasp": (T.grasp_forces, 1.0), "sine": (T.sine_forces, 1.8),
               "sudden_force_change": (T.step_forces, 1.5)}


def rmse(a, b):
    return float(np.sqrt(np.mean((np.asarray(a) - np.asarray(b)) ** 2)))


def mujoco_tip(m, forces, use_mjx):
    """Fingertip [T, 2] and joint angles [T, 3] at t = k dt from the MuJoCo model."""
    from mjx_finger.sim import rollout as sim

    tr = sim.rollout_jit(sim.to_mjx(m), jnp.asarray(forces)) if use_mjx else sim.rollout_c(m, forces)
    return np.asarray(tr.tip_xz_m), np.asarray(tr.q_rad)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--mjx", action="store_true", help="use the MJX rollout instead of C MuJoCo")
    ap.add_argument("--out", help="results file (default: a new experiments/results/compare_reference-<UTC time>.json; "
                                  "never an existing one)")
    args = ap.parse_args(argv)
    try:
        out = refuse_overwrite(args.out or new_results_path(ROOT / "experiments" / "results", "compare_reference"))
    except ResultsExistError as err:
        sys.exit(f"error: {err}")
    prov = provenance(command_line("experiments.compare_reference", argv))

    m = load_model()
    params = R.FingerParams.from_mjmodel(m)
    lo, hi = np.degrees(m.jnt_range[:, 0]), np.degrees(m.jnt_range[:, 1])
    results = {}
    for name, (fn, duration) in EXPERIMENTS.items():
        t0 = time.perf_counter()
        forces = fn(T.times_s(duration, DT))
        runs = {
            "thesis_faithful": R.simulate(forces, DT, variant="thesis_faithful", params=params),
            "thesis_no_ligaments": R.simulate(forces, DT, variant="thesis_faithful", params=params, ligaments=False),
            "joint_torque": R.simulate(forces, DT, variant="joint_torque", params=params),
        }
        tips = {k: np.asarray(v.tip_xz_m) for k, v in runs.items()}
        tips["mujoco"], q_mj = mujoco_tip(m, forces, args.mjx)
        q_deg = {k: np.degrees(np.asarray(v.q_rad)) for k, v in runs.items()}
        q_deg["mujoco"] = np.degrees(q_mj)
        results[name] = {
            "duration_s": duration,
            "rmse_m": {
                "mujoco_vs_thesis_faithful": rmse(tips["mujoco"], tips["thesis_faithful"]),
                "ligaments": rmse(tips["thesis_faithful"], tips["thesis_no_ligaments"]),
                "abs_vs_joint_torques": rmse(tips["thesis_no_ligaments"], tips["joint_torque"]),
                "joint_torque_vs_mujoco": rmse(tips["joint_torque"], tips["mujoco"]),
            },
            "final_tip_xz_m": {k: v[-1].tolist() for k, v in tips.items()},
            "q_range_deg": {k: [v.min(0).round(1).tolist(), v.max(0).round(1).tolist()] for k, v in q_deg.items()},
            "beyond_mujoco_limits_deg": {
                k: float(max((lo - v).max(), (v - hi).max(), 0.0)) for k, v in q_deg.items()
            },
            "wall_s": time.perf_counter() - t0,
        }
    backend = "MJX" if args.mjx else "C MuJoCo"
    print(f"| experiment | MuJoCo ({backend}) vs thesis_faithful | ligaments | abs->joint torques | "
          f"joint_torque vs MuJoCo |")
    print("|---|---|---|---|---|")
    for name, r in results.items():
        e = r["rmse_m"]
        print(f"| {name} ({r['duration_s']} s) | {e['mujoco_vs_thesis_faithful']:.4f} | {e['ligaments']:.4f} | "
              f"{e['abs_vs_joint_torques']:.4f} | {e['joint_torque_vs_mujoco']:.4f} |")
    print("\njoint ranges (deg, min/max of MCP, PIP, DIP flexion):")
    for name, r in results.items():
        for k, v in r["q_range_deg"].items():
            print(f"  {name:20s} {k:20s} {v}  beyond limits {r['beyond_mujoco_limits_deg'][k]:.1f}")
    write_json(out, {"backend": backend, "dt_s": DT, "experiments": results, "provenance": prov})
    print(f"\nwrote {out}")


if __name__ == "__main__":
    main()
