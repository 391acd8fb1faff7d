"""The two baselines PRCG is compared with (PRCG Sec. 5.2): an ensemble of RCG models and ARCG.

Project dependencies: prcg_minimal.swap (its training loop) and through it prcg_minimal.rcg, .lanes and .ppo.

Ensemble of 2 RCG models
    Two RCG learners trained side by side with no exchange at all (swap strategy "none", m = 2).
    The ensemble's policy averages the two actors' mean actions: a(s) = (mu_1(s) + mu_2(s)) / 2.
    (The paper does not say how the two are combined; averaging Gaussian means is the simplest
    combination that uses both actors on every state.) Training is all this file does for it: the
    average is how the ensemble is judged, so the harness writes it, once, for live runs and policy
    files alike (experiments/policy_file.combine; in a project of your own it is one np.mean).

ARCG(m, K): asynchronous RCG in the style of A3C (Mnih et al. 2016)
    A global actor-critic theta_g. Each of the m workers trains a local copy theta_w with its own RCG
    pools, exactly like an RCG learner. Every K iterations, worker by worker (w = 0 .. m-1):
        theta_g <- theta_g + (theta_w - theta_w^sync)     send the update accumulated since the last sync
        theta_w <- theta_g ; theta_w^sync <- theta_g      take the global parameters back
    All parameters of actor and critic (log-std included) follow this rule. The observation normalizers
    are statistics, not parameters (a sum of variance deltas can turn negative): at each sync the global
    normalizer becomes the mean of the workers' and every worker takes it. Each worker keeps its own
    Adam state; A3C shared one optimizer, which a sequential simulation cannot imitate faithfully.
    The workers run one after the other in one process (the asynchrony is simulated: worker w sees
    the updates of workers 0 .. w-1 at each sync).
"""
from __future__ import annotations

import copy

import torch

if __package__:  # imported from the package
    from prcg_minimal import ppo, swap
else:  # a copy beside its dependencies: their copies, even where the package is installed
    import ppo
    import swap


# ---------------------------------------------------------------------------------------------------
# Ensemble
# ---------------------------------------------------------------------------------------------------
def train_ensemble(iterations: int, env_fn, seed: int, rcg_cfg=None, ppo_cfg=None, **kw):
    """Two independent RCG learners (no exchange); average their mean actions afterwards. kw: swap.train's
    hooks and make_team. Returns what swap.train returns."""
    return swap.train(swap.PRCGConfig(m=2, strategy="none", iterations=iterations), env_fn, seed, rcg_cfg, ppo_cfg,
                      **kw)


# ---------------------------------------------------------------------------------------------------
# ARCG
# ---------------------------------------------------------------------------------------------------
def _tensors(agent: ppo.Agent) -> list:
    """Every parameter of actor and critic, in a fixed order (views, updated in place)."""
    return [t for net in (agent.actor, agent.critic) for t in net.parameters()]


def _buffers(agent: ppo.Agent) -> list:
    """The observation-normalizer statistics of actor and critic."""
    return [t for net in (agent.actor, agent.critic) for t in net.buffers()]


class AsyncExchange:
    """The ARCG sync of every K iterations, as an exchange hook for swap.train."""

    def __init__(self, K: int):
        if K < 1:
            raise ValueError(f"AsyncExchange.K must be >= 1; got {K!r}")
        self.K = K
        self.global_params: list | None = None  # theta_g, a list of tensors
        self.global_buffers: list | None = None  # the global normalizer statistics
        self.synced: list | None = None         # theta_w^sync per worker

    def _init(self, learners) -> None:
        # The global model starts as worker 0's initial parameters and every worker starts from it.
        self.global_params = [t.detach().clone() for t in _tensors(learners[0].agent)]
        self.global_buffers = [b.clone() for b in _buffers(learners[0].agent)]
        self.synced = []
        with torch.no_grad():
            for ln in learners:
                for t, g in zip(_tensors(ln.agent), self.global_params):
                    t.copy_(g)
                self.synced.append([g.clone() for g in self.global_params])

    def start(self, learners) -> None:
        """Called once before the first iteration of a fresh run."""
        self._init(learners)

    def __call__(self, iteration: int, learners) -> str:
        if iteration % self.K:
            return ""
        with torch.no_grad():
            for w, ln in enumerate(learners):
                local = _tensors(ln.agent)
                for g, t, s in zip(self.global_params, local, self.synced[w]):
                    g.add_(t - s)                      # send the accumulated update
                for t, g, s in zip(local, self.global_params, self.synced[w]):
                    t.copy_(g)                         # take the global parameters back
                    s.copy_(g)
            stats = [_buffers(ln.agent) for ln in learners]
            for k, g in enumerate(self.global_buffers):
                g.copy_(torch.stack([b[k] for b in stats]).mean(0))
                for b in stats:
                    b[k].copy_(g)
        return "sync " + " ".join(str(w) for w in range(len(learners)))

    def global_agent(self, template: ppo.Agent) -> ppo.Agent:
        """A copy of `template` holding the global parameters (the ARCG policy to evaluate)."""
        agent = copy.deepcopy(template)
        with torch.no_grad():
            for t, g in zip(_tensors(agent) + _buffers(agent), self.global_params + self.global_buffers):
                t.copy_(g)
        return agent

    def state_dict(self) -> dict:
        return {"global": self.global_params, "global_buffers": self.global_buffers, "synced": self.synced}

    def load_state_dict(self, sd: dict) -> None:
        self.global_params = [t.clone() for t in sd["global"]]
        self.global_buffers = [t.clone() for t in sd["global_buffers"]]
        self.synced = [[t.clone() for t in w] for w in sd["synced"]]


def train_arcg(iterations: int, env_fn, seed: int, m: int = 2, K: int = 10, rcg_cfg=None, ppo_cfg=None, **kw):
    """ARCG(m, K) through swap.train (kw: its hooks and make_team). Returns (history, learners, the AsyncExchange
    holding the global model: exchange.global_agent(learners[0].agent) is the policy to evaluate)."""
    exchange = AsyncExchange(K)
    cfg = swap.PRCGConfig(m=m, K=K, strategy="none", iterations=iterations)
    return (*swap.train(cfg, env_fn, seed, rcg_cfg, ppo_cfg, exchange=exchange, **kw), exchange)
