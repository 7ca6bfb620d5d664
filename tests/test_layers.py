"""The package's layers: one direction of imports, no import hidden in a function to dodge
a cycle, modules a newcomer can read, and a README table that matches the tree."""

from __future__ import annotations

import ast
import re
import shutil
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
PACKAGE = ROOT / "mpc_casadi"
LINT_IMPORTS = Path(sys.executable).with_name("lint-imports")

#: Imports inside functions that are allowed: optional extras and plotting backends, each
#: with its reason in a comment at the import.
LATE_IMPORTS = {
    ("cli.py", ".report.avoidance_plots"),  # matplotlib only for --animate
    ("report/output.py", ".plots"),  # matplotlib only when plots are wanted
    ("bench/horizon.py", ".peers"),  # the optional 'peers' extra
    ("sim/pedestrians/orca.py", "rvo2"),  # the optional 'crowds' extra
    ("sim/pedestrians/social_force.py", "pysocialforce"),  # the optional 'crowds' extra
    ("campaign/command.py", ".runner"),  # Dask: the optional 'crowds' extra
    ("ros/command.py", "rclpy"),  # the optional 'ros' extra
    ("ros/command.py", "rclpy.executors"),  # the optional 'ros' extra
    ("ros/command.py", "rclpy.signals"),  # the optional 'ros' extra
    ("ros/command.py", "."),  # the nodes, which import the 'ros' extra's messages
}


def _lint(root: Path) -> subprocess.CompletedProcess:
    return subprocess.run([str(LINT_IMPORTS), "--no-cache"], cwd=root, capture_output=True,
                          text=True, env={"PYTHONPATH": str(root), "PATH": "/usr/bin:/bin"})


def test_layer_contract_holds_and_catches_an_upward_import(tmp_path):
    ok = _lint(ROOT)
    assert ok.returncode == 0 and "1 kept, 0 broken" in ok.stdout
    copy = tmp_path / "repo"
    for package in ("mpc_casadi", "benchmarks"):
        shutil.copytree(ROOT / package, copy / package,
                        ignore=shutil.ignore_patterns("__pycache__"))
    shutil.copy(ROOT / "pyproject.toml", copy)
    model = copy / "mpc_casadi" / "base" / "model.py"
    model.write_text(model.read_text() + "\nfrom ..sim import config  # noqa\n")
    cli = copy / "mpc_casadi" / "cli.py"  # the package never imports a developer benchmark
    cli.write_text(cli.read_text() + "\nfrom benchmarks import anchor_c  # noqa\n")
    broken = _lint(copy)
    assert broken.returncode == 1
    assert "mpc_casadi.base.model -> mpc_casadi.sim.config" in broken.stdout
    assert "mpc_casadi.cli -> benchmarks.anchor_c" in broken.stdout


def _late_imports() -> set[tuple[str, str]]:
    found = set()
    for path in PACKAGE.rglob("*.py"):
        tree = ast.parse(path.read_text())
        for fn in ast.walk(tree):
            if not isinstance(fn, ast.FunctionDef | ast.AsyncFunctionDef):
                continue
            for node in ast.walk(fn):
                if isinstance(node, ast.ImportFrom):
                    found.add((str(path.relative_to(PACKAGE)),
                               "." * node.level + (node.module or "")))
                elif isinstance(node, ast.Import):
                    found.update((str(path.relative_to(PACKAGE)), a.name) for a in node.names)
    return found


def test_no_import_inside_a_function_but_optional_extras_and_plotting():
    assert _late_imports() == LATE_IMPORTS


def test_every_allowed_late_import_says_why():
    for rel, module in LATE_IMPORTS:
        lines = (PACKAGE / rel).read_text().splitlines()
        at = next(i for i, ln in enumerate(lines) if re.search(
            rf"^\s+(from {re.escape(module)} import|import {re.escape(module)}\b)", ln))
        context = " ".join(lines[max(at - 2, 0):at + 1])
        assert "#" in context, f"{rel}: the import of {module} needs a comment saying why"


def test_no_module_is_a_god_module():
    sizes = {str(p.relative_to(PACKAGE)): len(p.read_text().splitlines())
             for p in PACKAGE.rglob("*.py")}
    assert max(sizes.values()) <= 400, sorted(sizes.items(), key=lambda kv: -kv[1])[:3]


def _layout_rows() -> list[tuple[str, str]]:
    """(first cell, the rest) of each row of the README's layout table."""
    text = (ROOT / "README.md").read_text()
    table = text[text.index("## Layout"):]
    table = table[:table.index("\n\n", table.index("|"))]
    return [(m.group(1), ln[m.end():]) for ln in table.splitlines()
            if (m := re.match(r"\| `([^`]+)` \|", ln))]


def test_readme_layout_table_matches_the_tree():
    first = {name for name, _ in _layout_rows()}
    tree = {p.name + "/" for p in PACKAGE.iterdir() if (p / "__init__.py").is_file()}
    tree |= {p.name for p in PACKAGE.glob("*.py") if p.name not in ("__init__.py",
                                                                    "__main__.py")}
    assert first == tree


def test_readme_layout_table_names_every_module():
    """Each module file of the package, by its path in its layer's row (``world.py`` in
    ``sim/``'s, ``pedestrians/orca.py`` there too), and no module that is not there."""
    named = set()
    for name, rest in _layout_rows():
        named.add(name)
        if name.endswith("/"):
            named |= {name + m for m in re.findall(r"`((?:\w+/)*\w+\.py)`", rest)}
        else:
            named |= set(re.findall(r"`(\w+\.py)`", rest))
    modules = {str(p.relative_to(PACKAGE)) for p in PACKAGE.rglob("*.py")
               if p.name != "__init__.py"}
    assert modules - named == set(), "modules the README's layout table does not name"
    assert {n for n in named if n.endswith(".py")} - modules == set(), "named, not there"


def test_package_docstring_draws_every_layer_and_the_c_path():
    doc = (PACKAGE / "__init__.py").read_text()
    for layer in ("cli", "ros", "reproduce", "bench", "campaign", "report", "sim", "control",
                  "codegen", "solvers", "anchor", "perception", "problem", "base"):
        assert re.search(rf"\b{layer}\b", doc), layer
    # the compiled step too: generate -> build -> load -> CController
    path = [doc.index(f"--{stage}-->") for stage in ("codegen.generate", "codegen.build",
                                                      "codegen.load")]
    assert path == sorted(path) and doc.index("CController") > path[-1]


def test_docstrings_point_only_at_what_the_repository_holds():
    pattern = re.compile(r"(issue|Issue) \d+|SPEC (section|part)|\.\./shared")
    hits = [f"{p.relative_to(ROOT)}:{i + 1}" for p in [*PACKAGE.rglob("*.py"),
                                                        *(ROOT / "docs").glob("*.md")]
            for i, ln in enumerate(p.read_text().splitlines()) if pattern.search(ln)]
    assert hits == []


def test_test_modules_share_helpers_through_support_only():
    """No test module imports another, or conftest: what they share is in support.py."""
    tests = Path(__file__).resolve().parent
    local = {p.stem for p in tests.glob("*.py")} - {"support"}
    hits = []
    for path in tests.glob("*.py"):
        for node in ast.walk(ast.parse(path.read_text())):
            names = ([a.name for a in node.names] if isinstance(node, ast.Import) else
                     [node.module or ""] if isinstance(node, ast.ImportFrom) else [])
            hits += [f"{path.name}: {n}" for n in names
                     if n.split(".")[0] in local or n.startswith("tests.")]
    assert hits == []
