"""DDPG, DDPG-AI and P-DDPG-AI(m, K): the paper's Sec. 5.2 (Q4) evidence that critic swapping helps.

Project dependencies: none (numpy, torch, gymnasium with mujoco). Copy this file alone and it runs.

DDPG (Lillicrap et al. 2015) at the OpenAI Baselines (2018) defaults the paper used. DDPG-AI appends a noise
vector z, drawn once per episode, to what actor and critic see (an "adapted initial state distribution": each
episode starts at (s0, z), z fresh). P-DDPG-AI trains m DDPG-AI models side by side and swaps critics along a
random perfect matching every K iterations, as PRCG does (Algorithm 1).

    for each model j:  actor mu_j, critic Q_j, targets mu'_j, Q'_j, replay D_j, normalizer N_j, env_j
    for epoch = 1..E:
        for cycle = 1..C:                            # one cycle = one *iteration* of P-DDPG-AI
            repeat T_r times (every model):           # (1) rollout
                a = mu~_j([N_j(s), z])                #     mu~: actor with parameter noise sigma_j
                step env_j; store (s, z, a, r, s', terminated) in D_j
                on episode end: reset env_j, draw z ~ N(0, z_std^2 I), re-perturb mu~_j
            sigma_j <- sigma_j / 1.01 if d(mu, mu_adapt) > delta else sigma_j * 1.01   # (2) adapt noise
            repeat T_t times:                         # (3) train, on a batch of B from D_j
                y = r + gamma (1 - terminated) Q'_j(s', mu'_j(s'))                     # TD target
                L_Q = mean (Q_j(s, a) - y)^2 + l2 |W_hidden|^2 / 2   ;  L_mu = -mean Q_j(s, mu_j(s))
                theta' <- (1 - tau) theta' + tau theta                                 # soft update
            if p-ddpg-ai and cycle_count % K == 0:    # (4) random perfect matching, swap critics
                for (i, j) in matching: swap (Q, Q', Adam state of Q) between models i and j
        evaluate: pick the best model on selection seeds; report its deterministic return
                  (z = 0, no parameter noise) averaged over 10 evaluation-seed episodes.   # (5)

Decisions (the paper leaves them open; stated here once):
- z: z_dim = 4 values, N(0, 1) each, fresh per episode, not normalized (already unit scale). Evaluation
  uses z = 0, its mode. DDPG-AI keeps Baselines' parameter noise (and, like it, no action noise), so it
  differs from DDPG by z alone; param_noise_std=0 makes z the only exploration.
- Iteration = one cycle (100 rollout + 50 train steps per model); K = 20 cycles = one epoch (with an
  epoch as the unit, a budget that fits here would hold a single swap).
- A swap moves the critic, its target and its Adam moments, not the observation normalizer: that is the
  model's (actor, target actor and critic share it, as in Baselines), it describes the replay data the
  critic trains on after the swap, and moving it would change the staying actor's inputs.
- Terminated vs truncated: the TD target bootstraps on time-limit truncation (Baselines 2018 did not).
- The normalizer's statistics are refreshed once per cycle from its new transitions (Baselines: per step).
- The m models are one batched network: every parameter is a named tensor (W1, b1, ln_g1, ...) with a
  leading model axis (m, ...), so one bmm serves all m. Adam is elementwise, so one Adam over the stacked
  weights is m independent Adams. DDPG and DDPG-AI are the case m = 1.

The sweep and its tables are experiments/ddpg_eval.py's.
"""
from __future__ import annotations

import csv
import dataclasses
import json
import math
import os
import time
from dataclasses import dataclass

import gymnasium as gym
import numpy as np
import torch
import torch.nn.functional as F

METHODS = ("ddpg", "ddpg-ai", "p-ddpg-ai")
EVAL_SEED0, SELECT_SEED0 = 1_000_000, 2_000_000  # disjoint from training seeds seed*1000 + j
NO_SWAP = 10**9  # swap_every for the no-swap control (m models, best-of-m): the swap never comes


