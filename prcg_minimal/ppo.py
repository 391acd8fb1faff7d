"""PPO from scratch: Gaussian actor and state-value critic with separate Adam optimizers.

Project dependencies: none (numpy and torch only). Copy this file alone into another project.

PRCG trains its actor-critic pairs with "the actor-critic style PPO algorithm as implemented in
OpenAI Baselines" (PRCG Sec. 5.1; Baselines `ppo1/pposgd_simple.py`). One PPO iteration:

    1  collect a batch of T env steps with the current actor (rollout storage: obs, action,
       log-prob, reward, and how each step ended: terminated / truncated / cut by the batch end)
    2  V(s_t) for every step and V(s_T) for every truncated or cut ending: one batched critic pass
    3  GAE (Schulman et al. 2016):  delta_t = r_t + gamma * V(s_{t+1}) * (1 - terminated_t) - V(s_t)
                                    A_t     = delta_t + gamma * lambda * (1 - end_t) * A_{t+1}
       lambda-returns  G_t = A_t + V(s_t)  (the critic's regression target)
    4  for E epochs, over shuffled minibatches of size B:
         ratio   = exp(log pi(a|s) - log pi_old(a|s))
         L_actor = -mean(min(ratio * A, clip(ratio, 1 - eps, 1 + eps) * A)) - c_ent * entropy
         L_critic = mean((V(s) - G)^2)
       each with its own Adam (a critic can be swapped with its optimizer state, PRCG Alg. 1 l. 17)
    5  update the observation normalizers with the batch (after the update: the stored log-probs
       stay exact for the first epoch)

Here: step 1's storage (Batch; numpy_policy, the actor the rollouts act with) and steps 2-5, for a
list of m models at once (one model is a list of one). The rollouts are the caller's: RCG's episodes
from chosen starts (lanes.collect_from_starts), plain PPO's (plain_ppo.collect). rcg.py also reads
`episode_returns_at_t0` (the lambda-return at t = 0) and sets `bootstrap_truncation=False` (the time
limit as the task's horizon: PRCG's finite-horizon R). Traps flagged in the code: the bootstrap on
truncation (never on termination); actions stored unclipped (the log-prob is of the sampled action);
torch's default initializers use the global RNG, so every weight is drawn from a given generator.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import torch
from torch import nn


# --------------------------------------------------------------------------------------------------
# Config
# --------------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class PPOConfig:
    """PPO hyperparameters: the paper's (PRCG Sec. 5.1), or Baselines ppo1's where it is silent."""

    hidden: tuple = (256, 256)
    """Hidden layer widths of actor and critic (PRCG Sec. 5.1: (256, 256))."""
    activations: tuple = ("tanh", "identity")
    """Activation after each hidden layer (PRCG Sec. 5.1: tanh, then linear)."""
    batch_steps: int = 2056
    """Env steps per iteration per model (PRCG Sec. 5.1 says 2056; Baselines used 2048)."""
    epochs: int = 10
    """Optimization epochs over each batch (Baselines ppo1 optim_epochs=10)."""
    minibatch: int = 64
    """Minibatch size (Baselines ppo1 optim_batchsize=64)."""
    lr: float = 3e-4
    """Adam step size for actor and critic (PRCG Sec. 5.1: 3e-4)."""
    lr_schedule: str = "linear"
    """'linear' decays lr to 0 over the run, 'constant' keeps it (Baselines run_mujoco: linear)."""
    adam_eps: float = 1e-5
    """Adam epsilon (Baselines ppo1: 1e-5)."""
    gamma: float = 0.99
    """Discount factor (PRCG Sec. 5.1: 0.99)."""
    lam: float = 0.95
    """GAE lambda (Baselines ppo1: 0.95)."""
    clip: float = 0.2
    """Clipping range epsilon of the surrogate (Baselines ppo1 clip_param=0.2)."""
    ent_coef: float = 0.0
    """Entropy bonus coefficient (Baselines ppo1 entcoeff=0.0)."""
    max_grad_norm: float = 0.0
    """Clip each network's gradient norm to this; 0 disables (Baselines ppo1 does not clip)."""
    init_log_std: float = 0.0
    """Initial state-independent log standard deviation of the Gaussian policy (Baselines: 0)."""
    obs_norm: bool = True
    """Running mean/std observation normalization owned by each network (Baselines ppo1 ob_rms)."""
    obs_clip: float = 5.0
    """Normalized observations are clipped to +-obs_clip (Baselines ppo1: 5)."""
    adv_norm: bool = True
    """Normalize advantages over the batch before the update (Baselines ppo1: yes)."""
    bootstrap_truncation: bool = True
    """Bootstrap V(s_T) where the time limit ends an episode. False makes the time limit the task's
    horizon (a finite-horizon return, as PRCG's R = E[sum_{t<=T} gamma^t r_t]; Baselines ppo1 did so
    too). An episode cut by the batch end is always bootstrapped."""

    def __post_init__(self):
        def need(ok, name, rng):
            if not ok:
                raise ValueError(f"PPOConfig.{name} must be {rng}; got {getattr(self, name)!r}")

        need(len(self.hidden) >= 1 and all(int(h) == h and h > 0 for h in self.hidden), "hidden",
             "a non-empty tuple of positive ints")
        need(len(self.activations) == len(self.hidden)
             and all(a in _ACTS for a in self.activations),
             "activations", f"one of {sorted(_ACTS)} per hidden layer")
        need(self.batch_steps >= 1, "batch_steps", ">= 1")
        need(self.epochs >= 1, "epochs", ">= 1")
        need(1 <= self.minibatch <= self.batch_steps, "minibatch",
             f"in [1, batch_steps={self.batch_steps}]")
        need(self.lr > 0 and math.isfinite(self.lr), "lr", "> 0")
        need(self.lr_schedule in ("linear", "constant"), "lr_schedule", "'linear' or 'constant'")
        need(self.adam_eps > 0, "adam_eps", "> 0")
        need(0 < self.gamma <= 1, "gamma", "in (0, 1]")
        need(0 <= self.lam <= 1, "lam", "in [0, 1]")
        need(0 < self.clip < 1, "clip", "in (0, 1)")
        need(self.ent_coef >= 0, "ent_coef", ">= 0")
        need(self.max_grad_norm >= 0, "max_grad_norm", ">= 0 (0 disables clipping)")
        need(self.obs_clip > 0, "obs_clip", "> 0")

    @classmethod
    def tiny(cls, **kw) -> PPOConfig:
        """A seconds-long preset for tests: small networks, small batches."""
        return cls(**{"hidden": (32, 32), "batch_steps": 256, "epochs": 4, "minibatch": 64, **kw})


