"""What a results file records: the tree id of the files as run matches the commit that holds
them, whatever the checkout's HEAD, and leaves the checkout's index alone."""

import pathlib
import subprocess

from mjx_finger.io_utils import worktree_tree_id


def _git(root, *args):
    return subprocess.run(["git", "-C", str(root), *args], check=True, capture_output=True, text=True).stdout.strip()


def test_tree_id_names_the_files_as_run_and_leaves_the_index_alone(tmp_path: pathlib.Path):
    root = tmp_path / "repo"
    root.mkdir()
    _git(root, "init", "-q")
    _git(root, "config", "user.email", "t@example.org")
    _git(root, "config", "user.name", "t")
    (root / ".gitignore").write_text("runs/\n")
    (root / "a.py").write_text("x = 1\n")
    _git(root, "add", "-A")
    _git(root, "commit", "-qm", "one")
    first = _git(root, "rev-parse", "HEAD^{tree}")
    assert worktree_tree_id(root) == first
    # an edit, a new file and an ignored one: the id is the tree a commit of the edit and the new file has
    (root / "a.py").write_text("x = 2\n")
    (root / "b.py").write_text("y = 1\n")
    (root / "runs").mkdir()
    (root / "runs" / "out.json").write_text("{}")
    edited = worktree_tree_id(root)
    assert edited != first
    assert _git(root, "status", "--porcelain").splitlines() == ["M a.py", "?? b.py"]
    assert _git(root, "diff", "--cached", "--name-only") == ""  # the checkout's index untouched
    _git(root, "add", "-A")
    _git(root, "commit", "-qm", "two")
    assert _git(root, "rev-parse", "HEAD^{tree}") == edited
    assert worktree_tree_id(tmp_path / "not-a-repo") is None