@dataclass(frozen=True)
class DDPGConfig:
    """One DDPG / DDPG-AI / P-DDPG-AI run. Defaults: OpenAI Baselines ddpg (2018), as PRCG Sec. 5.2."""
    env_id: str = "InvertedPendulum-v5"
    """Gymnasium task (PRCG Sec. 5.2: InvertedPendulum and InvertedDoublePendulum)."""
    method: str = "ddpg"
    """One of "ddpg", "ddpg-ai", "p-ddpg-ai" (PRCG Sec. 5.2)."""
    n_models: int | None = None
    """Models side by side; None -> 4 for p-ddpg-ai (PRCG Sec. 5.2), 1 otherwise."""
    swap_every: int = 20
    """K, in cycles (iterations) between critic swaps (PRCG Sec. 5.2: K = 20)."""
    z_dim: int = 4
    """Size of DDPG-AI's per-episode noise vector z (our choice; the paper gives none)."""
    z_std: float = 1.0
    """Standard deviation of each entry of z ~ N(0, z_std^2) (our choice)."""
    epochs: int = 500
    """Epochs (Baselines ddpg/main.py nb_epochs=500)."""
    cycles: int = 20
    """Cycles per epoch (Baselines nb_epoch_cycles=20)."""
    rollout_steps: int = 100
    """Env steps per model per cycle (Baselines nb_rollout_steps=100)."""
    train_steps: int = 50
    """Gradient steps per model per cycle (Baselines nb_train_steps=50)."""
    batch_size: int = 64
    """Minibatch size (Baselines batch_size=64)."""
    buffer_size: int = 1_000_000
    """Replay capacity per model (Baselines memory limit 1e6)."""
    actor_lr: float = 1e-4
    """Actor Adam learning rate (Baselines actor_lr=1e-4)."""
    critic_lr: float = 1e-3
    """Critic Adam learning rate (Baselines critic_lr=1e-3)."""
    critic_l2: float = 1e-2
    """L2 on the critic's hidden weights, not output or biases (Baselines critic_l2_reg=1e-2)."""
    tau: float = 0.01
    """Soft target update rate (Baselines tau=0.01)."""
    gamma: float = 0.99
    """Discount (Baselines gamma=0.99)."""
    hidden: int = 64
    """Width of both hidden layers, layer norm + ReLU (Baselines models.py: 64-64, layer_norm=True)."""
    obs_clip: float = 5.0
    """Normalized observations are clipped to +-obs_clip (Baselines observation_range=(-5, 5))."""
    param_noise_std: float = 0.2
    """Initial and desired action std of parameter noise; 0 disables (Baselines adaptive-param_0.2)."""
    param_noise_adapt: float = 1.01
    """Multiplicative adaption of the noise std (Baselines AdaptiveParamNoiseSpec adoption_coefficient)."""
    n_eval_episodes: int = 10
    """Deterministic evaluation episodes per epoch, on evaluation seeds (disjoint from selection seeds)."""
    n_select_episodes: int = 5
    """Episodes per model on selection seeds to pick the best of m (our choice)."""
    seed: int = 0
    """Master seed, 0..999; model j's env is seeded seed*1000 + j."""

    def __post_init__(self):
        if self.method not in METHODS:
            raise ValueError(f"method must be one of {METHODS}; got {self.method!r}")
        if self.n_models is None:
            object.__setattr__(self, "n_models", 4 if self.method == "p-ddpg-ai" else 1)
        if self.method == "p-ddpg-ai" and (self.n_models < 2 or self.n_models % 2):
            raise ValueError(f"n_models must be even and >= 2 for p-ddpg-ai; got {self.n_models}")
        if self.method != "p-ddpg-ai" and self.n_models != 1:
            raise ValueError(f"n_models must be 1 for {self.method}; got {self.n_models}")
        checks = [(n, lambda v: v >= 1, ">= 1") for n in ("swap_every", "z_dim", "epochs", "cycles", "rollout_steps",
                  "train_steps", "batch_size", "buffer_size", "hidden", "n_eval_episodes", "n_select_episodes")]
        checks += [(n, lambda v: v > 0, "> 0") for n in ("actor_lr", "critic_lr", "z_std", "obs_clip")]
        checks += [(n, lambda v: 0 < v <= 1, "in (0, 1]") for n in ("tau", "gamma")]
        checks += [(n, lambda v: v >= 0, ">= 0") for n in ("critic_l2", "param_noise_std")]
        checks += [("param_noise_adapt", lambda v: v >= 1, ">= 1"), ("seed", lambda v: 0 <= v <= 999, "in [0, 999]")]
        for name, ok, allowed in checks:
            if not ok(getattr(self, name)):
                raise ValueError(f"{name} must be {allowed}; got {getattr(self, name)}")

    @classmethod
    def tiny(cls, **kw) -> DDPGConfig:
        """A seconds-long run for tests."""
        base = {"epochs": 2, "cycles": 2, "rollout_steps": 20, "train_steps": 5, "batch_size": 16,
                "hidden": 16, "swap_every": 1, "n_eval_episodes": 2, "n_select_episodes": 2}
        return cls(**{**base, **kw})

    @property
    def z_width(self) -> int:
        """Width of z: z_dim for DDPG-AI and P-DDPG-AI, 0 for DDPG (an empty z leaves DDPG's input as it is)."""
        return 0 if self.method == "ddpg" else self.z_dim


