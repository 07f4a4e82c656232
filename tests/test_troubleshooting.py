"""docs/guides/troubleshooting.md names every reason the code gives for an INCOMPLETE or failed
run and every refusal before the start, read from the source with ``ast``: what a function of
``REASONS`` returns, appends, passes to ``CALLS`` or stores under ``NAMES`` (or a table there
holds), and the messages ``raise``d as ``REFUSALS``. A message's key, which the page must hold
(case and whitespace aside), is its leading text, "…" for a placeholder: up to the first literal
of ``SIGNIFICANT`` letters or digits (so that ``{source}: `` or a short word does not hide what
follows), on to the next while keys are shared (eight ``controller plugin {name!r}: ...``
refusals: eight keys), cut at ``CAP``. A message without such a literal has no text to look up
(``f"{source}: {exc}"`` wraps an error whose raise is scanned). Left out on purpose: parameter
tables' definition errors, the form filter's constants, the design tools' model files, the
schedule's JSON (the orchestrator's, from a checked scenario), module-level raises.
"""

from __future__ import annotations

import ast
import re
from collections.abc import Iterable
from pathlib import Path

from airspring_graph import metrics as schema

ROOT = Path(__file__).resolve().parents[1]
PAGE = ROOT / "docs" / "guides" / "troubleshooting.md"
Q = "ros_ws/src/quarter_car_sim/quarter_car_sim/"
R = "ros_ws/src/hil_runtime/hil_runtime/"
S = "ros_ws/src/suspension_controller/suspension_controller/"
RUN = "hil_tools/run/"
SIGNIFICANT, CAP, PH = 6, 60, "\x00"  # PH: a placeholder in a message
NAMES = {"reason", "cause", "status", "text", "node_died", "note", "foreign"}
CALLS = {"append", "request", "_fail", "report"}
REASONS = {
    "hil_tools/analysis/verdict.py": "incomplete_because rig_phrase realtime_phrase",
    "hil_tools/analysis/rundata.py": "load_run",
    RUN + "orchestrator.py": "_execute _supervise _safe_stop _recorder_failure _a_node_died",
    RUN + "checks.py": "_check_rig_server",
    "hil_tools/campaign/sweep.py": "run_task _lost",
    R + "sim_clock.py": "_on_rig_feedback _law_failed step _ended_by",
    R + "rig_stop.py": "FAILING_FAULTS RIG_FAULT_NAMES rig_stop_cause summary",
    R + "writers.py": "sample cause node_saw second",
    R + "startup_check.py": "missing_matches wait_for_graph",
    R + "recorder_clocks.py": "stalled",
    S + "control.py": "_law _fail",
    R + "contract.py": "node_breaches _qos_breach",
}
#: exception -> the files that raise it as a refusal (``FILE:f,g``: in those functions only)
REFUSALS = {
    "ScenarioError": f"{RUN}scenario.py {RUN}checks.py hil_tools/campaign/sweep.py",
    "RunError": f"{RUN}orchestrator.py hil_tools/cli/run_scenario.py hil_tools/campaign/sweep.py",
    "PlacementError": RUN + "placement.py",
    "ParamsFileError": RUN + "params_files.py",
    "CpuListError": R + "cpus.py",
    "ParameterError": f"{R}params.py:check,resolve {Q}params.py:coefficients {R}declare.py "
    f"{Q}models/__init__.py {Q}models/actuator.py {Q}excitation.py {S}params.py {S}plugin.py "
    f"{Q}models/road.py:_read,_parse_row,_check_time,make_road,iso8608_gd {S}control.py",
    "KeyFileError": "ros_ws/src/test_rig_bridge/test_rig_bridge/rig_link/keyfile.py",
    "RigLinkError": "ros_ws/src/test_rig_bridge/test_rig_bridge/remote.py",
}


