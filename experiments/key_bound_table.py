"""Print the static key-force bound of every variant of a surgery study.

    python -m experiments.key_bound_table [studies/keystroke_surgery.json] [--dt 0.002]
                                    [--trained RUN/study.json] [--json FILE.json]

For each variant (``mjx_finger.surgery.bound``): the largest downward key force the four
tendons can hold at the intact keystroke's pressed posture (with the key's friction, and
with the normal force alone), the largest over every posture that presses the key to the
bottom (a grid of contact points x distal angles), and the force the key needs (its spring
at the full stroke).  With ``--trained`` (a study's ``study.json``) the verdict column
combines the bound with the trained result: presses / cannot / not found.

The figures go to a new ``experiments/results/key_bounds-<UTC time>.json`` unless ``--json`` names
a file (never one that exists), with the command, the commit, the machine and the sha256 of the
study (and of ``--trained``).
"""

from __future__ import annotations

import argparse
import json
import pathlib
import sys
import time

REPO = pathlib.Path(__file__).resolve().parents[1]


def main(argv=None) -> int:
    from mjx_finger.io_utils import (ResultsExistError, command_line, new_results_path, provenance, refuse_overwrite,
                                     sha256_files, write_json)
    from mjx_finger.surgery.bound import evidence_verdict, variant_bounds
    from mjx_finger.surgery.study import StudyError, load_study, resolve_start_postures

    p = argparse.ArgumentParser(prog="python -m experiments.key_bound_table", description=__doc__.split("\n\n")[0])
    p.add_argument("study", nargs="?", default=str(REPO / "studies" / "keystroke_surgery.json"))
    p.add_argument("--dt", type=float, default=0.002, help="the keystroke's control step (s), default 0.002")
    p.add_argument("--trained", help="a trained study's study.json: adds the verdict column")
    p.add_argument("--json", help="write the figures to this JSON file (default: a new "
                   "experiments/results/key_bounds-<UTC time>.json; never an existing one)")
    args = p.parse_args(argv)
    try:
        out = refuse_overwrite(args.json or new_results_path(REPO / "experiments" / "results", "key_bounds"))
    except ResultsExistError as err:
        sys.exit(f"error: {err}")
    prov = provenance(command_line("experiments.key_bound_table", argv))
    try:
        study = load_study(args.study)
    except (StudyError, OSError) as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    trained = {}
    if args.trained:
        try:
            trained = {v["name"]: v for v in json.loads(pathlib.Path(args.trained).read_text())["variants"]}
        except (OSError, ValueError, KeyError) as err:
            print(f"error: --trained {args.trained}: not a study.json ({err})", file=sys.stderr)
            return 2
    variants = [dict(v, surgery=[dict(m) for m in v["surgery"]]) for v in study["variants"]]
    resolve_start_postures(variants, "keystroke", args.dt)
    t0 = time.perf_counter()
    rows = []
    head = ("| variant | bound at the pressed posture (N) | normal force only (N) | best pressing posture (N) "
            "| at (MCP, PIP, DIP deg) | needed (N) |")
    if trained:
        head += " trained depth (mm) | verdict |"
    print(head)
    print("|" + "---|" * head.count(" |"))
    for v in variants:
        b = variant_bounds(v["surgery"], dt_s=args.dt)
        row = {"variant": v["name"], **b}
        def fmt(force_n, feasible=True, capped=False):
            if force_n is None:
                return "outside its joint ranges"
            return "0 (none)" if not feasible else f">= {force_n:.0f} (locked)" if capped else f"{force_n:.2f}"

        posture = ", ".join(f"{a:.0f}" for a in b["key_bound_best_posture_deg"])
        line = (f"| {v['name']} | {fmt(b['key_bound_n'], b['key_bound_feasible'])} | "
                f"{fmt(b['key_bound_normal_only_n'], b['key_bound_normal_only_feasible'])} | "
                f"{fmt(b['key_bound_best_n'], capped=b['key_bound_best_capped'])} | {posture} | "
                f"{b['key_needed_n']:.0f} |")
        if trained:
            t = trained.get(v["name"])
            if t is None:
                line += " - | (not in --trained) |"
            else:
                row["verdict"] = evidence_verdict(bool(t["success"]), b["key_bound_best_n"], b["key_needed_n"])
                depth = t.get("key_depth_max_m")
                line += f" {'-' if depth is None else f'{depth * 1000:.1f}'} | {row['verdict']} |"
        print(line, flush=True)
        rows.append(row)
    print(f"\n{len(rows)} variants in {time.perf_counter() - t0:.1f} s; dt {args.dt} s; study {args.study}")
    study_file = pathlib.Path(args.study).resolve()
    shown = study_file.relative_to(REPO) if study_file.is_relative_to(REPO) else study_file
    write_json(out, {"study": str(shown), "dt_s": args.dt, "command": "python -m experiments.key_bound_table "
                     + " ".join(argv if argv is not None else sys.argv[1:]), "variants": rows, "provenance": prov,
                     "sha256": sha256_files([args.study, *([args.trained] if args.trained else [])])})
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
