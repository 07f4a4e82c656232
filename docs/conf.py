"""Sphinx configuration of the toolkit's documentation (built by scripts/docs, warnings as
errors). The pages are Markdown (MyST); the API pages come from the docstrings (autodoc and
numpydoc); the topic and parameter tables of the reference are generated from the graph
specification (tools/doc_tables.py, checked by tests/test_wiring.py)."""

from __future__ import annotations

import hil_tools

project = "airspring-hil"
author = "the airspring-hil developers"
copyright = "2026, the airspring-hil developers"
version = release = hil_tools.__version__

extensions = ["myst_parser", "sphinx.ext.autodoc", "numpydoc", "sphinx.ext.mathjax"]
source_suffix = {".md": "markdown", ".rst": "restructuredtext"}
root_doc = "index"
exclude_patterns = ["_build"]
myst_heading_anchors = 3
myst_enable_extensions = ["dollarmath"]

# autodoc: every documented member, in source order; imports of ROS stay real (the docs are
# built in the toolkit's environment, where rclpy and the messages are installed)
autodoc_default_options = {"members": True, "member-order": "bysource"}
autodoc_typehints = "description"
# numpydoc: the docstrings' sections; no autosummary tables of class members (autodoc lists
# them already)
numpydoc_show_class_members = False
numpydoc_class_members_toctree = False

html_theme = "alabaster"
html_title = f"airspring-hil {release}"
html_theme_options = {"description": "HiL of an active air spring on ROS 2 Jazzy"}


def _skip_aliases(app, what, name, obj, skip, options):  # type: ignore[no-untyped-def]
    """Type aliases (``Fields = dict[str, Any]``) are not classes of ours: autodoc would
    document them with ``dict``'s docstring and fail on their signature."""
    import types
    import typing

    if isinstance(obj, types.GenericAlias | typing._GenericAlias):  # type: ignore[attr-defined]
        return True
    return skip


def setup(app):  # type: ignore[no-untyped-def]
    app.connect("autodoc-skip-member", _skip_aliases)
