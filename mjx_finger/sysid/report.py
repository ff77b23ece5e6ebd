"""The identification report: fit a free set on every recording of a folder, and show it to a person.

``python -m mjx_finger.sysid --data FOLDER --out DIR [--mechanisms sheath+frame] [--free-set b_per_joint]
[--ridge 1e-4] [--iters 12] [--loo-iters 6] [--no-loo] [--band-samples 24] [--band-refits 10] [--cache-dir DIR]``

The recordings are every subfolder of ``FOLDER`` in the thesis' format
(:func:`mjx_finger.real.recordings.discover_recordings`: any names, any number >= 1), plus the IPJ curve
if ``FOLDER/IPJ_coupling/`` exists.  One Levenberg-Marquardt fit of the free set on all of them
(:func:`mjx_finger.sysid.lm.fit_lm`), and, unless ``--no-loo`` (and with >= 2 recordings), one
leave-one-recording-out fit per recording.  Every error is the C replay's time-free path error
(:func:`mjx_finger.real.recordings.path_errors`, ``path_rmse_m``) of a written parameter file, as the
selection (:mod:`mjx_finger.sysid.selection`) scores.  The defaults are the shipped model's options
(``models/identified_params.json``'s meta); ``--mechanisms`` adds mechanism options
(:mod:`mjx_finger.sysid.mechanisms`) to the base free set.

The fitted model is a distribution: ``--band-samples`` parameter draws from the covariance of
``--band-refits`` parametric-bootstrap refits about the fit (:mod:`mjx_finger.sysid.bootstrap`: the
root-mean-square-error interval, whose coverage ``python -m mjx_finger.sysid.study calibrate``
measures, ``docs/identification.md``; ``0``:
the AR(1) sandwich, :func:`mjx_finger.sysid.uncertainty.ar1_covariance`, instead), and the model
discrepancy (per coordinate, m) is the held-out path error (the quadratic mean over
the folds; the fitted one without leave-one-out) over sqrt(2).  Both go into the parameter file
(``distribution``), which the replay turns into the 95 % band (:func:`mjx_finger.replay.band`).
Writes into ``DIR``: ``report.md``, ``path_<name>.png`` and ``band_<name>.png`` per recording,
``loss.png`` (the LM objective per iteration, each fit), ``report.json`` (the numbers),
``identified_params.json`` + ``finger_identified.xml`` (the fit on all) and
``loo_<name>/identified_params.json`` (each fold).
"""

from __future__ import annotations

import argparse
import json
import pathlib
import shlex
import sys
import time

import numpy as np

from mjx_finger.io_utils import DEFAULT_CACHE_DIR, provenance
from mjx_finger.sysid import freeset as F
from mjx_finger.sysid.lm import REC_NORMS, LMConfig

SHIPPED_PARAMS = "identified_params.json"
"""The shipped model's parameter file (in ``models/``): its meta gives the report's default options."""


def shipped_options() -> dict:
    """``{free_set, mechanisms, reg_weight, ipj_weight, rec_norm, n_sub}`` of the shipped model (its file's meta)."""
    from mjx_finger.model.finger import MODELS_DIR

    meta = json.loads((MODELS_DIR / SHIPPED_PARAMS).read_text())["meta"]
    out = {k: meta[k] for k in ("reg_weight", "ipj_weight", "rec_norm", "n_sub")}
    out["free_set"] = meta.get("base_free_set", meta["free_set"])
    out["mechanisms"] = "+".join(meta.get("mechanisms", []))
    return out


def draw_samples(x, cov, fs: F.FreeSet, base_full, n: int, seed: int = 0) -> list[dict]:
    """``n`` parameter dicts: the free values drawn from ``N(x, cov)``, clipped to the box."""
    rng = np.random.default_rng(seed)
    lo, hi = fs.box()
    w = fs.widths()
    c = cov / np.outer(w, w)  # width units: a well-conditioned factorisation
    vals, vecs = np.linalg.eigh((c + c.T) / 2)
    root = vecs * np.sqrt(np.clip(vals, 0, None))
    out = []
    for _ in range(n):
        xs = np.clip(x + w * (root @ rng.standard_normal(len(x))), lo, hi)
        out.append({k: np.asarray(v) for k, v in F.full_dict(fs.expand(xs, base_full)).items()})
    return out


