"""The PPO update of m actor-critic pairs in one batched pass: a leading model axis, hand-written gradients.

Project dependencies: prcg_minimal.ppo (copy ppo.py beside this file; the import falls back to `ppo`).

ppo.ppo_update runs one model's E epochs of minibatch steps through autograd. That is the reading path;
this file computes the same numbers faster, for m models at once (m = 1 included):
- stacked weights. The m models' parameters live side by side in one flat buffer theta (m, P): actor
  [W1^T, b1, W2^T, b2, W3^T, b3, log_std] then critic [W1^T, b1, ...], each a view of it, so
      h_{l+1} = act(baddbmm(b_l, h_l, W_l^T)),   h: (m, B, width)
  does all m minibatch steps in one call per layer;
- hand-written backward. An MLP with tanh/relu/identity activations and the two PPO losses have short
  closed-form gradients, so no autograd graph is built: on these small networks the graph and the
  optimizer's bookkeeping, not the arithmetic, were most of the update's time (benchmarks/prcg_walltime.py);
- one Adam step. Adam is elementwise, so one Adam over theta is exactly 2m Adams (actor and critic of each
  model; all share lr, betas and eps), provided the models have taken the same number of steps (asserted).
Nothing else changes: each model keeps its own batch, advantage normalization, minibatch permutation (its
own generator) and observation normalizers (frozen during the update, so the normalized observations are
computed once). The per-model Agents stay the source of truth: parameters and Adam moments are gathered
into theta before the update and scattered back after it, so swaps, checkpoints and resume are untouched.
The result equals m calls of ppo.ppo_update up to float rounding (tested, atol 1e-5).

The gradients (per model; B the minibatch size; a the action, A the advantage, z = (a - mu) / std):
    logp = sum_i (-z_i^2 / 2 - log_std_i) - const,  r = exp(logp - logp_old)
    L_pi = -mean(min(r A, clip(r, 1-eps, 1+eps) A)) - c_ent * sum_i log_std_i          (entropy up to const)
    dL_pi/dlogp = -r A [r A <= clip(r) A] / B      (the clipped branch has zero gradient where it is the min;
                                                    where both are equal, autograd's min and clamp also give r A)
    dlogp/dmu = z / std,   dlogp/dlog_std = z^2 - 1,   dL_V/dV = 2 (V - R) / B
and through each layer h' = act(h W + b), given g = dL/dh':  g <- g act'(h');  dW = h^T g,  db = sum_B g,
dL/dh = g W^T   (act' from the output: tanh 1 - h'^2, relu [h' > 0], identity 1).

Requires equal batch lengths (rcg.py collects exactly batch_steps per model) and equal shapes.
"""
from __future__ import annotations

import math

import numpy as np
import torch
from torch import nn

try:
    from prcg_minimal import ppo
except ImportError:  # copied beside ppo.py
    import ppo

_ACTS = {nn.Tanh: "tanh", nn.ReLU: "relu", nn.Identity: "identity"}
_LOG_2PI_E = 0.5 * math.log(2 * math.pi * math.e)


def _linears(seq: nn.Sequential) -> list:
    return [m for m in seq if isinstance(m, nn.Linear)]


def _act(name: str, z: torch.Tensor) -> torch.Tensor:
    return torch.tanh_(z) if name == "tanh" else torch.relu_(z) if name == "relu" else z


def _act_grad_(name: str, g: torch.Tensor, h: torch.Tensor) -> torch.Tensor:
    """g * act'(.) written from the activation's output h (in place on g)."""
    if name == "tanh":
        return g.sub_(g * h * h)  # g (1 - h^2), without the temporary 1 - h^2
    if name == "relu":
        return g.mul_(h > 0)
    return g


