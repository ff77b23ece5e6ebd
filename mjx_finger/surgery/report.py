"""The study's report: each variant's numbers and verdict, the tables and the force-share plot.

Used by ``train.study``; the verdict's evidence (the key-force bound) comes from
``mjx_finger.surgery.bound``.
"""

from __future__ import annotations

import csv
import io
import pathlib

import numpy as np

from mjx_finger.model import constants as C
from mjx_finger.io_utils import atomic_path

SATURATION_FRACTION = 0.97
"""A tendon counts as saturated when its peak tension reaches this fraction of its maximum."""


def max_forces_n(mods, dt_s: float, task: str) -> dict:
    """Each tendon's maximum force (N) in the variant (0 for a cut tendon)."""
    from mjx_finger.model.finger import load_model
    from mjx_finger.tasks.thesis import uses_piano_key

    m = load_model(timestep_s=dt_s, piano_key=uses_piano_key(task), surgery=mods)
    out = {}
    for t in C.TENDONS:
        a = m.actuator(t)
        out[t] = 0.0 if a.gainprm[0] == 0 else float(a.ctrlrange[1])
    return out


def summarise(variant: dict, metrics: dict, max_force: dict, run_dir: pathlib.Path) -> dict:
    """The study's row for one variant (plain numbers; None where undefined)."""
    from mjx_finger.trajectory import Trajectory

    mean = metrics.get("mean_force_pressed_n") or {}
    window = "pressed"
    if not mean or metrics.get("pressed_samples", 0) == 0:  # never pressed (or no key): the whole run
        tr = Trajectory.load_npz(run_dir / "trajectory.npz")
        f = np.asarray(tr.tendon_force_n)
        mean = {t: float(f[:, i].mean()) for i, t in enumerate(C.TENDONS)}
        window = "whole run"
    total = sum(mean.get(t, 0.0) for t in C.TENDONS)
    shares = {t: (mean.get(t, 0.0) / total if total > 1e-9 else None) for t in C.TENDONS}
    peak = metrics.get("peak_force_n") or {}
    saturated = [t for t in C.TENDONS if max_force[t] > 0 and peak.get(t, 0.0) >= SATURATION_FRACTION * max_force[t]]
    stroke = metrics.get("key_stroke_m")
    has_key = metrics.get("key_depth_max_m") is not None
    success = bool(metrics.get("reached_full_stroke")) if has_key else metrics["fingertip_rmse_m"] <= 0.002
    return {
        "name": variant["name"], "slug": variant["slug"], "surgery": variant["surgery"],
        "description": _describe(variant["surgery"]),
        "success": success,
        "key_depth_max_m": metrics.get("key_depth_max_m"), "key_stroke_m": stroke,
        "full_press_depth_m": None if stroke is None else metrics.get("full_press_fraction", 0.95) * stroke,
        "time_to_full_press_s": metrics.get("time_to_full_press_s"),
        "full_press_duration_s": metrics.get("full_press_duration_s"),
        "peak_key_force_n": metrics.get("peak_key_force_n"),
        "key_depth_rmse_m": metrics.get("key_depth_rmse_m"),
        "final_loss": metrics.get("final_loss"),
        "fingertip_rmse_m": metrics.get("fingertip_rmse_m"),
        "peak_force_n": {t: peak.get(t) for t in C.TENDONS},
        "max_force_n": max_force,
        "saturated": saturated,
        "mean_force_share_window": window,
        "mean_force_n": {t: mean.get(t) for t in C.TENDONS},
        "force_share": shares,
        "steps": metrics.get("steps"), "wall_s": metrics.get("wall_s"), "compile_s": metrics.get("compile_s"),
        "batched": len(metrics.get("batched_with", [])) > 1,
        "training_failure": metrics.get("training_failure"),
        "run": str(run_dir),
    }


def _describe(mods) -> str:
    from mjx_finger.model.surgery_ops import describe

    return describe(mods)


def _mm(x) -> str:
    return "-" if x is None else f"{x * 1000:.1f}"


def _pct(x) -> str:
    return "-" if x is None else f"{x:.0%}"


