"""Look-ahead for the ``lookahead`` bank policy: the controller vets each decision on a model of the plant.

The networks learnt each gait at one steady speed on the plant's own states; after a change of
speed, or with a leg lost, they meet leg positions they never saw and may command a step that
falls or stalls.  The ``lookahead`` policy (:mod:`gait_controller.policy.gait_policy`, rules R7-R8) therefore
steps a *model* of the plant before it commands: the plant's own transition function
(:func:`plant_models.hexapod.transition`, injected, so this module imports nothing from
``plant_models`` and the controller FMU carries a copy of the plant module as its model), with
the plant geometry the bank was trained against.

Definitions (``v`` = the speed the step should reach; the model steps the plant at ``v_d``, the
speed the controller commands, its ``v_cmd``: the decision's search has ``v_d = v``; ``κ`` =
``turn``, the turn the model steps at, the controller's ``turn_cmd``; κ = 0 is the straight plant,
operation for operation, so every straight decision is what it was before turning):

- a *good* step is stable with ``dx >= v - DX_TOLERANCE`` (the scenarios' and the learner's
  good step).  With turn the plant's ``dx = σ v_d`` (σ its stride scale), so at ``v_d = v`` a good
  step is one with σ = 1 (to the tolerance): the left stance legs pushed ``d_L = v (1 - κ)``, the
  right ones ``d_R = v (1 + κ)``, the strides commanded;
- a state *can walk* ``n`` steps when some command makes a good step to a state that can walk
  ``n - 1`` (every state can walk 0).  The search is depth first; its children are the network's
  own command first, then every other command that can be good (legs with less travel than a good
  step takes from their side stay up, each side keeps a working leg down), most legs down first,
  among those the ones lifting the legs with least travel first.  The travel a good step takes, in
  units, is per side ``need_L = v a_L m - DX_TOLERANCE a_L m`` with ``a_L = 1 - κ`` and ``need_R``
  likewise with ``a_R = 1 + κ`` (``m`` = max_leglim; evaluated left to right, so at κ = 0 both are
  the straight ``v m - DX_TOLERANCE m`` bit for bit; at κ = 1 the left side needs 0: every working
  left leg may stay down).  A failed search is remembered per state and depth;
  the search stops after :data:`NODE_BUDGET` model steps per decision (then: cannot walk), so a
  decision's cost is bounded;
- the *horizon* at speed ``v`` and turn κ is :func:`horizon` of the slower side's stride
  ``s = v (1 - |κ|)``: ``min(floor(1/s) + 2, MAX_HORIZON)`` steps, ``MAX_HORIZON`` for ``s = 0``
  (κ = ±1).  A leg put down lasts at most ``floor(1/s)`` good steps on the slower side (fewer on
  the faster one), so within the horizon every leg has had to be lifted and put down again at
  least once; a state that can walk that far has come through a whole cycle of its legs.

``choose`` returns the first command, in the order (1) the network's candidates, (2) the other
commands, that makes a good step to a state that can walk the horizon; else (3) *recovery*: the
stable command (furthest first, then most legs down) that starts the shortest sequence of at most
:data:`RECOVERY_DEPTH` stable steps after which (1)-(2) would succeed; else None (the policy then
braces).

Everything is deterministic and in a fixed order, so the C controller (native/gait_policy.c)
makes the same choices.
"""

from __future__ import annotations

import math
from functools import lru_cache

from ..core.reward import DX_TOLERANCE