# ==== (a) DDPG: replay, actor and critic, TD target, soft update, one train step ==========================
# Every array and tensor has a leading model axis m, so one batched op serves m models (m = 1 for DDPG).
class Replay:
    """Per model ring buffers of raw transitions (Baselines memory.py): fields (m, capacity, dim) float32."""

    def __init__(self, m: int, capacity: int, dims: dict):
        self.m, self.capacity, self.size, self.pos = m, capacity, 0, 0
        self.data = {k: np.zeros((m, capacity, d), np.float32) for k, d in dims.items()}

    def add(self, **tr):
        """tr[k]: (m, dim) one transition per model."""
        for k, v in tr.items():
            self.data[k][:, self.pos] = v
        self.pos = (self.pos + 1) % self.capacity  # wrap-around overwrites the oldest
        self.size = min(self.size + 1, self.capacity)

    def sample(self, rng: np.random.Generator, batch: int) -> dict:
        """Uniform with replacement, independently per model -> {k: (m, batch, dim)}."""
        idx = rng.integers(0, self.size, size=(self.m, batch))
        return {k: v[np.arange(self.m)[:, None], idx] for k, v in self.data.items()}


# ---- networks (Baselines models.py, 2018): dense -> layer norm -> ReLU, twice, then dense ----
# A network is a dict of named tensors, model axis first: W{i} (m, in, out) and b{i} (m, 1, out) for the
# layers i = 1, 2, 3; ln_g{i}, ln_b{i} (m, 1, out), the layer norm's gain and shift, for the hidden i = 1, 2.
Params = dict[str, torch.Tensor]
PERTURBED = ("W1", "b1", "W2", "b2", "W3", "b3")  # parameter noise: dense weights and biases, not layer norm
L2_DECAYED = ("W1", "W2")  # critic L2: the hidden weights, not the output layer's or any bias (Baselines)


def init_mlp(sizes, m: int, g: torch.Generator) -> Params:
    """sizes: [(in, out)] of layers 1, 2, 3. Glorot-uniform hidden weights (TF dense default), output weights
    U(-3e-3, 3e-3) (Baselines), zero biases, gain 1. Trap: the key order is the optimizers'
    parameter order, and W1, W2, W3 are drawn from g in turn: reordering changes every seed's numbers."""
    p = {}
    for i, (n_in, n_out) in enumerate(sizes, 1):
        lim = 3e-3 if i == len(sizes) else math.sqrt(6.0 / (n_in + n_out))
        p[f"W{i}"], p[f"b{i}"] = (torch.rand(m, n_in, n_out, generator=g) * 2 - 1) * lim, torch.zeros(m, 1, n_out)
        if i < len(sizes):
            p[f"ln_g{i}"], p[f"ln_b{i}"] = torch.ones(m, 1, n_out), torch.zeros(m, 1, n_out)
    return {k: v.requires_grad_() for k, v in p.items()}


