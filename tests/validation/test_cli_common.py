"""The conventions every ``dragbench`` command shares (validation.cli, validation.cli_common): help on every
option with its default, one-line argparse errors, --version, the output-directory rule, the engines
argument and its missing-engine rule, the engine flags, JSON Lines, interrupts."""
from __future__ import annotations

import argparse
import io
import json
import math
from pathlib import Path

import numpy as np
import pytest

from validation import cli, cli_common
from validation.cli import build_parser, main


def all_parsers(parser=None, path=()):
    """(command path, parser) for the main parser and every sub-command, nested ones included."""
    parser = parser or build_parser()
    yield path, parser
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for name, sub in action.choices.items():
                yield from all_parsers(sub, path + (name,))


def leaf_commands():
    return [(path, p) for path, p in all_parsers()
            if path and not any(isinstance(a, argparse._SubParsersAction) for a in p._actions)]


def test_every_command_is_reachable():
    names = {" ".join(path) for path, _ in leaf_commands()}
    assert names == {"collide", "engines", "drag", "report", "compare collisions", "compare contact-law",
                     "hard-cases", "cost", "stability", "store add", "store check", "store repair", "store verify",
                     "run", "certify"}


def test_every_option_has_help_and_every_help_shows_the_defaults():
    for path, parser in all_parsers():
        assert isinstance(parser.formatter_class, type) and issubclass(
            parser.formatter_class, argparse.ArgumentDefaultsHelpFormatter), path
        for action in parser._actions:
            if isinstance(action, (argparse._HelpAction, argparse._SubParsersAction)):
                continue
            assert action.help, f"dragbench {' '.join(path)} {action.option_strings or action.dest}: no help"
    text = dict(all_parsers())[("stability",)].format_help()
    assert "(default: 0.05)" in " ".join(text.split())


@pytest.mark.parametrize("path", ["collide", "engines", "drag", "compare collisions", "compare contact-law",
                                  "hard-cases", "cost", "stability"])
def test_every_command_that_prints_results_has_json(path):
    parser = dict(all_parsers())[tuple(path.split())]
    assert any("--json" in a.option_strings for a in parser._actions)


def test_every_output_directory_defaults_to_dragbench_out_command():
    for path, parser in leaf_commands():
        for action in parser._actions:
            if "--out" in action.option_strings:
                assert action.default == Path("dragbench-out", *path), path


def test_version(capsys):
    with pytest.raises(SystemExit) as info:
        main(["--version"])
    assert info.value.code == 0
    out = capsys.readouterr().out.strip()
    assert out.startswith("dragbench ") and len(out.splitlines()) == 1


@pytest.mark.parametrize("argv,needle", [
    (["collide", "--bogus"], "--bogus"),
    (["cost"], "--study"),
    (["frobnicate"], "frobnicate"),
    (["collide", "--speed", "fast"], "--speed"),
    (["stability", "--cases", "nonsense"], "nonsense"),
])
def test_argparse_errors_are_one_line_with_status_2(capsys, argv, needle):
    with pytest.raises(SystemExit) as info:
        main(argv)
    err = capsys.readouterr().err
    assert info.value.code == 2
    assert len(err.strip().splitlines()) == 1 and needle in err and err.startswith("dragbench")


def test_interrupt_is_one_line_and_status_130(capsys, monkeypatch):
    from validation import collide_cli

    def interrupted(args):
        raise KeyboardInterrupt

    monkeypatch.setattr(collide_cli, "collide", interrupted)
    assert main(["collide"]) == 130
    assert capsys.readouterr().err.strip() == "dragbench collide: interrupted"


def test_reference_engine_info_lines_reach_stderr_by_default(capsys):
    """A cold start's 'compiling kernels' line (INFO, reference_engine logger) is shown without -v."""
    import logging

    cli.configure_logging(0)
    assert logging.getLogger("reference_engine.simulation").getEffectiveLevel() <= logging.INFO
    assert logging.getLogger("validation").getEffectiveLevel() == logging.WARNING


# ------------------------------------------------------------------------------------------- engines
@pytest.mark.parametrize("text,message", [
    ("", "give at least one of reference, yade, liggghts"),
    ("reference,abaqus", "'abaqus' is not an engine; allowed: reference, yade, liggghts"),
    ("yade, yade", "'yade' given twice"),
])
def test_engine_names_refuses_unknown_repeated_or_missing_names(text, message):
    with pytest.raises(argparse.ArgumentTypeError, match=message):
        cli_common.engine_names(text)
    assert cli_common.engine_names(" reference , liggghts") == ["reference", "liggghts"]


