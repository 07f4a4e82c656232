"""``scripts/reindex_bag BAG...``: a bag the recorder did not close (killed), or one cut short
or damaged, or one recorded without its index (``bag_index: none``), rewritten as a complete,
indexed rosbag2 MCAP bag with its ``metadata.yaml``, as ``ros2 bag reindex`` does for its own
bags. Foxglove, the ``mcap`` library and rosbags then open it like any other (and seek in it).
The parts of a split bag are read in order and written as one file.

Every message that can be read (:mod:`hil_tools.bags.bagscan`) is written again, in file order,
chunks compressed as the recorder does; damaged chunks are skipped and said. Nothing is lost:
the original folder is kept beside the new one as ``<bag>.orig`` (refused if that exists).
"""

from __future__ import annotations

import argparse
import shutil
import sys
from pathlib import Path

from hil_runtime.bagwriter import COMPRESSIONS, BagRecorder
from hil_tools.bags.bagscan import BagError, BagReport, scan_bag


def reindex(bag: Path, compression: str = "zstd") -> BagReport:
    """Rewrite ``bag`` (a rosbag2 folder, or a run folder holding ``bag/``) in place; the
    original goes to ``<bag>.orig``. Returns what the scan of the original found."""
    bag = bag / "bag" if (bag / "bag").is_dir() else bag
    if not bag.is_dir():
        raise BagError(f"{bag}: not a bag folder")
    orig = bag.with_name(bag.name + ".orig")
    work = bag.with_name(bag.name + ".reindexing")
    new = work / bag.name  # the file is named after its folder: <bag>/<bag>.mcap
    for p in (orig, work):
        if p.exists():
            raise BagError(f"{p} exists: move it away first (nothing was changed)")
    rep = BagReport(bag)
    rec: BagRecorder | None = None
    try:
        for topic, msgtype, t_ns, data in scan_bag(bag, rep):
            t = topic.lstrip("/")
            if rec is None:
                rec = BagRecorder(new, [], compression)
            if t not in rec.conns:
                rec.add_topic(t, msgtype)
            rec.write(t, t_ns, data)
    except BaseException:
        if rec is not None:
            rec.close()
        shutil.rmtree(work, ignore_errors=True)
        raise
    if rec is None:
        raise BagError(f"{rep.path}: no message could be read ({rep.summary()}); nothing changed")
    rec.close()
    bag.rename(orig)
    new.rename(bag)
    work.rmdir()
    return rep


def parser() -> argparse.ArgumentParser:
    """The command line of ``scripts/reindex_bag``."""
    ap = argparse.ArgumentParser(prog="reindex_bag", description=__doc__.split("\n\n")[0])
    ap.add_argument("bags", nargs="+", type=Path, help="bag folders (or run folders)")
    ap.add_argument("--compression", default="zstd", choices=COMPRESSIONS)
    return ap


def main(argv: list[str] | None = None) -> int:
    args = parser().parse_args(argv)
    rc = 0
    for bag in args.bags:
        try:
            rep = reindex(bag, args.compression)
        except (BagError, FileNotFoundError) as exc:
            print(f"reindex_bag: error: {exc}", file=sys.stderr)
            rc = 2
            continue
        print(f"{bag}: {rep.messages} messages rewritten; the original: {rep.summary()}")
    return rc


if __name__ == "__main__":
    raise SystemExit(main())
