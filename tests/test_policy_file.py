"""Policy files: folded networks that act as the live actors, the format checks, and the CLI's evaluate / render
on a run folder that holds only policies.npz."""
from __future__ import annotations

import csv
import json
import re

import numpy as np
import pytest
import torch
from PIL import Image

from prcg_minimal import __main__ as cli
from prcg_minimal import evaluate, ppo
from prcg_minimal.experiments import policy_file, registry, replay, reproduce, runs
from prcg_minimal.experiments.policy_file import fold
from prcg_minimal.experiments.runs import folded_mean

META = {"task": "point", "method": "prcg", "seed": 0, "iteration": 3, "fidelity": "kinematic", "reported": "1"}


def _obs(n: int, dim: int, seed: int = 0) -> np.ndarray:
    return (2.0 * np.random.default_rng(seed).standard_normal((n, dim))).astype(np.float32)


def _actor(obs_dim: int, act_dim: int, hidden: tuple, acts: tuple, seed: int = 0) -> ppo.Actor:
    """A random actor with non-trivial normalizer statistics and O(1) outputs (the init's last layer is 0.01)."""
    gen = torch.Generator().manual_seed(seed)
    a = ppo.Actor(obs_dim, act_dim, ppo.PPOConfig(hidden=hidden, activations=acts), gen)
    with torch.no_grad():
        a.norm.mean.normal_(generator=gen)
        a.norm.var.uniform_(0.3, 3.0, generator=gen)
        a.mu[-1].weight.mul_(100.0)
        a.mu[-1].bias.normal_(generator=gen)
        a.log_std.fill_(-0.5)
    return a


def _steering_actor() -> ppo.Actor:
    """A hand-set point-task actor, mean ~ 3 * (goal - position) clipped by the env: it wins the near starts
    and runs into the wall from the far ones, so the success rates it gets are a mix of 0 and 1."""
    a = ppo.Actor(4, 2, ppo.PPOConfig(hidden=(4, 4)), torch.Generator().manual_seed(0))
    with torch.no_grad():
        for m in a.mu:
            if isinstance(m, torch.nn.Linear):
                m.weight.zero_(), m.bias.zero_()
        a.mu[0].weight[0, 2], a.mu[0].weight[1, 3] = 0.1, 0.1  # h = tanh(0.1 * (goal - position))
        a.mu[2].weight.copy_(torch.eye(4))
        a.mu[4].weight[0, 0], a.mu[4].weight[1, 1] = 30.0, 30.0
    return a


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    """A tiny PRCG(2) run and a tiny ensemble run on the point task, each saved into a folder holding only
    policies.npz."""
    root = tmp_path_factory.mktemp("runs")
    out = {}
    for method, kw in (("prcg", {"m": 2, "iterations": 3}), ("ensemble", {"iterations": 2})):
        _, learners, exchange = runs.train_run("point", method, root / method, tiny=True, eval_every=0,
                                               verbose=False, **kw)
        agents = [ln.agent for ln in learners]
        actors, combined = reproduce.run_actors(method, agents, exchange)
        path = policy_file.save(root / f"{method}_only" / "policies.npz", actors, combined,
                                meta={**META, "method": method})
        out[method] = {"agents": agents, "file": path, "run": root / method}
    return out


def test_file_actions_equal_the_live_actors(trained):
    agents, pols = trained["prcg"]["agents"], policy_file.load(trained["prcg"]["file"])
    assert list(pols) == ["0", "1"] and float(agents[0].actor.norm.count) > 1  # the normalizer was updated
    obs = _obs(64, 4)
    for name, agent in zip(pols, agents):
        live = agent.actor.mean(torch.as_tensor(obs)).detach().numpy()
        np.testing.assert_allclose(pols[name](obs), live, rtol=0, atol=1e-5)
        np.testing.assert_allclose(pols[name](obs), folded_mean(agent.actor)(obs), rtol=0, atol=1e-5)
        one = pols[name](obs[3])
        assert one.shape == (2,) and one.dtype == np.float32
        np.testing.assert_allclose(one, live[3], rtol=0, atol=1e-5)
        np.testing.assert_array_equal(pols[name].log_std, agent.actor.log_std.detach().numpy())
    assert policy_file.load_meta(trained["prcg"]["file"]) == META | {"method": "prcg"}


