"""python -m train.study ... : the what-if surgery study (forwards to mjx_finger.train.study)."""

import sys

from mjx_finger.train.study import main

if __name__ == "__main__":
    sys.exit(main())
