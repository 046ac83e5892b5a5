"""No import circle in the package (issue 12, acceptance 5): every module imports alone in
a fresh interpreter, and the graph of ``valvepetsc`` imports — at module level and inside
functions alike — has no cycle."""

import ast
import os
import subprocess
import sys
from pathlib import Path

import pytest

SRC = Path(__file__).parents[2] / "src"
MODULES = sorted(".".join(p.relative_to(SRC).with_suffix("").parts).removesuffix(".__init__")
                 for p in (SRC / "valvepetsc").rglob("*.py") if p.name != "__main__.py")


def imports(module: str) -> set[str]:
    """The valvepetsc modules ``module`` imports anywhere in its text."""
    path = SRC / Path(*module.split("."))
    path = path / "__init__.py" if path.is_dir() else path.with_suffix(".py")
    out = set()
    for n in ast.walk(ast.parse(path.read_text())):
        if isinstance(n, ast.ImportFrom) and n.module and n.module.startswith("valvepetsc"):
            for a in n.names:  # "from valvepetsc import io" names a module
                out.add(f"{n.module}.{a.name}" if f"{n.module}.{a.name}" in MODULES else n.module)
        elif isinstance(n, ast.Import):
            out |= {a.name for a in n.names if a.name.startswith("valvepetsc")}
    return out & set(MODULES)


def test_no_import_cycle():
    graph = {m: imports(m) - {m} for m in MODULES}
    state = {}

    def visit(m, path):
        state[m] = "open"
        for d in sorted(graph[m]):
            if state.get(d) == "open":
                cycle = path[path.index(d):] + [d]
                pytest.fail("import circle: " + " → ".join(cycle))
            if d not in state:
                visit(d, path + [d])
        state[m] = "done"

    for m in MODULES:
        if m not in state:
            visit(m, [m])


def test_every_module_imports_alone():
    code = "import importlib, sys\nfor m in sys.argv[1:]:\n    importlib.import_module(m)"
    env = {**os.environ, "PYTHONPATH": str(SRC)}
    failed = []
    for m in MODULES:  # one fresh interpreter per module
        p = subprocess.run([sys.executable, "-c", code, m], env=env, capture_output=True, text=True)
        if p.returncode:
            failed.append(f"{m}: {p.stderr.strip().splitlines()[-1]}")
    assert not failed, "\n".join(failed)
