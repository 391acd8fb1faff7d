"""gap_toy: metric oracles, the discriminator exchange, determinism, standalone copy, bad configs."""
import json
import math

import pytest
import torch

from prcg_minimal import gap_toy as gt
from prcg_minimal.experiments import gap_eval
from prcg_minimal.gap_toy import GapToyConfig


def test_ring_modes_lie_on_the_circle_at_equal_angles():
    cfg = GapToyConfig()
    mu = gt.ring_modes(cfg)
    assert mu.shape == (8, 2)
    assert torch.allclose(mu.norm(dim=1), torch.full((8,), 2.0), atol=1e-6)
    gaps = (mu - mu.roll(1, 0)).norm(dim=1)  # neighbouring centres: 2 r sin(pi / 8)
    assert torch.allclose(gaps, torch.full((8,), 4 * math.sin(math.pi / 8)), atol=1e-5)


def test_data_samples_are_balanced_and_have_the_set_std():
    cfg = GapToyConfig()
    x = gt.sample_ring(cfg, 40_000, torch.Generator().manual_seed(0))
    d, k = torch.cdist(x, gt.ring_modes(cfg)).min(dim=1)
    share = torch.bincount(k, minlength=8).float() / len(x)
    assert torch.allclose(share, torch.full((8,), 1 / 8), atol=0.01)
    # distance to the centre of a 2-D isotropic Gaussian is Rayleigh: mean std * sqrt(pi / 2)
    assert abs(float(d.mean()) - 0.02 * math.sqrt(math.pi / 2)) < 5e-4


def test_metrics_samples_exactly_at_all_modes():
    cfg = GapToyConfig()
    x = gt.ring_modes(cfg).repeat(250, 1)  # 2000 samples, 250 on each centre
    m = gt.mode_metrics(x, cfg)
    assert m["modes_covered"] == 8 and m["modes_reached"] == 8
    assert m["hq_share"] == 1.0
    assert m["counts"] == [250] * 8


def test_metrics_samples_at_one_mode():
    cfg = GapToyConfig()
    x = gt.ring_modes(cfg)[3].repeat(2000, 1)
    m = gt.mode_metrics(x, cfg)
    assert m["modes_covered"] == 1 and m["modes_reached"] == 1
    assert m["hq_share"] == 1.0
    assert m["counts"] == [0, 0, 0, 2000, 0, 0, 0, 0]


def test_metrics_uniform_noise_matches_the_area_ratio():
    cfg = GapToyConfig()
    n = 40_000
    x = 6 * torch.rand(n, 2, generator=torch.Generator().manual_seed(1)) - 3  # uniform on [-3, 3]^2
    m = gt.mode_metrics(x, cfg)
    # 8 disjoint discs of radius 3 std inside the box: P(high quality) = 8 pi (0.06)^2 / 36
    p = 8 * math.pi * (3 * 0.02) ** 2 / 36
    assert abs(m["hq_share"] - p) < 4 * math.sqrt(p * (1 - p) / n)
    assert m["modes_covered"] == 0  # about 13 HQ samples per mode, far below 1% of 40000
    assert m["modes_reached"] == 8  # nearest-mode cells all get a share of the plane


def test_a_mode_needs_the_minimum_share_to_count():
    cfg = GapToyConfig(min_mode_share=0.1)
    mu = gt.ring_modes(cfg)
    x = torch.cat([mu[0].repeat(95, 1), mu[1].repeat(5, 1)])  # 5% at mode 1: below 10%
    assert gt.mode_metrics(x, cfg)["modes_covered"] == 1


def test_random_pairing_is_a_perfect_matching_and_varies():
    gen = torch.Generator().manual_seed(0)
    seen = set()
    for _ in range(50):
        pairs = gt.random_pairing(4, gen)
        assert sorted(i for p in pairs for i in p) == [0, 1, 2, 3] and len(pairs) == 2
        seen.add(tuple(sorted(pairs)))
    assert len(seen) == 3  # the three perfect matchings of 4 models all occur
    with pytest.raises(ValueError, match="m must be even"):
        gt.random_pairing(3, gen)


