"""The command-line reference (docs/reference/cli.md) from the commands' own argparse parsers.

Every file in ``scripts/`` is a command. One that ends in ``exec python -m MODULE "$@"`` is
rendered from ``MODULE.parser()`` (the parser its ``main`` uses; a module without one, such as
``airspring_graph.paper``, from the parser its ``main`` builds, taken at ``parse_args``): its
usage, description, arguments and sub-commands. A bash-only script is rendered from its header
comment. ``MODULES`` adds the Python command lines that no script fronts.

docs/conf.py puts :func:`render` in the place of docs/reference/cli.md's text whenever the site
is built, so the page cannot go stale; tests/test_cli_reference.py checks that every script
and every option is in it. Usage (in the environment of env.sh):
``python tools/cli_reference.py`` prints the page.
"""

from __future__ import annotations

import argparse
import copy
import importlib
import re
import sys
import tomllib
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import NoReturn
from unittest import mock

ROOT = Path(__file__).resolve().parents[1]
SCRIPTS = ROOT / "scripts"
#: the wrapping width of the usage lines
WIDTH = 96
#: Python command lines no scripts/ file fronts: (module, how it is run)
MODULES = (
    ("hil_tools.run.live", "python -m hil_tools.run.live"),
    ("hil_tools.cli.fault_proxy", "python -m hil_tools.cli.fault_proxy"),
    ("hil_tools.machine.loadgen", "python bench/loadgen.py"),
)
_EXEC = re.compile(r'^exec python -m ([\w.]+) "\$@"$', re.M)
_ROLE = re.compile(r":[\w:]+:`~?([^`]+)`")
_CODE = re.compile(r"(``.+?``|`[^`]+`)")
#: what a reader types, set as code in plain text (docutils' smart quotes would make an option's
#: ``--`` a dash, and ``''`` curly quotes)
_TYPED = re.compile(r"((?<![\w`])--?[A-Za-z][\w-]*|'')")
#: Markdown's special characters in plain text (an underscore only at a word's edge)
_SPECIAL = re.compile(r"([\\*<>$\[\]]|(?<!\w)_|_(?!\w))")
_INTRO = """\
# Command-line reference

Every command of `scripts/`, generated from the commands' own parsers by
`tools/cli_reference.py` when this site is built (`scripts/NAME --help` says the same).
"""


@dataclass(frozen=True)
class Command:
    """One command of the reference."""

    #: how it is run: ``scripts/NAME`` or ``python -m MODULE``
    invocation: str
    #: the Python module it runs (None: a bash script)
    module: str | None
    #: the script's header comment ('' for a module)
    header: str
    #: the script runs scripts/setup first
    setup: bool = False


def header_comment(path: Path) -> str:
    """The comment block after the shebang, without its ``#``."""
    lines = []
    for line in path.read_text(encoding="utf-8").splitlines()[1:]:
        if not line.startswith("#"):
            break
        lines.append(line[2:] if line.startswith("# ") else line[1:])
    return "\n".join(lines).rstrip()


def commands() -> list[Command]:
    """Every file of ``scripts/`` (by name), then ``MODULES``."""
    out = []
    for path in sorted(p for p in SCRIPTS.iterdir() if p.is_file()):
        text = path.read_text(encoding="utf-8")
        found = _EXEC.search(text)
        module = found.group(1) if found else None
        setup = '"$ROOT/scripts/setup"' in text
        out.append(Command(f"scripts/{path.name}", module, header_comment(path), setup))
    return out + [Command(how, module, "") for module, how in MODULES]


class _ParserFoundError(Exception):
    def __init__(self, parser: argparse.ArgumentParser) -> None:
        super().__init__("parser captured")
        self.parser = parser


def _captured(main: Callable[[], object]) -> argparse.ArgumentParser:
    """The parser ``main()`` builds, taken when it parses (``main`` goes no further)."""

    def stop(self: argparse.ArgumentParser, *args: object, **kwargs: object) -> NoReturn:
        raise _ParserFoundError(self)

    with mock.patch.object(argparse.ArgumentParser, "parse_args", stop):
        try:
            main()
        except _ParserFoundError as got:
            return got.parser
    raise RuntimeError(f"{main.__module__}.main() returned without parsing its arguments")


def parser_of(module: str) -> argparse.ArgumentParser:
    """``module.parser()``, or the parser ``module.main()`` builds."""
    mod = importlib.import_module(module)
    make = getattr(mod, "parser", None)
    if callable(make):
        ap = make()
        assert isinstance(ap, argparse.ArgumentParser), f"{module}.parser()"
        return ap
    return _captured(mod.main)


def subcommands(
    ap: argparse.ArgumentParser,
) -> Iterator[tuple[str, str, argparse.ArgumentParser]]:
    """``(name, help, parser)`` of each sub-command of ``ap`` (not recursive)."""
    for action in ap._actions:
        if isinstance(action, argparse._SubParsersAction):
            helps = {a.dest: a.help or "" for a in action._choices_actions}
            for name, sub in action.choices.items():
                yield name, helps.get(name, ""), sub


def walk(ap: argparse.ArgumentParser) -> Iterator[argparse.ArgumentParser]:
    """``ap`` and its sub-commands' parsers, depth first."""
    yield ap
    for _name, _help, sub in subcommands(ap):
        yield from walk(sub)


def arguments(ap: argparse.ArgumentParser) -> list[argparse.Action]:
    """The arguments of ``ap`` the reference lists: all but ``--help`` and sub-commands."""
    skip = (argparse._HelpAction, argparse._SubParsersAction)
    return [a for a in ap._actions if not isinstance(a, skip) and a.help != argparse.SUPPRESS]


