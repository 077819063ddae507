"""One layer per concept: imports follow the flow robots <- scenes <- shields <- baselines <- benchmark.

Every module of the five packages is parsed with `ast` (nothing is imported). A module of layer L
may import only packages of layers <= L (so `robots` imports none of the other four), nothing
imports `tests`, and no module reaches into another of our modules' private names, neither by
`from pkg.mod import _name` nor by `mod._name` on a module it imported.
"""

from __future__ import annotations

import ast
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
FLOW = ("robots", "scenes", "shields", "baselines", "benchmark")
LAYER = {pkg: i for i, pkg in enumerate(FLOW)}
FORBIDDEN = ("tests",)
FLOW_TEXT = " <- ".join(FLOW)


@dataclass(frozen=True)
class Module:
    name: str  # dotted, e.g. "shields.kinematic.kernels"
    path: Path
    is_package: bool  # an __init__.py

    @property
    def package(self) -> str:
        return self.name if self.is_package else self.name.rpartition(".")[0]


def walk_modules(root: Path = ROOT) -> list[Module]:
    modules = []
    for pkg in FLOW:
        for path in sorted((root / pkg).rglob("*.py")):
            rel = path.relative_to(root)
            if "__pycache__" in rel.parts:
                continue
            parts = list(rel.with_suffix("").parts)
            is_package = parts[-1] == "__init__"
            if is_package:
                parts.pop()
            modules.append(Module(".".join(parts), path, is_package))
    return modules


def _private(name: str) -> bool:
    return name.startswith("_") and not (name.startswith("__") and name.endswith("__")) and name != "_"


def _ours(name: str) -> bool:
    return name.split(".")[0] in LAYER or name.split(".")[0] in FORBIDDEN


def _resolve(module: Module, level: int, target: str | None) -> str:
    """Absolute name of `from <level dots><target> import ...` in `module`."""
    if level == 0:
        return target or ""
    base = module.package.split(".") if module.package else []
    if level - 1 > len(base):
        return "." * level + (target or "")  # beyond the top level: left as written, reported as ours
    base = base[: len(base) - (level - 1)]
    return ".".join(base + ([target] if target else []))


def check_source(source: str, module: Module, known_modules: set[str], shown: str | None = None) -> list[str]:
    """Violations of the flow in one module's source, as `file:line ...` lines."""
    shown = shown or str(module.path)
    top = module.name.split(".")[0]
    layer = LAYER[top]
    problems: list[str] = []
    tree = ast.parse(source, filename=shown)

    def check_target(node: ast.AST, target: str) -> None:
        first = target.split(".")[0]
        where = f"{shown}:{node.lineno}"
        if first in FORBIDDEN:
            problems.append(f"{where} imports {target} (test code) against the flow: nothing imports {first}")
        elif first in LAYER and LAYER[first] > layer:
            problems.append(
                f"{where} imports {target} (layer {LAYER[first]}, {first}) against the flow: "
                f"{module.name} is layer {layer} ({top}); {FLOW_TEXT}")
        elif target.startswith("."):
            problems.append(f"{where} imports {target}: a relative import beyond the top-level package")

    # names bound to one of our modules by `import a.b`, `import a.b as n`, `from a import b`
    bound: dict[str, str] = {}
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for alias in node.names:
                check_target(node, alias.name)
                if _ours(alias.name):
                    if alias.asname:
                        bound[alias.asname] = alias.name
                    else:
                        bound[alias.name.split(".")[0]] = alias.name.split(".")[0]
        elif isinstance(node, ast.ImportFrom):
            source_mod = _resolve(module, node.level, node.module)
            check_target(node, source_mod)
            if not _ours(source_mod):
                continue
            for alias in node.names:
                if alias.name == "*":
                    continue
                full = f"{source_mod}.{alias.name}"
                if full in known_modules:
                    check_target(node, full)
                    bound[alias.asname or alias.name] = full
                elif _private(alias.name) and source_mod != module.name:
                    problems.append(
                        f"{shown}:{node.lineno} imports private name {alias.name} from {source_mod}: "
                        f"a private name of another module")

    for node in ast.walk(tree):
        if not isinstance(node, ast.Attribute):
            continue
        chain = []
        base = node
        while isinstance(base, ast.Attribute):
            chain.append(base.attr)
            base = base.value
        if not isinstance(base, ast.Name) or base.id not in bound:
            continue
        chain.reverse()
        # ast.walk visits every prefix of a chain on its own: report where the private name ends it.
        target = bound[base.id]
        for i, attr in enumerate(chain):
            if f"{target}.{attr}" in known_modules:
                target = f"{target}.{attr}"
                continue
            if _private(attr) and target != module.name and i == len(chain) - 1:
                problems.append(
                    f"{shown}:{node.lineno} uses private name {target}.{attr}: "
                    f"a private name of another module")
            break
    return sorted(set(problems), key=lambda p: (p.split(":")[0], int(p.split(":")[1].split()[0]), p))


