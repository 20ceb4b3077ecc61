"""Writing a benchmark's results: one JSON and one Markdown file under ``benchmarks/results``, atomically."""
from __future__ import annotations

import json
import os
import time
from pathlib import Path


def atomic_write(path: Path, text: str) -> None:
    """Write ``text`` to ``path`` through a temporary sibling and ``os.replace``: a reader never sees half a file."""
    tmp = path.with_name(f".{path.name}.tmp")
    tmp.write_text(text)
    os.replace(tmp, path)


def write_results(out: Path, name: str, report: dict, markdown: str) -> Path:
    """``out/<name>-<date>-<time>[suffix].json`` and ``.md`` (``name`` may carry a suffix after the date
    placeholder ``{date}``); prints the Markdown and where it went, returns the path without suffix."""
    out.mkdir(parents=True, exist_ok=True)
    stamp = time.strftime("%Y%m%d-%H%M%S")
    stem = out / (name.format(date=stamp) if "{date}" in name else f"{name}-{stamp}")
    atomic_write(stem.with_suffix(".json"), json.dumps(report, indent=2))
    atomic_write(stem.with_suffix(".md"), markdown)
    print(markdown)
    print(f"written {stem}.json and .md")
    return stem
