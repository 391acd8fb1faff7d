"""Provenance: what a run records at training and export, and the check that refuses to pool unlike runs."""
import json

import pytest

from prcg_minimal import ppo, rcg
from prcg_minimal.experiments import provenance, registry, reproduce


def test_run_names_parse_back_to_their_spec():
    for spec in (registry.RunSpec("key", "prcg", 4, 20, 200, 7), registry.RunSpec("grasp", "rcg", 1, None, 500, 0),
                 registry.RunSpec("door", "rcg-best", 4, None, 200, 3, tiny=True),
                 registry.RunSpec("key", "prcg-ci", 4, 20, 200, 1),
                 registry.RunSpec("key", "prcg", 4, 20, 200, 60, variant="lam0"),
                 registry.RunSpec("key", "rcg-best", 4, None, 200, 61, tiny=True, variant="lam0wide")):
        assert registry.RunSpec.parse(spec.name) == spec
    named = registry.RunSpec("key", "prcg", 4, 20, 200, 60, variant="lam0wide").name
    assert named == "key_prcg-m4-K20_it200_s60_lam0wide"


@pytest.mark.parametrize("name", ["key_prcg_s0", "moon_rcg-m1_it200_s0", "key_sac-m1_it200_s0",
                                  "key_rcg-m1_it200_s0_big", "key_rcg-m1_it200_s0_tiny_lam0"])
def test_bad_run_names_raise(name):
    with pytest.raises(ValueError, match=r"not a run name \(TASK_METHOD-mM\[-KK\]_itI_sS\[_VARIANT\]\)"):
        registry.RunSpec.parse(name)


def test_an_unknown_variant_is_refused():
    with pytest.raises(ValueError, match=r"variant must be one of \['', 'lam0', 'lam0wide'\]; got 'lam1'"):
        registry.RunSpec("key", "prcg", 4, 20, 200, 60, variant="lam1")


def test_a_variant_run_trains_with_its_rcg_fields_and_records_them(tmp_path):
    name = "door_prcg-m2-K2_it3_s0_lam0wide_tiny"
    reproduce.queue([name], runs_root=tmp_path / "runs", results_root=tmp_path / "res", verbose=False)
    rcg_cfg = provenance.read(tmp_path / "res" / "runs" / name)["configs"]["rcg"]
    assert (rcg_cfg["start_lam"], rcg_cfg["r_min"], rcg_cfg["r_max"]) == (0.0, 0.1, 0.9)
    plain = reproduce.queue(["door_prcg-m2-K2_it3_s0_tiny"], runs_root=tmp_path / "runs",
                            results_root=tmp_path / "res", verbose=False)
    default = provenance.read(tmp_path / "res" / "runs" / plain[0]["name"])["configs"]["rcg"]
    assert default["start_lam"] is None and default["r_min"] == rcg.PAPER_FILTER["r_min"]


def test_training_record_appends_a_commit_only_when_it_changes():
    first = provenance.training_record(None, 0)
    assert len(first["code"]) == 1 and first["code"][0]["iteration"] == 0
    assert set(first["versions"]) == {"python", *provenance.PACKAGES}
    same = provenance.training_record(first, 25)
    assert same["code"] == first["code"]
    moved = {"code": [{"commit": "0" * 40, "dirty": False, "iteration": 0}]}
    assert [c["iteration"] for c in provenance.training_record(moved, 25)["code"]] == [0, 25]


def test_a_tiny_queue_run_exports_its_provenance(tmp_path):
    name = "door_prcg-m2-K2_it4_s0_tiny"
    reproduce.queue([name], runs_root=tmp_path / "runs", results_root=tmp_path / "res", verbose=False)
    prov = provenance.read(tmp_path / "res" / "runs" / name)
    assert prov["source"] == "recorded" and prov["seed"] == 0 and prov["fidelity"] == "kinematic"
    assert prov["configs"]["prcg"]["m"] == 2 and prov["configs"]["prcg"]["K"] == 2
    assert prov["env"]["class"] == "KukaDoorEnv" and prov["env"]["tolerances"]["z_hi"] > 0
    assert prov["trained_at"][0]["commit"] == prov["exported_at"]["commit"]
    assert prov["versions"]["torch"].startswith("2.")


def _export(tmp_path, name, seed=0, **change):
    prov = {"source": "recorded", "configs": {"prcg": {"m": 4, "K": 20}, "rcg": {"r_min": 0.93},
                                              "ppo": {"lr": 3e-4}},
            "seed": seed, "task": "key", "method": "prcg", "fidelity": "kinematic", "tiny": False,
            "eval_episodes": 10, "env": {"tolerances": {"xy": 0.014}}, "trained_at": [{"commit": str(seed)}]}
    for key, value in change.items():
        prov[key] = value
    d = tmp_path / name
    d.mkdir()
    (d / provenance.FILE).write_text(json.dumps(prov))
    return d


