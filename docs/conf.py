"""Sphinx configuration of the toolkit's documentation (built by scripts/docs, warnings as
errors). The pages are Markdown (MyST); the API pages come from the docstrings (autodoc and
numpydoc); the topic and parameter tables of the reference are generated from the graph
specification (tools/doc_tables.py, checked by tests/test_wiring.py); the command-line
reference from the commands' argparse parsers at every build (tools/cli_reference.py)."""

from __future__ import annotations

import sys
from pathlib import Path

import hil_tools

# the docs' own extensions (docs/_ext)
sys.path.insert(0, str(Path(__file__).parent / "_ext"))

project = "airspring-hil"
author = "the airspring-hil developers"
copyright = "2026, the airspring-hil developers"
version = release = hil_tools.__version__

extensions = [
    "myst_parser",
    "sphinx.ext.autodoc",
    "numpydoc",
    "sphinx.ext.mathjax",
    "graph_figure",
    "bench_numbers",
]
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

#: the page whose text is generated at build time (tools/cli_reference.py)
CLI_PAGE = "reference/cli"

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


def _cli_reference(app, docname, source):  # type: ignore[no-untyped-def]
    """reference/cli's text is the command-line reference tools/cli_reference.py renders from
    the commands' own parsers, made anew at every build (the file on disk is a stub)."""
    if docname != CLI_PAGE:
        return
    import importlib.util
    import sys

    path = Path(__file__).resolve().parents[1] / "tools" / "cli_reference.py"
    spec = importlib.util.spec_from_file_location("cli_reference", path)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # its dataclass looks its module up
    spec.loader.exec_module(module)
    source[0] = module.render()


def _cli_reference_outdated(app, env, added, changed, removed):  # type: ignore[no-untyped-def]
    """An incremental build reads reference/cli again too: the parsers may have changed."""
    return [CLI_PAGE] if CLI_PAGE in env.found_docs else []


def setup(app):  # type: ignore[no-untyped-def]
    app.connect("autodoc-skip-member", _skip_aliases)
    app.connect("source-read", _cli_reference)
    app.connect("env-get-outdated", _cli_reference_outdated)
    _numpydoc_template_once()


def _numpydoc_template_once() -> None:
    """numpydoc (1.x) loads and compiles its docstring template anew for every docstring and
    every signature it renders: about 1 600 compilations here, a fifth of the build's CPU.
    ``numpydoc.numpydoc`` calls the module-level ``get_doc_object`` (the hook its ``setup``
    takes as ``get_doc_object_``); this one is numpydoc's own, with the template compiled once
    per builder. What it renders is the same."""
    from numpydoc import docscrape_sphinx as ds
    from numpydoc import numpydoc as nd

    templates: dict[int, object] = {}

    def get_doc_object(obj, what=None, doc=None, config=None, builder=None):  # type: ignore[no-untyped-def]
        config = {} if config is None else config
        key = id(builder)
        if key not in templates:
            dirs = [str(Path(ds.__file__).parent / "templates")]
            if builder is not None:
                loader = ds.BuiltinTemplateLoader()
                loader.init(builder, dirs=dirs)
            else:
                loader = ds.FileSystemLoader(dirs)
            templates[key] = ds.SandboxedEnvironment(loader=loader).get_template(
                "numpydoc_docstring.rst"
            )
        config["template"] = templates[key]
        return ds.get_doc_object_orig(
            obj,
            what=what,
            doc=doc,
            config=config,
            class_doc=ds.SphinxClassDoc,
            func_doc=ds.SphinxFunctionDoc,
            obj_doc=ds.SphinxObjDoc,
        )

    nd.get_doc_object = get_doc_object
