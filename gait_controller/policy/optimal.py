"""The best periodic gait for the plant, found by exact search: the baseline learned gaits are judged by.

Question: at desired speed ``v_d`` (and with one leg possibly unable to bear load), which periodic
sequence of stance patterns keeps ``dx = v_d`` every gait step without a fall and has the most legs
in power stroke on average?  And, with a failed leg, what is the highest speed that can still be
walked at all?

Method (exact, no heuristics)
-----------------------------

*States.*  A good step (stable, ``dx = v_d``) moves every stance leg back by exactly
``d = v_d * max_leglim``, and a leg put down starts at ``max_leglim``.  So on a walk made of good
steps a leg's travel left is ``max_leglim - m * d`` after ``m`` steps in stance, and the state is
the vector ``m = (m_1..m_6)``, ``m_i = 0`` for a leg in return stroke, ``1 <= m_i <= k`` with
``k = floor(1 / v_d)`` (a leg needs ``d`` of travel to take part in a good step).  Every periodic
gait lives in this finite graph: along a cycle every leg must be lifted at some point (its travel
runs out), after which its travel is on the ``max_leglim - m d`` lattice.  The start state of the
plant (all legs at half travel) is a transient and not part of any cycle.

*Transitions.*  From state ``m`` the command ``S`` (a set of legs in power stroke) is a *good*
transition when the plant would find it stable (``sply`` and the centre-line traces overlap, Eq. 2-3)
and ``dx = min(v_d, lim_p, lim_l) = v_d`` (Eq. 4-5): every stance leg has at least ``d`` travel and
the front end of the new polygon's trace is at least ``d`` ahead of the centre of gravity.  These
tests are evaluated in exact integer arithmetic: ``v_d`` is read as the decimal it is written as
(``0.35`` is 35/100) and all lengths are scaled to integers, so no rounding can decide a boundary
case.  The found cycle is then replayed on the real :class:`plant_models.HexapodPlant` (floats,
``leg_ok`` included) and must give ``stable`` and ``|dx - v_d| <= 1e-9`` in every step, or the
search reports an error.

*Objective.*  Each transition earns the number of legs in power stroke of its pattern; the best
periodic gait is the cycle of maximum mean weight in the good-transition graph.  Two exact steps:

1. **Bound check.**  A leg stays down at most ``k`` steps and then needs at least one step in the
   air, so the mean is at most ``n k / (k + 1)`` for ``n`` working legs (``6k/(k+1)``, DESIGN 3,
   :func:`gait_controller.core.metrics.legs_down_bound`).  A cycle reaches this only if every leg
   repeats "``k`` steps down, one step up", i.e. the gait has period ``k + 1`` and is fixed by the
   legs' phase offsets.  All ``(k+1)^(n-1)`` offset vectors (leg 1's phase fixed by time shift) are
   checked at once with numpy; any stable one is optimal, certified by the bound.
2. **Maximum mean cycle.**  Otherwise the whole state graph (all ``(k+1)^n`` lattice states and all
   commands, vectorised) is built, states without a good successor are pruned until none is left
   (what remains is exactly the states from which the robot can walk for ever), and Howard's policy
   iteration for the maximum cycle mean runs on the rest.  Its answer is optimal: no policy
   improvement (neither in the cycle mean nor in the bias) is possible at termination.  The graph
   is refused with a clear error above ``MAX_GENERAL_STATES`` states.  With the default geometry
   step 1 succeeds at every walkable speed of the 0.05 grid, intact or with any leg failed (the
   bound for the working legs is reached); step 2 decides that a speed is *not* walkable, and finds
   optima below the bound for other geometries (hip_spacing 4, leg 1 failed, v_d 0.25: 27/7 legs
   down against a bound of 4; ``tests/test_optimal.py`` checks it against Karp's theorem).

*Turning* (κ = ``turn`` in [-1, 1]).  A good step is then one the plant walks with ``σ = 1``:
stable, ``lim_p >= v_d``, every left stance leg with at least ``s_L = v_d (1 - κ)`` of travel and
every right one with at least ``s_R = v_d (1 + κ)``.  The lattice has one stride per side:
left legs are on ``max_leglim - m s_L max_leglim`` with ``m <= k_L = floor(1 / s_L)``, right legs
likewise with ``k_R``; a side with stride 0 (κ = ±1) never loses travel, so its legs are only up
or down at full travel.  The bound becomes ``3 k_L/(k_L+1) + 3 k_R/(k_R+1)`` (a stride-0 side
counts 3; with a failed leg, that side counts its two working legs), reached only by gaits where
every leg repeats "``k`` of its side down, one up" with period ``lcm(k_L+1, k_R+1)``, which step 1
enumerates as before; step 2 is unchanged on the two-stride lattice.  κ is read as the decimal it is
written as, like ``v_d``, and κ = 0 is exactly the straight search above.  ``σ = 1`` needs
``v_d (1 + |κ|) <= 1`` (one side's stride would exceed a full travel); the highest such speed where a
gait exists is :func:`best_walkable_speed` with ``turn``.  The replay runs on the turning plant
(``HexapodPlant.step(..., v_d, turn)``) and checks ``dx``, ``d_left`` and ``d_right``.  Long
runs of small strides make the float plant's accumulated rounding visible: where the exact geometry
puts the centre of gravity exactly on the polygon's edge, the plant may find 1e-14 outside it
(v_d 0.2, κ -0.95).  Such a gait is passed over: step 1 tries the next phase vector, step 2 removes
the refused step from the graph and runs again (``method`` says how many); walkable() answers on the
exact lattice alone, best_walkable_speed() takes only a speed whose gait the plant walked.  On the
default geometry the bound is reached in 41 of the 47 cells of the (v_d, κ) table where σ = 1 can
be held; below it (e.g. κ = 0.25 at v_d 0.5: 3 legs down against 3.5) Howard's step finds the
optimum (``docs/beyond-the-paper.md`` has the table, :mod:`benchmarks.turning_table` makes it).

*Highest walkable speed* with a failed leg: speeds ``0.99, 0.98, ... 0.01`` are tried from the
top; a speed is walkable when the pruned graph of step 2 is non-empty (or step 1 already finds a
gait).  The first walkable one is reported, with its best gait.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field
from fractions import Fraction

import numpy as np

from plant_models import HexapodPlant
from plant_models.hexapod import LEFT_LEGS, NUM_LEGS, RIGHT_LEGS

from ..core.metrics import legs_down_bound
from ..core.reward import DX_TOLERANCE

MAX_GENERAL_STATES = 3_000_000
BOUND_CHUNK = 50_000
MAX_PHASE_VECTORS = 50_000_000
MAX_REFUSED = 200  # gaits / steps the float plant may refuse at exact boundaries before the search gives up
SPEED_GRID_STEP = Fraction(1, 100)


class OptimalError(ValueError):
    """A request the exact search cannot answer; the message names the value."""


@dataclass(frozen=True)
class OptimalGait:
    """The best periodic gait at one speed (or the news that there is none).

    ``cycle``: the stance patterns of one period (True = power stroke), leg 1 first, applied from
    the state ``start_leglim`` (normalised travel before the first pattern, 1.0 for legs in the air).
    ``legs_down``: exact mean legs in power stroke as a fraction; ``legs_down_mean`` as a float.
    """

    v_d: float
    failed_leg: int | None
    walkable: bool
    cycle: tuple[tuple[bool, ...], ...]
    start_leglim: tuple[float, ...]
    start_stance: tuple[bool, ...]
    legs_down: Fraction
    bound: float
    method: str
    states: int = 0
    stance_runs: tuple[int, ...] = field(default=())
    turn: float = 0.0
    bound_exact: Fraction | None = None
    working_bound_exact: Fraction | None = None

    @property
    def legs_down_mean(self) -> float:
        return float(self.legs_down)

    @property
    def period(self) -> int:
        return len(self.cycle)

    @property
    def bound_reached(self) -> bool:
        """The mean reaches 6k/(k+1) (never with a failed leg)."""
        return self.walkable and abs(self.legs_down_mean - self.bound) <= 1e-12

    @property
    def working_bound(self) -> float:
        """n k / (k+1) for the n legs that can bear load: the bound a failed leg leaves.

        Turning: the sum over the working legs of k_L/(k_L+1) or k_R/(k_R+1) (1 for a side that
        never runs short of travel).
        """
        if self.working_bound_exact is not None:
            return float(self.working_bound_exact)
        n = NUM_LEGS - (self.failed_leg is not None)
        return self.bound * n / NUM_LEGS

    @property
    def legs_down_optimum(self) -> float | None:
        """The best mean legs down at (v_d, turn) with sigma = 1 every step, None where there is none."""
        return self.legs_down_mean if self.walkable else None

    @property
    def strides(self) -> tuple[float, float]:
        """(s_L, s_R): the left and right stance legs' strides a good step realises (normalised)."""
        return self.v_d * (1.0 - self.turn), self.v_d * (1.0 + self.turn)

    @property
    def working_bound_reached(self) -> bool:
        return self.walkable and abs(self.legs_down_mean - self.working_bound) <= 1e-12

    def to_dict(self) -> dict:
        return {
            "v_d": self.v_d,
            "turn": self.turn,
            "failed_leg": self.failed_leg,
            "walkable": self.walkable,
            "legs_down_mean": self.legs_down_mean if self.walkable else None,
            "legs_down_optimum": self.legs_down_optimum,
            "legs_down_exact": f"{self.legs_down.numerator}/{self.legs_down.denominator}" if self.walkable else None,
            "bound": self.bound,
            "bound_reached": self.bound_reached,
            "working_bound": self.working_bound,
            "working_bound_reached": self.working_bound_reached,
            "strides": list(self.strides),
            "period": self.period,
            "cycle": [[int(s) for s in p] for p in self.cycle],
            "start_leglim": list(self.start_leglim),
            "start_stance": [int(s) for s in self.start_stance],
            "method": self.method,
            "states": self.states,
        }


