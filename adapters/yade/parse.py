"""Parsers for YADE's outputs: the version banner, the driver's time series, its DONE marker and contacts.

Each takes text (or a path) and returns plain values; they are unit-tested on small stored outputs in
tests/adapters/data/yade/.
"""
from __future__ import annotations

import io
import json
import re
from pathlib import Path

import numpy as np
import pandas as pd

__all__ = ["parse_version", "latest_step", "parse_done", "parse_timeseries", "parse_contacts", "parse_snapshots", "expected_steps", "ParseError"]

_VERSION = re.compile(r"^Yade version:\s*(\S+)", re.MULTILINE)
_DONE = re.compile(r"^DONE (\d+)\s*$")
#: the driver's progress line: "dragbench-driver: step <s> of <n> (t = <t> s)"
_PROGRESS = re.compile(r"^dragbench-driver: step (\d+) of \d+ ", re.M)


class NonFinite(ValueError):
    """An output holds inf or NaN where a number must be: the run diverged."""


class ParseError(ValueError):
    """An output file is missing, truncated or malformed; the message says which and why."""


def parse_version(text: str) -> str:
    """'2023.02a' from the output of ``yade --version`` ("Yade version: 2023.02a")."""
    m = _VERSION.search(text)
    if not m:
        raise ParseError(f"no 'Yade version:' line in version output {text[:80]!r}")
    return m.group(1)


def latest_step(text: str) -> int | None:
    """The step of the driver's last progress line ('dragbench-driver: step <s> of <n> (t = ... s)', printed
    every ``progress_every`` steps into yade.log) in ``text``; None when it has none."""
    steps = _PROGRESS.findall(text)
    return int(steps[-1]) if steps else None


def parse_done(text: str) -> int:
    """Steps run, from the driver's marker file ("DONE <steps>")."""
    m = _DONE.match(text.strip())
    if not m:
        raise ParseError(f"DONE marker malformed: {text[:60]!r} (expected 'DONE <steps>')")
    return int(m.group(1))


def expected_steps(n_steps: int, sample_every: int) -> np.ndarray:
    """Sample steps m, 2m, ... <= n_steps."""
    return np.arange(sample_every, n_steps + 1, sample_every, dtype=np.int64)


def _non_finite_columns(text: str) -> set[str]:
    """Header names of the CSV columns in which some row holds the token nan or inf (written by the engine,
    as opposed to an empty or missing field)."""
    lines = text.splitlines()
    if not lines:
        return set()
    header = lines[0].split(",")
    out = set()
    for line in lines[1:]:
        if "n" not in line.lower():       # every non-finite token contains an n; numbers never do
            continue
        for name, field in zip(header, line.split(",")):
            if field.strip().lower().lstrip("+-") in ("nan", "inf", "infinity"):
                out.add(name)
    return out


def parse_timeseries(text: str, dt: float, n_steps: int, sample_every: int) -> pd.DataFrame:
    """The driver's CSV → Result time series: ``step`` replaced by ``time`` = step·dt.

    Raises ParseError unless the rows are exactly the steps m, 2m, ... <= n_steps (a truncated file from a
    killed run, or a run of a different length, never passes).
    """
    try:
        df = pd.read_csv(io.StringIO(text))
    except (pd.errors.EmptyDataError, pd.errors.ParserError) as exc:
        raise ParseError(f"time series unreadable: {exc}") from None
    if "step" not in df.columns:
        raise ParseError(f"time series has no 'step' column (columns: {list(df.columns)[:6]})")
    want = expected_steps(n_steps, sample_every)
    steps = df["step"].to_numpy()
    if len(steps) != len(want) or not np.array_equal(steps, want):
        raise ParseError(f"time series has {len(steps)} samples (last step {steps[-1] if len(steps) else None}); "
                         f"expected {len(want)} at steps {sample_every}, {2 * sample_every}, ... <= {n_steps}")
    diverged = _non_finite_columns(text) - {"coordination"}   # no free grains: the driver writes nan there
    if diverged:
        raise NonFinite(f"time series has non-finite values (nan/inf) in {sorted(diverged)}")
    bad = [c for c in df.columns[df.isna().any()] if c != "coordination"]
    if bad:
        raise ParseError(f"time series has missing values in {bad}")
    for col in df.columns:
        if col.startswith("contacts_"):
            df[col] = df[col].astype(np.int64)
    df.insert(0, "time", steps * dt)
    return df.drop(columns=["step"])


def parse_contacts(text: str) -> dict:
    """contacts.json → {"i-j": {kno, kso, betan, betas, tan_phi, refR1, refR2, ids}} keyed by YADE material pair."""
    try:
        data = json.loads(text)
    except json.JSONDecodeError as exc:
        raise ParseError(f"contacts.json unreadable: {exc}") from None
    if not isinstance(data, dict):
        raise ParseError("contacts.json must hold an object keyed by material pair")
    return data


def parse_snapshots(path: Path, n_particles: int, n_steps: int, snapshot_every: int, dt: float) -> dict:
    """snapshots.npz → {"times", "positions", "velocities"} (when asked) plus the ``final_*`` state arrays.

    ParseError unless there are exactly floor(n_steps / snapshot_every) frames of n_particles rows and the
    final state has one row per particle.
    """
    try:
        with np.load(path) as z:
            data = {k: z[k] for k in z.files}
    except FileNotFoundError:
        raise ParseError(f"{Path(path).name} missing") from None
    except (ValueError, OSError) as exc:
        raise ParseError(f"{Path(path).name} unreadable: {exc}") from None
    for key in ("final_positions", "final_velocities", "final_angular_velocities"):
        if key not in data or data[key].shape != (n_particles, 3):
            raise ParseError(f"{Path(path).name}: {key} missing or not ({n_particles}, 3)")
    frames = n_steps // snapshot_every if snapshot_every else 0
    if frames:
        want_t = np.arange(1, frames + 1) * snapshot_every * dt
        if ("times" not in data or len(data["times"]) != frames
                or not np.allclose(data["times"], want_t, rtol=1e-12, atol=0)):
            got = len(data.get("times", []))
            raise ParseError(f"{Path(path).name}: {got} snapshots, expected {frames} every {snapshot_every} steps")
        for key in ("positions", "velocities"):
            if data.get(key) is None or data[key].shape != (frames, n_particles, 3):
                raise ParseError(f"{Path(path).name}: {key} not ({frames}, {n_particles}, 3)")
        data["times"] = want_t    # exact step·dt, like the time series
    elif "times" in data:
        raise ParseError(f"{Path(path).name}: snapshots present but none were asked for")
    for key, arr in data.items():
        if np.asarray(arr).dtype.kind == "f" and not np.all(np.isfinite(arr)):
            raise NonFinite(f"{Path(path).name}: non-finite values in {key}")
    return data


def read_text(path: Path) -> str:
    """File contents, or ParseError naming the missing file."""
    try:
        return Path(path).read_text()
    except FileNotFoundError:
        raise ParseError(f"{Path(path).name} missing") from None