def _args(**kw):
    return argparse.Namespace(**{"require_all": False, **kw})


@pytest.fixture
def no_liggghts(monkeypatch, tmp_path):
    """LIGGGHTS pointed at an executable that does not exist."""
    monkeypatch.setenv("DRAGBENCH_LIGGGHTS", str(tmp_path / "no-such-liggghts"))


def test_a_missing_engine_is_skipped_with_a_printed_reason(no_liggghts, capsys):
    engines = cli_common.build_engines(_args(engines=["reference", "liggghts"]), "demo")
    assert list(engines) == ["reference"]
    err = capsys.readouterr().err
    assert err.startswith("dragbench demo: skipping liggghts: ") and len(err.strip().splitlines()) == 1


@pytest.mark.parametrize("args", [dict(engines=["reference", "liggghts"], require_all=True),
                                  dict(engines=["liggghts"]), dict(engine="liggghts")])
def test_a_missing_engine_stops_one_engine_commands_and_require_all(no_liggghts, args):
    from adapters.errors import EngineUnavailable

    with pytest.raises(EngineUnavailable, match="liggghts"):
        cli_common.build_engines(_args(**args), "demo")


def test_a_missing_engine_is_exit_status_3_before_anything_runs(no_liggghts, capsys, tmp_path):
    rc = main(["hard-cases", "--engines", "liggghts", "--out", str(tmp_path)])
    err = capsys.readouterr().err
    assert rc == 3 and "dragbench hard-cases: engine unavailable: liggghts" in err
    assert not (tmp_path / "runs").exists()


def test_engine_flags_go_to_the_engines_that_take_them():
    engines = cli_common.build_engines(_args(engines=["reference", "liggghts"], mpi_ranks=2, closest=True), "demo")
    assert engines["liggghts"].mpi_ranks == 2 and engines["liggghts"].closest


def test_an_engine_flag_no_chosen_engine_takes_is_refused_by_its_flag():
    with pytest.raises(cli_common.UsageError, match=r"--mpi-ranks = 2: none of the chosen engines \(reference\) "
                                                    r"takes it; taken by: liggghts, lammps"):
        cli_common.build_engines(_args(engines=["reference"], mpi_ranks=2), "demo")


def test_an_engine_option_value_the_factory_refuses_is_named_by_its_flag():
    with pytest.raises(ValueError, match=r"^--precision = 'float16': allowed"):
        cli_common.build_engines(_args(engines=["reference"], precision="float16"), "demo")


def test_options_from_flags_leave_out_flags_left_at_their_default():
    parser = build_parser()
    args = parser.parse_args(["collide"])
    assert cli_common.options_from_flags(args) == {}
    args = parser.parse_args(["collide", "--closest", "--timeout", "5", "--threads", "2"])
    assert cli_common.options_from_flags(args) == {"closest": True, "timeout": 5.0, "threads": 2}


# ------------------------------------------------------------------------------------------- JSON Lines
def test_json_lines_are_strict_json_one_object_per_line_flushed():
    class Stream(io.StringIO):
        flushes = 0

        def flush(self):
            Stream.flushes += 1

    stream = Stream()
    out = cli_common.JsonLines(stream)
    out({"a": np.float64(1.5), "b": math.nan, "c": np.arange(2), "d": Path("x"), "e": (np.int64(3), None)})
    out({"f": -math.inf})
    lines = stream.getvalue().splitlines()
    assert [json.loads(line) for line in lines] == [{"a": 1.5, "b": None, "c": [0, 1], "d": "x", "e": [3, None]},
                                                    {"f": None}]
    assert Stream.flushes == 2


def test_disabled_json_lines_write_nothing():
    stream = io.StringIO()
    cli_common.JsonLines(stream, enabled=False)({"a": 1})
    assert stream.getvalue() == ""


def test_json_lines_write_a_check_record_by_its_tidy_row():
    from validation.checks import TIDY_COLUMNS, Check

    stream = io.StringIO()
    cli_common.JsonLines(stream)(Check.not_realizable("yade", "co-t2/al", "model", "no wall material"))
    data = json.loads(stream.getvalue())
    assert list(data) == TIDY_COLUMNS and data["value"] is None and data["passed"] is None
    assert data["note"] == "not realizable: no wall material"


# ------------------------------------------------------------------------------------------- input checks
def _refused(capsys, argv) -> str:
    """The one stderr line of a command refused with status 2 (argparse's SystemExit or main's return)."""
    try:
        rc = main(argv)
    except SystemExit as exc:
        rc = exc.code
    err = capsys.readouterr().err
    assert rc == 2, err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("dragbench"), err
    return lines[0]


