"""A hand study's evidence: the surgery study's files (:mod:`mjx_finger.surgery.evidence`) for the
hand's independence task, replayable with plain MuJoCo.

Each variant's folder holds ``model.xml`` (the two-finger hand with its keys and couplings,
the presser's key joint named ``key``: the name ``check_verdicts.py`` reads; the neighbour's key
keeps ``<finger>_key``), ``initial_state.json``, ``applied_forces.csv`` (one row per ``mj_step``)
and ``verdict.json`` (the row, with the task's criteria).  The variant is the juncturae's
stiffness, hand surgery ops (a shared flexor: ``experiments/hand_reach.py``) and moved keys
(the sideways reach), all written into ``model.xml``.  The study's ``verdicts.json`` lists the
rows: ``name``, ``folder``, ``verdict``, and ``need_n`` / ``bound_n``: the tension the neighbour's
extensor needs to stay still (:mod:`mjx_finger.hand.bound`) and its maximum, so a "cannot" is
``bound_n < need_n`` as in the surgery study.

:func:`replay` loads a folder with ``mujoco`` alone and judges it as :func:`tasks.assess` does,
from the state after each step: the presser's key at >= 95 % of its stroke for the hold, the
neighbour's key up, and where asked its flexion joints within the band of their start.

    python -m mjx_finger.hand.evidence DIR     # replay every press of DIR, exit 1 if one fails
"""

from __future__ import annotations

import dataclasses
import json
import pathlib
import sys
from collections.abc import Mapping, Sequence

import mujoco
import numpy as np

from mjx_finger.hand.model import load_hand_spec
from mjx_finger.hand.tasks import FULL_PRESS_FRACTION, PressTask, flexion_qpos, longest_run_s
from mjx_finger.io_utils import write_json
from mjx_finger.surgery.evidence import EvidenceError, model_from_spec, read_evidence, write_evidence

PRESSER_KEY_JOINT = "key"
"""The presser's key joint in ``model.xml`` (the surgery study's name for the pressed key)."""
VERDICT_FILE = "verdict.json"


def evidence_spec(juncturae_n_m: float = 0.0, task: PressTask = PressTask(), *, timestep_s: float = 0.002,
                  surgery: Sequence[Mapping] = (), key_offsets_m: Mapping[str, float] | None = None) -> mujoco.MjSpec:
    """The task's hand (:func:`tasks.task_model`'s options: juncturae, hand surgery ops, keys moved
    sideways) with the presser's key joint named :data:`PRESSER_KEY_JOINT`; a name changes
    nothing in the physics."""
    spec = load_hand_spec(fingers=(task.presser, task.neighbour), piano_keys=True, timestep_s=timestep_s,
                          juncturae_n_m=juncturae_n_m, surgery=surgery, key_offsets_m=key_offsets_m)
    spec.joint(f"{task.presser}_key").name = PRESSER_KEY_JOINT
    return spec


@dataclasses.dataclass(frozen=True)
class HandReplay:
    """What :func:`replay` measured (depths in mm, angles in deg, times in s)."""

    held_s: float
    presser_max_depth_mm: float
    neighbour_max_depth_mm: float
    neighbour_max_joint_deg: float
    met: bool


def replay(folder, criteria: dict | None = None) -> HandReplay:
    """Replay ``folder``'s files with plain MuJoCo and judge them by ``criteria`` (default: the
    folder's ``verdict.json``'s ``criteria``: ``neighbour``, ``hold_s``, ``neighbour_max_mm``,
    ``neighbour_still_deg``)."""
    folder = pathlib.Path(folder)
    if criteria is None:
        try:
            criteria = json.loads((folder / VERDICT_FILE).read_text())["criteria"]
        except (OSError, json.JSONDecodeError, KeyError) as err:
            raise EvidenceError(f"{folder / VERDICT_FILE}: no task criteria ({err}); write it with "
                                "mjx_finger.hand.evidence.write_press") from None
    m, state, names, ctrl = read_evidence(folder)
    d = mujoco.MjData(m)
    d.qpos[:], d.qvel[:] = state["qpos"], state["qvel"]
    mujoco.mj_forward(m, d)
    ids = [m.actuator(n).id for n in names]
    kp = int(m.jnt_qposadr[m.joint(PRESSER_KEY_JOINT).id])
    kn = int(m.jnt_qposadr[m.joint(f"{criteria['neighbour']}_key").id])
    stroke = -float(m.jnt_range[m.joint(PRESSER_KEY_JOINT).id][0])
    nj = flexion_qpos(m, criteria["neighbour"])
    q0 = d.qpos[nj].copy()
    dp, dn, dev = np.empty(len(ctrl)), np.empty(len(ctrl)), 0.0
    for k, row in enumerate(ctrl):
        d.ctrl[ids] = row
        mujoco.mj_step(m, d)
        dp[k], dn[k] = -d.qpos[kp], -d.qpos[kn]
        dev = max(dev, float(np.abs(d.qpos[nj] - q0).max()))
    held = longest_run_s(dp >= FULL_PRESS_FRACTION * stroke, m.opt.timestep)
    dev_deg = float(np.degrees(dev))
    still = criteria.get("neighbour_still_deg")
    met = (held >= criteria["hold_s"] - 1e-9 and float(dn.max(initial=0.0)) <= criteria["neighbour_max_mm"] * 1e-3
           and (still is None or dev_deg <= still))
    return HandReplay(held, 1e3 * float(dp.max(initial=0.0)), 1e3 * max(float(dn.max(initial=0.0)), 0.0) + 0.0,
                      dev_deg, bool(met))