_ACTS = {"tanh": nn.Tanh, "relu": nn.ReLU, "identity": nn.Identity}
_NP_ACTS = {"tanh": np.tanh, "relu": lambda h: np.maximum(h, 0), "identity": lambda h: h}


# --------------------------------------------------------------------------------------------------
# Networks: actor and critic are separate modules; each owns its observation normalizer
# --------------------------------------------------------------------------------------------------
class RunningNorm(nn.Module):
    """Running mean/variance of observations (parallel-variance update), in state_dict."""

    def __init__(self, dim: int, clip: float, enabled: bool):
        super().__init__()
        self.clip, self.enabled = clip, enabled
        self.register_buffer("mean", torch.zeros(dim, dtype=torch.float64))
        self.register_buffer("var", torch.ones(dim, dtype=torch.float64))
        self.register_buffer("count", torch.tensor(1e-4, dtype=torch.float64))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        if not self.enabled:
            return x
        z = (x - self.mean.to(x.dtype)) / torch.sqrt(self.var.to(x.dtype) + 1e-8)
        return z.clamp(-self.clip, self.clip)

    @torch.no_grad()
    def update(self, x: torch.Tensor) -> None:  # x: (N, dim)
        x = x.to(torch.float64)
        n, m, v = x.shape[0], x.mean(0), x.var(0, unbiased=False)
        tot = self.count + n
        delta = m - self.mean
        self.var.copy_((self.var * self.count + v * n + delta**2 * self.count * n / tot) / tot)
        self.mean.add_(delta * n / tot)
        self.count.copy_(tot)


