"""How fast the robot can turn with a leg lost: the table behind the policy's rule T2.

With six legs the fastest speed that holds the commanded strides (σ = 1) at turn κ is
``1 / (1 + |κ|)`` exactly: the faster side's stride ``v (1 + |κ|)`` cannot exceed a fresh leg's
full travel, and the tripod walks it (:func:`gait_controller.policy.gait_policy.speed_limit`).  With a leg
lost there is no such formula: the exact search (:func:`gait_controller.policy.optimal.best_walkable_speed`
with ``turn``) finds, on the 0.01 grid of speeds, the fastest one at which a periodic gait with
σ = 1 exists, and some turns cannot be walked at all (a left leg lost and κ = -1: the left side
would have to carry the whole stride on two legs).

That search takes from under a second to five minutes per (leg, κ) cell, too long for every
``hexgait build``; the geometry is fixed for every bank (:data:`gait_controller.core.bank.TRAINED_HIP_SPACING`),
so the table is computed once, kept here, and checked: ``python -m benchmarks.turn_limits --check``
recomputes every cell (about ten minutes), ``tests/test_policy_turning.py`` the quick ones and the
mirror symmetry.  The bank build writes it into the bank (``turn_limits``), where the controller
reads it; legs 4-6 are the mirror images of legs 3-1 (leg L at κ is leg 7 - L at -κ).

``0.0`` = no speed on the grid holds σ = 1 at that turn with that leg lost (the policy then turns
less, T2).
"""

from __future__ import annotations

# The turns of the table (κ = 0 is the failure network's own speed, not in the table).
TURNS: tuple[float, ...] = (-1.0, -0.5, -0.25, 0.25, 0.5, 1.0)
LEARNT_LEGS = (1, 2, 3)

# (failed leg, turn) -> fastest speed with sigma = 1 (0.01 grid), from optimal.best_walkable_speed
# with the default geometry; python -m benchmarks.turn_limits --write regenerates it.
# turn-limits:begin
FAILURE_TURN_LIMITS: dict[tuple[int, float], float] = {
    (1, -1.0): 0.5, (1, -0.5): 0.33, (1, -0.25): 0.36, (1, 0.25): 0.36, (1, 0.5): 0.33, (1, 1.0): 0.5,
    (2, -1.0): 0.0, (2, -0.5): 0.13, (2, -0.25): 0.26, (2, 0.25): 0.33, (2, 0.5): 0.33, (2, 1.0): 0.5,
    (3, -1.0): 0.0, (3, -0.5): 0.11, (3, -0.25): 0.16, (3, 0.25): 0.16, (3, 0.5): 0.11, (3, 1.0): 0.0,
}
# turn-limits:end


# The speeds rule T2 turns at where they are below the fastest: with a rear leg lost (leg 3, and leg
# 4 as its mirror) the fastest turning gaits are single rigid gaits, entered within 3 steps from few
# states (from none of the straight gait's at (0.11, ±0.5): benchmarks.turn_entry), so a turn change
# there took up to 12 steps to the turn asked.  About 3/4 of the fastest (0.08 of 0.11 at ±0.5, 0.12
# of 0.16 at ±0.25, on the 0.01 grid) the gaits have slack: over the 800 random turn changes of
# benchmarks.rear_leg_turns, 777 reach the turn asked within 3 steps and 785 the commanded strides
# (575 and 687 at the fastest), at most 5 steps, no fall; 0.09 and 0.14 gave 547 and 642, at most 14.
REAR_LEG_TURN_SPEEDS: dict[tuple[int, float], float] = {(3, -0.5): 0.08, (3, -0.25): 0.12, (3, 0.25): 0.12, (3, 0.5): 0.08}


def exact_limit(leg: int, turn: float) -> float:
    """The exact search's answer for one cell (0.0 where no grid speed holds σ = 1, or where the
    search's graph grows beyond its limit before one is found)."""
    from .optimal import OptimalError, best_walkable_speed

    try:
        best = best_walkable_speed(leg, turn=turn)
    except OptimalError:
        return 0.0
    return 0.0 if best is None else float(best.v_d)


def turn_limits(legs=range(1, 7), turns=TURNS) -> list[tuple[int, float, float]]:
    """``(failed_leg, turn, v_max)`` for the bank's ``turn_limits``, the speeds rule T2 turns at:
    legs 1-3 from the table (the fastest, or :data:`REAR_LEG_TURN_SPEEDS` where that is set), legs
    4-6 their mirror images."""
    out = []
    for leg in legs:
        for k in turns:
            src = (leg, k) if leg in LEARNT_LEGS else (7 - leg, -k)
            out.append((leg, k, REAR_LEG_TURN_SPEEDS.get(src, FAILURE_TURN_LIMITS[src])))
    return out
