"""Runs of one engine that must not be pooled: other engine identities, other beds at one set-up point.

:func:`separate_origins` relabels them (``"<engine> [<fingerprint>]"``, ``"<engine> [bed <key>]"``) so that
every fit, ratio and pair treats them as a separate engine, and lists each relabelling in ``df.attrs`` for
the report's *Runs kept apart* section; a results store pools identities point by point instead.
"""
from __future__ import annotations

import logging

import pandas as pd

from ..presets import froude

log = logging.getLogger(__name__)

__all__ = ["POINT_COLUMNS", "point_text", "separate_origins"]


#: the set-up point a row measures (rows of one engine at one point must come from one bed)
POINT_COLUMNS = ("bed_size", "preset", "radius", "speed", "friction_angle")


def point_text(columns, values) -> str:
    """A set-up point as a reader names it, never a Python dict: "`paper` bed paper (2 × 2 m, depth 0.7 m),
    R = 0.1 m, Fr = 1 (v = 0.495 m/s), θ = 0°" (Fr = 2v/√(gR), presets.froude, from R and v when both given)."""
    d = dict(zip(columns, values))
    parts = []
    if d.get("preset") is not None:
        parts.append(f"`{d['preset']}`")
    if d.get("bed_size") is not None:
        parts.append(f"bed {d['bed_size']}")
    if d.get("radius") is not None:
        parts.append(f"R = {d['radius']:g} m")
    if d.get("speed") is not None:
        v = float(d["speed"])
        parts.append(f"Fr = {froude(v, d['radius']):.3g} (v = {v:.3g} m/s)" if d.get("radius") else f"v = {v:.3g} m/s")
    if d.get("friction_angle") is not None:
        parts.append(f"θ = {d['friction_angle']:g}°")
    return ", ".join(parts) if parts else "every point"


def separate_origins(df: pd.DataFrame, finished: pd.Series | None = None, pool: bool = False) -> pd.DataFrame:
    """Relabel rows that must not be pooled with the others of their engine, and say so in ``df.attrs``.

    ``finished``: when each row's job finished (default: row order).  An engine's rows made by an older
    identity (another binary version or adapter source fingerprint than its most recently finished job) become ``"<engine> [<fingerprint>]"``; an engine's rows at one set-up
    point on a bed other than its most recent one become ``"<engine> [bed <key>]"``.  Fits, ratios and
    pairs then treat them as a separate engine, and ``df.attrs["separated"]`` lists each relabelling (the
    report prints it), so a cache holding runs of a changed engine or of two beds never mixes them.

    ``pool=True`` (a results store, whose campaign outlives kernel versions that compute the same physics):
    an engine's identities are pooled point by point instead — at each set-up point the most recently finished
    run stands for the engine and only the older runs of that same point are relabelled (by fingerprint, or by
    bed when the identity is the same), so a curve run by two kernel fingerprints stays one curve.  Every fit
    then names the fingerprints it rests on (validation.drag.analysis.origins).  Different bed sizes are
    different points either way: they are never pooled (validation.drag.analysis.bed_sizes).
    """
    if df.empty or "engine" not in df:
        return df
    df = df.copy()
    order = finished if finished is not None else pd.Series(range(len(df)), index=df.index, dtype=float)
    notes = []
    origin = [c for c in ("version", "source_fingerprint") if c in df]
    if pool:
        return _pool_origins(df, order, origin, notes)
    for engine, group in df.groupby("engine", sort=True):
        if not origin:
            break
        ident = group[origin].astype(str).agg(" ".join, axis=1)
        if ident.nunique() > 1:
            newest = ident[order[group.index].idxmax()]
            for value in sorted(set(ident) - {newest}):
                idx = ident.index[ident == value]
                tag = str(group.loc[idx[0], origin[-1]])[:8]
                df.loc[idx, "engine"] = f"{engine} [{tag}]"
                notes.append(f"{len(idx)} {engine} run(s) by another engine identity ({value}) shown as "
                             f"'{engine} [{tag}]'")
    points = [c for c in POINT_COLUMNS if c in df]
    if "bed_key" in df and points:
        for (engine, *point), group in df.groupby(["engine", *points], sort=True, dropna=False):
            if group["bed_key"].nunique() < 2:
                continue
            newest = group.loc[order[group.index].idxmax(), "bed_key"]
            for bed in sorted(set(group["bed_key"]) - {newest}):
                idx = group.index[group["bed_key"] == bed]
                df.loc[idx, "engine"] = f"{engine} [bed {str(bed)[:8]}]"
                notes.append(f"{len(idx)} {engine} run(s) at {point_text(points, point)} on another bed "
                             f"({bed}) shown as '{engine} [bed {str(bed)[:8]}]'")
    for note in notes:
        log.warning("report: %s", note)
    df.attrs["separated"] = notes
    return df


def _pool_origins(df: pd.DataFrame, order: pd.Series, origin: list[str], notes: list[str]) -> pd.DataFrame:
    """:func:`separate_origins` with ``pool=True``: only the older runs of a point run twice are relabelled."""
    points = [c for c in POINT_COLUMNS if c in df]
    if points:
        for (engine, *point), group in df.groupby(["engine", *points], sort=True, dropna=False):
            if len(group) < 2:
                continue
            newest = order[group.index].idxmax()
            for idx in group.index.drop(newest):
                same = not origin or all(str(df.at[idx, c]) == str(df.at[newest, c]) for c in origin)
                tag = (f"bed {str(df.at[idx, 'bed_key'])[:8]}" if same and "bed_key" in df
                       else str(df.at[idx, origin[-1]])[:8] if origin else f"run {idx}")
                df.at[idx, "engine"] = f"{engine} [{tag}]"
                notes.append(f"1 {engine} run at {point_text(points, point)} also run later (that one is used) "
                             f"shown as '{engine} [{tag}]'")
    pooled = []
    if origin:
        for engine, group in df[~df["engine"].str.contains(" [", regex=False)].groupby("engine"):
            ident = group[origin].astype(str).agg(" ".join, axis=1)
            if ident.nunique() > 1:
                pooled.append(f"{engine}: runs of {ident.nunique()} engine identities pooled point by point "
                              f"({'; '.join(f'{v}: {n} run(s)' for v, n in sorted(ident.value_counts().items()))}); "
                              "each verdict names the fingerprints it rests on")
    for note in notes:
        log.warning("report: %s", note)
    for note in pooled:
        log.info("report: %s", note)
    df.attrs["separated"] = notes
    df.attrs["pooled"] = pooled
    return df
