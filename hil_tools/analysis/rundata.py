"""A run folder read: its scenario, bag, status and timing (``RunData``, ``load_run``), and the
plain facts of it every analysis needs (its window, F_W0, its size).
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import yaml

from hil_tools.bags.bagio import BagData, read_topics
from hil_tools.bags.bagscan import bag_info
from hil_tools.run.scenario import Scenario, from_dict
from quarter_car_sim.models import SAMPLE_TIME_S

if TYPE_CHECKING:
    pass


DT = SAMPLE_TIME_S


#: metrics.json: how the bag was read, in one line ("" when it was read whole)
BAG_NOTE = "bag_note"


def static_wheel_load(sc: Scenario) -> float:
    """F_W0 = (m_B + m_W) g of the scenario's plant [N]."""
    from quarter_car_sim.models.quarter_car import QuarterCarParams

    plant = sc.nodes.get("plant", {})
    return QuarterCarParams(
        **{k: float(plant[k]) for k in ("m_b", "m_w") if k in plant}
    ).static_wheel_load_n


@dataclass
class RunData:
    path: Path
    scenario: Scenario
    bag: BagData
    status: dict[str, Any]
    timing: dict[str, Any]

    @property
    def n_ticks(self) -> int:
        return self.scenario.n_ticks


#: Loop messages above which a bag is analysed in one streaming pass (hil_tools.analysis.stream):
#: metrics only, bounded memory; below it, in memory with CSV and plots.
STREAM_THRESHOLD = 3_000_000


def message_count(bag: Path) -> int:
    """Messages in a bag, from its metadata (0 when it has none, a truncated bag, or one that
    cannot be read: the bag's reader then says what it found)."""
    meta = bag / "metadata.yaml"
    if not meta.is_file():
        return 0
    info, _why = bag_info(meta)
    return 0 if info is None else int(info["message_count"])


class RunFolderError(ValueError):
    """A file of a run folder that cannot be read (said with its path)."""


def read_json(path: Path) -> dict[str, Any]:
    """A run's JSON file as a mapping ({} when it is not there)."""
    if not path.is_file():
        return {}
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (ValueError, UnicodeDecodeError) as exc:
        raise RunFolderError(f"{path}: not valid JSON ({exc})") from None
    if not isinstance(data, dict):
        raise RunFolderError(f"{path}: expected a JSON object, got {type(data).__name__}")
    return data


def load_run(path: str | Path, read_bag: bool = True) -> RunData:
    path = Path(path)
    if not (path / "scenario.yaml").is_file():
        raise FileNotFoundError(f"{path} is not a run folder (no scenario.yaml)")
    try:
        sc_data = yaml.safe_load((path / "scenario.yaml").read_text(encoding="utf-8"))
    except (yaml.YAMLError, UnicodeDecodeError) as exc:
        raise RunFolderError(f"{path / 'scenario.yaml'}: not valid YAML ({exc})") from None
    sc = from_dict(sc_data, str(path))
    status = read_json(path / "status.json") or {
        "status": "unknown (no status.json: the orchestrator did not finish)"
    }
    timing = read_json(path / "timing.json")
    from hil_tools.bags.bagio import BagData

    bag = read_topics(path / "bag") if read_bag else BagData(path=path / "bag", truncated=False)
    return RunData(path, sc, bag, status, timing)


def series(run: RunData, topic: str, field: str) -> tuple[np.ndarray, np.ndarray]:
    cols = run.bag.topics.get(topic)
    if cols is None:
        return np.zeros(0, dtype=int), np.zeros(0)
    order = np.argsort(cols["tick"], kind="stable")
    return cols["tick"][order].astype(int), cols[field][order].astype(float)


def window(run: RunData) -> tuple[int, int]:
    """Analysis window [k0, k1] in ticks: after the scenario's transient, to the end."""
    return round(run.scenario.transient_s / DT), run.n_ticks