def _parts(e: ast.AST, fn: ast.AST) -> str:  # the message of e (in fn), PH for a placeholder
    if isinstance(e, ast.Name):  # the string assigned to it last before, in the same function
        got = [n for n in ast.walk(fn) if isinstance(n, ast.Assign) and n.lineno < e.lineno]
        got = [n for n in got if e.id in {getattr(t, "id", "") for t in n.targets}]
        return _parts(max(got, key=lambda n: n.lineno).value, fn) if got else PH
    if isinstance(e, ast.Constant):
        return e.value if isinstance(e.value, str) else PH
    if isinstance(e, ast.JoinedStr):
        return "".join(_parts(v, fn) for v in e.values)
    if isinstance(e, ast.FormattedValue):
        return _parts(e.value, fn) if isinstance(e.value, ast.Name) else PH
    if isinstance(e, ast.BinOp) and isinstance(e.op, ast.Add):
        return _parts(e.left, fn) + _parts(e.right, fn)
    if isinstance(e, ast.Subscript) and isinstance(e.value, ast.Call):  # "...".splitlines()[0]
        return _parts(e.value, fn)
    if isinstance(e, ast.Call) and _name(e.func) in {"replace", "strip", "splitlines"}:
        return _parts(e.func.value, fn)  # type: ignore[attr-defined]
    return PH


def _name(t: object) -> str:  # of a Name, an Attribute, a Constant; row["cause"]: "cause"
    if isinstance(t, ast.Subscript):
        return _name(t.slice if isinstance(t.slice, ast.Constant) else t.value)
    return str(getattr(t, "id", getattr(t, "attr", getattr(t, "value", ""))))


def _flat(e: ast.expr) -> list[ast.expr]:
    if isinstance(e, ast.Tuple | ast.List):
        return [x for el in e.elts for x in _flat(el)]
    return _flat(e.body) + _flat(e.orelse) if isinstance(e, ast.IfExp) else [e]


def _stored(n: ast.AST) -> list[ast.expr]:  # what node n gives as a reason
    if isinstance(n, ast.Return) and n.value is not None:
        return _flat(n.value)
    if isinstance(n, ast.Assign | ast.AugAssign):  # also status, reason = "failed", "..."
        t = n.targets[0] if isinstance(n, ast.Assign) else n.target
        pairs = [(t, n.value)]
        if isinstance(t, ast.Tuple) and isinstance(n.value, ast.Tuple):
            pairs = list(zip(t.elts, n.value.elts, strict=True))
        return [x for tt, v in pairs if _name(tt) in NAMES for x in _flat(v)]
    if isinstance(n, ast.Call):
        args = n.args if _name(n.func) in CALLS else []
        return args + [k.value for k in n.keywords if k.arg in NAMES]
    if isinstance(n, ast.Dict):
        return [v for k, v in zip(n.keys, n.values, strict=True) if _name(k) in NAMES]
    return []


def _defs(tree: ast.Module, names: str) -> list[ast.AST]:
    """The functions (every one of each name) or module tables ``names``; each must exist."""
    funcs = [(n.name, n) for n in ast.walk(tree) if isinstance(n, ast.FunctionDef)]
    found = funcs + [(_name(n.targets[0]), n.value) for n in tree.body if isinstance(n, ast.Assign)]
    gone = set(names.split()) - {k for k, _ in found}
    assert not gone, f"renamed or gone: {gone}; update tests/test_troubleshooting.py"
    return [d for x in names.split() for k, d in found if k == x]


def reasons(tree: ast.Module, names: str) -> list[str]:
    """The reasons made by the functions (or module tables) ``names`` of ``tree``."""
    out: list[str] = []
    for fn in _defs(tree, names):
        table = getattr(fn, "values", None) or _flat(fn)  # a dict's values, a tuple's items
        stored = [e for n in ast.walk(fn) for e in _stored(n)]
        out += [_parts(e, fn) for e in (stored if isinstance(fn, ast.FunctionDef) else table)]
    return out