def _mlp(sizes, acts, out_std: float, gen: torch.Generator) -> nn.Sequential:
    layers = []
    for i, (a, b) in enumerate(zip(sizes[:-1], sizes[1:])):
        lin = nn.Linear(a, b)
        last = i == len(sizes) - 2
        # Baselines' normc initializer: Gaussian rows rescaled to norm `std`; drawn from `gen`, not
        # the global RNG.
        with torch.no_grad():
            w = torch.randn(lin.weight.shape, generator=gen)
            lin.weight.copy_(w * (out_std if last else 1.0) / w.norm(dim=1, keepdim=True))
            lin.bias.zero_()
        layers.append(lin)
        if not last:
            layers.append(_ACTS[acts[i]]())
    return nn.Sequential(*layers)


class Actor(nn.Module):
    """Gaussian policy pi(a|s) = N(mu(s), diag(exp(log_std))^2) with a state-independent log-std."""

    def __init__(self, obs_dim: int, act_dim: int, cfg: PPOConfig, gen: torch.Generator):
        super().__init__()
        self.norm = RunningNorm(obs_dim, cfg.obs_clip, cfg.obs_norm)
        self.mu = _mlp([obs_dim, *cfg.hidden, act_dim], cfg.activations, 0.01, gen)
        self.log_std = nn.Parameter(torch.full((act_dim,), float(cfg.init_log_std)))

    def mean(self, obs: torch.Tensor) -> torch.Tensor:  # (N, obs_dim) -> (N, act_dim)
        return self.mu(self.norm(obs))

    def log_prob(self, obs: torch.Tensor, act: torch.Tensor) -> torch.Tensor:  # -> (N,)
        return gaussian_log_prob(act, self.mean(obs), self.log_std)

    def entropy(self) -> torch.Tensor:  # state-independent: sum_i log_std_i + 0.5 * log(2 pi e)
        return (self.log_std + 0.5 * math.log(2 * math.pi * math.e)).sum()


def gaussian_log_prob(a: torch.Tensor, mu: torch.Tensor, log_std: torch.Tensor) -> torch.Tensor:
    """log N(a; mu, diag(exp(log_std))^2) summed over the action axis: (..., act_dim) -> (...)."""
    z = (a - mu) * torch.exp(-log_std)
    return (-0.5 * z**2 - log_std - 0.5 * math.log(2 * math.pi)).sum(-1)


class Critic(nn.Module):
    """State-value function V(s)."""

    def __init__(self, obs_dim: int, cfg: PPOConfig, gen: torch.Generator):
        super().__init__()
        self.norm = RunningNorm(obs_dim, cfg.obs_clip, cfg.obs_norm)
        self.v = _mlp([obs_dim, *cfg.hidden, 1], cfg.activations, 1.0, gen)

    def forward(self, obs: torch.Tensor) -> torch.Tensor:  # (N, obs_dim) -> (N,)
        return self.v(self.norm(obs)).squeeze(-1)


@dataclass
class Agent:
    """One actor-critic pair with its two optimizers; PRCG swaps (critic, critic_opt)."""

    actor: Actor
    critic: Critic
    actor_opt: torch.optim.Adam
    critic_opt: torch.optim.Adam

    def state_dict(self) -> dict:
        return {k: getattr(self, k).state_dict()
                for k in ("actor", "critic", "actor_opt", "critic_opt")}

    def load_state_dict(self, sd: dict) -> None:
        for k, v in sd.items():
            getattr(self, k).load_state_dict(v)


def make_agent(obs_dim: int, act_dim: int, cfg: PPOConfig, gen: torch.Generator) -> Agent:
    actor, critic = Actor(obs_dim, act_dim, cfg, gen), Critic(obs_dim, cfg, gen)
    adam = lambda net: torch.optim.Adam(net.parameters(), lr=cfg.lr, eps=cfg.adam_eps,  # noqa: E731
                                        fused=True)  # fused: one kernel per step
    return Agent(actor, critic, adam(actor), adam(critic))


