"""Dead time of whole samples (ring buffer) and zero-order hold between cycles."""
from __future__ import annotations

__all__ = ["Delay", "ZeroOrderHold"]


class Delay:
    """Dead time of ``n`` samples: ``step(x_k)`` returns ``x_{k-n}`` (``n = 0``: pass through).

    A ring buffer of plain floats, initialised with ``initial`` (the value before the first sample).

    Parameters
    ----------
    n : int
        Dead time in samples of the caller's cycle, >= 0.
    initial : float
        Output for the first ``n`` samples.
    """

    __slots__ = ("n", "_buf", "_i", "_initial")

    def __init__(self, n: int, initial: float = 0.0):
        if isinstance(n, bool) or int(n) != n or n < 0:
            raise ValueError(f"Delay: n: expected a whole number >= 0, got {n!r}")
        self.n = int(n)
        self._initial = float(initial)
        self.reset()

    def reset(self, initial: float | None = None) -> None:
        """Fill the buffer with ``initial`` (default: the constructor's value)."""
        if initial is not None:
            self._initial = float(initial)
        self._buf = [self._initial] * self.n
        self._i = 0

    def step(self, x: float) -> float:
        """Push ``x`` (this sample) and return the value of ``n`` samples ago."""
        if not self.n:
            return x
        i = self._i
        y = self._buf[i]
        self._buf[i] = x
        self._i = i + 1 if i + 1 < self.n else 0
        return y


class ZeroOrderHold:
    """Sample a signal every ``ratio`` ticks of a faster cycle and hold it in between.

    ``step(x)`` is called at each fast tick ``k``; it samples ``x`` when ``k % ratio == 0``
    and returns the held sample.

    Parameters
    ----------
    ratio : int
        Slow cycle / fast cycle, >= 1.
    """

    __slots__ = ("ratio", "_k", "value")

    def __init__(self, ratio: int, initial: float = 0.0):
        if isinstance(ratio, bool) or int(ratio) != ratio or ratio < 1:
            raise ValueError(f"ZeroOrderHold: ratio: expected a whole number >= 1, got {ratio!r}")
        self.ratio = int(ratio)
        self._k = 0
        self.value = float(initial)

    def reset(self, initial: float = 0.0) -> None:
        self._k = 0
        self.value = float(initial)

    def step(self, x: float) -> float:
        if self._k == 0:
            self.value = x
        self._k = self._k + 1 if self._k + 1 < self.ratio else 0
        return self.value