# -- exact lattice model ---------------------------------------------------------------------
def side_strides(v_d: Fraction, turn: Fraction) -> tuple[Fraction, Fraction]:
    """(s_L, s_R): the strides a good step asks of the left and right stance legs, exactly."""
    return v_d * (1 - turn), v_d * (1 + turn)


def stance_cap(s: Fraction) -> int | None:
    """How many good steps a leg placed at full travel can push with stride s: floor(1/s), None if s = 0."""
    return None if s == 0 else math.floor(1 / s)


class _Lattice:
    """The plant's good-step rules on the ``max_leglim - m d_i`` lattice, in exact integers.

    ``d_i`` is leg i's stride (``s_L`` or ``s_R`` times ``max_leglim``); a leg on a side with stride 0
    (κ = ±1) never loses travel, so its state is only up (0) or down at full travel (1).
    """

    def __init__(self, v_d: Fraction, failed_leg: int | None, hip_spacing: float, max_leglim: float,
                 turn: Fraction = Fraction(0)):
        h, L = Fraction(str(hip_spacing)), Fraction(str(max_leglim))
        self.v_d, self.turn = v_d, turn
        d = v_d * L
        s_left, s_right = side_strides(v_d, turn)
        self.strides = (s_left, s_right)
        d_side = [s_left * L, s_right * L]
        scale = math.lcm(h.denominator, L.denominator, d.denominator, *(x.denominator for x in d_side)) * 2
        self.L = int(L * scale)
        self.d = int(d * scale)  # the body's furthering v_d * max_leglim: what lim_p must allow
        hs = int(h * scale)
        self.hip = np.array([hs, 0, -hs, -hs, 0, hs], dtype=np.int64)
        self.k = math.floor(Fraction(1) / v_d) if v_d > 0 else 0
        side_of = [0 if i in LEFT_LEGS else 1 for i in range(NUM_LEGS)]
        self.dleg = np.array([int(d_side[side_of[i]] * scale) for i in range(NUM_LEGS)], dtype=np.int64)
        caps = [stance_cap(self.strides[side_of[i]]) for i in range(NUM_LEGS)]
        self.side_k = (stance_cap(s_left), stance_cap(s_right))
        # Per leg: the most steps in stance (unbounded: a sentinel no count reaches) and the
        # largest state value (an unbounded leg's state saturates at 1 = down at full travel).
        self.kleg = np.array([np.iinfo(np.int64).max if c is None else c for c in caps], dtype=np.int64)
        self.top = np.array([1 if c is None else c for c in caps], dtype=np.int64)
        self.unbounded = np.array([c is None for c in caps])
        self.ok = np.array([i + 1 != failed_leg for i in range(NUM_LEGS)])
        self.working = [i for i in range(NUM_LEGS) if self.ok[i]]
        # Commands that only use legs able to bear load (a failed leg commanded down stays up, so
        # commanding it changes nothing; leaving it out keeps the graph small).
        self.masks = [m for m in range(1, 64) if all(self.ok[i] or not (m >> i) & 1 for i in range(NUM_LEGS))]

    def feet(self, m: np.ndarray) -> np.ndarray:
        """Foot x of every leg (scaled units) for states m (shape (N, 6)), before the body moves."""
        lim = np.where(m > 0, self.L - m * self.dleg, self.L)
        return self.hip + lim - self.L // 2

    @staticmethod
    def trace(feet: np.ndarray, stance: np.ndarray):
        """Centre-line trace of the stance feet as (2*lo, 2*hi, exists), vectorised over rows."""
        big = np.iinfo(np.int64).max // 4
        fl, fr = feet[:, list(LEFT_LEGS)], feet[:, list(RIGHT_LEGS)]
        sl, sr = stance[:, list(LEFT_LEGS)], stance[:, list(RIGHT_LEGS)]
        lo = np.where(sl, fl, big).min(1) + np.where(sr, fr, big).min(1)
        hi = np.where(sl, fl, -big).max(1) + np.where(sr, fr, -big).max(1)
        return lo, hi, sl.any(1) & sr.any(1)

    def _placed(self, feet: np.ndarray, new: np.ndarray):
        """The new polygon's tests that need no previous one: sply and lim_p >= v_d (Eq. 2, 4)."""
        nlo, nhi, nex = self.trace(feet, new)
        return nex & (nlo <= 0) & (0 <= nhi) & (nhi >= 2 * self.d), nlo, nhi, nex

    def good(self, m: np.ndarray, new: np.ndarray) -> np.ndarray:
        """Which rows (state m, command new) are good steps: stable and sigma == 1 (dx == v_d).

        Stable (Eq. 2-3) with lim_p >= v_d, and every stance leg has at least its side's stride of
        travel left (``lim_L >= s_L``, ``lim_R >= s_R``; for κ = 0 both are Eq. 5's lim_l >= v_d).
        """
        feet = self.feet(m)
        olo, ohi, oex = self.trace(feet, m > 0)
        placed, nlo, nhi, nex = self._placed(feet, new)
        overlap = oex & nex & (np.maximum(olo, nlo) <= np.minimum(ohi, nhi))
        lim_l_ok = ~(new & (m >= self.kleg)).any(1)  # every stance leg keeps >= its stride of travel
        return placed & overlap & lim_l_ok

    def advance(self, m: np.ndarray, new: np.ndarray) -> np.ndarray:
        return np.where(new, np.minimum(m + 1, self.top), 0)

    def normalised_leglim(self, m) -> tuple[float, ...]:
        return tuple(float(Fraction(self.L - int(mi) * int(di), self.L)) if mi > 0 else 1.0
                     for mi, di in zip(m, self.dleg))

    def leg_bound(self, i: int) -> Fraction:
        """Leg i's largest share of steps in stance: k/(k+1), 1 for a leg that never runs short, 0 if failed."""
        if not self.ok[i]:
            return Fraction(0)
        if self.unbounded[i]:
            return Fraction(1)
        k = int(self.kleg[i])
        return Fraction(k, k + 1)

    def bound(self) -> Fraction:
        """Mean legs down no periodic gait of good steps can exceed (sum of the working legs' shares)."""
        return sum((self.leg_bound(i) for i in range(NUM_LEGS)), Fraction(0))