def test_combine_is_the_mean_of_the_mean_actions():
    g = torch.Generator().manual_seed(0)
    agents = [ppo.make_agent(4, 2, ppo.PPOConfig.tiny(), g) for _ in range(2)]
    obs = np.array([0.1, -0.2, 0.3, 0.4], np.float32)
    means = [ppo.numpy_policy(a.actor) for a in agents]
    out = policy_file.combine(means)(obs)
    assert out.dtype == np.float32 and out.shape == (2,)
    np.testing.assert_allclose(out, (means[0](obs) + means[1](obs)) / 2, rtol=1e-6)
    assert not np.allclose(out, means[0](obs))  # the two actors differ, so the mean is neither of them


def test_combine_refuses_no_policies():
    with pytest.raises(ValueError, match=r"^combine: policies must hold at least one policy; got none$"):
        policy_file.combine([])


def test_ensemble_file_holds_the_combined_policy(trained):
    agents, pols = trained["ensemble"]["agents"], policy_file.load(trained["ensemble"]["file"])
    assert list(pols) == ["0", "1", "ens"] and [m.name for m in pols["ens"].members] == ["0", "1"]
    obs = _obs(16, 4, seed=1)
    live = runs.policies("ensemble", agents)["ens"]  # the live run's ensemble, as the harness evaluates it
    np.testing.assert_allclose(np.stack([pols["ens"](o) for o in obs]), np.stack([live(o) for o in obs]),
                               rtol=0, atol=1e-5)
    np.testing.assert_allclose(pols["ens"](obs), 0.5 * (pols["0"](obs) + pols["1"](obs)), rtol=0, atol=1e-7)
    assert pols["ens"].log_std is None


def test_six_experiments_give_the_same_success_from_the_file(trained, tmp_path):
    env = registry.env_fn_for("point")()
    pols = policy_file.load(trained["prcg"]["file"])
    for name, agent in zip(pols, trained["prcg"]["agents"]):
        assert evaluate.evaluate_policy(pols[name], env, 3) == evaluate.evaluate_policy(folded_mean(agent.actor),
                                                                                         env, 3)
    steer = _steering_actor()
    path = policy_file.save(tmp_path / "steer.npz", {"s": steer})
    from_file = evaluate.evaluate_policy(policy_file.load(path)["s"], env, 3)
    assert from_file == evaluate.evaluate_policy(folded_mean(steer), env, 3)
    assert from_file[1] == 1.0 and from_file[3] == 0.0  # a mix: the comparison above is not between zeros


@pytest.mark.parametrize("acts, n_layers", [(("tanh", "identity"), 2), (("tanh", "tanh"), 3),
                                            (("identity", "identity", "relu"), 2), (("relu", "identity"), 2)])
def test_folding_is_exact(acts, n_layers, tmp_path):
    a = _actor(5, 3, (16,) * len(acts), acts)
    path = policy_file.save(tmp_path / "p.npz", {"a": a})
    obs = _obs(128, 5)
    got = policy_file.load(path)["a"](obs)
    np.testing.assert_allclose(got, a.mean(torch.as_tensor(obs)).detach().numpy(), rtol=0, atol=1e-5)
    assert np.abs(got).max() > 0.1  # O(1) actions: atol 1e-5 is a real bound
    with np.load(path) as f:
        assert sum(k.startswith("actor/a/W") for k in f.files) == n_layers
        assert f["actor/a/activations"].tolist() == [x for x in acts if x != "identity"]
        if acts == ("tanh", "identity"):  # the paper's layout: (W3 W2) h + (W3 b2 + b3), h = tanh(W1 z + b1)
            (w2, b2), (w3, b3) = [(m.weight.detach().double().numpy(), m.bias.detach().double().numpy())
                                  for m in (a.mu[2], a.mu[4])]
            np.testing.assert_allclose(f["actor/a/W1"], (w3 @ w2).T, rtol=1e-6, atol=1e-6)
            np.testing.assert_allclose(f["actor/a/b1"], w3 @ b2 + b3, rtol=1e-6, atol=1e-6)
            assert f["actor/a/W0"].dtype == np.float32


