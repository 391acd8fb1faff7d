"""The exercises where the student writes the mechanism a lesson teaches. Each check calls the student's function on
randomized inputs, compares it with the project's own function (or a property where there is no one answer), and on
failure prints the failing case and a hint for the likely mistake, never the expected output. It returns True or
False, so tests/test_checks.py runs every check against a solution and against plausible wrong implementations.

    01 gae(fn)              fn(rewards, values, next_values, terminated, ends, gamma, lam) -> (T,) advantages
    03 band_filter(fn)      fn(starts, returns, r_min, r_max) -> the starts Alg. 1, l. 11 keeps
    04 matching(fn)         fn(m, rng) -> a random perfect matching of m learners into m/2 pairs (l. 16)
    04 critic_swap(fn)      fn(agent_a, agent_b) exchanges the two critics (l. 17)
    06 swap_schedule(fn)    fn(iterations, K) -> the iterations at which PRCG swaps (l. 15)
    02 round_trip(fn)       fn(env, s) -> the start the env reports after starting exactly at s
    05 best_of_m(fn)        fn(policies, env, n_per_level) -> the index chosen on the selection episodes
    07 pool_swap(fn)        fn(a, b) exchanges two learners' start pools (the -i strategy)
    08 ddpg_target(fn)      fn(batch, nets, gamma) -> DDPG-AI's TD targets, with a partner's critic after a swap
"""
from __future__ import annotations

import numpy as np


def _say(ok: bool, reason: str) -> bool:
    print(("right: " if ok else "wrong: ") + reason)
    return ok


def _call(fn, *args):
    """(result, None) or (None, why it could not be judged): not written yet, or an exception."""
    if fn is None:
        return None, "not written yet: define the function above and run the cell again"
    try:
        return fn(*args), None
    except NotImplementedError:
        return None, "not written yet: replace `raise NotImplementedError` with your code"
    except Exception as err:  # the student's code failed: say where, not what the answer is
        return None, f"your function raised {type(err).__name__}: {err}"


def _same(out, ref) -> bool:
    out = np.asarray(out, dtype=np.float64)
    return out.shape == np.shape(ref) and np.allclose(out, ref, atol=1e-5)


# --- 01: GAE ------------------------------------------------------------------------------------------------
def _gae_variants(r, v, nv, term, end, gamma, lam) -> dict:
    """The reference and the usual mistakes, each as the advantages it computes."""
    def run(boot_terminal=False, cut=True, decay=None):
        delta = r + gamma * nv * (1.0 if boot_terminal else ~term) - v
        k = (gamma * lam if decay is None else decay) * (~end if cut else 1.0)
        adv, last = np.empty_like(delta), 0.0
        for t in range(len(delta) - 1, -1, -1):
            last = delta[t] + k[t] * last if np.ndim(k) else delta[t] + k * last
            adv[t] = last
        return adv
    return {"right": run(), "not cut at episode ends": run(cut=False),
            "bootstraps a terminal state": run(boot_terminal=True), "decays by lambda alone": run(decay=lam),
            "decays by gamma alone": run(decay=gamma)}


GAE_HINTS = {"not cut at episode ends": "the recursion must stop where an episode ends (ends[t]): the next "
                                        "episode's advantages must not flow back into this one",
             "bootstraps a terminal state": "a terminated step has no future: its delta is r - V(s_t), without "
                                            "gamma * V(s_{t+1})",
             "decays by lambda alone": "each step back multiplies by gamma * lambda, not lambda alone",
             "decays by gamma alone": "each step back multiplies by gamma * lambda, not gamma alone"}


