"""Small file helpers: every result file is written to a temp name, then renamed; JAX's
compilation cache folder."""

from __future__ import annotations

import contextlib
import json
import os
import pathlib
import tempfile


@contextlib.contextmanager
def atomic_path(path):
    """Yield a temporary path next to ``path``; rename it onto ``path`` on success.

    On an exception (or a kill before the rename) ``path`` is untouched and the
    temporary file is removed, so readers never see a half-written file.
    The temporary name keeps the suffix, so writers that pick a format from the
    extension (imageio, matplotlib) still work.
    """
    path = pathlib.Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.stem}.", suffix=f".tmp{path.suffix}", dir=path.parent)
    os.close(fd)
    umask = os.umask(0)
    os.umask(umask)
    os.chmod(tmp, 0o666 & ~umask)  # mkstemp makes 0600 files; results are for people to share
    try:
        yield pathlib.Path(tmp)
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise


def write_npz(path, **arrays) -> None:
    """Write ``arrays`` as one ``.npz`` (arrays only: loading runs no code), atomically."""
    import numpy as np

    with atomic_path(path) as tmp:
        with open(tmp, "wb") as fh:
            np.savez(fh, **arrays)


def write_json(path, obj) -> None:
    """Write ``obj`` as pretty JSON, atomically."""
    with atomic_path(path) as tmp:
        tmp.write_text(json.dumps(obj, indent=2, sort_keys=True) + "\n")


def write_text(path, text: str) -> None:
    """Write ``text``, atomically."""
    with atomic_path(path) as tmp:
        tmp.write_text(text)


def sha256_file(path) -> str:
    """The hex sha256 of a file's bytes."""
    import hashlib

    h = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def sha256_files(paths, root=None) -> dict:
    """``{name: sha256}`` of the files ``paths`` (a missing one is skipped), each named relative
    to ``root`` (default: the checkout; ``../`` where it lies outside): what a results file
    records of the parameters and data a run read."""
    base = pathlib.Path(root or pathlib.Path(__file__).resolve().parents[1]).resolve()
    out = {}
    for p in paths:
        p = pathlib.Path(p)
        if p.is_file():
            out[os.path.relpath(p.resolve(), base)] = sha256_file(p)
    return out


def new_results_path(folder, stem: str, suffix: str = ".json") -> pathlib.Path:
    """``folder/stem-<UTC time>.suffix``: where a benchmark writes its results unless told, so
    that a re-run writes a new file and never replaces a committed one."""
    import datetime

    stamp = datetime.datetime.now(datetime.timezone.utc).strftime("%Y%m%dT%H%M%SZ")
    return pathlib.Path(folder) / f"{stem}-{stamp}{suffix}"


class ResultsExistError(FileExistsError):
    """A results file would be written over."""


def refuse_overwrite(path) -> pathlib.Path:
    """``path`` if nothing is there yet; else :class:`ResultsExistError` naming it."""
    path = pathlib.Path(path)
    if path.exists():
        raise ResultsExistError(f"{path} exists; results files are never written over: name another file")
    return path


def command_line(module: str, argv=None) -> str:
    """``python -m MODULE ARGS``, the command a results file records: ``argv`` as a ``main(argv)``
    was given it, else the process's arguments."""
    import sys

    return " ".join(["python", "-m", module, *(sys.argv[1:] if argv is None else argv)])


def provenance(command: str | None = None) -> dict:
    """What a results file records about how it was made: the command, the package's git commit
    (and whether the tree had uncommitted changes; None outside a checkout), the git tree id of
    the files as they were run (:func:`worktree_tree_id`), the machine and the versions of the
    libraries that shape the numbers."""
    import platform

    import mujoco
    import numpy
    import scipy

    root = pathlib.Path(__file__).resolve().parents[1]
    commit = _git(root, "rev-parse", "HEAD", timeout_s=10)
    status = _git(root, "status", "--porcelain", "--untracked-files=no", timeout_s=10) if commit else None
    return {"command": command, "commit": commit, "dirty": None if status is None else bool(status),
            "tree": worktree_tree_id(root) if commit else None,
            "machine": {"platform": platform.platform(), "processor": platform.processor() or platform.machine(),
                        "cpu_count": os.cpu_count(), "python": platform.python_version()},
            "versions": {"mujoco": mujoco.__version__, "numpy": numpy.__version__, "scipy": scipy.__version__}}


def worktree_tree_id(root: pathlib.Path) -> str | None:
    """The git tree id of the files under ``root`` as they are now (tracked files and the
    untracked ones git does not ignore), through a scratch index, so the checkout's own index is
    untouched: equal to ``git rev-parse C^{tree}`` for the commit ``C`` that holds exactly these
    files, also where the checkout's ``HEAD`` is another commit.  None where git fails."""
    import shutil
    import tempfile

    index = _git(root, "rev-parse", "--path-format=absolute", "--git-path", "index")
    with tempfile.TemporaryDirectory(prefix="mjx_finger_tree_") as tmp:
        scratch = os.path.join(tmp, "index")
        env = dict(os.environ, GIT_INDEX_FILE=scratch)
        if index and os.path.exists(index):  # the checkout's index: its file stats spare re-hashing
            shutil.copyfile(index, scratch)
        elif _git(root, "read-tree", "HEAD", env=env) is None:
            return None
        if _git(root, "add", "-A", env=env) is None:
            return None
        return _git(root, "write-tree", env=env) or None


def usable_cores() -> int:
    """The CPU cores this process may run on (its affinity where the OS tells it, else all)."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:
        return os.cpu_count() or 1


def _git(root: pathlib.Path, *args: str, env: dict | None = None, timeout_s: float = 60) -> str | None:
    """``git -C root ARGS``'s stripped stdout, or None where git is missing, fails or times out."""
    import subprocess

    try:
        res = subprocess.run(["git", "-C", str(root), *args], capture_output=True, text=True, timeout=timeout_s,
                             env=env)
    except (OSError, subprocess.SubprocessError):
        return None
    return res.stdout.strip() if res.returncode == 0 else None


DEFAULT_CACHE_DIR = pathlib.Path.home() / ".cache" / "mjx_finger" / "jax"
"""Where every command keeps JAX's persistent compilation cache unless told otherwise."""


def enable_compilation_cache(cache_dir: str) -> None:
    """Use JAX's persistent compilation cache in ``cache_dir`` (created; "" leaves it off):
    a second run of the same computation starts in seconds."""
    if cache_dir:
        import jax

        pathlib.Path(cache_dir).mkdir(parents=True, exist_ok=True)
        jax.config.update("jax_compilation_cache_dir", cache_dir)
        jax.config.update("jax_persistent_cache_min_compile_time_secs", 1.0)
