"""python -m train <task> [options] --out DIR : train tendon forces for a movement (mjx_finger.train);
python -m train policy|track ... : the closed-loop policy's commands (mjx_finger.policy);
python -m train hand-press ... : the hand's independence task (mjx_finger.hand.training)."""

import sys

from mjx_finger.cli import run_command

OTHER_COMMANDS = ("policy", "track", "hand-press")

if __name__ == "__main__":
    argv = sys.argv[1:]
    if argv and argv[0] in OTHER_COMMANDS:
        sys.exit(run_command(argv[0], argv[1:], prog=f"python -m train {argv[0]}"))
    sys.exit(run_command("train", argv, prog="python -m train"))
