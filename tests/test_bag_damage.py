"""Damage fuzzing of the bag readers (issue 24, findings 4 and 5): a few hundred damaged copies
of a run's bag and its metadata.yaml (flipped bytes, zeroed ranges, cuts at every record
boundary and inside records, garbled and empty metadata, parts missing), each given to
``analyze_bag`` and ``reindex_bag``. Never a traceback: either one line saying what was lost
(with metrics.json, the CSV and, where asked, the plots of what was read) or one error line;
``reindex_bag`` works from the .mcap alone when metadata.yaml is bad."""

from __future__ import annotations

import json
import shutil
import struct
import traceback
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
from test_analysis import make_run

from hil_tools.analysis import runs as analysis
from hil_tools.bags import reindex
from hil_tools.bags.bagio import read_topics

#: samples: chunks of 250 (the recorder's flush), 250 and 1, every record kind of a real bag
N = 501
Damage = Callable[[Path], None]


def _mcap(bag: Path) -> Path:
    return sorted(bag.glob("*.mcap"))[0]


def _records(data: bytes) -> list[tuple[int, int]]:
    """(offset, end) of every top-level MCAP record after the 8-byte magic."""
    out, at = [], 8
    while at + 9 <= len(data) - 8:
        (length,) = struct.unpack_from("<Q", data, at + 1)
        out.append((at, at + 9 + length))
        at += 9 + length
    return out


def _edit(fn: Callable[[bytearray], None]) -> Damage:
    def damage(bag: Path) -> None:
        f = _mcap(bag)
        b = bytearray(f.read_bytes())
        fn(b)
        f.write_bytes(bytes(b))

    return damage


def _cut(at: int, drop_meta: bool) -> Damage:
    def damage(bag: Path) -> None:
        f = _mcap(bag)
        f.write_bytes(f.read_bytes()[:at])
        if drop_meta:
            (bag / "metadata.yaml").unlink()

    return damage


def _flip(seed: int, n: int) -> Damage:
    def fn(b: bytearray) -> None:
        rng = np.random.default_rng(seed)
        for i in rng.integers(0, len(b), n):
            b[i] ^= int(rng.integers(1, 256))

    return _edit(fn)


def _zero(at: int, size: int) -> Damage:
    def fn(b: bytearray) -> None:
        b[at : at + size] = bytes(len(b[at : at + size]))

    return _edit(fn)


def _meta(text: bytes | None, then: Damage | None = None) -> Damage:
    def damage(bag: Path) -> None:
        if text is None:
            (bag / "metadata.yaml").unlink()
        else:
            (bag / "metadata.yaml").write_bytes(text)
        if then is not None:
            then(bag)

    return damage