def thesis_model(n_sub: int):
    """The identification's model with the thesis' values (moved into the box), compiled (C MuJoCo)."""
    from mjx_finger.real.identified import build_spec
    from mjx_finger.model.spec_edit import compile_spec

    return compile_spec(build_spec({k: np.asarray(v) for k, v in F.full_dict(F.thesis_in_box()).items()}, n_sub=n_sub))


def replay_paths(m, recs) -> dict:
    """``{name: (tip_xz_m [N, 2] simulated at the data rows, path_rmse_m)}``: C replay of ``m``."""
    from mjx_finger.replay import replay

    out = {}
    for name, rec in recs.items():
        r = replay(m, rec)
        out[name] = (r["tip_xz_m"], float(r["errors"]["path_rmse_m"]))
    return out


def _fmt(v: float) -> str:
    return f"{v:.4g}"


def markdown(rep: dict) -> str:
    """``report.md`` from ``report.json``'s dict."""
    o = rep["options"]
    names = rep["recordings"]
    lines = [f"# Identification report: {o['free_set']}", "",
             f"Command: `{rep['command']}`", "",
             f"Fitted the model **{rep['model']}** ({rep['free_set_doc']}; {len(rep['parameters'])} values) "
             f"with Levenberg-Marquardt (`mujoco.minimize.least_squares`, MJX forward-mode Jacobian) on "
             f"{len(names)} recording(s) from `{rep['data']}`: {', '.join(names)}"
             + (" + the IPJ coupling curve" if rep["ipj"] else " (no IPJ_coupling/ folder: no IPJ curve)")
             + f".  Ridge {o['reg_weight']:g} toward the thesis' values, recording weights `{o['rec_norm']}`, "
               f"IPJ weight {o['ipj_weight']:g}, {o['iters']} LM iterations (fit on all), "
             + (f"{o['loo_iters']} per leave-one-out fit." if rep["loo"] else "no leave-one-out fits.")
             + f"  Wall time {rep['wall_s']['total']:.0f} s.", "",
             "## Path error per recording", "",
             "Time-free fingertip path error (`data.path_errors`, `path_rmse_m`), C MuJoCo replay of the "
             "written parameter files, mm.  *Thesis* = the thesis' values in the identification model; "
             "*fitted* = the fit on every recording; *held out* = the fit on the other recordings.", "",
             "| recording | rows | thesis (mm) | fitted (mm) | held out (mm) | plot |", "|---|---|---|---|---|---|"]
    for n in names:
        e = rep["path_rmse_m"]
        ho = f"{e['held_out'][n] * 1e3:.1f}" if n in e.get("held_out", {}) else "-"
        lines.append(f"| {n} | {rep['rows'][n]} | {e['thesis'][n] * 1e3:.1f} | {e['fitted'][n] * 1e3:.1f} | {ho} | "
                     f"[path_{n}.png](path_{n}.png) |")
    if rep["ipj"]:
        lines += ["", f"IPJ coupling RMS DIP error (C replay): thesis values {rep['ipj_rms_deg']['thesis']:.2f} deg, "
                      f"fitted {rep['ipj_rms_deg']['fitted']:.2f} deg."]
    lines += [""] + [f"![{n}](path_{n}.png)" for n in names]
    b = rep["band"]
    lines += ["", "## Prediction band", "",
              f"The model as a distribution: {b['samples']} parameter draws ({b.get('kind', 'AR(1) sandwich')}), "
              f"plus a model discrepancy of {b['discrepancy_m'] * 1e3:.1f} mm per coordinate "
              f"({b['discrepancy_source']}).  Fraction of the measured points inside the 95 % band of the fit on all "
              "and its median half-width:", "",
              "| recording | inside the band | median half-width (mm) | plot |", "|---|---|---|---|"]
    for n in names:
        lines.append(f"| {n} | {b['coverage'][n]:.0%} | {b['halfwidth_m'][n] * 1e3:.1f} | [band_{n}.png](band_{n}.png) |")
    lines += [""] + [f"![{n} band](band_{n}.png)" for n in names]
    boot = all("boot_lo95" in p for p in rep["parameters"])
    lines += ["", "## Parameters", "",
              "95 % intervals at the optimum (`sysid/uncertainty.py`): *plain* = linearised `s^2 (J^T J)^-1` "
              "(treats the correlated path samples as independent: too narrow); *sandwich* = the "
              "AR(1) sandwich with the projection-corrected autocorrelation and a Student-t quantile for the "
              "effective samples (`ar1_covariance`)"
              + ("; *bootstrap* = the fit +- t(0.975, n - 1) times the refits' root-mean-square error about it "
                 "(`sysid/bootstrap.py`; the band's)." if boot else "; the band's."), "",
              "| parameter | fitted | 95 % plain | 95 % sandwich | " + ("95 % bootstrap | " if boot else "")
              + "thesis | bounds | unit |", "|---|---|---|---|" + ("---|" if boot else "") + "---|---|---|"]
    for p in rep["parameters"]:
        lines.append(f"| {p['label']} | {_fmt(p['value'])} | {_fmt(p['lo95'])} .. {_fmt(p['hi95'])} | "
                     f"{_fmt(p['hac_lo95'])} .. {_fmt(p['hac_hi95'])} | "
                     + (f"{_fmt(p['boot_lo95'])} .. {_fmt(p['boot_hi95'])} | " if boot else "")
                     + f"{_fmt(p['thesis'])} | {_fmt(p['bounds'][0])} .. {_fmt(p['bounds'][1])} | {p['unit']} |")
    lines += ["", "## Unidentifiable directions", ""]
    weak = rep["uncertainty"]["unidentified"]
    if weak:
        lines.append(f"Directions whose width-scaled singular value is below {rep['uncertainty']['rel_tol']:g} "
                     "of the largest (the recordings do not pin them down):")
        lines += [""] + [f"- {w['singular_value_rel']:.2e}: " + ", ".join(f"{k} {v:+.3f}" for k, v in w["direction"].items())
                         for w in weak]
    else:
        lines.append(f"None (every width-scaled singular value is above {rep['uncertainty']['rel_tol']:g} of the largest: "
                     + ", ".join(f"{s:.2e}" for s in rep["uncertainty"]["singular_values_rel"]) + ").")
    lines += ["", "## Loss curve", "", "The LM objective (`mujoco.minimize`'s `0.5 sum r^2` of the weighted path residuals, IPJ rows and "
              "ridge rows) per iteration, each fit:",
              "", "![loss](loss.png)", "", "## Files", "",
              "`identified_params.json`, `finger_identified.xml` (the fit on all; `python -m mjx_finger.replay DATA/<name> "
              "--params identified_params.json` reproduces the fitted column), `loo_<name>/identified_params.json` "
              "(each fold), `report.json` (these numbers).", ""]
    return "\n".join(lines)