NUM_LEGS = 6
MAX_HORIZON = 12
# T6: a turning walk with a leg believed failed must last TURN_CYCLES whole cycles of the slower
# side's legs (Search.cycles), at most TURN_HORIZON steps (Search.max_horizon).  There the gaits are
# slow (0.11 at turn 0.5 with a rear leg lost: the slower side's legs stay down up to 18 steps): a
# walk of 12 steps has not come through one cycle of its legs (measured, such a walk ran into a dead
# end two steps later), and one of a single cycle (20 steps there) may still leave the two legs of
# the lost leg's side in step, a dead end a few steps further (measured: rule T8's ways into such
# walks fell and braced; with two cycles they walk on).
TURN_HORIZON = 48
TURN_CYCLES = 2
NODE_BUDGET = 20000  # model steps per decision
RECOVERY_DEPTH = 2
# T7 and T10 (gait_policy; T10 took over T8): a way out of a trap or into a turn may take up to
# ESCAPE_DEPTH stable steps; its search visits at most ESCAPE_STATES states, checks each with at
# most ESCAPE_BUDGET (T7) or ENTRY_BUDGET (T10) model steps and stops after ESCAPE_NODE_BUDGET
# model steps in all.  Measured: the traps a rear leg
# lost at speed leaves take 2 to 5 steps, found (with a check of 2 000, before T8) within 3 119 to
# 107 690 model steps (0.02-0.75 s in Python, the first time).  T8's checks are of T6's walks of two
# slow cycles (40 steps at (0.11, ±0.5)) and need ENTRY_BUDGET: with 2 000 no way into ±0.5 was
# found from a rear leg's straight gait.  The ways into ±0.5 found used up to 299 218 model steps.
# T10's checks of 100 000 and 1 000 000 in all (with its way kept) reach the turn asked within 3
# steps in 550 of the 800 random rear-leg segments of benchmarks/rear_leg_turns.py, against 541
# with 20 000 and 300 000 (533 with those and the way not kept), at 1.6 times the native time;
# with the kept walk renewed (renew_walk, a check of ENTRY_BUDGET) 565.
# The total is T7's and T9's too (their checks stay at ESCAPE_BUDGET).
ESCAPE_DEPTH = 5
ESCAPE_STATES = 10_000
ESCAPE_BUDGET = 2000
ENTRY_BUDGET = 100_000
# T10's second pass, where its first (checks of ENTRY_BUDGET) found no way: checks of
# ENTRY_RETRY_BUDGET, on a total of its own.  The first pass's failing checks near the start may
# take the whole total (63 checks at depth 1, most of them failing after a full search, in walk
# 1013's first segment); with the smaller checks the same total reaches the states further out.
ENTRY_RETRY_BUDGET = 10_000
ESCAPE_NODE_BUDGET = 1_000_000
# Model steps remembered per KinematicModel (a pure cache, cleared when full).  The searches of
# successive decisions, and R9's checks from neighbouring states, step the same states with the
# same commands again and again: one speed-steps run makes 1.4 million model steps, 0.23 million
# of them distinct.
# escape_by's checks (T10's are of up to 100 000 model steps) step states that are mostly new, and
# skip the memo (KinematicModel.step_unmemoised): measured on 150 of the random turning inputs of
# tests/test_native_turning_policy.py, the in-process look-ahead takes 88 and 78 s against 112 and
# 111 s through the memo (two runs each, the same decisions); the speed-steps and
# path-with-leg-failure scenarios are unchanged within the noise.
STEP_MEMO = 1 << 16  # about 40 MB when full (and its fall set, cleared with it); a bigger memo measured no faster

# The 64 commands, most legs down first, then by the bit pattern (leg 1 = lowest bit).
COMMANDS = tuple(
    sorted(
        (tuple(bool(c >> j & 1) for j in range(NUM_LEGS)) for c in range(64)),
        key=lambda s: (-sum(s), sum(1 << j for j in range(NUM_LEGS) if s[j])),
    )
)


def _lifted_travel(c, lift, ok) -> float:
    """Travel of the working legs command c lifts, summed leg 1 to 6."""
    t = 0.0
    for j in range(NUM_LEGS):
        if not c[j] and ok[j]:
            t += lift[j]
    return t


def _supported_subsets(able: int) -> tuple:
    """Commands (in COMMANDS order) with legs down only among ``able`` and a leg down each side."""
    out = []
    for c in COMMANDS:
        bits = sum(1 << j for j in range(NUM_LEGS) if c[j])
        if bits & ~able or not any(c[:3]) or not any(c[3:]):
            continue
        out.append(c)
    return tuple(out)


_SUPPORTED_SUBSETS = tuple(_supported_subsets(a) for a in range(64))
_BOTH_SIDES = _SUPPORTED_SUBSETS[63]  # COMMANDS with a leg down on each side


