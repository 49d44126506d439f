"""
The rclpy-free simulation loop: schedules, ordering, one clock across resets, commands.

The bundled rocket with its default sensors (IMU 1 kHz, magnetometer 100 Hz, barometer
50 Hz, GNSS 10 Hz with 0.1 s latency). Schedule times are exact multiples ``k / rate`` (the
sensor suite and the truth schedule use integer counters), so they are compared to 1e-9 s.
"""
from collections import Counter

from forrocket_ros.config.loader import load_config
from forrocket_ros.core.flight import Flight
from forrocket_ros.core.state import Event, Truth
from forrocket_ros.errors import CommandError
from forrocket_ros.sensors.samples import BaroSample, GnssSample, ImuSample, MagSample
from forrocket_ros.simulation.loop import ImpactSample, Simulation
import pytest

CONFIG = load_config(None)


def run(sim, until):
    """Drive the simulation by next_time() up to clock time ``until``; return all outputs."""
    out = []
    while sim.next_time() <= until:
        out.extend(sim.advance_to(sim.next_time()))
    return out


def by_type(outputs, kind):
    return [o for o in outputs if isinstance(o.item, kind)]


def test_rates_and_exact_schedules():
    sim = Simulation(CONFIG, seed=3, ignition_time=None, truth_rate=50.0, iip_rate=2.0)
    out = run(sim, 2.0)
    counts = Counter(type(o.item) for o in out)
    # (0, 2] plus the samples at t = 0: rate * 2 + 1
    assert counts[ImuSample] == 2001
    assert counts[MagSample] == 201
    assert counts[BaroSample] == 101
    assert counts[Truth] == 101
    assert counts[ImpactSample] == 5
    # GNSS: measured at 0, 0.1, ..., released 0.1 s later: those released by t = 2.0
    assert counts[GnssSample] == 20
    imu_t = [o.item.t for o in by_type(out, ImuSample)]
    assert all(abs(t - k / 1000.0) < 1e-9 for k, t in enumerate(imu_t))
    truth_t = [o.item.t for o in by_type(out, Truth)]
    assert all(abs(t - k / 50.0) < 1e-9 for k, t in enumerate(truth_t))
    assert all(o.item.phase == 'pad' for o in by_type(out, Truth))
    assert all(o.item.point is None for o in by_type(out, ImpactSample))   # on the pad


def test_outputs_in_time_order_and_gnss_stamped_at_measurement():
    sim = Simulation(CONFIG, seed=3, ignition_time=0.2)
    out = run(sim, 3.0)
    emitted = 0.0
    for o in out:
        if isinstance(o.item, GnssSample):
            assert o.stamp == pytest.approx(o.item.t)
            assert o.item.t_available == pytest.approx(o.item.t + 0.1)
        else:
            assert o.stamp >= emitted - 1e-12, o     # never back in time
            emitted = o.stamp
    names = [o.item.name for o in by_type(out, Event)]
    assert names[:2] == ['ignition', 'rail_clear']
    assert by_type(out, Event)[0].item.t == pytest.approx(0.2)


def test_stepping_at_sample_times_does_not_change_the_flight():
    # The Flight integrates its own adaptive steps and only interpolates at query times:
    # the simulation's 1 kHz stepping must give the same state as one advance_to call.
    sim = Simulation(CONFIG, seed=1, ignition_time=0.5)
    run(sim, 8.0)
    sim.advance_to(8.0)
    alone = Flight(CONFIG, ignition_time=0.5)
    alone.advance_to(8.0)
    a, b = sim.truth(), alone.truth()
    assert a.t == b.t == 8.0
    assert a.height == pytest.approx(b.height, abs=1e-6)          # [m]
    assert a.vel_enu == pytest.approx(b.vel_enu, abs=1e-7)        # [m/s]
    assert a.height - CONFIG.launch.height > 1000.0                # it did fly


def test_reset_keeps_the_clock_and_repeats_the_flight():
    sim = Simulation(CONFIG, seed=5, ignition_time=None)
    first = run(sim, 0.5)
    sim.launch()
    run(sim, 2.0)
    assert sim.phase in ('rail', 'powered')
    sim.reset()
    assert sim.t == pytest.approx(2.0) and sim.flight_time == 0.0 and sim.phase == 'pad'
    again = run(sim, 2.5)
    assert isinstance(again[0].item, Event) and again[0].item.name == 'reset'
    assert again[0].stamp == pytest.approx(2.0)
    # same noise, same pad: the samples repeat exactly, shifted by the epoch (2.0 s)
    imu1 = [o.item for o in by_type(first, ImuSample)]
    imu2 = [o.item for o in by_type(again, ImuSample)]
    assert imu2[:len(imu1)] == imu1
    assert [o.stamp for o in by_type(again, ImuSample)][:3] == pytest.approx([2.0, 2.001, 2.002])


def test_commands_forwarded_and_refusals_change_nothing():
    sim = Simulation(CONFIG, seed=1, ignition_time=None)
    run(sim, 0.3)
    with pytest.raises(CommandError):
        sim.deploy('drogue')                 # before launch
    with pytest.raises(CommandError):
        sim.set_throttle(0.5)                # not throttleable
    assert sim.phase == 'pad'
    sim.launch()
    with pytest.raises(CommandError):
        sim.launch()                          # already launched
    out = run(sim, 0.4)
    assert [o.item.name for o in by_type(out, Event)][:2] == ['launch', 'ignition']
    with pytest.raises(CommandError):
        sim.deploy('no_such_canopy')


def test_advance_between_outputs_moves_the_flight_exactly():
    sim = Simulation(CONFIG, seed=1, ignition_time=0.0)
    out = sim.advance_to(0.0105)
    assert sim.flight_time == 0.0105
    assert len(by_type(out, ImuSample)) == 11       # 0, 1, ..., 10 ms
    assert sim.advance_to(0.0105 - 1e-3) == []      # the past: nothing


@pytest.mark.parametrize('rate', [-1.0, float('nan'), float('inf')])
def test_bad_rates_rejected(rate):
    with pytest.raises(ValueError, match='truth_rate'):
        Simulation(CONFIG, truth_rate=rate)
