"""validation.staged: a report is built in a temporary directory and swapped in whole, or not at all.

Faults are injected as a full disk fails a write (OSError ENOSPC from the write function) midway through a
build: the previous report must stay exactly as it was, with no temporary directory left behind."""
from __future__ import annotations

import errno
import os
from pathlib import Path

import pytest

from adapters.files import atomic_write_text
from validation.staged import commit_files, replace_directory


def disk_full(path) -> OSError:
    return OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(path))


def tree(directory: Path) -> dict[str, str]:
    """Every entry under ``directory`` (hidden ones included) with its text, or '->target' for a link."""
    found = {}
    for p in sorted(directory.rglob("*")):
        rel = str(p.relative_to(directory))
        if p.is_symlink():
            found[rel] = "->" + os.readlink(p)
        elif p.is_file():
            found[rel] = p.read_text()
    return found


def old_report(directory: Path) -> dict[str, str]:
    directory.mkdir(parents=True)
    (directory / "results.csv").write_text("old csv")
    (directory / "report.md").write_text("old md")
    return tree(directory)


def test_a_build_that_fails_midway_leaves_the_old_directory_whole(tmp_path):
    final = tmp_path / "out" / "report"
    before = old_report(final)

    def build(tmp):
        atomic_write_text(tmp / "results.csv", "new csv")            # written: then the disk is full
        raise disk_full(tmp / "fig3_force_history.png")

    with pytest.raises(OSError, match="No space left") as info:
        replace_directory(final, build)
    assert info.value.filename == str(final / "fig3_force_history.png")     # the file the user will look for
    assert tree(final) == before                                      # never a new csv beside an old md
    assert sorted(p.name for p in final.parent.iterdir()) == ["report"]   # no temporary directory left


def test_a_complete_build_replaces_the_directory_and_a_planted_link_in_it(tmp_path):
    precious = tmp_path / "precious.txt"
    precious.write_text("precious\n")
    final = tmp_path / "out" / "report"
    old_report(final)
    (final / "fig3_force_history.png").symlink_to(precious)
    (final / "stale.png").write_text("from an older report")

    def build(tmp):
        atomic_write_text(tmp / "results.csv", "new csv")
        atomic_write_text(tmp / "fig3_force_history.png", "new figure")
        atomic_write_text(tmp / "report.md", "new md")

    assert replace_directory(final, build) == final
    assert tree(final) == {"fig3_force_history.png": "new figure", "report.md": "new md", "results.csv": "new csv"}
    assert precious.read_text() == "precious\n"
    assert sorted(p.name for p in final.parent.iterdir()) == ["report"]
    assert oct(final.stat().st_mode & 0o777) != oct(0o700)          # the permissions of a plain mkdir


def test_a_symlinked_report_directory_is_replaced_not_followed(tmp_path):
    elsewhere = tmp_path / "elsewhere"
    before = old_report(elsewhere)
    final = tmp_path / "out" / "report"
    final.parent.mkdir()
    final.symlink_to(elsewhere)
    replace_directory(final, lambda tmp: atomic_write_text(tmp / "report.md", "new md"))
    assert not final.is_symlink() and tree(final) == {"report.md": "new md"}
    assert tree(elsewhere) == before


def test_stale_temporary_directories_of_dead_builds_are_removed(tmp_path):
    final = tmp_path / "report"
    import socket

    dead = tmp_path / f".report.{socket.gethostname()}-999999999.abc.tmp"      # its process is long gone
    dead.mkdir()
    (dead / "results.csv").write_text("half a build")
    replace_directory(final, lambda tmp: atomic_write_text(tmp / "report.md", "md"))
    assert sorted(p.name for p in tmp_path.iterdir()) == ["report"]


def test_commit_files_moves_all_or_nothing_and_leaves_other_files(tmp_path):
    out = tmp_path / "out"
    (out / "runs").mkdir(parents=True)
    (out / "runs" / "case.json").write_text("a run")
    (out / "collisions.csv").write_text("old csv")
    (out / "collisions.md").write_text("old md")
    before = tree(out)

    def failing(tmp):
        atomic_write_text(tmp / "collisions.csv", "new csv")
        raise disk_full(tmp / "plots" / "collisions.png")

    with pytest.raises(OSError, match="No space left") as info:
        commit_files(out, failing)
    assert info.value.filename == str(out / "plots" / "collisions.png")
    assert tree(out) == before

    moved = []
    real_replace = os.replace

    def replace(src, dst):
        if ".report." not in str(dst):                              # a move into place, not a write in tmp
            moved.append(Path(dst).name)
        real_replace(src, dst)

    def build(tmp):
        atomic_write_text(tmp / "collisions.md", "new md")
        (tmp / "plots").mkdir()
        atomic_write_text(tmp / "plots" / "collisions.png", "png")
        atomic_write_text(tmp / "collisions.csv", "new csv")
        return [tmp / "collisions.csv", tmp / "collisions.md"]

    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(os, "replace", replace)
        files = commit_files(out, build)
    assert files == [out / "collisions.csv", out / "collisions.md"]
    assert moved == ["collisions.csv", "collisions.png", "collisions.md"]   # the summary last: it names the others
    assert tree(out) == {"collisions.csv": "new csv", "collisions.md": "new md", "plots/collisions.png": "png",
                         "runs/case.json": "a run"}


def test_a_cost_report_the_disk_fills_up_on_leaves_the_previous_one(tmp_path, monkeypatch):
    """``dragbench cost``'s report (validation/studies/report.py): disk full at its Pareto plot, after its
    table and summary were written, leaves the previous table and summary as they were."""
    import pandas as pd

    from validation.studies import cost
    from validation.studies import report as cost_report

    frame = pd.DataFrame([{**{c: None for c in cost.COLUMNS},
                           **dict(study="dt", engine="reference", knob="dt", quantity="peak_force", setting=s,
                                  error=e, wall_time=w, value=1.0, reference="closed form", steps=10, particles=2,
                                  notes="")}
                          for s, e, w in (("0.1", 1e-4, 2.0), ("0.4", 5e-3, 1.0))], columns=cost.COLUMNS)
    out = tmp_path / "cost"
    out.mkdir()
    (out / "cost_dt.csv").write_text("old table")
    (out / "cost_dt.md").write_text("old summary")
    before = tree(out)

    def figure(fig, path, **options):
        raise disk_full(path)

    monkeypatch.setattr(cost_report, "write_figure", figure)
    with pytest.raises(OSError, match="No space left") as info:
        cost_report.write_cost_report(frame, "dt", out, "dragbench cost --study dt")
    assert info.value.filename == str(out / "plots" / "pareto_dt_reference_peak_force.png")
    assert tree(out) == before
    monkeypatch.undo()
    paths = cost_report.write_cost_report(frame, "dt", out, "dragbench cost --study dt")
    assert paths["summary"] == out / "cost_dt.md" and paths["summary"].read_text() != "old summary"
    assert [p.parent for p in paths["plots"]] == [out / "plots"]
    assert sorted(p.name for p in out.iterdir()) == ["cost_dt.csv", "cost_dt.md", "plots"]
