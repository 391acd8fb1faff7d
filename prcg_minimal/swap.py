"""PRCG: m RCG learners trained side by side, swapping critics every K iterations (Alg. 1, l. 4-17).

Project dependencies: prcg_minimal.rcg and, through it, prcg_minimal.ppo; copy rcg.py and ppo.py beside this
file and the imports fall back to `rcg` / `ppo`.

    M = {(A_1, C_1), ..., (A_m, C_m)}, each with its own starts[n] and starts_old[n]   (l. 1-3)
    for iteration = 1 .. I:
        for n = 1 .. m: RCG l. 6-12 for learner n (rcg.RCGLearner.collect)           (l. 5-12)
        for n = 1 .. m: PPO update of A_n, C_n (rcg.RCGLearner.update)               (l. 13-14)
        if iteration % K == 0:                                                      (l. 15)
            a random perfect matching of the m models into m/2 pairs (i, j)         (l. 16)
            swap C_i and C_j                                                        (l. 17)
    the final policy: the best of the m actors in the environment (Sec. 4.2; evaluate.select_best)

A critic travels with its Adam state and its observation normalizer (the normalizer is a buffer of the
critic module), so after a swap actor A_i trains next to the critic that C_j's history shaped, and that
critic's lambda-returns now decide which starts A_i's filter keeps (rcg.py, l. 10-11).

Strategies (PRCG Sec. 4.3):
    none            m independent learners; m = 1 is plain RCG
    critics         PRCG(m, K): swap critics
    pools           PRCG(m, K)-i: swap start pools (starts and starts_old) instead of critics
    common-critics  PRCG(m, K)-ci: one start pool shared by all learners, and critics swapped
    common-none     RCG(m)-ci: one shared pool, no swap
With a common pool every learner adds to and replays from the same starts_old, and the next
SampleNearby of every learner grows from the union of all learners' good starts of this iteration.

This file is the plain path: the learners one after the other, each updated by ppo.ppo_update. `train(...,
fast=...)` takes a fast path from outside (prcg_minimal/fast/: lockstep walks and rollouts, the m updates in
one batched pass, the learners in worker processes), through three plug points: the learner class, the
update of the m learners, and the team that holds them. The checkpoint records which path ran.
"""
from __future__ import annotations

import json
import os
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
import torch

try:
    from prcg_minimal import ppo, rcg
except ImportError:  # copied beside rcg.py and ppo.py into another project
    import ppo
    import rcg

STRATEGIES = ("none", "critics", "pools", "common-critics", "common-none")
SWAPPING = ("critics", "pools", "common-critics")


@dataclass(frozen=True)
class PRCGConfig:
    """Parallel training settings; defaults are PRCG(4, 20) on the grasping task (PRCG Sec. 5)."""

    m: int = 4
    """Number of actor-critic models trained side by side (PRCG Sec. 5.2: 2 or 4)."""
    K: int = 20
    """Exchange rate: swap every K iterations (PRCG Sec. 5.2: 20, searched over 5, 10, 20, 50)."""
    strategy: str = "critics"
    """What is swapped or shared: one of STRATEGIES (PRCG Sec. 4.3)."""
    iterations: int = 500
    """Training iterations I (PRCG Sec. 5.1: grasp 500, door and key 200)."""
    checkpoint_every: int = 25
    """Write checkpoint.pt every this many iterations (and at the end); 0 only at the end."""
    eval_every: int = 0
    """Call the evaluation hook every this many iterations (and at the end); 0 never."""

    def __post_init__(self):
        def need(ok, name, rng):
            if not ok:
                raise ValueError(f"PRCGConfig.{name} must be {rng}; got {getattr(self, name)!r}")

        need(self.strategy in STRATEGIES, "strategy", f"one of {STRATEGIES}")
        need(self.m >= 1, "m", ">= 1")
        if self.strategy in SWAPPING:
            need(self.m >= 2 and self.m % 2 == 0, "m", f"even and >= 2 for strategy {self.strategy!r}")
        need(self.K >= 1, "K", ">= 1")
        need(self.iterations >= 1, "iterations", ">= 1")
        need(self.checkpoint_every >= 0, "checkpoint_every", ">= 0")
        need(self.eval_every >= 0, "eval_every", ">= 0")

    @classmethod
    def tiny(cls, **kw) -> PRCGConfig:
        """A seconds-long preset for tests: PRCG(2, 2) for 4 iterations."""
        return cls(**{"m": 2, "K": 2, "iterations": 4, "checkpoint_every": 2, **kw})


