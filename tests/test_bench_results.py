"""bench/RESULTS.md is generated (tools/bench_results.py): it is what the benches' JSON files
render now, every bench/*.json file has its section, and a file without a renderer of its own
gets the generic one (its top-level scalar fields), checked on a synthetic file. Pure: no bench,
no run, only the JSON files read."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from pathload import load

ROOT = Path(__file__).resolve().parents[1]
BENCH = ROOT / "bench"


br = load(ROOT / "tools" / "bench_results.py")


def _first_difference(a: str, b: str) -> str:
    for i, (x, y) in enumerate(zip(a.splitlines(), b.splitlines(), strict=False), start=1):
        if x != y:
            return f"line {i}: {x[:80]!r} in the file, {y[:80]!r} rendered"
    return f"{len(a.splitlines())} lines in the file, {len(b.splitlines())} rendered"


def test_results_md_is_what_the_json_renders() -> None:
    current = (BENCH / "RESULTS.md").read_text(encoding="utf-8")
    rendered = br.render(BENCH)
    assert current == rendered, (
        "bench/RESULTS.md is not what bench/*.json renders (a JSON file changed, or the page "
        f"was edited by hand): run `python tools/bench_results.py`; "
        f"{_first_difference(current, rendered)}"
    )


def test_every_bench_json_has_a_section() -> None:
    page = (BENCH / "RESULTS.md").read_text(encoding="utf-8")
    names = sorted(p.name for p in BENCH.glob("*.json"))
    assert names, "no bench/*.json"
    missing = [n for n in names if page.count(f"\nFile: `bench/{n}`; ") != 1]
    assert missing == [], f"no section (or several) for {missing}"
    assert page.count("\n## ") == len(names)


def test_every_bench_json_has_a_renderer_of_its_own() -> None:
    """The generic section is the fallback for a new bench, not for the known ones."""
    names = sorted(p.name for p in BENCH.glob("*.json"))
    assert [n for n in names if n not in br.RENDERERS] == []


def test_the_page_says_it_is_generated_and_points_to_the_history() -> None:
    page = br.render(BENCH)
    head = page.split("\n## ")[0]
    assert "`python tools/bench_results.py`" in head and "do not edit" in head
    assert "[HISTORY.md](HISTORY.md)" in head
    assert (BENCH / "HISTORY.md").is_file()


SYNTHETIC = {
    "date": "2027-01-02 03:04",
    "argv": "--seconds 5",
    "seconds": 21.98,
    "ok": True,
    "missing": None,
    "label": "a | b",
    "runs": [{"cpu_us": 496}],
    "floor": {"p99_us": 30.0},
}


@pytest.fixture
def bench(tmp_path: Path) -> Path:
    (tmp_path / "zz_new.json").write_text(json.dumps(SYNTHETIC), encoding="utf-8")
    (tmp_path / "undated.json").write_text(json.dumps([1, 2]), encoding="utf-8")
    return tmp_path


def _section(page: str, name: str) -> str:
    start = page.index(f"File: `bench/{name}`")
    end = page.find("\n## ", start)
    return page[start : end if end >= 0 else None]


def test_a_json_without_a_renderer_gets_the_generic_section(bench: Path) -> None:
    page = br.render(bench)
    sec = _section(page, "zz_new.json")
    assert sec.startswith("File: `bench/zz_new.json`; date: 2027-01-02 03:04.")
    assert "## zz_new (no renderer of its own)" in page
    for row in (
        "| `seconds` | 21.98 |",
        "| `ok` | true |",
        "| `missing` | null |",
        "| `label` | a \\| b |",
        "| `argv` | --seconds 5 |",
    ):
        assert row in sec, row
    assert "Not shown (lists and objects): `runs`, `floor`" in sec
    assert "the arguments it records: `--seconds 5`" in sec
    assert "`zz_new.json`: zz_new (no renderer of its own)" in page  # the list of sections


def test_a_json_without_a_date_says_so(bench: Path) -> None:
    sec = _section(br.render(bench), "undated.json")
    assert sec.startswith("File: `bench/undated.json`; date not recorded.")
    assert "Not a JSON object but a list" in sec


def test_the_output_is_deterministic_and_sorted(bench: Path) -> None:
    page = br.render(bench)
    assert page == br.render(bench)
    assert page.index("bench/undated.json") < page.index("bench/zz_new.json")
    assert page.endswith("\n") and not page.endswith("\n\n")


def test_check_mode_fails_on_a_stale_page_and_passes_once_written(bench: Path) -> None:
    out = bench / "RESULTS.md"
    assert br.main(["--check", "--bench", str(bench)]) == 1
    assert br.main(["--bench", str(bench)]) == 0
    assert out.read_text(encoding="utf-8") == br.render(bench)
    assert br.main(["--check", "--bench", str(bench)]) == 0


def test_a_renderer_that_cannot_read_its_file_names_it(tmp_path: Path) -> None:
    (tmp_path / "rig_server.json").write_text(json.dumps({"rounds": [{}]}), encoding="utf-8")
    with pytest.raises(br.RenderError, match=r"bench/rig_server\.json"):
        br.render(tmp_path)