def refusals(tree: ast.Module, classes: str, funcs: str = "") -> list[str]:
    """The messages of ``raise C(...)``, C of ``classes``, in ``funcs`` (or every function)."""
    fns = [f for r in _defs(tree, funcs) or [tree] for f in ast.walk(r)]
    raises = [(n, f) for f in fns if isinstance(f, ast.FunctionDef) for n in ast.walk(f)]
    calls = [(n.exc, f) for n, f in raises if isinstance(n, ast.Raise)]
    return [
        _parts(c.args[0], f)
        for c, f in calls
        if isinstance(c, ast.Call) and c.args and _name(c.func) in classes.split()
    ]


def _sig(text: str) -> bool:
    return len(re.sub(r"[^a-z0-9]", "", text.lower())) >= SIGNIFICANT


def _render(m: str, cut: int) -> str:
    """The key: the literals up to the ``cut``-th significant one, placeholders as "…"."""
    lits = m.split(PH)
    sig = [i for i, s in enumerate(lits) if _sig(s)]
    last = sig[cut - 1] if cut <= len(sig) else len(lits) - 1  # past the last: all of it
    head = lits[last][:CAP].rsplit(" ", 1)[0] if len(lits[last]) > CAP else lits[last]
    return re.sub(r"\s+", " ", "…".join([*lits[:last], head])).strip(" :;,.…")


def keys(messages: Iterable[str]) -> set[str]:
    """Each message's key (see the module docstring)."""
    msgs = {re.sub(PH + "+", PH, m).lstrip(PH) for m in messages}
    msgs = sorted(m for m in msgs if any(_sig(s) for s in m.split(PH)))
    cuts = [1] * len(msgs)
    for _ in range(8):  # while two messages share a key, on to their next literal
        ks = [_render(m, c) for m, c in zip(msgs, cuts, strict=True)]
        cuts = [c + (ks.count(k) > 1) for c, k in zip(cuts, ks, strict=True)]
    return set(ks)


def missing(found: Iterable[str], page: str) -> list[str]:  # the keys not on page
    text = re.sub(r"\s+", " ", page).lower()
    return sorted(k for k in found if re.sub(r"\s+", " ", k).lower() not in text)


def _verdict_metrics(tree: ast.Module) -> set[str]:
    """``incomplete_because``'s ``{metric.name} {value}`` reasons: the metrics it loops over."""
    (fn,) = _defs(tree, "incomplete_because")
    loops = [a for n in ast.walk(fn) if isinstance(n, ast.For) for a in ast.walk(n.iter)]
    used = [getattr(schema, a.attr) for a in loops if _name(getattr(a, "value", None)) == "schema"]
    return {m.name for x in used for m in (x if isinstance(x, tuple) else (x,))}


def all_keys() -> set[str]:
    where = [(e, *f.partition(":")[::2]) for e, fs in REFUSALS.items() for f in fs.split()]
    files = {*REASONS, *(p for _, p, _ in where)}
    trees = {p: ast.parse((ROOT / p).read_text(encoding="utf-8")) for p in files}
    msgs = [m for p, names in REASONS.items() for m in reasons(trees[p], names)]
    msgs += [m for e, p, fns in where for m in refusals(trees[p], e, fns.replace(",", " "))]
    return keys(msgs) | _verdict_metrics(trees["hil_tools/analysis/verdict.py"])


def test_the_page_names_every_reason() -> None:
    found = all_keys()
    assert len(found) > 150 and {"bag truncated", "rig stopped itself", "link_lost"} <= found
    assert missing(found, PAGE.read_text(encoding="utf-8")) == []


def test_a_reason_not_on_the_page_is_found_missing() -> None:
    tree = ast.parse(
        "def incomplete_because(m): why = []; why.append('bag truncated');"
        " why.append(f\"{m['grue']} samples eaten by a grue\"); return why\n"
        "def check(d, source): raise ScenarioError(f\"{source}: field 'colour' is {d!r}\")\n"
    )
    found = keys(reasons(tree, "incomplete_because") + refusals(tree, "ScenarioError"))
    assert found == {"bag truncated", "samples eaten by a grue", "field 'colour' is"}
    assert missing(found, PAGE.read_text(encoding="utf-8")) == [
        "field 'colour' is",
        "samples eaten by a grue",
    ]
