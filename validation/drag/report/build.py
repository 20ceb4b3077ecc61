"""``build_report``: the drag report of a sweep output or results store, every file written whole or none.

The report directory holds ``results.csv`` (and ``results.parquet`` when pyarrow is installed),
``analysis.json``, ``finite_size.csv``, the seven figures (validation/drag/report/figures.py), ``claims.json``
(the verdicts of validation/drag/report/claims.py) and ``report.md`` (validation/drag/report/markdown.py).
"""
from __future__ import annotations

import json
import logging
import os
from pathlib import Path

from adapters.files import atomic_write_bytes

from ..analysis import analyse
from ..branches import load_branch_studies
from ..fluctuations import fluctuation_table
from ..paired import paired_table
from .claims import bed_claims
from .figures import write_figures
from .markdown import report_markdown
from .rows import results_table
from .tables import finite_size

log = logging.getLogger(__name__)

__all__ = ["build_report"]


def build_report(out: str | os.PathLike, cache_dir: str | os.PathLike | None = None) -> Path:
    """Rebuild ``out/report`` from the finished jobs (beds described from ``cache_dir``, default out/cache);
    return its ``report.md``.

    The report is built whole in a temporary sibling directory and swapped in only once every table, figure
    and the Markdown are written (:func:`validation.staged.replace_directory`): a build that fails midway (a
    full disk) leaves the previous report as it was, never a new ``results.csv`` beside an old ``report.md``."""
    from ...staged import replace_directory

    out = Path(out)
    cache_dir = Path(cache_dir) if cache_dir else out / "cache"
    final = replace_directory(out / "report", lambda tmp: _write_report(out, cache_dir, tmp))
    return final / "report.md"


def _write_report(out: Path, cache_dir: Path, rep: Path) -> Path:
    """Every file of the report of ``out`` into the (empty) directory ``rep``; the path of its report.md."""
    df = results_table(out)
    analysis = analyse(df, paired=paired_table(out, df))
    analysis["fluctuations"] = fluctuation_table(out, df)
    atomic_write_bytes(rep / "results.csv", df.to_csv(index=False).encode())
    try:
        import io

        import pyarrow  # noqa: F401

        buf = io.BytesIO()
        df.to_parquet(buf, index=False)
        atomic_write_bytes(rep / "results.parquet", buf.getvalue())
    except ImportError:
        log.info("report: pyarrow not installed; no Parquet table")
    atomic_write_bytes(rep / "analysis.json", json.dumps(analysis, indent=2, default=float).encode())
    size_lines: list[str] = []
    if not df.empty:
        sizes, size_lines = finite_size(df)
        atomic_write_bytes(rep / "finite_size.csv", sizes.to_csv(index=False).encode())
    studies = load_branch_studies(out)
    figs = write_figures(df, analysis, out, rep, studies)
    per_bed = bed_claims(df, analysis)                  # {} for an empty table
    if not df.empty:
        # the same verdict words as report.md, for a --json consumer or a before/after table
        atomic_write_bytes(rep / "claims.json", json.dumps(
            {bed: [c._asdict() for c in cs] for bed, cs in per_bed.items()}, indent=2, ensure_ascii=False).encode())
    path = rep / "report.md"
    atomic_write_bytes(path, report_markdown(out, df, analysis, per_bed, size_lines, figs, studies,
                                             cache_dir).encode())
    return path