# --------------------------------------------------------------------------------------------------
# Step 1-2: rollout storage, the actor the rollouts act with, the critic's values
# --------------------------------------------------------------------------------------------------
@dataclass
class Batch:
    """T steps of experience, E episodes; episode e is rows ep_t0[e] .. ep_t0[e] + ep_len[e] - 1."""

    obs: torch.Tensor          # (T, obs_dim) float32
    actions: torch.Tensor      # (T, act_dim) unclipped samples
    logp: torch.Tensor         # (T,) log pi_old(a|s)
    rewards: torch.Tensor      # (T,)
    terminated: torch.Tensor   # (T,) bool: a true terminal state; no bootstrap
    ends: torch.Tensor         # (T,) bool: episode boundary (terminated, truncated, or cut)
    next_obs: torch.Tensor     # (T, obs_dim): s_{t+1}; read only where ends & ~terminated
    cut: torch.Tensor = None          # (T,) bool: the batch end cut the episode (bootstrapped)
    values: torch.Tensor = None       # (T,) V(s_t), filled by `evaluate_values`
    next_values: torch.Tensor = None  # (T,) V(s_{t+1}); the bootstrap V(s_T) at truncations
    ep_t0: list = field(default_factory=list)
    ep_len: list = field(default_factory=list)
    ep_return: list = field(default_factory=list)   # undiscounted sum of rewards
    ep_success: list = field(default_factory=list)  # info["is_success"] at the last step
    ep_start: list = field(default_factory=list)    # index into the rollout's `starts`, or -1
    ep_complete: list = field(default_factory=list)  # False if the batch end cut the episode


def actor_layers(actor: Actor) -> tuple[list, list, list]:
    """The actor's mean network as numpy: weights (in, out), biases (out,), hidden activations."""
    lins = [m for m in actor.mu if isinstance(m, nn.Linear)]
    acts = [next(k for k, v in _ACTS.items() if isinstance(m, v))
            for m in actor.mu if not isinstance(m, nn.Linear)]
    return ([m.weight.detach().numpy().T.copy() for m in lins],
            [m.bias.detach().numpy().copy() for m in lins], acts)


def numpy_policy(actor: Actor, layers: tuple | None = None):
    """A numpy copy of actor.mean: obs (obs_dim,) or (N, obs_dim) float32 -> mean action. The
    rollouts act with it: a torch call on one observation costs several times its arithmetic. A
    copy, made anew per batch (it does not follow later updates); equal to actor.mean up to float
    rounding (tests/test_ppo.py). layers: the (weights, biases, activations) to act with in place of
    actor_layers(actor), e.g. the same function folded."""
    ws, bs, acts = layers or actor_layers(actor)
    fns = [_NP_ACTS[a] for a in acts]
    mean = actor.norm.mean.numpy().astype(np.float32)
    inv_std = (1.0 / np.sqrt(actor.norm.var.numpy() + 1e-8)).astype(np.float32)
    enabled, clip = actor.norm.enabled, np.float32(actor.norm.clip)

    def f(obs: np.ndarray) -> np.ndarray:
        h = np.clip((obs - mean) * inv_std, -clip, clip) if enabled else obs
        for w, b, act in zip(ws[:-1], bs[:-1], fns):
            h = act(h @ w + b)
        return h @ ws[-1] + bs[-1]
    return f


def batch_of(agent: Agent, obs, act, rew, term, ends, next_obs, cut, **episodes) -> Batch:
    """A Batch of these (T, ...) arrays; log pi_old in one torch pass (epoch 1 sees ratio == 1)."""
    obs_t, act_t, rew_t, nxt_t = (torch.as_tensor(x, dtype=torch.float32)
                                  for x in (obs, act, rew, next_obs))
    with torch.no_grad():
        logp = agent.actor.log_prob(obs_t, act_t)
    term, ends, cut = (torch.as_tensor(np.asarray(x)) for x in (term, ends, cut))
    if {term.dtype, ends.dtype, cut.dtype} != {torch.bool}:  # Trap: an int "mask" indexes rows
        raise TypeError(f"term, ends and cut must be bool, got {term.dtype, ends.dtype, cut.dtype}")
    return Batch(obs_t, act_t, logp, rew_t, term, ends, nxt_t, cut, **episodes)


