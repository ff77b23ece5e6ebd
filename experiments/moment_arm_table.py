"""Print the moment-arm table: target vs measured min/max over every joint's range.

    python -m experiments.moment_arm_table [--json FILE.json]

Arms are -dL/dq in mm (+ flexes, - extends), from C MuJoCo's tendon Jacobian
on a grid over all three joint ranges (MCP x PIP x DIP, 17 points each).  The
ED's DIP arm is compared with the thesis formula 7.7238 mm * (120 - pip)/160
on DIP 0..60 deg (the issue's grid) and, for information, the full DIP range.

The table goes to a new ``experiments/results/moment_arms-<UTC time>.json``
(``{"provenance": ..., "rows": [...]}``: the command, the commit, the machine) unless ``--json``
names a file (never one that exists).
"""

from __future__ import annotations

import argparse
import itertools
import json
import pathlib
import sys

import numpy as np

from mjx_finger.model import constants as C
from mjx_finger.io_utils import (ResultsExistError, command_line, new_results_path, provenance, refuse_overwrite,
                                 write_json)
from mjx_finger.model.finger import load_model
from mjx_finger.model.moment_arms import moment_arms_c

REPO = pathlib.Path(__file__).resolve().parents[1]


def grid(n=17, dip_deg=None):
    axes = []
    for j in C.JOINTS:
        lo, hi = dip_deg if (j == "DIP" and dip_deg) else C.JOINT_RANGE_DEG[j]
        axes.append(np.deg2rad(np.linspace(lo, hi, n)))
    return np.array(list(itertools.product(*axes)))


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", default=None, help="write the table as JSON here (default: a new "
                    "experiments/results/moment_arms-<UTC time>.json; never an existing one)")
    args = ap.parse_args(argv)
    try:
        out = refuse_overwrite(args.json or new_results_path(REPO / "experiments" / "results", "moment_arms"))
    except ResultsExistError as err:
        sys.exit(f"error: {err}")
    prov = provenance(command_line("experiments.moment_arm_table", argv))
    m = load_model()
    q = grid()
    arms = moment_arms_c(m, q) * 1e3
    rows = []
    print("| tendon | joint | target (mm) | measured min (mm) | measured max (mm) | max deviation (mm) |")
    print("|---|---|---|---|---|---|")
    for ji, j in enumerate(C.JOINTS):
        for ti, t in enumerate(C.TENDONS):
            a = arms[:, ti, ji]
            if t == "ED" and j == "DIP":
                continue
            target = C.MOMENT_ARMS_M[j].get(t, 0.0) * 1e3
            dev = np.abs(a - target).max()
            rows.append({"tendon": t, "joint": j, "target_mm": target, "min_mm": a.min(), "max_mm": a.max(),
                         "max_dev_mm": dev})
            print(f"| {t} | {j} | {target:+.3f} | {a.min():+.3f} | {a.max():+.3f} | {dev:.2e} |")
    for label, dip in (("DIP 0..60 deg", (0.0, 60.0)), ("DIP -5..100 deg (full)", None)):
        qq = grid(dip_deg=dip)
        a = moment_arms_c(m, qq) * 1e3
        ed = C.TENDONS.index("ED")
        target_dip = -C.ed_dip_arm_m(qq[:, 1]) * 1e3
        dip_dev = np.abs(a[:, ed, 2] - target_dip).max()
        pip = a[:, ed, 1]
        print(f"| ED | DIP ({label}) | {target_dip.max():+.3f}..{target_dip.min():+.3f} (formula) | "
              f"{a[:, ed, 2].min():+.3f} | {a[:, ed, 2].max():+.3f} | {dip_dev:.3f} |")
        print(f"| ED | PIP ({label}) | -10.000 | {pip.min():+.3f} | {pip.max():+.3f} | {np.abs(pip + 10).max():.3f} |")
        rows.append({"tendon": "ED", "joint": "DIP", "grid": label, "max_dev_mm": dip_dev,
                     "pip_arm_min_mm": pip.min(), "pip_arm_max_mm": pip.max()})
    write_json(out, {"provenance": prov, "rows": json.loads(json.dumps(rows, default=float))})
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
