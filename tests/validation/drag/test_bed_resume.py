"""A killed bed settle resumes: ``dragbench drag`` on ci-tiny with an empty bed cache (a checkpoint every 0.3 s
of wall time) is SIGKILLed once the settle's first checkpoint is in ``OUT/checkpoints/bed-<key>/`` and rerun;
it logs that it resumes the settle, and the stored bed is the uninterrupted one (scene content hash, stop
step, key).  With its checkpoints damaged it warns, settles afresh and stores the same bed.  The
uninterrupted bed is the session's settled ci-tiny bed; each test takes seconds."""
from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from damaged import DAMAGES
from damaged import damage as damage_file

from validation.drag.bed import bed_cache_key, bed_checkpoint_dir, load_bed, prepare_bed, settling_engine
from validation.drag.presets import preset

ROOT = Path(__file__).resolve().parents[3]
ARGS = ["drag", "--preset", "ci-tiny", "--engines", "reference", "--workers", "0", "--branches", "0", "--no-report",
        "--json", "--checkpoint-every", "0.3"]


def command(out: Path, cache: Path) -> list[str]:
    return [sys.executable, "-m", "validation.cli", *ARGS, "--out", str(out), "--cache", str(cache)]


def env() -> dict:
    return {**os.environ, "PYTHONPATH": str(ROOT)}


def bed_checkpoints(out: Path) -> list[Path]:
    return sorted(out.glob("checkpoints/bed-*/step-*.npz"))


def step_of(path: Path) -> int:
    return int(path.name[5:-4])


def killed_while_settling(out: Path, cache: Path, after_step: int = 0) -> list[Path]:
    """Start the sweep, SIGKILL it as soon as the settle has a checkpoint at ``after_step`` or later (the
    first one: 0); return the checkpoints."""
    proc = subprocess.Popen(command(out, cache), env=env(), stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    deadline = time.monotonic() + 300
    try:
        while not [f for f in bed_checkpoints(out) if step_of(f) >= after_step]:
            assert proc.poll() is None, "the sweep ended before the settle's first checkpoint: " + proc.stderr.read().decode()
            assert time.monotonic() < deadline, "no bed checkpoint within 300 s"
            time.sleep(0.02)
        proc.send_signal(signal.SIGKILL)
        assert proc.wait(timeout=30) == -signal.SIGKILL
    finally:
        if proc.poll() is None:
            proc.kill()
        proc.stderr.close()
    assert not list(cache.glob("beds/*/bed.json")), "killed after the bed was stored"
    return bed_checkpoints(out)


def rerun(out: Path, cache: Path) -> str:
    done = subprocess.run(command(out, cache), env=env(), capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr
    return done.stderr


def same_bed(cache: Path, tiny_cache: Path) -> None:
    key = bed_cache_key(preset("ci-tiny"))
    bed, whole = load_bed(cache / "beds" / key, key), load_bed(tiny_cache / "beds" / key, key)
    assert bed.scene.content_hash == whole.scene.content_hash
    assert bed.info["steps"] == whole.info["steps"] and bed.info["stopped"] == whole.info["stopped"]
    assert bed.info["ke_per_grain"] == whole.info["ke_per_grain"]


def t_min() -> float:
    """The settle's earliest stop [s] (validation/drag/bed.py settle): ½ √(2 z_top / g)."""
    import math

    from validation.drag.bed import loose_scene

    setup = preset("ci-tiny")
    return 0.5 * math.sqrt(2.0 * float(loose_scene(setup)[0].particles.positions[:, 2].max()) / setup.gravity)


@pytest.mark.parametrize("after_step", [0, 30_000])
def test_a_killed_settle_resumes_and_stores_the_uninterrupted_bed(tmp_path, tiny_cache, after_step):
    """Killed after its first checkpoint, and killed late: less than t_min before the uninterrupted settle
    stops (46 000 steps), where a stop rule that counted its own samples from the resume would stop later."""
    out, cache = tmp_path / "out", tmp_path / "cache"
    files = killed_while_settling(out, cache, after_step)
    key = bed_cache_key(preset("ci-tiny"))
    assert files[-1].parent == bed_checkpoint_dir(out / "checkpoints", key)
    step = step_of(files[-1])
    if after_step:
        whole = load_bed(tiny_cache / "beds" / key, key).info
        assert step * preset("ci-tiny").dt + t_min() > whole["settle_time"]
    log = rerun(out, cache)
    assert f"resuming bed-{key} from step {step} of " in log
    same_bed(cache, tiny_cache)
    assert not bed_checkpoint_dir(out / "checkpoints", key).exists()      # removed once the bed is stored
    (job,) = [d for d in (out / "jobs").iterdir() if not d.name.startswith(".")]
    assert json.loads((job / "measurement.json").read_text())["bed_key"] == key


@pytest.mark.parametrize("damage", DAMAGES)
def test_a_damaged_bed_checkpoint_is_refused_and_the_bed_settled_afresh(tmp_path, tiny_cache, damage):
    out, cache = tmp_path / "out", tmp_path / "cache"
    files = killed_while_settling(out, cache)
    for f in files:
        damage_file(f, damage)
    log = rerun(out, cache)
    for f in files:
        assert f"checkpoint {f} refused" in log
    assert "resuming bed-" not in log
    same_bed(cache, tiny_cache)


def test_checkpointing_changes_neither_the_settling_engine_nor_the_key(tmp_path):
    checkpointed = settling_engine(checkpoint_dir=tmp_path / "c", checkpoint_every=0.3)
    assert checkpointed.identity() == settling_engine().identity()
    assert checkpointed.checkpoint_dir == tmp_path / "c" and checkpointed.checkpoint_every == 0.3


def test_a_failed_settle_keeps_its_checkpoints(tmp_path, monkeypatch):
    """A settle that fails after its first checkpoint (here: its stop condition raises) leaves the
    checkpoints for the next attempt."""
    import validation.drag.bed as bedmod

    calls = {"n": 0}
    real = bedmod._SettlingStop.__call__

    def failing(self, system, samples):
        calls["n"] += 1
        if calls["n"] > 5:
            raise RuntimeError("disk full")
        return real(self, system, samples)

    monkeypatch.setattr(bedmod._SettlingStop, "__call__", failing)
    with pytest.raises(RuntimeError, match="disk full"):
        prepare_bed(preset("ci-tiny"), tmp_path / "cache", tmp_path / "checkpoints", checkpoint_every=1e-9)
    key = bed_cache_key(preset("ci-tiny"))
    assert list(bed_checkpoint_dir(tmp_path / "checkpoints", key).glob("step-*.npz"))
    assert not (tmp_path / "cache" / "beds" / key).exists()
