"""JupyterLab in the venv: `make lab` starts it, and the kernel every notebook names runs the venv's python.

The commands run from the bin folder of the interpreter that runs pytest (the venv's under `make test`), so a
jupyter found elsewhere on PATH cannot stand in for the venv's.
"""
from __future__ import annotations

import importlib.metadata
import importlib.util
import json
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest
from conftest import ROOT

BIN = Path(sys.executable).parent  # not resolved: a venv's python is a link to the base interpreter
NOTEBOOKS = sorted((ROOT / "notebooks").glob("*.ipynb"))
# jupyter_client runs a kernel whose argv[0] is one of these with the interpreter that runs jupyter itself
SELF_PYTHON = {"python", f"python{sys.version_info[0]}", f"python{sys.version_info[0]}.{sys.version_info[1]}"}

needs_lab = pytest.mark.skipif(importlib.util.find_spec("jupyterlab") is None,
                               reason="jupyterlab is not installed in this interpreter (make venv installs it)")


def _jupyter(*args: str) -> str:
    exe = BIN / "jupyter"
    assert exe.exists(), f"no jupyter in {BIN}"
    done = subprocess.run([str(exe), *args], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    return done.stdout


def _kernel_names() -> dict:
    """{notebook file name: the kernel name of its metadata}."""
    names = {}
    for path in NOTEBOOKS:
        meta = json.loads(path.read_text())["metadata"]
        names[path.name] = meta.get("kernelspec", {}).get("name")
    return names


@needs_lab
def test_jupyter_lab_runs_from_the_venv_at_the_pinned_version():
    version = _jupyter("lab", "--version").strip()
    assert re.fullmatch(r"\d+\.\d+\.\d+\S*", version), version
    assert version == importlib.metadata.version("jupyterlab")
    pins = dict(re.findall(r"^([A-Za-z0-9_.\-\[\]]+)==(\S+)", (ROOT / "requirements.txt").read_text(), re.M))
    assert pins.get("jupyterlab") == version, f"requirements.txt pins {pins.get('jupyterlab')}, installed {version}"


def test_every_notebook_names_a_kernel():
    names = _kernel_names()
    assert len(names) >= 1
    assert all(names.values()), {k: v for k, v in names.items() if not v}


@needs_lab
def test_the_kernel_of_every_notebook_resolves_to_the_venv_python():
    specs = json.loads(_jupyter("kernelspec", "list", "--json"))["kernelspecs"]
    missing = {nb: k for nb, k in _kernel_names().items() if k not in specs}
    assert not missing, f"kernels not in `jupyter kernelspec list`: {missing}"
    for name in set(_kernel_names().values()):
        argv0 = specs[name]["spec"]["argv"][0]
        if argv0 not in SELF_PYTHON:  # an absolute path: it must be this venv's interpreter
            assert os.path.realpath(argv0) == os.path.realpath(sys.executable), (name, argv0)
        assert Path(specs[name]["resource_dir"]).resolve().is_relative_to(Path(sys.prefix).resolve()), (
            f"kernel {name!r} comes from {specs[name]['resource_dir']}, outside the venv {sys.prefix}")


def test_make_lab_opens_the_notebooks_folder():
    text = (ROOT / "Makefile").read_text()
    rule = re.search(r"^lab:(.*)\n\t(.*)$", text, re.M)
    assert rule, "no lab target in the Makefile"
    assert "venv" in rule.group(1).split()
    assert "jupyter lab" in rule.group(2) and "--notebook-dir=notebooks" in rule.group(2)
