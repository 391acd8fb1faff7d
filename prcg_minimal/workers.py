"""PRCG's m learners spread over W worker processes: the "parallelized" of the paper, on a W-core machine.

Project dependencies: prcg_minimal.swap (and through it .rcg, .lanes, .ppo); copy it beside them.

One torch thread per process is the fast layout for these small networks, so on a 2-core machine PRCG(4, 20)
runs its four learners as two processes of two. Worker w holds the learners n with n * W // m == w (contiguous
blocks) and, each iteration, runs Alg. 1 l. 5-14 for them (collect, then their batched PPO update); the parent
keeps the pairing RNG and a copy of every learner that it refreshes only when it needs one.

    parent (swap.train)                                worker w
    step(it):     ("step", it, lr_frac)   ------->     rows, ups = swap.step(own learners)    (l. 5-14)
                  rows, ups               <-------
    swap(pairs):  pair inside one worker  ------->     swap_pair(i, j)                        (l. 17)
                  pair across workers:   get critic (or pool) of i and of j, set each into the other
    local():      ("get", n, "all") for every n  ->    state_dict(); the parent's copies load them
                  (evaluation hooks and checkpoints; the result is then in the parent as with W = 1)

The same computation as W = 1: every learner owns its generators, and the learners of a non-common strategy
interact only through the swaps. The numbers agree up to float rounding, not bit for bit: the batched update
over a stack of m / W models can round weights differently from a stack of m (within 1e-6 after one update,
tested), and RL amplifies such differences over a run. So each worker count is deterministic on its
own, resume is bit-identical, and a checkpoint resumes only with the worker count that wrote it (the
checkpoint records the path, workers included). The common-pool strategies (-ci) couple the learners inside
an iteration (they add to and sample from one pool in turn) and ARCG's exchange edits all models at once:
both stay at W = 1.

A critic travels between processes as its state_dict (parameters and normalizer buffers) and its Adam
state_dict, so a swap across processes moves exactly what swap.swap_critics moves within one.
Processes start with "fork" where the platform has it (env_fn may then be any callable) and "spawn"
elsewhere (env_fn must then be picklable, e.g. a functools.partial of gym.make).
"""
from __future__ import annotations

import multiprocessing as mp
import pickle
import traceback

import torch

if __package__:  # imported from the package
    from prcg_minimal import swap
else:  # a copy beside its dependencies: their copies, even where the package is installed
    import swap


# Trap: Connection.send pickles with torch's reducers, which move a tensor's storage to shared memory and hand
# the receiver an alias of it. A critic's state_dict holds views of its live parameters, so the copy sent away
# would change when the sender's parameters are later overwritten (as the second half of a swap does).
# Plain pickle bytes carry copies.
def _send(conn, obj) -> None:
    conn.send_bytes(pickle.dumps(obj, protocol=pickle.HIGHEST_PROTOCOL))


def _recv(conn):
    return pickle.loads(conn.recv_bytes())


def _part(ln, part: str):
    if part == "critic":
        return {"critic": ln.agent.critic.state_dict(), "opt": ln.agent.critic_opt.state_dict()}
    if part == "pool":
        return {"pool": ln.pool.state_dict(), "starts": torch.as_tensor(ln.starts)}
    return ln.state_dict()


def _set_part(ln, part: str, sd) -> None:
    if part == "critic":
        ln.agent.critic.load_state_dict(sd["critic"])
        ln.agent.critic_opt.load_state_dict(sd["opt"])
    elif part == "pool":
        ln.pool.load_state_dict(sd["pool"])
        ln.starts = sd["starts"].numpy().copy()
    else:
        ln.load_state_dict(sd)


def _serve(conn, owned: list, cfg, env_fn, seed: int, rcg_cfg, ppo_cfg) -> None:
    """A worker: builds its learners (the same ones swap.make_learners builds) and answers the parent."""
    torch.set_num_threads(1)
    learners = {n: swap.make_learner(n, cfg, env_fn, seed, rcg_cfg, ppo_cfg) for n in owned}
    while True:
        cmd, *args = _recv(conn)
        try:
            if cmd == "close":
                _send(conn, ("ok", None))
                return
            if cmd == "step":
                it, frac = args
                rows, ups, t_up = swap.step([learners[n] for n in owned], it, frac, cfg, rcg_cfg, None)
                out = (rows, ups, t_up)
            elif cmd == "swap":
                i, j = args
                swap.swap_pair(learners[i], learners[j], cfg.strategy)
                out = None
            elif cmd == "get":
                n, part = args
                out = _part(learners[n], part)
            elif cmd == "set":
                n, part, sd = args
                _set_part(learners[n], part, sd)
                out = None
            else:
                raise ValueError(f"unknown command {cmd!r}")
            _send(conn, ("ok", out))
        except Exception:  # report, keep serving: the parent raises and then closes us
            _send(conn, ("error", traceback.format_exc()))