@torch.no_grad()
def evaluate_values(critic: Critic, batch: Batch, bootstrap_truncation: bool = True) -> None:
    """Fill batch.values and batch.next_values with one batched critic pass (step 2)."""
    v = critic(batch.obs)
    nv = torch.cat([v[1:], v[-1:]])          # along an episode, V(s_{t+1}) is the next row's value
    cut = batch.cut if batch.cut is not None else torch.zeros_like(batch.ends)
    # truncated (if bootstrapping) or cut: bootstrap from the last observation; other ends are 0
    boot = (batch.ends & ~batch.terminated) if bootstrap_truncation else cut
    if boot.any():
        nv[boot] = critic(batch.next_obs[boot])
    nv[batch.ends & ~boot] = 0.0
    batch.values, batch.next_values = v, nv


# --------------------------------------------------------------------------------------------------
# Step 3: GAE and the per-episode return at t = 0 (what RCG's start filter reads)
# --------------------------------------------------------------------------------------------------
def gae(rewards, values, next_values, terminated, ends, gamma: float, lam: float):
    """Advantages and lambda-returns, all (T,) tensors. next_values must already be 0 at
    terminations.

    Trap: bootstrapping is decided by `terminated` (the value of a terminal state is 0), the
    recursion is cut by `ends` (terminated, truncated, or cut); a time-limit ending keeps gamma *
    V(s_T) in delta.
    """
    r, v, nv = (np.asarray(x, dtype=np.float64) for x in (rewards, values, next_values))
    term, end = np.asarray(terminated, dtype=bool), np.asarray(ends, dtype=bool)
    delta = r + gamma * nv * ~term - v
    decay = gamma * lam * ~end
    adv = np.empty_like(delta)
    last = 0.0
    for t in range(len(delta) - 1, -1, -1):  # numpy scalars: indexing tensors one by one is slower
        last = delta[t] + decay[t] * last
        adv[t] = last
    adv = torch.as_tensor(adv, dtype=torch.float32)
    return adv, adv + torch.as_tensor(v, dtype=torch.float32)


def episode_returns_at_t0(batch: Batch, gamma: float, lam: float,
                          monte_carlo: bool = False) -> np.ndarray:
    """(E,) per-episode estimate of R(pi, s0): the lambda-return at the episode's first step under
    the critic that filled batch.values (the paper's "rewards and the values outputted by the
    critic"), or, with monte_carlo, the discounted sum of the episode's rewards (NaN for episodes
    cut by the batch end).
    """
    if monte_carlo:
        out = []
        for t0, n, ok in zip(batch.ep_t0, batch.ep_len, batch.ep_complete):
            r = batch.rewards[t0:t0 + n].numpy().astype(np.float64)
            out.append(float(np.sum(r * gamma ** np.arange(n))) if ok else np.nan)
        return np.array(out)
    _, ret = gae(batch.rewards, batch.values, batch.next_values, batch.terminated, batch.ends,
                 gamma, lam)
    return ret[torch.as_tensor(batch.ep_t0, dtype=torch.long)].numpy().astype(np.float64)


# --------------------------------------------------------------------------------------------------
# Step 4-5: the clipped-surrogate update
# --------------------------------------------------------------------------------------------------
def clipped_surrogate(logp_new, logp_old, adv, clip: float) -> torch.Tensor:
    """L_actor without entropy: -mean(min(ratio * A, clip(ratio, 1-eps, 1+eps) * A)) over the last
    axis: (B,) -> a scalar, (m, B) -> (m,)."""
    ratio = torch.exp(logp_new - logp_old)
    return -torch.min(ratio * adv, ratio.clamp(1 - clip, 1 + clip) * adv).mean(-1)


_TORCH_ACTS = {"tanh": torch.tanh, "relu": torch.relu, "identity": lambda h: h}
STATS = ("policy_loss", "value_loss", "entropy", "approx_kl", "clip_frac")


