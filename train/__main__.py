"""python -m train <task> [options] --out DIR : train tendon forces for a movement (mjx_finger.train)."""

import sys

from mjx_finger.train.__main__ import main

if __name__ == "__main__":
    sys.exit(main())
