"""scripts/fault_campaign — the rig link's fault campaign: every fault against every rig server,
one table (bench/FAULTS.md).
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import hil_tools.campaign.faults as _lib
from hil_runtime.vocabulary import RigServer
from hil_tools.campaign.fault_checks import BASE, Row
from hil_tools.campaign.faults import ROWS, RT_BASE
from hil_tools.run.domain import ROOT
from hil_tools.run.scenario import RIG_SERVERS


def write_table(rows: dict[str, list[Row]], path: Path, seconds: float) -> None:
    """``bench/FAULTS.md``: a verdict per fault and server side by side, then each server's
    rows in full."""
    servers = list(rows)
    names = list(dict.fromkeys(r.name for rs in rows.values() for r in rs))
    by = {(srv, r.name): r for srv, rs in rows.items() for r in rs}
    said: dict[str, str] = {RigServer.PYTHON: "Python emulator (test_rig_bridge.emulator)",
            RigServer.C: "C rig server (rig_link_c, the linear spring)"}  # fmt: skip
    lines = [
        "# Rig link fault campaign",
        "",
        f"Written by `scripts/fault_campaign` ({time.strftime('%Y-%m-%d %H:%M')}, "
        f"{seconds:.0f} s). Scenario `{BASE[0]}` {' '.join(BASE[1])}, lockstep, a rig server "
        "behind the rig link: "
        + " and ".join(f"the {said.get(srv, srv)}" for srv in servers)
        + "; link faults injected by `hil_tools.run.fault_proxy` (seeded) between the bridge and "
        "the server. The rows `rt_*` run in real time (issue 34): "
        f"{' '.join(RT_BASE)}. Each row is also a test (tests/test_faults.py).",
        "",
        "| fault | " + " | ".join(f"as expected: {srv}" for srv in servers) + " |",
        "|---|" + "---|" * len(servers),
    ]
    for name in names:
        cells = []
        for srv in servers:
            r = by.get((srv, name))
            cells.append("not run" if r is None else "yes" if r.ok else "NO")
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    for srv in servers:
        lines += [
            "",
            f"## Against the {said.get(srv, srv)}",
            "",
            "| fault | what was done | expected | what the rig did | what the run reported | "
            "what the bag holds | as expected |",
            "|---|---|---|---|---|---|---|",
        ]
        for r in rows[srv]:
            verdict = "yes" if r.ok else "NO: " + "; ".join(r.problems)
            lines.append(
                f"| {r.name} | {r.fault} | {r.expected} | {r.rig} | {r.run} | {r.bag} | {verdict} |"
            )
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")


def parser() -> argparse.ArgumentParser:
    """The command line of ``scripts/fault_campaign``."""
    ap = argparse.ArgumentParser(prog="fault_campaign", description=_lib.__doc__.split("\n\n")[0])
    ap.add_argument("--out", default=str(ROOT / "runs" / "faults"), help="run folders")
    ap.add_argument("--only", nargs="*", choices=sorted(ROWS), help="a subset of the rows")
    ap.add_argument(
        "--server",
        nargs="*",
        choices=RIG_SERVERS,
        default=list(RIG_SERVERS),
        help="the rig servers to run against (default: both, side by side)",
    )
    ap.add_argument("--table", default=str(ROOT / "bench" / "FAULTS.md"))
    return ap


def main(argv: list[str] | None = None) -> int:
    args = parser().parse_args(argv)
    out = Path(args.out)
    out = out if not out.exists() else out.with_name(out.name + time.strftime("-%H%M%S"))
    t0 = time.monotonic()
    rows: dict[str, list[Row]] = {}
    for server in args.server:
        for name in args.only or list(ROWS):
            row = ROWS[name](out / server / name, server=server)
            verdict = "ok" if row.ok else "NOT AS EXPECTED: " + "; ".join(row.problems)
            print(f"{server} {name}: {verdict}", flush=True)
            rows.setdefault(server, []).append(row)
    write_table(rows, Path(args.table), time.monotonic() - t0)
    print(f"table: {args.table}")
    return 0 if all(r.ok for rs in rows.values() for r in rs) else 1


if __name__ == "__main__":
    raise SystemExit(main())