@lru_cache(maxsize=1 << 16)
def _good_commands(leglim: tuple, need_left: float, need_right: float, leg_ok: tuple) -> tuple:
    """:meth:`Search.good_commands` for leg positions ``leglim`` (units) and the travel a good step
    takes from a left (legs 1-3) and a right (legs 4-6) stance leg; a pure function, memoised
    (the searches ask for the same states often)."""
    able = 0
    for j in range(NUM_LEGS):
        if leg_ok[j] and leglim[j] >= (need_left if j < 3 else need_right):
            able |= 1 << j
    out = list(_SUPPORTED_SUBSETS[able])
    # Same number of legs down: lift the legs with least travel first (stable sort).
    lift = [leglim[j] if leg_ok[j] else 0.0 for j in range(NUM_LEGS)]
    out.sort(key=lambda c: (-sum(c), _lifted_travel(c, lift, leg_ok)))
    return tuple(out)


class KinematicModel:
    """The plant's transition function with its geometry: what the controller predicts with.

    ``transition`` is :func:`plant_models.hexapod.transition` (or the FMU's copy of it).  States
    are ``(leglim in units, stance)`` tuples exactly as the plant keeps them.

    :meth:`step` is a pure function of its arguments (given the transition and the geometry), so
    its results are memoised: a remembered step returns the very tuple computed the first time.
    (Keys compare floats with ``==``, so 0.0 and -0.0 share an entry; the plant never makes -0.0
    and the searches only compare the values, so no choice can differ.)
    """

    def __init__(self, transition, hip_spacing: float = 12.0, max_leglim: float = 10.0):
        self.transition = transition
        self.hip_spacing = float(hip_spacing)
        self.max_leglim = float(max_leglim)
        h = self.hip_spacing
        self.hip_x = (h, 0.0, -h, -h, 0.0, h)
        self._memo: dict = {}
        self._falls: set = set()

    def step(self, state, command, v_d: float, leg_ok, turn: float = 0.0):
        """(stable, dx, next state) of the plant stepped at speed ``v_d`` and turn ``turn``; after
        a fall the state is unchanged.

        Whether a step falls (Eq. 2-3) depends on the state, the command and the legs that can bear
        load, not on the speed or the turn: a fall seen once is remembered for every speed and turn
        (the searches try the same commands from a state at several turns; about two thirds of
        their model steps fall)."""
        if command.__class__ is not tuple:
            command = tuple(command)
        if leg_ok.__class__ is not tuple:
            leg_ok = tuple(leg_ok)
        key = (state, command, v_d, leg_ok, turn)
        memo = self._memo
        out = memo.get(key)
        if out is None:
            if len(memo) >= STEP_MEMO:
                memo.clear()
                self._falls.clear()
            falls = (state, command, leg_ok)
            if falls in self._falls:
                out = memo[key] = (False, 0.0, state)
            else:
                out = memo[key] = self._step(state, command, v_d, leg_ok, turn)
                if not out[0]:
                    self._falls.add(falls)
        return out

    def step_unmemoised(self, state, command, v_d: float, leg_ok, turn: float = 0.0):
        """:meth:`step` without its memo, for searches whose states are mostly new (rule T10's
        checks: a memo that is hit about one time in five costs more than it saves)."""
        if command.__class__ is not tuple:
            command = tuple(command)
        if leg_ok.__class__ is not tuple:
            leg_ok = tuple(leg_ok)
        return self._step(state, command, v_d, leg_ok, turn)

    def _step(self, state, command, v_d: float, leg_ok, turn: float = 0.0):
        leglim, stance = state
        res, after = self.transition(self.hip_x, self.max_leglim, leglim, stance, leg_ok, command, v_d, turn)
        if not res.stable:
            return False, 0.0, state
        return True, res.dx, (tuple(after), res.stance)

    def from_inputs(self, x, stance) -> tuple:
        """A state from the controller's inputs (normalised leglim) and the stance it believes."""
        m = self.max_leglim
        return (tuple(v * m for v in x), tuple(bool(s) for s in stance))