def bootstrap_band(compiled, problem, fs: F.FreeSet, cfg: LMConfig, res: dict, n_refits: int, log=print,
                   seed: int = 0) -> dict:
    """The band's covariance from ``n_refits`` parametric-bootstrap refits of the fit ``res``
    (:func:`mjx_finger.sysid.bootstrap.refits`): ``{covariance, interval, noise, kind}``, the
    covariance :func:`~mjx_finger.sysid.bootstrap.rmse_covariance_from_refits` widened by
    ``(t(0.975, n - 1) / 1.96)^2`` (its marginals are the RMSE intervals)."""
    from mjx_finger.sysid.bootstrap import path_simulator, refits, rmse_covariance_from_refits, rmse_interval_from_refits
    from mjx_finger.sysid.uncertainty import Z_95

    t0 = time.time()
    xs, noise = refits(compiled, fs, cfg, res, path_simulator(problem, compiled), n_refits, np.random.default_rng(seed),
                       progress_fn=lambda k, n: log(f"band: bootstrap refit {k}/{n} ({time.time() - t0:.0f} s)"))
    iv = rmse_interval_from_refits(res["x"], xs)
    return {"covariance": rmse_covariance_from_refits(res["x"], xs) * (iv["quantile"] / Z_95) ** 2, "interval": iv,
            "noise": {k: {"sigma_m": v[0], "rho1": v[1]} for k, v in noise.items()}, "refits": xs.tolist(),
            "kind": f"parametric bootstrap at the least-squares fit: {n_refits} refits on recordings simulated from "
                    "the fit with matched AR(1) noise (sysid.bootstrap.refits), their covariance about the fit "
                    "(rmse_covariance_from_refits) scaled by (t(0.975, n - 1) / 1.96)^2"}