def test_runs_that_differ_only_in_seed_and_commit_pool(tmp_path):
    provenance.check_poolable("key PRCG(4,20)", [_export(tmp_path, "a", 0), _export(tmp_path, "b", 1)])


def test_runs_with_other_tolerances_are_refused_by_name(tmp_path):
    a = _export(tmp_path, "key_prcg-m4-K20_it200_s0", 0)
    b = _export(tmp_path, "key_prcg-m4-K20_it200_s1", 1, env={"tolerances": {"xy": 0.02}})
    with pytest.raises(ValueError, match=r"^key PRCG\(4,20\): runs trained with different settings cannot be "
                                         r"pooled: key_prcg-m4-K20_it200_s0; key_prcg-m4-K20_it200_s1$"):
        provenance.check_poolable("key PRCG(4,20)", [a, b])


def test_runs_without_provenance_or_with_unknown_settings_are_refused(tmp_path):
    a = _export(tmp_path, "a", 0)
    (tmp_path / "b").mkdir()
    with pytest.raises(ValueError, match=r"^g: no provenance.json in b: a run's settings must be recorded"):
        provenance.check_poolable("g", [a, tmp_path / "b"])
    c = _export(tmp_path, "c", 2, configs=None, source="export-commit")
    with pytest.raises(ValueError, match=r"^g: the training settings of c are unknown"):
        provenance.check_poolable("g", [a, c])


def test_recorded_runs_and_runs_known_only_from_their_export_commit_are_not_mixed(tmp_path):
    a = _export(tmp_path, "key_rcg-m1_it200_s0", 0)
    b = _export(tmp_path, "key_rcg-m1_it200_s7", 7, source="export-commit")
    with pytest.raises(ValueError, match=r"cannot be pooled: key_rcg-m1_it200_s0; key_rcg-m1_it200_s7$"):
        provenance.check_poolable("key RCG", [a, b])
    provenance.check_poolable("key RCG", [b, _export(tmp_path, "c", 8, source="export-commit")])


RECORDED = [("key", "prcg", "key_prcg-m4-K20_it200_s0"), ("grasp", "rcg", "grasp_rcg-m1_it500_s0"),
            ("grasp", "prcg", "grasp_prcg-m4-K20_it500_s0"), ("door", "prcg", "door_prcg-m4-K20_it200_s0"),
            ("door", "rcg", "door_rcg-m1_it200_s0")]


def _recorded(run: str) -> dict:
    """A committed run's provenance: recorded at training, or (the door's, exported before recording began) the
    settings its export commit's code defined."""
    from conftest import ROOT
    prov = json.loads((ROOT / "results" / "runs" / run / "provenance.json").read_text())
    assert prov["source"] == ("export-commit" if run.startswith("door") else "recorded")
    return prov


@pytest.mark.parametrize("task, method, run", RECORDED)
def test_the_registry_still_gives_the_kuka_tasks_the_settings_their_runs_recorded(task, method, run):
    """The figures' settings stay what the pinned runs trained with, whatever the defaults for a task of one's own
    became: every PRCG, RCG and PPO field a recorded run holds has the same value in the registry's config today
    (PRCGConfig's m and K through the method's defaults), the env the registry makes records what the run's env
    recorded, and the walks stop at a success (the pinned code knew no other walk)."""
    from dataclasses import asdict

    prov = _recorded(run)
    rec = prov["configs"]
    prcg = registry.method_config(method, None, None, rec["prcg"]["iterations"])
    for name, cfg in (("prcg", prcg), ("rcg", registry.rcg_config(task)), ("ppo", registry.ppo_config(task))):
        now = json.loads(json.dumps(asdict(cfg)))
        common = set(now) & set(rec[name])
        assert len(common) >= (4 if name == "prcg" else 8)
        assert {k: now[k] for k in common} == {k: rec[name][k] for k in common}, name
    env = registry.env_fn_for(task)()
    assert json.loads(json.dumps(provenance.env_record(env))) == prov["env"]
    env.close()
    assert registry.rcg_config(task).walk_through_success is False


def test_the_bare_configs_differ_from_the_recorded_runs_in_the_documented_fields_only():
    """PPOConfig() and RCGConfig() (a task of one's own) depart from what the KUKA runs recorded only where the
    docs say: PPO's time-limit bootstrap (the figures' runs make the time limit the horizon), RCG's band and walk
    rule (Florensa's defaults against PAPER_FILTER). A changed bare default shows here."""
    from dataclasses import asdict

    rec = _recorded("key_prcg-m4-K20_it200_s0")["configs"]
    for cfg, name, allowed in ((ppo.PPOConfig(), "ppo", {"bootstrap_truncation"}),
                               (rcg.RCGConfig(), "rcg", {"r_min", "r_max"})):
        now = json.loads(json.dumps(asdict(cfg)))
        differ = {k for k in set(now) & set(rec[name]) if now[k] != rec[name][k]}
        assert differ == allowed, (name, differ)
    assert rcg.RCGConfig().walk_through_success is True  # a field the pinned runs did not have (PAPER_FILTER: off)
