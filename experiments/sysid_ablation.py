"""Which parameter groups a fit needs: each group set back to the thesis' value, one at a time.

    python -m experiments.sysid_ablation [--params FILE] [--data ../shared/physical] [--json FILE.json]

Starts from a parameter file (default: the 42-number path fit of every parameter,
``experiments/results/all42_identified_params_path.json``, the one fit that follows the
extended-MCP recording), and replays every recording (C MuJoCo, the time-free path error
``path_rmse_m``) with the file as it is and with each parameter group in turn at the thesis'
value (clipped into its bounds).  A group whose reset raises a recording's error a lot is one the
fit leans on for it.  The numbers go to a new ``experiments/results/sysid_ablation-<UTC time>.json``
(with the command, commit, machine and the parameter file's sha256) unless ``--json`` names a
file (never one that exists).
"""

from __future__ import annotations

import argparse
import pathlib
import sys

import numpy as np

from mjx_finger.io_utils import (ResultsExistError, command_line, new_results_path, provenance, refuse_overwrite,
                                 sha256_file, write_json)

REPO = pathlib.Path(__file__).resolve().parents[1]
DEFAULT_PARAMS = REPO / "experiments" / "results" / "all42_identified_params_path.json"


def path_errors_mm(params: dict, recs: dict, n_sub: int) -> dict:
    """``{recording: path_rmse_mm}`` of the C replay of ``params``."""
    from mjx_finger.model.spec_edit import compile_spec
    from mjx_finger.real.identified import build_spec
    from mjx_finger.sysid.report import replay_paths

    paths = replay_paths(compile_spec(build_spec(params, n_sub=n_sub)), recs)
    return {name: err_m * 1e3 for name, (_, err_m) in paths.items()}


def main(argv=None) -> int:
    import json

    from mjx_finger.real import recordings as D
    from mjx_finger.real.identified import PARAM_SPECS, SysidError, params_from_file, thesis_values

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--params", default=str(DEFAULT_PARAMS), help="the parameter file to ablate")
    ap.add_argument("--data", default=str(REPO.parent / "shared" / "physical"), help="folder of recordings")
    ap.add_argument("--json", default=None, help="write here (default: a new experiments/results/"
                                                 "sysid_ablation-<UTC time>.json; never an existing one)")
    args = ap.parse_args(argv)
    try:
        out = refuse_overwrite(args.json or new_results_path(REPO / "experiments" / "results", "sysid_ablation"))
        params = params_from_file(args.params)
        names = D.discover_recordings(args.data)
        recs = D.load_recordings(args.data, names)
    except (ResultsExistError, SysidError, D.DataError) as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    n_sub = int(json.loads(pathlib.Path(args.params).read_text()).get("meta", {}).get("n_sub", 3))
    thesis = thesis_values()
    rows = {"as fitted": path_errors_mm(params, recs, n_sub)}
    print(f"{'as fitted':28s} " + "  ".join(f"{n} {v:6.1f}" for n, v in rows["as fitted"].items()) + "  mm")
    for key, spec in PARAM_SPECS.items():
        if np.allclose(params[key], thesis[key]):
            continue  # at the thesis' value already: nothing to reset
        p = dict(params)
        p[key] = np.clip(np.asarray(thesis[key], dtype=np.float64), spec.lo, spec.hi)
        rows[f"{key} at the thesis'"] = path_errors_mm(p, recs, n_sub)
        print(f"{key + ' at the thesis':28s} " + "  ".join(f"{n} {v:6.1f}" for n, v in rows[f'{key} at the thesis\''].items()))
    write_json(out, {"provenance": provenance(command_line("experiments.sysid_ablation", argv)),
                     "params_file": str(args.params), "params_sha256": sha256_file(args.params),
                     "n_sub": n_sub, "path_rmse_mm": rows})
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