def build_report(data, out, *, free_set: str, reg_weight: float, ipj_weight: float, rec_norm: str, n_sub: int,
                 iters: int, loo_iters: int, loo: bool, mechanisms: str = "", band_samples: int = 24,
                 band_refits: int = 10, command: str = "", log=print) -> dict:
    """Fit, score, plot and write the report into ``out``; returns ``report.json``'s dict.

    ``data``: a folder of recordings (+ optional ``IPJ_coupling/``); the fit's options as in
    :class:`~mjx_finger.sysid.lm.LMConfig`.  Raises :class:`mjx_finger.real.recordings.DataError` for a folder
    without recordings."""
    from mjx_finger.real import recordings as D
    from mjx_finger.real.identified import PARAM_SPECS, load_identified_model, write_identified
    from mjx_finger.io_utils import atomic_path, write_json
    from mjx_finger.viz.plots import plot_objective_histories, plot_xz_paths
    from mjx_finger.sysid.lm import compile_recordings, fit_lm
    from mjx_finger.sysid.mjx_model import Problem
    from mjx_finger.sysid.scoring import ipj_score
    from mjx_finger.viz.plots import plot_path_band
    from mjx_finger.replay import band
    from mjx_finger.sysid.mechanisms import STATE_DEPENDENT, model_free_set, model_name, parse_options
    from mjx_finger.sysid.study import covariances
    from mjx_finger.sysid.uncertainty import Z_95, interval_rows, intervals

    data, out = pathlib.Path(data), pathlib.Path(out)
    options = parse_options(mechanisms)
    fs = model_free_set(options, base=F.CANDIDATES[free_set])
    t0 = time.time()
    record = provenance(command)  # commit, dirty flag, machine, versions: of the tree this run starts from
    names = D.discover_recordings(data)
    recs = D.load_recordings(data, names)
    ipj = D.load_ipj_coupling(data / "IPJ_coupling") if (data / "IPJ_coupling").is_dir() else None
    loo = loo and len(names) >= 2
    cfg = LMConfig(max_iter=iters, reg_weight=reg_weight, ipj_weight=ipj_weight, rec_norm=rec_norm, n_sub=n_sub)
    log(f"{len(names)} recording(s) {names}" + (" + IPJ curve" if ipj is not None else "") + "; compiling ...")
    problem = Problem(state_mechanisms=any(o in STATE_DEPENDENT for o in options))
    compiled = compile_recordings(problem, recs, ipj, cfg)
    compiled.residual(F.thesis_in_box())
    t_compile = time.time() - t0
    meta = {"free_set": fs.name, "base_free_set": free_set, "mechanisms": list(options), "free": fs.labels(), "reg_weight": reg_weight, "ipj_weight": ipj_weight,
            "rec_norm": rec_norm, "metric": "path", "data": str(data), "start": "thesis values (in the box)",
            "solver": "mujoco.minimize.least_squares (LM, box bounds), MJX jacfwd"}

    res = fit_lm(compiled, fs, cfg, log=lambda *_: None)
    cov = covariances(compiled, res)
    fit_meta = {**meta, "fit_on": names, "lm_iterations": res["iterations"], "wall_s": res["wall_s"]}
    write_identified(res["params"], out / "identified_params.json", out / "finger_identified.xml", n_sub=n_sub,
                     meta=fit_meta)
    m_fit = load_identified_model(out / "identified_params.json")
    fitted = replay_paths(m_fit, recs)
    log("fit on all: " + ", ".join(f"{n} {fitted[n][1] * 1e3:.1f} mm" for n in names)
        + f" ({res['iterations']} LM iterations, {res['wall_s']:.0f} s)")
    histories = {"fit on all": res["history"]}
    held, folds = {}, {}
    for h in names if loo else []:
        fcfg = LMConfig(**{**cfg.__dict__, "max_iter": loo_iters})
        fres = fit_lm(compiled, fs, fcfg, fit_on=[n for n in names if n != h], log=lambda *_: None)
        fpath = out / f"loo_{h}" / "identified_params.json"
        write_identified(fres["params"], fpath, n_sub=n_sub, meta={
            **meta, "fit_on": fres["fit_on"], "held_out": h, "lm_iterations": fres["iterations"],
            "held_out_path_rmse_m_mjx": fres["path_rmse_m"][h]})
        held[h] = replay_paths(load_identified_model(fpath), {h: recs[h]})[h]
        histories[f"held out {h}"] = fres["history"]
        folds[h] = {"params_file": str(fpath), "held_out_m_c": held[h][1], "held_out_m_mjx": fres["path_rmse_m"][h],
                    "wall_s": fres["wall_s"], "lm_iterations": fres["iterations"]}
        log(f"fit without {h}: held out {held[h][1] * 1e3:.1f} mm ({fres['iterations']} LM iterations, "
            f"{fres['wall_s']:.0f} s)")
    m_thesis = thesis_model(n_sub)
    thesis = replay_paths(m_thesis, recs)

    # the model as a distribution: parameter draws + the model discrepancy
    errs = [held[h][1] for h in held] or [fitted[n][1] for n in names]
    disc = float(np.sqrt(np.mean(np.square(errs))) / np.sqrt(2))
    source = ("held-out path error of the leave-one-out folds, quadratic mean, / sqrt(2)" if held
              else "fitted path error, quadratic mean over the recordings, / sqrt(2)")
    q = cov["ar1_info"]["t95"]
    boot = bootstrap_band(compiled, problem, fs, cfg, res, band_refits, log) if band_refits else None
    if boot is None:  # draws of N(x, (t95 / 1.96)^2 cov_ar1): the AR(1) sandwich widened to its Student-t interval
        band_cov, kind = cov["ar1"] * (q / Z_95) ** 2, ("Laplace at the least-squares fit, AR(1)-sandwich covariance "
                                                      "(sysid.uncertainty.ar1_covariance) scaled by (t95 / 1.96)^2")
    else:
        band_cov, kind = boot["covariance"], boot["kind"]
    samples = draw_samples(res["x"], band_cov, fs, res["full"], band_samples)
    dist = {"kind": kind, "samples": samples, "discrepancy_m": disc, "discrepancy_source": source}
    write_identified(res["params"], out / "identified_params.json", out / "finger_identified.xml", n_sub=n_sub,
                     meta=fit_meta, distribution=dist)
    from mjx_finger.real.identified import build_spec
    from mjx_finger.model.spec_edit import compile_spec

    sample_models = [compile_spec(build_spec(p, n_sub=n_sub)) for p in samples]
    bands = {n: band(sample_models, recs[n], fitted[n][0], disc) for n in names}
    for n in names:
        bn = bands[n]
        plot_path_band(recs[n].tip_xz_m, fitted[n][0], bn["halfwidth_m"], out / f"band_{n}.png",
                       sample_xz_m=bn["sample_tips"],
                       title=f"{n}: fit on all, 95 % band ({bn['path_band_coverage']:.0%} of the points inside, "
                             f"median half-width {bn['path_band_halfwidth_m'] * 1e3:.1f} mm)",
                       extra_xz_m={f"held out ({held[n][1] * 1e3:.1f} mm)": held[n][0]} if n in held else None)
    log("band: " + ", ".join(f"{n} {bands[n]['path_band_coverage']:.0%} inside, median half-width "
                             f"{bands[n]['path_band_halfwidth_m'] * 1e3:.1f} mm" for n in names))

    unc = intervals(res["x"], res["jacobian"], res["residual"], res["n_data_residuals"], res["labels"], fs.widths())
    hac_rows = interval_rows(res["x"], cov["ar1"], res["labels"], quantile=q)
    thesis_full, lo_full, hi_full = F.full_vector(F.thesis_values()), *F.box(0.0)
    a = fs.matrix()
    params = []
    for g, p in enumerate(unc["params"]):
        key = fs.groups[g][0]
        sel = a[:, g] > 0
        lo, hi = float(lo_full[sel].max()), float(hi_full[sel].min())
        params.append({**p, "lo95": max(p["lo95"], lo), "hi95": min(p["hi95"], hi),  # clipped at the bounds
                       "hac_std": hac_rows[g]["std"], "hac_lo95": max(hac_rows[g]["lo95"], lo),
                       "hac_hi95": min(hac_rows[g]["hi95"], hi),
                       **({"boot_rmse": float(boot["interval"]["rmse"][g]),
                           "boot_lo95": max(float(boot["interval"]["lo"][g]), lo),
                           "boot_hi95": min(float(boot["interval"]["hi"][g]), hi)} if boot else {}),
                       "thesis": float(np.mean(thesis_full[sel])), "bounds": [lo, hi], "unit": PARAM_SPECS[key].unit})

    for n in names:
        sims = {"thesis values": thesis[n], "fit on all": fitted[n]}
        if n in held:
            sims["held out (fit on the others)"] = held[n]
        plot_xz_paths(recs[n].tip_xz_m, {f"{k} ({tip_err[1] * 1e3:.1f} mm)": tip_err[0] for k, tip_err in sims.items()},
                      out / f"path_{n}.png", title=f"{n}: fingertip path (time-free path error)")
    plot_objective_histories({k: ([h["iter"] for h in v], [h["objective"] for h in v]) for k, v in histories.items()},
                             out / "loss.png", xlabel="LM iteration", ylabel="objective 0.5 sum r^2",
                             title="Levenberg-Marquardt objective")
    rep = {"command": command, "provenance": record, "data": str(data), "recordings": names, "rows": {n: recs[n].n for n in names},
           "ipj": ipj is not None, "loo": loo, "free_set_doc": fs.doc, "model": model_name(options),
           "band": {"samples": band_samples, "discrepancy_m": disc, "discrepancy_source": source, "kind": kind,
                    "refits": band_refits, "refit_noise": boot["noise"] if boot else None,
                    "refit_values": boot["refits"] if boot else None,
                    "coverage": {n: bands[n]["path_band_coverage"] for n in names},
                    "halfwidth_m": {n: bands[n]["path_band_halfwidth_m"] for n in names}},
           "ar1": cov["ar1_info"],
           "options": {"free_set": free_set, "mechanisms": list(options), "band_samples": band_samples,
                       "band_refits": band_refits,
                       "reg_weight": reg_weight, "ipj_weight": ipj_weight, "rec_norm": rec_norm,
                       "n_sub": n_sub, "iters": iters, "loo_iters": loo_iters},
           "path_rmse_m": {"thesis": {n: thesis[n][1] for n in names}, "fitted": {n: fitted[n][1] for n in names},
                           "fitted_mjx": res["path_rmse_m"], "held_out": {n: held[n][1] for n in held}},
           "parameters": params, "uncertainty": {k: v for k, v in unc.items() if k != "params"},
           "loss_history": histories, "folds": folds,
           "ipj_rms_deg": ({"thesis": ipj_score(m_thesis, ipj, compiled.batch.n_steps),
                            "fitted": ipj_score(m_fit, ipj, compiled.batch.n_steps)} if ipj is not None else None),
           "wall_s": {"compile": t_compile, "total": time.time() - t0}}
    write_json(out / "report.json", rep)
    with atomic_path(out / "report.md") as tmp:
        tmp.write_text(markdown(rep))
    log(f"wrote {out / 'report.md'} ({rep['wall_s']['total']:.0f} s)")
    return rep