def gae(fn, seed: int = 0) -> bool:
    """fn(rewards, values, next_values, terminated, ends, gamma, lam) -> advantages, all (T,) numpy arrays;
    next_values is V(s_{t+1}) along an episode. Checked against ppo.gae on random batches of several episodes."""
    rng = np.random.default_rng(seed)
    for case in range(5):
        T = int(rng.integers(8, 16))
        r, v, nv = rng.normal(0, 1, T), rng.normal(0, 1, T), rng.normal(0, 1, T)
        end = rng.random(T) < 0.25
        end[-1] = True
        term = end & (rng.random(T) < 0.6)
        gamma, lam = float(rng.uniform(0.9, 0.99)), float(rng.uniform(0.8, 0.97))
        out, why = _call(fn, r.copy(), v.copy(), nv.copy(), term.copy(), end.copy(), gamma, lam)
        if why:
            return _say(False, why)
        if np.shape(out) != (T,):
            return _say(False, f"case {case}: return one advantage per step, shape ({T},); got shape {np.shape(out)}")
        variants = _gae_variants(r, v, nv, term, end, gamma, lam)
        if not _same(out, variants["right"]):
            hint = next((GAE_HINTS[k] for k, ref in variants.items() if k != "right" and _same(out, ref)),
                        "none of the usual mistakes explains the difference: recheck your one-step error and the "
                        "backward sum against step 3 of ppo.py's docstring, one episode at a time")
            return _say(False, f"case {case} (T = {T}, gamma {gamma:.3f}, lambda {lam:.3f}, episode ends at "
                               f"{np.flatnonzero(end).tolist()}, terminations at {np.flatnonzero(term).tolist()}): "
                               f"{hint}")
    return _say(True, "your advantages equal ppo.gae's on 5 random batches, episode ends and terminations included")


# --- 03: the band filter ------------------------------------------------------------------------------------
def band_filter(fn, seed: int = 0) -> bool:
    """fn(starts (N, d), returns (N,), r_min, r_max) -> the starts with r_min < R < r_max, in order; a start with
    R = NaN (no episode began there) is never kept. Checked against rcg.select_starts."""
    from prcg_minimal import rcg

    rng = np.random.default_rng(seed)
    for case in range(6):
        n, d = int(rng.integers(6, 12)), int(rng.integers(1, 4))
        starts = rng.normal(0, 1, (n, d))
        r_min, r_max = sorted(rng.uniform(0, 1, 2).round(2))
        R = rng.uniform(0, 1, n).round(2)
        if case == 0:  # nothing in the band: every R at an edge, outside, or NaN
            R = np.where(rng.random(n) < 0.5, rng.uniform(0, r_min, n), rng.uniform(r_max, 1.5, n)).round(2)
        R[0], R[1], R[2] = r_min, r_max, np.nan  # the edges and a start no episode used
        out, why = _call(fn, starts.copy(), R.copy(), float(r_min), float(r_max))
        if why:
            return _say(False, why)
        ref = rcg.select_starts(starts, R, r_min, r_max)
        out_a = np.asarray(out, dtype=np.float64) if not isinstance(out, np.ndarray) or out.dtype != bool else out
        if out_a.size == 0 and out_a.dtype != bool:  # nothing kept, whatever its shape: (0,), (0, d), []
            out_a = out_a.reshape(0, d)
        if out_a.ndim != 2 or out_a.shape[1:] != (d,):
            return _say(False, f"case {case}: return the kept starts themselves, an array ({'k'}, {d}), not a mask or "
                               f"indices; got shape {out_a.shape}")
        if not _same(out_a, ref):
            kept = {i for i in range(n) if any(np.allclose(starts[i], o) for o in out_a)}
            if {0, 1} & kept:
                hint = "the band is strict: a start with R equal to R_min or R_max is not kept"
            elif 2 in kept:
                hint = "R = NaN (no episode began at the start) must be dropped; NaN compares False both ways"
            else:
                hint = "keep exactly the starts with R_min < R < R_max, in their order"
            return _say(False, f"case {case} (band ({r_min}, {r_max}), R = {R.tolist()}): {hint}")
    return _say(True, "your filter keeps what rcg.select_starts keeps on 6 random cases, edges and NaN included")


