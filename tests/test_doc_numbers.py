"""Measured numbers come from the benches' JSON (docs/_ext/bench_numbers.py): README.md, which
no Sphinx build reads, goes through the detector the docs build runs on every page, every
{bench} role of the pages names a value of bench/*.json, and the resolver and the detector
themselves are checked on a synthetic JSON file and page."""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest
from pathload import load

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"
PAGES = sorted(p for p in (ROOT / "docs").rglob("*.md") if "_build" not in p.parts)


bn = load(ROOT / "docs" / "_ext" / "bench_numbers.py")


def test_the_readme_quotes_no_measured_number_without_a_source() -> None:
    """GitHub renders no role: the README points to the docs pages for what was measured, and a
    constant carries ``<!--constant-->`` right before it."""
    findings = bn.unsourced(README.read_text(encoding="utf-8"))
    assert findings == [], "README.md: " + "; ".join(map(str, findings))


def test_the_readme_has_no_role() -> None:
    text = README.read_text(encoding="utf-8")
    assert re.findall(r"\{(?:bench|constant)\}`|```\{record\}", text) == []


@pytest.mark.parametrize("page", PAGES, ids=lambda p: p.relative_to(ROOT / "docs").as_posix())
def test_every_bench_role_of_a_page_names_a_value(page: Path) -> None:
    errors = []
    for match in re.finditer(r"\{bench\}`([^`]+)`", page.read_text(encoding="utf-8")):
        try:
            bn.lookup(ROOT / "bench", match.group(1))
        except bn.BenchError as err:
            errors.append(f"{match.group(1)}: {err}")
    assert errors == []


# -- the resolver, on a file of its own -------------------------------------------------------

RUNS = {
    "date": "2026-12-22 00:06",
    "seconds": 21.98,
    "runs": [
        {"label": "composed, c", "round": 1, "cpu_us": 496, "late": 0.00068, "rtt": "560.0"},
        {"label": "composed, c", "round": 2, "cpu_us": 534, "late": 0.0036, "rtt": "675.0"},
        {"label": "one process per node, c", "round": 1, "cpu_us": 1496, "late": 0.0021},
    ],
    "floor": {"samples": 60000, "over_1ms": 4496, "p99_us": 30014.97},
    "after_1": {"cpu_s": {"plant": 0.32, "bridge": 0.35}},
    "after_2": {"cpu_s": {"plant": 0.33, "bridge": 0.39}},
    "band_hz": [980.0, 1020.0],
    "profile": {"samples": 8000, "plant": {"main": {"cpu_us": 117}, "dds.ev": {"cpu_us": 8}}},
}


@pytest.fixture
def bench(tmp_path: Path) -> Path:
    (tmp_path / "runs.json").write_text(json.dumps(RUNS), encoding="utf-8")
    (tmp_path / "broken.json").write_text("{", encoding="utf-8")
    return tmp_path


@pytest.mark.parametrize(
    ("role", "shown"),
    [
        ("runs.json:seconds:.1f", "22.0"),
        ("runs.json:seconds", "21.98"),
        ("runs.json:runs[0].cpu_us", "496"),
        ("runs.json:runs[-1].cpu_us:_d", "1\u00a0496"),
        ("runs.json:runs[label=composed, c][round=2].cpu_us", "534"),
        ("runs.json:range(runs[label=composed*].cpu_us):d", "496-534"),
        ("runs.json:range(runs[round=1].late):.2%", "0.07-0.21"),
        ("runs.json:max(runs[*].cpu_us):_d", "1\u00a0496"),
        ("runs.json:mean(runs[label=composed, c].cpu_us):.0f", "515"),
        ("runs.json:count(runs[*])", "3"),
        ("runs.json:range(runs[label=composed*].rtt):.0f", "560-675"),
        ("runs.json:floor.over_1ms / floor.samples:.1%", "7.5"),
        ("runs.json:floor.p99_us / 1000:.0f", "30"),
        ("runs.json:range(after_*.cpu_s[*]):.2f", "0.32-0.39"),
        ("runs.json:range(band_hz):_.0f", "980-1\u00a0020"),
        ("runs.json:sum(profile[*][main=*][*].cpu_us)", "125"),
        ('runs.json:profile.plant["dds.ev"].cpu_us', "8"),
    ],
)
def test_a_role_renders_its_value(bench: Path, role: str, shown: str) -> None:
    assert bn.lookup(bench, role) == (shown, bench / role.split(":")[0])


@pytest.mark.parametrize(
    "role",
    [
        "runs.json:nope",  # no such key
        "runs.json:runs[7].cpu_us",  # no such element
        "runs.json:runs[label=composed, python].cpu_us",  # selects nothing
        "runs.json:runs[*].cpu_us",  # several values, no reducer
        "runs.json:runs",  # a list, not a value
        "runs.json:runs[0].label:.1f",  # a format that does not apply
        "runs.json:median(runs[*].label)",  # not numbers
        "runs.json:mode(runs[*].cpu_us)",  # no such reducer
        "runs.json:seconds / floor.nope",  # an operand that names nothing
        "runs.json:seconds:q",  # no such format
        "missing.json:seconds",  # no such file
        "../runs.json:seconds",  # not a file in the bench folder
        "broken.json:seconds",  # not JSON
        "runs.json",  # no path
    ],
)
def test_a_role_that_names_no_value_is_an_error(bench: Path, role: str) -> None:
    with pytest.raises(bn.BenchError):
        bn.lookup(bench, role)


# -- the detector ------------------------------------------------------------------------------

PAGE = """# A page

Pareto in 31.7 s, a publish 80-118 / 22-39 us, and 998-1 001 Hz; lockstep 2.46x real time,
{bench}`pareto.json:seconds:.1f` s and {bench}`a.json:x` / 696 us (half sourced), the
{constant}`1 ms` period, a 250 ms timeout, <!--constant-->20 samples, p99 1.05-1.1
ms over a line break, 0.5 %.
Issue 34 on 2026-12-22 at 22:45, eq. (10), `duration_s=60 s` in code, x86_64, 1/2.25, p99.
{math}`5 s` is math; {const}`3 s` is the Python domain's role; {ref}`the 4 s run <x>`.

| run | CPU |
|---|---|
| composed | 205 us ({bench}`r.json:rtf:.1f`x) |

```bash
scripts/run_bench --seconds 600   # 10 s here
```

```{note}
:class: 40 s
Inside a note 12 MiB counts.
```

```{record} 2026-12-19, a sitting of its own
1 140 s of wall time, on the record.
```

<!-- spec:params-loop -->
| `input_timeout_s` | 2 | s | lockstep: paced at 1 kHz |
<!-- /spec:params-loop -->

% a comment: 5 ms
A wrapped share of {bench}`a.json:x:.1%`
% of the samples.
"""


def test_the_detector_reports_each_unsourced_number_and_only_those() -> None:
    found = [(f.line, f.text) for f in bn.unsourced(PAGE)]
    assert found == [
        (3, "31.7 s"),
        (3, "80-118 / 22-39 us"),
        (3, "998-1 001 Hz"),
        (3, "2.46x"),
        (4, "{bench} / 696 us"),
        (5, "250 ms"),
        (5, "1.05-1.1 ms"),
        (6, "0.5 %"),
        (8, "3 s"),
        (8, "4 s"),
        (12, "205 us"),
        (20, "12 MiB"),
        (33, "% of the samples."),
    ]
    assert "MyST drops it" in bn.unsourced(PAGE)[-1].problem