def hidden_layer(p: Params, i: int, x):
    """Hidden layer i of all m models: (m, B, in) -> (m, B, out)."""
    h = torch.baddbmm(p[f"b{i}"], x, p[f"W{i}"])
    return F.relu(F.layer_norm(h, h.shape[-1:]) * p[f"ln_g{i}"] + p[f"ln_b{i}"])


def actor_forward(p: Params, x):
    """mu(x): x (m, B, obs + z) normalized -> action in [-1, 1], (m, B, act)."""
    return torch.tanh(torch.baddbmm(p["b3"], hidden_layer(p, 2, hidden_layer(p, 1, x)), p["W3"]))


def critic_forward(p: Params, x, a):
    """Q(x, a), (m, B, 1); the action joins after the first hidden layer (Baselines 2018 Critic)."""
    h = hidden_layer(p, 2, torch.cat([hidden_layer(p, 1, x), a], -1))
    return torch.baddbmm(p["b3"], h, p["W3"])


def detached(p: Params) -> Params:
    return {k: v.detach() for k, v in p.items()}


def td_target(r, terminated, q_next, gamma: float):
    """y = r + gamma (1 - terminated) Q'(s', mu'(s')); truncation still bootstraps."""
    return r + gamma * (1.0 - terminated) * q_next


def soft_update(target: Params, source: Params, tau: float):
    """theta' <- (1 - tau) theta' + tau theta, in place, matched by name."""
    with torch.no_grad():
        torch._foreach_lerp_(list(target.values()), [source[k] for k in target], tau)


