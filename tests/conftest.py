"""Shared fixtures. The tests run in the environment of env.sh (scripts/test sets it up)."""

from __future__ import annotations

import os
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
if os.environ.get("PYTEST_XDIST_WORKER"):
    # the pure suite runs one pytest-xdist worker per core: OpenBLAS's own threads (one per
    # core in each worker, spinning between calls) would book each core twice. Measured here:
    # the bag damage fuzz took 47 s of CPU in 30 s with them, 25 s of CPU in 27 s without.
    # Set before numpy is first imported (the test modules'); the graph suite is left as is.
    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import re  # noqa: E402
import subprocess  # noqa: E402

import pytest  # noqa: E402

#: What marks a command as a ROS process: a ``ros2`` verb that joins the graph, the
#: orchestrator or the demo, or Python code that makes a DDS participant.
_ROS_COMMAND = re.compile(
    r"\bros2\s+(run|topic|node|param|service|bag|launch)\b"
    r"|run_scenario|scripts/demo|rclpy\.init|create_node"
)


def _is_ros_command(args: object) -> bool:
    words = [str(a) for a in args] if isinstance(args, list | tuple) else [str(args)]
    return _ROS_COMMAND.search(" ".join(words)) is not None


class UnmarkedGraphTestError(AssertionError):
    """A test without the ``graph`` marker started a ROS process or a DDS participant."""


@pytest.fixture(autouse=True)
def _markers_tell_the_truth(
    request: pytest.FixtureRequest, monkeypatch: pytest.MonkeyPatch
) -> None:
    """The pure suite (``-m "not graph"``) starts no ROS process and no DDS participant: a
    test without the ``graph`` marker that does fails, naming what it started (issue 23)."""
    if request.node.get_closest_marker("graph") is not None:
        return
    name = request.node.nodeid
    real_init = subprocess.Popen.__init__

    def guarded_init(self: subprocess.Popen, args: object, *a: object, **kw: object) -> None:
        if _is_ros_command(args):
            raise UnmarkedGraphTestError(
                f"{name} starts a ROS process ({args!r}) but has no @pytest.mark.graph"
            )
        real_init(self, args, *a, **kw)  # type: ignore[arg-type]

    monkeypatch.setattr(subprocess.Popen, "__init__", guarded_init)
    try:
        import rclpy
    except ImportError:  # pragma: no cover - rclpy is in the environment
        return

    def guarded_rclpy_init(*_a: object, **_kw: object) -> None:
        raise UnmarkedGraphTestError(f"{name} calls rclpy.init (DDS) but has no @pytest.mark.graph")

    monkeypatch.setattr(rclpy, "init", guarded_rclpy_init)