def verdict(row: dict, ref: dict | None) -> str:
    """One line, explained by the row's numbers (and, if given, the intact reference's)."""
    cut = [t for t in C.TENDONS if row["max_force_n"][t] == 0]
    shares = row["force_share"]
    order = sorted((t for t in C.TENDONS if shares[t] is not None), key=lambda t: -shares[t])
    lead = ", ".join(f"{t} {shares[t]:.0%}" for t in order[:3] if shares[t] >= 0.005)
    sat = row["saturated"]
    limits = sorted({f"{row['max_force_n'][t]:g}" for t in sat})
    names = ", ".join(sat[:-1]) + f" and {sat[-1]}" if len(sat) > 1 else "".join(sat)
    sat_txt = f"{names} saturated at {'/'.join(limits)} N" if sat else ""
    has_key = row["key_depth_max_m"] is not None
    window = "while pressed" if row["mean_force_share_window"] == "pressed" else "over the run"
    if row["training_failure"]:
        return f"training failed ({row['training_failure']}); best result kept"
    if has_key:
        depth = f"key depth {_mm(row['key_depth_max_m'])} mm of {_mm(row['key_stroke_m'])}"
    else:
        depth = f"fingertip RMSE {_mm(row['fingertip_rmse_m'])} mm"
    if row["success"]:
        text = f"presses: {depth}"
        if row["time_to_full_press_s"] is not None:
            text += f", full at {row['time_to_full_press_s']:.2f} s"
        text += f"; force {window}: {lead}"
        if ref is not None and ref is not row and all(ref["force_share"][t] is not None for t in C.TENDONS) \
                and all(shares[t] is not None for t in C.TENDONS):
            gain = max(C.TENDONS, key=lambda t: shares[t] - ref["force_share"][t])
            d = shares[gain] - ref["force_share"][gain]
            if d >= 0.05:
                text += f" ({gain} takes up the load: {ref['force_share'][gain]:.0%} intact -> {shares[gain]:.0%})"
        if sat:
            text += f"; {sat_txt} (no reserve)"
    elif row.get("evidence") is not None:  # the static bound decides between cannot and not found
        needed, at, best = row["key_needed_n"], row["key_bound_n"], row["key_bound_best_n"]
        posture = ", ".join(f"{a:.0f}" for a in row["key_bound_best_posture_deg"])
        at_txt = "outside this finger's joint ranges" if at is None else f"{at:.1f} N"
        if row["evidence"] == "cannot":
            text = (f"cannot press: the tendons can hold at most {best:.1f} N on the key at the bottom of its "
                    f"stroke in any pressing posture (needs {needed:.0f} N; the intact pressed posture: "
                    f"{at_txt}); trained: {depth}")
        else:
            where = (f"in the intact pressed posture ({at_txt})" if at is not None and at >= needed else
                     f"not in the intact pressed posture ({at_txt}) but in another (MCP, PIP, DIP {posture} deg)")
            text = (f"not found: the bound allows {best:.1f} N >= {needed:.0f} N {where}, and "
                    f"{row['steps']} optimiser steps reached {depth}")
        if sat:
            text += f", with {sat_txt}"
    else:
        text = f"cannot press: {depth}" + (f" (needs {_mm(row['full_press_depth_m'])})" if has_key else "")
        if sat:
            text += f", with {sat_txt}"
        else:
            peak = max(C.TENDONS, key=lambda t: row["peak_force_n"][t] or 0.0)
            peak_n = row["peak_force_n"][peak]
            text += (f", no tendon at its limit (highest peak {peak} "
                     f"{'-' if peak_n is None else format(peak_n, '.1f')} N): "
                     f"the remaining tendons cannot make the needed torques in this posture, or "
                     f"{row['steps']} optimiser steps did not find them")
        if lead:
            text += f"; force {window}: {lead}"
    if cut:
        text += f"; {'/'.join(cut)} cut (0 N)"
    if ref is not None and ref is not row and row["final_loss"] is not None and ref["final_loss"]:
        text += f"; loss {row['final_loss'] / ref['final_loss']:.1f}x intact"
    return text


# --- outputs ---------------------------------------------------------------------------------------


CSV_COLUMNS = (["variant", "surgery", "success", "key_depth_max_mm", "time_to_full_press_s", "peak_key_force_n",
                "final_loss", "fingertip_rmse_mm"]
               + [f"peak_{t}_n" for t in C.TENDONS] + [f"max_{t}_n" for t in C.TENDONS]
               + [f"share_{t}" for t in C.TENDONS] + [f"mean_{t}_n" for t in C.TENDONS]
               + ["share_window", "saturated", "steps", "wall_s", "batched",
                  "key_bound_n", "key_bound_best_n", "key_needed_n", "evidence", "verdict"])


def _csv_row(r: dict) -> list:
    num = lambda x, k=1.0: "" if x is None else f"{x * k:.6g}"  # noqa: E731
    return ([r["name"], r["description"], int(r["success"]), num(r["key_depth_max_m"], 1000),
             num(r["time_to_full_press_s"]), num(r["peak_key_force_n"]), num(r["final_loss"]),
             num(r["fingertip_rmse_m"], 1000)]
            + [num(r["peak_force_n"][t]) for t in C.TENDONS] + [num(r["max_force_n"][t]) for t in C.TENDONS]
            + [num(r["force_share"][t]) for t in C.TENDONS] + [num(r["mean_force_n"][t]) for t in C.TENDONS]
            + [r["mean_force_share_window"], " ".join(r["saturated"]), r["steps"], num(r["wall_s"]),
               int(r["batched"]), num(r.get("key_bound_n")), num(r.get("key_bound_best_n")),
               num(r.get("key_needed_n")), r.get("evidence") or "", r["verdict"]])


