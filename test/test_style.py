"""The code keeps the style ruff.toml sets (pyflakes and pycodestyle): the check a reviewer would run."""
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def test_ruff_finds_nothing():
    pytest.importorskip("ruff", reason="ruff comes with the test extra (pip install -e '.[test]')")
    out = subprocess.run([sys.executable, "-m", "ruff", "check", "--output-format", "concise", str(ROOT)],
                         capture_output=True, text=True, cwd=ROOT)
    assert out.returncode == 0, out.stdout[-4000:] + out.stderr[-2000:]


def _nao_cpg_names(tree):
    """(line, module, attribute) for every name a script takes from nao_cpg: ``from nao_cpg.x import y``
    gives (x, y) and, where ``import nao_cpg.x as m`` or ``from nao_cpg import x as m`` binds a module,
    each ``m.attr`` gives (x, attr)."""
    import ast
    modules = {}
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and (node.module or "").startswith("nao_cpg"):
            for alias in node.names:
                yield node.lineno, node.module, alias.name
                modules[alias.asname or alias.name] = f"{node.module}.{alias.name}"
        elif isinstance(node, ast.Import):
            for alias in node.names:
                if alias.name.startswith("nao_cpg.") and alias.asname:
                    modules[alias.asname] = alias.name
    for node in ast.walk(tree):
        if isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name) and node.value.id in modules:
            yield node.lineno, modules[node.value.id], node.attr


@pytest.mark.parametrize("script", sorted(p.name for p in (ROOT / "bench").glob("*.py")))
def test_benchmarks_name_only_what_the_package_has(script):
    """The benchmarks run by hand, not in the suite: every nao_cpg name they use must still exist
    (a rename once left bench_sim's ROS mode calling a function that had moved)."""
    import ast
    import importlib
    path = ROOT / "bench" / script
    missing = []
    def resolve(dotted: str):
        """The module ``dotted``, or the object its last part names in the module before it."""
        try:
            return importlib.import_module(dotted)
        except ImportError:
            parent, _, name = dotted.rpartition(".")
            return getattr(importlib.import_module(parent), name)

    for line, module, attr in _nao_cpg_names(ast.parse(path.read_text())):
        try:
            found = resolve(module)
        except (ImportError, AttributeError) as e:
            missing.append(f"{script}:{line}: {module} ({e})")
            continue
        if not hasattr(found, attr):
            try:
                importlib.import_module(f"{module}.{attr}")
            except ImportError:
                missing.append(f"{script}:{line}: {module}.{attr}")
    assert not missing, "\n".join(missing)
