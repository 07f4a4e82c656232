#!/usr/bin/env python3
"""Repair the CMake exports of the ROS 2 Jazzy PyPI wheels so that colcon can build messages,
and make the import of every message module lighter.

The wheels were built in a manylinux container and their exported CMake files still name
that machine's paths:

* ``/opt/python/cp311-cp311/include/python3.11`` (the Python headers) and
  ``/opt/python/cp311-cp311/lib/python3.11/site-packages/numpy/_core/include`` (numpy's C
  headers) appear in ``INTERFACE_INCLUDE_DIRECTORIES`` of every ``*__rosidl_generator_py``
  target. CMake refuses to generate a build that links such a target ("Imported target ...
  includes non-existent path"), so ``colcon build`` of any message package fails.
* ``share/ament_index/resource_index/parent_prefix_path/*`` name ``/opt/python/cp311-cp311``
  as parent prefix, which does not exist here.
* Fast DDS's exported link interface names ``/usr/lib64/libtinyxml2.so``: an executable that
  links ``rcl`` (a C node of a lab's own) fails to build; the wheels bundle their tinyxml2.

This script rewrites those paths to this interpreter's include directory, numpy's include
directory and the virtual environment prefix.

Every generated message module imports ``rosidl_generator_py`` for its ``import_type_support``,
and that package's ``__init__`` imports its code generator (``generate_py``: rosidl_parser and
the lark parser) as well, for no reader of messages: about 75 ms of CPU in every ROS process
here, so in every node of every run. The script makes that one import lazy (a module
``__getattr__``, PEP 562): ``from rosidl_generator_py import generate_py``, which colcon's
message build uses, still works, and a failed import of the generator is still logged at debug
level and raises as before.

It is idempotent: a second run changes nothing.
Usage: ``python tools/fix_ros_wheels.py PREFIX`` (the virtual environment).
"""

from __future__ import annotations

import re
import sys
import sysconfig
from pathlib import Path

_BUILD_PREFIX = re.compile(r"/opt/python/cp3\d+-cp3\d+")
_PY_INCLUDE = re.compile(r"/opt/python/cp3\d+-cp3\d+/include/python3\.\d+")
_NP_INCLUDE = re.compile(
    r"/opt/python/cp3\d+-cp3\d+/lib/python3\.\d+/site-packages/numpy/_core/include"
)


#: The build machine's tinyxml2 in Fast DDS's exported link interface: an executable that
#: links rcl (a lab's own node in C, issue 36) needs a file there; the wheels bundle their own.
_TINYXML2 = "/usr/lib64/libtinyxml2.so"


def _bundled_tinyxml2(prefix: Path) -> str:
    """The tinyxml2 the wheels bundle (``site-packages/ros_fastrtps.libs``), or "" (none)."""
    found = sorted(prefix.glob("lib/python3*/site-packages/ros_fastrtps.libs/libtinyxml2*.so*"))
    return str(found[0]) if found else ""


def fix_prefix(prefix: Path) -> int:
    """Rewrite build-machine paths below ``prefix``; return the number of files changed."""
    import numpy  # the venv's numpy, whose headers the generated C code compiles against

    py_include = sysconfig.get_paths()["include"]
    np_include = numpy.get_include()
    if not Path(py_include, "Python.h").is_file():
        raise SystemExit(
            f"error: Python headers not found in {py_include}; install the Python 3.11 "
            "development headers (Debian: apt-get install python3.11-dev)"
        )
    changed = 0
    share = prefix / "share"
    tinyxml2 = _bundled_tinyxml2(prefix)
    for path in share.rglob("*.cmake"):
        text = path.read_text(encoding="utf-8", errors="surrogateescape")
        if "/opt/python/" not in text and _TINYXML2 not in text:
            continue
        new = _NP_INCLUDE.sub(np_include, text)
        new = _PY_INCLUDE.sub(py_include, new)
        if tinyxml2:
            new = new.replace(_TINYXML2, tinyxml2)
        if new != text:
            path.write_text(new, encoding="utf-8", errors="surrogateescape")
            changed += 1
    index = share / "ament_index" / "resource_index" / "parent_prefix_path"
    if index.is_dir():
        for path in index.iterdir():
            text = path.read_text(encoding="utf-8")
            new = _BUILD_PREFIX.sub(str(prefix), text)
            if new != text:
                path.write_text(new, encoding="utf-8")
                changed += 1
    return changed


_EAGER_GENERATOR = """try:
    from .generate_py_impl import generate_py
    assert generate_py
    __all__.append('generate_py')
except ImportError:
    logger = logging.getLogger('rosidl_generator_py')
    logger.debug(
        'Failed to import modules for generating Python structures:\\n' + traceback.format_exc())
"""
_LAZY_GENERATOR = """__all__.append('generate_py')


def __getattr__(name):
    # the code generator, imported when it is asked for (tools/fix_ros_wheels.py of airspring-hil:
    # the eager import cost every reader of messages about 75 ms of CPU)
    if name != 'generate_py':
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    try:
        from .generate_py_impl import generate_py
    except ImportError:
        logger = logging.getLogger('rosidl_generator_py')
        logger.debug(
            'Failed to import modules for generating Python structures:\\n'
            + traceback.format_exc())
        raise
    return generate_py
"""


def lazy_generator_import(prefix: Path) -> int:
    """Make ``rosidl_generator_py``'s import of its code generator lazy; 1 if changed."""
    changed = 0
    for init in prefix.glob("lib/python3*/site-packages/rosidl_generator_py/__init__.py"):
        text = init.read_text(encoding="utf-8")
        if _EAGER_GENERATOR in text:
            init.write_text(text.replace(_EAGER_GENERATOR, _LAZY_GENERATOR), encoding="utf-8")
            changed += 1
        elif _LAZY_GENERATOR not in text:
            print(f"fix_ros_wheels: {init} is not the wheel's; left as it is", file=sys.stderr)
    return changed


def main(argv: list[str]) -> int:
    if len(argv) != 2:
        print(__doc__, file=sys.stderr)
        return 2
    prefix = Path(argv[1]).resolve()
    n = fix_prefix(prefix) + lazy_generator_import(prefix)
    print(f"fix_ros_wheels: {n} file(s) corrected")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
