"""The reinforcement signal of paper Eq. 13, exactly as printed.

    r = main term + 0.35 * (legs in power stroke)

    main term = -3.5                                    unstable, a side has no leg down
                -2.5                                    unstable, legs down on both sides
                -2.5                                    stable, dx == 0
                5.5 * exp(-(dx - v_d)^2 / (2 * 0.05^2)) - 2.5   stable, dx != 0

"Legs in power stroke" counts the configuration that was tried (the new one), also when it fell.
Standard library only: this module also runs inside ``GaitController.fmu``.
"""

from __future__ import annotations

import math

LEFT_LEGS = (0, 1, 2)
RIGHT_LEGS = (3, 4, 5)
# A step furthered the body by v_d when |dx - v_d| <= DX_TOLERANCE: the good step of training
# (convergence), the optimum's check and the controller's look-ahead share this one constant.
DX_TOLERANCE = 1e-9

NO_SIDE_SUPPORT = -3.5
BOTH_SIDES_FELL = -2.5
NO_FURTHERING = -2.5
GAUSS_PEAK = 5.5
GAUSS_OFFSET = -2.5
GAUSS_WIDTH = 0.05
PER_LEG_DOWN = 0.35


def main_term(stable: bool, dx: float, v_d: float, stance) -> float:
    """The left-hand brace of Eq. 13 (stability and furthering)."""
    if not stable:
        both_sides = any(stance[i] for i in LEFT_LEGS) and any(stance[i] for i in RIGHT_LEGS)
        return BOTH_SIDES_FELL if both_sides else NO_SIDE_SUPPORT
    if dx == 0.0:
        return NO_FURTHERING
    return GAUSS_PEAK * math.exp(-((dx - v_d) ** 2) / (2.0 * GAUSS_WIDTH**2)) + GAUSS_OFFSET


def reward(stable: bool, dx: float, v_d: float, stance) -> float:
    """Eq. 13: main term plus 0.35 per leg in power stroke in the tried configuration."""
    return main_term(stable, dx, v_d, stance) + PER_LEG_DOWN * sum(1 for s in stance if s)
