"""The hand's sideways reach and the shared-flexor sweep (docs/hand.md).

``--task reach``: the index presses a key one key pitch (47 mm) away from the middle finger
(:func:`mjx_finger.hand.tasks.reach_model`), the middle finger's key <= 2 mm.  From every
tension 0 the pad misses the key and the residual has no gradient, so the start is the slip on
the side away from the middle finger (:func:`mjx_finger.hand.tasks.reach_start`: ``index_IOr``
at ``--start-slip-n`` at every knot, every other tension 0); the start's own assessment is
recorded beside the trained one.  Then the same reach with the middle finger also still (within
``--still-deg``), started from the trained reach's tensions.

``--task shared_flexor``: the independence task (the index presses its own key, the middle
finger's key <= 2 mm and its flexion joints within ``--still-deg`` of their start) with one
belly on both FPs, over the split's stiffness.  Each stiffness tries starts in order (the last
pressing stiffness's tensions, every tension 0, then seeded random tensions; each at most
``--attempt-s``) until one presses or its ``--budget-s`` is spent; the verdict is ``presses``
(the replayed rollout meets the task), ``cannot`` (:func:`mjx_finger.hand.bound.shared_flexor_bound`,
the presser's joint limits given ``--limit-margin-deg``) or ``undecided``.

Writes ``--out`` (a new ``experiments/results/hand_reach-<UTC>.json`` unless given) and the
tensions beside it (``<stem>_reach.npz``, ``<stem>_reach_still.npz``, ``<stem>_sf<k>.npz``);
never over an existing file.  With ``--evidence DIR`` (a new folder) also the surgery study's
files (:mod:`mjx_finger.hand.evidence`): ``DIR/verdicts.json`` and a folder per variant
(``reach``, ``reach_still``, ``shared_flexor_<k>``), each press's ``model.xml`` the variant's
hand (the moved key, the shared belly and its split) replayable with plain MuJoCo
(``python ../shared/tools/check_verdicts.py DIR`` for the presser's key,
``python -m mjx_finger.hand.evidence DIR`` for the whole task).
"""

from __future__ import annotations

import argparse
import pathlib
import sys
import time

import mujoco
import numpy as np

ROOT = pathlib.Path(__file__).resolve().parents[1]

from mjx_finger.hand import tasks  # noqa: E402
from mjx_finger.hand.bound import shared_flexor_bound  # noqa: E402
from mjx_finger.hand.model import finger_joints  # noqa: E402
from mjx_finger.hand.sim import rollout_c  # noqa: E402
from experiments.hand_independence import save_ctrl  # noqa: E402
from mjx_finger.io_utils import ResultsExistError, new_results_path, provenance, refuse_overwrite, write_json  # noqa: E402

FP_ARMS_M = np.array([0.022, 0.021, 0.012])
"""The FP's moment arms at MCP, PIP, DIP (m, constant: pulley-routed)."""


def reach_figures(m, qpos: np.ndarray) -> dict:
    """The index's ab/adduction and its pad's sideways position over ``qpos [T, nq]``."""
    abd = np.degrees(qpos[:, m.joint("index_MCP_abd").qposadr[0]])
    d = mujoco.MjData(m)
    pad = m.geom("index_fingertip_pad").id
    ys = []
    for q in qpos[_down(m, qpos)]:
        d.qpos[:] = q
        mujoco.mj_kinematics(m, d)
        ys.append(float(d.geom_xpos[pad, 1]))
    return {"max_abs_mcp_abd_deg": float(np.abs(abd).max()), "mcp_abd_range_deg": [float(abd.min()), float(abd.max())],
            "index_past_limit_deg": limit_excess_deg(m, qpos, "index"),
            "key_y_m": float(m.body("index_key").pos[1]),
            "pad_y_while_down_m": [min(ys), max(ys)] if ys else None}


def _write_variant(folder: pathlib.Path, row: dict, task: tasks.PressTask, r: tasks.PressResult, wall_s: float,
                   **model) -> dict:
    """The variant's row of the evidence's ``verdicts.json``, its ``folder`` written: the press's
    files where ``r`` meets the task (``model``: :func:`mjx_finger.hand.evidence.write_press`'s
    options), else the row with why it has none."""
    from mjx_finger.hand import evidence

    a = r.assessment
    if a.met:
        return evidence.write_press(folder, 0.0, task, r.ctrl_n, row, **model)
    if row.get("evidence") is None:
        row = {**row, "evidence": f"no press found in {wall_s:.1f} s (best: held {a.held_s:.3f} s, the neighbour's key "
                                  f"{max(a.neighbour_max_depth_mm, 0.0) + 0.0:.2f} mm down, its joints moved "
                                  f"{a.neighbour_max_joint_deg:.2f} deg)"}
    return evidence.write_unpressed(folder, row)


