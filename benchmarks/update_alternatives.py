"""The PPO update of m actor-critic pairs, written five ways, timed side by side on one thread.

Before the update is rewritten as one code path, this measures its candidates on the same inputs: m models of
the KUKA tasks' shape (19 observations, 7 actions, 256-256 networks with tanh then identity, PPOConfig's paper
defaults), each with its own batch of 2056 steps, one update = 10 epochs x 33 minibatches of 64 = 330 steps.

    separate     m calls of ppo.ppo_update (autograd, one fused Adam per network): the reading path today
    torch.func   stack_module_state + functional_call + vmap(grad(loss)) over the m models, one Adam over the
                 stacked parameters
    batched      one autograd pass over stacked weights (m, in, out) with baddbmm, the m losses summed (the
                 models share no parameter, so each gets its own gradient), one fused Adam over them
    batched+fold the same, with the identity second hidden layer folded into the output layer in the forward
                 (out = h (W2 W3) + (b2 W3 + b3)); autograd differentiates the fold
    +flat        the same, every stacked tensor a view of one (m, P) leaf: Adam steps one buffer
    hand-written the pinned commit's fast/stacked.ppo_update_stacked: stacked weights, the gradients written out,
                 the same fold

Each candidate starts from copies of the same m agents and batches and draws its minibatches from copies of
the same generators; after one update every candidate's parameters are compared with `separate`'s (max abs
difference), so a timing is only reported for an update that computes the same numbers. Adam is elementwise: one
Adam over stacked tensors is m Adams (tests/test_stacked.py holds the hand-written one to ppo_update).

    git worktree add ../pinned 8ba9314     # the hand-written update lives at the pinned commit
    python benchmarks/update_alternatives.py --pinned ../pinned [--m 4] [--repeats 3] [--out ...csv]

Prints the median CPU seconds per update (round-robin repeats) and each candidate's ratio to `separate` and
to `hand-written`.
"""
from __future__ import annotations

import argparse
import copy
import csv
import platform
import time
from pathlib import Path

import numpy as np
import torch
from torch import nn

from prcg_minimal import ppo

OBS, ACT, T = 19, 7, 2056


def make_inputs(m: int, cfg: ppo.PPOConfig, seed: int = 0) -> tuple[list, list, list]:
    """m agents, m batches (random but shaped like a rollout, values filled) and m generators."""
    agents = [ppo.make_agent(OBS, ACT, cfg, torch.Generator().manual_seed(seed + n)) for n in range(m)]
    g = torch.Generator().manual_seed(seed + 100)
    batches = []
    for a in agents:
        obs, act = torch.randn(T, OBS, generator=g), torch.randn(T, ACT, generator=g)
        ends = torch.rand(T, generator=g) < 0.1
        ends[-1] = True
        with torch.no_grad():
            logp = a.actor.log_prob(obs, act)
        b = ppo.Batch(obs, act, logp, (torch.rand(T, generator=g) < 0.05).float(), torch.zeros(T, dtype=torch.bool),
                      ends, obs.clone(), torch.zeros(T, dtype=torch.bool))
        ppo.evaluate_values(a.critic, b, cfg.bootstrap_truncation)
        batches.append(b)
    return agents, batches, [torch.Generator().manual_seed(seed + 200 + n) for n in range(m)]


def _prepared(agents, batches, cfg):
    """(normalized actor obs, critic obs, actions, old log-probs, advantages, returns), each (m, T, ...)."""
    advs, rets = [], []
    for b in batches:
        adv, ret = ppo.gae(b.rewards, b.values, b.next_values, b.terminated, b.ends, cfg.gamma, cfg.lam)
        advs.append((adv - adv.mean()) / (adv.std(unbiased=False) + 1e-8)), rets.append(ret)
    with torch.no_grad():
        x_a = torch.stack([a.actor.norm(b.obs) for a, b in zip(agents, batches)])
        x_c = torch.stack([a.critic.norm(b.obs) for a, b in zip(agents, batches)])
    return (x_a, x_c,
            torch.stack([b.actions for b in batches]), torch.stack([b.logp for b in batches]), torch.stack(advs),
            torch.stack(rets))


def _minibatches(data, gens, cfg):
    """Every minibatch of the update, as ppo_update draws them: per epoch one permutation per model (its own
    generator), then slices of B; yields [actor obs, critic obs, a, log pi_old, A, G], each (m, B, ...)."""
    rows = torch.arange(len(gens))[:, None]
    for _ in range(cfg.epochs):
        perm = torch.stack([torch.randperm(T, generator=g) for g in gens])
        e = [x[rows, perm] for x in data]
        for i in range(0, T, cfg.minibatch):
            yield [x[:, i:i + cfg.minibatch] for x in e]