def horizon(v: float, turn: float = 0.0, cap: int = MAX_HORIZON, cycles: int = 1) -> int:
    """Steps a good walk must last at speed v and turn κ: with ``s = v (1 - |κ|)`` (the slower
    side's stride; ``s = v`` bit for bit at κ = 0), ``cycles`` (floor(1/s) + 2), at most ``cap``
    (also for s so small that 1/s overflows, and for s = 0); ``cap`` is MAX_HORIZON and ``cycles``
    1 but in rule T6 (TURN_HORIZON, TURN_CYCLES)."""
    s = v * (1.0 - abs(turn))
    if s <= 0.0:
        return cap
    k = 1.0 / s
    if k >= cap - 2:
        return cap
    return min(cycles * (int(math.floor(k)) + 2), cap)


class Search:
    """One decision's look-ahead (fresh per decision: its memory and budget are per decision)."""

    def __init__(self, model: KinematicModel, v_d: float, v: float, leg_ok, propose=None, turn: float = 0.0):
        self.model = model
        self.v_d = v_d
        self.v = v
        self.turn = turn  # the model steps at this turn (the decision's turn_cmd)
        self.leg_ok = tuple(leg_ok)
        self.step = model.step  # the model's step (escape_by's checks step it without the memo)
        self.propose = propose  # state -> the network's command there (or None)
        self.budget = NODE_BUDGET
        self.max_horizon = MAX_HORIZON  # the horizon's cap (TURN_HORIZON in rule T6)
        self.cycles = 1  # the slower side's cycles a good walk must last (TURN_CYCLES in rule T6)
        self.failed: dict = {}  # state -> largest depth it was shown unable to walk
        self.path = None  # a dict: can_walk's good walk found, its command at each depth (escape_by's)
        self.m = model.max_leglim
        # the travel a good step takes from a left and a right stance leg (good_commands)
        a_left, a_right = 1.0 - turn, 1.0 + turn
        self._need = (v * a_left * self.m - DX_TOLERANCE * a_left * self.m, v * a_right * self.m - DX_TOLERANCE * a_right * self.m)

    def good_commands(self, state) -> tuple:
        """Commands that can make a good step from ``state`` (a necessary condition), in order."""
        return _good_commands(tuple(state[0]), self._need[0], self._need[1], self.leg_ok)

    def good(self, state, command):
        """The next state if ``command`` makes a good step, else None."""
        self.budget -= 1
        stable, dx, nxt = self.step(state, command, self.v_d, self.leg_ok, self.turn)
        if stable and dx >= self.v - DX_TOLERANCE:
            return nxt
        return None

    def can_walk(self, state, n: int) -> bool:
        if n <= 0:
            return True
        if self.failed.get(state, 0) >= n:
            return False
        first = self.propose(state) if self.propose is not None else None
        order = self.good_commands(state)
        if first is not None and first in order:
            order = (first,) + tuple(c for c in order if c != first)
        for c in order:
            if self.budget <= 0:
                return False
            nxt = self.good(state, c)
            if nxt is not None and self.can_walk(nxt, n - 1):
                if self.path is not None:
                    self.path[n] = c
                return True
        if self.budget > 0:  # a search cut by the budget proves nothing
            self.failed[state] = max(self.failed.get(state, 0), n)
        return False

    def walk_from(self, state, candidates=(), accept=None):
        """(command, "network" | "plan") of the first good step to a state that can walk the
        horizon (and that ``accept(state, command, next state)`` accepts, if given)."""
        h = horizon(self.v, self.turn, self.max_horizon, self.cycles) - 1
        tried = set()
        for c in candidates:
            tried.add(c)
            nxt = self.good(state, c)
            if nxt is not None and self.can_walk(nxt, h) and (accept is None or accept(state, c, nxt)):
                return c, "network"
        for c in self.good_commands(state):
            if c in tried or self.budget <= 0:
                continue
            nxt = self.good(state, c)
            if nxt is not None and self.can_walk(nxt, h) and (accept is None or accept(state, c, nxt)):
                return c, "plan"
        return None

    def reaches(self, state, depth: int = RECOVERY_DEPTH) -> bool:
        """A good walk of the horizon starts from ``state`` within ``depth`` stable steps."""
        return self._reaches(state, depth)

    def choose(self, state, candidates=(), accept=None, safe=None):
        """The command to give now and who chose it ("network", "plan", "recover"), or None.
        With ``accept``, a good step it accepts is looked for first; with ``safe`` before that, a
        good step it accepts, then the shortest recovery whose first step it accepts."""
        if safe is not None:
            found = self.walk_from(state, candidates, safe) or self._recovery(state, safe)
            if found is not None:
                return found
        if accept is not None:
            found = self.walk_from(state, candidates, accept)
            if found is not None:
                return found
        found = self.walk_from(state, candidates)
        if found is not None:
            return found
        return self._recovery(state)

    def _recovery(self, state, first=None):
        """(command, "recover"): the first step of the shortest recovery (at most RECOVERY_DEPTH
        stable steps to a state a good walk starts from) whose step ``first(state, command, next
        state)`` accepts, if given; or None."""
        for depth in range(1, RECOVERY_DEPTH + 1):  # shortest recovery first
            for c, nxt in self._stable_moves(state):
                if (first is None or first(state, c, nxt)) and self._reaches(nxt, depth - 1):
                    return c, "recover"
        return None

    def _stable_moves(self, state) -> list:
        """(command, next state) of the stable steps that change the state, furthest first."""
        out = []
        step, v_d, ok, turn = self.step, self.v_d, self.leg_ok, self.turn
        for c in _BOTH_SIDES:
            if self.budget <= 0:
                break
            self.budget -= 1
            stable, dx, nxt = step(state, c, v_d, ok, turn)
            if stable and nxt != state:
                out.append((-dx, len(out), c, nxt))
        out.sort()
        return [(c, nxt) for _, _, c, nxt in out]

    def _reaches(self, state, depth: int) -> bool:
        """A good walk of the horizon starts from ``state`` after at most ``depth`` stable steps."""
        if self.walk_from(state) is not None:
            return True
        if depth <= 0 or self.budget <= 0:
            return False
        return any(self._reaches(nxt, depth - 1) for _, nxt in self._stable_moves(state))