# --- 04: the random perfect matching and the critic swap ------------------------------------------------------
def matching(fn, m: int = 6) -> bool:
    """fn(m, rng) -> m/2 pairs (i, j) that cover 0 .. m-1 once each, drawn at random from rng alone."""
    seen = {}
    for seed in range(300):
        out, why = _call(fn, m, np.random.default_rng(seed))
        if why:
            return _say(False, why)
        pairs = [tuple(int(x) for x in p) for p in out]
        flat = [x for p in pairs for x in p]
        if len(pairs) != m // 2 or any(len(p) != 2 for p in pairs):
            return _say(False, f"m = {m}: a perfect matching has m/2 = {m // 2} pairs of two; got {len(pairs)}")
        if sorted(flat) != list(range(m)):
            return _say(False, f"m = {m}, rng seed {seed}: every learner must be in exactly one pair (0 .. {m - 1} "
                               "once each)")
        again = [tuple(int(x) for x in p) for p in fn(m, np.random.default_rng(seed))]
        if sorted(map(sorted, again)) != sorted(map(sorted, pairs)):
            return _say(False, "the same rng seed gave two matchings: draw from the rng you are given, not from "
                               "np.random's global state (a run must repeat from its seed)")
        partner = next(p[1 - p.index(0)] for p in pairs if 0 in p)
        seen[partner] = seen.get(partner, 0) + 1
    if len(seen) == 1:
        return _say(False, "learner 0 had the same partner under 300 seeds: the matching must be random, drawn anew "
                           "from the rng at every call")
    if min(seen.get(j, 0) for j in range(1, m)) < 300 / (m - 1) / 3:
        return _say(False, f"learner 0's partners under 300 seeds: {dict(sorted(seen.items()))}; in a uniformly "
                           "random matching each of the others is about equally likely")
    return _say(True, f"300 seeds: always a perfect matching, repeatable from its seed, learner 0's partner spread over "
                      f"all {m - 1} others")


def _state(x):
    """A module's or an optimizer's state_dict, copied (tensors cloned), to compare by value later."""
    import copy

    return copy.deepcopy(x.state_dict())


def _equal(a, b) -> bool:
    """Whether two state_dicts (nested dicts, lists and tensors) hold the same values."""
    import torch

    if isinstance(a, dict):
        return isinstance(b, dict) and a.keys() == b.keys() and all(_equal(a[k], b[k]) for k in a)
    if isinstance(a, (list, tuple)):
        return isinstance(b, (list, tuple)) and len(a) == len(b) and all(_equal(x, y) for x, y in zip(a, b))
    if isinstance(a, torch.Tensor):
        return isinstance(b, torch.Tensor) and a.shape == b.shape and torch.equal(a, b)
    return a == b


def critic_swap(fn) -> bool:
    """fn(agent_a, agent_b) exchanges critics with their Adam state (ppo.Agent's critic and critic_opt); the actors
    and their optimizers stay. Either way counts: exchanging the objects, or every value they hold (weights,
    observation normalizer, Adam moments)."""
    import torch

    from prcg_minimal import ppo

    cfg = ppo.PPOConfig.tiny()
    a, b = (ppo.make_agent(3, 2, cfg, torch.Generator().manual_seed(s)) for s in (0, 1))
    g = torch.Generator().manual_seed(2)
    for agent in (a, b):  # give every network a history: Adam moments and normalizer statistics of its own
        for net, opt in ((agent.actor, agent.actor_opt), (agent.critic, agent.critic_opt)):
            for p in net.parameters():
                p.grad = torch.randn(p.shape, generator=g)
            opt.step()
            net.norm.update(torch.randn(16, 3, generator=g))
    before = {(n, k): _state(getattr(x, k)) for n, x in (("a", a), ("b", b))
              for k in ("actor", "critic", "actor_opt", "critic_opt")}
    _, why = _call(fn, a, b)
    if why:
        return _say(False, why)
    now = lambda n, k: _state(getattr(a if n == "a" else b, k))  # noqa: E731
    if a.critic is b.critic:
        return _say(False, "a and b now hold one and the same critic: each must end with the other's")
    moved = _equal(now("a", "critic"), before[("b", "critic")]) and _equal(now("b", "critic"), before[("a", "critic")])
    if not moved:
        if _equal(now("a", "critic"), before[("a", "critic")]) and _equal(now("b", "critic"), before[("b", "critic")]):
            return _say(False, "the critics did not move")
        weights = lambda sd: {k: v for k, v in sd.items() if k.startswith("v.")}  # noqa: E731
        params = {n: _equal(weights(now(n, "critic")), weights(before[("b" if n == "a" else "a", "critic")]))
                  for n in ("a", "b")}
        if all(params.values()):
            return _say(False, "the weights moved but the observation normalizer (a buffer of the critic, in its "
                               "state_dict) stayed: the critic's estimates depend on it, so it travels too")
        return _say(False, "after the swap, a must hold b's critic and b a's, whole: exchange them, do not copy one "
                           "way or merge")
    for n in ("a", "b"):
        stayed = _equal(now(n, "actor"), before[(n, "actor")]) and _equal(now(n, "actor_opt"), before[(n, "actor_opt")])
        if not stayed:
            return _say(False, "the actors (and their optimizers) stay where they are: PRCG swaps critics only")
    if not (_equal(now("a", "critic_opt")["state"], before[("b", "critic_opt")]["state"])
            and _equal(now("b", "critic_opt")["state"], before[("a", "critic_opt")]["state"])):
        return _say(False, "a critic's Adam state (critic_opt) must travel with it, or the moved critic trains on its "
                           "partner's moments")
    for x in (a, b):
        owned = {id(p) for grp in x.critic_opt.param_groups for p in grp["params"]}
        if owned != {id(p) for p in x.critic.parameters()}:
            return _say(False, "each critic_opt must step the parameters of the critic beside it: an optimizer "
                               "holds its parameters, so it moves with its critic (or both stay and their values move)")
    return _say(True, "the critics and their Adam states changed places; the actors stayed")