# ---------------------------------------------------------------------------------------------------
# Alg. 1, l. 16-17: the random perfect matching and the swaps
# ---------------------------------------------------------------------------------------------------
def random_pairing(m: int, rng: np.random.Generator) -> list[tuple[int, int]]:
    """m/2 disjoint pairs covering 0 .. m-1 (a uniformly random perfect matching)."""
    if m % 2:
        raise ValueError(f"a perfect matching needs an even m; got m={m}")
    perm = rng.permutation(m).tolist()
    return [(min(perm[k], perm[k + 1]), max(perm[k], perm[k + 1])) for k in range(0, m, 2)]


def swap_critics(a: ppo.Agent, b: ppo.Agent) -> None:
    """Exchange critics with their Adam state and normalizer; the actors stay."""
    a.critic, b.critic = b.critic, a.critic
    a.critic_opt, b.critic_opt = b.critic_opt, a.critic_opt


def swap_pools(a: rcg.RCGLearner, b: rcg.RCGLearner) -> None:
    """Exchange start pools (starts_old) and current starts; networks stay (the -i variant)."""
    a.pool, b.pool = b.pool, a.pool
    a.seeds, b.seeds = b.seeds, a.seeds


# ---------------------------------------------------------------------------------------------------
# Training
# ---------------------------------------------------------------------------------------------------
def make_learner(n: int, cfg: PRCGConfig, env_fn, seed: int, rcg_cfg: rcg.RCGConfig, ppo_cfg: ppo.PPOConfig,
                 learner_cls=None):
    """Learner n of m, with its own env and generators: child n of the run's seed sequence. The child does not
    depend on m or on the method, so learner 0 of every method run with one seed starts from the same streams: such
    runs are paired, not independent (docs/design.md, "Statistics")."""
    cls = learner_cls or rcg.RCGLearner
    return cls(env_fn, ppo_cfg, rcg_cfg, np.random.SeedSequence(seed).spawn(cfg.m + 1)[n])


def make_learners(cfg: PRCGConfig, env_fn, seed: int, rcg_cfg: rcg.RCGConfig, ppo_cfg: ppo.PPOConfig,
                  learner_cls=None):
    """The m learners (each with its own env and generators, all from one seed) and the pairing RNG."""
    learners = [make_learner(n, cfg, env_fn, seed, rcg_cfg, ppo_cfg, learner_cls) for n in range(cfg.m)]
    _link_common_pool(cfg, learners)
    return learners, np.random.default_rng(np.random.SeedSequence(seed).spawn(cfg.m + 1)[cfg.m])


def _link_common_pool(cfg: PRCGConfig, learners) -> None:
    if cfg.strategy.startswith("common"):
        for ln in learners[1:]:
            ln.pool = learners[0].pool


def update_each(learners: list, frac: float, ppo_cfg: ppo.PPOConfig) -> list:
    """Alg. 1, l. 13-14: each learner's PPO update on its own batch (ppo.ppo_update, autograd)."""
    return [ln.update(frac) for ln in learners]


def step(learners: list, it: int, frac: float, cfg: PRCGConfig, rcg_cfg: rcg.RCGConfig, ppo_cfg: ppo.PPOConfig,
         pair_rng: np.random.Generator, update=None):
    """Alg. 1, l. 5-14 for these learners: collect (RCG l. 6-12), then the PPO updates (`update`, default
    update_each; a fast path hands in a batched one). -> (rows, ups, update seconds)."""
    rows = [ln.collect(it) for ln in learners]                                   # l. 5-12
    if cfg.strategy.startswith("common"):  # every learner grows from the union of good starts
        good = np.concatenate([ln.good for ln in learners])
        seeds = good if len(good) else learners[0].pool.sample(max(1, rcg_cfg.n_old), pair_rng)
        for ln in learners:
            ln.seeds = seeds
    t_up = time.perf_counter()
    ups = (update or update_each)(learners, frac, ppo_cfg)                       # l. 13-14
    return rows, ups, time.perf_counter() - t_up


def swap_pair(a: rcg.RCGLearner, b: rcg.RCGLearner, strategy: str) -> None:
    """Alg. 1, l. 17 for one pair: critics (PRCG, -ci) or start pools (-i)."""
    if strategy == "pools":
        swap_pools(a, b)
    else:
        swap_critics(a.agent, b.agent)


