"""A surgery study that decides: every variant presses the key (with replayable evidence), is
shown unable to, or is reported undecided with how far it got.

For each variant of a study (``{"name", "variants": [{"name", "slug", "surgery"}]}``, as
``train.study.load_study`` reads it):

1. the variant's model (``load_model(piano_key=True, surgery=...)``) is written as MJCF and
   loaded back from that text: everything below runs on the model a reader of ``model.xml`` gets;
2. the certificate (:mod:`certificate`): the static bound over the pressing grid; below the key's
   need -> ``cannot``;
3. otherwise the search (:mod:`search`), from the resting finger (the keystroke's start posture,
   within the variant's joint ranges); a press -> its files, replayed from disk with plain
   MuJoCo (:func:`evidence.replay`), and ``presses`` only if that replay holds the key;
4. else ``undecided``, with the best depth reached and the bound's margin over the need.

A variant that fails (a bad operation, a model MuJoCo rejects) is reported ``undecided`` with its
error, beside the others.  Outputs: ``DIR/verdicts.json``, ``DIR/report.md``,
``DIR/force_shares.png`` and per variant ``DIR/<slug>/`` (``model.xml``, ``initial_state.json``,
``applied_forces.csv``, ``verdict.json``, ``press.png``, ``video.mp4``).
"""

from __future__ import annotations

import dataclasses
import json
import os
import pathlib
import sys
import time
import traceback
from collections.abc import Callable

import numpy as np

from mjx_finger.viz import plots
from mjx_finger.io_utils import provenance, sha256_file, write_json, write_text
from mjx_finger.surgery import certificate, evidence, muscles, search, static_hold
from mjx_finger.surgery.posture_controller import rest_state

VERDICTS = ("presses", "cannot", "undecided")
VERDICT_FILE = "verdict.json"


@dataclasses.dataclass(frozen=True)
class PressStudyConfig:
    """Options of :func:`run_press_study` (the defaults are the recipe)."""

    search_config: search.SearchConfig = search.SearchConfig()
    certificate_config: certificate.CertificateConfig = certificate.CertificateConfig()
    static_hold_config: static_hold.StaticHoldConfig | None = static_hold.StaticHoldConfig()
    """For an undecided variant: how deep its model holds the key still (:mod:`static_hold`);
    None: not measured."""
    hold_fraction: float = search.HOLD_FRACTION
    key_contact: str = "firm"
    """How the pad's friction on the key is simulated: ``"firm"`` (MuJoCo's elliptic cone, friction
    impedance x10: the pad holds by static friction, as the bound assumes;
    :func:`mjx_finger.model.finger.firm_contact`) or ``"soft"`` (the finger model's own pyramidal
    cone, under which a pad pushed sideways creeps)."""
    video: bool = True
    resume: bool = False
    jobs: int | None = None
    """Variants decided at once, each in its own process (None: one per CPU core, at most one per
    variant; 1: in this process)."""


def rest_posture_rad() -> np.ndarray:
    """The resting finger every variant starts from: the keystroke's start posture (rad)."""
    from mjx_finger.tasks import keystroke as piano
    from mjx_finger.model.finger import load_model

    return np.asarray(piano.keystroke_target(0.002, m=load_model(piano_key=True)).q_rad[0])


KEY_CONTACTS = ("firm", "soft")


def variant_spec(surgery, key_contact: str = "firm"):
    """The variant's ``MjSpec``: the finger with the piano key, ``surgery`` applied, the key's
    contact ``key_contact`` (:attr:`PressStudyConfig.key_contact`)."""
    from mjx_finger.model.finger import ModelError, firm_contact, load_spec

    if key_contact not in KEY_CONTACTS:
        raise ModelError(f"key contact must be one of {', '.join(KEY_CONTACTS)}, got {key_contact!r}")
    spec = load_spec(piano_key=True, surgery=list(surgery))
    if key_contact == "firm":
        firm_contact(spec)
    return spec


