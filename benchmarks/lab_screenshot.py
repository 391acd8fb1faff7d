"""A headless Chromium screenshot of a notebook as `make lab` serves it: what a student sees, figures included.

    python benchmarks/lab_screenshot.py [NOTEBOOK] [--out PNG] [--wait S]

Starts JupyterLab the way the Makefile's `lab` target does (the repository as the server's root, on 127.0.0.1, a
fresh token), opens notebooks/NOTEBOOK (default 04_prcg_initial_positions.ipynb) in Debian's chromium without a
display, waits for the page to render and writes the screenshot (default runs/lab_screenshot.png). Look at it: the
committed figures must be drawn, not broken "Image" placeholders.
"""
from __future__ import annotations

import argparse
import secrets
import shutil
import socket
import subprocess
import sys
import time
import urllib.request
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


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
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    token = secrets.token_hex(8)
    jupyter = Path(sys.executable).parent / "jupyter"
    server = subprocess.Popen([str(jupyter), "lab", "--notebook-dir=.", "--ServerApp.default_url=/lab/tree/notebooks",
                               "--no-browser", "--ServerApp.ip=127.0.0.1", f"--ServerApp.port={port}",
                               f"--IdentityProvider.token={token}", "--allow-root"], cwd=ROOT,
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    base = f"http://127.0.0.1:{port}"
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    try:
        for _ in range(120):
            try:
                urllib.request.urlopen(f"{base}/api/status?token={token}", timeout=2)
                break
            except OSError:
                time.sleep(0.5)
        url = f"{base}/lab/tree/notebooks/{args.notebook}?token={token}"
        subprocess.run([browser, "--headless", "--no-sandbox", "--disable-gpu", "--hide-scrollbars",
                        f"--window-size={args.size}", f"--virtual-time-budget={int(args.wait * 1000)}",
                        f"--screenshot={out}", url], check=True, capture_output=True, timeout=300)
    finally:
        server.terminate()
        server.wait(timeout=30)
    print(f"wrote {out} ({out.stat().st_size / 1e3:.0f} kB) of {args.notebook}")
    return out


if __name__ == "__main__":
    main()