def _losses(mu, log_std, v, act, logp_old, adv, ret, clip):
    """Per-model PPO loss summed over the models: mu (m, B, A), log_std (m, A), v (m, B)."""
    logp = ppo.gaussian_log_prob(act, mu, log_std[:, None])
    ratio = torch.exp(logp - logp_old)
    pl = -torch.min(ratio * adv, ratio.clamp(1 - clip, 1 + clip) * adv).mean(-1)
    return (pl + ((v - ret) ** 2).mean(-1)).sum()


def update_separate(agents, batches, gens, cfg):
    """PPO's update model by model, as it is defined: nn.Module forward, autograd, each network's own fused Adam."""
    for a, b, g in zip(agents, batches, gens):
        adv, ret = ppo.gae(b.rewards, b.values, b.next_values, b.terminated, b.ends, cfg.gamma, cfg.lam)
        adv = (adv - adv.mean()) / (adv.std(unbiased=False) + 1e-8)
        for _ in range(cfg.epochs):
            perm = torch.randperm(T, generator=g)
            for i in range(0, T, cfg.minibatch):
                idx = perm[i:i + cfg.minibatch]
                logp = a.actor.log_prob(b.obs[idx], b.actions[idx])
                pl = ppo.clipped_surrogate(logp, b.logp[idx], adv[idx], cfg.clip)
                vl = ((a.critic(b.obs[idx]) - ret[idx]) ** 2).mean()
                a.actor_opt.zero_grad(set_to_none=True), a.critic_opt.zero_grad(set_to_none=True)
                (pl + vl).backward()
                a.actor_opt.step(), a.critic_opt.step()


def update_one_path(agents, batches, gens, cfg):
    ppo.ppo_update(agents, batches, cfg, gens)


HAND_WRITTEN = {}  # the pinned commit's fast/stacked.py, loaded by --pinned