def write_table(rows: list[dict], study: dict, out: pathlib.Path) -> None:
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(CSV_COLUMNS)
    for r in rows:
        w.writerow(_csv_row(r))
    with atomic_path(out / "study.csv") as tmp:
        tmp.write_text(buf.getvalue())

    bounds = any(r.get("evidence") is not None for r in rows)
    head = ("| variant | surgery | presses? | key depth (mm) | full at (s) | final loss | "
            + " | ".join(f"peak {t} (N)" for t in C.TENDONS) + " | "
            + " | ".join(f"{t} share" for t in C.TENDONS) + " |"
            + (" key bound (N) | best bound (N) | verdict |" if bounds else ""))
    lines = [f"# {study['name']}", ""]
    if study.get("description"):
        lines += [study["description"], ""]
    searches = f" (line searches of at most {study['linesearch_steps']} trials)" if study.get("linesearch_steps") else ""
    lines += [f"Task `{study['task']}`, {study['steps']} optimiser steps per variant{searches}, dt {study['dt_s']} s; "
              f"success = the key reached {study.get('full_press_fraction', 0.95):.0%} of its stroke.  "
              f"Force share = each tendon's part of the summed tendon force while the key is pressed "
              f"(depth > 1 mm; over the whole run where it never is).  Wall time {study['wall_s']:.0f} s "
              f"({study['mode']}).", "",
              head, "|" + "---|" * (6 + 2 * len(C.TENDONS) + (3 if bounds else 0))]
    for r in rows:
        peaks = " | ".join("-" if r["peak_force_n"][t] is None else "cut" if r["max_force_n"][t] == 0 else
                           (f"**{r['peak_force_n'][t]:.1f}**" if t in r["saturated"] else f"{r['peak_force_n'][t]:.1f}")
                           + ("" if r["max_force_n"][t] == C.MAX_TENDON_FORCE_N else f" /{r['max_force_n'][t]:g}")
                           for t in C.TENDONS)
        shares = " | ".join(_pct(r["force_share"][t]) for t in C.TENDONS)
        full = "-" if r["time_to_full_press_s"] is None else f"{r['time_to_full_press_s']:.2f}"
        lines.append(f"| {r['name']} | {r['description']} | {'yes' if r['success'] else 'no'} | "
                     f"{_mm(r['key_depth_max_m'])} | {full} | {r['final_loss']:.3g} | {peaks} | {shares} |"
                     + (f" {'-' if r['key_bound_n'] is None else format(r['key_bound_n'], '.1f')} | "
                        f"{r['key_bound_best_n']:.1f} | {r['evidence']} |"
                        if bounds and r.get("evidence") is not None else " - | - | - |" if bounds else ""))
    lines += ["", "Peak forces in **bold** are saturated (>= 97% of the tendon's maximum; `/20` marks a "
              "lowered maximum)."]
    if bounds:
        lines += ["", "Key bound = the largest key force the tendons can hold, statically, at the intact "
                  "keystroke's pressed posture; best bound = the largest over every posture that presses the key "
                  "to the bottom (`mjx_finger.surgery.bound`, a linear programme over the four tensions).  Verdict: "
                  "presses (training reached the full press), cannot (best bound < the key's "
                  f"{rows[0].get('key_needed_n') or 10:.0f} N at full stroke), not found (the bound allows it, "
                  "training did not get there)."]
    lines += ["", "## Verdicts", ""]
    lines += [f"* **{r['name']}**: {r['verdict']}" for r in rows]
    lines += ["", "![force shares](force_shares.png)", ""]
    with atomic_path(out / "study.md") as tmp:
        tmp.write_text("\n".join(lines))


def plot_force_shares(rows: list[dict], path, title: str = "force share per tendon while the key is pressed"):
    """Stacked horizontal bars: each tendon's share of the summed tendon force, per variant."""
    from mjx_finger.viz.plots import TENDON_COLORS, new_figure, save_figure

    fig = new_figure(7.5, 0.55 * len(rows) + 1.6)
    ax = fig.add_subplot()
    y = np.arange(len(rows))[::-1]
    left = np.zeros(len(rows))
    for t in C.TENDONS:
        share = np.array([r["force_share"][t] or 0.0 for r in rows])
        ax.barh(y, share * 100, left=left * 100, color=TENDON_COLORS[t], label=t, height=0.7)
        for yi, li, si in zip(y, left, share):
            if si >= 0.07:
                ax.text((li + si / 2) * 100, yi, f"{si:.0%}", ha="center", va="center", fontsize=8, color="white")
        left += share
    labels = [f"{r['name']}  {'OK' if r['success'] else 'FAIL'} {_mm(r['key_depth_max_m'])} mm"
              if r["key_depth_max_m"] is not None else f"{r['name']}  {'OK' if r['success'] else 'FAIL'}"
              for r in rows]
    ax.set_yticks(y, labels, fontsize=8)
    ax.set_xlim(0, 100)
    ax.set_xlabel("share of the summed tendon force (%)")
    ax.set_title(title, fontsize=10)
    ax.legend(ncols=4, loc="upper center", bbox_to_anchor=(0.5, -0.18 if len(rows) > 3 else -0.3), fontsize=8,
              frameon=False)
    return save_figure(fig, path)