@pytest.mark.parametrize("argv,needles", [
    (["--froude", "1,,2"], ["--froude", "'1,,2'", "item 2 is empty"]),
    (["--froude", "0.5,0.5"], ["--froude", "given twice"]),
    (["--froude", "nan"], ["--froude", "'nan'", "finite"]),
    (["--speeds", "-1"], ["--speeds", "'-1'", "[0, 10000]"]),
    (["--radii", "1e-300"], ["--radii", "'1e-300'", "[1e-09, 1000] m"]),
    (["--radii", "1e300"], ["--radii", "'1e300'"]),
    (["--friction", "90"], ["--friction", "[0, 90) deg"]),
    (["--engines", "reference,reference"], ["--engines", "'reference' given twice"]),
    (["--workers", "-1"], ["--workers", "'-1'", ">= 0"]),
    (["--workers", "1.5"], ["--workers", "an integer"]),
    (["--mpi-ranks", "0"], ["--mpi-ranks", "'0'", ">= 1"]),
    (["--mpi", "-2"], ["--mpi", "'-2'"]),
    (["--mpi-ranks", "2"], ["--mpi-ranks = 2", "none of the chosen engines (reference)"]),
    (["--timeout", "nan"], ["--timeout", "'nan'", "> 0 s"]),
    (["--timeout", "-5"], ["--timeout", "'-5'"]),
    (["--timeout", "inf"], ["--timeout", "'inf'"]),
    (["--froude", "1", "--speeds", "1"], ["--froude and --speeds"]),
])
def test_drag_inputs_are_refused_by_their_flag_before_anything_runs(capsys, tmp_path, argv, needles):
    line = _refused(capsys, ["drag", *argv, "--out", str(tmp_path / "out")])
    assert all(n in line for n in needles), line
    assert not (tmp_path / "out").exists()


def test_output_paths_that_are_files_or_unwritable_are_refused(capsys, tmp_path):
    a_file = tmp_path / "a-file"
    a_file.write_text("x")
    for command in (["collide"], ["drag"], ["hard-cases"], ["cost", "--study", "dt"], ["stability"],
                    ["compare", "collisions"], ["compare", "contact-law"]):
        line = _refused(capsys, [*command, "--out", str(a_file)])
        assert f"--out = '{a_file}': is a file" in line
        line = _refused(capsys, [*command, "--out", str(a_file / "sub")])
        assert f"{a_file} is a file, so the directory cannot be created" in line
    line = _refused(capsys, ["collide", "--out", "/proc/dragbench-out"])      # not writable, even by root
    assert "--out = '/proc/dragbench-out': /proc is not writable" in line
    line = _refused(capsys, ["drag", "--cache", str(a_file), "--out", str(tmp_path / "out")])
    assert f"--cache = '{a_file}': is a file" in line
    assert not (tmp_path / "out" / "jobs").exists()


def test_an_unreachable_scheduler_is_one_line_quickly(capsys, tmp_path):
    import socket
    import time

    with socket.socket() as s:        # a port nobody listens on: bound, never listening
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
        start = time.monotonic()
        line = _refused(capsys, ["drag", "--scheduler", f"tcp://127.0.0.1:{port}", "--out", str(tmp_path / "o")])
    assert time.monotonic() - start < cli_common.SCHEDULER_CONNECT_TIMEOUT + 5
    assert f"--scheduler = 'tcp://127.0.0.1:{port}': cannot connect within" in line
    for bad in ("udp://host:1", "tcp://host", "tcp://host:99999"):
        with pytest.raises(cli_common.UsageError, match="--scheduler"):
            cli_common.check_scheduler(bad)


def test_a_dask_scheduler_passes_and_anything_else_listening_is_refused():
    """A real (in-process) Dask scheduler passes the handshake; a port that accepts the connection and says
    nothing, or answers with bytes that are not Dask's, is refused in one line within the timeout (the Dask
    client would read such bytes as a message length and die allocating exabytes)."""
    import socket
    import threading
    import time

    from distributed import LocalCluster

    with LocalCluster(n_workers=0, processes=False, dashboard_address=None, protocol="tcp",
                      host="127.0.0.1") as cluster:
        assert cli_common.check_scheduler(cluster.scheduler_address) == cluster.scheduler_address

    with socket.socket() as silent:
        silent.bind(("127.0.0.1", 0))
        silent.listen()
        start = time.monotonic()
        with pytest.raises(cli_common.UsageError, match="no Dask scheduler answered within 1 s"):
            cli_common.check_scheduler(f"tcp://127.0.0.1:{silent.getsockname()[1]}", timeout=1.0)
        assert time.monotonic() - start < 3

    with socket.socket() as chatty:
        chatty.bind(("127.0.0.1", 0))
        chatty.listen()

        def answer():
            conn, _ = chatty.accept()
            with conn:
                conn.sendall(b"HTTP/1.1 400 Bad Request\r\n\r\n" * 8)
                time.sleep(2)

        threading.Thread(target=answer, daemon=True).start()
        with pytest.raises(cli_common.UsageError, match="no Dask scheduler answered"):
            cli_common.check_scheduler(f"tcp://127.0.0.1:{chatty.getsockname()[1]}", timeout=1.0)