def damages(data: bytes) -> dict[str, Damage]:
    """Every damage of the campaign, by name, for a bag whose .mcap holds ``data``."""
    out: dict[str, Damage] = {}
    recs = _records(data)
    for i, (a, b) in enumerate(recs):
        out[f"cut at record {i} (byte {a})"] = _cut(a, drop_meta=i % 2 == 0)
        out[f"cut inside record {i} (byte {(a + b) // 2})"] = _cut((a + b) // 2, i % 2 == 1)
    for seed in range(64):
        out[f"{1 + seed % 4 * 66} flipped bytes (seed {seed})"] = _flip(seed, 1 + seed % 4 * 66)
    for at in np.linspace(0, len(data) - 64, 40).astype(int):
        out[f"4 KiB zeroed at byte {at}"] = _zero(int(at), 4096)
    garbled: dict[str, bytes | None] = {
        "deleted": None,
        "empty": b"",
        "garbled YAML": b"rosbag2_bagfile_information: {version: [9\n  : :",
        "not a mapping": b"- 1\n- 2\n",
        "no file list": b"rosbag2_bagfile_information:\n  version: 9\n",
        "binary": bytes(range(256)) * 4,
        "lists a missing file": (
            b"rosbag2_bagfile_information:\n  version: 9\n  storage_identifier: mcap\n"
            b"  relative_file_paths: [gone.mcap]\n  message_count: 3\n"
        ),
    }
    for name, text in garbled.items():
        out[f"metadata.yaml {name}"] = _meta(text)
        out[f"metadata.yaml {name}, file cut"] = _meta(text, _cut(len(data) * 2 // 3, False))
    return out


def _lines(text: str) -> list[str]:
    return [ln for ln in text.splitlines() if ln.strip()]


def _check_one(
    case: Path, plots: bool, capsys: pytest.CaptureFixture[str], reread: bool = True
) -> str:
    """The readers on one damaged copy; "" when all is as promised, else what was not."""
    capsys.readouterr()
    args = [str(case)] + ([] if plots else ["--no-plots"])
    rc = analysis.main(args)
    out, err = capsys.readouterr()
    if rc == 2:
        if len(_lines(err)) != 1 or not err.startswith("analyze_bag: error: "):
            return f"analyze_bag rc 2 without one error line: {err!r}"
    elif rc in (0, 1):
        m = json.loads((case / "metrics.json").read_text())
        if rc == 1 and ("INCOMPLETE" not in out or m["complete"]):
            return f"analyze_bag rc 1 but not said incomplete: {out!r}"
        if rc == 0 and not m["complete"]:
            return "analyze_bag rc 0 for an incomplete run"
        if not (case / "csv").is_dir() or (plots and not (case / "plots").is_dir()):
            return "analyze_bag made no CSV or plots of what was read"
    else:
        return f"analyze_bag returned {rc}"
    rc = reindex.main([str(case / "bag")])
    out, err = capsys.readouterr()
    if rc == 2:
        if len(_lines(err)) != 1 or not err.startswith("reindex_bag: error: "):
            return f"reindex_bag rc 2 without one error line: {err!r}"
    elif rc == 0:
        if len(_lines(out)) != 1:
            return f"reindex_bag said more or less than one line: {out!r}"
        again = read_topics(case / "bag") if reread else None
        if again is not None and (again.truncated or again.damaged):
            return f"the reindexed bag is not whole: {again.note}"
    else:
        return f"reindex_bag returned {rc}"
    return ""


#: the campaign in four parts (one per kind of damage), which pytest-xdist runs side by side
FAMILIES = ("cut", "flipped", "zeroed", "metadata")


def _family(name: str) -> str:
    """The kind of damage a case of :func:`damages` is (one of :data:`FAMILIES`)."""
    if name.startswith("metadata"):
        return "metadata"
    return next(f for f in FAMILIES if f in name)


def test_every_damage_is_of_one_family() -> None:
    names = list(damages(bytes(8) + bytes((1,)) + bytes(8) + bytes(8) + bytes(8)))
    assert {_family(n) for n in names} == set(FAMILIES)


@pytest.mark.parametrize("family", FAMILIES)
def test_damaged_bags_are_read_as_far_as_they_go_and_never_end_in_a_traceback(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], family: str
) -> None:
    acc = np.sin(np.arange(N) * 2 * np.pi * 1.5 * 1e-3)
    src = make_run(tmp_path / "src", N, {"quarter_car/state": {"ddz_b": acc}}, compression="zstd")
    data = _mcap(src / "bag").read_bytes()
    every = damages(data)
    assert len(every) >= 150
    cases = {name: d for name, d in every.items() if _family(name) == family}
    bad: list[str] = []
    for i, (name, damage) in enumerate(cases.items()):
        case = tmp_path / f"c{i}"
        shutil.copytree(src, case)
        damage(case / "bag")
        try:
            # plots for the first case of each family (matplotlib is the slowest part of a case)
            why = _check_one(case, plots=i == 0, capsys=capsys, reread=i % 4 == 0)
        except BaseException:
            why = "traceback:\n" + traceback.format_exc(limit=-4)
        if why:
            bad.append(f"{name}: {why}")
        shutil.rmtree(case)
    assert not bad, f"{len(bad)} of {len(cases)} damaged bags:\n" + "\n".join(bad[:12])


def test_a_split_bag_with_a_part_missing_is_read_and_said(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    run = make_run(tmp_path / "r", 1_001, {}, compression="zstd", split_ns=300_000_000)
    parts = sorted((run / "bag").glob("*.mcap"))
    assert len(parts) >= 3
    parts[1].unlink()
    assert _check_one(run, plots=True, capsys=capsys) == ""
    m = json.loads((run / "metrics.json").read_text())
    assert m["bag_damaged"] and not m["complete"] and m["missing_ticks"] > 0
    assert "listed but missing: bag_1.mcap" in m["bag_note"]


def test_an_intact_bag_with_garbled_metadata_is_read_whole_and_reindexed(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    run = make_run(tmp_path / "r", N, {}, compression="zstd")
    (run / "bag" / "metadata.yaml").write_text("rosbag2_bagfile_information: [")
    bag = read_topics(run / "bag")
    assert bag.topics["quarter_car/state"]["tick"].size == N
    assert "metadata.yaml is not a rosbag2 metadata file" in bag.note
    assert reindex.main([str(run / "bag")]) == 0
    again = read_topics(run / "bag")
    assert again.note == "" or again.note is None
    assert again.topics["quarter_car/state"]["tick"].size == N
