"""The check that every measured number on a page has a source (docs/_ext/bench_numbers.py's
roles): numbers with a measurement unit in prose that is not a role, a code span, a code block,
a record or a generated table.
"""

from __future__ import annotations

import re
from collections.abc import Iterator, Sequence
from dataclasses import dataclass

#: The units after which a number is a measurement (longest first where one starts another).
UNITS = (
    r"(?:[kM][ \u00a0])?(?:samples|ticks|messages)/s",
    r"(?:[kM][ \u00a0])?(?:samples|ticks|messages)",
    r"x[ \u00a0]real[ \u00a0]time",
    r"per[ \u00a0]cent",
    r"kHz|MHz|Hz",
    r"KiB|MiB|GiB|kB|MB|GB",
    r"ns|us|µs|μs|ms|sec|seconds|s|minutes|min|hours",
    r"%|pp",
)


#: Directives whose content is not Markdown prose: not checked.
CODE_DIRECTIVES = frozenset(
    {"code", "code-block", "sourcecode", "literalinclude", "eval-rst", "eval-md", "toctree",
     "math", "raw", "include", "csv-table", "mermaid", "graphviz", "record", "automodule"}
)  # fmt: skip


_SPACE = r"[ \u00a0\u202f]"


_NUM = rf"(?!\d{{4}}-\d\d-\d\d)(?:\+-|±|[+-])?(?:\d{{1,3}}(?:{_SPACE}\d{{3}})+(?!\d)|\d+)(?:\.\d+)?"


_SOURCED = "\x00"  # stands for a role's rendered number while the text is checked


_TERM = rf"(?:{_NUM}|{_SOURCED})"


_GAP = rf"(?:{_SPACE}|\n[ \t>]*)"  # within a line, or a line break (the pages wrap)


_JOIN = rf"(?:{_GAP}?(?:-|\u2013|/|\.\.|\+|,){_GAP}?|{_GAP}(?:to|and|or|against){_GAP})"


_MEASURED = re.compile(
    rf"(?<![\w.:/_\x00-]){_TERM}(?:{_JOIN}{_TERM})*"
    rf"(?:x(?![\w])|{_GAP}?(?:{'|'.join(UNITS)})(?![\w/]))"
)


_FENCE = re.compile(r"^(?P<indent>\s*)(?P<fence>`{3,}|~{3,})\s*(?P<info>.*)$")


_DIRECTIVE = re.compile(r"^\{(?P<name>[\w:-]+)\}")


_SPEC_OPEN = re.compile(r"^\s*<!--\s*spec:(?P<name>[\w-]+)\s*-->")


_OPTION = re.compile(r"^\s*:[\w-]+:")


_ROLE = re.compile(r"\{(?P<name>[\w:-]+)\}(?P<ticks>`+)(?P<body>.*?)(?P=ticks)", re.S)


_CODE = re.compile(r"(?<!`)(?P<ticks>`+)(?!`)(?P<body>.*?)(?<!`)(?P=ticks)(?!`)", re.S)


_INLINE_MASKS = (
    re.compile(r"<!--.*?-->", re.S),
    re.compile(r"\$[^$\s][^$]*?\$"),
    re.compile(r"\]\([^)]*\)"),
    re.compile(r"<?https?://[^\s>)]+>?"),
)


SOURCE_ROLES = frozenset({"bench", "constant"})


#: Roles whose text is code or math (not checked); any other role's visible text is checked
#: (``{const}`250 ms``` is the Python domain's role, not a declared constant).
CODE_ROLES = frozenset(
    {"math", "eq", "code", "file", "samp", "command", "kbd", "literal", "envvar", "option",
     "program", "mod", "func", "class", "meth", "attr", "obj", "data", "exc", "any"}
)  # fmt: skip


#: The {constant} of Markdown that Sphinx does not render (README.md on GitHub, which shows a
#: role as text): an HTML comment right before the number, invisible in both.
_CONSTANT_COMMENT = re.compile(r"<!--\s*constant\s*-->")


_CONSTANT_MARK = "\x01"


@dataclass(frozen=True)
class Finding:
    """A measured number without a source (or a wrapped line MyST would drop): its line
    (1-based), its text and what is wrong."""

    line: int
    text: str
    problem: str = "a measured number without a source"

    def __str__(self) -> str:
        return f"line {self.line}: {self.problem}: {self.text!r}"