class Agent:
    """DDPG for m models at once: actor mu, critic Q, targets mu', Q', an Adam each, normalizer N (model j: index j)."""

    def __init__(self, cfg: DDPGConfig, obs_dim: int, act_dim: int, g: torch.Generator):
        m, H = cfg.n_models, cfg.hidden
        x_dim = obs_dim + cfg.z_width  # the networks see [N(s), z]; z is empty for DDPG, see (b)
        self.cfg, self.m, self.obs_dim = cfg, m, obs_dim
        self.actor = init_mlp([(x_dim, H), (H, H), (H, act_dim)], m, g)
        self.critic = init_mlp([(x_dim, H), (H + act_dim, H), (H, 1)], m, g)  # layer 2 takes [h1, a]
        self.actor_t = {k: v.detach().clone() for k, v in self.actor.items()}
        self.critic_t = {k: v.detach().clone() for k, v in self.critic.items()}
        self.actor_opt = torch.optim.Adam(list(self.actor.values()), lr=cfg.actor_lr)
        decayed = [v for k, v in self.critic.items() if k in L2_DECAYED]
        rest = [v for k, v in self.critic.items() if k not in L2_DECAYED]
        self.critic_opt = torch.optim.Adam([{"params": decayed, "weight_decay": cfg.critic_l2},
                                            {"params": rest, "weight_decay": 0.0}], lr=cfg.critic_lr)
        # Running sums for N_j (Baselines RunningMeanStd, epsilon 1e-2: starts at mean 0, std 1).
        self.n, self.s1, self.s2 = np.full(m, 1e-2), np.zeros((m, obs_dim)), np.full((m, obs_dim), 1e-2)
        self.noise_std = [cfg.param_noise_std] * m
        self.refresh_normalizer()

    # ---- observation normalizer N_j, shared by the model's actor, target actor and critic ----
    def refresh_normalizer(self):
        mean = self.s1 / self.n[:, None]
        std = np.sqrt(np.maximum(self.s2 / self.n[:, None] - mean**2, 1e-2))
        self.mean = torch.as_tensor(mean, dtype=torch.float32)[:, None]  # (m, 1, obs)
        self.std = torch.as_tensor(std, dtype=torch.float32)[:, None]

    def update_normalizer(self, obs: np.ndarray):
        """obs: (m, n, obs_dim) new raw observations per model."""
        self.n += obs.shape[1]
        self.s1 += obs.sum(1)
        self.s2 += (obs.astype(np.float64) ** 2).sum(1)
        self.refresh_normalizer()

    def inputs(self, obs, z):
        """Raw obs (m, B, obs) and z (m, B, z_width) -> network input [N(obs), z], (m, B, obs + z_width)."""
        x = ((obs - self.mean) / self.std).clamp(-self.cfg.obs_clip, self.cfg.obs_clip)
        return torch.cat([x, z], -1)

    # ---- exploration: parameter noise (Baselines adaptive-param_0.2), steps (1) and (2) ----
    def perturbed(self, g: torch.Generator, std) -> Params:
        """A copy of the actor with N(0, std_j^2) added to model j's PERTURBED tensors. Like Baselines, the
        copy is frozen for the episode; without noise it is the live actor (views, no copy)."""
        if self.cfg.param_noise_std == 0:
            return detached(self.actor)
        s = torch.tensor(std, dtype=torch.float32).view(-1, 1, 1)  # (m, 1, 1): sigma_j for model j
        with torch.no_grad():  # one randn per PERTURBED tensor, in key order: the seed's draw sequence
            return {k: v + torch.randn(v.shape, generator=g) * s if k in PERTURBED else v.detach().clone()
                    for k, v in self.actor.items()}

    def adapt_noise(self, x: torch.Tensor, g: torch.Generator):
        """Baselines adapt_param_noise: grow sigma_j if the perturbed actor's action moves less than
        the desired std, shrink it otherwise. x: (m, B, in) normalized inputs."""
        if self.cfg.param_noise_std == 0:
            return
        with torch.no_grad():
            d = (actor_forward(self.actor, x) - actor_forward(self.perturbed(g, self.noise_std), x))
            dist = d.pow(2).mean(dim=(1, 2)).sqrt().tolist()
        c = self.cfg.param_noise_adapt
        self.noise_std = [s / c if dj > self.cfg.param_noise_std else s * c
                          for s, dj in zip(self.noise_std, dist)]

    # ---- step (3): one DDPG update ----
    def targets(self, b: dict) -> torch.Tensor:
        """TD targets y (m, B, 1) from the target networks; z is fixed within an episode, so s' has s's z."""
        x2 = self.inputs(b["obs2"], b["z"])
        with torch.no_grad():
            q_next = critic_forward(self.critic_t, x2, actor_forward(self.actor_t, x2))
        return td_target(b["rew"], b["term"], q_next, self.cfg.gamma)

    def train_step(self, b: dict):
        """One DDPG update of all m models on b[k]: (m, B, dim) tensors (Baselines ddpg.py train)."""
        x, y = self.inputs(b["obs"], b["z"]), self.targets(b)
        # Sum over models of each model's mean loss: gradients stay per model.
        critic_loss = (critic_forward(self.critic, x, b["act"]) - y).pow(2).mean(dim=(1, 2)).sum()
        # The actor's loss uses the critic before this step's critic update (as Baselines' one sess.run).
        frozen = detached(self.critic)
        actor_loss = -critic_forward(frozen, x, actor_forward(self.actor, x)).mean(dim=(1, 2)).sum()
        self.critic_opt.zero_grad(set_to_none=True)
        self.actor_opt.zero_grad(set_to_none=True)
        (critic_loss + actor_loss).backward()  # disjoint graphs: each network gets its own loss's gradient
        self.critic_opt.step()
        self.actor_opt.step()
        soft_update(self.actor_t, detached(self.actor), self.cfg.tau)
        soft_update(self.critic_t, frozen, self.cfg.tau)
        return critic_loss.item() / self.m, actor_loss.item() / self.m


# ==== (b) DDPG-AI: DDPG whose actor and critic also see z, drawn once per episode ==========================
# (a) already carries z (Agent.inputs appends it, the replay stores it), empty for DDPG. DDPG-AI gives it
# width z_dim, draws it at every episode start (train) and evaluates at z = 0 (run_episodes).
def draw_z(rng: np.random.Generator, cfg: DDPGConfig, k: int) -> np.ndarray:
    """(k, z_width) float32, each entry ~ N(0, z_std^2): a fresh z for k models whose episodes start."""
    return (rng.standard_normal((k, cfg.z_width)) * cfg.z_std).astype(np.float32)