def escape(model: KinematicModel, state, v: float, turn: float, leg_ok, max_horizon: int = MAX_HORIZON, cycles: int = 1):
    """T7's search: ``(command, κ)``, the first step of the shortest way out of ``state`` to a state
    from which a good walk at ``(v, turn)`` (of the horizon, ``max_horizon`` its cap, ``cycles`` its
    cycles) starts: :func:`escape_by` with steps at speed ``v``, each at ``turn`` or on the spot (κ =
    +1 or -1, one side standing; a step at κ = ±1 needs no travel of that side's legs), in the
    order: turn, then +1, then -1 (each turn once); a state's check is a search of at most
    ESCAPE_BUDGET model steps.  A pure function of its arguments (native/lookahead.c ``la_escape``
    is its twin)."""
    turns = (turn,) + tuple(k for k in (1.0, -1.0) if k != turn)
    way = escape_by(model, state, v, turn, leg_ok, tuple((v, k) for k in turns), (ESCAPE_BUDGET,), max_horizon, cycles)
    return None if way is None else (way[0], way[1][1])


def _way_steps(queue, i: int, command, move, walk, path, h: int) -> tuple:
    """escape_by's steps: the way to queue entry ``i``'s state and its last step (command, move),
    then the check's good walk from there (``walk``, then ``path``'s commands from depth h down),
    each (command, move), the move None for the walk's steps (taken at the search's goal)."""
    way = [(command, move)]
    while i > 0:
        _, _, parent, c, m = queue[i]
        way.append((c, m))
        i = parent
    way.reverse()
    return tuple(way) + _walk_steps(walk, path, h)


def _walk_steps(walk, path, h: int) -> tuple:
    """A check's good walk as (command, None) steps: its first command ``walk``, then ``path``'s
    commands from depth h down (escape_by's and renew_walk's)."""
    return ((walk, None),) + tuple((path[q], None) for q in range(h, 0, -1))


def _check_search(model: KinematicModel, v: float, turn: float, leg_ok, max_horizon: int, cycles: int) -> Search:
    """The search of escape_by's and renew_walk's checks: good walks at ``(v, turn)`` of the
    horizon (``max_horizon`` its cap, ``cycles`` its cycles), its path kept, the model stepped
    without its memo."""
    goal = Search(model, v, v, leg_ok, None, turn)
    goal.max_horizon = max_horizon
    goal.cycles = cycles
    goal.path = {}
    goal.step = model.step_unmemoised
    return goal


