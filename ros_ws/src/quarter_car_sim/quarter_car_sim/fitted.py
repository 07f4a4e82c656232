"""Fitted component models (``scripts/identify``'s model files) carried into the linear model
of the design tools and of the analysis, in place of the paper's (pure; docs,
"Characterize before HiL").

* the actuator file (``actuator.yaml``): G_Act(s) = num / den in place of eq. (8);
* the spring file (``spring.yaml``): its linear stiffness in place of c = 10 000 N/m (the mean
  storage stiffness Re K* over the tested grid, or with ``amplitude_mm`` the one measured at
  the nearest tested amplitude: the air spring's friction makes it stiffer at small
  amplitudes, so choose the amplitude the HiL runs will see, e.g. their sigma of z).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from .models import ParameterError


@dataclass(frozen=True)
class FittedModels:
    """What replaces the paper's models (None: the paper's), and where it came from."""

    g_act: tuple[tuple[float, ...], tuple[float, ...]] | None = None
    stiffness_n_per_m: float | None = None
    sources: tuple[str, ...] = ()

    @property
    def any(self) -> bool:
        return self.g_act is not None or self.stiffness_n_per_m is not None

    def describe(self) -> str:
        """One line for a report: which models."""
        parts = []
        if self.g_act is not None:
            num, den = self.g_act
            parts.append(f"G_Act fitted (DC gain {num[-1] / den[-1]:.4f})")
        if self.stiffness_n_per_m is not None:
            parts.append(f"c fitted ({self.stiffness_n_per_m:.0f} N/m)")
        return ", ".join(parts) + (f" from {', '.join(self.sources)}" if self.sources else "")

    def node_overrides(self) -> dict[str, dict[str, Any]]:
        """The node parameters that put these models in the graph's linear model."""
        out: dict[str, dict[str, Any]] = {}
        if self.g_act is not None:
            out["actuator_valve"] = {
                "g_act_num": ", ".join(repr(c) for c in self.g_act[0]),
                "g_act_den": ", ".join(repr(c) for c in self.g_act[1]),
            }
        if self.stiffness_n_per_m is not None:
            out["bridge"] = {"stiffness_n_per_m": self.stiffness_n_per_m}
            out["plant"] = {"c_s": self.stiffness_n_per_m}  # the sim mode's spring
        return out


def _read(path: str | Path, model: str) -> dict[str, Any]:
    p = Path(path)
    if not p.is_file():
        raise ParameterError(f"model file {p} does not exist")
    try:
        doc = yaml.safe_load(p.read_text(encoding="utf-8"))
    except yaml.YAMLError as exc:
        raise ParameterError(f"{p}: not valid YAML ({exc})") from None
    if not isinstance(doc, dict) or doc.get("model") != model:
        raise ParameterError(f"{p}: not an {model} model file (scripts/identify writes them)")
    return doc


def load_actuator(path: str | Path) -> tuple[tuple[float, ...], tuple[float, ...]]:
    doc = _read(path, "actuator")
    try:
        num = tuple(float(c) for c in doc["num"])
        den = tuple(float(c) for c in doc["den"])
    except (KeyError, TypeError, ValueError):
        raise ParameterError(f"{path}: needs the lists num and den") from None
    if len(num) >= len(den) or not den or den[0] == 0:
        raise ParameterError(f"{path}: G_Act must be strictly proper")
    if np.any(np.roots(den).real >= 0):
        raise ParameterError(f"{path}: G_Act is not stable")
    return num, den


def load_spring(path: str | Path, amplitude_mm: float | None = None) -> float:
    doc = _read(path, "air_spring")
    lin = doc.get("linear") or {}
    if amplitude_mm is None:
        c = lin.get("stiffness_n_per_m")
    else:
        by = {float(k): float(v) for k, v in (lin.get("stiffness_by_amplitude_mm") or {}).items()}
        if not by:
            raise ParameterError(f"{path}: no stiffness by amplitude")
        c = by[min(by, key=lambda a: abs(a - amplitude_mm))]
    if not isinstance(c, int | float) or not c > 0:
        raise ParameterError(f"{path}: no positive linear stiffness")
    return float(c)


def load(
    actuator: str | Path | None = None,
    spring: str | Path | None = None,
    amplitude_mm: float | None = None,
) -> FittedModels:
    """The fitted models of the given files (none given: the paper's)."""
    return FittedModels(
        load_actuator(actuator) if actuator else None,
        load_spring(spring, amplitude_mm) if spring else None,
        tuple(str(p) for p in (actuator, spring) if p),
    )
