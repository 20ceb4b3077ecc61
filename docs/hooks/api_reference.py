"""MkDocs hook: the API page (docs/api.md) from the docstrings of the public modules, without extra packages.

Each module in :data:`MODULES` is listed with its docstring, then every name of its ``__all__`` that is a
class or a function, with its signature and docstring (a class also with its public methods). Docstrings are
shown as written, in text blocks, so their reStructuredText markup cannot break the page.
"""
from __future__ import annotations

import importlib
import inspect
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
PLACEHOLDER = "<!-- api-reference -->"
#: the modules a user of the Python API touches, in reading order
MODULES = ("adapters", "adapters.base", "adapters.particles", "validation.scene_file", "validation.checks",
           "validation.compare.results", "validation.drag.statistics", "reference_engine.damping")


def _text(doc: str | None) -> list[str]:
    doc = inspect.cleandoc(doc or "").strip()
    return ["```text", doc, "```"] if doc else ["*(no docstring)*"]


def _signature(obj) -> str:
    try:
        return str(inspect.signature(obj))
    except (TypeError, ValueError):
        return "(...)"


def public_names(module) -> list[str]:
    """The module's ``__all__``, else its public classes and functions defined in it."""
    names = getattr(module, "__all__", None)
    if names is None:
        names = [n for n, v in vars(module).items() if not n.startswith("_")
                 and (inspect.isclass(v) or inspect.isfunction(v)) and getattr(v, "__module__", "") == module.__name__]
    return list(names)


def module_markdown(name: str) -> list[str]:
    module = importlib.import_module(name)
    lines = [f"## `{name}`", ""] + _text(module.__doc__) + [""]
    for attr in public_names(module):
        obj = getattr(module, attr)
        if not (inspect.isclass(obj) or inspect.isfunction(obj)):
            continue
        kind = "class" if inspect.isclass(obj) else "def"
        lines += [f"### `{name}.{attr}`", "", f"`{kind} {attr}{_signature(obj)}`", ""] + _text(obj.__doc__) + [""]
        if inspect.isclass(obj):
            for meth, fn in vars(obj).items():
                if meth.startswith("_") or not inspect.isfunction(fn) or not fn.__doc__:
                    continue
                lines += [f"- `{meth}{_signature(fn)}`: {inspect.cleandoc(fn.__doc__).splitlines()[0]}"]
            lines.append("")
    return lines


def markdown() -> str:
    if str(ROOT) not in sys.path:
        sys.path.insert(0, str(ROOT))
    return "\n".join(line for name in MODULES for line in module_markdown(name)) + "\n"


def on_page_markdown(markdown_text: str, page, config, files) -> str:
    """MkDocs hook: fill the placeholder of the API page."""
    return markdown_text.replace(PLACEHOLDER, markdown()) if PLACEHOLDER in markdown_text else markdown_text


if __name__ == "__main__":
    print(markdown())
