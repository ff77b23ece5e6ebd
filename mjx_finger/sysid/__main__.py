"""``python -m mjx_finger.sysid``."""

from mjx_finger.sysid.cli import main

raise SystemExit(main())