def decide_variant(variant: dict, folder: pathlib.Path, config: PressStudyConfig, q_rest_rad,
                   progress_fn: Callable[[str], None] | None = None) -> dict:
    """Decide one variant; write its folder; return its row of ``verdicts.json``."""
    t0 = time.perf_counter()
    say = progress_fn or (lambda s: None)
    folder.mkdir(parents=True, exist_ok=True)
    row = {"name": variant["name"], "folder": folder.name, "surgery": variant["surgery"], "note": variant.get("note"),
           "key_contact": config.key_contact}
    xml, m = evidence.model_from_spec(variant_spec(variant["surgery"], config.key_contact))
    need = certificate.need_n(m, config.hold_fraction)
    cert = certificate.certify(m, config.hold_fraction, config.certificate_config)
    row.update({"need_n": round(need, 6), "bound_n": round(cert.bound_n, 6), "bound_spacing_deg": round(cert.spacing_deg, 3),
                "bound_posture_deg": cert.best_posture_deg, "bound_postures": cert.postures})
    say(f"bound {cert.bound_n:.2f} N over {cert.postures} pressing postures (need {need:.2f} N)")
    qpos0, qvel0 = rest_state(m, q_rest_rad)
    actuators = [m.actuator(i).name for i in range(m.nu)]
    if cert.proven:
        row.update({"verdict": "cannot", "decided_by": "certificate", "key_depth_max_m": None, "held_s": 0.0,
                    "final_loss": None, "attempts": 0,
                    "evidence": (f"no pressing posture holds {need:.2f} N robustly to {cert.spacing_deg:.2f} deg: "
                                 f"the largest static key force over {cert.postures} of them is {cert.bound_n:.2f} N")})
        evidence.write_evidence(folder, xml, qpos0, qvel0, actuators, np.zeros((0, m.nu)), m.opt.timestep)
    else:
        res = search.search_press(m, qpos0, qvel0, need, config.search_config, ranked=cert.ranked or None,
                                  progress_fn=lambda i, a: say(f"attempt {i} ({a.stage}): key {a.depth_max_m * 1e3:.2f} "
                                                               f"mm, held {a.held_s:.3f} s"))
        best = res.pressed or res.best
        row.update({"attempts": res.attempts, "search_steps": res.steps, "search_stopped_by": res.stopped_by})
        if best is not None:
            evidence.write_evidence(folder, xml, qpos0, qvel0, actuators, best.record.ctrl_n, m.opt.timestep)
        if res.pressed is not None:
            rep = evidence.replay(folder, config.hold_fraction)
            ok = rep.held_s >= search.HOLD_S and rep.key_depth_m[-1] <= search.RELEASED_FRACTION * rep.stroke_m
            row.update({"verdict": "presses" if ok else "undecided",
                        "decided_by": f"search ({res.pressed.stage})" if ok else None,
                        "key_depth_max_m": round(float(rep.key_depth_m.max()), 6), "held_s": round(rep.held_s, 4),
                        "final_loss": round(float(max(0.0, search.HOLD_S - rep.held_s)), 6),
                        "press_posture_deg": np.degrees(res.pressed.hold_posture_rad).round(3).tolist(),
                        "key_force_target_n": round(res.pressed.key_force_target_n, 4),
                        "evidence": (f"replayed from the files: key at >= {config.hold_fraction:.0%} of its stroke "
                                     f"for {rep.held_s:.3f} s, then released" if ok else
                                     "the search's press did not replay from the files")})
            row.update(muscles.press_muscles(rep, need, config.hold_fraction))
            plots.plot_press(rep.trajectory, folder / "press.png", stroke_m=rep.stroke_m, actuator_names=actuators,
                             title=variant["name"], hold_fraction=config.hold_fraction)
            if config.video:
                row["video"] = _video(rep, folder / "video.mp4")
        else:
            row.update({"verdict": "undecided", "decided_by": None,
                        "key_depth_max_m": None if best is None else round(best.depth_max_m, 6),
                        "held_s": 0.0 if best is None else round(best.held_s, 4),
                        "final_loss": None if best is None else round(float(search.HOLD_S - best.held_s), 6),
                        "evidence": (f"no press found in {res.attempts} attempts (best: key "
                                     f"{(best.depth_max_m if best else 0) * 1e3:.2f} mm, held "
                                     f"{(best.held_s if best else 0):.3f} s); the bound allows "
                                     f"{cert.bound_n:.2f} N against the {need:.2f} N needed "
                                     f"(gap {cert.bound_n - need:+.2f} N)")})
            if config.static_hold_config is not None and cert.ranked:
                say("measuring how deep the model holds the key still")
                row.update(_static_hold(m, cert, need, config.hold_fraction, config.static_hold_config))
                row["evidence"] += "; " + row["static_hold_evidence"]
    row["wall_s"] = round(time.perf_counter() - t0, 2)
    row["sha256"] = {f: sha256_file(folder / f) for f in (evidence.MODEL_FILE, evidence.STATE_FILE, evidence.FORCES_FILE)
                     if (folder / f).is_file()}
    write_json(folder / VERDICT_FILE, row)
    return row