def _bits(mask: int) -> np.ndarray:
    return np.array([(mask >> i) & 1 == 1 for i in range(NUM_LEGS)])


def _bound_gait(lat: _Lattice) -> tuple[np.ndarray, list[np.ndarray]] | None:
    """Step 1: the first gait where every working leg repeats k_i down / 1 up, or None."""
    return next(_bound_gaits(lat), None)


def _bound_gaits(lat: _Lattice):
    """Step 1's gaits, every working leg repeating k_i down / 1 up: (start state, cycle), in order.

    Leg i with phase p is in the air at steps t with (t + p) % (k_i+1) == 0 and down otherwise; its
    stance count at step t is then (t + p) % (k_i+1).  A leg whose side has stride 0 (κ = ±1) is
    down at every step.  The gait's period is the lcm of the legs' k_i + 1; the first periodic leg's
    phase is fixed by a time shift and all the others' phase vectors are tested together.
    """
    work = lat.ok.astype(bool)
    if any(lat.kleg[i] < 1 for i in lat.working) or len(lat.working) < 2:
        return
    periodic = [i for i in lat.working if not lat.unbounded[i]]
    steady = work & lat.unbounded  # working legs that stay down
    if not periodic:
        return
    per = np.ones(NUM_LEGS, dtype=np.int64)
    for i in periodic:
        per[i] = lat.kleg[i] + 1
    P = math.lcm(*(int(per[i]) for i in periodic))
    moving = np.zeros(NUM_LEGS, dtype=bool)
    moving[periodic] = True
    # The time shift fixes the phase of a leg with the longest period (the first such leg: leg 1
    # when all periods are equal, as when going straight); the others' phases are enumerated.
    ref = max(periodic, key=lambda i: per[i])
    others = [i for i in periodic if i != ref]
    total = math.prod(int(per[i]) for i in others)
    if total > MAX_PHASE_VECTORS:
        turn = f", turn = {float(lat.turn):g}" if lat.turn else ""
        raise OptimalError(
            f"v_d = {float(lat.v_d):g}{turn}: the phase-offset search would test {total} phase vectors "
            f"(limit {MAX_PHASE_VECTORS}; legs stay down up to {int(per[ref]) - 1} steps); try a higher speed"
            + (" or a turn further from +-1" if lat.turn else "")
        )
    # Chunks, so that the first stable phase vector ends the search without building all of them.
    for start in range(0, total, BOUND_CHUNK):
        idx = np.arange(start, min(start + BOUND_CHUNK, total))
        phases = np.zeros((len(idx), NUM_LEGS), dtype=np.int64)
        for leg in others:
            phases[:, leg] = idx % per[leg]
            idx = idx // per[leg]
        for t in range(P):
            # state before step t: stance count (t - 1 + p) % P_i on periodic legs (0 = in the air)
            m = np.where(moving, (t - 1 + phases) % per, np.where(steady, 1, 0))
            new = steady | (moving & ((t + phases) % per != 0))
            phases = phases[lat.good(m, new)]
            if len(phases) == 0:
                break
        for p in phases:
            m0 = np.where(moving, (p - 1) % per, np.where(steady, 1, 0))
            yield m0, [steady | (moving & ((t + p) % per != 0)) for t in range(P)]


