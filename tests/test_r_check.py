"""The R check's runs and report (experiments/r_check.py): the planned names and their RCG fields, the import's
refusals, one tiny run's facts, and no report before all runs are in."""
import datetime
import json
import re
import shutil

import pytest
from conftest import ROOT

from prcg_minimal.experiments import confirm, provenance, r_check, registry, reproduce


def test_the_planned_runs_are_the_plans_twenty_with_lambda_0_at_both_bands():
    names = r_check.planned_names()
    assert len(names) == len(set(names)) == 20
    specs = [registry.RunSpec.parse(n) for n in names]
    assert {(s.method, s.m, s.K, s.iterations) for s in specs} == {("prcg", 4, 20, 200), ("rcg-best", 4, None, 200)}
    assert sorted({s.seed for s in specs}) == [60, 61, 62, 63, 64]
    assert {s.variant: s.rcg_overrides for s in specs} == {"lam0": {"start_lam": 0.0},
                                                          "lam0wide": {"start_lam": 0.0, "r_min": 0.1, "r_max": 0.9}}


@pytest.fixture(scope="module")
def tiny_run(tmp_path_factory):
    """A tiny key run at lambda 0 and the wide band, trained and exported: (export folder, run folder)."""
    tmp = tmp_path_factory.mktemp("r_check")
    name = "key_prcg-m2-K2_it3_s0_lam0wide_tiny"
    reproduce.queue([name], runs_root=tmp / "runs", results_root=tmp / "res", verbose=False)
    return tmp / "res" / "runs" / name, tmp / "runs" / name


def _as_planned(tiny_run, tmp_path, name="key_prcg-m4-K20_it200_s60_lam0wide"):
    export, run = tiny_run
    shutil.copytree(export, tmp_path / "export" / name)
    shutil.copytree(run, tmp_path / "run" / name)
    return tmp_path / "export" / name, tmp_path / "run" / name


def test_one_runs_facts_come_from_its_pools_progress_and_policies(tiny_run, tmp_path):
    export, run = _as_planned(tiny_run, tmp_path)
    dest = r_check.import_run(export, run, root=tmp_path / "rc")
    facts = r_check.run_facts(dest)
    assert facts["learners"] == 2 and 0 <= facts["grew"] <= 2
    assert 0 <= facts["share_lam0"] <= 1 and 0 <= facts["share_ppo_lam"] <= 1 and 0 <= facts["rate"] <= 1
    assert "started_at" in provenance.read(dest)


def test_the_import_refuses_what_the_plan_does_not_hold(tiny_run, tmp_path):
    export, run = tiny_run
    with pytest.raises(ValueError, match=re.escape(f"{export.name} is not a run of the R check")):
        r_check.import_run(export, run, root=tmp_path / "rc")
    export, run = _as_planned(tiny_run, tmp_path, "key_prcg-m4-K20_it200_s61_lam0")
    prov = json.loads((export / provenance.FILE).read_text())
    prov["configs"]["rcg"]["start_lam"] = None  # as if trained at PPO's lambda
    (export / provenance.FILE).write_text(json.dumps(prov))
    with pytest.raises(ValueError, match=re.escape("trained with {'start_lam': None}, not its variant's "
                                                   "{'start_lam': 0.0}")):
        r_check.import_run(export, run, root=tmp_path / "rc")


def test_nothing_is_reported_before_all_runs_are_in(tmp_path):
    assert r_check.markdown(tmp_path) == ("Waiting for the planned runs (0/20 exported); nothing is computed before "
                                          "all are in.")


def test_every_committed_run_of_the_check_started_after_its_plan_and_at_one_clean_commit():
    plan = confirm.plan_commit_date(ROOT, r_check.PLAN_HEADING)
    for path in sorted((ROOT / r_check.ROOT / "runs").glob("*/provenance.json")):
        prov = json.loads(path.read_text())
        assert path.parent.name in r_check.planned_names(), path.parent.name
        assert len({c["commit"] for c in prov["trained_at"]}) == 1 and not prov["trained_at"][0]["dirty"]
        assert datetime.datetime.fromisoformat(prov["started_at"]) > plan, (path.parent.name, prov["started_at"])