def _plain(text: str) -> str:
    """Text outside code as Markdown: options as code, special characters escaped."""
    parts = _TYPED.split(text)
    return "".join(f"`{p}`" if i % 2 else _SPECIAL.sub(r"\\\1", p) for i, p in enumerate(parts))


def _md(text: str) -> str:
    """Plain text (argparse's, with reST's roles and literals) as one line of Markdown."""
    parts = _CODE.split(_ROLE.sub(r"`\1`", " ".join(text.split())))
    return "".join(p if i % 2 else _plain(p) for i, p in enumerate(parts))


def _paragraphs(text: str) -> list[str]:
    return [_md(p) + "\n" for p in re.split(r"\n\s*\n", text.strip()) if p.strip()]


def _value(value: object) -> str:
    """A default as the reader would type it (paths in the repository relative to it)."""
    if isinstance(value, list | tuple):
        return " ".join(_value(v) for v in value)
    text = str(value)
    if text.startswith(str(ROOT) + "/"):
        return text[len(str(ROOT)) + 1 :]
    return text


def _usage(ap: argparse.ArgumentParser, prog: str) -> str:
    fmt = argparse.HelpFormatter(prog, width=WIDTH)
    fmt.add_usage(ap.usage, ap._actions, ap._mutually_exclusive_groups, prefix="")
    return fmt.format_help().strip()


def _name(action: argparse.Action, prog: str) -> str:
    """``--out DIR`` or ``runs`` (the metavar as argparse's usage has it, choices apart)."""
    shown = copy.copy(action)
    if shown.metavar is None:
        shown.metavar = action.dest.upper() if action.option_strings else action.dest
    if not action.option_strings:
        return str(shown.metavar)
    fmt = argparse.HelpFormatter(prog)
    args = "" if action.nargs == 0 else " " + fmt._format_args(shown, str(shown.metavar))
    return ", ".join(action.option_strings) + args


def _notes(action: argparse.Action, helptext: str) -> list[str]:
    """Required, repeatable, choices, the value without a value, the default (unless the
    help says it: some are computed, such as ``run_sweep --jobs``)."""
    notes = ["Required."] if action.required and action.option_strings else []
    if isinstance(action, argparse._AppendAction) and "repeatable" not in helptext.lower():
        notes.append("Repeatable.")
    if action.choices is not None:
        notes.append("One of " + ", ".join(f"`{c}`" for c in action.choices) + ".")
    if action.nargs == "?" and action.const is not None:
        notes.append(f"Given without a value: `{_value(action.const)}`.")
    default = action.default
    said = "default" in helptext.lower()
    if action.nargs != 0 and not said and default not in (None, argparse.SUPPRESS, [], ()):
        notes.append(f"Default: `{_value(default)}`.")
    return notes


def _argument(action: argparse.Action, prog: str) -> str:
    fmt = argparse.HelpFormatter(prog)
    text = _md(fmt._expand_help(action)) if action.help else ""
    if text and not text.endswith((".", "!", "?")):
        text += "."
    body = " ".join(t for t in (text, *_notes(action, text)) if t)
    return f"- `{_name(action, prog)}`" + (f": {body}" if body else "")


def render_parser(ap: argparse.ArgumentParser, prog: str, level: int, about: str = "") -> str:
    """One parser's section (heading ``level``), its sub-commands' sections below it."""
    out = [f"{'#' * level} `{prog}`\n"]
    out += _paragraphs(about or ap.description or "")
    out.append(f"```text\n{_usage(ap, prog)}\n```\n")
    args = arguments(ap)
    if args:
        out.append("\n".join(_argument(a, prog) for a in args) + "\n")
    for name, helptext, sub in subcommands(ap):
        out.append(render_parser(sub, f"{prog} {name}", level + 1, sub.description or helptext))
    return "\n".join(out)


def _entry_points() -> dict[str, str]:
    """Module -> the console entry point pyproject.toml installs for its ``main``."""
    with (ROOT / "pyproject.toml").open("rb") as f:
        scripts = tomllib.load(f)["project"].get("scripts", {})
    return {target.partition(":")[0]: name for name, target in scripts.items()}


def _runs(cmd: Command, entry_points: dict[str, str]) -> str:
    """What a script does before its module, and the module's entry point."""
    steps = ["runs `scripts/setup` (when something changed)"] if cmd.setup else []
    steps += ["sources `env.sh`", f"runs `python -m {cmd.module}`"]
    text = ", ".join(steps[:-1]) + " and then " + steps[-1] if len(steps) > 1 else steps[0]
    if cmd.module in entry_points:
        text += f" (also installed as `{entry_points[cmd.module]}`)"
    return text[0].upper() + text[1:] + "."


def render_command(cmd: Command, entry_points: dict[str, str], level: int = 2) -> str:
    """One command's section: a parser's, or a bash script's header comment."""
    heading = f"{'#' * level} `{cmd.invocation}`\n"
    if cmd.module is None:
        return f"{heading}\nA bash script:\n\n```text\n{cmd.header}\n```\n"
    section = render_parser(parser_of(cmd.module), cmd.invocation, level)
    if not cmd.invocation.startswith("scripts/"):
        return section
    return section.replace(heading, f"{heading}\n{_runs(cmd, entry_points)}\n", 1)


def render() -> str:
    """The whole page (Markdown)."""
    points = _entry_points()
    cmds = commands()
    scripts = [render_command(c, points) for c in cmds if c.invocation.startswith("scripts/")]
    others = [render_command(c, points, 3) for c in cmds if not c.invocation.startswith("scripts/")]
    extra = (
        "## Module command lines\n\nPython command lines that no script fronts (the "
        "orchestrator, the fault campaign, `scripts/rt_check` and the benches start them).\n"
    )
    return "\n".join([_INTRO, *scripts, extra, *others])


if __name__ == "__main__":
    sys.stdout.write(render())
