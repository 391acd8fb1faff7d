"""Shared pytest helpers.

- `run_notebook(path)`: executes a notebook in-process through nbclient with PRCG_QUICK=1 (quick mode),
  without writing its outputs back, and returns the executed notebook.
- `run_standalone(tmp_path, files, code)`: copies the given project files into an empty folder and runs
  `code` there in a fresh interpreter whose sys.path holds only that folder and site-packages, so a
  module that imports something it did not name in its docstring fails loudly.
"""
from __future__ import annotations

import os

# One BLAS thread, set before numpy loads (prcg_minimal/__init__.py says why); the notebooks' kernels inherit it
for _name in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_name, "1")

import shutil  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402
import sysconfig  # noqa: E402
from pathlib import Path  # noqa: E402

import pytest  # noqa: E402
import torch  # noqa: E402

# One torch thread: the fast layout for these small networks on 2 cores (intra-op threads fight with
# the other process for the second core and can slow small kernels down many times).
torch.set_num_threads(1)

ROOT = Path(__file__).resolve().parents[1]


def run_notebook(path: Path, timeout: int = 600, quick: bool = True):
    import nbformat
    from nbclient import NotebookClient

    nb = nbformat.read(str(path), as_version=4)
    old = os.environ.get("PRCG_QUICK")
    os.environ["PRCG_QUICK"] = "1" if quick else "0"  # the kernel inherits this process's environment
    try:
        client = NotebookClient(nb, timeout=timeout, kernel_name="python3",
                                resources={"metadata": {"path": str(path.parent)}})
        client.execute()
    finally:
        if old is None:
            os.environ.pop("PRCG_QUICK", None)
        else:
            os.environ["PRCG_QUICK"] = old
    return nb


def run_standalone(tmp_path: Path, files: list[str], code: str, timeout: int = 300) -> str:
    """Copy `files` (paths relative to the repo root; folders allowed) flat into tmp_path, run code there."""
    for rel in files:
        src = ROOT / rel
        dst = tmp_path / src.name
        if src.is_dir():
            shutil.copytree(src, dst)
        else:
            shutil.copy(src, dst)
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    # -S -E -s: no site processing, so the editable install's .pth import hook (which would make
    # `import prcg_minimal` or `import envs` work from anywhere) is not loaded; site-packages is added
    # back by hand so that numpy, torch, gymnasium and pybullet still import.
    site_dirs = sorted({sysconfig.get_paths()["purelib"], sysconfig.get_paths()["platlib"]})
    prelude = f"import sys\nsys.path[:0] = [{str(tmp_path)!r}]\nsys.path += {site_dirs!r}\n"
    script = tmp_path / "_standalone_main.py"
    script.write_text(prelude + code)
    out = subprocess.run([sys.executable, "-S", "-E", "-s", str(script)], cwd=tmp_path, env=env,
                         capture_output=True, text=True, timeout=timeout)
    if out.returncode != 0:
        raise AssertionError(f"standalone run failed ({out.returncode}):\n{out.stdout}\n{out.stderr}")
    return out.stdout


@pytest.fixture
def standalone(tmp_path):
    def _run(files, code, timeout=300):
        return run_standalone(tmp_path, files, code, timeout)
    return _run