# --- 06: the swap schedule -------------------------------------------------------------------------------------
def swap_schedule(fn, seed: int = 0) -> bool:
    """fn(iterations, K) -> the iterations 1 .. I (Alg. 1 counts from 1) after which PRCG swaps: every K-th."""
    rng = np.random.default_rng(seed)
    cases = [(100, 20), (10, 3), (5, 5), (4, 7)] + [(int(rng.integers(5, 60)), int(rng.integers(1, 15)))
                                                    for _ in range(4)]
    for I, K in cases:
        out, why = _call(fn, I, K)
        if why:
            return _say(False, why)
        got = [int(x) for x in out]
        ref = [it for it in range(1, I + 1) if it % K == 0]
        if got == ref:
            continue
        if 0 in got:
            hint = "iterations count from 1 (Alg. 1, l. 4): no swap before the first K iterations have run"
        elif got == ref[:-1] and ref and ref[-1] == I:
            hint = "the last iteration I counts too where K divides it"
        elif got == [it + 1 for it in ref] or got == [it - 1 for it in ref]:
            hint = "an off-by-one: the swap follows iteration K, 2K, ... themselves"
        else:
            hint = "a swap follows every iteration that is a multiple of K, and no other"
        return _say(False, f"I = {I}, K = {K}: {hint}")
    return _say(True, f"your schedule matches Alg. 1, l. 15 on {len(cases)} settings of I and K")


# --- 02: a start's round trip ----------------------------------------------------------------------------------
def round_trip(fn, task: str = "door", seed: int = 0) -> bool:
    """fn(env, s) -> the start vector the env reports after starting an episode exactly at s (env: the wrapped task
    from gym.make; s: a start vector). The start-state API: reset(options={"start": s}), then get_start()."""
    from prcg_minimal.experiments import registry

    env = registry.env_fn_for(task)()
    rng = np.random.default_rng(seed)
    try:
        env.reset(seed=seed)
        for case in range(5):
            level = ("near", "mid", "far")[case % 3]
            s = env.unwrapped.eval_start(level, True, rng)  # a feasible start: a perturbed test start
            out, why = _call(fn, env, s.copy())
            if why:
                return _say(False, why)
            try:
                out = np.asarray(out, dtype=np.float64)
            except (TypeError, ValueError):
                out = np.zeros(0)
            if out.shape != s.shape:
                return _say(False, f"case {case} ({level} start): return the start vector ({s.shape[0]} numbers, as "
                                   f"get_start() gives it), not the observation or the info; got shape {out.shape}")
            if not np.allclose(out, s, atol=1e-6):
                return _say(False, f"case {case} ({level} start): the env did not start at s: a plain reset draws "
                                   "the env's own start; the start-state API lets reset take the start you give it")
            if not np.allclose(env.unwrapped.get_start(), s, atol=1e-6):
                return _say(False, f"case {case} ({level} start): you returned s, but the env is not there: the "
                                   "env itself must start an episode at s, and the start you return is the one it "
                                   "reports")
    finally:
        env.close()
    return _say(True, f"5 starts of the {task} task round-trip through reset and get_start")