def add_arguments(ap: argparse.ArgumentParser) -> None:
    """The report's options (defaults: the shipped model's, ``models/identified_params.json``)."""
    d = shipped_options()
    ap.add_argument("--data", required=True, help="folder of recording folders <name>/ (the thesis' format: "
                                                  "<name>_ED.csv, _FP.csv, _IO.csv, _xz.csv; any names, any number), "
                                                  "optionally IPJ_coupling/")
    ap.add_argument("--out", required=True, help="output folder (report.md, PNGs, report.json, params, MJCF)")
    ap.add_argument("--free-set", default=d["free_set"], choices=list(F.CANDIDATES),
                    help=f"parameters to fit (default: the shipped set, {d['free_set']})")
    ap.add_argument("--mechanisms", default=d["mechanisms"],
                    help="mechanism options added to the free set, joined by '+' (sheath, wrap, fs, stiffness, "
                         f"mcp_arm, frame, cells, gains, mcp_arms; '' or 'base': none; default: the shipped model's, {d['mechanisms'] or 'none'})")
    ap.add_argument("--band-samples", type=int, default=24, help="parameter draws of the prediction band")
    ap.add_argument("--band-refits", type=int, default=10,
                    help="parametric-bootstrap refits behind the band's parameter draws (0: the AR(1) sandwich)")
    ap.add_argument("--ridge", type=float, default=d["reg_weight"], help="ridge toward the thesis (m^2 per width^2)")
    ap.add_argument("--ipj-weight", type=float, default=d["ipj_weight"])
    ap.add_argument("--rec-norm", choices=REC_NORMS, default=d["rec_norm"], help="recording weights")
    ap.add_argument("--n-sub", type=int, default=d["n_sub"], help="simulation steps per data row")
    ap.add_argument("--iters", type=int, default=12, help="LM iterations of the fit on all recordings")
    ap.add_argument("--loo-iters", type=int, default=6, help="LM iterations per leave-one-out fit")
    ap.add_argument("--no-loo", action="store_true", help="skip the leave-one-recording-out fits")
    ap.add_argument("--cache-dir", default=str(DEFAULT_CACHE_DIR))