def team(workers: int):
    """swap.train's make_team for `workers` processes (1: swap.Team in this process). Refuses what the processes
    cannot hold: a worker count that does not divide m, the common-pool strategies and an exchange hook (ARCG)."""
    if workers < 1:
        raise ValueError(f"workers must be >= 1; got {workers}")

    def make(cfg, env_fn, seed, rcg_cfg, ppo_cfg, learners, team_rng, exchange=None):
        if workers == 1:
            return swap.Team(cfg, learners, rcg_cfg, team_rng)
        if cfg.m % workers or workers > cfg.m:
            raise ValueError(f"workers must be a divisor of m = {cfg.m}; got {workers}")
        if cfg.strategy.startswith("common"):
            raise ValueError(f"workers must be 1 for the common-pool strategy {cfg.strategy!r}; got {workers}")
        if exchange is not None:
            raise ValueError(f"workers must be 1 with an exchange hook (ARCG); got {workers}")
        return ProcessTeam(cfg, env_fn, seed, rcg_cfg, ppo_cfg, learners, workers)
    make.workers = workers
    return make


class ProcessTeam:
    """swap.Team's four methods (step, swap, local, close) over `workers` processes."""

    def __init__(self, cfg, env_fn, seed: int, rcg_cfg, ppo_cfg, learners: list, workers: int):
        self.cfg, self.learners = cfg, learners
        W, m = workers, cfg.m
        self.owner = [n * W // m for n in range(m)]
        self.owned = [[n for n in range(m) if self.owner[n] == w] for w in range(W)]
        ctx = mp.get_context("fork" if "fork" in mp.get_all_start_methods() else "spawn")
        self.conns, self.procs = [], []
        for w in range(W):
            here, there = ctx.Pipe()
            p = ctx.Process(target=_serve, args=(there, self.owned[w], cfg, env_fn, seed, rcg_cfg, ppo_cfg),
                            daemon=True)
            p.start()
            self.conns.append(here), self.procs.append(p)
        for n, ln in enumerate(learners):  # the parent's learners may come from a checkpoint: they lead
            self._call(self.owner[n], "set", n, "all", ln.state_dict())
        self.fresh = True

    def _call(self, w: int, *msg):
        _send(self.conns[w], msg)
        return self._answer(w)

    def _answer(self, w: int):
        status, out = _recv(self.conns[w])
        if status == "error":
            raise RuntimeError(f"PRCG worker {w} failed:\n{out}")
        return out

    def step(self, it: int, frac: float):
        for c in self.conns:  # all workers start before any answer is awaited: they run at the same time
            _send(c, ("step", it, frac))
        rows, ups, t_ups = [None] * self.cfg.m, [None] * self.cfg.m, []
        for w in range(len(self.conns)):
            r, u, t = self._answer(w)
            for k, n in enumerate(self.owned[w]):
                rows[n], ups[n] = r[k], u[k]
            t_ups.append(t)
        self.fresh = False
        return rows, ups, max(t_ups)

    def swap(self, pairs: list) -> None:
        part = "pool" if self.cfg.strategy == "pools" else "critic"
        for i, j in pairs:
            wi, wj = self.owner[i], self.owner[j]
            if wi == wj:
                self._call(wi, "swap", i, j)
            else:
                a, b = self._call(wi, "get", i, part), self._call(wj, "get", j, part)
                self._call(wi, "set", i, part, b)
                self._call(wj, "set", j, part, a)
        self.fresh = False

    def local(self) -> list:
        if not self.fresh:
            for n, ln in enumerate(self.learners):
                ln.load_state_dict(self._call(self.owner[n], "get", n, "all"))
            self.fresh = True
        return self.learners

    def close(self) -> None:
        for c, p in zip(self.conns, self.procs):
            try:
                if p.is_alive():
                    _send(c, ("close",))
                    _recv(c)
            except (EOFError, OSError, BrokenPipeError):
                pass
            p.join(timeout=10)
            if p.is_alive():
                p.terminate()
        self.conns, self.procs = [], []
