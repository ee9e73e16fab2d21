"""The layout's import rules (DESIGN §2), read from the source with `ast`: a process package
(estimator, controller, sim_server) imports quickster_hil and lcmtypes, never another process
package; quickster_hil and lcmtypes import no process package. The CLI and the launcher reach a
process's `cli` module only by name (importlib), so that `quickster-hil sim` never loads pinocchio
and `controller` never mujoco."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PROCESSES = ("estimator", "controller", "sim_server")
PACKAGES = PROCESSES + ("quickster_hil", "lcmtypes")


def imports(source: str) -> list[tuple[int, str]]:
    """(line, module) of every absolute import in a module's source."""
    found = []
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            found += [(node.lineno, alias.name) for alias in node.names]
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            found.append((node.lineno, node.module))
    return found


def crossings(package: str, source: str) -> list[str]:
    """The imports of a module of `package` that break the rules, as 'line: module'."""
    allowed_process = package if package in PROCESSES else None
    return [f"{line}: {module}" for line, module in imports(source)
            if module.split(".")[0] in PROCESSES and module.split(".")[0] != allowed_process]


@pytest.mark.parametrize("package", PACKAGES)
def test_no_import_crosses_a_process_boundary(package):
    bad = {str(path.relative_to(ROOT)): found for path in sorted((ROOT / package).rglob("*.py"))
           if (found := crossings(package, path.read_text()))}
    assert bad == {}


@pytest.mark.parametrize("package, source, expected", [
    ("controller", "import estimator.core\n", ["1: estimator.core"]),
    ("sim_server", "x = 1\nfrom controller.safety import SafetyState\n", ["2: controller.safety"]),
    ("quickster_hil", "def f():\n    from estimator.evaluation import Track\n", ["2: estimator.evaluation"]),
    ("controller", "from controller import alip\nimport quickster_hil.bus\nimport lcmtypes\n", []),
])
def test_the_check_finds_a_planted_cross_import(package, source, expected):
    assert crossings(package, source) == expected
