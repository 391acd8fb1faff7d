"""The exercises where the student writes the mechanism a lesson teaches. Each check calls the student's function on
randomized inputs, compares it with the project's own function (or a property where there is no one answer), and on
failure prints the failing case and a hint for the likely mistake, never the expected output. It returns True or
False, so tests/test_checks.py runs every check against a solution and against plausible wrong implementations.

    01 gae(fn)              fn(rewards, values, next_values, terminated, ends, gamma, lam) -> (T,) advantages
    03 band_filter(fn)      fn(starts, returns, r_min, r_max) -> the starts Alg. 1, l. 11 keeps
    04 matching(fn)         fn(m, rng) -> a random perfect matching of m learners into m/2 pairs (l. 16)
    04 critic_swap(fn)      fn(agent_a, agent_b) exchanges the two critics (l. 17)
    06 swap_schedule(fn)    fn(iterations, K) -> the iterations at which PRCG swaps (l. 15)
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
                        "compute delta_t = r_t + gamma V(s_{t+1}) (1 - terminated_t) - V(s_t), then sum backwards "
                        "from each episode's last step")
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
        R[0], R[1], R[2] = r_min, r_max, np.nan  # the edges and a start no episode used
        out, why = _call(fn, starts.copy(), R.copy(), float(r_min), float(r_max))
        if why:
            return _say(False, why)
        ref = rcg.select_starts(starts, R, r_min, r_max)
        out_a = np.asarray(out)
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
        return _say(False, "learner 0 had the same partner under 300 seeds: the matching must be random (a random "
                           "permutation, taken two by two)")
    if min(seen.get(j, 0) for j in range(1, m)) < 300 / (m - 1) / 3:
        return _say(False, f"learner 0's partners under 300 seeds: {dict(sorted(seen.items()))}; in a uniformly "
                           "random matching each of the others is about equally likely")
    return _say(True, f"300 seeds: always a perfect matching, repeatable from its seed, learner 0's partner spread over "
                      f"all {m - 1} others")


def critic_swap(fn) -> bool:
    """fn(agent_a, agent_b) exchanges critics with their Adam state (ppo.Agent's critic and critic_opt); the actors
    and their optimizers stay."""
    import torch

    from prcg_minimal import ppo

    cfg = ppo.PPOConfig.tiny()
    a, b = (ppo.make_agent(3, 2, cfg, torch.Generator().manual_seed(s)) for s in (0, 1))
    before = {k: (id(getattr(a, k)), id(getattr(b, k))) for k in ("actor", "critic", "actor_opt", "critic_opt")}
    _, why = _call(fn, a, b)
    if why:
        return _say(False, why)
    after = {k: (id(getattr(a, k)), id(getattr(b, k))) for k in before}
    if after["critic"] != before["critic"][::-1]:
        same = after["critic"] == before["critic"]
        return _say(False, "the critics did not move" if same else
                    "after the swap, a holds b's critic and b holds a's: exchange the objects, do not copy or merge")
    if after["actor"] != before["actor"] or after["actor_opt"] != before["actor_opt"]:
        return _say(False, "the actors (and their optimizers) stay where they are: PRCG swaps critics only")
    if after["critic_opt"] != before["critic_opt"][::-1]:
        return _say(False, "a critic's Adam state (critic_opt) must travel with it, or the moved critic trains on its "
                           "partner's moments")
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
