"""The benchmark's baseline: the paper's learner written as a straightforward per-seed numpy loop.

This is what one would write first with numpy (paper sections 2-4, DESIGN 2-3): the network's
centres and weights as arrays, activations, outputs and the weight update vectorised over rules
and legs, ``np.linalg.norm(W, 2)`` for the largest singular value, numpy's own generator for the
noise, and one Python loop over gait steps per seed.  It is the yardstick for issue 5 point 6
(the sweep's learner must be at least 10x faster) and is kept here on purpose; it is not used for
results (its random numbers differ from the core's, so its seeds do not match the core's).
"""

from __future__ import annotations

import numpy as np

HIP_X = np.array([12.0, 0.0, -12.0, -12.0, 0.0, 12.0])
MAX_LEGLIM = 10.0
LEFT = np.array([True, True, True, False, False, False])
RIGHT = ~LEFT


def _trace(feet: np.ndarray, stance: np.ndarray):
    """Centre-line trace of the stance feet's hull, or None if a side has no foot down (DESIGN 2)."""
    lm, rm = stance & LEFT, stance & RIGHT
    if not lm.any() or not rm.any():
        return None
    lf, rf = feet[lm], feet[rm]
    return (lf.min() + rf.min()) / 2.0, (lf.max() + rf.max()) / 2.0


def numpy_train(v_d: float, seed: int, max_steps: int = 3000, window: int = 50) -> dict:
    """Train one seed at speed v_d; returns steps, converged, rules and mean legs down (last window)."""
    rng = np.random.default_rng(seed)
    centres = rng.uniform(0.0, 1.0, (2, 6))
    weights = rng.uniform(-1.0, 1.0, (2, 6))
    leglim = np.full(6, MAX_LEGLIM / 2.0)
    stance = np.ones(6, dtype=bool)
    run, steps, converged = 0, 0, False
    downs: list[int] = []
    for _ in range(max_steps):
        # decide: Eq. 10, rule growth, output
        x = leglim / MAX_LEGLIM
        raw = 1.0 - np.abs(centres - x).sum(axis=1) / 6.0
        if raw.max() < 0.8:
            centres = np.vstack([centres, x + rng.normal(0.0, 0.05, 6)])
            weights = np.vstack([weights, np.zeros(6)])
            raw = 1.0 - np.abs(centres - x).sum(axis=1) / 6.0
        act = np.where(raw > 0.78, raw, 0.0)
        new = act @ weights > 0.0
        # plant (Eq. 2-6)
        feet = HIP_X + leglim - MAX_LEGLIM / 2.0
        old_tr, new_tr = _trace(feet, stance), _trace(feet, new)
        sply = new_tr is not None and new_tr[0] <= 0.0 <= new_tr[1]
        overlap = old_tr is not None and new_tr is not None and max(old_tr[0], new_tr[0]) <= min(old_tr[1], new_tr[1])
        stable = sply and overlap
        dx = 0.0
        if stable:
            lim_p = max(new_tr[1], 0.0) / MAX_LEGLIM
            lim_l = leglim[new].min() / MAX_LEGLIM
            dx = min(v_d, lim_p, lim_l)
            leglim = np.where(new, np.maximum(leglim - dx * MAX_LEGLIM, 0.0), MAX_LEGLIM)
            stance = new
        # reward (Eq. 13)
        if not stable:
            main = -2.5 if (new & LEFT).any() and (new & RIGHT).any() else -3.5
        elif dx == 0.0:
            main = -2.5
        else:
            main = 5.5 * np.exp(-((dx - v_d) ** 2) / (2.0 * 0.05**2)) - 2.5
        down = int(new.sum())
        r = main + 0.35 * down
        # update (Eq. 11-12)
        gamma = 0.01 * np.linalg.norm(weights, 2)
        sign = np.where(new, 1.0, -1.0)
        weights = np.clip(weights + gamma * r * np.outer(act, sign) + rng.normal(0.0, 0.01, weights.shape), -1.0, 1.0)
        steps += 1
        downs.append(down)
        run = run + 1 if stable and abs(dx - v_d) <= 1e-9 else 0
        if run >= window:
            converged = True
            break
    tail = downs[-window:]
    return {"steps": steps, "converged": converged, "rules": len(centres), "legs_down": sum(tail) / len(tail)}