def test_fold_merges_a_run_of_identity_layers():
    rng = np.random.default_rng(0)
    ws = [rng.standard_normal((3, 4)), rng.standard_normal((4, 5)), rng.standard_normal((5, 2))]
    bs = [rng.standard_normal(4), rng.standard_normal(5), rng.standard_normal(2)]
    fw, fb, fa = fold(ws, bs, ["identity", "identity"])
    x = rng.standard_normal((7, 3))
    assert fa == [] and len(fw) == 1
    np.testing.assert_allclose(x @ fw[0] + fb[0], ((x @ ws[0] + bs[0]) @ ws[1] + bs[1]) @ ws[2] + bs[2], atol=1e-12)
    with pytest.raises(ValueError, match=re.escape("fold: activations must be in ['identity', 'relu', 'tanh']; "
                                                   "got 'gelu'")):
        fold(ws, bs, ["tanh", "gelu"])


def test_a_kuka_sized_actor_is_about_6900_numbers(tmp_path):
    a = ppo.Actor(19, 7, ppo.PPOConfig(), torch.Generator().manual_seed(0))
    path = policy_file.save(tmp_path / "kuka.npz", {"0": a, "1": a}, meta={"task": "grasp"})
    weights = 19 * 256 + 256 + 256 * 7 + 7  # 6,919: the folded (tanh, identity) network
    assert policy_file.sizes(path) == {"0": weights + 2 * 19 + 2 + 7, "1": weights + 2 * 19 + 2 + 7}
    assert path.stat().st_size < 2 * (4 * 7000 + 1000)  # float32 numbers and under 1 kB of headers an actor


def test_action_scale_multiplies_every_policy(trained, tmp_path):
    agents = trained["ensemble"]["agents"]
    actors, combined = reproduce.run_actors("ensemble", agents)
    plain = policy_file.load(trained["ensemble"]["file"])
    scaled = policy_file.load(policy_file.save(tmp_path / "s.npz", actors, combined, action_scale=[2.0, -1.0]))
    obs = _obs(8, 4)
    for name in ("0", "ens"):
        np.testing.assert_allclose(scaled[name](obs), plain[name](obs) * [2.0, -1.0], rtol=1e-6, atol=1e-7)


def test_other_versions_and_other_files_are_refused(trained, tmp_path):
    with np.load(trained["prcg"]["file"]) as f:
        arrays = {k: f[k] for k in f.files}
    old = tmp_path / "v2.npz"
    np.savez(old, **{**arrays, "format_version": np.int64(2)})
    with pytest.raises(ValueError, match=re.escape(f"{old} has policy file format version 2; this code reads "
                                                   "version 1")):
        policy_file.load(old)
    other = tmp_path / "other.npz"
    np.savez(other, x=np.zeros(3))
    with pytest.raises(ValueError, match=re.escape(f"{other} is not a policy file (no format_version)")):
        policy_file.load_meta(other)
    text = tmp_path / "notes.npz"
    text.write_text("hello")
    with pytest.raises(ValueError, match=re.escape(f"{text} is damaged or not a policy file: not a readable .npz (")):
        policy_file.load(text)
    with pytest.raises(FileNotFoundError, match=re.escape(f"no policy file {tmp_path / 'none.npz'}")):
        policy_file.load(tmp_path / "none.npz")
    # a policy file of our kind with an actor's arrays missing
    partial = tmp_path / "partial.npz"
    np.savez(partial, **{k: v for k, v in arrays.items() if k != "actor/0/log_std"})
    with pytest.raises(ValueError, match=re.escape(f"{partial} is not a complete policy file (KeyError: ")):
        policy_file.load(partial)


