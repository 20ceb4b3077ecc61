"""The one progress presenter (reference_engine/progress.py): steps → simulated time, steps/s and ETA, as a bar
or as one log line every ``log_every`` seconds; measured with a fake clock."""
from __future__ import annotations

import logging
import math

import pytest

from reference_engine.progress import Progress, progress_line, rate_and_eta, wants_bar


class Clock:
    def __init__(self):
        self.now = 100.0

    def __call__(self):
        return self.now


def test_the_progress_line_gives_step_time_rate_and_eta():
    assert progress_line("liggghts bed", 2000, 10000, 0.02, 412.5, 19.4) == \
        "liggghts bed: step 2000 of 10000 (t = 0.02 s), 412.5 steps/s, ETA 19 s"


def test_rate_and_eta_count_from_the_first_step_seen():
    assert rate_and_eta(3000, 1000, 4.0, 11000) == (500.0, 16.0)
    rate, eta = rate_and_eta(1000, 1000, 0.0, 11000)
    assert rate == 0 and math.isinf(eta)


def test_a_bar_only_for_long_runs_unless_asked():
    assert wants_bar(None, 50_000, 10_000) and not wants_bar(None, 2, 400)
    assert wants_bar(True, 2, 400) and not wants_bar(False, 50_000, 10**6)


def test_with_bars_off_one_line_every_log_every_seconds(caplog):
    clock = Clock()
    p = Progress("yade pair", 10_000, 1e-5, bar=False, log_every=30.0, clock=clock)
    with caplog.at_level(logging.INFO, logger="reference_engine.progress"):
        p.update(100)                     # the first step seen: the baseline (start-up does not count)
        for k in range(1, 13):            # 100 steps/s, an update every 10 s, the end reached at 99 s
            clock.now += 10.0
            p.update(min(100 + 1000 * k, 10_000))
    lines = [r.getMessage() for r in caplog.records]
    assert len(lines) == p.lines == 3    # at 30, 60 and 90 s; none after the last step
    assert lines[0] == "yade pair: step 3100 of 10000 (t = 0.031 s), 100 steps/s, ETA 69 s"
    assert lines[2] == "yade pair: step 9100 of 10000 (t = 0.091 s), 100 steps/s, ETA 9 s"


def test_steps_that_do_not_advance_are_ignored(caplog):
    clock = Clock()
    p = Progress("x", 1000, 1e-3, bar=False, log_every=0.0, clock=clock)
    with caplog.at_level(logging.INFO, logger="reference_engine.progress"):
        p.update(10)
        clock.now += 1
        p.update(5)
        p.update(10)
        clock.now += 1
        p.update(30)
    assert [r.getMessage() for r in caplog.records] == ["x: step 30 of 1000 (t = 0.03 s), 10 steps/s, ETA 97 s"]


def test_the_bar_follows_the_steps():
    p = Progress("lammps pair", 400, 1e-5, bar=True, clock=Clock())
    p.update(40)
    p.update(200)
    assert p.bar.n == 200 and p.bar.total == 400
    assert "t = 0.002 / 0.004 s" in p.bar.postfix
    p.close()
    assert p.bar is None


@pytest.mark.parametrize("start", [0, 250])
def test_a_resumed_run_starts_its_bar_where_it_was(start):
    p = Progress("reference", 1000, 1e-4, bar=True, start_step=start, clock=Clock())
    p.update(start + 100)
    assert p.bar.n == start + 100
    p.close()


class Recorded(Progress):
    """The presenter, recording what the engine hands it."""
    made: list = []

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self.steps, self.closed = [], False
        Recorded.made.append(self)

    def update(self, step):
        self.steps.append(step)
        super().update(step)

    def close(self):
        self.closed = True
        super().close()


def test_the_reference_engine_bar_is_this_presenter_and_starts_where_a_resumed_run_is(monkeypatch):
    from reference_engine import simulation
    from reference_engine.checkpoint import Checkpointing
    from test_checkpoint import bed

    monkeypatch.setattr(simulation, "Progress", Recorded)
    Recorded.made = []
    states = []
    simulation.simulate(bed("frictional"), 400, sample_every=40, progress=True,
                        checkpoint=Checkpointing(states.append, every_steps=200))
    (whole,) = Recorded.made
    assert whole.label == "reference" and whole.bar is None and whole.closed
    assert whole.first_step == 0 and whole.steps[-1] == 400 and whole.steps == sorted(whole.steps)
    simulation.simulate(bed("frictional"), 400, sample_every=40, progress=True, resume=states[0])
    resumed = Recorded.made[-1]
    assert resumed.first_step == states[0].step == 200 and resumed.steps[0] > 200 and resumed.steps[-1] == 400
    simulation.simulate(bed("frictional"), 40, sample_every=40, progress=False)
    assert len(Recorded.made) == 2                       # no bar when asked for none
