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


def _lab_rule() -> list:
    text = (ROOT / "Makefile").read_text()
    rule = re.search(r"^lab:(.*)\n\t(.*)$", text, re.M)
    assert rule, "no lab target in the Makefile"
    assert "venv" in rule.group(1).split()
    return rule.group(2).replace("$(BIN)/", "").split()


def test_make_lab_serves_the_repository_and_opens_the_notebooks_folder():
    args = _lab_rule()
    assert args[:2] == ["jupyter", "lab"] and "--notebook-dir=." in args
    assert "--ServerApp.default_url=/lab/tree/notebooks" in args


IMAGE = re.compile(r"!\[[^\]]*\]\(([^)\s]+)\)|<img [^>]*src=\"([^\"]+)\"")


def shown_images() -> dict:
    """{notebook: the image paths its markdown cells and markdown outputs show}; embedded images need no path."""
    out = {}
    for nb in NOTEBOOKS:
        texts = []
        for c in json.loads(nb.read_text())["cells"]:
            texts.append("".join(c["source"]) if c["cell_type"] == "markdown" else "")
            for o in c.get("outputs", []):
                texts.append("".join(o.get("data", {}).get("text/markdown", "")))
        paths = [a or b for t in texts for a, b in IMAGE.findall(t)]
        out[nb.name] = [p for p in paths if not p.startswith(("http:", "https:", "data:"))]
    return out


def test_every_shown_image_is_a_committed_file_below_the_served_root():
    tracked = set(subprocess.run(["git", "-C", str(ROOT), "ls-files"], capture_output=True, text=True,
                                 check=True).stdout.split())
    for nb, paths in shown_images().items():
        for p in paths:
            rel = os.path.normpath(os.path.join("notebooks", p))
            assert not rel.startswith(".."), (nb, p)
            assert rel in tracked, f"{nb} shows {p}, which is not a committed file (a fresh clone has no {rel})"


@needs_lab
def test_the_lab_server_started_as_make_lab_does_serves_every_image_a_notebook_shows():
    import urllib.request

    sys.path.insert(0, str(ROOT / "benchmarks"))
    from lab_screenshot import lab_server, make_lab_args  # the one way the project starts make lab's server

    assert make_lab_args() == _lab_rule()[1:]
    with lab_server(BIN) as (base, token):
        fetched = 0
        for nb, paths in shown_images().items():
            for p in paths:
                rel = os.path.normpath(os.path.join("notebooks", p)).replace(os.sep, "/")
                with urllib.request.urlopen(f"{base}/files/{rel}?token={token}", timeout=30) as r:
                    assert r.status == 200 and len(r.read()) > 0, (nb, p)
                fetched += 1
        assert fetched >= 10  # the figures of 02-09
        with urllib.request.urlopen(f"{base}/lab/tree/notebooks/04_prcg_initial_positions.ipynb?token={token}",
                                    timeout=30) as r:
            assert r.status == 200


def _kernel_language_info() -> dict:
    """language_info as the venv's python3 kernel reports it on connect (what the lab writes into a notebook)."""
    from jupyter_client.manager import start_new_kernel

    km, kc = start_new_kernel(kernel_name="python3")
    try:
        kc.kernel_info()
        return kc.get_shell_msg(timeout=30)["content"]["language_info"]
    finally:
        kc.stop_channels()
        km.shutdown_kernel(now=True)


@needs_lab
def test_the_labs_autosave_leaves_every_notebook_as_committed():
    """Opening a notebook in `make lab` and letting it autosave must leave `git status` clean: the lab sets the
    notebook's kernelspec and language_info from the kernel it starts, then PUTs the model through the contents
    API. Done here over HTTP on the server `make lab` starts; every file is restored whatever happens."""
    import urllib.request

    sys.path.insert(0, str(ROOT / "benchmarks"))
    from lab_screenshot import lab_server

    language_info = _kernel_language_info()
    originals = {p: p.read_bytes() for p in NOTEBOOKS}
    changed = []
    try:
        with lab_server(BIN) as (base, token):
            def api(path, method="GET", body=None):
                req = urllib.request.Request(f"{base}/api/{path}?token={token}", method=method,
                                             data=None if body is None else json.dumps(body).encode(),
                                             headers={"Content-Type": "application/json"})
                with urllib.request.urlopen(req, timeout=60) as r:
                    return json.loads(r.read())

            spec = api("kernelspecs")["kernelspecs"]["python3"]["spec"]
            for p in NOTEBOOKS:
                model = api(f"contents/notebooks/{p.name}")
                meta = model["content"]["metadata"]
                meta["kernelspec"] = {"display_name": spec["display_name"], "language": spec["language"],
                                      "name": "python3"}
                meta["language_info"] = language_info
                api(f"contents/notebooks/{p.name}", "PUT", {"type": "notebook", "format": "json",
                                                             "content": model["content"]})
                if p.read_bytes() != originals[p]:
                    changed.append(p.name)
    finally:
        for p, data in originals.items():
            p.write_bytes(data)
    assert not changed, f"the lab's autosave would rewrite {changed}"
