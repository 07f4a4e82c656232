"""Measured numbers from the benches' JSON, at build time, and a check that no page quotes one
without its source (a Sphinx extension; the detector and the resolver are pure functions, which
tests/test_doc_numbers.py also runs on README.md).

Markup
------
``{bench}`FILE:PATH[:FORMAT]```
    The value at PATH in ``bench/FILE`` (a JSON file a bench wrote; the folder is the config
    value ``bench_numbers_dir``, relative to ``conf.py``'s folder; by default ``bench`` beside
    ``docs``), rendered when the site is built; the page is read again when the file changes.
    The unit stays outside the role: ``{bench}`pareto.json:seconds:.1f` s``. The text splits
    at the colons outside brackets.

    PATH is keys joined by dots (``lockstep.composed.cpu_us_per_sample``; a key may hold any
    character but ``.``, ``[``, ``]``, ``(`` and ``)``, and a ``*`` in it matches any keys:
    ``after_*``), and in brackets: ``[N]`` a list's element (``[-1]`` the last), ``["KEY"]``
    any key (``profile.plant["dds.shm"]``), ``[*]`` every element of a list or value of an
    object, ``[FIELD=VALUE]`` the elements of a list whose FIELD equals VALUE, or the object
    itself if its FIELD does (VALUE a JSON literal such as ``1``, ``true``, ``"x"``, else the
    text as it stands, where a ``*`` matches anything: ``runs[label=composed, c]``,
    ``runs[label=composed*][round=2]``). A path that selects several values needs one reducer
    around it: ``min``, ``max``, ``mean``, ``median``, ``sum``, ``count`` (of any values), or
    ``range``, which renders ``MIN-MAX`` (one number when both ends format alike):
    ``{bench}`link_realtime.json:range(runs[*].cpu_us_per_sample)` us``. A reducer around a path
    that ends at a list reduces its elements (``max(band_hz)``). Two such values, or one and a
    number, may be divided or multiplied (`` / ``, `` * ``, between spaces): a share
    (``floor.over_1ms / floor.samples``) or another unit (``plant_loop_latency_us.p99 / 1000``
    for ms); a range is scaled end by end.

    FORMAT is a Python format spec (``.1f``, ``.0f``, ``d``, ``.3g``), with two additions: a
    spec ending in ``%`` renders the value times 100 without the sign (the page writes the
    ``%``: ``{bench}`realtime.json:realtime[1].run.late_1ms:.2%` %``), and ``_`` groups the
    thousands with a no-break space, as the pages write ``1 034``. Without FORMAT the value is
    rendered as the JSON has it (a number string such as ``"560.0"`` is read as a number when a
    FORMAT is given). An unknown file, key or index, a selection of nothing, several values
    without a reducer, or a FORMAT that does not apply is an error of the build, which names the
    page, the line and the role.

``{constant}`TEXT```
    A number that is not measured, rendered as TEXT: a design constant or setting (the 1 ms
    period, 1 kHz, the watchdog's 20 samples, a 250 ms timeout), a goal or a budget, a value of
    the paper (its tables, its measured HiL figures), or a value the model computes from them
    (``scripts/paper_table``, the identification's truth). (Not ``{const}``: the Python domain,
    Sphinx's default, has a role of that name; the check reads its text as prose.) In Markdown
    that Sphinx does not render (README.md, which GitHub shows a role in as text), the same is
    an HTML comment right before the number, invisible on both: ``every <!--constant-->1 ms``.

A fenced ``{record}`` directive, its argument starting with a date::

    ```{record} 2026-12-19, bench/RESULTS.md "Soak"
    text with numbers measured in that sitting
    ```

    A dated record: numbers measured once, in a sitting of which no bench kept a JSON file (or
    whose JSON a later run replaced). It renders as a box titled with its argument, so a reader
    sees the date; the check leaves its content alone. Without a date it is an error.

The check (``source-read``, on every page as written)
-----------------------------------------------------
A *measured number* is a numeric expression followed by a unit. A number is digits with an
optional sign (``-``, ``+``, ``+-``, ``±``), decimals, and thousands in groups of three after a
space (``1 034``, also a no-break or thin space); it does not start inside a word or right after
``.``, ``:``, ``/`` or ``_`` (``p99``, ``A_L1``, ``x86_64``, ``22:45``, ``1/2.25``), and a date
(``2026-12-22``) is none. An expression is numbers joined by ``-``, an en dash, ``/``, ``..``,
``+``, ``,`` or the words ``to``, ``and``, ``or``, ``against`` (``80-118 us``, ``499 / 696 us``,
``between 7.1 and 15 us``), with a space or a line break between them and before the unit. The
units (:data:`UNITS`): ``ns``, ``us``, ``µs``, ``ms``, ``s``, ``sec``, ``seconds``, ``min``,
``minutes``, ``hours``; ``Hz``, ``kHz``, ``MHz``; ``%``, ``pp``, ``per cent``; ``KiB``, ``MiB``,
``GiB``, ``kB``, ``MB``, ``GB``; ``samples``, ``ticks``, ``messages`` (optionally ``k`` or ``M``
before them) and those per second (``samples/s``); and a factor, ``x`` right after the number
(``2.46x``) or ``x real time``. Physical units (N, mm, m/s^2) are not in the list: they are
the paper's and the design's quantities.

A measured number is reported (a warning naming the page, the line and the text: the build fails
under ``-W``) when its expression has a digit outside a role and does not follow
``<!--constant-->``. Where the check does not look: fenced code blocks and the directives that
hold no Markdown prose (:data:`CODE_DIRECTIVES`; other directives' content is checked, their
option lines not), ``{record}`` blocks, code spans, math (``$...$``, ``$$`` blocks), the roles
of code and math (:data:`CODE_ROLES`), HTML comments and the blocks generated from the graph
specification between ``<!-- spec:NAME -->`` and ``<!-- /spec:NAME -->`` (the code's own values,
checked by tests/test_wiring.py), MyST comment lines (``% ...``), link targets and URLs, and the
targets of cross-references (their titles are prose). A line inside a paragraph that starts with
``%`` (a unit wrapped to the line's start) is reported too: MyST takes it for a comment and
drops it. The handler runs before the other ``source-read`` handlers (priority 400), so text
that one of them generates (the command-line reference from the parsers) is the code's, not a
page's quote. A number whose unit is only in a table's header is not seen: write the unit in the
cell.
"""

