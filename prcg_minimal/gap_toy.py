"""GAN vs GAP on a ring of 8 Gaussians: the mode-collapse analogy behind PRCG (paper Sec. 2, Table 1).

Project dependencies: none (numpy, torch). Copying this file alone is enough to run it.

The paper motivates critic swapping by an analogy (Table 1 of Chiu et al. 2018):

    | GAN (this file)                          | RCG for actor-critic (rcg.py, swap.py)           |
    |------------------------------------------|--------------------------------------------------|
    | discriminator: estimates the boundary of | critic: estimates the boundary of the initial-   |
    |   the real vs fake distribution          |   state distribution (it filters good starts)    |
    | generator: adapts to the data whose      | actor: adapts to the starts whose boundary the   |
    |   boundary the discriminator estimates   |   critic estimates                               |
    | mode: one of the 8 Gaussians of the ring | mode: a region of the desired start space        |
    | mode collapse: samples land on few modes | overfitting: the actor masters few start regions |
    | GAP: swap discriminators every K steps   | PRCG: swap critics every K iterations            |
    | best generator of the m                  | best policy of the m (PRCG Sec. 4.2)             |

Pseudocode (GAP, Im et al. 2016, "Generative Adversarial Parallelization"; m = 1 or K = 0 is a plain GAN):

    data: x ~ (1/8) sum_k N(mu_k, std^2 I),  mu_k = radius (cos 2 pi k/8, sin 2 pi k/8)
    make m pairs (G_i, D_i), each with its own Adam optimizers
    for step = 1..S:
        for i = 1..m:                                          # (1) one GAN step per pair
            x ~ data, z ~ N(0, I);  fake = G_i(z)
            D_i: minimise  -log D_i(x) - log(1 - D_i(fake))     # (2) discriminator step
            G_i: minimise  -log D_i(G_i(z))  (non-saturating)   # (3) generator step
        if K > 0 and step % K == 0:                            # (4) GAP exchange
            draw a random perfect matching of {1..m} into m/2 pairs (a, b)
            swap (D_a, its Adam state) <-> (D_b, its Adam state); generators stay put
        every E steps: metrics of each G_i on fixed latents     # (5) VEEGAN metrics
    best generator = most modes covered (ties: higher quality), chosen on a separate latent batch

Metrics (Srivastava et al. 2017, VEEGAN, Sec. 5.1, on the Metz et al. 2016 ring): a sample is
"high quality" when it lies within 3 std of its nearest mode; quality = share of such samples; a mode
is covered when at least `min_mode_share` of all samples are high-quality samples nearest to it. We add
"modes reached" (a mode is the nearest mode of at least that share of samples, however far), which still
counts the modes of a generator too blurred for any sample to be high quality.

Settings: the ring, the generator and the optimizer as we read Metz et al. 2016, App. A (G: 2 ReLU layers
of 128 on a 256-d Gaussian latent; Adam, beta1 0.5). Ours, not theirs: a 2-layer discriminator that learns
faster than the generator (lr_d 1e-3, lr_g 3e-4), batch 256, 5000 steps, the non-saturating G loss, chosen so
that a plain GAN collapses sharply onto a few modes, the picture GAP is meant to fix (docs/design.md says why and
how they were chosen). The experiment's runner, files and CLI are experiments/gap_eval.py.

Randomness: one seed -> four torch.Generators (init, data+latents, pairing, evaluation latents), so a
GAN run (K = 0) and a GAP run of the same seed start from the same weights and see the same data until
the first swap. Training runs with one torch thread (small networks: a second thread buys nothing).
"""
from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn


