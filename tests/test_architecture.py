"""The house rules of ARCHITECTURE.md, checked on the source: which layer may import which, that
every module is on the map, no module name twice, and size."""

from __future__ import annotations

import ast
import re
from collections import Counter
from pathlib import Path

import pytest

from pipeline.util.paths import REPO_ROOT

PIPELINE = REPO_ROOT / "pipeline"
STAGE_MODULES = ("ingest", "difficulty", "generate", "replay", "export")
MAX_MODULE_LINES = 300
MAX_STAGE_LINES = 150  #: thin: a stage reads, calls one library function per step, writes
MAX_FUNCTION_LINES = 60
LIBRARY = {"util", "sim", "qd", "objects", "core", "seeding", "validation", "card", "formats",
           "env", "study"}
#: The layers of ARCHITECTURE.md, bottom up: the packages each one may import (besides itself).
MAY_IMPORT = {
    "util": set(),
    "sim": {"util"},
    "qd": {"sim", "util"},
    "objects": {"sim", "util"},
    "core": {"objects", "qd", "sim", "util"},
    "seeding": {"core", "objects", "qd", "sim", "util"},
    "validation": {"core", "objects", "qd", "sim", "util"},
    "card": {"core", "qd", "sim", "util", "validation"},
    "formats": {"card", "core", "objects", "sim", "util", "validation"},
    "env": {"card", "core", "formats", "objects", "sim", "util", "validation"},
    "study": {"card", "core", "qd", "sim", "util"},
    "stages": LIBRARY - {"env", "study"},
    "cli": LIBRARY | {"stages"},
}
#: What the search knows of the simulation: the robot's description and evaluation results.
SIM_SEEN_BY_QD = {"pipeline.sim.robot_config", "pipeline.sim.evaluation"}


def _modules(folder: Path) -> list[Path]:
    return sorted(p for p in folder.rglob("*.py") if "__pycache__" not in p.parts)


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


def _package(path: Path) -> str:
    return path.relative_to(PIPELINE).parts[0]


def test_pipeline_has_no_loose_modules_and_every_package_is_a_layer():
    loose = {p.name for p in PIPELINE.glob("*.py")} - {"__init__.py", "__main__.py"}
    assert loose == set()
    packages = {p.name for p in PIPELINE.iterdir() if (p / "__init__.py").exists()}
    assert packages == set(MAY_IMPORT)


@pytest.mark.parametrize("package", sorted(MAY_IMPORT))
def test_a_layer_imports_only_the_layers_below_it(package):
    allowed = MAY_IMPORT[package] | {package}
    offenders = {}
    for path in _modules(PIPELINE / package):
        bad = sorted(i for i in _imports(path) if i.startswith("pipeline.")
                     and (PIPELINE / i.split(".")[1]).is_dir() and i.split(".")[1] not in allowed)
        if bad:
            offenders[_name(path)] = bad
    assert offenders == {}


def test_the_search_knows_the_simulation_only_through_results_and_the_robot_description():
    seen = {i for p in _modules(PIPELINE / "qd") for i in _imports(p)
            if i.startswith("pipeline.sim")}
    assert {i for i in seen if not any(i == s or i.startswith(s + ".")
                                       for s in SIM_SEEN_BY_QD)} == set()


@pytest.mark.parametrize("stage", STAGE_MODULES)
def test_no_stage_imports_another(stage):
    others = {f"pipeline.stages.{s}" for s in STAGE_MODULES if s != stage}
    imported = _imports(PIPELINE / "stages" / f"{stage}.py")
    assert not {i for i in imported if any(i == o or i.startswith(o + ".") for o in others)}


def test_no_module_name_is_used_twice():
    names = Counter(p.stem for p in _modules(PIPELINE) if p.stem not in ("__init__",
                                                                          "__main__"))
    assert {name: n for name, n in names.items() if n > 1} == {}


def test_architecture_md_names_every_module():
    text = (REPO_ROOT / "ARCHITECTURE.md").read_text()
    listed = set(re.findall(r"[\w/]+\.py|[\w]+", text))
    missing = [_name(p) for p in _modules(PIPELINE)
               if p.stem not in ("__init__", "__main__") and p.stem not in listed]
    assert missing == []


def test_no_module_is_longer_than_the_limit():
    lengths = {_name(p): len(p.read_text().splitlines()) for p in _modules(PIPELINE)}
    assert {k: n for k, n in lengths.items() if n > MAX_MODULE_LINES} == {}


def test_stages_are_thin():
    lengths = {p.name: len(p.read_text().splitlines()) for p in _modules(PIPELINE / "stages")}
    assert {k: n for k, n in lengths.items() if n > MAX_STAGE_LINES} == {}


@pytest.mark.parametrize("package", sorted(MAY_IMPORT))
def test_no_function_is_longer_than_the_limit(package):
    long = {}
    for path in _modules(PIPELINE / package):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef):
                lines = node.end_lineno - node.lineno + 1
                if lines > MAX_FUNCTION_LINES:
                    long[f"{_name(path)}.{node.name}"] = lines
    assert long == {}