def stacked_mlp(ws: list, bs: list, acts: list, x: torch.Tensor) -> torch.Tensor:
    """m MLPs at once: x (m, B, in) -> (m, B, out); ws[k] (m, out, in) as nn.Linear stores it, bs[k]
    (m, out). Where the layer before the output is identity-activated (the paper's second hidden
    layer), its product with the output layer is taken first: (h W^T + b) W_o^T + b_o = h (W_o W)^T
    + (b W_o^T + b_o). The same function up to float rounding, and the update's main saving: W_o W
    is (m, out, 256), in place of a (m, B, 256) x (256, 256) product per step (docs/design.md, "The
    update's alternatives, measured")."""
    n = len(ws)
    fold = n >= 3 and acts[n - 2] == "identity"
    for k in range(n - 2 if fold else n):
        x = torch.baddbmm(bs[k][:, None], x, ws[k].transpose(1, 2))
        x = _TORCH_ACTS[acts[k]](x) if k < n - 1 else x
    if not fold:
        return x
    w = torch.bmm(ws[-1], ws[-2])                                         # (m, out, 256)
    b = torch.baddbmm(bs[-1][:, None], bs[-2][:, None], ws[-1].transpose(1, 2))  # (m, 1, out)
    return torch.baddbmm(b, x, w.transpose(1, 2))


def _own(agent: Agent) -> list:
    """(tensor, its Adam) pairs: the actor's weights and biases, log_std, then the critic's."""
    def lins(seq):
        return [t for m in seq if isinstance(m, nn.Linear) for t in (m.weight, m.bias)]
    return ([(t, agent.actor_opt) for t in lins(agent.actor.mu) + [agent.actor.log_std]]
            + [(t, agent.critic_opt) for t in lins(agent.critic.v)])


def _stacked_adam_state(pairs: list) -> dict:
    """The m Adams' state of one tensor, stacked (m, ...): one Adam over the stack is the m Adams,
    as Adam is elementwise (tested), if every model has taken as many steps. {} before step 1."""
    states = [opt.state.get(t, {}) for t, opt in pairs]
    steps = sorted({float(st.get("step", 0)) for st in states})
    if len(steps) != 1:
        raise ValueError(f"ppo_update needs models with equal Adam step counts; got {steps}")
    if steps == [0.0]:
        return {}
    moments = {k: torch.stack([st[k] for st in states]) for k in ("exp_avg", "exp_avg_sq")}
    return {"step": torch.tensor(steps[0]), **moments}


def _update_data(agents: list, batches: list, cfg: PPOConfig) -> tuple[list, list]:
    """Steps 2-3 for every model, stacked (m, T, ...): obs through each network's normalizer
    (frozen until step 5), actions, log pi_old, advantages (normalized), lambda-returns."""
    advs, rets = [], []
    for a, b in zip(agents, batches):
        if b.values is None:
            evaluate_values(a.critic, b, cfg.bootstrap_truncation)
        adv, ret = gae(b.rewards, b.values, b.next_values, b.terminated, b.ends, cfg.gamma, cfg.lam)
        advs.append((adv - adv.mean()) / (adv.std(unbiased=False) + 1e-8) if cfg.adv_norm else adv)
        rets.append(ret)
    with torch.no_grad():
        data = [torch.stack([a.actor.norm(b.obs) for a, b in zip(agents, batches)]),
                torch.stack([a.critic.norm(b.obs) for a, b in zip(agents, batches)]),
                torch.stack([b.actions for b in batches]), torch.stack([b.logp for b in batches]),
                torch.stack(advs), torch.stack(rets)]
    return data, rets


def _clip_grad_norms(nets: tuple, max_norm: float, m: int) -> None:
    """Each network of each model clipped on its own, as nn.utils.clip_grad_norm_ would."""
    for net in nets:
        norm = torch.sqrt(sum(x.grad.pow(2).reshape(m, -1).sum(1) for x in net))       # (m,)
        scale = (max_norm / (norm + 1e-6)).clamp(max=1.0)
        for x in net:
            x.grad.mul_(scale.view(-1, *[1] * (x.dim() - 1)))