def _snapshot(pop):
    # identity and values of every module and its optimizer state, per slot
    return {
        "G": [{k: v.clone() for k, v in g.state_dict().items()} for g in pop.G],
        "D": [{k: v.clone() for k, v in d.state_dict().items()} for d in pop.D],
        "optG": [[s["exp_avg"].clone() for s in o.state.values()] for o in pop.opt_G],
        "optD": [[s["exp_avg"].clone() for s in o.state.values()] for o in pop.opt_D],
        "ids": ([id(g) for g in pop.G], [id(d) for d in pop.D], [id(o) for o in pop.opt_G]),
    }


def test_swap_moves_discriminators_with_their_optimizer_state_and_nothing_else():
    cfg = GapToyConfig.tiny()
    pop = gt.Population(cfg, torch.Generator().manual_seed(0))
    gen = torch.Generator().manual_seed(1)
    for i in range(cfg.m):  # a few steps so every Adam state exists and differs between slots
        for _ in range(3):
            gt.gan_step(pop, i, cfg, gen)
    before = _snapshot(pop)
    d_objs = list(pop.D)
    gt.swap_discriminators(pop, [(0, 2), (1, 3)])
    after = _snapshot(pop)
    perm = [2, 3, 0, 1]
    for i in range(cfg.m):
        assert pop.D[i] is d_objs[perm[i]]
        for k, v in before["D"][perm[i]].items():
            assert torch.equal(after["D"][i][k], v)
        for a, b in zip(after["optD"][i], before["optD"][perm[i]]):
            assert torch.equal(a, b)
        # the optimizer in slot i steps the parameters of the discriminator in slot i
        assert {id(p) for p in pop.opt_D[i].param_groups[0]["params"]} == {id(p) for p in pop.D[i].parameters()}
        # generators and their optimizers stay where they were, unchanged
        for k, v in before["G"][i].items():
            assert torch.equal(after["G"][i][k], v)
        for a, b in zip(after["optG"][i], before["optG"][i]):
            assert torch.equal(a, b)
    assert after["ids"][0] == before["ids"][0] and after["ids"][2] == before["ids"][2]
    assert pop.d_id == perm
    assert not torch.equal(before["D"][0]["0.weight"], before["D"][2]["0.weight"])  # the swap is visible


def test_gap_run_swaps_on_schedule_and_gan_run_never_does():
    cfg = GapToyConfig.tiny()
    h_gap, _ = gt.train(cfg, seed=3)
    h_gan, _ = gt.train(GapToyConfig.tiny(swap_every=0), seed=3)
    assert h_gap["step"] == [0, 10, 20]
    assert all(ids == [0, 1, 2, 3] for ids in h_gan["d_id"])
    assert h_gap["d_id"][0] == [0, 1, 2, 3] and sorted(h_gap["d_id"][-1]) == [0, 1, 2, 3]
    assert any(ids != [0, 1, 2, 3] for ids in h_gap["d_id"][1:])
    # same seed: identical start, and identical until the first exchange at step 5
    assert h_gap["hq_share"][0] == h_gan["hq_share"][0]
    h_gap5, _ = gt.train(GapToyConfig.tiny(steps=5, eval_every=5), seed=3)
    h_gan5, _ = gt.train(GapToyConfig.tiny(steps=5, eval_every=5, swap_every=0), seed=3)
    assert h_gap5["hq_share"] == h_gan5["hq_share"] and h_gap5["modes_reached"] == h_gan5["modes_reached"]