def load_hand_written(pinned: str) -> None:
    """fast/stacked.py of a worktree of the pinned commit (the figure runs' hand-written update), loaded by path;
    it runs on this tree's agents through this tree's ppo (the Agent layout and the functions it calls are alike)."""
    import importlib.util

    path = Path(pinned) / "prcg_minimal" / "fast" / "stacked.py"
    if not path.exists():
        raise FileNotFoundError(f"--pinned {pinned}: no prcg_minimal/fast/stacked.py (a worktree of 8ba9314?)")
    spec = importlib.util.spec_from_file_location("pinned_stacked", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    HAND_WRITTEN["update"] = mod.ppo_update_stacked


def update_hand_written(agents, batches, gens, cfg):
    HAND_WRITTEN["update"](agents, batches, cfg, gens)


def _stack_linears(seq):
    lins = [m for m in seq if isinstance(m, nn.Linear)]
    return lins


def update_batched(agents, batches, gens, cfg, fold: bool = False, flat: bool = False):
    """One autograd pass over stacked weights; the parameters copied back into the agents at the end. flat: every
    stacked tensor a view of one (m, P) leaf, so that Adam steps one buffer (as the hand-written update does)."""
    xa, xc, act, lo, adv, ret = _prepared(agents, batches, cfg)
    acts = [type(layer) for layer in agents[0].actor.mu if not isinstance(layer, nn.Linear)]
    nets = {"mu": [a.actor.mu for a in agents], "v": [a.critic.v for a in agents]}
    # weights in nn.Linear's own (out, in) layout, (m, out, in) stacked: the fold's product W3 W2 then has a wide
    # output, (m, 7, 256); in (in, out) layout it would be (m, 256, 7), about 4x slower on one thread
    W = {k: [torch.stack([_stack_linears(s)[i].weight.detach() for s in seqs]).requires_grad_()
             for i in range(len(_stack_linears(seqs[0])))] for k, seqs in nets.items()}
    B_ = {k: [torch.stack([_stack_linears(s)[i].bias.detach()[None] for s in seqs]).requires_grad_()
              for i in range(len(_stack_linears(seqs[0])))] for k, seqs in nets.items()}
    log_std = torch.stack([a.actor.log_std.detach() for a in agents]).requires_grad_()
    params = W["mu"] + B_["mu"] + W["v"] + B_["v"] + [log_std]
    if flat:
        theta = torch.cat([p.detach().reshape(len(agents), -1) for p in params], 1).requires_grad_()
        opt = torch.optim.Adam([theta], lr=cfg.lr, eps=cfg.adam_eps, fused=True)
        sizes = [p[0].numel() for p in params]
        shapes = [p.shape for p in params]
        n_w = [len(W["mu"]), len(B_["mu"]), len(W["v"]), len(B_["v"])]

        def views():
            vs = [c.view(shp) for c, shp in zip(theta.split(sizes, 1), shapes)]
            cut = np.cumsum([0] + n_w).tolist()
            ws = {"mu": vs[cut[0]:cut[1]], "v": vs[cut[2]:cut[3]]}
            return ws, {"mu": vs[cut[1]:cut[2]], "v": vs[cut[3]:cut[4]]}, vs[-1]
    else:
        opt = torch.optim.Adam(params, lr=cfg.lr, eps=cfg.adam_eps, fused=True)

        def views():
            return W, B_, log_std

    def mlp(ws, bs, x):
        n = len(ws)
        if fold and n >= 3 and acts[n - 2] is nn.Identity:
            for k in range(n - 2):
                x = torch.baddbmm(bs[k], x, ws[k].transpose(1, 2))
                x = torch.tanh(x) if acts[k] is nn.Tanh else torch.relu(x) if acts[k] is nn.ReLU else x
            v_t = torch.bmm(ws[-1], ws[-2])                      # (m, out, in): W3 W2
            c = torch.baddbmm(bs[-1], bs[-2], ws[-1].transpose(1, 2))
            return torch.baddbmm(c, x, v_t.transpose(1, 2))
        for k in range(n):
            x = torch.baddbmm(bs[k], x, ws[k].transpose(1, 2))
            if k < n - 1:
                x = torch.tanh(x) if acts[k] is nn.Tanh else torch.relu(x) if acts[k] is nn.ReLU else x
        return x

    for e in _minibatches((xa, xc, act, lo, adv, ret), gens, cfg):
        w_, b_, ls = views()
        mu = mlp(w_["mu"], b_["mu"], e[0])
        v = mlp(w_["v"], b_["v"], e[1]).squeeze(-1)
        loss = _losses(mu, ls, v, *e[2:], cfg.clip)
        opt.zero_grad(set_to_none=True)
        loss.backward()
        opt.step()
    w_, b_, ls = views()
    _write_back(agents, w_, b_, ls)


def update_torch_func(agents, batches, gens, cfg):
    """vmap(grad(loss)) over the m models' stacked module states; one Adam over the stacked parameters."""
    from torch.func import functional_call, grad, stack_module_state, vmap

    xa, xc, act, lo, adv, ret = _prepared(agents, batches, cfg)
    pa, _ = stack_module_state([a.actor.mu for a in agents])
    pc, _ = stack_module_state([a.critic.v for a in agents])
    log_std = torch.stack([a.actor.log_std.detach() for a in agents])
    pa = {k: v.detach().requires_grad_() for k, v in pa.items()}
    pc = {k: v.detach().requires_grad_() for k, v in pc.items()}
    log_std.requires_grad_()
    base_a, base_c = copy.deepcopy(agents[0].actor.mu).to("meta"), copy.deepcopy(agents[0].critic.v).to("meta")

    def loss(pa_, pc_, ls, x_a, x_c, a_, lo_, ad_, r_):
        mu = functional_call(base_a, pa_, (x_a,))
        v = functional_call(base_c, pc_, (x_c,)).squeeze(-1)
        logp = ppo.gaussian_log_prob(a_, mu, ls)
        ratio = torch.exp(logp - lo_)
        pl = -torch.min(ratio * ad_, ratio.clamp(1 - cfg.clip, 1 + cfg.clip) * ad_).mean()
        return pl + ((v - r_) ** 2).mean()

    g_fn = vmap(grad(loss, argnums=(0, 1, 2)))
    params = list(pa.values()) + list(pc.values()) + [log_std]
    opt = torch.optim.Adam(params, lr=cfg.lr, eps=cfg.adam_eps, fused=True)
    for e in _minibatches((xa, xc, act, lo, adv, ret), gens, cfg):
        ga, gc, gl = g_fn(pa, pc, log_std, *e)
        for p, g in zip(params, list(ga.values()) + list(gc.values()) + [gl]):
            p.grad = g
        opt.step()
    with torch.no_grad():
        for n, a in enumerate(agents):
            a.actor.mu.load_state_dict({k: v[n] for k, v in pa.items()})
            a.critic.v.load_state_dict({k: v[n] for k, v in pc.items()})
            a.actor.log_std.copy_(log_std[n])


@torch.no_grad()
def _write_back(agents, W, B_, log_std):
    for n, a in enumerate(agents):
        for key, seq in (("mu", a.actor.mu), ("v", a.critic.v)):
            for lin, w, b in zip(_stack_linears(seq), W[key], B_[key]):
                lin.weight.copy_(w[n]), lin.bias.copy_(b[n, 0])
        a.actor.log_std.copy_(log_std[n])


CANDIDATES = {"separate": update_separate, "torch.func": update_torch_func, "batched": update_batched,
              "ppo.ppo_update": update_one_path,
              "batched+fold+flat": lambda *a: update_batched(*a, fold=True, flat=True),
              "hand-written": update_hand_written}


def _flat(agents) -> torch.Tensor:
    return torch.cat([p.detach().reshape(-1) for a in agents for p in (*a.actor.parameters(), *a.critic.parameters())])


def measure(m: int, repeats: int) -> list:
    torch.set_num_threads(1)
    cfg = ppo.PPOConfig()
    agents0, batches0, gens0 = make_inputs(m, cfg)
    times, flats = {name: [] for name in CANDIDATES}, {}
    for r in range(repeats):  # round-robin, so that a change in the host's load touches every candidate alike
        for name, fn in CANDIDATES.items():
            agents, batches = copy.deepcopy(agents0), copy.deepcopy(batches0)
            gens = [torch.Generator().set_state(g.get_state()) for g in gens0]
            t0 = time.process_time()  # CPU time: a second process on the other core disturbs it less than wall time
            fn(agents, batches, gens, cfg)
            times[name].append(time.process_time() - t0)
            flats[name] = _flat(agents)
        print(f"repeat {r + 1}/{repeats}: " + ", ".join(f"{k} {v[-1]:.2f}" for k, v in times.items()), flush=True)
    ref = flats["separate"]
    out = [{"candidate": name, "m": m, "update_cpu_s": float(np.median(t)),
            "max_abs_diff_vs_separate": float((flats[name] - ref).abs().max())} for name, t in times.items()]
    sep = out[0]["update_cpu_s"]
    hand = next(r["update_cpu_s"] for r in out if r["candidate"] == "hand-written")
    for r in out:
        r["vs_separate"], r["vs_hand_written"] = r["update_cpu_s"] / sep, r["update_cpu_s"] / hand
        r["host"] = f"{platform.processor() or platform.machine()}, torch {torch.__version__}, 1 thread"
    return out


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--m", type=int, default=4)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--out", default="results/update_alternatives.csv")
    ap.add_argument("--pinned", required=True, help="a git worktree of the pinned commit 8ba9314 (its hand-written "
                    "update is the one measured against): git worktree add ../pinned 8ba9314")
    args = ap.parse_args(argv)
    if args.m < 1 or args.repeats < 1:
        raise ValueError(f"--m and --repeats must be >= 1; got {args.m}, {args.repeats}")
    load_hand_written(args.pinned)
    rows = measure(args.m, args.repeats)
    print(f"\n{'candidate':17s} {'CPU s/update':>12s} {'x separate':>11s} {'x hand-written':>15s} {'max |diff|':>11s}")
    for r in rows:
        print(f"{r['candidate']:17s} {r['update_cpu_s']:12.3f} {r['vs_separate']:11.2f} {r['vs_hand_written']:15.2f} "
              f"{r['max_abs_diff_vs_separate']:11.1e}")
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    with open(args.out, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)


