"""``python -m mjx_finger.sysid [--report] ...``: round 1's Adam fit, or with ``--report`` the report.

The dispatch lives here, not in :mod:`mjx_finger.sysid.cli`: the package imports ``cli``, and
:mod:`mjx_finger.sysid.report` imports the package (no import cycle, ``scripts/check_import_cycles.py``).
"""

from __future__ import annotations

import sys


def main(argv=None, prog: str = "python -m mjx_finger.sysid") -> int:
    """``--report`` anywhere in ``argv``: :func:`mjx_finger.sysid.report.main` on the other arguments;
    otherwise :func:`mjx_finger.sysid.cli.main` (round 1's Adam fit)."""
    argv = list(sys.argv[1:] if argv is None else argv)
    if "--report" in argv:
        from mjx_finger.sysid.report import main as report_main

        return report_main([a for a in argv if a != "--report"], prog=f"{prog} --report")
    from mjx_finger.sysid.cli import main as cli_main

    return cli_main(argv, prog=prog)


if __name__ == "__main__":
    raise SystemExit(main())