from __future__ import annotations

import json
import re
import statistics
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from fnmatch import fnmatchcase
from functools import cache
from pathlib import Path
from typing import Any

from docutils import nodes  # type: ignore[import-untyped]
from number_check import Finding, unsourced
from sphinx.application import Sphinx
from sphinx.config import Config
from sphinx.util import logging
from sphinx.util.docutils import SphinxDirective, SphinxRole

__all__ = [
    "BenchError",
    "Finding",
    "evaluate",
    "lookup",
    "render",
    "unsourced",
]

# -- the resolver ---------------------------------------------------------------------------


class BenchError(ValueError):
    """A {bench} role that names no value: the message says what is missing."""


#: The reducers a PATH may be wrapped in (``range`` renders its ends: :func:`render`).
REDUCERS: dict[str, Callable[[list[float]], float]] = {
    "min": min,
    "max": max,
    "mean": statistics.fmean,
    "median": statistics.median,
    "sum": sum,
    "count": len,  # of any values, numbers or not
}
_REDUCER = re.compile(r"^(\w+)\((.*)\)$", re.S)
_BARE_KEY = re.compile(r"[^.\[\]()]+")
_NUMBER = re.compile(r"^[+-]?\d+(?:\.\d+)?(?:[eE][+-]?\d+)?$")
_NBSP = "\u00a0"


@dataclass(frozen=True)
class _Step:
    kind: str  # "key", "index", "all", "where"
    key: str = ""
    index: int = 0
    value: Any = None


def _parse_path(path: str) -> list[_Step]:
    steps: list[_Step] = []
    i = 0
    while i < len(path):
        char = path[i]
        if char == ".":
            i += 1
            continue
        if char == "[":
            end = _closing(path, i, "]")
            steps.append(_bracket_step(path[i + 1 : end].strip()))
            i = end + 1
            continue
        match = _BARE_KEY.match(path, i)
        if match is None:
            raise BenchError(f"cannot read the path at {path[i:]!r}")
        steps.append(_Step("key", key=match.group().strip()))
        i = match.end()
    if not steps:
        raise BenchError("an empty path")
    return steps