@dataclass(frozen=True)
class GapToyConfig:
    """One GAN/GAP run. Ring and generator follow Metz et al. 2016 (App. A) as reused by VEEGAN; the
    discriminator and the learning rates are ours (module docstring: why)."""

    n_modes: int = 8
    """Gaussians on the ring (Metz et al. 2016; VEEGAN 2D Ring)."""
    radius: float = 2.0
    """Radius of the ring (Metz et al. 2016)."""
    std: float = 0.02
    """Standard deviation of each Gaussian (Metz et al. 2016)."""
    latent_dim: int = 256
    """Dimension of z ~ N(0, I) (Metz et al. 2016)."""
    g_hidden: int = 128
    """Width of the generator's hidden ReLU layers (Metz et al. 2016)."""
    g_layers: int = 2
    """Hidden layers of the generator (Metz et al. 2016)."""
    d_hidden: int = 128
    """Width of the discriminator's hidden ReLU layers (Metz et al. 2016)."""
    d_layers: int = 2
    """Hidden layers of the discriminator (Metz et al. use 1). A second layer lets D draw boundaries at the
    0.02 scale of the modes, which is what pulls G's samples onto them (module docstring: why)."""
    lr_g: float = 3e-4
    """Adam learning rate of each generator (Metz et al. 2016: 1e-4). Slower than D on purpose: G then
    sits on the one or two modes D currently rewards and sharpens there, the classic collapse we want
    GAP to fight (with equal rates a single GAN spreads by itself)."""
    lr_d: float = 1e-3
    """Adam learning rate of each discriminator (Metz et al. 2016: 1e-4); slower, it does not sharpen G."""
    beta1: float = 0.5
    """Adam beta1 for all optimizers (Metz et al. 2016; DCGAN's usual value)."""
    batch_size: int = 256
    """Real and fake samples per GAN step; Metz et al. 2016 use 512, halved for our CPU budget."""
    g_loss: str = "nonsaturating"
    """'nonsaturating' (-log D(G(z)), Goodfellow et al. 2014's practical choice) or 'minimax'."""
    steps: int = 5000
    """GAN steps per pair (one D and one G update each); our CPU-budget choice (Metz plot 25k), past where a
    plain GAN's quality levels off."""
    m: int = 4
    """Number of GANs trained side by side (PRCG Sec. 5.2 uses m in {2, 4}; 4 here)."""
    swap_every: int = 500
    """K: steps between discriminator exchanges, 0 = none (m plain GANs). GAP gives no K for this toy;
    the experiment (experiments/gap_eval.py) runs K in {100, 500, 2000}, i.e. 50, 10 and 2 exchanges in 5000
    steps."""
    eval_every: int = 250
    """Steps between metric evaluations."""
    n_eval: int = 2500
    """Generator samples per metric evaluation (VEEGAN uses 2500)."""
    hq_stds: float = 3.0
    """A sample is high quality within this many std of its nearest mode (VEEGAN)."""
    min_mode_share: float = 0.01
    """Mode covered when this share of samples are HQ at it; our choice (1/12.5 of a perfect 12.5%)."""

    def __post_init__(self):
        def need(ok: bool, field: str, rule: str):
            if not ok:
                raise ValueError(f"GapToyConfig.{field} must be {rule}; got {getattr(self, field)!r}")

        for f in ("n_modes", "latent_dim", "g_hidden", "g_layers", "d_hidden", "d_layers", "batch_size",
                  "steps", "m", "eval_every", "n_eval"):
            need(isinstance(getattr(self, f), int) and getattr(self, f) >= 1, f, "an integer >= 1")
        for f in ("radius", "std", "lr_g", "lr_d", "hq_stds"):
            need(getattr(self, f) > 0, f, "> 0")
        need(0.0 <= self.beta1 < 1.0, "beta1", "in [0, 1)")
        need(self.g_loss in ("nonsaturating", "minimax"), "g_loss", "'nonsaturating' or 'minimax'")
        need(0.0 < self.min_mode_share <= 1.0, "min_mode_share", "in (0, 1]")
        need(isinstance(self.swap_every, int) and self.swap_every >= 0, "swap_every", "an integer >= 0")
        # A perfect matching needs an even number of models (Alg. 1: m/2 pairs that include all models).
        need(self.swap_every == 0 or (self.m >= 2 and self.m % 2 == 0), "m",
             "even and >= 2 when swap_every > 0")

    @classmethod
    def tiny(cls, **kw) -> GapToyConfig:
        """A seconds-long run for tests: small nets, few steps, a swap every 5 steps."""
        base = {"latent_dim": 8, "g_hidden": 16, "d_hidden": 16, "batch_size": 32, "steps": 20, "m": 4,
                "swap_every": 5, "eval_every": 10, "n_eval": 200}
        return cls(**{**base, **kw})


# ---- The data: a ring of n_modes Gaussians --------------------------------------------------------
def ring_modes(cfg: GapToyConfig) -> torch.Tensor:
    """(n_modes, 2) centres mu_k = radius (cos 2 pi k / n, sin 2 pi k / n)."""
    angle = 2 * math.pi * torch.arange(cfg.n_modes, dtype=torch.float64) / cfg.n_modes
    return (cfg.radius * torch.stack([angle.cos(), angle.sin()], dim=1)).float()