def escape_by(model: KinematicModel, state, v: float, turn: float, leg_ok, moves, checks: tuple,
              max_horizon: int = MAX_HORIZON, cycles: int = 1):
    """``(command, (v_m, κ_m), steps)``: the first step of the shortest way out of ``state`` to a state
    from which a good walk at ``(v, turn)`` (of the horizon, ``max_horizon`` its cap, ``cycles`` its
    cycles) starts, and the move (speed, turn) it is taken at: at most ESCAPE_DEPTH stable steps,
    each at one of ``moves`` ((speed, turn) pairs, tried in that order).  Breadth first, each state
    once, each move's steps by R8's recovery order (furthest first, then COMMANDS); a state's check
    is a search of at most ``check`` model steps, one search for all the checks (a state it showed
    unable to walk stays so).  One pass per ``check`` of ``checks``, in order, each of at most
    ESCAPE_STATES visited states and ESCAPE_NODE_BUDGET model steps (the moves' steps and the
    checks' together); the next pass only where a pass found no way (T10's second pass of smaller
    checks gets further from the start on the same total).
    None when no pass finds a way.  ``steps`` is the whole way, then the
    good walk of the horizon the check found from its end, as (command, move) pairs, the move
    None for the walk's steps (at ``(v, turn)``): what rule T10 keeps to.  A pure function of its
    arguments (native/lookahead.c ``la_escape_by`` is its twin)."""
    goal = _check_search(model, v, turn, leg_ok, max_horizon, cycles)  # one search for every check: what it shows unable to walk holds for all
    h = horizon(v, turn, max_horizon, cycles) - 1
    for check in checks:
        way = _escape_pass(model, state, leg_ok, moves, check, goal, h)
        if way is not None:
            return way
    return None


def _escape_pass(model: KinematicModel, state, leg_ok, moves, check: int, goal: Search, h: int):
    """One pass of :func:`escape_by` with checks of ``check`` model steps (``goal`` the checks'
    search, ``h`` its walk's depth)."""
    seen = {state}
    queue = [(state, 0, -1, None, None)]  # state, depth, the entry it was reached from, by which step (command, move)
    left = ESCAPE_NODE_BUDGET
    i = 0
    while i < len(queue):
        st, depth = queue[i][:2]
        i += 1
        if depth >= ESCAPE_DEPTH:
            break
        for m in moves:
            search = Search(model, m[0], m[0], leg_ok, None, m[1])
            found = search._stable_moves(st)
            left -= NODE_BUDGET - search.budget
            for c, nxt in found:
                if nxt in seen:
                    continue
                if len(seen) >= ESCAPE_STATES or left <= 0:
                    return None
                seen.add(nxt)
                goal.budget = min(check, left)
                walk = goal.walk_from(nxt)
                left -= min(check, left) - goal.budget
                if walk is not None:
                    steps = _way_steps(queue, i - 1, c, m, walk[0], goal.path, h)
                    return steps[0] + (steps,)
                queue.append((nxt, depth + 1, i - 1, c, m))
    return None


def renew_walk(model: KinematicModel, state, v: float, turn: float, leg_ok, check: int,
               max_horizon: int = MAX_HORIZON, cycles: int = 1):
    """Rule T10's renewal of a kept walk: a good walk at ``(v, turn)`` of the horizon
    (``max_horizon`` its cap, ``cycles`` its cycles) from ``state``, found by one search of at most
    ``check`` model steps (escape_by's check, from the state itself), as (command, None) steps
    like the end of escape_by's; or None.  A pure function of its arguments (native/lookahead.c
    ``la_renew_walk`` is its twin)."""
    goal = _check_search(model, v, turn, leg_ok, max_horizon, cycles)
    goal.budget = check
    walk = goal.walk_from(state)
    if walk is None:
        return None
    return _walk_steps(walk[0], goal.path, horizon(v, turn, max_horizon, cycles) - 1)