def _scan(text: str) -> Iterator[tuple[int, str, int]]:
    """Each character of TEXT outside a quoted key (``["..."]``, ``['...']``) with the depth of
    brackets around it (a closing bracket at the depth of its opening one)."""
    quote, depth = "", 0
    for i, char in enumerate(text):
        if quote:
            quote = "" if char == quote else quote
            continue
        if char in "\"'" and text[i - 1 : i] == "[":
            quote = char
            continue
        if char in "])":
            depth -= 1
        yield i, char, depth
        if char in "[(":
            depth += 1


def _closing(text: str, start: int, bracket: str) -> int:
    """Where the bracket opened at START closes."""
    for i, char, depth in _scan(text[start:]):
        if char in "])" and depth == 0:
            if char == bracket:
                return start + i
            break
    raise BenchError(f"no {bracket!r} to close {text[start:]!r}")


def _bracket_step(inner: str) -> _Step:
    if inner == "*":
        return _Step("all")
    if re.fullmatch(r"-?\d+", inner):
        return _Step("index", index=int(inner))
    if len(inner) >= 2 and inner[0] == inner[-1] and inner[0] in "\"'":
        return _Step("key", key=inner[1:-1])
    field, sep, literal = inner.partition("=")
    if not sep or not field.strip():
        raise BenchError(f"[{inner}] is neither an index, [*], a quoted key nor FIELD=VALUE")
    return _Step("where", key=field.strip(), value=_literal(literal.strip()))


def _literal(text: str) -> Any:
    try:
        return json.loads(text)
    except ValueError:
        return text


def _describe(value: Any) -> str:
    if isinstance(value, dict):
        keys = ", ".join(list(value)[:12])
        return f"an object with keys {keys}{', ...' if len(value) > 12 else ''}"
    if isinstance(value, list):
        return f"a list of {len(value)}"
    return f"the value {value!r}"


def _matches(item: Any, step: _Step) -> bool:
    if not isinstance(item, dict) or step.key not in item:
        return False
    if isinstance(step.value, str) and "*" in step.value:
        return fnmatchcase(str(item[step.key]), step.value)
    return bool(item[step.key] == step.value)


def _apply(step: _Step, value: Any, where: str) -> list[Any]:
    """The values STEP leads to from VALUE (a list: a fan-out may give several, or none)."""
    where = where or "the file"
    if step.kind == "key":
        if isinstance(value, dict) and "*" in step.key:
            return [item for key, item in value.items() if fnmatchcase(key, step.key)]
        if not isinstance(value, dict) or step.key not in value:
            raise BenchError(f"no key {step.key!r} in {where} ({_describe(value)})")
        return [value[step.key]]
    if step.kind == "where":
        items = value if isinstance(value, list) else [value]
        return [item for item in items if _matches(item, step)]
    if step.kind == "all" and isinstance(value, dict):
        return list(value.values())
    if not isinstance(value, list):
        raise BenchError(f"{where} is not a list ({_describe(value)})")
    if step.kind == "all":
        return list(value)
    if not -len(value) <= step.index < len(value):
        raise BenchError(f"no element [{step.index}] in {where} (a list of {len(value)})")
    return [value[step.index]]


def _operator(expression: str) -> int:
    """Where the last `` / `` or `` * `` outside brackets and quoted keys is (-1: none)."""
    found = -1
    for i, char, depth in _scan(expression):
        if char in "/*" and depth == 0 and expression[i - 1 : i + 2] in (" / ", " * "):
            found = i
    return found