@pytest.mark.parametrize("keep", [0.5, 0.9, 0.999])
def test_a_truncated_policy_file_gives_one_line_naming_it(trained, tmp_path, keep):
    """A copy cut short (an interrupted download or commit) fails in zipfile or zlib, at the open or only when an
    array is read: each way ends in the same one-line ValueError, also through the CLI's evaluate."""
    data = trained["prcg"]["file"].read_bytes()
    cut = tmp_path / "run" / "policies.npz"
    cut.parent.mkdir()
    cut.write_bytes(data[:int(len(data) * keep)])
    with pytest.raises(ValueError, match=re.escape(f"{cut} is damaged")) as err:
        policy_file.load(cut)
    assert "\n" not in str(err.value) and "format version" not in str(err.value)
    with pytest.raises(SystemExit) as ex:
        cli.main(["evaluate", "--run", str(cut.parent), "--episodes", "1"])
    assert ex.value.code == 2


@pytest.mark.parametrize("kw, message", [
    ({"path": "p.pt"}, "path must end with .npz; got 'p.pt'"),
    ({"actors": {}}, "actors must be a non-empty dict {name: ppo.Actor}; got {}"),
    ({"actors": {"a/b": None}}, "actors names must be non-empty strings without '/'; got 'a/b'"),
    ({"combined": {"ens": ["0", "9"]}}, "combined['ens'] must be a non-empty list of actor names from ['0']; "
                                        "got ['0', '9']"),
    ({"combined": {"0": ["0"]}}, "combined name '0' is also an actor name; names must be unique"),
    ({"action_scale": [1.0, 2.0, 3.0]}, "action_scale must be None, a finite float or a finite (act_dim,) array "
                                        "with act_dim in [2]; got [1.0, 2.0, 3.0]"),
    ({"meta": {"x": object}}, "meta must hold JSON-serializable values only: type is not JSON-serializable"),
])
def test_bad_save_input_gets_a_clear_message(kw, message, tmp_path):
    args = {"path": tmp_path / "p.npz", "actors": {"0": _steering_actor()}, **kw}
    with pytest.raises(ValueError, match=re.escape(message)):
        policy_file.save(**args)


def test_loading_needs_numpy_only(trained, tmp_path, standalone):
    src = tmp_path / "src"
    src.mkdir()
    (src / "policies.npz").write_bytes(trained["ensemble"]["file"].read_bytes())
    out = standalone(["prcg_minimal/experiments/policy_file.py", str(src / "policies.npz")], (
        "sys.modules['torch'] = None  # any torch import now fails\n"
        "import json, numpy as np, policy_file\n"
        "pols = policy_file.load('policies.npz')\n"
        "obs = np.linspace(-1, 1, 12, dtype=np.float32).reshape(3, 4)\n"
        "print(json.dumps({k: p(obs).tolist() for k, p in pols.items()}))\n"))
    got = json.loads(out)
    obs = np.linspace(-1, 1, 12, dtype=np.float32).reshape(3, 4)
    here = policy_file.load(trained["ensemble"]["file"])
    assert list(got) == ["0", "1", "ens"]
    for k, v in got.items():
        np.testing.assert_allclose(v, here[k](obs), rtol=0, atol=1e-7)


