"""The pacing policies with a fake clock (no ROS): when a node may compute sample k."""

from __future__ import annotations

from hil_runtime.pacing import (
    MAX_GAP_NS,
    POLL_NS,
    STARTUP_TICKS,
    AwakeTimer,
    Lockstep,
    PacedInput,
    Realtime,
)
from hil_runtime.ticks import TickInput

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


def _wait_polling(p: Lockstep, k: int, start_ns: int, until_ns: int, inputs: list) -> int:
    """Ask as the node does, waking when ``timeout_ns`` says; the time of the first yes."""
    t = start_ns
    while t <= until_ns:
        d = p.decide(k, t, inputs)
        if d.compute:
            return t
        timeout = p.timeout_ns(k, t, inputs)
        assert timeout is not None and 0 < timeout <= POLL_NS  # never a busy loop, never deaf
        t += timeout
    return -1


#: a sample past the start-up (no start-up grace for it)
K = STARTUP_TICKS + 2


def _running(a: PacedInput) -> Lockstep:
    """A lockstep pacing past the start-up: ``a`` delivered samples 0 .. K - 2, /clock is at
    K, sample K - 1 was computed at time 0; sample K waits for ``a``'s sample K - 1."""
    p = Lockstep(MS, lookahead_ticks=10, input_timeout_s=2.0, startup_grace_s=10.0)
    for j in range(K - 1):
        a.tick_input.add(j, 1.0)
    p.on_clock(K, 0)
    p.computed(0)
    return p


def test_lockstep_gives_up_on_a_silent_input_once_and_waits_again_once_it_speaks() -> None:
    (a,) = _inputs("a")
    p = _running(a)
    # waited for while it is silent (looking every POLL_NS), given up on after 2 s
    t = _wait_polling(p, K, 0, 10 * S, [a])
    assert 2 * S < t <= 2 * S + POLL_NS + MS and a.missing
    p.computed(t)
    d = p.decide(K + 1, t + 1, [a])  # missing: not waited for, not reported again
    assert d.compute and d.newly_missing == ()
    assert p.timeout_ns(K + 2, t + 1, [a]) is None
    a.tick_input.add(K + 1, 1.0)  # it speaks again (the input handler clears ``missing``)
    a.missing = False
    p.computed(t + 2)
    assert not p.decide(K + 3, t + 3, [a]).compute  # waited for again: K + 2 is not there


def test_lockstep_reports_the_input_it_gives_up_on() -> None:
    (a,) = _inputs("a")
    p = _running(a)
    t = 0
    while not (d := p.decide(K, t, [a])).compute:
        t += POLL_NS
    assert d.newly_missing == (a,) and 2 * S < t <= 2 * S + POLL_NS


def test_lockstep_a_stall_of_the_whole_machine_is_not_a_silent_input() -> None:
    """The host takes the vCPUs for 5 s: the node's next look comes 5 s after the last one.
    That gap counts as MAX_GAP_NS, so the input is still waited for; it is given up on only
    after 2 s of looking at it while awake."""
    (a,) = _inputs("a")
    p = _running(a)
    assert not p.decide(K, 50 * MS, [a]).compute
    assert not p.decide(K, 5 * S + 50 * MS, [a]).compute  # after the stall: still waiting
    assert not a.missing
    left = 2 * S - (50 * MS + MAX_GAP_NS)  # the waiting still to do, awake
    t = _wait_polling(p, K, 5 * S + 50 * MS, 20 * S, [a])
    assert 5 * S + 50 * MS + left < t <= 5 * S + 50 * MS + left + POLL_NS + MS
    assert a.missing


def test_awake_timer_caps_every_gap() -> None:
    w = AwakeTimer(cap_ns=200)
    w.reset(1000)
    assert w.look(1100) == 100
    assert w.look(5000) == 300  # a gap of 3900 counts as 200
    assert w.look(4000) == 300  # a clock that went back adds nothing
    w.reset(0)
    assert w.elapsed_ns == 0


def test_lockstep_start_up_grace_for_the_first_samples_of_a_chain() -> None:
    """An input that spoke its sample 0 (it needs no input) and then waits for a node upstream
    that is slow to start: its reader gets the start-up grace too, while k - 1 < STARTUP_TICKS
    and no longer."""
    p = Lockstep(MS, lookahead_ticks=10, input_timeout_s=2.0, startup_grace_s=10.0)
    (a,) = _inputs("a")
    p.on_clock(0, 0)
    a.tick_input.add(0, 1.0)
    p.computed(0)
    t = _wait_polling(p, 2, 0, 20 * S, [a])  # waits for sample 1: early
    assert 12 * S < t <= 12 * S + POLL_NS + MS
    for j in range(1, STARTUP_TICKS + 1):
        a.tick_input.add(j, 1.0)
    a.missing = False
    p.on_clock(STARTUP_TICKS + 2, 0)
    p.computed(0)
    t = _wait_polling(p, STARTUP_TICKS + 2, 0, 20 * S, [a])  # sample STARTUP_TICKS + 1: late
    assert 2 * S < t <= 2 * S + POLL_NS + MS


def test_lockstep_start_up_grace_for_an_input_that_never_spoke() -> None:
    p = Lockstep(MS, lookahead_ticks=10, input_timeout_s=2.0, startup_grace_s=10.0)
    (a,) = _inputs("a")
    p.on_clock(0, 0)
    p.computed(0)
    t = _wait_polling(p, 1, 0, 20 * S, [a])  # 2 s + 10 s grace
    assert 12 * S < t <= 12 * S + POLL_NS + MS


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


def test_realtime_wakes_ahead_but_computes_only_when_due() -> None:
    """wake_ahead: the loop stops sleeping that long before the due time, then looks again at
    once until the sample is due; it never computes early."""
    p = Realtime(MS, offset_ns=250_000, catchup_ticks=5, wake_ahead_ns=50_000)
    p.on_clock(0, 1_000_000_000)
    due = p.due_ns(3)
    assert p.timeout_ns(3, due - 400_000, []) == 350_000
    for now in (due - 50_000, due - 49_000, due - 1):
        assert p.timeout_ns(3, now, []) == 0
        assert not p.decide(3, now, []).compute
    assert p.decide(3, due, []).compute
    # without it, the sleep lasts to the due time
    q = Realtime(MS, offset_ns=250_000, catchup_ticks=5)
    q.on_clock(0, 1_000_000_000)
    assert q.timeout_ns(3, due - 400_000, []) == 400_000