# ==== (c) P-DDPG-AI(m, K): m DDPG-AI models, critics swapped along a random perfect matching ==============
# The m models are (a)'s model axis; train swaps every K cycles (step 4), evaluate reports the best of m.
def random_matching(rng: np.random.Generator, m: int) -> np.ndarray:
    """A random perfect matching as a permutation: perm[i] = partner of i (an involution, no fixed point)."""
    order, perm = rng.permutation(m), np.empty(m, dtype=np.int64)
    perm[order[0::2]], perm[order[1::2]] = order[1::2], order[0::2]
    return perm


def swap_critics(agent: Agent, perm: np.ndarray):
    """Model i takes model perm[i]'s critic, target critic and Adam moments; its actor, normalizer, noise stay."""
    idx = torch.as_tensor(perm)
    with torch.no_grad():
        for k, p in agent.critic.items():
            p.copy_(p[idx])  # p[idx] is a copy, so in place is safe
            agent.critic_t[k].copy_(agent.critic_t[k][idx])
            for v in agent.critic_opt.state.get(p, {}).values():
                if torch.is_tensor(v) and v.dim() > 0:  # exp_avg, exp_avg_sq; 'step' is shared
                    v.copy_(v[idx])


# ==== the loop. Evaluation (5): deterministic policy, z = 0, episodes stepped in lockstep, one batched pass ====
def run_episodes(agent: Agent, env_id: str, seeds: list[int]) -> np.ndarray:
    """Every model plays every seed; returns (m, len(seeds)) undiscounted returns."""
    m, n = agent.m, len(seeds)
    envs = [[gym.make(env_id, disable_env_checker=True) for _ in range(n)] for _ in range(m)]
    obs = np.stack([[e.reset(seed=s)[0] for e, s in zip(row, seeds)] for row in envs]).astype(np.float32)
    ret, alive = np.zeros((m, n)), np.ones((m, n), bool)
    z = torch.zeros(m, n, agent.cfg.z_width)  # DDPG-AI evaluates at z = 0, the mode of z's distribution
    scale = envs[0][0].action_space.high
    while alive.any():
        with torch.no_grad():
            act = actor_forward(agent.actor, agent.inputs(torch.from_numpy(obs), z)).numpy()
        for j, i in zip(*np.nonzero(alive)):
            o, r, te, tr, _ = envs[j][i].step(act[j, i] * scale)
            obs[j, i], ret[j, i] = o, ret[j, i] + r
            alive[j, i] = not (te or tr)
    return ret


def evaluate(agent: Agent, cfg: DDPGConfig) -> tuple[float, int]:
    """(mean return of the selected model on the evaluation seeds, its index). With m > 1 the model is
    chosen on selection seeds, never on the evaluation seeds it is scored on."""
    best = 0
    if agent.m > 1:
        sel = run_episodes(agent, cfg.env_id, [SELECT_SEED0 + i for i in range(cfg.n_select_episodes)])
        best = int(sel.mean(1).argmax())
    ev = run_episodes(agent, cfg.env_id, [EVAL_SEED0 + i for i in range(cfg.n_eval_episodes)])
    return float(ev[best].mean()), best