def test_cli_evaluates_a_folder_with_only_policies(trained, capsys, tmp_path):
    run = trained["prcg"]["file"].parent
    cli.main(["evaluate", "--run", str(run), "--episodes", "2"])
    lines = capsys.readouterr().out.strip().splitlines()
    env = registry.env_fn_for("point")()
    expected = [f"policy {n:6s} " + " ".join(f"exp{e} {r:.2f}" for e, r in
                                              evaluate.evaluate_policy(folded_mean(a.actor), env, 2).items())
                for n, a in zip(("0", "1"), trained["prcg"]["agents"])]
    assert lines == [expected[0], expected[1] + "  <- reported"]
    assert sorted(p.name for p in run.iterdir()) == ["policies.npz"]  # nothing written into the run folder
    cli.main(["evaluate", "--run", str(run), "--episodes", "2", "--model", "0", "--out", str(tmp_path / "e.csv")])
    assert capsys.readouterr().out.splitlines()[0] == expected[0]
    rows = list(csv.DictReader(open(tmp_path / "e.csv")))
    assert [(r["policy"], r["task"], r["episodes"]) for r in rows] == [("0", "point", "2")]


def test_cli_evaluate_model_on_a_checkpoint_folder(trained):
    cli.main(["evaluate", "--run", str(trained["prcg"]["run"]), "--episodes", "1", "--model", "1"])
    rows = list(csv.DictReader(open(trained["prcg"]["run"] / "evaluation_kinematic.csv")))
    assert [r["policy"] for r in rows] == ["1"]


def test_render_writes_the_first_test_episode_as_a_gif(tmp_path, capsys):
    run = tmp_path / "steer"
    policy_file.save(run / "policies.npz", {"s": _steering_actor()}, meta={"task": "point", "reported": "s"})
    env = registry.env_fn_for("point")()
    for e in (1, 3):
        gif = tmp_path / f"ep{e}.gif"
        cli.main(["render", "--run", str(run), "--experiment", str(e), "--out", str(gif)])
        text = capsys.readouterr().out
        won = evaluate.run_experiment(policy_file.load(run / "policies.npz")["s"], env, e, 1) == 1.0
        assert text.startswith(f"wrote {gif}: policy s = the reported policy, Experiment {e}")
        assert text.strip().endswith("success" if won else "failure")
        assert won == (e == 1)  # the near start is won, the far one is not: both outcomes are rendered
        with Image.open(gif) as im:
            steps = int(re.search(r"(\d+) steps", text).group(1))
            assert im.n_frames == steps + 1 >= 2 and im.size == (256, 256)


def test_render_from_a_checkpoint_folder(trained, tmp_path):
    res = replay.render_episode(trained["prcg"]["run"], model="1", experiment=2, out=tmp_path / "ck.gif",
                                verbose=False)
    with Image.open(tmp_path / "ck.gif") as im:
        assert im.n_frames == res["frames"] >= 2 and res["policy"] == "1"


def test_render_from_a_checkpoint_uses_the_model_chosen_on_the_selection_episodes(trained, tmp_path, capsys):
    """Without --model, a checkpoint folder's GIF shows the reported policy: the best of m on the selection
    episodes, the same model evaluate_run (and so the export) reports, and the printed line says so."""
    run = trained["prcg"]["run"]
    rows = runs.evaluate_run(run, n_episodes=100, verbose=False, write=False)
    chosen = next(r["policy"] for r in rows if r["selected"])
    sel = {r["policy"]: r["selection_score"] for r in rows}
    res = replay.render_episode(run, experiment=1, out=tmp_path / "rep.gif")
    assert res["policy"] == chosen and res["reported"]
    assert f"policy {chosen} = the reported policy (best on the selection episodes)" in capsys.readouterr().out
    assert sel[chosen] == max(sel.values())