@pytest.mark.parametrize("argv,flag", [
    (["stability", "--timeout", "nan"], "--timeout"),
    (["stability", "--rel-tol", "1"], "--rel-tol"),
    (["cost", "--study", "dt", "--timeout", "0"], "--timeout"),
    (["hard-cases", "--timeout", "-1"], "--timeout"),
    (["hard-cases", "--engines", "yade,yade"], "--engines"),
    (["compare", "collisions", "--timeout", "inf"], "--timeout"),
    (["compare", "contact-law", "--mpi-ranks", "0"], "--mpi-ranks"),
    (["compare", "collisions", "--baseline-tolerance", "nan"], "--baseline-tolerance"),
    (["run", "x.toml", "--tolerance", "nan"], "--tolerance"),
    (["run", "x.toml", "--threads", "0"], "--threads"),
    (["report", "--bogus"], "--bogus"),
    (["engines", "--bogus"], "--bogus"),
])
def test_every_command_refuses_bad_values_in_one_line_naming_the_flag(capsys, tmp_path, argv, flag):
    line = _refused(capsys, argv)
    assert flag in line, line


def test_every_engine_running_command_has_the_same_timeout_flag():
    """--timeout on every command that runs an engine: > 0 and finite, default the engine's own for the scene
    (stability bounds its probes at 60 s and says why)."""
    parsers = dict(all_parsers())
    for path in ("run", "collide", "drag", "compare collisions", "compare contact-law", "hard-cases", "cost",
                 "stability"):
        parser = parsers[tuple(path.split())]
        (action,) = [a for a in parser._actions if "--timeout" in a.option_strings]
        assert action.type is cli_common.seconds and action.dest == "timeout", path
        assert action.default == (60.0 if path == "stability" else None), path
        text = " ".join(parser.format_help().split())
        assert ("default: 60 s" if path == "stability" else "default: the engine's own for the scene") in text, path


def test_every_argparse_error_is_one_line_for_every_command(capsys):
    required = {("run",): ["x.toml"], ("cost",): ["--study", "dt"], ("store", "add"): ["x"], ("store", "verify"): ["--rerun", "x"],
                ("certify",): ["--engine", "reference"]}
    for path, _ in leaf_commands():
        line = _refused(capsys, [*path, *required.get(path, []), "--no-such-flag"])
        assert "--no-such-flag" in line, path


def _option_help(path: str, flag: str) -> str:
    """The flattened help paragraph of ``flag`` in ``dragbench path --help`` (up to the next option's line)."""
    parser = dict(all_parsers())[tuple(path.split())]
    lines = parser.format_help().splitlines()
    start = next(i for i, line in enumerate(lines) if line.startswith(f"  {flag} ") or line == f"  {flag}")
    end = next((i for i in range(start + 1, len(lines)) if lines[i].startswith("  -") or not lines[i].strip()),
               len(lines))
    return " ".join(" ".join(lines[start:end]).split())


def test_a_default_the_help_already_states_is_not_repeated():
    """stability --timeout said "default: 60 s" and the formatter added "(default: 60.0)" after it."""
    said = _option_help("stability", "--timeout")
    assert said.count("default") == 1 and "default: 60 s" in said, said


def test_the_baseline_tolerance_default_is_a_number_not_a_symbol():
    from validation.compare.baseline import DEFAULT_TOLERANCE

    for path in ("compare collisions", "compare contact-law"):
        said = _option_help(path, "--baseline-tolerance")
        assert f"(none: {DEFAULT_TOLERANCE:g})" in said and "DEFAULT_TOLERANCE" not in said, said


def test_run_help_describes_the_scene_format_not_the_source():
    parser = dict(all_parsers())[("run",)]
    text = " ".join(parser.format_help().split())
    assert "docs/guide/scene-files.md" in text and ".py" not in text