class _Flat:
    """The actor and critic parameters of m agents in one buffer theta (m, P), with a view per tensor.

    Source tensors (per agent) in order: actor Linear weights/biases, log_std, critic Linear weights/biases.
    Linear weights are stored transposed, (in, out), so that baddbmm's right operand is contiguous."""

    def __init__(self, agents: list):
        self.src = [[p for lin in _linears(a.actor.mu) for p in (lin.weight, lin.bias)] + [a.actor.log_std]
                    + [p for lin in _linears(a.critic.v) for p in (lin.weight, lin.bias)] for a in agents]
        n_actor = 2 * len(_linears(agents[0].actor.mu))
        kinds = ["W", "b"] * (n_actor // 2) + ["log_std"] + ["W", "b"] * len(_linears(agents[0].critic.v))
        self.transposed = [kind == "W" for kind in kinds]
        self.shapes = [tuple(self._t(k, p).shape) for k, p in enumerate(self.src[0])]
        sizes = [int(np.prod(s)) for s in self.shapes]
        self.offsets = np.concatenate([[0], np.cumsum(sizes)]).tolist()
        m, P = len(agents), self.offsets[-1]
        self.split = self.offsets[n_actor + 1]  # theta[:, :split] is the actor (incl. log_std), the rest the critic
        with torch.no_grad():
            self.theta = torch.cat([torch.cat([self._t(k, p.detach()).reshape(1, -1) for k, p in enumerate(src)], 1)
                                    for src in self.src], 0).contiguous()
        self.grad = torch.zeros(m, P)
        self.p, self.g = self._views(self.theta), self._views(self.grad)
        self.actor_p, self.critic_p = self.p[:n_actor], self.p[n_actor + 1:]
        self.actor_g, self.critic_g = self.g[:n_actor], self.g[n_actor + 1:]
        self.log_std, self.log_std_g = self.p[n_actor], self.g[n_actor]        # (m, A)

    def _t(self, k: int, x: torch.Tensor) -> torch.Tensor:
        return x.T if self.transposed[k] else x

    def _views(self, buf: torch.Tensor) -> list:
        m = buf.shape[0]
        return [buf[:, a:b].view(m, *s) for a, b, s in zip(self.offsets[:-1], self.offsets[1:], self.shapes)]

    def gather_adam(self, opts: list) -> tuple:
        """(step, exp_avg, exp_avg_sq) over theta from the agents' actor and critic Adams (equal step counts)."""
        per = []  # per agent: the state of each source tensor, from whichever optimizer owns it
        for (aopt, copt), src in zip(opts, self.src):
            st = {**aopt.state, **copt.state}
            per.append([st.get(p, {}) for p in src])
        steps = {float(s.get("step", 0)) for row in per for s in row}
        if len(steps) != 1:
            raise ValueError(f"stacked update needs models with equal Adam step counts; got {sorted(steps)}")
        if steps == {0.0}:
            return 0.0, torch.zeros_like(self.theta), torch.zeros_like(self.theta)
        moments = [torch.cat([torch.cat([self._t(k, s[k][key]).reshape(1, -1) for k in range(len(s))], 1)
                              for s in per], 0) for key in ("exp_avg", "exp_avg_sq")]
        return steps.pop(), *moments

    @torch.no_grad()
    def scatter(self, opts: list, step: float, exp_avg: torch.Tensor, exp_avg_sq: torch.Tensor) -> None:
        """Write the parameters and Adam moments back into the m agents' tensors and optimizers."""
        ea, eq = self._views(exp_avg), self._views(exp_avg_sq)
        for n, ((aopt, copt), src) in enumerate(zip(opts, self.src)):
            owner = {p: aopt for g in aopt.param_groups for p in g["params"]}
            for k, p in enumerate(src):
                p.copy_(self._t(k, self.p[k][n]))
                opt = owner.get(p, copt)
                opt.state[p] = {"step": torch.tensor(step), "exp_avg": self._t(k, ea[k][n]).contiguous(),
                                "exp_avg_sq": self._t(k, eq[k][n]).contiguous()}


def _forward(params: list, acts: list, x: torch.Tensor) -> tuple:
    """The MLP's activations [x, h_1, ..., out] and the folded product V (or None).

    params [W1^T, b1, ...] with W^T (m, in, out); x (m, B, in). Trap, and the main saving: where the last
    hidden layer is linear (the paper's "linear after the second"), out = (h W^T + b) W_o^T + b_o
    = h V + c with V = W^T W_o^T (in, out_dim) and c = b W_o^T + b_o, so the (B, 256) x (256, 256) product is
    never formed: V costs 256 x 256 x out_dim once per step instead of B x 256 x 256, and the backward below
    needs only rank-out_dim products too. Same function, same gradients; float rounding differs."""
    L = len(params) // 2
    fold = L >= 2 and acts[L - 2] == "identity"
    hs = [x]
    for k in range(L - 2 if fold else L):
        h = torch.baddbmm(params[2 * k + 1][:, None], hs[-1], params[2 * k])
        hs.append(_act(acts[k], h) if k < len(acts) else h)
    if not fold:
        return hs, None
    W, b, W_o, b_o = params[-4:]
    V = torch.bmm(W, W_o)                                            # (m, in, out_dim)
    hs.append(torch.baddbmm(torch.baddbmm(b_o[:, None], b[:, None], W_o), hs[-1], V))
    return hs, V


def _backward(params: list, grads: list, acts: list, hs: list, V, g: torch.Tensor) -> None:
    """Write dL/dW^T and dL/db of every layer into `grads` (views of the flat gradient); g = dL/d out."""
    L = len(params) // 2
    last = L - 1
    if V is not None:  # the folded last two layers: h2 = h W + b, out = h2 W_o + b_o (W, W_o stored as W^T)
        W, b, W_o = params[-4], params[-3], params[-2]
        S, g_sum = torch.bmm(hs[-2].transpose(1, 2), g), g.sum(1)   # h^T g (m, in, out_dim); (m, out_dim)
        grads[-1].copy_(g_sum)                                       # db_o
        torch.baddbmm(b[:, :, None] * g_sum[:, None], W.transpose(1, 2), S, out=grads[-2])  # dW_o = h2^T g
        torch.bmm(S, W_o.transpose(1, 2), out=grads[-4])             # dW = h^T (g W_o)
        grads[-3].copy_(torch.bmm(g_sum[:, None], W_o.transpose(1, 2))[:, 0])                # db = sum_B g W_o
        last = L - 3
        if last < 0:
            return
        g = torch.bmm(g, V.transpose(1, 2))                          # dL/dh = g (W W_o)^T
    for k in reversed(range(last + 1)):
        if k < len(acts):
            g = _act_grad_(acts[k], g, hs[k + 1])
        torch.bmm(hs[k].transpose(1, 2), g, out=grads[2 * k])
        torch.sum(g, 1, out=grads[2 * k + 1])
        if k > 0:
            g = torch.bmm(g, params[2 * k].transpose(1, 2))


def _clip_grad_per_model(grad: torch.Tensor, max_norm: float) -> None:
    """grad (m, P') of one network kind: scale each model's row to norm <= max_norm (nn.utils.clip_grad_norm_)."""
    scale = (max_norm / (grad.norm(dim=1, keepdim=True) + 1e-6)).clamp(max=1.0)
    grad.mul_(scale)


def _norm_obs(nets: list, obs: torch.Tensor) -> torch.Tensor:
    """obs (m, T, D) through each model's own (frozen) normalizer."""
    norms = [net.norm for net in nets]
    if not norms[0].enabled:
        return obs
    mean = torch.stack([nm.mean for nm in norms]).float()[:, None]
    std = torch.stack([torch.sqrt(nm.var.float() + 1e-8) for nm in norms])[:, None]
    return ((obs - mean) / std).clamp(-norms[0].clip, norms[0].clip)


@torch.no_grad()
def ppo_update_stacked(agents: list, batches: list, cfg: ppo.PPOConfig, gens: list,
                       lr_frac: float = 1.0) -> list:
    """m ppo.ppo_update calls in one batched pass; returns the m stats dicts."""
    m = len(agents)
    T = batches[0].obs.shape[0]
    if any(b.obs.shape[0] != T for b in batches):
        raise ValueError(f"stacked update needs equal batch lengths; got {[b.obs.shape[0] for b in batches]}")
    advs, rets = [], []
    for a, b in zip(agents, batches):
        if b.values is None:
            ppo.evaluate_values(a.critic, b, cfg.bootstrap_truncation)
        adv, ret = ppo.gae(b.rewards, b.values, b.next_values, b.terminated, b.ends, cfg.gamma, cfg.lam)
        if cfg.adv_norm:
            adv = (adv - adv.mean()) / (adv.std(unbiased=False) + 1e-8)
        advs.append(adv), rets.append(ret)
    obs = torch.stack([b.obs for b in batches])                                          # (m, T, D)
    x_actor, x_critic = _norm_obs([a.actor for a in agents], obs), _norm_obs([a.critic for a in agents], obs)
    act, logp_old = torch.stack([b.actions for b in batches]), torch.stack([b.logp for b in batches])
    adv, ret = torch.stack(advs), torch.stack(rets)                                      # (m, T)
    acts = [_ACTS[type(layer)] for layer in agents[0].actor.mu if not isinstance(layer, nn.Linear)]
    fl = _Flat(agents)
    opts = [(a.actor_opt, a.critic_opt) for a in agents]
    lr = cfg.lr * lr_frac
    for pair in opts:
        for o in pair:
            for g in o.param_groups:
                g["lr"] = lr  # keep the agents' own optimizers in step with the schedule
    (beta1, beta2), eps = agents[0].actor_opt.param_groups[0]["betas"], agents[0].actor_opt.param_groups[0]["eps"]
    step, exp_avg, exp_avg_sq = fl.gather_adam(opts)
    # one fused Adam over theta: a single pass over parameters, gradient and both moments per step
    fl.theta.grad = fl.grad
    adam = torch.optim.Adam([fl.theta], lr=lr, betas=(beta1, beta2), eps=eps, fused=True)
    adam.state[fl.theta] = {"step": torch.tensor(float(step)), "exp_avg": exp_avg, "exp_avg_sq": exp_avg_sq}
    rows = torch.arange(m)[:, None]
    stats = {k: [] for k in ("policy_loss", "value_loss", "entropy", "approx_kl", "clip_frac")}
    for _ in range(cfg.epochs):
        perms = torch.stack([torch.randperm(T, generator=g) for g in gens])  # (m, T): each model its own order
        # one gather per epoch; the minibatches are then contiguous slices (views) of the shuffled tensors
        xa_e, xc_e, a_e, lo_e, ad_e, r_e = (x[rows, perms] for x in (x_actor, x_critic, act, logp_old, adv, ret))
        for i in range(0, T, cfg.minibatch):
            sl = slice(i, i + cfg.minibatch)
            B = a_e[:, sl].shape[1]
            # actor: Gaussian log-likelihood, ratio, clipped surrogate and its gradient
            hs, Va = _forward(fl.actor_p, acts, xa_e[:, sl])                     # hs[-1] = mu (m, B, A)
            inv_std = torch.exp(-fl.log_std)[:, None]                          # (m, 1, A)
            z = (a_e[:, sl] - hs[-1]) * inv_std                                # (m, B, A)
            logp = (-0.5 * z * z - fl.log_std[:, None]).sum(-1) - 0.5 * math.log(2 * math.pi) * z.shape[-1]
            lr_ = logp - lo_e[:, sl]                                           # log ratio (m, B)
            ratio, a_mb = torch.exp(lr_), ad_e[:, sl]
            surr, surr_clip = ratio * a_mb, ratio.clamp(1 - cfg.clip, 1 + cfg.clip) * a_mb
            pl = -torch.minimum(surr, surr_clip).mean(1)                      # (m,)
            ent = (fl.log_std + _LOG_2PI_E).sum(-1)                            # (m,), before this step
            dlogp = surr.mul_(surr <= surr_clip).div_(-B)                      # dL/dlogp (m, B)
            torch.sum(dlogp[..., None] * (z * z - 1), 1, out=fl.log_std_g).sub_(cfg.ent_coef)
            _backward(fl.actor_p, fl.actor_g, acts, hs, Va, dlogp[..., None] * z * inv_std)
            # critic: squared error to the lambda-returns
            hc, Vc = _forward(fl.critic_p, acts, xc_e[:, sl])
            err = hc[-1].squeeze(-1) - r_e[:, sl]                              # (m, B)
            vl = (err * err).mean(1)
            _backward(fl.critic_p, fl.critic_g, acts, hc, Vc, (err * (2 / B))[..., None])
            if cfg.max_grad_norm > 0:  # each network of each model on its own, as ppo_update does
                _clip_grad_per_model(fl.grad[:, :fl.split], cfg.max_grad_norm)
                _clip_grad_per_model(fl.grad[:, fl.split:], cfg.max_grad_norm)
            adam.step()
            stats["approx_kl"].append(((ratio - 1) - lr_).mean(1))
            stats["clip_frac"].append(((ratio - 1).abs() > cfg.clip).float().mean(1))
            stats["policy_loss"].append(pl), stats["value_loss"].append(vl), stats["entropy"].append(ent)
    fl.scatter(opts, float(adam.state[fl.theta]["step"]), exp_avg, exp_avg_sq)
    means = {k: torch.stack(v).double().mean(0).tolist() for k, v in stats.items()}  # (m,) each
    out = []
    for n, (a, b) in enumerate(zip(agents, batches)):
        row = {k: float(v[n]) for k, v in means.items()}
        var = float(rets[n].var())
        row["explained_var"] = float(1 - (rets[n] - b.values).var() / var) if var > 0 else float("nan")
        a.actor.norm.update(b.obs)
        a.critic.norm.update(b.obs)
        out.append(row)
    return out


def update_learners(learners: list, lr_frac: float) -> list:
    """Alg. 1, l. 13-14 for m rcg.RCGLearner at once (swap.step's `update`): ppo_update_stacked on their batches
    and generators, in place of each learner's own RCGLearner.update."""
    ups = ppo_update_stacked([ln.agent for ln in learners], [ln.batch for ln in learners], learners[0].ppo_cfg,
                             [ln.gen for ln in learners], lr_frac)
    for ln in learners:
        ln.batch = None
    return ups