def _blank(match: re.Match[str], keep: str = " ") -> str:
    """KEEP in place of the match, with the match's line breaks (so lines keep their numbers)."""
    return keep + "\n" * match.group().count("\n")


def _prose_lines(lines: Sequence[str]) -> Iterator[str]:
    """Each line of the page, blank where the check does not look (code, directives' options,
    records, comments, math, generated blocks)."""
    fences: list[tuple[str, bool]] = []  # (closing fence, content is prose)
    closing = ""  # the end of a skipped block that is not a fence
    for line in lines:
        if closing:
            if re.match(closing, line):
                closing = ""
            yield ""
            continue
        fence = _FENCE.match(line)
        if fence and fence["fence"][0] == "`" and "`" in fence["info"]:
            fence = None  # not a fence (CommonMark): a backtick fence's info has no backtick
        if fences and fence and not fence["info"] and _closes(fence["fence"], fences[-1][0]):
            fences.pop()
            yield ""
            continue
        if fences and not fences[-1][1]:
            yield ""
            continue
        if fence:
            directive = _DIRECTIVE.match(fence["info"])
            prose = directive is not None and directive["name"] not in CODE_DIRECTIVES
            fences.append((fence["fence"], prose))
            yield ""
            continue
        spec = _SPEC_OPEN.match(line)
        if spec:
            closing = rf"^\s*<!--\s*/spec:{re.escape(spec['name'])}\s*-->"
        elif line.strip() == "$$":
            closing = r"^\s*\$\$\s*$"
        elif re.match(r"^\s*<!--", line) and "-->" not in line:
            closing = r".*-->"
        if closing or re.match(r"^\s*%", line) or (fences and _OPTION.match(line)):
            yield ""
            continue
        yield line


def _closes(fence: str, opening: str) -> bool:
    return fence[0] == opening[0] and len(fence) >= len(opening)


def _mask_inline(text: str) -> str:
    """TEXT with the roles of a source as one placeholder each, other roles, code spans,
    comments, math, link targets and URLs blanked."""

    def role(match: re.Match[str]) -> str:
        name = match["name"].rpartition(":")[2]
        if name in SOURCE_ROLES:
            return _blank(match, _SOURCED)
        if name in CODE_ROLES:
            return _blank(match)
        # the text a reader sees (a cross-reference's title, not its target) is prose
        return " " + re.sub(r"\s*<[^<>]*>\s*$", "", match["body"]) + " "

    text = _ROLE.sub(role, text)
    text = _CODE.sub(_blank, text)
    text = _CONSTANT_COMMENT.sub(_CONSTANT_MARK, text)
    for pattern in _INLINE_MASKS:
        text = pattern.sub(_blank, text)
    return text


def unsourced(markdown: str) -> list[Finding]:
    """The measured numbers of a Markdown page (MyST or GitHub's) that come from no role, in the
    order of the page (the rules: this module's docstring)."""
    raw = markdown.splitlines()
    lines = list(_prose_lines(raw))
    # a line of a paragraph that starts with % (a unit wrapped to the line's start) is a MyST
    # comment: the line would vanish from the page
    findings = [
        Finding(i + 1, raw[i].strip(), "a line starting with % inside a paragraph (MyST drops it)")
        for i in range(1, len(raw))
        if re.match(r"^\s*%", raw[i]) and lines[i - 1].strip()
    ]
    first = 0
    while first < len(lines):  # a paragraph, table or list at a time: a code span may wrap
        if not lines[first].strip():
            first += 1
            continue
        end = first
        while end < len(lines) and lines[end].strip():
            end += 1
        text = _mask_inline("\n".join(lines[first:end]))
        for match in _MEASURED.finditer(text):
            declared = text[match.start() - 1 : match.start()] == _CONSTANT_MARK
            if re.search(r"\d", match.group()) and not declared:
                line = first + 1 + text.count("\n", 0, match.start())
                quoted = " ".join(match.group().replace(_SOURCED, "{bench}").split())
                findings.append(Finding(line, quoted))
        first = end
    return sorted(findings, key=lambda finding: finding.line)
