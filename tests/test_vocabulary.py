"""One vocabulary (issue 37): clock mode, wiring, rig backend, rig server and controller kind
are each an enum defined once (``hil_runtime.vocabulary``); the code names them by member,
never by a bare word; the parameter tables, the emulator's options and the C rig server's
options take exactly the enums' words."""

from __future__ import annotations

import ast
import re
import subprocess
import sys
from pathlib import Path

from hil_runtime import params as rparams
from hil_runtime import vocabulary
from hil_runtime.vocabulary import ClockMode, ControllerKind, RigBackend, RigServer, Wiring
from test_rig_bridge import params as bparams

ROOT = Path(__file__).resolve().parents[1]
ENUMS = (ClockMode, Wiring, RigBackend, RigServer)
WORDS = {m.value for e in ENUMS for m in e}
#: the code the rule covers: the toolkit's packages, its tools and its benchmarks
SOURCES = [
    *ROOT.glob("hil_tools/**/*.py"),
    *ROOT.glob("ros_ws/src/*/*/**/*.py"),
    *ROOT.glob("bench/*.py"),
    *ROOT.glob("tools/*.py"),
]


def bare_words(tree: ast.AST) -> list[tuple[int, str]]:
    """Where a vocabulary word is compared (``==``, ``!=``, ``in``) or offered as a literal
    ``choices``: ``(line, word)``."""
    out: list[tuple[int, str]] = []
    for node in ast.walk(tree):
        consts: list[ast.expr] = []
        if isinstance(node, ast.Compare):
            consts = [node.left, *node.comparators]
        elif isinstance(node, ast.keyword) and node.arg == "choices":
            consts = list(getattr(node.value, "elts", []))
        for c in consts:
            elts = getattr(c, "elts", [c])
            for e in elts:
                if isinstance(e, ast.Constant) and e.value in WORDS:
                    out.append((getattr(e, "lineno", 0), e.value))
    return out


def test_no_vocabulary_word_is_compared_or_offered_bare() -> None:
    found = []
    for path in SOURCES:
        if path.name == "vocabulary.py" or "/install/" in str(path) or "/build/" in str(path):
            continue
        for line, word in bare_words(ast.parse(path.read_text(encoding="utf-8"))):
            found.append(f"{path.relative_to(ROOT)}:{line}: {word!r}")
    assert not found, "name the enum's member instead:\n" + "\n".join(found)


def test_the_rule_finds_a_bare_word() -> None:
    src = 'if mode == "realtime":\n    pass\nap.add_argument("--rig", choices=("virtual", "udp"))\n'
    assert bare_words(ast.parse(src)) == [(1, "realtime"), (3, "virtual"), (3, "udp")]


def test_the_tables_take_the_enums_words() -> None:
    assert rparams.SIM_CLOCK["clock_mode"].choices == vocabulary.values(ClockMode)
    assert bparams.BRIDGE["rig_backend"].choices == vocabulary.values(RigBackend)
    assert bparams.RIG_BACKENDS == ("virtual", "udp")
    assert vocabulary.values(RigServer) == ("python", "c")
    assert Wiring.of(True) == "composed" and Wiring.of(False) == "multi-process"
    assert ControllerKind("plugin") is ControllerKind.PLUGIN


def test_the_emulator_and_the_c_rig_server_take_the_clock_modes_words() -> None:
    out = subprocess.run(
        [sys.executable, "-m", "test_rig_bridge.emulator", "--help"],
        capture_output=True,
        text=True,
        check=True,
    ).stdout
    assert "{lockstep,realtime}" in out.replace(" ", "")
    c = (ROOT / "rig_link_c" / "examples" / "rig_server.c").read_text(encoding="utf-8")
    block = c[c.index('"--clock"') :]
    block = block[: block.index("}")]
    assert set(re.findall(r'strcmp\(v, "(\w+)"\)', block)) == set(vocabulary.values(ClockMode))