def _reach_variant(folder: pathlib.Path, name: str, task: tasks.PressTask, r: tasks.PressResult, wall_s: float) -> dict:
    row = {"name": name, "key_offsets_m": dict(tasks.REACH_OFFSETS_M),
           "verdict": "presses" if r.assessment.met else "undecided", "evidence": None}
    return _write_variant(folder, row, task, r, wall_s, key_offsets_m=tasks.REACH_OFFSETS_M)


def run_reach(args, out: pathlib.Path, evidence_rows: list | None = None) -> dict:
    """The reach and the still-neighbour reach; with ``args.evidence`` their rows appended to
    ``evidence_rows`` (folders ``reach``, ``reach_still``)."""
    m = tasks.reach_model()
    config = tasks.OptimiserConfig(threads=args.threads, time_budget_s=args.reach_budget_s)
    x0 = tasks.reach_start(m, args.start_slip_n, config.knots)
    t0 = time.perf_counter()
    r = tasks.optimise_press(m, tasks.PressTask(), config, x0=x0)
    wall = time.perf_counter() - t0
    start_q = rollout_c(m, tasks.knot_ctrl(m, x0, config.knots, tasks.PressTask().duration_s))[0][:-1]
    rec = {"key_offsets_m": tasks.REACH_OFFSETS_M, "start": {"slip": tasks.REACH_SLIP, "tension_n": args.start_slip_n,
                                                        **r.start.as_dict(), **reach_figures(m, start_q)},
           "trained": {**r.assessment.as_dict(), **reach_figures(m, r.qpos)}, "wall_s": wall, "threads": args.threads,
           "iterations": r.iterations, "rollouts": r.rollouts,
           "ctrl_sha256": save_ctrl(out.with_name(out.stem + "_reach.npz"), r.ctrl_n)}
    print(f"reach: start {r.start}\n       trained {r.assessment} {wall:.1f} s, "
          f"max |MCP_abd| {rec['trained']['max_abs_mcp_abd_deg']:.2f} deg", flush=True)
    if evidence_rows is not None:
        evidence_rows.append(_reach_variant(args.evidence / "reach", "reach", tasks.PressTask(), r, wall))
    task = tasks.PressTask(neighbour_still_deg=args.still_deg)
    t0 = time.perf_counter()
    s = start = tasks.optimise_press(m, task, config, x0=r.x)
    rounds, iterations, rollouts = 1, s.iterations, s.rollouts
    while not s.assessment.met and rounds < args.still_rounds and time.perf_counter() - t0 < args.reach_budget_s:
        s = tasks.optimise_press(m, task, config, x0=s.x)  # the least squares again, from where it stopped
        rounds, iterations, rollouts = rounds + 1, iterations + s.iterations, rollouts + s.rollouts
    wall = time.perf_counter() - t0
    rec["still"] = {"neighbour_still_deg": args.still_deg, "start": "the trained reach", "start_assessment":
                    start.start.as_dict(), "trained": {**s.assessment.as_dict(), **reach_figures(m, s.qpos)},
                    "wall_s": wall, "rounds": rounds, "iterations": iterations, "rollouts": rollouts,
                    "ctrl_sha256": save_ctrl(out.with_name(out.stem + "_reach_still.npz"), s.ctrl_n)}
    print(f"reach, middle finger still: {s.assessment} {wall:.1f} s", flush=True)
    if evidence_rows is not None:
        evidence_rows.append(_reach_variant(args.evidence / "reach_still", f"reach, middle finger still "
                                            f"({args.still_deg:g} deg)", task, s, wall))
    return rec


def shared_surgery(stiffness_n_m: float) -> list[dict]:
    """The shared flexor's surgery op (one belly on the index's and the middle finger's FP)."""
    return [{"op": "shared_flexor", "fingers": ["index", "middle"], "split_stiffness_n_m": stiffness_n_m}]


def shared_model(stiffness_n_m: float):
    return tasks.task_model(surgery=shared_surgery(stiffness_n_m))


