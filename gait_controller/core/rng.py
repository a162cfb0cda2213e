"""The learner's one source of randomness.

Everything random in the learner (initial rules, new-rule jitter, weight exploration noise) is drawn
through a :class:`RandomSource`, so that a run is fixed by its seed, its state can be saved inside
an FMU as plain JSON, and a test or a fast path can feed the very same draws to another
implementation.  Standard library only (DESIGN section 6).
"""

from __future__ import annotations

import random
from typing import Protocol


class RandomSource(Protocol):
    def uniform(self, lo: float, hi: float) -> float: ...

    def normal(self, sigma: float) -> float: ...

    def get_state(self) -> dict: ...

    def set_state(self, state: dict) -> None: ...


class SeededRandom:
    """Mersenne Twister from :mod:`random`, seeded with an integer; state is JSON-serialisable."""

    def __init__(self, seed: int):
        if isinstance(seed, bool) or not isinstance(seed, int):
            raise TypeError(f"seed must be an integer, got {seed!r}")
        self.seed = seed
        self._r = random.Random(seed)

    def uniform(self, lo: float, hi: float) -> float:
        return self._r.uniform(lo, hi)

    def normal(self, sigma: float) -> float:
        """A draw from N(0, sigma^2)."""
        return self._r.gauss(0.0, sigma)

    def get_state(self) -> dict:
        version, internal, gauss_next = self._r.getstate()
        return {"version": version, "internal": list(internal), "gauss_next": gauss_next}

    def set_state(self, state: dict) -> None:
        self._r.setstate((state["version"], tuple(state["internal"]), state["gauss_next"]))


class RecordingSource:
    """Wraps a source and records every draw in order (for cross-checking implementations)."""

    def __init__(self, inner: RandomSource):
        self.inner = inner
        self.draws: list[float] = []

    def uniform(self, lo: float, hi: float) -> float:
        v = self.inner.uniform(lo, hi)
        self.draws.append(v)
        return v

    def normal(self, sigma: float) -> float:
        v = self.inner.normal(sigma)
        self.draws.append(v)
        return v

    def get_state(self) -> dict:
        return self.inner.get_state()

    def set_state(self, state: dict) -> None:
        self.inner.set_state(state)


class ReplaySource:
    """Plays back recorded draws; running out is an error, never a silent new random number."""

    def __init__(self, draws: list[float]):
        self._draws = list(draws)
        self._i = 0

    def _next(self) -> float:
        if self._i >= len(self._draws):
            raise RuntimeError(f"replay ran out of recorded draws after {self._i}")
        v = self._draws[self._i]
        self._i += 1
        return v

    def uniform(self, lo: float, hi: float) -> float:
        return self._next()

    def normal(self, sigma: float) -> float:
        return self._next()

    def get_state(self) -> dict:
        return {"position": self._i}

    def set_state(self, state: dict) -> None:
        self._i = int(state["position"])
