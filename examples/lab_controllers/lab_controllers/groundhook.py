"""Hybrid sky-/groundhook control of the active air spring: a lab's own law as a plugin.

    u = k_sky * dz_B + k_ground * (dz_B - dz_W)

Skyhook (``k_sky``) damps the body against the sky (ride comfort), groundhook (``k_ground``)
damps the relative velocity (dz = dz_B - dz_W) and so the wheel's motion (road holding):
the trade-off of the paper's Fig. 8 as two gains. With ``k_ground = 0`` it is the paper's
skyhook. Run it with::

    scripts/run_scenario stochastic-passive-hil --out runs/gh \\
        --set controller.plugin=groundhook --set controller.params.k_ground=-500
"""

from __future__ import annotations

from typing import Any

from hil_runtime.params import Param

#: The paper's skyhook gain (section 4) [N s/m].
PAPER_SKYHOOK = -1750.0


class Groundhook:
    """The plugin: built with its parameters, stepped once per sample."""

    #: validated and declared by the controller node as params.k_sky, params.k_ground
    PARAMS = (
        Param(
            "k_sky",
            float,
            PAPER_SKYHOOK,
            "skyhook gain on dz_B",
            "N s/m",
            -1e5,
            0.0,
            tunable=True,
        ),
        Param(
            "k_ground",
            float,
            0.0,
            "groundhook gain on dz_B - dz_W",
            "N s/m",
            -1e5,
            0.0,
            tunable=True,
        ),
    )

    def __init__(self, params: dict[str, Any]) -> None:
        self.params = params
        self.k_sky = float(params.get("k_sky", PAPER_SKYHOOK))
        self.k_ground = float(params.get("k_ground", 0.0))

    def retune(self, name: str, value: float) -> None:
        setattr(self, name, float(value))

    def step(self, k: int, m: Any) -> float:
        """u [N] before the limit, from the measurements of sample k-1."""
        return self.k_sky * m.dz_b + self.k_ground * (m.dz_b - m.dz_w)

    def state_space(self) -> Any:
        """The static law as a state-space controller (no states), for design_controller
        evaluate's sigmas by Lyapunov."""
        import numpy as np

        from suspension_controller.control import StateSpaceController

        return StateSpaceController(
            np.zeros((0, 0)),
            np.zeros((0, 2)),
            np.zeros((1, 0)),
            np.array([[self.k_sky + self.k_ground, -self.k_ground]]),
            ("dz_b", "dz_w"),
        )