# --- 05: best of m on the selection episodes ---------------------------------------------------------------------
class _TwoSetsEnv:
    """A toy with the experiments' start API: policy i (it acts with the number i) succeeds on the selection starts
    only if i == SEL_BEST and on the test starts only if i == TEST_BEST; elsewhere it fails."""

    SEL_BEST, TEST_BEST = 2, 0

    def __init__(self, n_per_level: int):
        from prcg_minimal import evaluate

        self.unwrapped = self
        self.action_space = type("Box", (), {"low": np.array([-10.0]), "high": np.array([10.0])})()
        self.sel = {tuple(s) for s in evaluate.selection_starts(self, n_per_level)}
        self.test = {tuple(s) for e in evaluate.EXPERIMENTS for s in evaluate.experiment_starts(self, e, 100)}
        self.start, self.seen = None, []

    def eval_start(self, level, variable, rng):
        return np.array([("near", "mid", "far").index(level), float(rng.random()) if variable else 0.5])

    def reset(self, seed=None, options=None):
        self.start = tuple(np.asarray(options["start"], dtype=np.float64))
        self.seen.append(self.start)
        return np.zeros(1, np.float32), {}

    def step(self, action):
        i = int(round(float(np.asarray(action).reshape(-1)[0])))
        best = self.SEL_BEST if self.start in self.sel else self.TEST_BEST if self.start in self.test else -1
        return np.zeros(1, np.float32), 0.0, True, False, {"is_success": i == best}


def best_of_m(fn, n_per_level: int = 5) -> bool:
    """fn(policies, env, n_per_level) -> the index of the policy to report: the best on the selection episodes
    (evaluate.selection_starts: n_per_level per level), never on a test episode; ties to the lowest index."""
    policies = [lambda obs, i=i: np.array([float(i)], np.float32) for i in range(4)]
    env = _TwoSetsEnv(n_per_level)
    out, why = _call(fn, policies, env, n_per_level)
    if why:
        return _say(False, why)
    used_test = any(s in env.test for s in env.seen)
    if used_test:
        return _say(False, "your choice ran test episodes: the reported policy must be chosen on the selection "
                           "episodes alone (evaluate.selection_starts, evaluate.selection_score), or the test set "
                           "no longer measures it")
    if not env.seen:
        return _say(False, "your choice ran no episode at all: score every policy on the selection episodes")
    if int(out) != _TwoSetsEnv.SEL_BEST:
        return _say(False, "four policies, one of which wins every selection episode: report the one with the "
                           "highest selection score (not the lowest, not the first)")
    env2 = _TwoSetsEnv(n_per_level)
    env2.SEL_BEST = -5  # nobody wins a selection episode: a tie of all four
    out2, _ = _call(fn, policies, env2, n_per_level)
    if int(out2) != 0:
        return _say(False, "when the policies tie on the selection episodes, report the lowest index (as "
                           "evaluate.select_best does), so that a run's report does not depend on the order of ties")
    return _say(True, "you chose on the selection episodes alone, the best of four, ties to the lowest index")