def _state_graph(lat: _Lattice):
    """Step 2's graph: all lattice states, successor index per command (-1 = not a good step)."""
    legs = lat.working
    bases = [int(lat.top[leg]) + 1 for leg in legs]
    n = math.prod(bases)
    if n > MAX_GENERAL_STATES:
        turn = f", turn = {float(lat.turn):g}" if lat.turn else ""
        raise OptimalError(
            f"v_d = {lat.d / lat.L:g}{turn}: no gait reaches the bound, and the full state graph for the general "
            f"search has {n} states (limit {MAX_GENERAL_STATES}); try a higher speed"
        )
    idx = np.arange(n)
    m = np.zeros((n, NUM_LEGS), dtype=np.int64)
    weights = np.zeros(NUM_LEGS, dtype=np.int64)
    w = 1
    for leg, base in zip(legs, bases):
        m[:, leg] = (idx // w) % base
        weights[leg] = w
        w *= base
    succ = np.full((n, len(lat.masks)), -1, dtype=np.int32 if n < 2**31 else np.int64)
    for j, mask in enumerate(lat.masks):
        new = np.broadcast_to(_bits(mask), m.shape)
        ok = lat.good(m, new)
        nxt = lat.advance(m, new) @ weights
        succ[:, j] = np.where(ok, nxt, -1)
    return m, succ


def _prune(succ: np.ndarray) -> np.ndarray:
    """States from which an infinite walk of good steps exists (iterated removal of dead ends)."""
    alive = np.ones(len(succ), dtype=bool)
    while True:
        has = ((succ >= 0) & alive[np.maximum(succ, 0)]).any(1)
        new_alive = alive & has
        if new_alive.sum() == alive.sum():
            return alive
        alive = new_alive


def _howard(nodes: list[int], edges: dict[int, list[tuple[int, int, int]]]):
    """Howard policy iteration for the maximum cycle mean.

    ``edges[v]``: (successor, weight, command) with every successor in ``nodes``.  Returns
    (best mean as Fraction, the policy dict v -> edge).  Exact: cycle means are Fractions and
    biases are compared as Fractions, so termination is the true optimality condition.
    """
    policy = {v: max(edges[v], key=lambda e: e[1]) for v in nodes}
    for _ in range(10_000):
        eta, bias = _evaluate(nodes, policy)
        changed = False
        # First improve the cycle mean reached, then (among equal means) the bias.
        for v in nodes:
            best = max(edges[v], key=lambda e: eta[e[0]])
            if eta[best[0]] > eta[v]:
                policy[v] = best
                changed = True
        if not changed:
            for v in nodes:
                cur = bias[v]
                cand = None
                for e in edges[v]:
                    if eta[e[0]] == eta[v]:
                        val = e[1] - eta[v] + bias[e[0]]
                        if val > cur:
                            cur, cand = val, e
                if cand is not None:
                    policy[v] = cand
                    changed = True
        if not changed:
            return max(eta.values()), policy, eta
    raise OptimalError("Howard policy iteration did not terminate (this is a bug)")


def _evaluate(nodes, policy):
    """Cycle mean reached and bias of every node under a policy (a functional graph)."""
    eta: dict[int, Fraction] = {}
    bias: dict[int, Fraction] = {}
    for start in nodes:
        if start in eta:
            continue
        path, pos = [], {}
        v = start
        while v not in eta and v not in pos:
            pos[v] = len(path)
            path.append(v)
            v = policy[v][0]
        if v in pos:  # found a new cycle: path[pos[v]:]
            cyc = path[pos[v]:]
            # The bias is fixed to 0 at the cycle's lowest node: a choice that does not depend on
            # the order nodes are visited in, which Howard's iteration needs to terminate.
            r = cyc.index(min(cyc))
            cyc = cyc[r:] + cyc[:r]
            mean = Fraction(sum(policy[u][1] for u in cyc), len(cyc))
            eta[cyc[0]], bias[cyc[0]] = mean, Fraction(0)
            for u in reversed(cyc[1:]):
                nxt = policy[u][0]
                eta[u], bias[u] = mean, policy[u][1] - mean + bias[nxt]
            path = path[: pos[v]]
        for u in reversed(path):
            nxt = policy[u][0]
            eta[u], bias[u] = eta[nxt], policy[u][1] - eta[nxt] + bias[nxt]
    return eta, bias


def _general(lat: _Lattice):
    """Step 2: (mean, start state, cycle masks, states alive) or None when nothing is walkable."""
    found = _general_cycle(lat, _state_graph(lat), set())
    return None if found is None else found[:4]


def _general_cycle(lat: _Lattice, graph, refuted: set):
    """Step 2 on a graph without the steps in ``refuted`` ((state, command mask) pairs):
    (mean, start state, cycle masks, states alive, cycle's state indices) or None."""
    m, succ = graph
    if refuted:
        succ = succ.copy()
        col = {mask: j for j, mask in enumerate(lat.masks)}
        for v, mask in refuted:
            succ[v, col[mask]] = -1
    alive = _prune(succ)
    nodes = [int(v) for v in np.flatnonzero(alive)]
    if not nodes:
        return None
    edges = {}
    for v in nodes:
        edges[v] = [(int(s), bin(mask).count("1"), mask) for s, mask in zip(succ[v], lat.masks) if s >= 0 and alive[s]]
    mean, policy, eta = _howard(nodes, edges)
    v = next(u for u in nodes if eta[u] == mean)
    seen = {}
    while v not in seen:  # walk to the policy's cycle
        seen[v] = True
        v = policy[v][0]
    start, cycle, visited = v, [], []
    while True:
        nxt, _w, mask = policy[v]
        cycle.append(_bits(mask))
        visited.append((v, mask))
        v = nxt
        if v == start:
            break
    return mean, m[start], cycle, len(nodes), visited


def _replay_failure(v_d: float, failed_leg: int | None, lat: _Lattice, m0, cycle, hip_spacing, max_leglim,
                    turn: float = 0.0) -> tuple[int, str] | None:
    """Replay the cycle three times on the real plant: every step must be stable with sigma == 1
    (dx == v_d and, turning, each side's stride as asked).  None, or (step of the period, message)."""
    plant = HexapodPlant(hip_spacing, max_leglim)
    plant.set_state(list(lat.normalised_leglim(m0)), [bool(v > 0) for v in m0])
    if failed_leg is not None:
        plant.leg_ok[failed_leg - 1] = False
    s_left, s_right = v_d * (1.0 - turn), v_d * (1.0 + turn)
    for rep in range(3):
        for t, pattern in enumerate(cycle):
            res = plant.step([bool(s) for s in pattern], v_d, turn)
            if (not res.stable or abs(res.dx - v_d) > DX_TOLERANCE or abs(res.d_left - s_left) > DX_TOLERANCE
                    or abs(res.d_right - s_right) > DX_TOLERANCE):
                at = f"v_d = {v_d!r}" + (f", turn = {turn!r}" if turn else "")
                return t, (
                    f"{at}: the exact search's cycle fails on the float plant at step {t + 1} of period "
                    f"{rep + 1} (stable={res.stable}, dx={res.dx!r}, d_left={res.d_left!r}, d_right={res.d_right!r}); "
                    f"please report this boundary case"
                )
    return None


def _runs(cycle) -> tuple[int, ...]:
    """Longest stance run per leg within the (cyclic) period."""
    out = []
    P = len(cycle)
    for j in range(NUM_LEGS):
        col = [bool(p[j]) for p in cycle]
        if all(col):
            out.append(P)
            continue
        best = cur = 0
        for s in col + col:
            cur = cur + 1 if s else 0
            best = max(best, cur)
        out.append(best)
    return tuple(out)


def _check_args(v_d: float, failed_leg: int | None, turn: float = 0.0) -> None:
    if isinstance(v_d, bool) or not isinstance(v_d, (int, float)) or not math.isfinite(v_d) or not 0.0 < v_d <= 1.0:
        raise OptimalError(f"v_d must be a number in (0, 1], got {v_d!r}")
    if failed_leg is not None and (isinstance(failed_leg, bool) or failed_leg not in range(1, NUM_LEGS + 1)):
        raise OptimalError(f"failed_leg must be a leg number 1..6 (or None), got {failed_leg!r}")
    if isinstance(turn, bool) or not isinstance(turn, (int, float)) or not math.isfinite(turn) or not -1.0 <= turn <= 1.0:
        raise OptimalError(f"turn must be a number in [-1, 1], got {turn!r}")


def _exact(x: float) -> Fraction:
    """A speed or turn as the decimal it is written as (0.35 is 35/100, not the nearest double)."""
    return Fraction(str(float(x)))


def _lattice(v_d, failed_leg, hip_spacing, max_leglim, turn) -> _Lattice:
    return _Lattice(_exact(v_d), failed_leg, hip_spacing, max_leglim, _exact(turn))


def optimal_gait(
    v_d: float, failed_leg: int | None = None, hip_spacing: float = 12.0, max_leglim: float = 10.0,
    turn: float = 0.0,
) -> OptimalGait:
    """The periodic gait with the most legs in power stroke at speed v_d and turn κ (see the module
    docstring); ``walkable`` is False where no gait holds sigma = 1 (dx = v_d, both strides as asked)."""
    _check_args(v_d, failed_leg, turn)
    turn = float(turn) + 0.0  # -0.0 is straight too
    lat = _lattice(v_d, failed_leg, hip_spacing, max_leglim, turn)
    if turn == 0.0:
        bound, bound_exact, working_exact = legs_down_bound(v_d), None, None
    else:
        intact = _Lattice(lat.v_d, None, hip_spacing, max_leglim, lat.turn)
        bound_exact = intact.bound()
        bound, working_exact = float(bound_exact), lat.bound()
    extra = dict(turn=turn, bound_exact=bound_exact, working_bound_exact=working_exact)
    replay = lambda m0, cycle: _replay_failure(float(v_d), failed_leg, lat, m0, cycle, hip_spacing, max_leglim, turn)
    # Where the exact geometry puts a foot or the centre of gravity exactly on a boundary, the float
    # plant's accumulated rounding can decide the other way: such a gait is passed over (the next
    # bound gait is tried; in Howard's graph that step is removed and the search runs again).
    refused, found = 0, None
    for m0, cycle in _bound_gaits(lat):
        if replay(m0, cycle) is None:
            found = m0, cycle
            break
        refused += 1
        if refused >= MAX_REFUSED:
            break
    if found is not None:
        m0, cycle = found
        mean = Fraction(sum(int(p.sum()) for p in cycle), len(cycle))
        method, states = "bound gait (phase-offset enumeration)", 0
        if refused:
            method += f"; {refused} phase vectors refused by the float plant at an exact boundary"
    else:
        graph, refuted = _state_graph(lat), set()
        while True:
            gen = _general_cycle(lat, graph, refuted)
            if gen is None:
                return OptimalGait(float(v_d), failed_leg, False, (), (), (), Fraction(0), bound,
                                   "max mean cycle (Howard): no cycle", 0, **extra)
            mean, m0, cycle, states, visited = gen
            fail = replay(m0, cycle)
            if fail is None:
                break
            if len(refuted) >= MAX_REFUSED:
                raise OptimalError(fail[1])
            refuted.add(visited[fail[0]])
        method = "max mean cycle (Howard policy iteration)"
        if refuted:
            method += f"; {len(refuted)} steps refused by the float plant at an exact boundary"
    pats = tuple(tuple(bool(s) for s in p) for p in cycle)
    return OptimalGait(
        float(v_d),
        failed_leg,
        True,
        pats,
        lat.normalised_leglim(m0),
        tuple(bool(v > 0) for v in m0),
        mean,
        bound,
        method,
        states,
        _runs(pats),
        **extra,
    )


def walkable(v_d: float, failed_leg: int | None = None, hip_spacing: float = 12.0, max_leglim: float = 10.0,
             turn: float = 0.0) -> bool:
    """Is there any periodic gait of good steps (no fall, sigma = 1: dx == v_d) at this speed and turn?"""
    _check_args(v_d, failed_leg, turn)
    lat = _lattice(v_d, failed_leg, hip_spacing, max_leglim, turn)
    if max(lat.strides) > 1:  # one side would need more than a full stride per step
        return False
    if _bound_gait(lat) is not None:
        return True
    _m, succ = _state_graph(lat)
    return bool(_prune(succ).any())


def side_caps(v_d: float, turn: float = 0.0) -> tuple[int | None, int | None]:
    """(k_L, k_R): most good steps a left / right leg can push from full travel; None for stride 0."""
    s_left, s_right = side_strides(_exact(v_d), _exact(turn))
    return stance_cap(s_left), stance_cap(s_right)


def stride_limit(turn: float) -> float:
    """1 / (1 + |κ|): above this v_d one side's stride would exceed max_leglim, so sigma = 1 cannot hold."""
    return float(1 / (1 + abs(_exact(turn))))


def best_walkable_speed(
    failed_leg: int | None = None, step: Fraction = SPEED_GRID_STEP, hip_spacing: float = 12.0,
    max_leglim: float = 10.0, turn: float = 0.0,
) -> OptimalGait | None:
    """The highest speed on the grid ``step, 2*step, ... 1`` that is walkable (sigma = 1 held at this
    turn), with its best gait.  Speeds above ``1 / (1 + |turn|)`` are skipped without a search."""
    _check_args(1.0, failed_leg, turn)
    n = int(1 / step)
    top = 1 / (1 + abs(_exact(turn)))
    for i in range(n, 0, -1):
        if step * i > top:
            continue
        v = float(step * i)
        if walkable(v, failed_leg, hip_spacing, max_leglim, turn):
            g = optimal_gait(v, failed_leg, hip_spacing, max_leglim, turn)
            if g.walkable:  # (False only if the float plant refused every gait at a boundary)
                return g
    return None


@functools.lru_cache(maxsize=4096)
def legs_down_optimum(v_d: float, turn: float = 0.0, failed_leg: int | None = None, hip_spacing: float = 12.0,
                      max_leglim: float = 10.0) -> float | None:
    """The best mean legs down at (v_d, turn) (``optimal_gait(...).legs_down_mean``), None where sigma = 1
    cannot be held; cached, for sweeps that ask it per entry."""
    return optimal_gait(v_d, failed_leg, hip_spacing, max_leglim, turn).legs_down_optimum
