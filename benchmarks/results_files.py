"""Writing a benchmark's results: one JSON and one Markdown file under ``benchmarks/results``, atomically."""
from __future__ import annotations

import json
import time
from pathlib import Path

from adapters.files import atomic_write_text


def write_results(out: Path, name: str, report: dict, markdown: str) -> Path:
    """``out/<name>-<date>-<time>[suffix].json`` and ``.md`` (``name`` may carry a suffix after the date
    placeholder ``{date}``); prints the Markdown and where it went, returns the path without suffix."""
    out.mkdir(parents=True, exist_ok=True)
    stamp = time.strftime("%Y%m%d-%H%M%S")
    stem = out / (name.format(date=stamp) if "{date}" in name else f"{name}-{stamp}")
    atomic_write_text(stem.with_suffix(".json"), json.dumps(report, indent=2))
    atomic_write_text(stem.with_suffix(".md"), markdown)
    print(markdown)
    print(f"written {stem}.json and .md")
    return stem
