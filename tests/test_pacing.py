"""The pacing policies with a fake clock (no ROS): when a node may compute sample k."""

from __future__ import annotations

import pytest

from quarter_car_sim.runtime.pacing import Lockstep, PacedInput, Realtime
from quarter_car_sim.ticks import TickInput

MS = 1_000_000  # ns
S = 1_000 * MS


def _inputs(*names: str) -> list[PacedInput]:
    return [PacedInput(TickInput(n, 0.0)) for n in names]


def test_lockstep_waits_for_clock_then_for_every_input() -> None:
    p = Lockstep(MS, lookahead_ticks=10, input_timeout_s=2.0, startup_grace_s=10.0)
    a, b = _inputs("a", "b")
    assert not p.decide(0, 0, [a, b]).compute  # no /clock yet
    p.on_clock(0, 0)
    assert p.decide(0, 1, [a, b]).compute  # sample 0 needs sample -1: the initial values
    p.computed(1)
    assert not p.decide(1, 2, [a, b]).compute  # needs a and b at sample 0
    a.tick_input.add(0, 1.0)
    assert not p.decide(1, 3, [a, b]).compute
    b.tick_input.add(0, 1.0)
    assert p.decide(1, 4, [a, b]).compute


def test_lockstep_never_runs_more_than_the_lookahead_ahead_of_clock() -> None:
    p = Lockstep(MS, lookahead_ticks=3, input_timeout_s=2.0, startup_grace_s=0.0)
    p.on_clock(0, 0)
    assert p.decide(3, 0, []).compute
    assert not p.decide(4, 0, []).compute
    p.on_clock(1, 0)
    assert p.decide(4, 0, []).compute


def test_lockstep_gives_up_on_a_silent_input_once_and_takes_it_back() -> None:
    p = Lockstep(MS, lookahead_ticks=10, input_timeout_s=2.0, startup_grace_s=10.0)
    (a,) = _inputs("a")
    p.on_clock(0, 0)
    a.tick_input.add(0, 1.0)  # it has spoken: no start-up grace
    p.computed(0)
    assert p.decide(1, 0, [a]).compute
    p.computed(1 * S)
    assert not p.decide(2, 2 * S, [a]).compute  # 1 s silent: still waited for
    assert p.timeout_ns(2, 2 * S, [a]) == pytest.approx(1 * S + MS)  # wakes at the deadline
    d = p.decide(2, 3 * S + 1, [a])
    assert d.compute and d.newly_missing == (a,) and a.missing
    p.computed(3 * S + 1)
    d = p.decide(3, 3 * S + 2, [a])  # missing: not waited for, not reported again
    assert d.compute and d.newly_missing == ()
    assert p.timeout_ns(4, 3 * S + 2, [a]) is None


def test_lockstep_start_up_grace_for_an_input_that_never_spoke() -> None:
    p = Lockstep(MS, lookahead_ticks=10, input_timeout_s=2.0, startup_grace_s=10.0)
    (a,) = _inputs("a")
    p.on_clock(0, 0)
    p.computed(0)
    assert not p.decide(1, 5 * S, [a]).compute  # 2 s + 10 s grace
    assert p.decide(1, 12 * S + 1, [a]).compute


def test_realtime_is_due_at_epoch_plus_k_dt_plus_offset_and_reports_lateness() -> None:
    p = Realtime(MS, offset_ns=250_000, catchup_ticks=5)
    assert not p.decide(0, 10 * S, []).compute  # no epoch without /clock
    p.on_clock(5, 100 * MS + 5 * MS + 40_000)  # /clock 5 arrived 40 us after it was sent
    p.on_clock(10, 100 * MS + 10 * MS + 10_000)  # a faster delivery: the better epoch
    assert p.epoch_ns == 100 * MS + 10_000
    due = p.due_ns(20)
    assert due == 100 * MS + 10_000 + 20 * MS + 250_000
    assert not p.decide(20, due - 1, []).compute
    assert p.timeout_ns(20, due - 300, []) == 300
    d = p.decide(20, due + 30_000, [])
    assert d.compute and d.late_ns == 30_000 and not d.hold
    d = p.decide(20, due + 5 * MS, [])
    assert d.compute and d.hold  # 5 samples behind: catch up without publishing


def test_realtime_takes_inputs_lazily_lockstep_does_not() -> None:
    assert Realtime(MS, 0, 1).lazy_inputs and not Lockstep(MS, 1, 1.0, 0.0).lazy_inputs
