"""The replication on the one path (experiments/replication.py): its plan, the paired test, the refusals."""
from __future__ import annotations

import json
import re

import numpy as np
import pytest
from conftest import ROOT

from prcg_minimal.experiments import confirm, csvio, provenance, registry, replication


def _fake_run(root, name, seed, exp3, rate):
    d = root / "runs" / name
    d.mkdir(parents=True)
    csvio.write_rows(d / "final.csv", [{"fidelity": "kinematic", "selected": "True", "seed": seed, "exp3": exp3,
                                        "exp5": rate, "exp6": rate}])
    csvio.write_rows(d / "curves.csv", [{"iteration": 10, "exp6_rep": rate}])


def _fill(tmp_path, shift: float = 0.0, skip: str | None = None):
    """Every planned run under tmp_path/new and its reference under tmp_path/ref; the new runs' rate shifted."""
    rng = np.random.default_rng(0)
    for name in replication.planned_names():
        seed = int(name.rsplit("_s", 1)[1])
        rate = 0.3 + 0.1 * rng.standard_normal()
        _fake_run(tmp_path / "ref", name, seed, float(seed % 2), rate)
        if name != skip:
            _fake_run(tmp_path / "new", name, seed, float(seed % 2), rate + shift + 0.02 * rng.standard_normal())


def test_the_plan_names_twenty_runs_whose_references_are_committed():
    names = replication.planned_names()
    assert len(names) == 20 and all(registry.RunSpec.parse(n).name == n for n in names)
    assert all((ROOT / "results" / "runs" / n / "final.csv").exists() for n in names)
    assert confirm.plan_commit_date(ROOT, replication.PLAN_HEADING)  # the plan is in design.md, committed


def test_the_sign_flip_p_and_the_interval_are_what_they_say():
    assert replication.sign_flip_p(np.full(10, 0.1)) == pytest.approx(2 / 1024)  # all ten the same sign
    assert replication.sign_flip_p(np.zeros(10)) == 1.0
    assert replication.sign_flip_p([0.2, -0.2, 0.1, -0.1]) == 1.0  # mean 0
    assert replication.boot_ci(np.full(10, 0.25)) == (pytest.approx(0.25), pytest.approx(0.25))
    low, high = replication.boot_ci(np.arange(10) / 10)
    assert low < 0.45 < high


def test_nothing_is_tested_before_every_run_is_in(tmp_path):
    _fill(tmp_path, skip=replication.planned_names()[-1])
    res = replication.analyse(tmp_path / "new", tmp_path / "ref")
    assert res == {"complete": False, "in": 19, "of": 20}
    assert replication.markdown(tmp_path / "new", tmp_path / "ref").startswith("Waiting for the planned runs (19/20")


def test_a_shift_in_the_rate_is_detected_and_none_is_not(tmp_path):
    _fill(tmp_path / "same")
    rows = replication.analyse(tmp_path / "same" / "new", tmp_path / "same" / "ref")["rows"]
    assert [r["words"].split(" (")[0] for r in rows] == ["no difference detected"] * 4
    assert all(r["ci_low"] <= 0 <= r["ci_high"] for r in rows)
    _fill(tmp_path / "shift", shift=0.2)
    rows = replication.analyse(tmp_path / "shift" / "new", tmp_path / "shift" / "ref")["rows"]
    rate = [r for r in rows if r["measure"] == "rate"]
    assert [r["words"] for r in rate] == ["differs", "differs"] and all(r["diff"] > 0.15 for r in rate)
    assert [r["p_holm"] for r in rows] == pytest.approx(list(np.minimum(1, _holm([r["p"] for r in rows]))))


def _holm(p):
    from prcg_minimal.experiments import stats
    return stats.holm(p)


def _export(tmp_path, name, path="lanes", commits=(("abc", False),)):
    d = tmp_path / "export" / name
    d.mkdir(parents=True)
    (d / provenance.FILE).write_text(json.dumps({"source": "recorded", "path": path, "trained_at": [
        {"commit": c, "dirty": dirty, "iteration": 0} for c, dirty in commits]}))
    run = tmp_path / "run" / name
    run.mkdir(parents=True)
    (run / "run.json").write_text("{}")
    return d, run


@pytest.mark.parametrize("kw, message", [
    (dict(path="lockstep+stacked"), "trained on the path 'lockstep+stacked', not the one path 'lanes'"),
    (dict(commits=(("abc", False), ("def", False))), "not at one clean commit"),
    (dict(commits=(("abc", True),)), "not at one clean commit"),
])
def test_import_refuses_a_run_not_trained_on_the_one_path_at_one_clean_commit(tmp_path, kw, message):
    export, run = _export(tmp_path, "key_rcg-m1_it200_s0", **kw)
    with pytest.raises(ValueError, match=re.escape(message)):
        replication.import_run(export, run, tmp_path / "root")
    other, run2 = _export(tmp_path, "key_rcg-m1_it200_s12")
    with pytest.raises(ValueError, match="is not a run of the replication"):
        replication.import_run(other, run2, tmp_path / "root")


def test_import_copies_and_stamps_the_start(tmp_path):
    export, run = _export(tmp_path, "key_prcg-m4-K20_it200_s3")
    dest = replication.import_run(export, run, tmp_path / "root")
    assert json.loads((dest / provenance.FILE).read_text())["started_at"] == confirm.started_at(run)


def test_every_imported_run_is_of_the_one_path_and_started_after_the_plan():
    """A guard on the committed runs (none before the replication trains): each on the one path, at one clean commit,
    started after the commit that holds the plan."""
    import datetime

    plan = confirm.plan_commit_date(ROOT, replication.PLAN_HEADING)
    for prov_path in sorted((ROOT / replication.ROOT / "runs").glob(f"*/{provenance.FILE}")):
        prov = json.loads(prov_path.read_text())
        assert prov["path"] == replication.PATH and len({c["commit"] for c in prov["trained_at"]}) == 1
        assert datetime.datetime.fromisoformat(prov["started_at"]) > plan, prov_path.parent.name