def update_own_params(agents, batches, gens, cfg):
    """Batched + fold with no copies: each step stacks the agents' own parameters inside the graph, so the backward
    fills each agent's .grad and its own two Adams step (2m optimizer steps per minibatch)."""
    xa, xc, act, lo, adv, ret = _prepared(agents, batches, cfg)
    acts = list(cfg.activations)
    lins = lambda seq: [m for m in seq if isinstance(m, nn.Linear)]  # noqa: E731

    def mlp(seqs, x):
        layers = list(zip(*[lins(s) for s in seqs]))      # per layer: the m Linears
        w = [torch.stack([lin.weight for lin in layer]) for layer in layers]
        b = [torch.stack([lin.bias for lin in layer]) for layer in layers]
        return ppo.stacked_mlp(w, b, acts, x)

    for e in _minibatches((xa, xc, act, lo, adv, ret), gens, cfg):
        mu = mlp([a.actor.mu for a in agents], e[0])
        v = mlp([a.critic.v for a in agents], e[1]).squeeze(-1)
        log_std = torch.stack([a.actor.log_std for a in agents])
        loss = _losses(mu, log_std, v, *e[2:], cfg.clip)
        for a in agents:
            a.actor_opt.zero_grad(set_to_none=True), a.critic_opt.zero_grad(set_to_none=True)
        loss.backward()
        for a in agents:
            a.actor_opt.step(), a.critic_opt.step()


CANDIDATES["own params"] = update_own_params


if __name__ == "__main__":
    main()
