"""A paired-branch study resumes after a kill: the chain's branch-point states and every finished branch
run are kept on disk (validation/drag/branches.py ``branch_points``, ``run_branches``), so a rerun with the
same arguments runs only what had not finished and gives the same comparisons, bit for bit."""
import numpy as np
import pytest

from adapters import factory
from adapters.reference import ReferenceEngine
from validation.drag.branches import BranchPlan, paired_branches
from validation.drag.presets import preset

PLAN = BranchPlan(count=3, span=0.01, window=0.01, skip=0.005)


class Killed(Exception):
    pass


@pytest.fixture
def counted(monkeypatch):
    """Every ReferenceEngine.run, as (work directory name, resumed_from), and a kill switch: ``kill_after``
    branch runs (not chain segments) raise Killed on the next one."""
    real_factory = factory.batch_engine
    # "yade": the reference engine under another name, carrying the chain's springs (as YadeEngine.run_from)
    monkeypatch.setattr(factory, "batch_engine",
                        lambda engine, **opts: real_factory("reference", **{**opts, "progress": False})
                        if engine == "yade" else real_factory(engine, **opts))
    real_run = ReferenceEngine.run
    log = {"runs": [], "kill_after": None}

    def run(self, scene, workdir):
        name = str(workdir).rsplit("/", 1)[-1]
        branches = [r for r in log["runs"] if not r[0].startswith("chain-")]
        if not name.startswith("chain-") and log["kill_after"] is not None and len(branches) >= log["kill_after"]:
            raise Killed(name)
        result = real_run(self, scene, workdir)
        log["runs"].append((name, result.metadata["resumed_from"]))
        return result

    monkeypatch.setattr(ReferenceEngine, "run", run)
    return log


def study(tiny_cache, workdir):
    return paired_branches(preset("ci-tiny"), tiny_cache, workdir, ["yade"], PLAN, counts={"yade": 2})


def same_comparisons(a, b):
    assert a["branch_means"] == b["branch_means"] and a["branch_times"] == b["branch_times"]
    for x, y in zip(a["comparisons"], b["comparisons"], strict=True):
        assert {k: v for k, v in x.items()} == {k: v for k, v in y.items()}


def test_a_killed_study_reruns_only_what_had_not_finished(tiny_cache, tmp_path, counted):
    whole = study(tiny_cache, tmp_path / "whole")
    total = [r for r in counted["runs"] if not r[0].startswith("chain-")]
    assert len(total) == 3 + 2 + 3                    # reference, yade (2 points), reference (yade model)
    counted["runs"].clear()
    counted["kill_after"] = 1          # killed once a branch run has finished (two run at once: one or two)
    with pytest.raises(Killed):
        study(tiny_cache, tmp_path / "s")
    finished = [r for r in counted["runs"] if not r[0].startswith("chain-")]
    assert 1 <= len(finished) < len(total)
    assert len(list((tmp_path / "s" / "records").glob("*.json"))) == len(finished)
    counted["runs"].clear()
    counted["kill_after"] = None
    again = study(tiny_cache, tmp_path / "s")
    chain = dict(r for r in counted["runs"] if r[0].startswith("chain-"))
    # the chain resumed from its last kept state in each segment: nothing of it was recomputed
    assert chain["chain-0"] > 0 and chain["chain-1"] > 0
    rerun = [r[0] for r in counted["runs"] if not r[0].startswith("chain-")]
    assert len(rerun) == len(total) - len(finished) and not set(rerun) & {r[0] for r in finished}
    same_comparisons(whole, again)
    # a finished study rerun runs no branch at all, and a damaged record is run again, not used
    counted["runs"].clear()
    (record,) = sorted((tmp_path / "s" / "records").glob("yade-1.json"))
    record.write_text(record.read_text().replace('"time"', '"tim"', 1))
    third = study(tiny_cache, tmp_path / "s")
    assert [r[0] for r in counted["runs"] if not r[0].startswith("chain-")] == ["yade-1"]
    assert list((tmp_path / "s" / "records").glob("yade-1.json.damaged-*"))
    same_comparisons(whole, third)
    counted["runs"].clear()
    study(tiny_cache, tmp_path / "s")
    assert not [r for r in counted["runs"] if not r[0].startswith("chain-")]


def test_a_branch_record_is_keyed_by_its_start_state(tiny_cache, tmp_path):
    """Another start state (another chain) is another record: its branches run again."""
    import dataclasses

    from validation.drag.branches import branch_record_key, branch_points

    setup = preset("ci-tiny")
    points = branch_points(setup, tiny_cache, tmp_path, count=2, spacing=0.005)
    (t0, scene, state), _ = points
    identity = ReferenceEngine().identity().to_dict()
    key = branch_record_key("reference", 0, scene, state, identity, 0)
    assert key == branch_record_key("reference", 0, scene, dataclasses.replace(state, wall_time=1.0), identity, 0)
    for other in (branch_record_key("reference", 0, scene, dataclasses.replace(state, history=state.history * 0),
                                    identity, 0),
                  branch_record_key("reference", 1, scene, state, identity, 0),
                  branch_record_key("reference (reset)", 0, scene, None, identity, 0),
                  branch_record_key("reference", 0, scene.with_changes(duration=1.0), state, identity, 0)):
        assert other != key
    assert (tmp_path / "chain-0" / "checkpoints" / "kept").is_dir()
    assert np.isfinite(t0)
