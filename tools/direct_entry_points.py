#!/usr/bin/env python3
"""Rewrite the node executables colcon installed into direct imports of their ``main``.

``colcon build`` installs each ament_python package's console scripts
(``ros_ws/install/<pkg>/lib/<pkg>/<exe>``) as setuptools' "EASY-INSTALL-ENTRY-SCRIPT": at every
start it imports ``importlib.metadata`` and finds the entry point among the distributions on
``sys.path``. Here that costs about 55 ms of CPU per process (the import of importlib.metadata
and what it pulls in: email, zipfile, csv), paid by every node of every run; nothing else in a
node imports it. This script writes, for every entry of the package's ``entry_points.txt``, the
script pip writes for a console entry point::

    #!<interpreter>
    import sys
    from quarter_car_sim.nodes.plant import main
    sys.exit(main())

The executable's path, name and mode stay, so ``ros2 run`` and the orchestrator find it as
before; the interpreter line is the one colcon wrote. Only scripts that are setuptools' entry
scripts are rewritten, so a second run changes nothing.
Usage: ``python tools/direct_entry_points.py INSTALL`` (the colcon install folder).
"""

from __future__ import annotations

import configparser
import re
import sys
from pathlib import Path

_MARK = "# EASY-INSTALL-ENTRY-SCRIPT: "
_SPEC = re.compile(r"^(?P<module>[\w.]+):(?P<attr>[\w.]+)$")


def rewrite_package(prefix: Path) -> int:
    """Rewrite the entry scripts of the package installed at ``prefix``; return how many."""
    changed = 0
    for info in prefix.glob("lib/python3*/site-packages/*.egg-info/entry_points.txt"):
        eps = configparser.ConfigParser(delimiters=("=",))
        eps.optionxform = str  # type: ignore[assignment,method-assign]
        eps.read(info, encoding="utf-8")
        if not eps.has_section("console_scripts"):
            continue
        for name, spec in eps.items("console_scripts"):
            m = _SPEC.match(spec.strip())
            if m is None:
                raise SystemExit(f"error: {info}: entry point {name} = {spec!r} is not module:attr")
            for script in prefix.glob(f"lib/*/{name}"):
                text = script.read_text(encoding="utf-8")
                if _MARK not in text:
                    continue
                shebang = text.splitlines()[0]
                module, attr = m["module"], m["attr"]
                top = attr.split(".")[0]
                call = f"{attr}()"
                script.write_text(
                    f"{shebang}\n"
                    f"# {name} = {spec.strip()} (tools/direct_entry_points.py: a direct import, "
                    "not importlib.metadata)\n"
                    "import sys\n"
                    f"from {module} import {top}\n"
                    "\n"
                    "if __name__ == '__main__':\n"
                    f"    sys.exit({call})\n",
                    encoding="utf-8",
                )
                changed += 1
    return changed


def main(argv: list[str]) -> int:
    if len(argv) != 2:
        print(__doc__, file=sys.stderr)
        return 2
    install = Path(argv[1]).resolve()
    n = sum(rewrite_package(p) for p in sorted(install.iterdir()) if p.is_dir())
    print(f"direct_entry_points: {n} executable(s) rewritten")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
