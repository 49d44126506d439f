"""
The example avionics (avionics/detector.py) against a barometer that freezes at apogee.

The real Simulation flies the bundled rocket with its canopies on command only; the
barometer (50 Hz, the sensor model) feeds the ApogeeDetector and its commands deploy the
canopies, as the avionics node does over ROS. A fault plan makes the barometer stuck from
the apogee event on. What the detector does, shown by the test:

* nominal: drogue by the barometer within 1 s after the true apogee;
* stuck, no fallback: the frozen reading makes the filtered vertical speed settle at 0, so
  the descent is never confirmed: no drogue, no main, a ballistic landing (> 100 m/s);
* stuck, with the fallback timers (``backup_time`` 32 s after launch, ``main_backup_time``
  60 s after the drogue): the drogue at launch + 32 s ('timer'), the main 60 s later, and
  a landing under both canopies (< 10 m/s).
"""
from forrocket_ros.avionics.detector import ApogeeDetector, AvionicsConfig
from forrocket_ros.core.state import Event
from forrocket_ros.sensors.samples import BaroSample
from forrocket_ros.simulation.loop import Simulation
import pytest

from test_faults import config_of, rocket

PAD_TIME = 3.5       # [s] on the pad: the detector's ground reference needs 150 readings
STUCK = [{'id': 'stuck', 'target': 'baro', 'kind': 'stuck', 'trigger': {'event': 'apogee'}}]


def fly(faults, avionics):
    data = rocket(faults=faults, sensors={'imu': {'enabled': False},
                                          'gnss': {'enabled': False},
                                          'mag': {'enabled': False}})
    for canopy in data['recovery']['canopies']:
        canopy['trigger'] = 'command'
        canopy.pop('altitude', None)
    sim = Simulation(config_of(data), seed=5, ignition_time=PAD_TIME, truth_rate=0.0,
                     iip_rate=0.0)
    det = ApogeeDetector(avionics)
    commands, evs = [], []
    t = 0.0
    while not sim.landed and t < 600.0:
        t += 0.1
        for out in sim.advance_to(t):
            item = out.item
            if type(item) is Event:
                evs.append(item)
            elif type(item) is BaroSample:
                for name in det.update(item.t, item.pressure, item.pressure_variance):
                    commands.append((item.t, name))
                    sim.deploy(name)
    return det, commands, {e.name: e for e in evs}


def test_nominal_barometer_deploys_at_apogee():
    det, commands, ev = fly([], AvionicsConfig(main_altitude=300.0))
    assert [c for _, c in commands] == ['drogue', 'main']
    assert ev['apogee'].t <= commands[0][0] <= ev['apogee'].t + 1.0
    assert det.apogee_by == 'baro' and det.main_by == 'baro'
    assert ev['landing'].value < 10.0


def test_stuck_barometer_at_apogee_without_fallback_never_deploys():
    det, commands, ev = fly(STUCK, AvionicsConfig(main_altitude=300.0))
    assert 'fault' in ev and ev['fault'].t == pytest.approx(ev['apogee'].t, abs=0.021)
    assert commands == [] and det.state == 'ascent'
    assert abs(det.vertical_speed) < 0.5      # the frozen reading: no descent to confirm
    assert ev['landing'].value > 100.0        # ballistic


def test_stuck_barometer_at_apogee_with_the_timer_backup():
    det, commands, ev = fly(STUCK, AvionicsConfig(main_altitude=300.0, backup_time=32.0,
                                                  main_backup_time=60.0))
    assert [c for _, c in commands] == ['drogue', 'main']
    assert det.apogee_by == 'timer' and det.main_by == 'timer'
    # the timers run on the barometer stamps (50 Hz): within one reading of their time
    assert commands[0][0] == pytest.approx(det.launch_time + 32.0, abs=0.021)
    assert commands[1][0] == pytest.approx(commands[0][0] + 60.0, abs=0.021)
    assert commands[0][0] > ev['apogee'].t            # 32 s after launch: past the apogee
    assert ev['landing'].value < 10.0