def _static_hold(m, cert, need: float, hold_fraction: float, config: static_hold.StaticHoldConfig) -> dict:
    """An undecided variant's static figures (:mod:`static_hold`) and a sentence on them."""
    postures = np.array([b.q_rad for b in cert.ranked])
    frictionless = static_hold.frictionless_bounds(m, postures)
    hold = static_hold.settled_hold(m, static_hold.hold_candidates(cert.ranked, frictionless, 400), config)
    f0 = frictionless[0].force_n if frictionless else 0.0
    text = (f"with the normal force alone the best pressing posture holds {f0:.2f} N "
            + ("(below the need: the bound's margin over it is the key's friction); " if f0 < need else
               "(above the need); ") +
            f"held still, the model's finger settles at most at {hold.depth_m * 1e3:.2f} mm "
            f"({hold.fraction:.1%} of the stroke; {hold.rollouts} constant-tension rollouts), "
            f"{'short of' if hold.fraction < hold_fraction else 'within'} the hold band ({hold_fraction:.0%})")
    return {"frictionless_bound_n": round(f0, 6),
            "frictionless_bound_posture_deg": (np.degrees(frictionless[0].q_rad).round(3).tolist()
                                               if frictionless else None),
            **hold.to_json(), "static_hold_evidence": text}


def _video(rep, path) -> str:
    from mjx_finger.viz import render

    try:
        render.render_video(rep.model, rep.trajectory, path, slowmo=1.0)
        return path.name
    except Exception as err:  # noqa: BLE001  (a missing OpenGL must not lose the verdict)
        return f"failed: {' '.join(str(err).split())[:200]}"


def _fmt_shares(r) -> str:
    ws, rng = r.get("force_share"), r.get("share_range")
    if not ws:
        return "-"
    parts = []
    for t, v in ws.items():
        span = rng.get(t, {}).get("share") if rng else None
        def pct(x):  # (+ 0.0: no "-0%")
            return f"{max(x, 0.0) + 0.0:.0%}"

        parts.append(f"{t} {pct(v)}" + (f" [{pct(span[0])}-{pct(span[1])}]" if span else ""))
    return ", ".join(parts)


