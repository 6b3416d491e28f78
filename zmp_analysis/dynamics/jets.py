"""Second-order jets: a signal with its first and second time derivatives.

A :class:`Jet` carries ``(f, f', f'')`` of a scalar signal (numpy arrays or
floats) and propagates them exactly through sums, products, quotients and the
elementary functions the robot's kinematics need, by the chain rule. It lets the
pose of every body be written once, as a function of the strokes, and yields
velocities and accelerations without differentiating by hand or numerically.
"""

from __future__ import annotations

import numpy as np

__all__ = ["Jet", "const", "sin", "cos", "tan", "atan", "sqrt"]


class Jet:
    """``(v, d, dd)``: value, first and second derivative of one signal."""

    __slots__ = ("v", "d", "dd")

    def __init__(self, v, d=0.0, dd=0.0):
        self.v, self.d, self.dd = v, d, dd

    def __repr__(self) -> str:
        return f"Jet({self.v!r}, {self.d!r}, {self.dd!r})"

    @staticmethod
    def _lift(other) -> "Jet":
        return other if isinstance(other, Jet) else Jet(other)

    def __add__(self, other):
        o = Jet._lift(other)
        return Jet(self.v + o.v, self.d + o.d, self.dd + o.dd)

    __radd__ = __add__

    def __neg__(self):
        return Jet(-self.v, -self.d, -self.dd)

    def __sub__(self, other):
        return self + (-Jet._lift(other))

    def __rsub__(self, other):
        return Jet._lift(other) - self

    def __mul__(self, other):
        if not isinstance(other, Jet):
            return Jet(self.v * other, self.d * other, self.dd * other)
        return Jet(
            self.v * other.v,
            self.d * other.v + self.v * other.d,
            self.dd * other.v + 2.0 * self.d * other.d + self.v * other.dd,
        )

    __rmul__ = __mul__

    def __truediv__(self, other):
        if not isinstance(other, Jet):
            return Jet(self.v / other, self.d / other, self.dd / other)
        return self * other.reciprocal()

    def __rtruediv__(self, other):
        return Jet._lift(other) * self.reciprocal()

    def reciprocal(self) -> "Jet":
        inv = 1.0 / self.v
        return Jet(inv, -self.d * inv**2, (2.0 * self.d**2 * inv - self.dd) * inv**2)

    def _chain(self, f, f1, f2) -> "Jet":
        """Jet of g(self) given g, g' and g'' at the value."""
        return Jet(f, f1 * self.d, f2 * self.d**2 + f1 * self.dd)


def const(value) -> Jet:
    """A constant signal."""
    return Jet(value, 0.0, 0.0)


def sin(x: Jet) -> Jet:
    s, c = np.sin(x.v), np.cos(x.v)
    return x._chain(s, c, -s)


def cos(x: Jet) -> Jet:
    s, c = np.sin(x.v), np.cos(x.v)
    return x._chain(c, -s, -c)


def tan(x: Jet) -> Jet:
    t = np.tan(x.v)
    sec2 = 1.0 + t * t
    return x._chain(t, sec2, 2.0 * t * sec2)


def atan(x: Jet) -> Jet:
    q = 1.0 / (1.0 + x.v * x.v)
    return x._chain(np.arctan(x.v), q, -2.0 * x.v * q * q)


def sqrt(x: Jet) -> Jet:
    r = np.sqrt(x.v)
    return x._chain(r, 0.5 / r, -0.25 / (r * x.v))
