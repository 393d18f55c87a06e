"""The house rules of ARCHITECTURE.md, checked on the source: who may import whom, and size."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

from pipeline.paths import REPO_ROOT

STAGE_MODULES = ("ingest", "difficulty", "generate", "replay", "export")
MAX_MODULE_LINES = 300
MAX_FUNCTION_LINES = 60


def _modules(package: str) -> list[Path]:
    return sorted((REPO_ROOT / package).rglob("*.py"))


def _imports(path: Path) -> set[str]:
    names = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            names |= {alias.name for alias in node.names}
        elif isinstance(node, ast.ImportFrom) and node.module and not node.level:
            names.add(node.module)
            names |= {f"{node.module}.{alias.name}" for alias in node.names}
    return names


def _name(path: Path) -> str:
    return ".".join(path.relative_to(REPO_ROOT).with_suffix("").parts)


def test_the_library_never_imports_the_stages_except_the_command_line_entry():
    offenders = {_name(p): sorted(i for i in _imports(p) if i.split(".")[0] == "stages")
                 for p in _modules("pipeline") if "cli" not in p.relative_to(REPO_ROOT).parts}
    assert {k: v for k, v in offenders.items() if v} == {}


@pytest.mark.parametrize("stage", STAGE_MODULES)
def test_no_stage_imports_another(stage):
    others = {f"stages.{s}" for s in STAGE_MODULES if s != stage}
    imported = _imports(REPO_ROOT / "stages" / f"{stage}.py")
    assert not {i for i in imported if any(i == o or i.startswith(o + ".") for o in others)}


def test_no_module_is_longer_than_the_limit():
    lengths = {_name(p): len(p.read_text().splitlines())
               for package in ("pipeline", "stages") for p in _modules(package)}
    assert {k: n for k, n in lengths.items() if n > MAX_MODULE_LINES} == {}


@pytest.mark.parametrize("package", ["pipeline/sim", "pipeline/qd"])
def test_no_function_of_the_simulation_or_search_is_longer_than_the_limit(package):
    long = {}
    for path in _modules(package):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef):
                lines = node.end_lineno - node.lineno + 1
                if lines > MAX_FUNCTION_LINES:
                    long[f"{_name(path)}.{node.name}"] = lines
    assert long == {}
