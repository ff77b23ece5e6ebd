"""Import cycles inside mjx_finger (top-level and in-function imports alike, read from the AST).

    python scripts/check_import_cycles.py      # exit 1 and print each cycle, or print "no import cycles"

Checked at two levels: modules, and with each subpackage (``mjx_finger.sysid``,
``mjx_finger.train``) collapsed to one node, so a cycle through a package's ``__init__``
counts too.
"""

from __future__ import annotations

import ast
import pathlib

ROOT = pathlib.Path(__file__).resolve().parents[1]


def import_graph(pkg_dir: pathlib.Path = ROOT / "mjx_finger") -> dict[str, set[str]]:
    mods = {}
    for f in pkg_dir.rglob("*.py"):
        name = ".".join(f.relative_to(pkg_dir.parent).with_suffix("").parts)
        mods[name.removesuffix(".__init__")] = f
    graph = {}
    for name, f in mods.items():
        deps = set()
        for node in ast.walk(ast.parse(f.read_text())):
            if isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
                deps.add(node.module)
                deps.update(f"{node.module}.{a.name}" for a in node.names)
            elif isinstance(node, ast.Import):
                deps.update(a.name for a in node.names)
        graph[name] = {d for d in deps if d in mods and d != name}
    return graph


def collapse(graph: dict[str, set[str]], packages) -> dict[str, set[str]]:
    def node(n):
        return next((p for p in packages if n == p or n.startswith(p + ".")), n)

    out: dict[str, set[str]] = {}
    for n, ds in graph.items():
        out.setdefault(node(n), set()).update(node(d) for d in ds if node(d) != node(n))
    return out


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    found, state = [], {}

    def visit(u, stack):
        state[u] = 1
        stack.append(u)
        for v in sorted(graph.get(u, ())):
            if state.get(v) == 1:
                found.append(stack[stack.index(v):] + [v])
            elif not state.get(v):
                visit(v, stack)
        stack.pop()
        state[u] = 2

    for u in sorted(graph):
        if not state.get(u):
            visit(u, [])
    return found


def all_cycles() -> list[list[str]]:
    g = import_graph()
    subpackages = sorted({n for n in g if (ROOT / n.replace(".", "/") / "__init__.py").exists()} - {"mjx_finger"})
    return cycles(g) + cycles(collapse(g, subpackages))


def main() -> int:
    found = all_cycles()
    for c in found:
        print("import cycle: " + " -> ".join(c))
    if not found:
        print("no import cycles")
    return 1 if found else 0


if __name__ == "__main__":
    raise SystemExit(main())
