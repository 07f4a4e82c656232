"""Orchestration and bag analysis of the active air spring HiL graph (scripts/ use these).

An installed distribution, ``airspring-hil`` (pyproject.toml), which scripts/setup installs
editable into the toolkit's ``.venv``: after ``. ./env.sh`` it imports from any folder and any
process of that environment.
"""

from importlib import metadata as _metadata

try:
    __version__ = _metadata.version("airspring-hil")
except _metadata.PackageNotFoundError:  # a source tree that scripts/setup has not installed
    __version__ = "0+unknown"
