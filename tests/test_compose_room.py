"""The composed real-time loop keeps its housekeeping (the nodes' diagnostics) and the
recorder's step out of the gap just before a node is due (issue 34: they took up to a
millisecond and held the bridge's send back)."""

from __future__ import annotations

from airspring_compose.compose import HOUSE_SLACK_NS, has_room


def test_no_room_just_before_a_node_is_due() -> None:
    now = 10_000_000
    assert not has_room(now + 1, now)
    assert not has_room(now + HOUSE_SLACK_NS - 1, now)


def test_room_in_the_gap_and_when_behind_or_idle() -> None:
    now = 10_000_000
    assert has_room(now + HOUSE_SLACK_NS, now)  # the gap after the plant
    assert has_room(now + 400_000, now)
    assert has_room(now, now)  # a node due now: the graph is behind, they get their turn
    assert has_room(now - 5_000_000, now)
    assert has_room(None, now)  # no node has a due time (before the epoch, at the end)
    assert not has_room(now + 50, now, slack_ns=100) and has_room(now + 100, now, slack_ns=100)