def sample_ring(cfg: GapToyConfig, n: int, gen: torch.Generator) -> torch.Tensor:
    """(n, 2) samples of the mixture with equal weights."""
    k = torch.randint(cfg.n_modes, (n,), generator=gen)
    return ring_modes(cfg)[k] + cfg.std * torch.randn(n, 2, generator=gen)


# ---- Metrics (VEEGAN Sec. 5.1) --------------------------------------------------------------------
def mode_metrics(samples: torch.Tensor, cfg: GapToyConfig) -> dict:
    """samples (n, 2) -> modes_covered (VEEGAN), hq_share, counts (n_modes,) of HQ samples per mode,
    and modes_reached: modes that are the nearest mode of >= min_mode_share of all samples, however far
    (our addition: it sees collapse even while samples are still too blurred to be high quality)."""
    samples = torch.as_tensor(samples, dtype=torch.float32)
    dist = torch.cdist(samples, ring_modes(cfg))  # (n, n_modes)
    near, k = dist.min(dim=1)
    hq = near <= cfg.hq_stds * cfg.std
    need = cfg.min_mode_share * len(samples)
    counts = torch.bincount(k[hq], minlength=cfg.n_modes)
    reached = int((torch.bincount(k, minlength=cfg.n_modes) >= need).sum())
    return {"modes_covered": int((counts >= need).sum()), "hq_share": float(hq.float().mean()),
            "counts": counts.tolist(), "modes_reached": reached}


# ---- Networks: MLPs initialised from an explicit generator ----------------------------------------
def mlp(sizes: list[int], gen: torch.Generator) -> nn.Sequential:
    """Linear layers of the given widths with ReLU between; PyTorch's default init, drawn from gen."""
    layers = []
    for i, (a, b) in enumerate(itertools.pairwise(sizes)):
        lin = nn.utils.skip_init(nn.Linear, a, b)  # skip_init: no draw from the global RNG
        nn.init.kaiming_uniform_(lin.weight, a=math.sqrt(5), generator=gen)
        nn.init.uniform_(lin.bias, -1 / math.sqrt(a), 1 / math.sqrt(a), generator=gen)
        layers += [lin] if i == len(sizes) - 2 else [lin, nn.ReLU()]
    return nn.Sequential(*layers)


class Population:
    """m GANs. Slot i holds generator i with its optimizer, and the discriminator it currently faces."""

    def __init__(self, cfg: GapToyConfig, gen: torch.Generator):
        adam = {"betas": (cfg.beta1, 0.999)}
        self.G = [mlp([cfg.latent_dim] + [cfg.g_hidden] * cfg.g_layers + [2], gen) for _ in range(cfg.m)]
        self.D = [mlp([2] + [cfg.d_hidden] * cfg.d_layers + [1], gen) for _ in range(cfg.m)]
        self.opt_G = [torch.optim.Adam(g.parameters(), lr=cfg.lr_g, **adam) for g in self.G]
        self.opt_D = [torch.optim.Adam(d.parameters(), lr=cfg.lr_d, **adam) for d in self.D]
        # d_id[i]: which discriminator (by birth index) slot i holds now; logged to show the exchanges.
        self.d_id = list(range(cfg.m))


# ---- Pseudocode (4): random perfect matching and the exchange --------------------------------------
def random_pairing(m: int, gen: torch.Generator) -> list[tuple[int, int]]:
    """A uniformly random perfect matching of range(m) (m even) as m/2 pairs (a, b), a < b."""
    if m < 2 or m % 2:
        raise ValueError(f"random_pairing: m must be even and >= 2; got {m}")
    perm = torch.randperm(m, generator=gen).tolist()
    return [tuple(sorted(perm[i:i + 2])) for i in range(0, m, 2)]


def swap_discriminators(pop: Population, pairs: list[tuple[int, int]]) -> None:
    """Exchange discriminators between the paired slots. The Adam optimizer holds references to its
    own discriminator's parameters, so moving (D, opt_D) together moves the optimizer state with it
    (trap: swapping only the modules would leave each D with the other's moment estimates)."""
    for a, b in pairs:
        pop.D[a], pop.D[b] = pop.D[b], pop.D[a]
        pop.opt_D[a], pop.opt_D[b] = pop.opt_D[b], pop.opt_D[a]
        pop.d_id[a], pop.d_id[b] = pop.d_id[b], pop.d_id[a]