@pytest.mark.parametrize("args, message", [
    (["evaluate", "--run", "nowhere"], "evaluate: no checkpoint.pt in nowhere (no such folder)"),
    (["evaluate", "--run", "empty"], "evaluate: no checkpoint.pt in empty and no policies.npz either"),
    (["evaluate", "--run", "steer", "--model", "x"], "model must be one of ['s']; got 'x'"),
    (["render", "--run", "nowhere"], "render: no such run folder nowhere"),
    (["render", "--run", "empty"], "render: neither checkpoint.pt nor policies.npz in empty"),
    (["render", "--run", "steer", "--experiment", "7"], "experiment must be in 1..6; got 7"),
    (["render", "--run", "steer", "--model", "ens"], "model must be one of ['s']; got 'ens'"),
    (["render", "--run", "steer", "--out", "ep.png"], "out must end with .gif; got 'ep.png'"),
])
def test_bad_replay_input_gets_a_clear_message(args, message, tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "empty").mkdir()
    policy_file.save(tmp_path / "steer" / "policies.npz", {"s": _steering_actor()}, meta={"task": "point"})
    with pytest.raises(SystemExit) as exc:
        cli.main(args)
    err = capsys.readouterr().err
    assert exc.value.code == 2 and message in err, err


def test_arcg_file_holds_the_global_model(tmp_path):
    _, learners, exchange = runs.train_run("point", "arcg", tmp_path / "arcg", iterations=2, tiny=True,
                                           eval_every=0, verbose=False)
    agents = [ln.agent for ln in learners]
    actors, combined = reproduce.run_actors("arcg", agents, exchange)
    assert list(actors) == ["0", "1", "global"] and combined == {}
    pols = policy_file.load(policy_file.save(tmp_path / "p.npz", actors, combined))
    obs = _obs(8, 4)
    live = exchange.global_agent(agents[0]).actor.mean(torch.as_tensor(obs)).detach().numpy()
    np.testing.assert_allclose(pols["global"](obs), live, rtol=0, atol=1e-5)


@pytest.mark.parametrize("n_select", [3, 7])
def test_render_and_evaluate_choose_the_reported_policy_on_the_same_selection_episodes(trained, n_select):
    from prcg_minimal.experiments import replay
    run = trained["prcg"]["run"]
    _, meta = replay._policies_of(run, "render", None, n_select)
    rows = runs.evaluate_run(run, n_episodes=1, verbose=False, write=False, select_episodes=n_select)
    scores = {r["policy"]: float(r["selection_score"]) for r in rows}
    assert scores == pytest.approx(meta["selection"])
    assert [r["policy"] for r in rows if r["selected"]] == [meta["reported"]]
    # and the choice does not follow the number of test episodes
    again = runs.evaluate_run(run, n_episodes=2, verbose=False, write=False, select_episodes=n_select)
    assert [float(r["selection_score"]) for r in again] == [float(r["selection_score"]) for r in rows]


@pytest.mark.parametrize("name", ["key_prcg-m4-K20_it200_s0", "grasp_prcg-m4-K20_it500_s0", "door_rcg-m1_it200_s0",
                                  "grasp_ensemble-m2_it500_s0"])  # the last: a combined policy
def test_committed_policies_replay_their_recorded_test_outcomes(name):
    """A committed run's policies.npz, through this code's reader and envs, plays its first test episodes as the
    export recorded them in final.csv (kinematic fidelity, the reported policy)."""
    from conftest import ROOT

    from prcg_minimal import evaluate
    from prcg_minimal.experiments import csvio, registry
    run = ROOT / "results" / "runs" / name
    row = next(r for r in csvio.read_csv(run / "final.csv") if r["fidelity"] == "kinematic" and r["selected"] == "True")
    pol = policy_file.load(run / "policies.npz")[row["policy"]]
    env = registry.env_fn_for(row["task"], "kinematic")()
    try:
        for e in (3, 5, 6):
            n = min(10, int(row[f"n{e}"]))
            got = "".join("1" if w else "0" for w in evaluate.experiment_outcomes(pol, env, e, n))
            assert got == row[f"out{e}"][:n], (name, e)
    finally:
        env.close()
