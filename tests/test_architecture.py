"""The import graph points one way, read from the modules' own imports (lazy ones included).

The CLI imports everything and nothing imports it; verify builds on mpc, cases and models; mpc on
cases and models; cases on models; no two files import each other, directly or in a circle.
"""

from __future__ import annotations

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
PACKAGES = ("models", "cases", "mpc", "verify")
ALLOWED = {
    "models": {"models"},
    "cases": {"models", "cases"},
    "mpc": {"models", "cases", "mpc"},
    "verify": {"models", "cases", "mpc", "verify"},
}


def _modules() -> dict[str, Path]:
    found = {}
    for package in PACKAGES:
        for path in sorted((ROOT / package).rglob("*.py")):
            parts = list(path.relative_to(ROOT).with_suffix("").parts)
            if parts[-1] == "__init__":
                parts = parts[:-1]
            found[".".join(parts)] = path
    return found


def _imports(path: Path, name: str, modules: dict[str, Path]) -> set[str]:
    """The project modules ``name`` imports: ``from a.b import c`` names a.b.c if c is a module."""
    tree = ast.parse(path.read_text(), str(path))
    is_package = path.name == "__init__.py"
    out: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out |= {alias.name for alias in node.names}
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                anchor = name.split(".") if is_package else name.split(".")[:-1]
                anchor = anchor[: len(anchor) - (node.level - 1)]
                base = ".".join([*anchor, base] if base else anchor)
            for alias in node.names:
                sub = f"{base}.{alias.name}"
                out.add(sub if sub in modules else base)
    return {m for m in out if m in modules and m != name}


def _graph() -> dict[str, set[str]]:
    modules = _modules()
    return {name: _imports(path, name, modules) for name, path in modules.items()}


def test_packages_import_only_what_they_build_on() -> None:
    wrong = [f"{a} imports {b}" for a, deps in _graph().items() for b in deps
             if b.split(".")[0] not in ALLOWED[a.split(".")[0]]]
    assert not wrong, wrong


def _is_cli(name: str) -> bool:
    return name == "verify.cli" or name.startswith("verify.cli.")


def test_nothing_imports_the_cli() -> None:
    wrong = [f"{a} imports {b}" for a, deps in _graph().items() for b in deps
             if _is_cli(b) and not _is_cli(a)]
    assert not wrong, wrong


def test_no_import_circles() -> None:
    graph = _graph()
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    circles: list[list[str]] = []

    def visit(v: str) -> None:  # Tarjan's strongly connected components
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in graph[v]:
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                circles.append(sorted(component))

    for v in graph:
        if v not in index:
            visit(v)
    assert not circles, circles


def test_the_graph_reader_sees_lazy_and_relative_imports(tmp_path: Path) -> None:
    pkg = tmp_path / "p"
    pkg.mkdir()
    (pkg / "__init__.py").write_text("")
    (pkg / "a.py").write_text("def f():\n    from p import b\n    from .c import x\n")
    modules = {"p": pkg / "__init__.py", "p.a": pkg / "a.py", "p.b": pkg / "b.py",
               "p.c": pkg / "c.py"}
    assert _imports(pkg / "a.py", "p.a", modules) == {"p.b", "p.c"}


def test_no_merge_conflict_markers_are_committed() -> None:
    """A conflict left by a merge once reached the changelog; text files are checked whole."""
    root = Path(__file__).resolve().parent.parent
    markers = ("<<<<<<< ", ">>>>>>> ")
    found = []
    for path in sorted(root.rglob("*")):
        rel = path.relative_to(root)
        if (any(p.startswith(".") or p in {"results", "build", "__pycache__"} for p in rel.parts)
                or not path.is_file() or path.suffix not in {".py", ".md", ".toml", ".txt",
                                                            ".in", ".cfg", ".json"}):
            continue
        for n, line in enumerate(path.read_text(errors="replace").splitlines(), 1):
            if line.startswith(markers) or line == "=======":
                found.append(f"{rel}:{n}")
    assert not found, found
