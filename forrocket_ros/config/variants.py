"""
Variants of a validated rocket: the same vehicle with one aspect changed (pure functions).

``commanded_recovery(config)``: every parachute fires only on command (``cmd/deploy``, the
avionics node, MAVLink), none on the rocket file's own triggers (apogee, altitude, time). Used
by the ``sim`` node's ``recovery:=command`` parameter (the launch file sets it with
``avionics:=true``), so that the avionics, not the file, is in charge of the recovery.
"""
import dataclasses

RECOVERY_MODES = ('config', 'command')


def commanded_recovery(config):
    """Return ``config`` (a ``SimConfig``) with every canopy on command only (no triggers)."""
    canopies = tuple(dataclasses.replace(c, triggers=(), altitude=None, time=None)
                     for c in config.recovery.canopies)
    if all(not c.triggers for c in config.recovery.canopies):
        return config
    return dataclasses.replace(
        config, name=f'{config.name} (recovery on command)',
        recovery=dataclasses.replace(config.recovery, canopies=canopies))


def with_recovery(config, mode):
    """Return ``config`` for recovery ``mode``: 'config' (as the file says) or 'command'."""
    if mode == 'command':
        return commanded_recovery(config)
    if mode == 'config':
        return config
    raise ValueError(f'recovery {mode!r}: expected one of {RECOVERY_MODES}')
