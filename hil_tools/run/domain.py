"""A run's own ROS domain: a lease on a free ROS_DOMAIN_ID (a lock file per domain, so that runs in
parallel never share one) and the environment a run's processes get on it, with the Fast DDS
profile.
"""

from __future__ import annotations

import fcntl
import os
import random
import tempfile
from pathlib import Path
from typing import IO

ROOT = Path(__file__).resolve().parents[2]  # the repository (hil_tools/<role>/<module>.py)


DOMAIN_RANGE = range(1, 101)


#: the largest ROS_DOMAIN_ID (Fast DDS's port mapping on Linux)
MAX_DOMAIN_ID = 232


class RunError(RuntimeError):
    """The run could not be done; the message says why."""


class DomainLease:
    """An exclusive ROS_DOMAIN_ID for one run (lock files, so parallel runs never share one)."""

    def __init__(self, preferred: int | None = None) -> None:
        lock_dir = Path(tempfile.gettempdir()) / "airspring-hil-domains"
        lock_dir.mkdir(exist_ok=True)
        ids = list(DOMAIN_RANGE)
        random.SystemRandom().shuffle(ids)
        if preferred is not None:
            if not 0 <= preferred <= MAX_DOMAIN_ID:
                raise RunError(f"ROS_DOMAIN_ID must be 0 ... {MAX_DOMAIN_ID}, got {preferred}")
            ids = [preferred]
        self.domain_id = -1
        self._fh: IO[str] | None = None
        for i in ids:
            fh = open(lock_dir / f"{i}.lock", "w")  # noqa: SIM115 - held for the lease
            try:
                fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except OSError:
                fh.close()
                continue
            self.domain_id, self._fh = i, fh
            break
        if self._fh is None and preferred is not None:
            raise RunError(f"ROS_DOMAIN_ID {preferred} is held by another run on this machine")
        if self._fh is None:
            raise RunError(f"no free ROS_DOMAIN_ID in {DOMAIN_RANGE}")

    def release(self) -> None:
        if self._fh is not None:
            fcntl.flock(self._fh, fcntl.LOCK_UN)
            self._fh.close()
            self._fh = None


#: The Fast DDS default profile of a run (config/fastdds_profile.xml: why, in the file).
FASTDDS_PROFILE = ROOT / "config" / "fastdds_profile.xml"


def ros_env(domain_id: int) -> dict[str, str]:
    env = dict(os.environ)
    env["ROS_DOMAIN_ID"] = str(domain_id)
    # the user's own Fast DDS profile wins
    env.setdefault("FASTRTPS_DEFAULT_PROFILES_FILE", str(FASTDDS_PROFILE))
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    env.setdefault("RMW_IMPLEMENTATION", "rmw_fastrtps_cpp")
    env["PYTHONUNBUFFERED"] = "1"
    return env