def evaluate(data: Any, expression: str) -> Any:
    """The value EXPRESSION names in DATA (parsed JSON): a PATH's JSON value, a reducer's
    float (for ``range`` a ``(low, high)`` pair), or such a value divided by or multiplied
    with another (`` / `` and `` * `` between spaces; a number or an expression)."""
    expression = expression.strip()
    split = _operator(expression)
    if split >= 0:
        return _arithmetic(data, expression[:split], expression[split], expression[split + 1 :])
    if _NUMBER.match(expression):
        return float(expression)
    reducer = ""
    match = _REDUCER.match(expression)
    if match and match.group(1) in (*REDUCERS, "range"):
        reducer, expression = match.group(1), match.group(2)
    elif match:
        known = ", ".join((*REDUCERS, "range"))
        raise BenchError(f"unknown reducer {match.group(1)!r} (known: {known})")
    values, fanned = _select(data, expression)
    if not reducer:
        if len(values) > 1:
            raise BenchError(f"{expression!r} selects {len(values)} values: add a reducer")
        return values[0]
    if not fanned and isinstance(values[0], list):
        values = values[0]
    if reducer == "count":
        return len(values)
    numbers = [_number(value, expression) for value in values]
    if reducer == "range":
        return (min(numbers), max(numbers))
    return REDUCERS[reducer](numbers)


def _select(data: Any, path: str) -> tuple[list[Any], bool]:
    """The values PATH selects in DATA, and whether it fans out (``*``, ``[FIELD=VALUE]``)."""
    values, fanned, where = [data], False, ""
    for step in _parse_path(path):
        values = [out for value in values for out in _apply(step, value, where)]
        fanned = fanned or step.kind in ("all", "where") or "*" in step.key
        where += f".{step.key}" if step.kind == "key" else "[...]"
        if not values:
            raise BenchError(f"{path.strip()!r} selects nothing (at {where.lstrip('.')})")
    return values, fanned


def _arithmetic(data: Any, left_text: str, operator: str, right_text: str) -> Any:
    left = evaluate(data, left_text)
    right = _number(evaluate(data, right_text), right_text.strip())
    if operator == "/" and right == 0:
        raise BenchError(f"{right_text.strip()!r} is 0: cannot divide by it")

    def scale(value: Any) -> float:
        number = _number(value, left_text.strip())
        return number / right if operator == "/" else number * right

    return tuple(scale(end) for end in left) if isinstance(left, tuple) else scale(left)


def _number(value: Any, expression: str) -> float:
    """VALUE as a number (an int stays one; a number string such as ``"560.0"`` is read)."""
    if isinstance(value, int | float) and not isinstance(value, bool):
        return value
    if isinstance(value, str) and _NUMBER.match(value.strip()):
        return float(value)
    raise BenchError(f"{expression.strip()!r}: {_describe(value)} is not a number")


def _format_one(value: Any, spec: str) -> str:
    if not spec:
        return value if isinstance(value, str) else json.dumps(value)
    if isinstance(value, str):
        value = _number(value, value)
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise BenchError(f"format {spec!r} does not apply to {_describe(value)}")
    if isinstance(value, int) and spec[-1:] in ("e", "E", "f", "F", "g", "G", "%"):
        value = float(value)
    elif isinstance(value, float) and value.is_integer() and spec[-1:] in ("d", "n"):
        value = int(value)
    try:
        text = format(value, spec)
    except ValueError as err:
        raise BenchError(f"format {spec!r}: {err}") from None
    if spec.endswith("%"):
        text = text[:-1]
    return text.replace("_", _NBSP) if "_" in spec else text


def render(value: Any, spec: str = "") -> str:
    """VALUE (from :func:`evaluate`) as the page shows it, formatted by SPEC."""
    if isinstance(value, tuple):
        low, high = (_format_one(end, spec or "g") for end in value)
        return low if low == high else f"{low}-{high}"
    if isinstance(value, dict | list):
        raise BenchError(f"{_describe(value)} is not one value: name a key, an index or a reducer")
    return _format_one(value, spec)


def _split_role(text: str) -> list[str]:
    """FILE, PATH and FORMAT of a role's text (split at the colons outside brackets)."""
    cuts = [i for i, char, depth in _scan(text) if char == ":" and depth == 0]
    return [text[i + 1 : j].strip() for i, j in zip([-1, *cuts], [*cuts, len(text)], strict=True)]


@cache
def _load(path: Path, mtime_ns: int) -> Any:
    with path.open(encoding="utf-8") as stream:
        return json.load(stream)


