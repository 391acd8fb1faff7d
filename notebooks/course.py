"""What the notebooks share: the run mode, where a lesson may write, and the point task's world for plots.

A lesson never changes a committed file: what it trains or draws goes to a fresh folder under runs/notebooks/
(git-ignored). PRCG_REDRAW=1 is the one exception, asked for by name: it lets a notebook rewrite the committed
figure it reproduces (the GAP toy's PNGs, the physics GIF, the DDPG curves).

    QUICK, REDRAW                  PRCG_QUICK=1 (tiny runs, what CI executes), PRCG_REDRAW=1
    scratch(name) -> Path          runs/notebooks/NAME, emptied: the lesson's own folder
    output(committed, name)        the committed path under REDRAW, else the same file name in scratch(name)
    draw_world(ax, title)          the point task's wall and goal disc on [-1, 1]^2
    point_setup() -> (env_fn, ppo_cfg, rcg_cfg)   the live lessons' point task and tiny configs (04 to 07)
    shown(path) -> str             a path as the lesson prints it: relative to the repository, not this machine's

Importing this module also imports pybullet once with the process's output pointed away: its C code prints a build
banner at import, which would otherwise land in the output of whichever cell first builds a KUKA env.
"""
from __future__ import annotations

import functools
import os
import shutil
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
QUICK = os.environ.get("PRCG_QUICK") == "1"
REDRAW = os.environ.get("PRCG_REDRAW") == "1"
_made: set = set()


def _import_pybullet_quietly() -> None:
    import ctypes
    import sys

    try:
        fds = [sys.__stdout__.fileno(), sys.__stderr__.fileno()]
    except (AttributeError, ValueError, OSError):  # no real streams: nothing would be printed anyway
        return
    saved = [os.dup(fd) for fd in fds]
    try:
        with open(os.devnull, "w") as null:
            for fd in fds:
                os.dup2(null.fileno(), fd)
            try:
                import pybullet  # noqa: F401  (its C code prints the banner to stderr)
            except ImportError:
                pass
            ctypes.CDLL(None).fflush(None)  # what C buffered goes out while it goes nowhere
    finally:
        for fd, keep in zip(fds, saved):
            os.dup2(keep, fd)
            os.close(keep)


_import_pybullet_quietly()


def shown(path) -> str:
    """`path` relative to the repository (runs/notebooks/...), as a lesson prints it."""
    return os.path.relpath(Path(path).resolve(), ROOT)


def scratch(name: str) -> Path:
    """runs/notebooks/NAME, emptied the first time a kernel asks for it."""
    folder = ROOT / "runs" / "notebooks" / name
    if name not in _made:
        shutil.rmtree(folder, ignore_errors=True)
        _made.add(name)
    folder.mkdir(parents=True, exist_ok=True)
    return folder


def output(committed: Path, name: str) -> Path:
    """Where a notebook writes the file it reproduces: `committed` only under PRCG_REDRAW=1."""
    return Path(committed) if REDRAW else scratch(name) / Path(committed).name


@functools.lru_cache(maxsize=1)
def point_config():
    """The point task's geometry (wall, goal, goal radius), read from its env."""
    import gymnasium as gym

    import envs  # noqa: F401  (registers prcg/Point-v0)

    return gym.make("prcg/Point-v0").unwrapped.cfg


def draw_world(ax, title: str = ""):
    """The point task's world [-1, 1]^2: the wall (grey, gap at the top) and the goal disc (red)."""
    import matplotlib.pyplot as plt

    point = point_config()
    x0, x1, y0, y1 = point.wall
    ax.add_patch(plt.Rectangle((x0, y0), x1 - x0, y1 - y0, color="0.6"))
    ax.add_patch(plt.Circle(point.goal, point.goal_radius, color="red", alpha=0.3))
    ax.set_xlim(-1, 1), ax.set_ylim(-1, 1), ax.set_aspect("equal"), ax.set_title(title, fontsize=9)


def point_setup():
    """(env_fn, ppo_cfg, rcg_cfg) of the live lessons: the point task, tiny networks and curriculum, the paper's
    band R_min = 0.93 < R < R_max = 0.96, and T_max as the horizon (no bootstrap at the time limit), as in the
    figure runs."""
    import dataclasses

    import gymnasium as gym

    import envs  # noqa: F401  (registers prcg/Point-v0)
    from prcg_minimal import ppo, rcg

    ppo_cfg = dataclasses.replace(ppo.PPOConfig.tiny(batch_steps=1024), bootstrap_truncation=False)
    return (lambda: gym.make("prcg/Point-v0")), ppo_cfg, rcg.RCGConfig.tiny(n_new=100, n_old=50, **rcg.PAPER_FILTER)
