"""The radial basis function network of paper section 3 (Eq. 7-10).

Rule ``i`` has a centre ``c_i`` (six values, one per leg, in normalised leglim units) and a weight
row ``w_i`` (six values, one per leg).  For an input ``x`` (the six normalised leglim values):

- activation (Eq. 10): ``a_i = 1 - sum_l |x_l - c_li| / 6``, set to 0 unless it exceeds 0.78;
- output: leg ``j`` is in power stroke next when ``sum_i w_ij a_i > 0`` (exactly 0 -> return stroke).

Standard library only: this module also runs inside ``GaitController.fmu``.
"""

from __future__ import annotations

import math

NUM_LEGS = 6


class NetworkError(ValueError):
    """A network whose shape or values are unusable; the message says which."""


class RBFNetwork:
    """Rules (centres) and weights, stored as lists of six-float lists."""

    def __init__(self, centres: list[list[float]], weights: list[list[float]], activation_floor: float = 0.78):
        if len(centres) != len(weights):
            raise NetworkError(f"{len(centres)} centres but {len(weights)} weight rows")
        for name, rows in (("centre", centres), ("weight", weights)):
            for i, row in enumerate(rows):
                if len(row) != NUM_LEGS:
                    raise NetworkError(f"{name} row {i + 1} has {len(row)} values, expected 6")
                for v in row:
                    if not isinstance(v, (int, float)) or isinstance(v, bool) or not math.isfinite(v):
                        raise NetworkError(f"{name} row {i + 1} holds a non-finite or non-numeric value {v!r}")
        self.centres = [[float(v) for v in row] for row in centres]
        self.weights = [[float(v) for v in row] for row in weights]
        self.activation_floor = activation_floor

    @property
    def rule_count(self) -> int:
        return len(self.centres)

    def raw_activations(self, x) -> list[float]:
        """``1 - sum|x - c_i| / 6`` for every rule, before the 0.78 floor."""
        x0, x1, x2, x3, x4, x5 = x
        return [
            1.0 - (abs(x0 - c[0]) + abs(x1 - c[1]) + abs(x2 - c[2]) + abs(x3 - c[3]) + abs(x4 - c[4]) + abs(x5 - c[5])) / 6.0
            for c in self.centres
        ]

    def activations(self, x) -> list[float]:
        """Eq. 10: raw activations, zeroed where not above the floor (0.78)."""
        floor = self.activation_floor
        return [a if a > floor else 0.0 for a in self.raw_activations(x)]

    def leg_sums(self, acts: list[float]) -> list[float]:
        """``sum_i w_ij a_i`` for each leg j (only active rules contribute)."""
        sums = [0.0] * NUM_LEGS
        for a, w in zip(acts, self.weights):
            if a != 0.0:
                for j in range(NUM_LEGS):
                    sums[j] += w[j] * a
        return sums

    def output(self, x) -> tuple[bool, ...]:
        """The commanded configuration for input x: True = power stroke."""
        return tuple(s > 0.0 for s in self.leg_sums(self.activations(x)))

    def add_rule(self, centre: list[float], weights: list[float]) -> None:
        self.centres.append([float(v) for v in centre])
        self.weights.append([float(v) for v in weights])

    def copy(self) -> "RBFNetwork":
        return RBFNetwork([list(c) for c in self.centres], [list(w) for w in self.weights], self.activation_floor)


def largest_singular_value(rows: list[list[float]]) -> float:
    """Spectral norm of an N x 6 matrix (MATLAB's ``norm(W)``), without numpy.

    It is the square root of the largest eigenvalue of the 6 x 6 Gram matrix ``W^T W``, found by
    cyclic Jacobi rotations: deterministic, and accurate to a few ulps, which matters because
    gamma = 0.01 * norm(W) scales every update.
    """
    n = NUM_LEGS
    g = [[0.0] * n for _ in range(n)]
    for r in rows:
        for p in range(n):
            rp = r[p]
            if rp != 0.0:
                gp = g[p]
                for q in range(p, n):
                    gp[q] += rp * r[q]
    for p in range(n):
        for q in range(p):
            g[p][q] = g[q][p]
    return math.sqrt(max(_jacobi_eigenvalues(g)))


def _jacobi_eigenvalues(a: list[list[float]]) -> list[float]:
    """Eigenvalues of a small symmetric matrix by cyclic Jacobi (a is overwritten)."""
    n = len(a)
    for _sweep in range(50):
        # Plain left-to-right sums (not sum(): Python 3.12 made float sum() compensated), so the
        # C twins of this routine (fast path, native FMU) round exactly as here on any Python.
        off = 0.0
        scale = 0.0
        for p in range(n):
            scale += a[p][p] * a[p][p]
            for q in range(p + 1, n):
                off += a[p][q] * a[p][q]
        if off <= 1e-30 * scale or off == 0.0:
            break
        for p in range(n - 1):
            for q in range(p + 1, n):
                apq = a[p][q]
                if apq == 0.0:
                    continue
                theta = (a[q][q] - a[p][p]) / (2.0 * apq)
                t = math.copysign(1.0, theta) / (abs(theta) + math.sqrt(theta * theta + 1.0))
                c = 1.0 / math.sqrt(t * t + 1.0)
                s = t * c
                for k in range(n):
                    akp, akq = a[k][p], a[k][q]
                    a[k][p] = c * akp - s * akq
                    a[k][q] = s * akp + c * akq
                for k in range(n):
                    apk, aqk = a[p][k], a[q][k]
                    a[p][k] = c * apk - s * aqk
                    a[q][k] = s * apk + c * aqk
    return [a[i][i] for i in range(n)]
