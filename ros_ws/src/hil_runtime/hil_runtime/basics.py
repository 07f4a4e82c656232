"""What the models and the runtime share (pure): the error of a bad parameter and the sample
time. :mod:`quarter_car_sim.models` gives both under its own name too."""

from __future__ import annotations


class ParameterError(ValueError):
    """A model parameter is outside its physical range."""


SAMPLE_TIME_S: float = 1e-3
"""The HiL sampling time of the paper (section 5): 1 ms."""