def test_same_seed_same_numbers_and_other_seed_differs(tmp_path):
    cfg = GapToyConfig.tiny()
    a, pop = gt.train(cfg, seed=7, snapshot_steps=(0, 20), n_snapshot=5)
    gap_eval.write_run(tmp_path / "a", cfg, 7, a, pop)
    b, _ = gt.train(cfg, seed=7, snapshot_steps=(0, 20), n_snapshot=5)
    c, _ = gt.train(cfg, seed=8, snapshot_steps=(0, 20), n_snapshot=5)
    assert a == b
    assert a["snapshots"] != c["snapshots"]
    ck = torch.load(tmp_path / "a" / "checkpoint.pt", weights_only=True)
    assert ck["step"] == 20 and len(ck["generators"]) == 4 and ck["d_id"] == a["d_id"][-1]
    assert (tmp_path / "a" / "progress.csv").read_text().count("\n") == 1 + len(a["step"])
    assert (tmp_path / "a" / "config.json").exists()


def test_training_does_not_touch_the_global_rng():
    torch.manual_seed(123)
    expected = torch.rand(3)
    torch.manual_seed(123)
    gt.train(GapToyConfig.tiny(steps=2), seed=0)
    assert torch.equal(torch.rand(3), expected)


def test_run_experiment_writes_curves_and_snapshots(tmp_path):
    cfg = GapToyConfig.tiny()
    # step 5 is off the evaluation grid: it gets a snapshot but no metric row
    res = gap_eval.run_experiment(cfg, seeds=[0, 1], out_dir=tmp_path, ks=[5, 10], snapshot_steps=(0, 5, 20),
                            log=lambda s: None)
    assert list(res["steps"]) == [0, 10, 20]
    assert {k[0] for k in res if k != "steps"} == {"GAN", "GAP K=5", "GAP K=10"}
    assert res[("GAP K=5", "per_generator", "modes_covered")].shape == (8, 3)
    assert res[("GAN", "best", "hq_share")].shape == (2, 3)
    assert res[("GAN", "member_mean", "hq_share")].shape == (2, 3)
    assert not any(torch.tensor(v).isnan().any() for k, v in res.items() if k != "steps")
    snaps = gap_eval.load_snapshots(tmp_path)
    assert snaps[("GAN", 20, 3)].shape == (100, 2)  # n_snapshot = 100 < n_eval = 200
    assert ("GAP K=10", 5, 0) in snaps and ("GAN", 0, 0) in snaps
    meta = json.loads((tmp_path / "config.json").read_text())
    assert meta["ks"] == [5, 10] and meta["seeds"] == [0, 1] and meta["wall_s"] >= 0
    # each method is exactly train() with its K: GAN with 0, GAP with K
    for k in (0, 10):
        h, _ = gt.train(GapToyConfig.tiny(swap_every=k), seed=1)
        per = res[(gap_eval.method_name(k), "per_generator", "hq_share")].reshape(2, 4, 3)[1]
        assert torch.allclose(torch.tensor(per.T), torch.tensor(h["hq_share"]).double(), atol=5e-5)
    # K = 5 and K = 10 differ after the first exchange at step 5 (otherwise the K axis would be fake)
    assert (snaps[("GAP K=5", 5, 0)] == snaps[("GAP K=10", 5, 0)]).all()
    assert not (snaps[("GAP K=5", 20, 0)] == snaps[("GAP K=10", 20, 0)]).all()