def layout_violations(root: Path = ROOT) -> tuple[list[Module], list[str]]:
    modules = walk_modules(root)
    known = {m.name for m in modules}
    problems: list[str] = []
    for m in modules:
        shown = str(m.path.relative_to(root))
        try:
            problems += check_source(m.path.read_text(encoding="utf-8"), m, known, shown)
        except SyntaxError as exc:
            problems.append(f"{shown}:{exc.lineno} does not parse: {exc.msg}")
    return modules, problems


def test_walk_finds_the_modules():
    modules = walk_modules()
    assert len(modules) > 30, f"the walk found only {len(modules)} modules under {ROOT}: {modules}"
    assert {m.name.split(".")[0] for m in modules} == set(FLOW)


def test_checker_reports_synthetic_violations():
    source = '''
import numpy as np
import robots.spec
from robots import spec
from . import kinematics
from .kinematics import forward
from .. import robots as r2
import shields.braking
import tests.kinematic_cases
from scenes.distance import _private_helper, public
from scenes.synthetic import _mine
import scenes.kinematics as kin
import scenes
def f():
    from benchmark.runner import run
    from ..baselines import qp
    kin._hidden()
    scenes.distance._buf
    scenes.distance.public
    kin.__name__
'''
    module = Module("scenes.synthetic", Path("scenes/synthetic.py"), False)
    known = {"robots", "robots.spec", "scenes", "scenes.kinematics", "scenes.distance", "scenes.synthetic",
             "shields", "shields.braking", "baselines", "baselines.qp", "benchmark", "benchmark.runner"}
    problems = check_source(source, module, known, "scenes/synthetic.py")
    text = "\n".join(problems)

    def reported(line: int, what: str) -> bool:
        return any(p.startswith(f"scenes/synthetic.py:{line} ") and what in p for p in problems)

    expected = [
        (8, "imports shields.braking (layer 2, shields) against the flow"),
        (9, "imports tests.kinematic_cases"),
        (10, "private name _private_helper from scenes.distance"),
        (15, "imports benchmark.runner (layer 4, benchmark) against the flow"),
        (16, "imports baselines (layer 3, baselines) against the flow"),
        (17, "private name scenes.kinematics._hidden"),
        (18, "private name scenes.distance._buf"),
    ]
    for line, what in expected:
        assert reported(line, what), f"line {line} ({what!r}) not reported; reported:\n{text}"
    assert len(problems) == len(expected) + 1, f"unexpected reports:\n{text}"  # + baselines.qp on line 16
    assert reported(16, "imports baselines.qp (layer 3"), text
    # robots imports none of the other four
    low = check_source("from scenes import scene\n", Module("robots.spec", Path("robots/spec.py"), False),
                       known, "robots/spec.py")
    assert low and "(layer 1, scenes) against the flow" in low[0], low


def test_imports_follow_the_flow():
    modules, problems = layout_violations()
    assert len(modules) > 30, f"the walk found only {len(modules)} modules"
    assert not problems, (
        f"{len(problems)} import(s) against the flow {FLOW_TEXT} (or into private names):\n"
        + "\n".join(problems))
