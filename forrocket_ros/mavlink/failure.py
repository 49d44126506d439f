"""
MAV_CMD_INJECT_FAILURE (420): MAVLink's failure injection mapped to the simulator's faults.

common.xml: param1 ``failure_unit`` (FAILURE_UNIT), param2 ``failure_type`` (FAILURE_TYPE),
param3 ``instance`` (0 = all). Mapped (everything else is MAV_RESULT_UNSUPPORTED):

==========================  ===============================================================
failure_unit                our target
==========================  ===============================================================
SENSOR_GYRO (0)             gyro (off drops the IMU sample: HIL_SENSOR without gyro/accel)
SENSOR_ACCEL (1)            accel (likewise)
SENSOR_MAG (2)              mag
SENSOR_BARO (3)             baro
SENSOR_GPS (4)              gnss
SYSTEM_MOTOR (101)          motor: OFF = early burnout (the motor stops now)
==========================  ===============================================================

failure_type: OK (0) clears the unit's active sensor faults (or the motor's clearable ones),
OFF (1) -> ``off``, STUCK (2) -> ``stuck`` (sensors). GARBAGE, WRONG, SLOW, DELAYED and
INTERMITTENT have no defined size in MAVLink, so they are UNSUPPORTED (the ``faults:`` plan
and the ``cmd/fault`` topic take sized faults: bias, noise, spike, saturate). ``instance``:
0 or 1 (the vehicle has one of each); another instance, or a non-integer parameter, is
DENIED. A fault the flight refuses now (e.g. the motor is not burning) is FAILED. Accepted
faults are events like any other (``fault``, detail ``mavlink-<unit>-<type>-<n>: ...``).
"""
from forrocket_ros.errors import CommandError

MAV_CMD_INJECT_FAILURE = 420
ACCEPTED, DENIED, UNSUPPORTED, FAILED = 0, 2, 3, 4     # MAV_RESULT
UNITS = {0: 'gyro', 1: 'accel', 2: 'mag', 3: 'baro', 4: 'gnss', 101: 'motor'}
TYPE_OK, TYPE_OFF, TYPE_STUCK = 0, 1, 2
SENSOR_TYPES = {TYPE_OFF: 'off', TYPE_STUCK: 'stuck'}
MOTOR_TYPES = {TYPE_OFF: 'early_burnout'}


def _integer(x):
    return x == x and abs(x) < 1e9 and x == int(x)


def inject_failure(sim, params, log=None):
    """
    Carry out MAV_CMD_INJECT_FAILURE with ``params`` (param1..param7) on ``sim``.

    ``sim``: a ``simulation.Simulation`` (its ``inject_fault`` and ``faults``). Return the
    MAV_RESULT (see the module docstring); ``log`` (info/warning) says why when refused.
    """
    unit, ftype, instance = params[0], params[1], params[2]
    if not (_integer(unit) and _integer(ftype) and _integer(instance)):
        return DENIED
    unit, ftype, instance = int(unit), int(ftype), int(instance)
    target = UNITS.get(unit)
    kind = (MOTOR_TYPES if target == 'motor' else SENSOR_TYPES).get(ftype)
    if target is None or (kind is None and ftype != TYPE_OK):
        if log is not None:
            log.warning(f'MAVLink: INJECT_FAILURE unit {unit} type {ftype}: unsupported')
        return UNSUPPORTED
    if instance not in (0, 1):
        if log is not None:
            log.warning(f'MAVLink: INJECT_FAILURE {target}: no instance {instance}')
        return DENIED
    try:
        if ftype == TYPE_OK:
            n = sim.faults.clear_target(target, 'MAVLink FAILURE_TYPE_OK')
            if log is not None:
                log.info(f'MAVLink: INJECT_FAILURE {target} OK: {n} fault(s) cleared')
            return ACCEPTED
        fid = f'mavlink-{target}-{kind}-{len(sim.faults.ids)}'
        text = sim.inject_fault({'id': fid, 'target': target, 'kind': kind})
    except CommandError as err:
        if log is not None:
            log.warning(f'MAVLink: INJECT_FAILURE {target} {kind} failed: {err.reason}')
        return FAILED
    if log is not None:
        log.info(f'MAVLink: INJECT_FAILURE: {text}')
    return ACCEPTED