class Team:
    """The m learners, all in this process. fast/parallel.ProcessTeam has the same four methods."""

    def __init__(self, cfg, learners, rcg_cfg, ppo_cfg, pair_rng, update=None):
        self.cfg, self.learners, self.rcg_cfg, self.ppo_cfg, self.pair_rng = cfg, learners, rcg_cfg, ppo_cfg, pair_rng
        self.update = update

    def step(self, it: int, frac: float):
        return step(self.learners, it, frac, self.cfg, self.rcg_cfg, self.ppo_cfg, self.pair_rng, self.update)

    def swap(self, pairs: list) -> None:
        for i, j in pairs:
            swap_pair(self.learners[i], self.learners[j], self.cfg.strategy)

    def local(self) -> list:
        """The learners, up to date (for evaluation hooks, exchanges and checkpoints)."""
        return self.learners

    def close(self) -> None:
        pass


def train(cfg: PRCGConfig, env_fn, seed: int, rcg_cfg: rcg.RCGConfig | None = None,
          ppo_cfg: ppo.PPOConfig | None = None, out_dir=None, resume: bool = False, evaluate_fn=None,
          stop_after: int | None = None, verbose: bool = True, return_learners: bool = False, exchange=None,
          fast=None):
    """Train cfg.m RCG learners with the chosen strategy. Returns the history (one dict per iteration).

    env_fn() -> a wrapped env with the start-state API (one per learner). evaluate_fn(learners) -> dict
    of extra columns, called every cfg.eval_every iterations. With out_dir, writes config.json,
    progress.csv and checkpoint.pt there; resume=True continues from out_dir/checkpoint.pt and ends
    bit-identical to an uninterrupted run. stop_after ends the call after that iteration (with a
    checkpoint), to split a run over sessions. exchange: an optional hook that replaces the swap
    (baselines.AsyncExchange for ARCG): exchange(iteration, learners) -> event text, with start(learners),
    state_dict() and load_state_dict(); its state travels in the checkpoint.
    fast: None (the plain path) or a fast path (prcg_minimal.fast.FastPath): its `learner_cls`, `update`
    and `make_team(cfg, env_fn, seed, rcg_cfg, ppo_cfg, learners, pair_rng, exchange)`, and its `name`, which
    the checkpoint records (a run resumes only on the path that wrote it).
    """
    rcg_cfg, ppo_cfg = rcg_cfg or rcg.RCGConfig(), ppo_cfg or ppo.PPOConfig()
    learners, pair_rng = make_learners(cfg, env_fn, seed, rcg_cfg, ppo_cfg, fast.learner_cls if fast else None)
    out = Path(out_dir) if out_dir is not None else None
    history, first = [], 1
    # plain JSON types (tuples become lists), so that a loaded checkpoint's copy compares equal
    meta = json.loads(json.dumps({"prcg": asdict(cfg), "rcg": asdict(rcg_cfg), "ppo": asdict(ppo_cfg), "seed": seed,
                                  "path": fast.name if fast else "plain"}))
    if resume:
        if out is None or not (out / "checkpoint.pt").exists():
            raise FileNotFoundError(f"resume: no checkpoint.pt in {out}")
        ck = load_checkpoint(out / "checkpoint.pt")
        if _current_meta(ck["meta"]) != meta:
            raise ValueError(f"resume: {out}/checkpoint.pt was written with another config, seed or path")
        for ln, sd in zip(learners, ck["learners"]):
            ln.load_state_dict(sd)
        _link_common_pool(cfg, learners)
        pair_rng.bit_generator.state = ck["pair_rng"]
        if exchange is not None:
            exchange.load_state_dict(ck["exchange"])
        history, first = ck["history"], ck["iteration"] + 1
    elif exchange is not None:
        exchange.start(learners)
    if out is not None:
        out.mkdir(parents=True, exist_ok=True)
        (out / "config.json").write_text(json.dumps(meta, indent=1))
    if fast is not None:
        team = fast.make_team(cfg, env_fn, seed, rcg_cfg, ppo_cfg, learners, pair_rng, exchange)
    else:
        team = Team(cfg, learners, rcg_cfg, ppo_cfg, pair_rng)
    t_run, it_times = time.time(), []
    last = min(cfg.iterations, stop_after) if stop_after else cfg.iterations
    try:
        for it in range(first, last + 1):
            t0 = time.time()
            frac = 1.0 - (it - 1) / cfg.iterations if ppo_cfg.lr_schedule == "linear" else 1.0
            rows, ups, t_up = team.step(it, frac)                                     # l. 5-14
            pairs = []
            if cfg.strategy in SWAPPING and it % cfg.K == 0:                          # l. 15
                pairs = random_pairing(cfg.m, pair_rng)                               # l. 16
                team.swap(pairs)                                                      # l. 17
            event = " ".join(f"{i}-{j}" for i, j in pairs)
            if exchange is not None:
                event = exchange(it, team.local())
            it_times.append(time.time() - t0)
            row = {"iteration": it, "swaps": event, "env_steps": sum(r["steps"] for r in rows)}
            for n, (r, u) in enumerate(zip(rows, ups)):
                row.update({f"{k}_{n}": v for k, v in {**r, **u}.items()})
            if evaluate_fn is not None and cfg.eval_every and (it % cfg.eval_every == 0 or it == cfg.iterations):
                row.update(evaluate_fn(team.local()))
            row["update_s"] = t_up
            row["time_s"] = it_times[-1]
            row["steps_per_s"] = row["env_steps"] / it_times[-1]
            row["eta_s"] = float(np.mean(it_times)) * (cfg.iterations - it)
            history.append(row)
            if verbose:
                print(progress_line(row, cfg), flush=True)
            if out is not None:
                ppo.write_progress(out / "progress.csv", history)
                if it == last or (cfg.checkpoint_every and it % cfg.checkpoint_every == 0):
                    save_checkpoint({"meta": meta, "iteration": it, "history": history,
                                     "pair_rng": pair_rng.bit_generator.state,
                                     "learners": [ln.state_dict() for ln in team.local()],
                                     "exchange": exchange.state_dict() if exchange is not None else {}},
                                    out / "checkpoint.pt")
        learners = team.local()
    finally:
        team.close()
    if verbose:
        print(f"done: {len(history)} iterations in this call, {time.time() - t_run:.0f} s", flush=True)
    return (history, learners) if return_learners else history


