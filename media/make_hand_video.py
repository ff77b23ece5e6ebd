"""The hand's video: the independence task's tensions (a ``experiments/hand_independence.py`` results
file's ``_task.npz`` or ``_k<N>.npz``, or with ``--reach`` an ``experiments/hand_reach.py`` results
file's ``_reach.npz`` / ``_reach_still.npz``) replayed in C MuJoCo and rendered.

    python media/make_hand_video.py experiments/results/hand_independence-<UTC>_task.npz --out media/hand_press.mp4
    python media/make_hand_video.py experiments/results/hand_independence-<UTC>_k4000.npz --juncturae 4000 \
        --out media/hand_press_juncturae4000.mp4
    python media/make_hand_video.py experiments/results/hand_reach-<UTC>_reach_still.npz --reach --out media/hand_reach.mp4
"""

from __future__ import annotations

import argparse
import pathlib
import sys

import numpy as np

ROOT = pathlib.Path(__file__).resolve().parents[1]

from mjx_finger.hand import tasks  # noqa: E402
from mjx_finger.hand.render import write_hand_video  # noqa: E402
from mjx_finger.hand.sim import rollout_c  # noqa: E402


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("tensions", type=pathlib.Path)
    p.add_argument("--juncturae", type=float, default=0.0, help="juncturae stiffness (N/m) the tensions were made for")
    p.add_argument("--reach", action="store_true", help="the index's key one key pitch away from the middle finger")
    p.add_argument("--out", type=pathlib.Path, required=True)
    p.add_argument("--slowmo", type=float, default=2.0)
    args = p.parse_args(argv)
    m = tasks.reach_model(juncturae_n_m=args.juncturae) if args.reach else tasks.task_model(args.juncturae)
    ctrl = np.load(args.tensions)["ctrl_n"]
    qpos, _ = rollout_c(m, ctrl)
    a = tasks.assess(m, tasks.PressTask(), qpos[:-1])
    label = ("reach, " if args.reach else "") + f"juncturae {args.juncturae:g} N/m"
    n = write_hand_video(m, qpos[:-1], ctrl, args.out, slowmo=args.slowmo, label=label)
    print(f"wrote {args.out} ({n} frames); index key {a.presser_max_depth_mm:.2f} mm held {a.held_s:.3f} s, "
          f"middle key {a.neighbour_max_depth_mm:.2f} mm")
    return 0


if __name__ == "__main__":
    sys.exit(main())
