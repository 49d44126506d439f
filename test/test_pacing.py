"""
Pure pacing logic: absolute deadlines (no drift), re-anchoring, lateness statistics.

Time is injected (integers of nanoseconds), so these are exact: tolerances are 0 ns except
where a float-to-ns rounding of at most 1 ns is allowed.
"""
import math

from forrocket_ros.simulation.pacing import LatenessStats, NS_PER_S, Pacer, percentile, sleep_until
import pytest


@pytest.mark.parametrize('rtf, period', [(1.0, 0.001), (2.0, 0.001), (0.5, 0.004), (7.3, 0.02)])
def test_deadlines_are_absolute_and_do_not_drift(rtf, period):
    pacer = Pacer(real_time_factor=rtf)
    t0 = 123_456_789
    pacer.anchor(0.0, t0)
    # one million ticks: deadline_k = t0 + k * period / rtf, to within 1 ns of rounding,
    # whatever the lateness of earlier ticks (the pacer keeps no running sum)
    for k in (1, 10, 999, 10_000, 1_000_000):
        t = k * period
        expected = t0 + k * period / rtf * NS_PER_S
        assert abs(pacer.deadline_ns(t) - expected) <= 1


def test_late_steps_do_not_shift_later_deadlines():
    pacer = Pacer(1.0, max_lag=0.25)
    pacer.anchor(0.0, 0)
    # step 1 is 3 ms late: the deadline of step 2 is still 2 ms
    assert pacer.next_deadline(0.001, 4_000_000) == 1_000_000
    assert pacer.next_deadline(0.002, 4_100_000) == 2_000_000
    assert pacer.resyncs == 0


def test_hopelessly_late_step_reanchors():
    pacer = Pacer(1.0, max_lag=0.25)
    pacer.anchor(0.0, 0)
    now = int(0.5 * NS_PER_S)
    assert pacer.next_deadline(0.001, now) == now      # 499 ms late > 250 ms: resync
    assert pacer.resyncs == 1
    assert pacer.next_deadline(0.002, now) == now + 1_000_000


def test_rtf_change_keeps_time_continuous():
    pacer = Pacer(1.0)
    pacer.anchor(0.0, 0)
    pacer.set_real_time_factor(4.0, 1.0, 1_000_000_000)
    assert pacer.deadline_ns(1.0) == 1_000_000_000
    assert pacer.deadline_ns(2.0) == 1_250_000_000


@pytest.mark.parametrize('bad', [0.0, -1.0, math.nan, math.inf])
def test_bad_rtf_rejected(bad):
    with pytest.raises(ValueError, match='real_time_factor'):
        Pacer(bad)


def test_first_deadline_anchors():
    pacer = Pacer(1.0)
    assert not pacer.anchored
    assert pacer.next_deadline(5.0, 42) == 42
    assert pacer.deadline_ns(5.001) == 42 + 1_000_000


def test_percentile_nearest_rank():
    values = list(range(1, 1001))           # 1..1000
    assert percentile(values, 0.5) == 500
    assert percentile(values, 0.99) == 990
    assert percentile(values, 1.0) == 1000
    assert percentile([], 0.99) == 0
    assert percentile([7], 0.99) == 7


def test_lateness_summary_window():
    stats = LatenessStats()
    stats.start(0, 0.0)
    for i in range(100):
        stats.record(i * 1000, overrun=(i == 99))    # 0..99 us
    s = stats.summary(2 * NS_PER_S, 1.0)             # 1 s of sim time in 2 s of wall time
    assert s.ticks == 100
    assert s.p50 == pytest.approx(49e-6)
    assert s.p99 == pytest.approx(98e-6)
    assert s.maximum == pytest.approx(99e-6)
    assert s.overruns == 1 and s.overruns_total == 1
    assert s.real_time_factor == pytest.approx(0.5)
    # next window is fresh; totals carry on
    s2 = stats.summary(3 * NS_PER_S, 3.0)
    assert s2.ticks == 0 and s2.overruns == 0 and s2.overruns_total == 1
    assert s2.ticks_total == 100
    assert s2.real_time_factor == pytest.approx(2.0)


def test_sleep_until_with_injected_clock():
    # a fake clock: sleep() advances it by what was asked; the spin phase ticks 10 us per read
    state = {'now': 0}
    slept = []

    def clock():
        state['now'] += 10_000
        return state['now']

    def sleep(s):
        slept.append(s)
        state['now'] += int(s * NS_PER_S)

    wake = sleep_until(1_000_000, spin_ns=200_000, clock=clock, sleep=sleep)
    assert wake >= 1_000_000
    assert wake - 1_000_000 <= 10_000               # woke within one clock read of the deadline
    assert len(slept) == 1
    assert slept[0] == pytest.approx((1_000_000 - 10_000 - 200_000) / NS_PER_S)


def test_sleep_until_past_deadline_returns_at_once():
    calls = []
    wake = sleep_until(0, clock=lambda: 5, sleep=calls.append)
    assert wake == 5 and calls == []
