"""``mjx-finger COMMAND ...``: one entry point for the user commands.

Each command is the ``main(argv)`` of a module, also runnable as ``python -m MODULE``.
"""

from __future__ import annotations

import importlib
import sys

COMMANDS = {
    "train": ("mjx_finger.train.__main__", "train tendon forces (or a controller) for a movement"),
    "policy": ("mjx_finger.policy.training_cli:main_policy", "train the closed-loop tracking policy on random movements"),
    "track": ("mjx_finger.policy.track", "track a fingertip or joint-angle path with the (shipped) policy"),
    "hand-press": ("mjx_finger.hand.training_cli", "the hand: press one key, keep the neighbour's up "
                                                      "(the trainer's controllers, several starts)"),
    "study": ("mjx_finger.surgery.study", "what-if tendon surgery: retrain every variant of a study file"),
    "keystroke-analysis": ("mjx_finger.surgery.keystroke_analysis", "which tendons take up the piano key's load"),
    "replay": ("mjx_finger.replay", "replay the real finger's measured forces and score the path"),
    "sysid": ("mjx_finger.sysid.cli", "identify the model from real-finger recordings (least squares, "
                                      "leave-one-out, prediction band, report.md)"),
    "sysid-select": ("mjx_finger.sysid.selection", "choose the identified parameter set by leave-one-out prediction"),
    "render": ("mjx_finger.viz.render", "render a saved trajectory to mp4/gif"),
}


def usage() -> str:
    width = max(map(len, COMMANDS))
    rows = "\n".join(f"  {name:<{width}}  {help_}" for name, (_, help_) in COMMANDS.items())
    return (f"usage: mjx-finger COMMAND [options]   (mjx-finger COMMAND --help for its options)\n\n"
            f"commands:\n{rows}\n")


def run_command(name: str, argv: list[str], prog: str) -> int:
    """Run the command ``name`` (a key of :data:`COMMANDS`) with ``argv``."""
    module, _, func = COMMANDS[name][0].partition(":")
    return getattr(importlib.import_module(module), func or "main")(argv, prog=prog)


def main(argv=None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if not argv or argv[0] in ("-h", "--help"):
        print(usage())
        return 0
    name, rest = argv[0], argv[1:]
    if name not in COMMANDS:
        print(f"mjx-finger: unknown command {name!r}\n\n{usage()}", file=sys.stderr)
        return 2
    return run_command(name, rest, prog=f"mjx-finger {name}")


if __name__ == "__main__":
    sys.exit(main())