def train(cfg: DDPGConfig, run_dir: str | None = None, verbose: bool = False) -> list[dict]:
    """Train for cfg.epochs. Returns one row per epoch; run_dir gets config.json and progress.csv (rewritten
    every epoch). A run is minutes long, so there is no resume: a killed run starts again."""
    torch.set_num_threads(1)  # small nets: a second thread only adds contention (docs/design.md)
    m = cfg.n_models
    rng, g = np.random.default_rng(cfg.seed), torch.Generator().manual_seed(cfg.seed)
    envs = [gym.make(cfg.env_id, disable_env_checker=True) for _ in range(m)]
    obs = np.stack([e.reset(seed=cfg.seed * 1000 + j)[0] for j, e in enumerate(envs)]).astype(np.float32)
    obs_dim, act_dim = obs.shape[1], envs[0].action_space.shape[0]
    scale = envs[0].action_space.high
    agent = Agent(cfg, obs_dim, act_dim, g)
    buf = Replay(m, cfg.buffer_size, {"obs": obs_dim, "z": cfg.z_width, "act": act_dim, "rew": 1,
                                      "obs2": obs_dim, "term": 1})
    z, noisy = draw_z(rng, cfg, m), agent.perturbed(g, agent.noise_std)  # z (m, z_width); noisy: mu~ above
    ep_ret, ep_done, history, cycle_count = np.zeros(m), [], [], 0
    if run_dir:
        os.makedirs(run_dir, exist_ok=True)
        with open(os.path.join(run_dir, "config.json"), "w") as f:
            json.dump(dataclasses.asdict(cfg), f, indent=1)
    t_start, closs, aloss = time.perf_counter(), float("nan"), float("nan")
    for epoch in range(cfg.epochs):
        t0 = time.perf_counter()
        for _ in range(cfg.cycles):
            # (1) rollout: one batched no-grad actor pass for all m models per step
            seen, zt = [], torch.from_numpy(z)[:, None]
            for _ in range(cfg.rollout_steps):
                with torch.no_grad():
                    a = actor_forward(noisy, agent.inputs(torch.from_numpy(obs)[:, None], zt))[:, 0].numpy()
                nxt, rew, term, fin = np.empty_like(obs), np.empty(m), np.empty(m), []
                for j, e in enumerate(envs):
                    o, rew[j], te, tr, _ = e.step(a[j] * scale)
                    nxt[j], term[j] = o, te  # truncation (tr) still bootstraps: term stays 0
                    if te or tr:
                        fin.append(j)
                buf.add(obs=obs, z=z, act=a, rew=rew[:, None], obs2=nxt, term=term[:, None])
                seen.append(obs)
                ep_ret += rew
                obs = nxt
                if fin:  # reset finished envs, new z and new parameter perturbation
                    for j in fin:
                        obs[j] = envs[j].reset()[0]
                        ep_done = ep_done[-9:] + [float(ep_ret[j])]  # the last 10 episodes
                        ep_ret[j] = 0.0
                    z[fin] = draw_z(rng, cfg, len(fin))  # (b) DDPG-AI: a fresh z per episode
                    zt = torch.from_numpy(z)[:, None]
                    if cfg.param_noise_std > 0:  # re-perturb only the models whose episode ended
                        fresh = agent.perturbed(g, agent.noise_std)
                        with torch.no_grad():  # all of model j's tensors: its layer norm's are the live actor's
                            for k, v in noisy.items():
                                v[fin] = fresh[k][fin]
            agent.update_normalizer(np.stack(seen, 1))  # (m, rollout_steps, obs)
            # (2) adapt the parameter noise on one batch, (3) train
            for t in range(cfg.train_steps):
                b = {k: torch.from_numpy(v) for k, v in buf.sample(rng, cfg.batch_size).items()}
                if t == 0:
                    agent.adapt_noise(agent.inputs(b["obs"], b["z"]), g)
                closs, aloss = agent.train_step(b)
            cycle_count += 1
            # (4) P-DDPG-AI: swap critics along a random perfect matching every K cycles
            if cfg.method == "p-ddpg-ai" and cycle_count % cfg.swap_every == 0:
                swap_critics(agent, random_matching(rng, m))
        train_s = time.perf_counter() - t0
        # (5) evaluate the deterministic policy of the selected model
        ret, best = evaluate(agent, cfg)
        steps = (epoch + 1) * cfg.cycles * cfg.rollout_steps
        row = {"epoch": epoch + 1, "env_steps": steps, "eval_return": ret, "selected": best,
               "train_return": float(np.mean(ep_done[-10:])) if ep_done else float("nan"),
               "critic_loss": closs, "actor_loss": aloss, "noise_std": float(np.mean(agent.noise_std)),
               "steps_per_s": cfg.cycles * cfg.rollout_steps * m / train_s,
               "wall_s": time.perf_counter() - t_start}
        history.append(row)
        if verbose:
            print(" ".join(f"{k}={v:.4g}" if isinstance(v, float) else f"{k}={v}" for k, v in row.items()))
        if run_dir:
            with open(os.path.join(run_dir, "progress.csv"), "w", newline="") as f:
                w = csv.DictWriter(f, fieldnames=list(row))
                w.writeheader()
                w.writerows(history)
    return history