def _shared_flexor_variant(folder: pathlib.Path, k: float, task, verdict: str, bound, r, wall_s: float) -> dict:
    """The stiffness's row of the evidence's ``verdicts.json`` (``need_n`` / ``bound_n``: the still
    neighbour's ED, as the juncturae sweep's), its folder ``shared_flexor_<k>`` written."""
    need = bound.needed_n(k)
    row = {"name": f"shared flexor, split {k:g} N/m", "split_stiffness_n_m": k, "verdict": verdict,
           "need_n": round(need, 6), "bound_n": bound.ed_max_n,
           "evidence": (f"the neighbour's ED needs {need:.2f} N to keep it still against the shared belly, above its "
                        f"{bound.ed_max_n:.0f} N" if verdict == "cannot" else None)}
    return _write_variant(folder / f"shared_flexor_{int(k)}", row, task, r, wall_s, surgery=shared_surgery(k))


def _hold_figures(m, r: tasks.PressResult) -> dict:
    """The index's and the middle finger's FP excursions, the belly's, the middle ED's and the
    index FS's tensions (max over the run), how far the index's joints go past their ranges."""
    q = r.qpos
    ip = [m.joint(f"index_{j}").qposadr[0] for j in ("MCP", "PIP", "DIP")]
    mp = [m.joint(f"middle_{j}").qposadr[0] for j in ("MCP", "PIP", "DIP")]
    belly = r.ctrl_n[:, m.actuator("FP_shared").id]
    return {"index_fp_excursion_max_m": float((q[:, ip] @ FP_ARMS_M).max()),
            "index_fp_excursion_min_while_down_m": float((q[_down(m, q)][:, ip] @ FP_ARMS_M).min(initial=np.inf)),
            "middle_fp_excursion_max_m": float((q[:, mp] @ FP_ARMS_M).max()), "belly_max_n": float(belly.max()),
            "middle_ed_max_n": float(r.ctrl_n[:, m.actuator("middle_ED").id].max()),
            "index_fs_max_n": float(r.ctrl_n[:, m.actuator("index_FS").id].max()),
            "index_past_limit_deg": limit_excess_deg(m, q, "index")}


def _down(m, q: np.ndarray) -> np.ndarray:
    """Samples with the index's key >= 95 % down."""
    key = m.joint("index_key")
    return -q[:, key.qposadr[0]] >= tasks.FULL_PRESS_FRACTION * -float(m.jnt_range[key.id][0])


def limit_excess_deg(m, q: np.ndarray, finger: str) -> float:
    """How far (deg) ``finger``'s joints go past their ranges over ``q [T, nq]`` (the limits are soft)."""
    worst = 0.0
    for name in finger_joints(m, finger):
        j = m.joint(name)
        lo, hi = m.jnt_range[j.id]
        x = q[:, j.qposadr[0]]
        worst = max(worst, float(np.degrees(np.maximum(lo - x, x - hi).max())))
    return worst


def _score(a: tasks.Assessment) -> tuple:
    """Which of two attempts is the better try: met, then the neighbour kept, then the hold."""
    return a.met, a.neighbour_up and a.neighbour_still is not False, a.held_s