def main(argv=None, prog: str = "python -m mjx_finger.sysid.report") -> int:
    from mjx_finger.real import recordings as D
    from mjx_finger.io_utils import enable_compilation_cache

    ap = argparse.ArgumentParser(prog=prog, description=__doc__.split("\n\n")[0])
    add_arguments(ap)
    args = ap.parse_args(argv)
    if args.iters < 1 or args.loo_iters < 1 or args.n_sub < 1 or args.band_samples < 2:
        ap.error("--iters, --loo-iters and --n-sub must be >= 1, --band-samples >= 2")
    if args.band_refits == 1 or args.band_refits < 0:
        ap.error(f"--band-refits {args.band_refits}: the bootstrap needs at least 2 refits (0: the AR(1) sandwich)")
    from mjx_finger.sysid.mechanisms import parse_options

    try:
        parse_options(args.mechanisms)
    except F.SysidError as err:
        ap.error(str(err))
    enable_compilation_cache(args.cache_dir)
    command = " ".join([prog] + [shlex.quote(a) for a in (sys.argv[1:] if argv is None else argv)])
    try:
        build_report(args.data, args.out, free_set=args.free_set, reg_weight=args.ridge, ipj_weight=args.ipj_weight,
                     rec_norm=args.rec_norm, n_sub=args.n_sub, iters=args.iters, loo_iters=args.loo_iters,
                     loo=not args.no_loo, mechanisms=args.mechanisms, band_samples=args.band_samples,
                     band_refits=args.band_refits, command=command)
    except D.DataError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