def _current_meta(meta: dict) -> dict:
    """A checkpoint's meta in today's layout. Older checkpoints carried the fast path inside the PRCG config
    (batched, workers) and always ran lockstep where the env allowed it."""
    if "path" in meta:
        return meta
    prcg_meta = dict(meta["prcg"])
    batched, workers = prcg_meta.pop("batched", False), prcg_meta.pop("workers", 1)
    path = "lockstep" + ("+stacked" if batched else "") + (f"+{workers} workers" if workers > 1 else "")
    return {**meta, "prcg": prcg_meta, "path": path}


def save_checkpoint(state: dict, path) -> None:
    """torch.save to a temporary file beside `path`, then os.replace: a kill during the save leaves the last
    complete checkpoint in place (a save in place would leave a truncated file and lose the run)."""
    path = Path(path)
    tmp = path.with_name(path.name + ".tmp")
    torch.save(state, tmp)
    os.replace(tmp, path)


def load_checkpoint(path) -> dict:
    """torch.load(path, weights_only=True); a truncated or foreign file raises one ValueError naming it."""
    try:
        return torch.load(path, weights_only=True)
    except FileNotFoundError:
        raise
    except Exception as err:  # torch raises RuntimeError, EOFError, UnpicklingError, KeyError... by the damage
        first = (str(err).strip().split(". ")[0].splitlines() or [type(err).__name__])[0][:120]
        raise ValueError(f"checkpoint {path} is corrupt or not a checkpoint ({first}); delete it to restart "
                         "the run") from None


def progress_line(row: dict, cfg: PRCGConfig) -> str:
    m = cfg.m
    per = lambda k, f: "/".join(format(row[f"{k}_{n}"], f) for n in range(m))  # noqa: E731
    eta = int(row["eta_s"])
    return (f"it {row['iteration']:4d}/{cfg.iterations} pool {per('pool', 'd')} good {per('good_frac', '.2f')} "
            f"succ {per('train_success', '.2f')} swap [{row['swaps']}] {row['steps_per_s']:.0f} steps/s "
            f"ETA {eta // 60}m{eta % 60:02d}s")
