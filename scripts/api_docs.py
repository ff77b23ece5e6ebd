"""Build the API reference (HTML, pdoc) from the docstrings: ``docs/api/index.html``.

    .venv/bin/python scripts/api_docs.py [--out docs/api] [--check]

``--check`` fails (exit 1) on any warning pdoc raises (a module that does not import,
a broken docstring reference), as CI runs it (``tests/test_api_docs.py``).
"""

from __future__ import annotations

import argparse
import os
import pathlib
import sys
import warnings

REPO = pathlib.Path(__file__).resolve().parents[1]
MODULES = ["mjx_finger", "!mjx_finger.models.build_finger", "!mjx_finger.models.fit_ed_routing"]
"""What the reference covers: the package, less the two model-building scripts in
``models/`` (programs, documented in ``docs/model.md``)."""


def build(out: pathlib.Path, check: bool = False) -> list[str]:
    """Write the HTML reference to ``out``; return the warnings pdoc raised."""
    os.environ.setdefault("MUJOCO_GL", "egl")  # no window system is needed to document the renderer
    os.environ.setdefault("PDOC_ALLOW_EXEC", "1")  # mujoco's glfw probe runs a subprocess at import
    os.environ.setdefault("PDOC_DISPLAY_ENV_VARS", "1")  # show CPU_COMPILE_FLAG (no secrets here)
    import pdoc

    pdoc.render.configure(docformat="google", search=True, show_source=False)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        pdoc.pdoc(*MODULES, output_directory=out)
    messages = [f"{w.category.__name__}: {w.message}" for w in caught
                if not str(w.message).startswith("os.fork() was called")]
    if check and messages:
        raise SystemExit("API docs: pdoc warned:\n" + "\n".join(messages))
    return messages


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", default=str(REPO / "docs" / "api"))
    ap.add_argument("--check", action="store_true", help="exit 1 on any pdoc warning")
    args = ap.parse_args(argv)
    messages = build(pathlib.Path(args.out), check=args.check)
    for m in messages:
        print(f"warning: {m}", file=sys.stderr)
    print(f"API reference in {args.out}/index.html")
    return 0


if __name__ == "__main__":
    sys.exit(main())
