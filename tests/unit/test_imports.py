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


#: a fresh interpreter that loads the third-party libraries once, then imports each module
#: given in a child forked from it (before MPI starts: the child's import starts it), and
#: prints the last line of each failure (its status: the number of failures)
FORKS = """import importlib, os, sys, traceback
import h5py, meshio, numba, numpy
failed = 0
for m in sys.argv[1:]:
    pid = os.fork()
    if pid == 0:
        try:
            importlib.import_module(m)
        except BaseException:
            print(f"{m}: " + traceback.format_exc().strip().splitlines()[-1], flush=True)
            os._exit(1)
        os._exit(0)
    failed += os.waitpid(pid, 0)[1] != 0
sys.exit(failed)
"""


def test_every_module_imports_alone():
    """Each module imports alone, in a child of an interpreter that has imported no
    valvepetsc module (the third-party libraries are loaded once, before the forks)."""
    env = {**os.environ, "PYTHONPATH": str(SRC)}
    p = subprocess.run([sys.executable, "-c", FORKS, *MODULES], env=env, capture_output=True, text=True,
                       timeout=600)
    assert p.returncode == 0 and not p.stdout, p.stdout + p.stderr


def test_a_module_that_does_not_import_is_named(tmp_path):
    (tmp_path / "broken.py").write_text("import valvepetsc.no_such_module\n")
    env = {**os.environ, "PYTHONPATH": f"{SRC}{os.pathsep}{tmp_path}"}
    p = subprocess.run([sys.executable, "-c", FORKS, "valvepetsc.io", "broken"], env=env, capture_output=True,
                       text=True, timeout=600)
    assert p.stdout == "broken: ModuleNotFoundError: No module named 'valvepetsc.no_such_module'\n", p
