"""Domain exceptions: every message names the bad value and where it came from."""
import reprlib

MAX_SHOWN = 120     # longest value text in a message or a log line [characters]

_REPR = reprlib.Repr()
_REPR.maxstring = MAX_SHOWN
_REPR.maxother = MAX_SHOWN
_REPR.maxlevel = 3
_REPR.maxlist = _REPR.maxtuple = _REPR.maxdict = _REPR.maxset = 6


def cut(text, limit=MAX_SHOWN):
    """Return ``str(text)`` cut to ``limit`` characters (a cut one says its length)."""
    text = str(text)
    return text if len(text) <= limit else f'{text[:limit]}... ({len(text)} characters)'


def shown(value, limit=MAX_SHOWN):
    """
    Return ``repr(value)`` cut to about ``limit`` characters, at a bounded cost.

    Containers are shown to 3 levels and 6 items (``reprlib``), so even a value whose full
    repr would be huge (a YAML alias bomb) costs little; a cut string says its length.
    """
    if isinstance(value, str) and len(value) > limit:
        return f'{value[:limit]!r}... ({len(value)} characters)'
    text = _REPR.repr(value)
    return text if len(text) <= limit + 20 else text[:limit] + '...'


class ForRocketError(Exception):
    """Base class of every error this package raises on purpose."""


class ConfigError(ForRocketError, ValueError):
    """
    A configuration value is missing, of the wrong type or unit, or implausible.

    ``source`` is the file (or ``'<ros parameter>'``), ``key`` the dotted key path
    (``'vehicle.mass.inert'``), ``value`` the offending value (``None`` when missing).
    """

    def __init__(self, source, key, value, reason):
        self.source = str(source)
        self.key = key
        self.value = value
        self.reason = reason
        super().__init__(f'{cut(self.source, 300)}: {cut(key)} = {shown(value)}: '
                         f'{cut(reason, 500)}')


class CommandError(ForRocketError, ValueError):
    """A command (deploy, throttle, launch) was refused; the flight is unchanged."""

    def __init__(self, command, value, reason):
        self.command = command
        self.value = value
        self.reason = reason
        super().__init__(f'{command} {shown(value)} refused: {reason}')