def write_press(folder, juncturae_n_m: float, task: PressTask, ctrl_n: np.ndarray, row: dict, *,
                surgery: Sequence[Mapping] = (), key_offsets_m: Mapping[str, float] | None = None) -> dict:
    """Write a press's files and ``verdict.json`` into ``folder``; replay them; return ``row``
    with the replay's figures (``verdict`` ``presses`` only if the replay meets the task).  The
    model is :func:`evidence_spec`'s with ``juncturae_n_m``, ``surgery`` and ``key_offsets_m``;
    ``ctrl_n [T, nu]`` its tensions (N, one row per step)."""
    folder = pathlib.Path(folder)
    xml, m = model_from_spec(evidence_spec(juncturae_n_m, task, surgery=surgery, key_offsets_m=key_offsets_m))
    ctrl_n = np.asarray(ctrl_n, dtype=float)
    if ctrl_n.ndim != 2 or ctrl_n.shape[1] != m.nu:
        raise EvidenceError(f"ctrl_n must be [steps, {m.nu}] (one column per actuator of the model), "
                            f"got shape {ctrl_n.shape}")
    d = mujoco.MjData(m)
    mujoco.mj_resetData(m, d)
    mujoco.mj_forward(m, d)
    write_evidence(folder, xml, d.qpos, d.qvel, [m.actuator(i).name for i in range(m.nu)], ctrl_n, m.opt.timestep)
    criteria = {"presser": task.presser, "neighbour": task.neighbour, "hold_s": task.hold_s,
                "neighbour_max_mm": task.neighbour_max_mm, "neighbour_still_deg": task.neighbour_still_deg}
    rep = replay(folder, criteria)
    row = {**row, "folder": folder.name, "criteria": criteria, "held_s": round(rep.held_s, 4),
           "key_depth_max_m": round(rep.presser_max_depth_mm * 1e-3, 6),
           "neighbour_max_depth_mm": round(rep.neighbour_max_depth_mm, 4),
           "neighbour_max_joint_deg": round(rep.neighbour_max_joint_deg, 3)}
    if not rep.met:
        row["verdict"] = "undecided"
        row["evidence"] = "the press did not replay from the files"
    _write_row(folder, row)
    return row


def write_unpressed(folder, row: dict) -> dict:
    """``verdict.json`` for a variant without a press (``cannot`` by the bound, or ``undecided``)."""
    folder = pathlib.Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    row = {**row, "folder": folder.name}
    _write_row(folder, row)
    return row


def _write_row(folder: pathlib.Path, row: dict) -> None:
    write_json(folder / VERDICT_FILE, row)


def check(out) -> int:
    """Replay every press of ``out/verdicts.json``, check every "cannot"; print a line each; the
    number that fail."""
    out = pathlib.Path(out)
    try:
        rows = json.loads((out / "verdicts.json").read_text())
    except (OSError, json.JSONDecodeError) as err:
        print(f"error: {out / 'verdicts.json'}: {err}; write it with --evidence {out} "
              "(python -m experiments.hand_independence or experiments.hand_reach)", file=sys.stderr)
        return 1
    bad = 0
    for r in rows:
        if r["verdict"] == "presses":
            rep = replay(out / r["folder"])
            ok = rep.met
            print(f"{r['name']}: presses, replayed: key {rep.presser_max_depth_mm:.2f} mm held {rep.held_s:.3f} s, "
                  f"neighbour key {rep.neighbour_max_depth_mm:.2f} mm, its joints moved {rep.neighbour_max_joint_deg:.2f} "
                  f"deg: {'ok' if ok else 'NOT MET'}")
        elif r["verdict"] == "cannot":
            ok = r["bound_n"] < r["need_n"]
            print(f"{r['name']}: cannot, the neighbour's ED at most {r['bound_n']} N, needs {r['need_n']:.2f} N: "
                  f"{'ok' if ok else 'NOT SHOWN'}")
        else:
            ok = False
            print(f"{r['name']}: {r['verdict']} (not decided)")
        bad += not ok
    decided = len(rows) - bad
    print(f"{decided} of {len(rows)} variants decided and verified")
    return bad


if __name__ == "__main__":
    sys.exit(1 if check(sys.argv[1]) else 0)
