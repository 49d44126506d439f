"""
One-dimensional lookup tables: linear interpolation, validated once at construction.

A table maps a strictly increasing abscissa (Mach [-], burn time [s], height [m], ...) to an
ordinate in any unit. Outside its range a table either holds its end values
(``outside='hold'``: Mach and burn-time tables, winds) or is zero (``outside='zero'``:
thrust after the table ends). Lookup is O(log n) by bisection with precomputed slopes.
"""
from bisect import bisect_right
import math

from forrocket_ros.errors import ConfigError

OUTSIDE_MODES = ('hold', 'zero')


class Table1D:
    """
    Piecewise-linear y(x) through (xs[i], ys[i]); call it: ``t(x)``.

    Raises ConfigError(source, key, value, reason) for: fewer than 2 points, length mismatch,
    a non-finite value, x not strictly increasing, an unknown ``outside`` mode. ``source`` is
    the file the table came from and ``key`` the dotted key (``'engine.thrust'``); the
    offending element is named as ``key.x[i]`` / ``key.y[i]``.
    """

    __slots__ = ('xs', 'ys', 'outside', 'source', 'key', '_slopes', '_x0', '_x1', '_lo', '_hi')

    def __init__(self, xs, ys, outside='hold', source='<table>', key='table'):
        """Validate and store the table (see the class docstring for the errors)."""
        if outside not in OUTSIDE_MODES:
            raise ConfigError(source, f'{key}.outside', outside,
                              f'must be one of {OUTSIDE_MODES}')
        try:
            xs = tuple(float(x) for x in xs)
        except (TypeError, ValueError, OverflowError) as exc:
            raise ConfigError(source, f'{key}.x', xs, f'not a list of numbers ({exc})') from None
        try:
            ys = tuple(float(y) for y in ys)
        except (TypeError, ValueError, OverflowError) as exc:
            raise ConfigError(source, f'{key}.y', ys, f'not a list of numbers ({exc})') from None
        if len(xs) != len(ys):
            raise ConfigError(source, key, (len(xs), len(ys)),
                              f'length mismatch: {len(xs)} x values but {len(ys)} y values')
        if len(xs) < 2:
            raise ConfigError(source, key, len(xs), 'a table needs at least 2 points')
        for name, seq in (('x', xs), ('y', ys)):
            for i, v in enumerate(seq):
                if not math.isfinite(v):
                    raise ConfigError(source, f'{key}.{name}[{i}]', v, 'not a finite number')
        for i in range(1, len(xs)):
            if not xs[i] > xs[i - 1]:
                raise ConfigError(source, f'{key}.x[{i}]', xs[i],
                                  f'x must be strictly increasing (previous x[{i - 1}] = '
                                  f'{xs[i - 1]!r})')
        self.xs = xs
        self.ys = ys
        self.outside = outside
        self.source = source
        self.key = key
        self._slopes = tuple((ys[i + 1] - ys[i]) / (xs[i + 1] - xs[i])
                             for i in range(len(xs) - 1))
        self._x0 = xs[0]
        self._x1 = xs[-1]
        if outside == 'hold':
            self._lo = ys[0]
            self._hi = ys[-1]
        else:
            self._lo = 0.0
            self._hi = 0.0

    @classmethod
    def checked(cls, xs, ys, outside='hold', source='<table>', key='table'):
        """Build a validated table naming ``source`` (file) and ``key`` in every error."""
        return cls(xs, ys, outside, source, key)

    @property
    def x_min(self):
        """First abscissa (unit of x)."""
        return self._x0

    @property
    def x_max(self):
        """Last abscissa (unit of x)."""
        return self._x1

    def __call__(self, x):
        """Return y(x): linear inside [x_min, x_max] (ends included), hold or zero outside."""
        if x < self._x0:
            return self._lo
        if x > self._x1:
            return self._hi
        if x == self._x1:
            return self.ys[-1]
        if x != x:
            raise ValueError(f'{self.source}: {self.key}: cannot look up x = {x!r}')
        i = bisect_right(self.xs, x) - 1
        if i < 0:
            raise ValueError(f'{self.source}: {self.key}: cannot look up x = {x!r}')
        return self.ys[i] + self._slopes[i] * (x - self.xs[i])

    def integral(self, x_from, x_to):
        """
        Return the integral of y dx from x_from to x_to (units y * x), outside rule applied.

        For example the total impulse [N s] of a thrust table or the propellant mass [kg]
        burnt according to a mass-flow table.
        """
        if x_to < x_from:
            return -self.integral(x_to, x_from)
        total = 0.0
        xs = self.xs
        lo = max(x_from, self._x0)
        hi = min(x_to, self._x1)
        if x_from < self._x0:
            total += self._lo * (min(x_to, self._x0) - x_from)
        if x_to > self._x1:
            total += self._hi * (x_to - max(x_from, self._x1))
        if hi > lo:
            i = max(bisect_right(xs, lo) - 1, 0)
            while i < len(xs) - 1 and xs[i] < hi:
                a = max(lo, xs[i])
                b = min(hi, xs[i + 1])
                if b > a:
                    total += 0.5 * (self(a) + self(b)) * (b - a)
                i += 1
        return total

    def __repr__(self):
        """Short description naming the source and key."""
        return (f'Table1D({self.source}:{self.key}, {len(self.xs)} points, '
                f'x in [{self._x0}, {self._x1}], outside={self.outside!r})')