def ppo_update(agents: list, batches: list, cfg: PPOConfig, gens: list,
               lr_frac: float = 1.0) -> list:
    """Step 4-5 for m actor-critic pairs at once (m = 1 is one PPO learner): E epochs of minibatch
    steps, each model on its own batch and minibatch order (its generator in gens), all m in one
    autograd pass over their stacked weights; one Adam over the stacks, which is the m models' own
    Adams. -> m dicts of logged statistics.

    The agents stay the source of truth: their weights and Adam moments are stacked before the
    epochs and written back after them, so swaps and checkpoints see per-model tensors. Equal
    batch lengths only."""
    m, T = len(agents), batches[0].obs.shape[0]
    if any(b.obs.shape[0] != T for b in batches):
        raise ValueError("ppo_update needs equal batch lengths; got "
                         f"{[b.obs.shape[0] for b in batches]}")
    data, rets = _update_data(agents, batches, cfg)
    own = [_own(a) for a in agents]
    leaves = [torch.stack([o[k][0].detach() for o in own]).requires_grad_()
              for k in range(len(own[0]))]
    group = agents[0].actor_opt.param_groups[0]
    adam = torch.optim.Adam(leaves, lr=cfg.lr * lr_frac, betas=group["betas"], eps=group["eps"],
                            fused=True)
    for k, leaf in enumerate(leaves):
        if st := _stacked_adam_state([o[k] for o in own]):
            adam.state[leaf] = st
    na = len(group["params"])                                # the actor's tensors, log_std last
    aw, ab, log_std = leaves[:na - 1:2], leaves[1:na - 1:2], leaves[na - 1]
    cw, cb = leaves[na::2], leaves[na + 1::2]
    rows, stats = torch.arange(m)[:, None], {k: [] for k in STATS}
    for _ in range(cfg.epochs):
        perm = torch.stack([torch.randperm(T, generator=g) for g in gens])  # (m, T): its own order
        x_a, x_c, act, lp_old, adv, ret = (x[rows, perm] for x in data)   # one gather per epoch
        for i in range(0, T, cfg.minibatch):
            mb = slice(i, i + cfg.minibatch)
            mu = stacked_mlp(aw, ab, cfg.activations, x_a[:, mb])                     # (m, B, act)
            logp = gaussian_log_prob(act[:, mb], mu, log_std[:, None])              # (m, B)
            ent = (log_std + 0.5 * math.log(2 * math.pi * math.e)).sum(-1)           # (m,)
            pl = clipped_surrogate(logp, lp_old[:, mb], adv[:, mb], cfg.clip)       # (m,)
            v = stacked_mlp(cw, cb, cfg.activations, x_c[:, mb]).squeeze(-1)         # (m, B)
            vl = ((v - ret[:, mb]) ** 2).mean(-1)                                    # (m,)
            adam.zero_grad(set_to_none=True)
            # one backward through all 2m losses: the networks share no parameters, so each gets
            # its own gradient
            (pl - cfg.ent_coef * ent + vl).sum().backward()
            if cfg.max_grad_norm > 0:
                _clip_grad_norms((leaves[:na], leaves[na:]), cfg.max_grad_norm, m)
            adam.step()
            with torch.no_grad():
                log_ratio = logp - lp_old[:, mb]
                kl = ((log_ratio.exp() - 1) - log_ratio).mean(-1)                # the k3 estimator
                clipped = ((log_ratio.exp() - 1).abs() > cfg.clip).float().mean(-1)
                for k, x in zip(STATS, (pl, vl, ent, kl, clipped)):
                    stats[k].append(x.detach())
    with torch.no_grad():  # the weights and Adam moments back into the m agents
        for k, leaf in enumerate(leaves):
            st = adam.state[leaf]
            for n, (t, opt) in enumerate(o[k] for o in own):
                t.copy_(leaf[n])
                opt.state[t] = {"step": st["step"].clone(), "exp_avg": st["exp_avg"][n].clone(),
                                "exp_avg_sq": st["exp_avg_sq"][n].clone()}
    out = []
    for n, (a, b) in enumerate(zip(agents, batches)):
        var = float(rets[n].var())
        explained = float(1 - (rets[n] - b.values).var() / var) if var > 0 else float("nan")
        out.append({**{k: float(torch.stack(v).double()[:, n].mean()) for k, v in stats.items()},
                    "explained_var": explained})
        a.actor.norm.update(b.obs)  # step 5, after the update (see the module docstring)
        a.critic.norm.update(b.obs)
    return out
