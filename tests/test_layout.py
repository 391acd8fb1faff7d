"""The shape of the code: imports point down only (no circle, lazy imports inside functions included), the
algorithm modules import no harness or speed code, and no module grows past its size."""
from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PLAIN = ["prcg_minimal/ppo.py", "prcg_minimal/plain_ppo.py", "prcg_minimal/lanes.py", "prcg_minimal/rcg.py",
         "prcg_minimal/swap.py", "prcg_minimal/workers.py", "prcg_minimal/baselines.py",
         "prcg_minimal/evaluate.py", "prcg_minimal/ddpg_ai.py", "prcg_minimal/gap_toy.py", "envs/kuka_envs.py",
         "envs/point_env.py", "envs/start_state.py", "envs/pointmaze.py"]


def module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def modules() -> dict:
    return {module_name(p): p for d in ("prcg_minimal", "envs") for p in sorted((ROOT / d).rglob("*.py"))}


def project_imports(path: Path, known: set) -> set:
    """Every project module `path` imports, at the top or inside a function, including the modules that
    `from package import name` names when name is itself a module."""
    out = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            out |= {a.name for a in node.names if a.name in known}
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            if node.module in known:
                out.add(node.module)
            out |= {f"{node.module}.{a.name}" for a in node.names if f"{node.module}.{a.name}" in known}
    return out


def graph() -> dict:
    mods = modules()
    known = set(mods)
    g = {m: project_imports(p, known) - {m} for m, p in mods.items()}
    # a package's __init__ runs before its submodules: importing prcg_minimal.experiments.runs imports the package
    for m in list(g):
        parent = m.rpartition(".")[0]
        if parent in g and parent != "prcg_minimal":
            g[m] = g[m] | {parent}
    return g


def find_cycle(g: dict) -> list | None:
    state, stack = {}, []

    def visit(n):
        state[n] = 1
        stack.append(n)
        for m in sorted(g.get(n, ())):
            if state.get(m) == 1:
                return stack[stack.index(m):] + [m]
            if m not in state and (c := visit(m)):
                return c
        stack.pop()
        state[n] = 2
        return None

    for n in sorted(g):
        if n not in state and (c := visit(n)):
            return c
    return None


def test_there_is_no_import_circle():
    cycle = find_cycle(graph())
    assert cycle is None, " -> ".join(cycle)


def test_the_circle_finder_finds_a_circle_hidden_in_a_function(tmp_path):
    a = tmp_path / "a.py"
    a.write_text("import b\n")
    b = tmp_path / "b.py"
    b.write_text("def f():\n    import a\n")
    g = {"a": project_imports(a, {"a", "b"}), "b": project_imports(b, {"a", "b"})}
    assert find_cycle(g) == ["a", "b", "a"]


@pytest.mark.parametrize("path", PLAIN)
def test_algorithm_modules_import_no_harness_or_speed_code(path):
    deps = project_imports(ROOT / path, set(modules()))
    bad = sorted(d for d in deps if d.startswith("prcg_minimal.experiments"))
    assert not bad, f"{path} imports {bad}"


# Every module stays within 450 lines but two files a user copies alone: ppo.py (the networks, the rollout storage,
# GAE and the update of m models in one batched pass, under 500 lines) and kuka_envs.py (the arm and its three tasks).
STANDALONE_LIMITS = {"prcg_minimal/ppo.py": 499, "envs/kuka_envs.py": 850}
# The core a reader studies first reads like its anchors: lines of at most 100 characters.
CORE = ["prcg_minimal/ppo.py", "prcg_minimal/plain_ppo.py", "prcg_minimal/lanes.py", "prcg_minimal/rcg.py",
        "prcg_minimal/swap.py"]


@pytest.mark.parametrize("path", CORE)
def test_core_lines_are_at_most_100_characters(path):
    long = [n for n, line in enumerate((ROOT / path).read_text().splitlines(), 1) if len(line) > 100]
    assert not long, f"{path}: lines {long[:10]} are longer than 100 characters ({len(long)} in all)"


def test_module_sizes():
    sizes = {str(p.relative_to(ROOT)): len(p.read_text().splitlines()) for p in modules().values()}
    over = {k: v for k, v in sizes.items() if v > STANDALONE_LIMITS.get(k, 450)}
    assert not over, over


def test_the_packages_pyproject_installs_are_the_packages_on_disk():
    """`pip install -e .` (what `make venv` runs on a clean clone) fails on a listed package that is gone,
    and a package on disk that is not listed is left out of a non-editable install."""
    import tomllib

    listed = set(tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]["packages"])
    # a folder of modules is a package whether or not it has an __init__.py (experiments/ has none)
    on_disk = {".".join(p.parent.relative_to(ROOT).parts) for d in ("prcg_minimal", "envs")
               for p in (ROOT / d).rglob("*.py") if "__pycache__" not in p.parts}
    assert listed == on_disk
