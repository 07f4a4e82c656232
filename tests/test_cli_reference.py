"""The command-line reference (tools/cli_reference.py, the page docs/reference/cli at every
docs build): every scripts/ command has its section, and every option and positional of every
parser (sub-commands included) is in it; the parsers it reads are the ones the commands use."""

from __future__ import annotations

import argparse
import contextlib
import importlib
import importlib.util
import io
import re
from pathlib import Path
from typing import Any

import pytest
from pathload import load

ROOT = Path(__file__).resolve().parents[1]


cli = load(ROOT / "tools" / "cli_reference.py")
COMMANDS = cli.commands()
PYTHON = [c for c in COMMANDS if c.module is not None]


@pytest.fixture(scope="module")
def page() -> str:
    return str(cli.render())


def _section(page: str, invocation: str) -> str:
    """The section of ``invocation``, its sub-commands' included, up to the next of its level."""
    found = re.search(rf"^(#+) `{re.escape(invocation)}`\n", page, re.M)
    assert found, f"no section {invocation}"
    rest = page[found.end() :]
    end = re.search(rf"^#{{1,{len(found.group(1))}}} ", rest, re.M)
    return rest[: end.start()] if end else rest


def test_every_script_has_a_section(page: str) -> None:
    scripts = sorted(p.name for p in (ROOT / "scripts").iterdir() if p.is_file())
    assert scripts, "no scripts/"
    missing = [name for name in scripts if f"## `scripts/{name}`\n" not in page]
    assert missing == []


def test_bash_scripts_are_described_by_their_header() -> None:
    bash = [c for c in COMMANDS if c.module is None]
    assert {c.invocation for c in bash} >= {f"scripts/{n}" for n in ("setup", "test", "lint")}
    assert all(c.header for c in bash), [c.invocation for c in bash if not c.header]


@pytest.mark.parametrize("cmd", PYTHON, ids=lambda c: c.invocation)
def test_every_argument_is_in_the_reference(cmd: Any, page: str) -> None:
    section = _section(page, cmd.invocation)
    for ap in cli.walk(cli.parser_of(cmd.module)):
        for action in cli.arguments(ap):
            for name in action.option_strings or [action.dest]:
                assert re.search(rf"(^- `|, ){re.escape(name)}[ `,]", section, re.M), name
        for name, _help, _sub in cli.subcommands(ap):
            assert f" {name}`\n" in section, name


def test_the_subcommands_are_rendered(page: str) -> None:
    for sub in ("evaluate", "optimize", "free", "pareto"):
        assert f"### `scripts/design_controller {sub}`\n" in page
    for sub in ("actuator", "spring"):
        assert f"### `scripts/identify {sub}`\n" in page


@pytest.mark.parametrize(
    "cmd", [c for c in PYTHON if c.module.startswith("hil_tools.")], ids=lambda c: c.invocation
)
def test_the_reference_reads_the_parser_main_uses(cmd: Any) -> None:
    """``main(["--help"])`` prints what ``parser()`` says (the refactor kept behaviour)."""
    module = importlib.import_module(cmd.module)
    ap = module.parser()
    assert isinstance(ap, argparse.ArgumentParser)
    out = io.StringIO()
    with contextlib.redirect_stdout(out), pytest.raises(SystemExit) as stop:
        module.main(["--help"])
    assert stop.value.code == 0
    assert out.getvalue() == ap.format_help()


def test_a_parser_built_inside_main_is_taken_unparsed() -> None:
    """scripts/paper_table's module has no ``parser()``: its ``main`` builds one and is
    stopped at ``parse_args`` (it prints nothing, runs nothing)."""
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        ap = cli.parser_of("airspring_graph.paper")
    assert "--mode" in ap.format_help()
    assert out.getvalue() == ""
