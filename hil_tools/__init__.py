"""Orchestration and bag analysis of the active air spring HiL graph (scripts/ use these).

An installed distribution, ``airspring-hil`` (pyproject.toml), which scripts/setup installs
editable into the toolkit's ``.venv``: after ``. ./env.sh`` it imports from any folder and any
process of that environment.
"""

from collections.abc import Callable, Mapping
from importlib import import_module
from typing import Any


def exports(package: str, where: Mapping[str, str]) -> Callable[[str], Any]:
    """The ``__getattr__`` of a role's ``__init__`` (PEP 562): each name of ``where`` imported
    from its module there when first asked for, so that a process that needs one module of a
    role does not pay for the role's others."""

    def getattr_(name: str) -> Any:
        if name not in where:
            raise AttributeError(f"module {package!r} has no attribute {name!r}")
        return getattr(import_module(f".{where[name]}", package), name)

    return getattr_


def __getattr__(name: str) -> str:
    """``__version__``, looked up when asked for: importlib.metadata costs about 40 ms of CPU,
    which every process that imports the toolkit (the operator's verbs among them) would pay."""
    if name != "__version__":
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    from importlib import metadata

    try:
        return metadata.version("airspring-hil")
    except metadata.PackageNotFoundError:  # a source tree that scripts/setup has not installed
        return "0+unknown"
