"""The paper's numbers and the model's rows are named by the metric schema."""

from __future__ import annotations

import dataclasses

from airspring_graph import metrics
from airspring_graph.paper import PAPER_HIL, ModelRow, format_table


def test_model_row_fields_are_the_metrics_of_the_schema() -> None:
    names = [f.name for f in dataclasses.fields(ModelRow)]
    assert names[0] == "controller"
    assert names[1:] == [m.name for m in ModelRow.METRICS]
    assert all(metrics.BY_NAME[m.name] is m for m in ModelRow.METRICS)


def test_paper_figures_are_keyed_by_metric_names() -> None:
    for controller, figures in PAPER_HIL.items():
        assert set(figures) == {metrics.BODY_ACC_STD.name, metrics.BODY_ACC_PEAK.name}, controller


def test_format_table_states_the_paper_beside_the_model() -> None:
    rows = [
        ModelRow(c, 1.0 + i, 0.2, 0.05, 0.01, 40.0 * i, 3.0 - i)
        for i, c in enumerate(("passive", "skyhook", "preview"))
    ]
    lines = format_table(rows).splitlines()
    assert len(lines) == 2 + len(rows)
    assert lines[2].endswith("| reference")
    assert lines[3].endswith("| -23 %, -10 %")
    assert lines[4].endswith("| -36 %, <-50 %")
