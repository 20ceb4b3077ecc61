"""The README and the docs site: the site builds with warnings as errors, every code block in them runs (Python),
loads (TOML scenes) or parses (dragbench command lines), and the checks reference lists every check."""
import contextlib
import importlib.util
import io
import os
import re
import shlex
import shutil
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PAGES = [ROOT / "README.md", *sorted((ROOT / "docs").rglob("*.md"))]
#: the README's set-up commands, which CI (.ci/run) and a new user run as they stand
QUICK_START = ("./scripts/setup.sh && .venv/bin/dragbench drag --preset ci-tiny",
               "./scripts/setup.sh && .venv/bin/python -m pytest")
README_MAX_LINES = 250


def blocks(lang: str) -> list[tuple[str, int, str]]:
    """(page relative to the root, index on the page, code) of every ```lang fenced block."""
    out = []
    for page in PAGES:
        for i, m in enumerate(re.finditer(rf"^```{lang}\n(.*?)^```", page.read_text(), re.S | re.M)):
            out.append((str(page.relative_to(ROOT)), i, m.group(1)))
    return out


def ids(items) -> list[str]:
    return [f"{page}#{i}" for page, i, _ in items]


def hook():
    """docs/hooks/checks_reference.py, the generator of the checks reference, as a module."""
    spec = importlib.util.spec_from_file_location("checks_reference", ROOT / "docs" / "hooks" / "checks_reference.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


# ----------------------------------------------------------------------------------------- the site
def test_the_docs_site_builds_with_warnings_as_errors(tmp_path):
    pytest.importorskip("mkdocs", reason="mkdocs is in the test extra: pip install -e '.[test]'")
    proc = subprocess.run([sys.executable, "-m", "mkdocs", "build", "--strict", "-f", str(ROOT / "mkdocs.yml"),
                           "-d", str(tmp_path / "site")], cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-3000:]
    checks = (tmp_path / "site" / "checks" / "index.html").read_text()
    assert hook().PLACEHOLDER not in checks and "Collision checks" in checks and "zero_overlap" in checks


def test_every_docs_page_is_in_the_navigation():
    config = (ROOT / "mkdocs.yml").read_text()
    pages = {str(p.relative_to(ROOT / "docs")) for p in (ROOT / "docs").rglob("*.md")}
    assert pages and all(p in config for p in pages), sorted(p for p in pages if p not in config)


# ----------------------------------------------------------------------------------------- checks reference
def test_the_checks_reference_lists_every_collision_check_with_its_tolerance():
    from validation.compare.suite import suite_cases

    rows = hook().collision_rows()
    listed = {(r["case"], r["quantity"]) for r in rows}
    for case in suite_cases():
        assert {(case.name, q) for q in (*case.expectations, *case.cross_engine)} <= listed, case.name
    for r in rows:
        assert re.match(r"^(\d|informative)", r["tolerance"]), r


def test_the_checks_reference_lists_every_contact_law_term_and_hard_case():
    from validation.compare.contact_law import LAW_CASES, TOLERANCES
    from validation.studies.hard_cases import HARD_CASES

    gen = hook()
    law = gen.contact_law_rows()
    assert {c.name for c in LAW_CASES} == {r["case"] for r in law}
    assert {r["quantity"] for r in law} == set(TOLERANCES)
    for r in law:
        assert r["tolerance"] == f"{TOLERANCES[r['quantity']]:g} of the scale"
    hard = gen.hard_case_rows()
    assert [r["case"] for r in hard] == list(HARD_CASES)
    assert all(r["hard"] and re.search(r"\d", r["expects"]) or "nothing moves" in r["expects"] for r in hard)


def test_the_checks_reference_lists_every_stability_case_with_its_criteria():
    from validation.studies.stability import CASES

    rows = hook().stability_rows()
    assert [r["case"] for r in rows] == list(CASES)
    for r, case in zip(rows, CASES.values()):
        assert f"{case.criteria.ke_factor:g} ×" in r["criteria"] and f"{case.criteria.overlap_fraction:g} of" in r["criteria"]


def test_a_hard_case_without_stated_expectations_fails_the_reference(monkeypatch):
    from validation.studies import hard_cases

    monkeypatch.setitem(hard_cases.HARD_CASES, "undocumented", hard_cases.stiff)
    with pytest.raises(ValueError, match="'undocumented' is registered"):
        hook().hard_case_rows()


def test_the_api_page_lists_every_public_class_and_function_of_its_modules():
    import inspect

    spec = importlib.util.spec_from_file_location("api_reference", ROOT / "docs" / "hooks" / "api_reference.py")
    api = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(api)
    text = api.markdown()
    for name in api.MODULES:
        module = importlib.import_module(name)
        for attr in api.public_names(module):
            obj = getattr(module, attr)
            if inspect.isclass(obj) or inspect.isfunction(obj):
                assert f"### `{name}.{attr}`" in text, f"{name}.{attr}"
    assert "### `adapters.Scene`" in text and "### `validation.scene_file.load_scene_file`" in text


# ----------------------------------------------------------------------------------------- the README
def test_the_readme_is_a_short_page_with_the_set_up_commands_ci_runs():
    text = (ROOT / "README.md").read_text()
    assert len(text.splitlines()) <= README_MAX_LINES
    for command in QUICK_START:
        assert command in text, command
    ci = (ROOT / ".ci" / "run").read_text()
    assert "./scripts/setup.sh" in ci and ".venv/bin/python -m pytest" in ci
    section = text.split("## When things go wrong", 1)[1]
    assert "| fault | what dragbench does |" in section and "<!-- new-fault-rows -->" in section
    from adapters.factory import REGISTRY

    table = text.split("## Engines at a glance", 1)[1].split("\n## ", 1)[0]
    assert all(f"| `{name}` |" in table for name in REGISTRY), "an engine missing from 'Engines at a glance'"


@pytest.mark.parametrize("page", ["README.md", "benchmarks/README.md", "results/campaign/README.md"])
def test_every_relative_link_of_a_repository_page_resolves(page):
    path = ROOT / page
    links = re.findall(r"\]\(([^)#\s]+)(?:#[^)]*)?\)", path.read_text())
    relative = [link for link in links if not re.match(r"^[a-z]+:", link)]
    assert page != "README.md" or len(relative) >= 8
    missing = [link for link in relative if not (path.parent / link).exists()]
    assert not missing, f"{page}: {missing}"


# ----------------------------------------------------------------------------------------- code blocks
def _sandbox(tmp_path: Path, monkeypatch) -> None:
    """Run a block in a fresh directory that sees the repository's example data under the same paths."""
    for name in ("tests", "examples"):
        (tmp_path / name).symlink_to(ROOT / name)
    monkeypatch.chdir(tmp_path)


PYTHON_BLOCKS = blocks("python")


def test_the_pages_have_python_blocks():
    assert len(PYTHON_BLOCKS) >= 5 and any(p == "README.md" for p, _, _ in PYTHON_BLOCKS)


@pytest.mark.parametrize("page,index,code", PYTHON_BLOCKS, ids=ids(PYTHON_BLOCKS))
def test_every_python_block_runs(page, index, code, tmp_path, monkeypatch):
    _sandbox(tmp_path, monkeypatch)
    if '"liggghts"' in code and not shutil.which(os.environ.get("DRAGBENCH_LIGGGHTS", "liggghts")):
        code = code.replace(', "liggghts")', ",)")     # the API example on the reference engine alone
    namespace = {"__name__": "docs"}
    with contextlib.redirect_stdout(io.StringIO()):
        exec(compile(code, f"{page} block {index}", "exec"), namespace)


TOML_BLOCKS = blocks("toml")


@pytest.mark.parametrize("page,index,code", TOML_BLOCKS, ids=ids(TOML_BLOCKS))
def test_every_toml_block_parses(page, index, code):
    tomllib.loads(code)


def test_the_inline_scene_examples_load_and_make_contacts(tmp_path):
    from adapters import get_engine
    from validation.scene_file import load_scene_file

    scenes = [(p, i, c) for p, i, c in TOML_BLOCKS if "positions" in tomllib.loads(c).get("particles", {})]
    assert any(p == "README.md" for p, _, _ in scenes) and scenes
    for page, index, code in scenes:
        path = tmp_path / f"{index}.toml"
        path.write_text(code)
        scene = load_scene_file(path)
        result = get_engine("reference").run(scene, tmp_path / f"work-{index}")
        body = scene.recording.bodies[0]
        assert result.timeseries[f"contacts_{body}"].max() >= 1, f"{page} block {index}: no contact"


def dragbench_lines() -> list[tuple[str, int, list[str]]]:
    """Every dragbench command line of a bash/sh/text block, as argv after 'dragbench' (comments cut)."""
    out = []
    for lang in ("bash", "sh", "text"):
        for page, _, code in blocks(lang):
            for n, line in enumerate(code.splitlines()):
                line = line.split("&&")[-1].strip()
                m = re.match(r"^(?:\.venv/bin/)?dragbench(\s.*)?$", line)
                if m:
                    out.append((page, n, shlex.split(m.group(1) or "", comments=True)))
    return out


DRAGBENCH_LINES = dragbench_lines()


def _help(argv: list[str]) -> str:
    from validation.cli import build_parser

    buf = io.StringIO()
    with contextlib.redirect_stdout(buf), pytest.raises(SystemExit) as exit_:
        build_parser(argv).parse_args(argv)
    assert exit_.value.code == 0, argv
    return buf.getvalue()


def test_the_pages_have_dragbench_lines():
    assert len(DRAGBENCH_LINES) >= 15 and any(p == "README.md" for p, _, _ in DRAGBENCH_LINES)


@pytest.mark.parametrize("page,line,argv", DRAGBENCH_LINES, ids=[f"{p}:{n}" for p, n, _ in DRAGBENCH_LINES])
def test_every_dragbench_line_names_a_command_and_its_flags(page, line, argv):
    """`dragbench COMMAND [ACTION] --help` answers, and lists every flag the line uses."""
    if not argv or argv[0].startswith("-"):
        assert not argv or argv[0] in _help(["--help"]), argv
        return
    command = argv[:2] if argv[0] in ("compare", "store") else argv[:1]
    text = _help([*command, "--help"])
    for flag in (a.split("=", 1)[0] for a in argv if a.startswith("--")):
        assert re.search(rf"(?<![\w-]){re.escape(flag)}(?![\w-])", text), f"{page}: {flag} not in dragbench {' '.join(command)} --help"
