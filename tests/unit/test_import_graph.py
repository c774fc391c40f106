"""DESIGN §1's dependency lines: a node package imports hybridpos's contract and base modules and its own
modules, never another node package nor a hybridpos tool; the running compensator imports no G-code parser."""

import ast
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
NODE_PACKAGES = ("sim_node", "trajectory_node", "compensator_node", "scanner_node")
# hybridpos modules a node package may import: the contract and what every node shares (DESIGN §1), the
# contract's messages as objects (rosio) and as serialized CDR (rawio on cdrwrite and cdrread) included
HYBRIDPOS_BASE = {"hybridpos", "hybridpos.contract", "hybridpos.config", "hybridpos.errors", "hybridpos.pva",
                  "hybridpos.lockstep", "hybridpos.nodebase", "hybridpos.rosio", "hybridpos.geometry",
                  "hybridpos.diagnostics", "hybridpos.recording", "hybridpos.rawio", "hybridpos.cdrwrite",
                  "hybridpos.cdrread"}


def _imports(path: Path) -> list[tuple[int, str]]:
    """(line, module) of every import in a file, function-level ones included (`from a import b` gives a.b
    when b is a module of a, else a)."""
    out = []
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            out += [(node.lineno, alias.name) for alias in node.names]
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            out += [(node.lineno, f"{node.module}.{alias.name}") for alias in node.names]
    return out


def _crossed(package: str) -> list[str]:
    problems = []
    for path in sorted((ROOT / package).glob("*.py")):
        for line, module in _imports(path):
            top = module.split(".")[0]
            if top in NODE_PACKAGES and top != package:
                problems.append(f"{path.relative_to(ROOT)}:{line}: imports {module} (another node package)")
            if top == "hybridpos" and ".".join(module.split(".")[:2]) not in HYBRIDPOS_BASE:
                problems.append(f"{path.relative_to(ROOT)}:{line}: imports {module} (a hybridpos tool)")
    return problems


@pytest.mark.parametrize("package", NODE_PACKAGES)
def test_a_node_package_imports_no_other_node_package_and_no_hybridpos_tool(package: str) -> None:
    assert _crossed(package) == []


def test_the_walk_finds_a_crossed_line(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    fake = tmp_path / "scanner_node"
    fake.mkdir()
    (fake / "tool.py").write_text("def f():\n    from compensator_node.registry import make_strategy\n"
                                  "    from hybridpos.engine import run\n")
    monkeypatch.setattr(sys.modules[__name__], "ROOT", tmp_path)
    assert _crossed("scanner_node") == [
        "scanner_node/tool.py:2: imports compensator_node.registry.make_strategy (another node package)",
        "scanner_node/tool.py:3: imports hybridpos.engine.run (a hybridpos tool)"]


@pytest.mark.parametrize("node", NODE_PACKAGES)
def test_a_running_node_loads_no_other_node_package(node: str) -> None:
    code = (f"import sys, {node}.node\n"
            "print(' '.join(sorted(m for m in sys.modules if m.split('.')[0] in "
            f"{NODE_PACKAGES!r} + ('hybridpos',))))")
    loaded = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.split()
    foreign = [m for m in loaded if m.split(".")[0] in NODE_PACKAGES and m.split(".")[0] != node]
    tools = [m for m in loaded if m.startswith("hybridpos.") and ".".join(m.split(".")[:2]) not in HYBRIDPOS_BASE]
    assert foreign == [] and tools == []
    if node == "compensator_node":
        assert not [m for m in loaded if "gcode" in m or "planner" in m]