def run_shared_flexor(args, out: pathlib.Path, evidence_rows: list | None = None) -> dict:
    """The sweep over the split's stiffness; with ``args.evidence`` a row a stiffness appended to
    ``evidence_rows``."""
    bound = shared_flexor_bound(still_deg=args.still_deg, limit_margin_deg=args.limit_margin_deg)
    hard = shared_flexor_bound(still_deg=args.still_deg)
    rec = {"hard_limits_critical_stiffness_n_m": hard.critical_stiffness_n_m,
           "limit_margin_deg": args.limit_margin_deg, "bound": {**{k: (list(v) if isinstance(v, tuple) else v) for k, v in vars(bound).items()},
                     "neighbour_fp_max_n": bound.neighbour_fp_max_n,
                     "critical_stiffness_n_m": bound.critical_stiffness_n_m}}
    task = tasks.PressTask(neighbour_still_deg=args.still_deg)
    x_prev, rows = None, []
    for k in (float(s) for s in args.stiffness.split(",")):
        m = shared_model(k)
        n = len(tasks.live_actuators(m)) * tasks.OptimiserConfig().knots
        rng = np.random.default_rng(int(k))
        starts = ([("previous", x_prev)] if x_prev is not None else []) + [("zero", np.zeros(n))]
        t_k, attempts, best = time.perf_counter(), [], None
        while True:
            left = args.budget_s - (time.perf_counter() - t_k)
            if left <= 1.0:
                break
            name, x0 = starts.pop(0) if starts else (f"random{len(attempts)}", rng.uniform(0.0, 0.3, n))
            config = tasks.OptimiserConfig(threads=args.threads, time_budget_s=min(left, args.attempt_s))
            r = tasks.optimise_press(m, task, config, x0=x0)
            attempts.append({"start": name, "met": r.assessment.met, "wall_s": r.wall_s, "held_s": r.assessment.held_s,
                             "neighbour_max_joint_deg": r.assessment.neighbour_max_joint_deg})
            if best is None or _score(r.assessment) > _score(best.assessment):
                best = r
            if r.assessment.met:
                break
        a = best.assessment
        verdict = "presses" if a.met else ("cannot" if bound.verdict(k) == "cannot" else "undecided")
        if a.met and bound.verdict(k) == "cannot":
            verdict = "contradiction"
        row = {"stiffness_n_m": k, "verdict": verdict, "bound_ed_needed_n": bound.needed_n(k),
               "bound_presser_max_excursion_m": bound.presser_max_excursion_m(k), "assessment": a.as_dict(),
               **_hold_figures(m, best), "wall_s": time.perf_counter() - t_k, "attempts": attempts}
        if a.met:
            row["ctrl_sha256"] = save_ctrl(out.with_name(f"{out.stem}_sf{int(k)}.npz"), best.ctrl_n)
            x_prev = best.x
        rows.append(row)
        if evidence_rows is not None:
            evidence_rows.append(_shared_flexor_variant(args.evidence, k, task, verdict, bound, best, row["wall_s"]))
        print(f"k {k:8.0f} N/m  {verdict:10s} held {a.held_s:.3f} s  middle {a.neighbour_max_depth_mm:.2f} mm "
              f"{a.neighbour_max_joint_deg:.2f} deg  index FP exc {1e3 * row['index_fp_excursion_max_m']:.2f} mm "
              f"(bound <= {1e3 * row['bound_presser_max_excursion_m']:.2f})  belly {row['belly_max_n']:.1f} N  "
              f"past limits {row['index_past_limit_deg']:.1f} deg  "
              f"{len(attempts)} starts {row['wall_s']:.1f} s", flush=True)
    rec["sweep"] = rows
    return rec


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--task", choices=("reach", "shared_flexor", "all"), default="all")
    p.add_argument("--start-slip-n", type=float, default=10.0, help="the reach's start: the slip's tension (N)")
    p.add_argument("--reach-budget-s", type=float, default=540.0)
    p.add_argument("--stiffness", default="0,1000,3000,10000,30000,100000",
                   help="the split's stiffnesses (N/m), comma separated, in the order run")
    p.add_argument("--budget-s", type=float, default=60.0, help="optimiser time per stiffness (s)")
    p.add_argument("--attempt-s", type=float, default=30.0, help="optimiser time per start (s)")
    p.add_argument("--still-deg", type=float, default=5.0)
    p.add_argument("--still-rounds", type=int, default=4,
                   help="the still reach's least squares restarted from where it stopped, at most this many times")
    p.add_argument("--limit-margin-deg", type=float, default=5.0,
                   help="the bound's give of the presser's joint limits (deg; the limits are soft)")
    p.add_argument("--threads", type=int, default=1)
    p.add_argument("--out", type=pathlib.Path, default=None)
    p.add_argument("--evidence", type=pathlib.Path, default=None,
                   help="a new folder for the verdicts.json and per-variant replay files")
    args = p.parse_args(argv)
    if args.evidence is not None and args.evidence.exists():
        sys.exit(f"error: {args.evidence} exists; name a new folder for the evidence")
    try:
        out = refuse_overwrite(args.out or new_results_path(ROOT / "experiments" / "results", "hand_reach"))
    except ResultsExistError as err:
        sys.exit(f"error: {err}")
    if args.evidence is not None:
        args.evidence.mkdir(parents=True)
    evidence_rows = None if args.evidence is None else []
    record = {"provenance": provenance(" ".join(["python -m experiments.hand_reach", *(argv or sys.argv[1:])]))}
    if args.task in ("reach", "all"):
        record["reach"] = run_reach(args, out, evidence_rows)
    if args.task in ("shared_flexor", "all"):
        record["shared_flexor"] = run_shared_flexor(args, out, evidence_rows)
    if evidence_rows is not None:
        write_json(args.evidence / "verdicts.json", evidence_rows)
        record["evidence"] = {"folder": str(args.evidence), "verdicts": {r["name"]: r["verdict"] for r in evidence_rows}}
    write_json(out, record)
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
