"""A headless Chromium screenshot of a notebook as `make lab` serves it: what a student sees, figures included.

    python benchmarks/lab_screenshot.py [NOTEBOOK] [--out PNG] [--wait S]

Starts JupyterLab the way the Makefile's `lab` target does (the repository as the server's root, on 127.0.0.1, a
fresh token), opens notebooks/NOTEBOOK (default 04_prcg_initial_positions.ipynb) in Debian's chromium without a
display, waits for the page to render and writes the screenshot (default runs/lab_screenshot.png). Look at it: the
committed figures must be drawn, not broken "Image" placeholders.
"""
from __future__ import annotations

import argparse
import contextlib
import re
import secrets
import shutil
import socket
import subprocess
import sys
import time
import urllib.request
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def make_lab_args() -> list:
    """The arguments after `jupyter` of the Makefile's `lab` target (["lab", "--notebook-dir=.", ...])."""
    rule = re.search(r"^lab:(.*)\n\t(.*)$", (ROOT / "Makefile").read_text(), re.M)
    if rule is None:
        raise SystemExit("lab_screenshot: no lab target in the Makefile")
    return rule.group(2).replace("$(BIN)/", "").split()[1:]


@contextlib.contextmanager
def lab_server(bin_dir: Path | None = None):
    """JupyterLab started as `make lab` starts it (its Makefile arguments, from the repository), on 127.0.0.1 at a free
    port with a fresh token and no browser; yields (base URL, token) once it answers, and stops it afterwards."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    token = secrets.token_hex(8)
    jupyter = (bin_dir or Path(sys.executable).parent) / "jupyter"
    server = subprocess.Popen([str(jupyter), *make_lab_args(), "--no-browser", "--ServerApp.ip=127.0.0.1",
                               f"--ServerApp.port={port}", "--ServerApp.port_retries=0",
                               f"--IdentityProvider.token={token}", "--allow-root"], cwd=ROOT,
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    base = f"http://127.0.0.1:{port}"
    try:
        for _ in range(120):
            try:
                urllib.request.urlopen(f"{base}/api/status?token={token}", timeout=2)
                break
            except OSError:
                time.sleep(0.5)
        yield base, token
    finally:
        server.terminate()
        server.wait(timeout=30)


def main(argv=None) -> Path:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("notebook", nargs="?", default="04_prcg_initial_positions.ipynb")
    ap.add_argument("--out", default=str(ROOT / "runs" / "lab_screenshot.png"))
    ap.add_argument("--wait", type=float, default=25.0, help="seconds of page time to let the notebook render")
    ap.add_argument("--size", default="1400,4000", help="window width,height in pixels")
    args = ap.parse_args(argv)
    browser = shutil.which("chromium") or shutil.which("chromium-browser")
    if browser is None:
        raise SystemExit("lab_screenshot: no chromium on PATH (Debian: apt-get install chromium)")
    if not (ROOT / "notebooks" / args.notebook).exists():
        raise SystemExit(f"lab_screenshot: no notebooks/{args.notebook}")
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    with lab_server() as (base, token):
        url = f"{base}/lab/tree/notebooks/{args.notebook}?token={token}"
        subprocess.run([browser, "--headless", "--no-sandbox", "--disable-gpu", "--hide-scrollbars",
                        f"--window-size={args.size}", f"--virtual-time-budget={int(args.wait * 1000)}",
                        f"--screenshot={out}", url], check=True, capture_output=True, timeout=300)
    print(f"wrote {out} ({out.stat().st_size / 1e3:.0f} kB) of {args.notebook}")
    return out


if __name__ == "__main__":
    main()