def write_report(result: dict, out: pathlib.Path) -> None:
    rows = result["variants"]
    lines = [f"# {result['name']}", "", result.get("description") or "", "",
             f"{sum(r['verdict'] != 'undecided' for r in rows)} of {len(rows)} variants decided in "
             f"{result['wall_s']:.0f} s.  A press is replayed from its folder's files with plain MuJoCo; "
             f"'cannot' is the static bound over every pressing posture below the need.", "",
             "| variant | verdict | decided by | need (N) | bound (N) | key depth (mm) | held (s) | margin (N) | "
             "tension share while held [range over every holding pattern] | peak / max | wall (s) |",
             "|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        peaks = r.get("peak_fraction") or {}
        peak = ", ".join(f"{k} {v:.0%}" for k, v in peaks.items() if v is not None) or "-"
        depth = "-" if r.get("key_depth_max_m") is None else f"{r['key_depth_max_m'] * 1e3:.2f}"
        def num(key, fmt=".2f"):
            v = r.get(key)
            return "-" if v is None else format(v, fmt)

        lines.append(f"| {r['name']} | **{r['verdict']}** | {r.get('decided_by') or '-'} | {num('need_n')} | "
                     f"{num('bound_n')} | {depth} | {num('held_s', '.3f')} | {num('margin_n')} | "
                     f"{_fmt_shares(r)} | {peak} | {r.get('wall_s', '-')} |")
    lines += ["", "Evidence per variant:", ""]
    for r in rows:
        lines.append(f"* **{r['name']}** ({r['verdict']}): {r.get('evidence') or r.get('error')}"
                     + (f" ![press]({r['folder']}/press.png)" if (out / r["folder"] / "press.png").exists() else ""))
    lines += ["", "![force shares](force_shares.png)", "", f"Command: `{result.get('command')}`", ""]
    write_text(out / "report.md", "\n".join(lines))


def _print(text: str) -> None:
    print(text, flush=True)


def _decide_or_report(variant: dict, out: pathlib.Path, config: PressStudyConfig, q_rest, verbose: bool) -> dict:
    """:func:`decide_variant`, or the row of a variant that could not be evaluated (its error)."""
    folder = out / variant["slug"]
    say = (lambda s: _print(f"{variant['name']}: {s}")) if verbose else None
    try:
        return decide_variant(variant, folder, config, q_rest, say)
    except Exception as err:  # noqa: BLE001  (one variant's failure must not lose the others)
        if verbose:
            traceback.print_exc(file=sys.stderr)
        return {"name": variant["name"], "folder": folder.name, "surgery": variant["surgery"], "verdict": "undecided",
                "decided_by": None, "error": f"{type(err).__name__}: {' '.join(str(err).split())}",
                "need_n": None, "bound_n": None, "key_depth_max_m": None, "held_s": 0.0, "final_loss": None,
                "evidence": None, "wall_s": None}


def run_press_study(study: dict, out, config: PressStudyConfig = PressStudyConfig(),
                    progress_fn: Callable[[str], None] | None = None, command: str | None = None) -> dict:
    """Decide every variant of ``study``; write ``verdicts.json``, ``report.md`` and the plots into
    ``out``; return ``{"name", "variants": [rows], "wall_s", ...}``."""
    out = pathlib.Path(out)
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    q_rest = rest_posture_rad()
    rows: list = [None] * len(study["variants"])
    todo = []
    for i, v in enumerate(study["variants"]):
        folder = out / v["slug"]
        if config.resume and (folder / VERDICT_FILE).is_file():
            try:
                old = json.loads((folder / VERDICT_FILE).read_text())
            except json.JSONDecodeError:
                old = None
            if (old is not None and old.get("surgery") == v["surgery"]
                    and old.get("key_contact", "soft") == config.key_contact):
                rows[i] = old
                if progress_fn:
                    progress_fn(f"{v['name']}: reused ({old['verdict']})")
                continue
        todo.append(i)
    jobs = config.jobs if config.jobs is not None else min(os.cpu_count() or 1, max(len(todo), 1))
    if jobs > 1 and len(todo) > 1:
        import concurrent.futures
        import multiprocessing

        with concurrent.futures.ProcessPoolExecutor(jobs, mp_context=multiprocessing.get_context("spawn")) as pool:
            futures = {pool.submit(_decide_or_report, study["variants"][i], out, config, q_rest,
                                   progress_fn is not None): i for i in todo}
            for fut in concurrent.futures.as_completed(futures):
                i = futures[fut]
                rows[i] = fut.result()
                if progress_fn:
                    progress_fn(f"{rows[i]['name']}: {rows[i]['verdict']} ({rows[i].get('wall_s')} s)")
    else:
        for i in todo:
            rows[i] = _decide_or_report(study["variants"][i], out, config, q_rest, progress_fn is not None)
            if progress_fn:
                progress_fn(f"{rows[i]['name']}: {rows[i]['verdict']} ({rows[i].get('wall_s')} s)")
    result = {"name": study.get("name"), "description": study.get("description"), "study_file": study.get("file"),
              "variants": rows, "wall_s": round(time.perf_counter() - t0, 1), "command": command,
              "jobs": jobs, "provenance": provenance(command),
              "key_contact": config.key_contact, "search": dataclasses.asdict(config.search_config),
              "certificate": dataclasses.asdict(config.certificate_config)}
    write_json(out / "verdicts.json", rows)
    write_json(out / "study.json", result)
    plots.plot_share_bars([f"{r['name']}\n{r['verdict']}" for r in rows], [r.get("force_share") for r in rows],
                          out / "force_shares.png")
    write_report(result, out)
    return result
