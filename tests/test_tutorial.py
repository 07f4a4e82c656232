"""docs/guides/controllers.md, the controller tutorial, run as written (issue 36): every
command of its sections 1-7 in a folder of the test's own, as a user in a fresh clone types
them (the repository's ``scripts/`` are the user's), and what the page says of each checked:
the plugin file's lockstep run equals the offline reference, the real-time run is retuned by
``ros2 param set`` from a second shell, the lab's C node records what the built-in skyhook
does, and the design's export runs by ``--params``."""

from __future__ import annotations

import json
import re
import subprocess
import time
from pathlib import Path

import pytest
import yaml
from test_graph import _assert_equals_reference

from hil_tools.analysis.runs import analyze
from hil_tools.bags.bagio import read_topics
from hil_tools.run.scenario import load

pytestmark = pytest.mark.graph
ROOT = Path(__file__).resolve().parents[1]
PAGE = ROOT / "docs" / "guides" / "controllers.md"


def blocks(page: str) -> dict[str, list[list[str]]]:
    """Each section's (``## N. ...``) code blocks: ``python`` as its text, ``bash`` as its
    commands, continuation lines joined."""
    out: dict[str, list[list[str]]] = {}
    for sec in re.split(r"^## ", page, flags=re.M)[1:]:
        title = sec.split("\n", 1)[0].split(".", 1)[0]
        for lang, body in re.findall(r"```(\w+)\n(.*?)```", sec, flags=re.S):
            if lang == "python":
                out.setdefault(title, []).append([body])
            elif lang == "bash":
                joined = body.replace("\\\n", " ")
                cmds = [c.strip() for c in joined.splitlines()]
                out.setdefault(title, []).append([c for c in cmds if c and c[0] != "#"])
    return out


def _sh(cmd: str, cwd: Path, timeout: float = 300) -> subprocess.CompletedProcess:
    assert cmd.startswith(("scripts/", "ros2 ")), cmd  # the page's commands are the repo's
    return subprocess.run(
        ["bash", "-c", f"{ROOT}/{cmd}" if cmd.startswith("scripts/") else cmd],
        cwd=cwd,
        capture_output=True,
        text=True,
        timeout=timeout,
    )


def _ok(cmd: str, cwd: Path) -> None:
    out = _sh(cmd, cwd)
    assert out.returncode == 0, (cmd, out.stdout[-2000:], out.stderr[-2000:])


def _while_running(cmd: str, later: str, cwd: Path, run: Path) -> subprocess.CompletedProcess:
    """``cmd`` in the background; ``later`` (a second shell's command) once the run's loop
    is going, until it succeeds (the node may not be discovered at once)."""
    bg = subprocess.Popen(
        ["bash", "-c", f"{ROOT}/{cmd}"], cwd=cwd, stdout=subprocess.PIPE, stderr=subprocess.PIPE
    )
    try:
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline and bg.poll() is None:
            logs = list((run / "logs").glob("*.log")) if (run / "logs").exists() else []
            if any("progress tick=" in p.read_text(errors="replace") for p in logs):
                break
            time.sleep(0.2)
        for _ in range(10):
            out = _sh(later, cwd, timeout=30)
            if out.returncode == 0 or bg.poll() is not None:
                break
            time.sleep(0.5)
    finally:
        _, err = bg.communicate(timeout=180)
    assert bg.returncode == 0, (cmd, err.decode()[-2000:])
    return out


def test_the_controller_tutorial_runs_as_written(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.chdir(tmp_path)  # the page's relative paths (the plugin file) for the reference
    b = blocks(PAGE.read_text(encoding="utf-8"))
    ((law,),) = b["1"]
    (tmp_path / law.split("\n", 1)[0].lstrip("# ").split(",")[0]).write_text(law)
    ((run2, report2),) = b["2"]  # section 2: the file plugin in lockstep, and its report
    _ok(run2, tmp_path)
    _ok(report2, tmp_path)
    mine = tmp_path / "runs" / "mine"
    _assert_equals_reference(read_topics(mine), load(str(mine / "scenario.yaml")))
    assert list((mine / "report").glob("*.png")), "the report's figures"
    params = (mine / "params" / "controller.yaml").read_text()
    assert "params:" in params and "k: -1750" in params  # the plugin's, as ROS reads them
    ((run3,),) = b["3"]  # section 3: the example package's entry point
    _ok(run3, tmp_path)
    (m3,) = analyze([tmp_path / "runs" / "gh"], None, plots=False)
    assert m3["controller"] == "plugin groundhook" and m3["complete"], m3["incomplete_because"]
    (run4,), (set4,) = b["4"]  # section 4: real time over the link, retuned from a second shell
    rt = tmp_path / "runs" / "rt"
    out = _while_running(run4, set4, tmp_path, rt)
    assert out.returncode == 0 and "Set parameter successful" in out.stdout, out.stderr
    (m4,) = analyze([rt], None, plots=False)
    assert [e for e in read_topics(rt).events if str(e["key"]).startswith("param_set:params.k@")]
    hour = ("fidelity", "real time not held")  # the machine's minute, not the plugin's
    assert all(w.startswith(hour) for w in m4["incomplete_because"]), m4["incomplete_because"]
    ((run6,),) = b["6"]  # section 6: the lab's C node in the controller's place
    _ok(run6, tmp_path)
    lab = tmp_path / "runs" / "lab"
    manifest = json.loads((lab / "manifest.json").read_text())
    assert manifest["commands"]["controller"][2:4] == ["lab_skyhook_c", "skyhook_node"]
    _assert_equals_reference(read_topics(lab), load(str(lab / "scenario.yaml")))
    ((design, run7),) = b["7"]  # section 7: design -> HiL in two commands
    _ok(design, tmp_path)
    _ok(run7, tmp_path)
    c = yaml.safe_load((tmp_path / "runs" / "designed" / "scenario.yaml").read_text())
    assert c["nodes"]["controller"]["controller"] == "static"
    assert c["nodes"]["controller"]["k_dz_b"] < -1000