def test_load_curves_views_members_their_mean_per_run_and_the_best(tmp_path):
    # 2 seeds x 2 members x 2 steps of one method, written out of order; the run (seed) is the unit
    rows = ["method,seed,step,generator,modes_covered,modes_reached,hq_share,selected",
            "GAP K=5,1,10,1,3,6,0.2000,1", "GAP K=5,0,0,0,1,2,0.5000,1", "GAP K=5,0,0,1,2,4,0.2500,0",
            "GAP K=5,0,10,0,4,4,1.0000,0", "GAP K=5,0,10,1,2,2,0.0000,1", "GAP K=5,1,0,0,1,1,0.1000,0",
            "GAP K=5,1,0,1,1,3,0.3000,1", "GAP K=5,1,10,0,2,8,0.6000,0"]
    (tmp_path / "curves.csv").write_text("\n".join(rows) + "\n")
    res = gap_eval.load_curves(tmp_path)
    assert res["steps"].tolist() == [0, 10]
    assert res[("GAP K=5", "per_generator", "modes_covered")].tolist() == [[1, 4], [2, 2], [1, 2], [1, 3]]
    assert res[("GAP K=5", "member_mean", "modes_covered")].tolist() == [[1.5, 3.0], [1.0, 2.5]]
    assert res[("GAP K=5", "member_mean", "modes_reached")].tolist() == [[3.0, 3.0], [2.0, 7.0]]
    assert res[("GAP K=5", "member_mean", "hq_share")].ravel().tolist() == pytest.approx([0.375, 0.5, 0.2, 0.4])
    assert res[("GAP K=5", "best", "modes_covered")].tolist() == [[1, 2], [1, 3]]


def test_best_of_m_is_picked_on_the_selection_batch_and_reported_on_the_other():
    cfg = GapToyConfig.tiny(m=2, latent_dim=1, n_eval=800)
    mu = gt.ring_modes(cfg)

    class ModeOfZ(torch.nn.Module):  # sends z in [k/8, (k+1)/8) to mode k
        def forward(self, z):
            return mu[(z[:, 0] * 8).long().clamp(0, 7)]

    class OneMode(torch.nn.Module):
        def forward(self, z):
            return mu[2].expand(len(z), 2)

    pop = type("Pop", (), {"G": [OneMode(), ModeOfZ()]})()
    z_sel = torch.arange(800.0)[:, None] / 800  # member 1 covers all 8 modes on the selection batch ...
    z_eval = torch.zeros(800, 1)                # ... and only mode 0 on the reporting batch
    metrics, best = gt._evaluate(pop, z_sel, z_eval, cfg)
    assert best == 1  # on z_eval both cover one mode with quality 1, and the tie would go to member 0
    assert metrics["modes_covered"] == [1, 1] and metrics["hq_share"] == [1.0, 1.0]


def test_copying_the_module_alone_runs_its_tiny_config(standalone):
    out = standalone(["prcg_minimal/gap_toy.py"], (
        "import gap_toy\n"
        "h, pop = gap_toy.train(gap_toy.GapToyConfig.tiny(), seed=0)\n"
        "print('steps', h['step'][-1], 'members', len(h['modes_covered'][-1]))\n"))
    assert "steps 20 members 4" in out


@pytest.mark.parametrize("field, value, match", [
    ("n_modes", 0, r"n_modes must be an integer >= 1"),
    ("std", 0.0, r"std must be > 0"),
    ("lr_d", -1e-4, r"lr_d must be > 0"),
    ("beta1", 1.0, r"beta1 must be in \[0, 1\)"),
    ("g_loss", "wasserstein", r"g_loss must be 'nonsaturating' or 'minimax'"),
    ("min_mode_share", 0.0, r"min_mode_share must be in \(0, 1\]"),
    ("swap_every", -1, r"swap_every must be an integer >= 0"),
    ("m", 3, r"m must be even and >= 2 when swap_every > 0"),
    ("batch_size", 2.5, r"batch_size must be an integer >= 1"),
])
def test_bad_config_raises_naming_the_field(field, value, match):
    with pytest.raises(ValueError, match=r"GapToyConfig\." + match):
        GapToyConfig(**{field: value})


def test_plain_gan_may_have_odd_m_and_experiment_needs_k(tmp_path):
    assert GapToyConfig(m=3, swap_every=0).m == 3
    with pytest.raises(ValueError, match="ks"):
        gap_eval.run_experiment(GapToyConfig.tiny(swap_every=0), [0], tmp_path)
    with pytest.raises(ValueError, match="ks"):
        gap_eval.run_experiment(GapToyConfig.tiny(), [0], tmp_path, ks=[100, 0])