# --- 07: swapping pools ------------------------------------------------------------------------------------------
def pool_swap(fn) -> bool:
    """fn(a, b) exchanges the start pools of two RCG learners (the -i strategy): pool (starts_old) and starts (what
    the next SampleNearby grows from) change places; the networks (agent) stay."""
    from types import SimpleNamespace

    a, b = (SimpleNamespace(pool=object(), starts=object(), agent=object()) for _ in range(2))
    before = {k: (id(getattr(a, k)), id(getattr(b, k))) for k in ("pool", "starts", "agent")}
    _, why = _call(fn, a, b)
    if why:
        return _say(False, why)
    after = {k: (id(getattr(a, k)), id(getattr(b, k))) for k in before}
    if after["agent"] != before["agent"]:
        return _say(False, "the networks stay: PRCG(m, K)-i swaps start pools, not models or critics")
    if after["pool"] != before["pool"][::-1]:
        return _say(False, "the pools (starts_old) must change places: a holds b's pool and b holds a's")
    if after["starts"] != before["starts"][::-1]:
        return _say(False, "the current starts travel with the pool: the next SampleNearby grows from them, so a "
                           "learner that keeps its own would grow its old curriculum into the new pool")
    return _say(True, "pools and current starts changed places; the networks stayed")


# --- 08: DDPG-AI's TD target after a swap ------------------------------------------------------------------------
def _nets(rng):
    from types import SimpleNamespace

    W = {k: rng.normal(0, 1, (3, 2)) for k in ("mu", "mu_target")}
    V = {k: rng.normal(0, 1, 5) for k in ("q", "q_target")}
    return SimpleNamespace(mu=lambda s: np.tanh(s @ W["mu"]), mu_target=lambda s: np.tanh(s @ W["mu_target"]),
                           q=lambda s, a: np.concatenate([s, a], 1) @ V["q"],
                           q_target=lambda s, a: np.concatenate([s, a], 1) @ V["q_target"])


def ddpg_target(fn, seed: int = 0) -> bool:
    """fn(batch, nets, gamma) -> (B,) TD targets y = r + gamma (1 - terminated) Q'(s', mu'(s')), where nets holds
    the model's actor mu, critic q and their targets mu_target, q_target (after a swap, q and q_target are the
    partner's: the model's own target actor acts in its partner's target critic)."""
    rng = np.random.default_rng(seed)
    for case in range(4):
        B = int(rng.integers(5, 12))
        b = {"obs": rng.normal(0, 1, (B, 3)), "act": rng.uniform(-1, 1, (B, 2)), "rew": rng.normal(0, 1, B),
             "next_obs": rng.normal(0, 1, (B, 3)), "term": (rng.random(B) < 0.3).astype(float)}
        nets, gamma = _nets(rng), float(rng.uniform(0.9, 0.99))
        out, why = _call(fn, {k: v.copy() for k, v in b.items()}, nets, gamma)
        if why:
            return _say(False, why)
        if np.shape(out) != (B,):
            return _say(False, f"case {case}: one target per transition, shape ({B},); got {np.shape(out)}")
        s2 = b["next_obs"]
        ref = b["rew"] + gamma * (1 - b["term"]) * nets.q_target(s2, nets.mu_target(s2))
        if _same(out, ref):
            continue
        mistakes = {
            "the target critic Q' (q_target), not the critic being trained": nets.q(s2, nets.mu_target(s2)),
            "the target actor mu' (mu_target) picks the next action, not the actor being trained":
                nets.q_target(s2, nets.mu(s2)),
            "the next state s' (next_obs), not s": nets.q_target(b["obs"], nets.mu_target(b["obs"])),
            "the action of s' is the target actor's, not the stored action": nets.q_target(s2, b["act"])}
        hint = next((h for h, q in mistakes.items() if _same(out, b["rew"] + gamma * (1 - b["term"]) * q)), None)
        if hint is None and _same(out, b["rew"] + gamma * nets.q_target(s2, nets.mu_target(s2))):
            hint = "a terminated transition has no future: multiply gamma Q'(s', mu'(s')) by (1 - terminated)"
        return _say(False, f"case {case} (B = {B}, {int(b['term'].sum())} terminated): "
                           f"{hint or 'none of the usual mistakes explains it: recheck each factor of the target, '}"
                           f"{'' if hint else 'which state, which actor and which critic, and where gamma applies'}")
    return _say(True, "your targets equal r + gamma (1 - terminated) Q'(s', mu'(s')) on 4 random batches")
