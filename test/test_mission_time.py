"""
Mission elapsed time and the recovery variant: pure functions, checked against a real flight.

The oracle for MET is the definition (flight time minus the flight's ignition time), applied
to the events of a batch flight of the bundled rocket launched after a pad wait; the batch
summary's T+ figures must equal it. ``commanded_recovery`` is checked by flying: with it no
canopy deploys by itself, and a commanded one does.
"""
import math

from forrocket_ros.cli.batch import fly, format_summary
from forrocket_ros.config.loader import load_config
from forrocket_ros.config.variants import commanded_recovery, with_recovery
from forrocket_ros.core.flight import Flight
from forrocket_ros.core.mission_time import fixed, met_of_events, MissionClock, t_plus
from forrocket_ros.core.state import Event
import pytest


def test_fixed_never_writes_minus_zero():
    assert fixed(-0.04, 1) == '0.0' and fixed(-0.0, 1) == '0.0' and fixed(0.04, 1) == '0.0'
    assert fixed(-0.06, 1) == '-0.1' and fixed(12.345, 2) == '12.35'   # (12.345 is 12.3449..)
    assert fixed(math.nan) == 'nan'


def test_t_plus():
    assert t_plus(0.0) == 'T+0.000 s' and t_plus(27.9481, 2) == 'T+27.95 s'
    assert t_plus(-3.0, 1) == 'T-3.0 s' and t_plus(-0.0001, 2) == 'T+0.00 s'
    assert t_plus(None) == 'T+?' and t_plus(math.inf) == 'T+?'


def test_mission_clock_counts_from_the_first_ignition_and_forgets_on_reset():
    clock = MissionClock()
    seq = [Event('launch', 268.0, 0.0), Event('ignition', 268.0, 0.0),
           Event('rail_clear', 268.35, 5.0), Event('ignition', 300.0, 900.0),  # a 2nd stage
           Event('apogee', 296.0, 4000.0), Event('reset', 0.0, 0.0),
           Event('ignition', 3.0, 0.0)]
    mets = [clock.observe(e) for e in seq]
    assert mets[0] is None and mets[1] == 0.0
    assert mets[2] == pytest.approx(0.35) and mets[3] == pytest.approx(32.0)
    assert mets[4] == pytest.approx(28.0)          # the "apogee at t = 291": T+28
    assert mets[5] is None and mets[6] == 0.0      # a new flight, a new T+0
    assert clock.since_rail_clear(10.0) is None
    assert met_of_events(seq[:3]) == mets[:3]


def test_batch_summary_times_are_met_after_a_pad_wait():
    config = load_config(None)
    import dataclasses
    waited = dataclasses.replace(config, launch=dataclasses.replace(config.launch,
                                                                    ignition_time=100.0))
    s0 = fly(config).summary
    s1 = fly(waited).summary
    assert s1['ignition_time'] == 100.0 and s0['ignition_time'] == 0.0
    # the same flight 100 s later: every time moves by 100 s, every MET stays (to 1 ms: the
    # Earth turned meanwhile, so the integrator takes other steps at rtol 1e-6)
    assert s1['apogee']['time'] == pytest.approx(s0['apogee']['time'] + 100.0, abs=1e-3)
    for key in ('rail_clear', 'burnout', 'apogee', 'landing', 'max_mach'):
        assert s1[key]['met'] == pytest.approx(s1[key]['time'] - 100.0, abs=1e-9), key
        assert s1[key]['met'] == pytest.approx(s0[key]['met'], abs=1e-3), key
    for e in s1['events']:
        assert e['met'] == pytest.approx(e['time'] - 100.0, abs=1e-9)
    text = format_summary(s1)
    assert f"T+{s1['apogee']['met']:.2f} s" in text
    assert 'T+0 = simulation time 100.000 s' in text
    assert '-0 m' not in text and '-0.0 m' not in text


def _fly_until(flight, t_end, step=0.5):
    t = flight.t
    while t < t_end and not flight.landed:
        t += step
        flight.advance_to(t)


def test_commanded_recovery_nothing_deploys_by_itself():
    config = load_config(None)
    assert any(c.triggers for c in config.recovery.canopies)
    commanded = commanded_recovery(config)
    assert all(not c.triggers and c.altitude is None and c.time is None
               for c in commanded.recovery.canopies)
    assert commanded.recovery.names() == config.recovery.names()
    assert 'recovery on command' in commanded.name
    assert with_recovery(config, 'config') is config
    assert commanded_recovery(commanded) is commanded
    with pytest.raises(ValueError, match="recovery 'auto'"):
        with_recovery(config, 'auto')
    own = Flight(config, ignition_time=0.0)
    cmd = Flight(commanded, ignition_time=0.0)
    _fly_until(own, 40.0)
    _fly_until(cmd, 40.0)
    assert any(e.name == 'deploy' and e.detail == 'drogue' for e in own.events)
    assert not any(e.name == 'deploy' for e in cmd.events)     # past apogee (T+28 s)
    cmd.deploy('drogue')
    _fly_until(cmd, 41.0)
    assert [e.detail for e in cmd.events if e.name == 'deploy'] == ['drogue']
