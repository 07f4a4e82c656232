"""The house's layout (issue 37): hil_tools by role, each role importing only the roles below
it (no cycle, no upward import), each subpackage's public API in its ``__init__`` with
``__all__``, and no private name imported from another module (tests, which read internals on
purpose, aside)."""

from __future__ import annotations

import ast
import importlib
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
HIL = ROOT / "hil_tools"
#: subpackage -> the subpackages it may import (the roles below it)
BELOW: dict[str, set[str]] = {
    "bags": set(),
    "machine": set(),
    "design": set(),
    "run": {"bags", "machine"},
    "analysis": {"bags", "run", "design"},
    "campaign": {"bags", "run", "analysis"},
    "cli": {"bags", "machine", "design", "run", "analysis", "campaign"},
}
OURS = (
    "hil_tools",
    "hil_runtime",
    "quarter_car_sim",
    "test_rig_bridge",
    "suspension_controller",
    "airspring_graph",
    "airspring_compose",
)


def _imported(path: Path) -> list[tuple[str, list[str], int]]:
    """Every ``from M import names`` of the file (also inside functions): ``(M, names, level)``."""
    out = []
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.ImportFrom):
            out.append((node.module or "", [a.name for a in node.names], node.level))
        elif isinstance(node, ast.Import):
            out += [(a.name, [], 0) for a in node.names]
    return out


def test_every_module_of_hil_tools_is_in_a_role() -> None:
    loose = [p.name for p in HIL.glob("*.py") if p.name != "__init__.py"]
    assert not loose, f"modules outside a subpackage: {loose}"
    assert set(BELOW) == {p.parent.name for p in HIL.glob("*/__init__.py")}
    assert (HIL / "py.typed").is_file()


@pytest.mark.parametrize("role", sorted(BELOW))
def test_a_role_imports_only_the_roles_below_it(role: str) -> None:
    for path in sorted((HIL / role).glob("*.py")):
        for module, names, level in _imported(path):
            # relative only in an __init__, for its own modules
            assert level == 0 or path.name == "__init__.py", f"{path.name}: relative import"
            parts = module.split(".")
            if parts[0] != "hil_tools":
                continue
            # hil_tools itself (its version, the roles' lazy exports) is below every role
            used = {parts[1]} if len(parts) > 1 else set(names) & set(BELOW)
            bad = used - BELOW[role] - {role}
            assert not bad, f"hil_tools/{role}/{path.name} imports {sorted(bad)} (above it)"


@pytest.mark.parametrize("role", sorted(r for r in BELOW if r != "cli"))
def test_each_role_gives_its_public_api(role: str) -> None:
    pkg = importlib.import_module(f"hil_tools.{role}")
    assert pkg.__all__, role
    for name in pkg.__all__:
        assert not name.startswith("_")
        assert getattr(pkg, name) is not None, (role, name)
    with pytest.raises(AttributeError):
        getattr(pkg, "no_such_name")  # noqa: B009
    # the names the type checker sees (the TYPE_CHECKING imports) are the names it exports
    tree = ast.parse((HIL / role / "__init__.py").read_text(encoding="utf-8"))
    checked = {
        a.asname or a.name: imp.module
        for node in ast.walk(tree)
        if isinstance(node, ast.If) and "TYPE_CHECKING" in ast.unparse(node.test)
        for imp in node.body
        if isinstance(imp, ast.ImportFrom)
        for a in imp.names
    }
    assert checked == pkg._WHERE, role  # each from the module the lazy export imports it from
    assert set(checked) == set(pkg.__all__), role


def _sources() -> list[Path]:
    src = [*HIL.rglob("*.py"), *ROOT.glob("bench/*.py"), *ROOT.glob("tools/*.py")]
    src += [p for p in ROOT.glob("ros_ws/src/*/*/**/*.py") if "/install/" not in str(p)]
    return sorted(src)


def test_no_private_name_is_imported_from_another_module() -> None:
    found = []
    for path in _sources():
        for module, names, level in _imported(path):
            ours = level > 0 or module.split(".")[0] in OURS
            private = [n for n in names if n.startswith("_") and not n.startswith("__")]
            if ours and private:
                found.append(f"{path.relative_to(ROOT)}: from {'.' * level}{module} {private}")
    assert not found, "\n".join(found)


def test_the_modules_find_the_repository_from_where_they_are() -> None:
    """One module finds the repository from where it is (``hil_tools.run.domain.ROOT``); every
    other module takes it from there."""
    from hil_tools.run import domain

    assert (domain.ROOT / "scripts" / "setup").is_file() and (domain.ROOT / "config").is_dir()
    own = [
        str(p.relative_to(ROOT))
        for p in sorted(HIL.rglob("*.py"))
        if "resolve().parents[" in p.read_text(encoding="utf-8") and p.name != "domain.py"
    ]
    assert not own, f"modules that find the repository themselves: {own}"
