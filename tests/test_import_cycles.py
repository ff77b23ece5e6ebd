"""No import cycles inside mjx_finger (scripts/check_import_cycles.py; AST only, well under a second)."""

import importlib.util

from conftest import REPO


def test_no_import_cycles():
    spec = importlib.util.spec_from_file_location("check_import_cycles", REPO / "scripts" / "check_import_cycles.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    assert mod.all_cycles() == []
    # the check sees a cycle when there is one (replay <-> sysid existed before the split)
    assert mod.cycles({"a": {"b"}, "b": {"a"}}) == [["a", "b", "a"]]