# ---- Pseudocode (1)-(3): one GAN step for slot i ---------------------------------------------------
def gan_step(pop: Population, i: int, cfg: GapToyConfig, gen: torch.Generator) -> tuple[float, float]:
    """One discriminator then one generator update of slot i; returns (loss_d, loss_g)."""
    G, D, opt_G, opt_D = pop.G[i], pop.D[i], pop.opt_G[i], pop.opt_D[i]
    real = sample_ring(cfg, cfg.batch_size, gen)                                   # (B, 2)
    fake = G(torch.randn(cfg.batch_size, cfg.latent_dim, generator=gen))          # (B, 2)
    ones, zeros = torch.ones(cfg.batch_size, 1), torch.zeros(cfg.batch_size, 1)
    # (2) logits with BCE: -log sigmoid(l) is the stable form of -log D.
    loss_d = (F.binary_cross_entropy_with_logits(D(real), ones)
              + F.binary_cross_entropy_with_logits(D(fake.detach()), zeros))
    opt_D.zero_grad(set_to_none=True)
    loss_d.backward()
    opt_D.step()
    # (3) against the updated D; the G loss also fills D's grads, cleared at D's next zero_grad.
    logit = D(fake)
    if cfg.g_loss == "nonsaturating":
        loss_g = F.binary_cross_entropy_with_logits(logit, ones)
    else:  # minimax: minimise log(1 - D(G(z))) = -BCE(logit, 0)
        loss_g = -F.binary_cross_entropy_with_logits(logit, zeros)
    opt_G.zero_grad(set_to_none=True)
    loss_g.backward()
    opt_G.step()
    return float(loss_d.detach()), float(loss_g.detach())


def _streams(seed: int) -> dict[str, torch.Generator]:
    """Independent torch.Generators for init, data+latents, pairing and evaluation, from one seed."""
    states = np.random.SeedSequence(seed).generate_state(4, dtype=np.uint64)
    return {k: torch.Generator().manual_seed(int(s) >> 1)
            for k, s in zip(("init", "data", "pair", "eval"), states)}


METRICS = ("modes_covered", "modes_reached", "hq_share")


@torch.no_grad()
def _evaluate(pop: Population, z_sel: torch.Tensor, z_eval: torch.Tensor, cfg: GapToyConfig):
    """Metrics of each generator on z_eval: {metric: m values}; the best slot is picked on z_sel, a
    separate batch, so the reported number carries no selection bias."""
    rep = [mode_metrics(g(z_eval), cfg) for g in pop.G]
    sel = [mode_metrics(g(z_sel), cfg) for g in pop.G]
    best = max(range(cfg.m), key=lambda i: (sel[i]["modes_covered"], sel[i]["hq_share"],
                                            sel[i]["modes_reached"], -i))
    return {k: [r[k] for r in rep] for k in METRICS}, best


def train(cfg: GapToyConfig, seed: int = 0, snapshot_steps: tuple[int, ...] = (),
          n_snapshot: int = 300) -> tuple[dict, Population]:
    """Train m GANs (GAP when cfg.swap_every > 0). Returns (history, the trained population). The history: step
    (T,); modes_covered, modes_reached, hq_share (T, m); best (T,) slot picked on the selection batch; d_id (T, m)
    the discriminator each slot holds; snapshots {step: m lists of n_snapshot (x, y)}."""
    torch.set_num_threads(1)
    rng = _streams(seed)
    pop = Population(cfg, rng["init"])
    z_sel = torch.randn(cfg.n_eval, cfg.latent_dim, generator=rng["eval"])
    z_eval = torch.randn(cfg.n_eval, cfg.latent_dim, generator=rng["eval"])
    h: dict = {k: [] for k in ("step", *METRICS, "best", "d_id")}
    h["snapshots"] = {}

    def record(step: int):
        # metrics on the fixed grid (every eval_every and the last step), snapshots where asked
        if step % cfg.eval_every == 0 or step == cfg.steps:
            metrics, best = _evaluate(pop, z_sel, z_eval, cfg)
            for k, v in {"step": step, **metrics, "best": best, "d_id": list(pop.d_id)}.items():
                h[k].append(v)
        if step in snapshot_steps:
            with torch.no_grad():
                h["snapshots"][step] = [g(z_eval[:n_snapshot]).tolist() for g in pop.G]

    record(0)
    for step in range(1, cfg.steps + 1):
        for i in range(cfg.m):
            gan_step(pop, i, cfg, rng["data"])
        if cfg.swap_every and step % cfg.swap_every == 0:
            swap_discriminators(pop, random_pairing(cfg.m, rng["pair"]))
        record(step)
    return h, pop
