"""Orchestration and bag analysis of the active air spring HiL graph (scripts/ use these).

An installed distribution, ``airspring-hil`` (pyproject.toml), which scripts/setup installs
editable into the toolkit's ``.venv``: after ``. ./env.sh`` it imports from any folder and any
process of that environment.
"""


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