def lookup(bench_dir: Path, text: str) -> tuple[str, Path]:
    """A role's text ``FILE:PATH[:FORMAT]`` rendered from the JSON file in BENCH_DIR, and that
    file's path; :class:`BenchError` when it names no value."""
    parts = _split_role(text)
    if len(parts) not in (2, 3) or not all(parts[:2]):
        raise BenchError("expected FILE:PATH or FILE:PATH:FORMAT")
    name, expression, spec = parts[0], parts[1], parts[2] if len(parts) == 3 else ""
    path = bench_dir / name
    if Path(name).name != name or not name.endswith(".json"):
        raise BenchError(f"{name!r} is not the name of a JSON file in {bench_dir}")
    if not path.is_file():
        raise BenchError(f"no file {name} in {bench_dir}")
    try:
        data = _load(path, path.stat().st_mtime_ns)
    except ValueError as err:
        raise BenchError(f"{name} is not JSON: {err}") from None
    try:
        return render(evaluate(data, expression), spec), path
    except BenchError as err:
        raise BenchError(f"{name}: {err}") from None


# -- the detector ---------------------------------------------------------------------------


# -- Sphinx ---------------------------------------------------------------------------------

_logger = logging.getLogger(__name__)


def _bench_dir(config: Config, confdir: Path) -> Path:
    configured = str(config.bench_numbers_dir or "")
    return confdir / configured if configured else confdir.parent / "bench"  # relative: to conf.py


class BenchRole(SphinxRole):
    """``{bench}`FILE:PATH[:FORMAT]```: the value, rendered from bench/FILE."""

    def run(self) -> tuple[list[nodes.Node], list[nodes.system_message]]:
        directory = _bench_dir(self.config, Path(self.env.app.confdir))
        try:
            value, path = lookup(directory, self.text)
        except BenchError as err:
            message = self.inliner.reporter.error(
                f"{{bench}}`{self.text}`: {err}", line=self.lineno
            )
            return [self.inliner.problematic(self.rawtext, self.rawtext, message)], [message]
        self.env.note_dependency(str(path))
        return [nodes.inline(self.rawtext, value, classes=["bench-number"])], []


class ConstantRole(SphinxRole):
    """``{constant}`TEXT```: a number that is not measured, as it is written."""

    def run(self) -> tuple[list[nodes.Node], list[nodes.system_message]]:
        return [nodes.inline(self.rawtext, self.text, classes=["constant-number"])], []


class RecordDirective(SphinxDirective):
    """A ``{record}`` block: the numbers of a dated sitting, under a title with the date."""

    required_arguments = 1
    final_argument_whitespace = True
    has_content = True

    def run(self) -> list[nodes.Node]:
        argument = self.arguments[0]
        if not re.match(r"\d{4}-\d{2}-\d{2}\b", argument):
            raise self.error(f"a record starts with its date (YYYY-MM-DD), not {argument!r}")
        title = f"Record of {argument}: measured then, not re-read from bench/*.json"
        record = nodes.admonition(classes=["bench-record"])
        texts, messages = self.parse_inline(title, lineno=self.lineno)
        record += nodes.title(title, "", *texts)
        record += self.parse_content_to_nodes()
        return [record, *messages]


def _check(app: Sphinx, docname: str, source: list[str]) -> None:
    for finding in unsourced(source[0]):
        _logger.warning(
            "%s: %r (a {bench} role; {constant} for a number that is not measured; a dated "
            "{record} for one of a past sitting)",
            finding.problem,
            finding.text,
            location=(docname, finding.line),
            type="bench_numbers",
            subtype="unsourced",
        )


def setup(app: Sphinx) -> dict[str, Any]:
    app.add_config_value("bench_numbers_dir", "", "env", types=[str])
    app.add_role("bench", BenchRole())
    app.add_role("constant", ConstantRole())
    app.add_directive("record", RecordDirective)
    # before the other handlers: the text they generate (the command-line reference) is not
    # a page's quote
    app.connect("source-read", _check, priority=400)
    return {"version": "1", "parallel_read_safe": True, "parallel_write_safe": True}
