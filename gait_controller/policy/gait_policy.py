"""Which bank network decides, step by step: the controller's policy over its trained networks.

The controller FMU (``learning = false``) and the runner's in-process stand-in both call
:class:`GaitPolicy` once per gait boundary with the FMU's inputs (``v_d``, ``leglim_1..6``, and
``stable``/``dx`` of the step just walked) and command what it returns.  Standard library only:
this module travels inside ``GaitController.fmu``.

Three policies, chosen by the bank (``policy`` key of the bank file, :mod:`gait_controller.core.bank`):

``nearest`` (banks without the key; the paper-mode bank of the foundation)
    The network trained nearest to ``v_d`` decides (ties: the slower one); ``v_d = 0`` stands still
    with all legs down.  Stateless.  This is what every controller did before issue 5, and what the
    native C controller implements.

``adaptive`` (banks built by :mod:`gait_controller.training.bankbuild_adapt` before the look-ahead)
    The networks decide; four named rules (R1-R4) say which network, and when no network may:

    R1 *speed pick*: the slowest network trained at a speed >= v_d decides (the fastest one above
       the grid).  A gait learnt at speed s keeps every stance leg at least s of travel and the
       trace at least s ahead (dx = s each step), so it still gives dx = v_d at any v_d <= s; the
       nearest network may be a slower one, whose legs run out of travel at v_d.
    R2 *failure inference* (from the inputs only, DESIGN 4 needs no new input): after a stable step
       with dx > 0 every leg that bore load has less than full travel.  A leg that was commanded
       down and still shows ``leglim = 1`` did not bear load: it has failed.  A leg believed
       failed that shows less than full travel again has been repaired.  While a leg is believed
       failed, the networks trained with that leg failed decide (R1 within them), with ``v_d``
       capped at the speed they were trained for, the best walkable speed of that failure, and
       the plant is commanded that speed (``Decision.v_cmd``, the controller's v_cmd); the
       failed leg is commanded down, which the plant ignores while it is out and which reveals a
       repair at the first stable step.
    R3 *brace after a fall*: a fall leaves the plant state unchanged (DESIGN 2), so a deterministic
       network that just fell would fall again with the same input for ever.  After a fall the
       policy commands every leg down: with all legs that can bear load down both the new and the
       old polygon contain the centre of gravity, so this step is always stable.
    R4 *no known failure twice*: a (leg positions, command) pair that fell, or that stood still
       (stable, dx = 0, legs unchanged: it would be repeated for ever too), is remembered for
       :data:`FORGET_AFTER` decisions (the plant may change: a leg may be repaired).  The next
       network in R1's order (by speed distance; with a failed leg then the six-legged ones, the
       failed leg commanded down) decides instead.  Right after a standstill, and when every
       network is ruled out, the legs with no travel left are lifted and all others put down
       ("unload": a leg with no travel blocks any furthering, Eq. 5), and if that is ruled out
       too, R3's brace.
    R5 *no output where nothing was learnt*: a network none of whose rules is active for x
       (every activation below the 0.78 floor, Eq. 10) outputs all legs up, not a learnt
       decision; the next network decides.
    R6 *never a side without support*: a command with no working leg down on one side cannot be
       stable whatever the geometry (the polygon has no trace on the centre line, DESIGN 2); the
       next network decides.

    R1 picks among the networks, R2 picks the group, R5 and R6 skip a network's output and R4
    skips a remembered one; only R3 and R4's unload/brace command something no network chose.
    :attr:`GaitPolicy.counts` tallies the decisions by source (``network``, ``brace``, ``stand``;
    ``alternative`` counts the network decisions where R4-R6 passed over R1's pick) so that the
    share of rule-made decisions can be reported.

``lookahead`` (the default bank of ``hexgait build``, :mod:`gait_controller.training.bankbuild_adapt`)
    ``adaptive`` plus a model of the plant (:mod:`gait_controller.policy.lookahead`: the plant's own
    transition function, packed into the controller FMU), which it steps before it commands:

    R7 *vet*: the networks' commands (R1's order, without those R4-R6 rule out) are tried on the
       model; the first that makes a good step (stable, dx = v) to a state from which a good walk
       of the look-ahead's horizon exists decides.  In a steady gait that is R1's pick itself.
    R8 *plan*: where no network command passes R7 (after a change of speed, with a leg lost) the
       look-ahead's search decides: another command with a good step and a good walk after it,
       else the shortest recovery (at most two stable, possibly short, steps to such a state),
       else the stable command with most legs down ("brace", vetted on the model).
    R9 *failure tolerance* (at a steady v_d no faster than some failure's best walkable speed):
       among R7-R8's good steps, one is preferred after which, were any one leg (whose failure
       keeps that speed walkable) to fail during the step or right after it, the look-ahead could
       still reach a good walk at that speed within two stable steps, and from whose end state
       such a tolerant step exists again (the next decision will not know of a failure either).
       After a fall with several explanations (R2), a step is preferred from which the robot
       could recover were one of the other explanations true; before it, a step that cannot
       fall whichever explanation is true and moves the robot under each (a good step with a
       walk after it, else the first step of the shortest recovery): it tells the explanations
       apart (R2's evidence) without the fall a wrong belief's step would take.  (Without it,
       26 of the 100 rear-leg losses of benchmarks/rear_leg_turns.py fell again right after
       the first fall, 30 falls; with it 14 walks, 14 falls.)  A gait may walk the speed
       and still run into states from which a lost leg cannot be recovered (a rear leg at 0.25:
       the last able leg of a side behind the centre of gravity with no travel left, which can
       be neither lifted nor pushed); R9 steers clear of them where it can.  Its checks are a
       pure function of state and speed, so they are memoised (not part of the FMU state).
    R10 *probe*: stuck braced with a leg believed failed (the robot is where it was at the last
       decision, and T7 and T9 find no way), every :data:`PROBE_EVERY` decisions the policy tries
       the step that would start a good walk were the leg repaired; a fall says it is still out
       (and is explained as such), a good step that it is back.  A robot that moves needs no
       probe: every step commands the failed leg down, so the next furthering step shows a repair
       (R2).  (Before T9 a probe also came at the first decision that found nothing, before the
       brace and T7's way out: with a rear leg lost, 44 falls in 100 random turning walks of
       benchmarks/rear_leg_turns.py, all of them probes.)
    R2 then also uses the model (:meth:`GaitPolicy._explain`): when the plant does not do what
       the model predicted, the first hypothesis that reproduces the observation exactly becomes
       the belief, in the order: legs last seen failing, no failed leg, legs never seen either
       way, legs last seen bearing load (each group by leg number; only legs of the command's
       stance; "seen" = R2's evidence from a stable step with dx > 0), and before all of them
       the other explanations of the last fall (its *suspects*, until a stable step with dx > 0:
       "no failed leg" cannot explain that fall).  So a failure is known at the first surprise,
       a fall included, and a wrong guess is corrected at the next one.  A stable step with
       dx > 0 in which the believed leg bore load passes the belief to the first leg seen
       failing, else to the first suspect that did not bear load.  (Before the suspects came
       first, walks with leg 5 or 6 lost at 0.3 fell 3 and 2 times where they now fall once:
       the step that told the belief wrong left it at "no failed leg".)
       R3's brace after a fall is used only for a fall nothing explains, and standing stuck is
       left to R8 (the model knows whether the state changed).

    The model's state is the plant's, exactly: the policy keeps the state it predicted (leglim in
    units, stance) while the inputs match it, and rebuilds it from the inputs when they do not.
    ``counts`` also tallies ``plan`` and ``recover`` (R8's search) and ``probe`` (R10) decisions.

Turning (``turn`` = κ in [-1, 1], the plant's differential strides: left stance legs push
``v (1 - κ)``, right ones ``v (1 + κ)``).  ``decide(..., turn=κ)``; every policy returns the speed
and the turn the plant is to walk the step at (``Decision.v_cmd``, ``Decision.turn_cmd``, the
controller's outputs).  κ = 0 is the straight walk: every rule below then reduces to the rules
above operation for operation, so every straight decision is what it was before turning.

    T1 *turn cell*: the six-legged networks are grouped by the turn they were trained at (bank
       field ``turn``; a network without it is straight).  The cell of κ is the trained turn
       nearest to κ (ties: the smaller |κ|, then the smaller κ; :func:`nearest_turn`); R1's speed
       pick and its order run within that cell, the networks of other cells take no part.  The
       straight cell (κ = 0) must exist.  Failed-leg networks are trained straight only (a bank
       with a turning one is refused); with a leg believed failed R1 runs in that leg's networks,
       then in the cell of κ_cmd (below).  The networks only propose: R7 vets every proposal on the
       model stepped at (v_cmd, turn_cmd), and R8 plans where none passes.
    T2 *caps*: the commanded strides (σ = 1) cannot be held at every (v_d, κ).  Six legs:
       ``v_cmd = min(v_d, speed_limit(1, κ))`` with ``speed_limit(V, κ) = V / (1 + |κ|)`` (exact:
       the faster side's stride ``v (1 + |κ|)`` cannot exceed a fresh leg's full travel, and the
       tripod walks it), ``turn_cmd = κ``.  A leg believed failed (that has networks): with its
       fastest network's speed V (its best walkable speed straight) :meth:`GaitPolicy._limit`
       gives ``(v_max, κ_cmd)`` from the bank's ``turn_limits`` table (the exact search's fastest
       speed with σ = 1 per leg and turn, :mod:`gait_controller.policy.turn_limits`; between two table
       turns the smaller of their speeds; without a table ``speed_limit(V, κ)``), and where no
       speed can hold σ = 1 at κ with that leg lost, the turn is capped: κ_cmd is the nearest
       table turn towards 0 (0 included: V) at which one can, walked at its speed.  Then
       ``v_cmd = min(v_d, v_max)``, ``turn_cmd = κ_cmd``.  A probe (R10) walks six legs' cap.
       The speed is capped rather than the turn wherever possible: the path's curvature (κ / w
       per unit walked) does not depend on the speed, so a capped speed keeps the path a
       path-follower asked for and only walks it slower.
    T3 *commanded turn*: the look-ahead's model steps at turn_cmd (R7, R8, R10, the brace, the
       prediction and R2's explanations of a surprise); R9 checks each failure at that leg's T2
       speed and skips the legs whose failure forces a slower speed or a smaller turn; R9 and
       R10 run at a steady (v_d, κ) asked for.  R2's evidence (a stance leg at full travel after a
       furthering step did not bear load) is read only from the sides whose legs pushed: at
       turn_cmd = 1 the left stance legs do not move, at -1 the right ones.
    T4 *good step*: R7's good step is ``dx >= v - DX_TOLERANCE`` as before; since the plant's
       ``dx = σ v_cmd``, at κ != 0 it is the step with σ = 1, d_L = v (1 - κ), d_R = v (1 + κ)
       (:mod:`gait_controller.policy.lookahead` has the per-side travel a good step needs and the
       horizon at a turn).
    T5 *hold the turn* (with a leg believed failed only): where the turn to command changes and
       R7-R8 find neither a good step to a walk of the horizon nor a recovery at the new
       (v_cmd, turn_cmd), but they do at the last commanded ones (of the last decision that was
       not an R10 probe; and that v_cmd <= v_d), the decision walks those instead (source "plan",
       or "recover"; its v_cmd and turn_cmd those); the next decision tries the new turn again.  A new turn is thus started from a
       state it can be reached from, or not at all: with a rear leg lost the robot may keep
       walking straight rather than be steered into a trap.  It never acts while the turn stays
       the same, so straight walking is unchanged.
    T6 *whole slow cycles* (with a leg believed failed only): at turn_cmd != 0 the good walk R7-R8
       look for lasts :data:`~gait_controller.policy.lookahead.TURN_CYCLES` (2) whole cycles of the
       slower side's legs, 2 (floor(1/s) + 2) steps, at most
       :data:`~gait_controller.policy.lookahead.TURN_HORIZON` (48), not one cycle capped at
       MAX_HORIZON (12); so do T5's at a held turn != 0 and T7's, T9's and T10's checks.  With a rear leg
       lost the turning gaits are slow (0.11 at κ ±0.5: the slower side's legs stay down 18 steps);
       a walk of 12 steps there has not come through a whole cycle of its legs (it was entered, ran
       into a dead end two steps later, and the robot braced), and one of a single cycle may still
       leave the lost leg's side with its two legs in step, a dead end a few steps further.
       Straight and six-legged searches are unchanged.
    T7 *a way out of a trap* (with a leg believed failed only): where R7-R8 and T5 find nothing
       (the robot would brace, or R10 probe) and the robot is where it was at the last decision
       (that step fell or stood still: a trap holds it), the policy looks for the shortest way, of
       at most ESCAPE_DEPTH (5) stable steps at the speed v_cmd, each at turn_cmd or *on the spot* (turn
       ±1: one side's stance legs stand still and need no travel, the other side's push 2 v), to a
       state from which a good walk at (v_cmd, turn_cmd) starts
       (:func:`~gait_controller.policy.lookahead.escape`: breadth first, bounded in states and
       model steps; memoised as a pure function).  Its first step decides (source "recover"; the
       controller's turn_cmd is that step's turn).  A rear leg lost at speed leaves the last able
       legs of the other side without travel: a straight step can neither lift them (no support on
       that side) nor push them, so no straight command furthers, and no straight recovery of 2
       steps reaches a walk; with that side standing, the lost leg's side pushes and the others
       are set free.  A step on the spot turns the robot by 2 σ v max_leglim / (2 w) radians
       (24 degrees at v 0.25); a path pursuit steers that back, a walk told to go straight goes on
       in the new direction.  A step on the spot is not what the plant was "last told to walk"
       (T5 never holds it).
    T8 *a way into a turn*: folded into T10 (its moves, the new turn, the held one and on the spot
       at v_cmd, are among T10's, and it acted only where T10 now does).
    T9 *walk straight rather than stand* (with a leg believed failed only): where T7 finds no way
       out at a turn != 0, the policy looks for T7's way to the straight walk at T2's straight
       speed for that failure (steps straight or on the spot); its first step decides (source
       "recover"), and a straight one is what the plant was "last told to walk", so T5 may hold
       the straight walk and T10 look for a way into the turn from it at the next decisions.
       Before T9 the robot stood braced (and R10 probed) wherever the turn asked could not be
       reached: 46 of 800 turn segments ended standing in the random walks of
       benchmarks/rear_leg_turns.py, none with T9.
    T10 *the shortest way by any move* (with a leg believed failed only, turning or last told to
       walk a turn): where R7 finds no good step to a walk at (v_cmd, turn_cmd) (R8 would recover,
       or nothing would), the policy takes the first step of the shortest way, of at most
       ESCAPE_DEPTH stable steps, to a state from which a good walk at (v_cmd, turn_cmd) starts,
       each step at one of :meth:`_moves`: the turn, the held turn (the walk so far) at v_cmd and at
       its own speed, on the spot ±1, straight at v_cmd and at T2's straight speed
       (:func:`~gait_controller.policy.lookahead.escape_by`, checks of ENTRY_BUDGET, then where
       that pass finds no way a second of ENTRY_RETRY_BUDGET; with
       suspects of a fall R8's safe recovery keeps its place).  R8 recovers at turn_cmd alone,
       and T8 at v_cmd alone: with a rear leg lost the way into a slow turn often passes through
       a straight step at the failure's speed, or the held turn (benchmarks/rear_leg_exact.py on
       the code before T10, walks 1000-1049 and part of 1050-1077: 82 of the 216 segments more
       than 3 steps at the turn asked could have walked it within 3 with these moves).  Its steps
       are not a walk T5 holds.  The way is kept: while R7 still finds no good step and the
       robot is where the model foresaw, for the same failed leg and (v_cmd, turn_cmd), the next
       decisions take the way's next steps and then the good walk its check found (a fresh search
       from a state on the way may, within its budget, step back to where the robot came from:
       measured, with checks of 100 000 model steps and the way not kept, 42 of the 800 random
       rear-leg segments stood stepping between two states to their end).  *The walk is renewed*
       once it is down to its last half (the steps left all the walk's, at most half the
       horizon): a check of ENTRY_BUDGET from where the robot is
       (:func:`~gait_controller.policy.lookahead.renew_walk`) finds a fresh walk of the horizon,
       kept instead (and renewed in its turn); where none is found the old walk goes on, not
       renewed again.  A walk of the horizon may end in a state from which no walk goes on: run to
       its end, it left R7 and T10's checks nothing but a way that stepped on the spot (measured:
       at the turn asked within 3 in 565 of the 800 random segments, against 550 without the
       renewal).

Rule_count is that of the network that decided (0 for a brace, a planned or recovery step, a probe,
or standing still); :data:`DECIDED_BY` codes the source for the controller's decided_by output.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

from .lookahead import COMMANDS, ENTRY_BUDGET, ENTRY_RETRY_BUDGET, MAX_HORIZON, TURN_CYCLES, TURN_HORIZON, KinematicModel, Search, escape, escape_by, horizon, renew_walk
from ..core.network import NUM_LEGS, RBFNetwork

POLICIES = ("nearest", "adaptive", "lookahead")
ALL_DOWN = (True,) * NUM_LEGS
# Falls remembered by R4.  A run that falls more often than this within one stretch has other
# problems; the bound keeps the FMU state small.
FALL_MEMORY = 64
# Inputs are compared exactly: after a fall the plant returns the very same leg positions.
SPEED_EPS = 1e-12


TOLERANCE_BUDGET = 2000  # model steps per R9 recovery check (running out counts as not recoverable)
RECOVER_MEMO = 100_000  # R9 results kept (a pure cache; cleared when full)
STANCE_MEMO = 100_000  # network outputs kept (a pure cache; cleared when full)
PROBE_EVERY = 10  # decisions between R10 probes for a repaired leg
FORGET_AFTER = 40  # decisions after which R4 forgets a bad command (the plant may have changed)


# The controller's decided_by output: who made a decision, by Decision.source (the online learner's
# decisions are "network" too).
DECIDED_BY = {"stand": 0, "network": 1, "plan": 2, "recover": 3, "brace": 4, "probe": 5}


class PolicyError(ValueError):
    """A bank the policy cannot play (no healthy network, unknown policy name...)."""


@dataclass(frozen=True)
class Decision:
    """One gait decision: the strokes, the rule_count to show, and who decided."""

    stance: tuple[bool, ...]
    rule_count: int
    source: str  # "network", "brace" (R3/R4), "stand" (v_d = 0)
    v_d_network: float | None = None  # training speed of the deciding network
    failed_leg: int | None = None  # leg believed failed when deciding (1-based)
    alternative: bool = False  # a network other than R1's pick decided (R4, R5 or R6 skipped it)
    v_cmd: float = 0.0  # the speed the plant is to walk this step at (v_d, or a capped speed, T2)
    turn_cmd: float = 0.0  # the turn the plant is to walk this step at (the turn asked for, T3)


@dataclass(frozen=True)
class _Entry:
    network: RBFNetwork
    v_d: float
    failed_leg: int | None
    turn: float = 0.0


@dataclass(frozen=True)
class _Kept:
    """T10's way kept: for failed leg ``leg`` and the walk at (``v``, ``turn_cmd``), the next
    ``decision`` takes ``steps[step]``; each step (the state the model foresees before it,
    command, v_m, κ_m, spun)."""

    leg: int
    v: float
    turn_cmd: float
    decision: int
    step: int
    steps: tuple
    renewed: bool = False  # its renewal was tried (once per kept walk)


def _entries(records) -> list[_Entry]:
    out = []
    for r in records:
        leg = getattr(r, "failed_leg", None)
        turn = float(getattr(r, "turn", 0.0))
        if leg is not None and turn != 0.0:
            raise PolicyError(f"the bank holds a network for failed leg {leg} trained at turn {turn!r}; "
                              "the policy plays failed-leg networks trained straight (turn 0) only")
        out.append(_Entry(r.network, float(r.v_d), None if leg is None else int(leg), turn))
    return out


def speed_limit(v_straight: float, turn: float) -> float:
    """T2: the fastest speed at which the commanded strides can be held at turn κ, for a group of
    networks whose straight limit is ``v_straight`` (1 for six legs, a failure's best walkable
    speed): ``v_straight / (1 + |κ|)``, which holds the faster side's stride ``v (1 + |κ|)`` at the
    straight limit.  At κ = 0 it is ``v_straight`` bit for bit."""
    return v_straight / (1.0 + abs(turn))


def nearest_turn(turns, turn: float) -> float:
    """T1: the trained turn nearest to ``turn`` (ties: the smaller |κ|, then the smaller κ)."""
    return min(turns, key=lambda t: (abs(t - turn), abs(t), t))


class GaitPolicy:
    """The bank's networks plus the policy that picks one per gait step (see the module docstring).

    ``decide(v_d, x, stable, dx)``: ``x`` are the six normalised leg positions now, ``stable`` and
    ``dx`` the outcome of the step the previous decision produced (ignored at the first call).
    """

    def __init__(self, records, name: str = "nearest", model: KinematicModel | None = None, turn_limits=None):
        if name not in POLICIES:
            raise PolicyError(f"unknown bank policy {name!r} (known: {', '.join(POLICIES)})")
        if name == "lookahead" and model is None:
            raise PolicyError("policy 'lookahead' needs a model of the plant (KinematicModel)")
        self.name = name
        self.model = model
        entries = _entries(records)
        six = [e for e in entries if e.failed_leg is None]
        if not six:
            raise PolicyError("the bank holds no network for six working legs")
        # T1: the six-legged networks by the turn they were trained at (one cell per turn).
        self.cells: dict[float, list[_Entry]] = {}
        for e in six:
            self.cells.setdefault(e.turn, []).append(e)
        for cell in self.cells.values():
            cell.sort(key=lambda e: e.v_d)
        if 0.0 not in self.cells:
            raise PolicyError("the bank holds no network for six working legs walking straight (turn 0)")
        self.turns = tuple(sorted(self.cells))
        self.healthy = self.cells[0.0]  # the straight six-legged networks
        self.for_failure: dict[int, list[_Entry]] = {}
        for e in entries:
            if e.failed_leg is not None:
                if name == "nearest":
                    raise PolicyError(f"the bank holds a network for failed leg {e.failed_leg} but policy 'nearest' cannot use it")
                self.for_failure.setdefault(e.failed_leg, []).append(e)
        for group in self.for_failure.values():
            group.sort(key=lambda e: e.v_d)
        # T2's table: per failed leg the (turn, v_max) points of the bank's turn_limits (default:
        # the bank's own, Bank.turn_limits), by turn; legs without points use the formula.
        if turn_limits is None:
            turn_limits = getattr(records, "turn_limits", ())
        self.turn_limits: dict[int, tuple[tuple[float, float], ...]] = {}
        for leg, k, v in sorted((int(a), float(b), float(c)) for a, b, c in turn_limits):
            self.turn_limits[leg] = self.turn_limits.get(leg, ()) + ((k, v),)
        # Pure caches (not FMU state: recomputed the same).  They depend only on the networks,
        # the model and the bank's failure groups, fixed for the policy's life, so they outlive
        # reset(): a second run of the same policy finds its searches' results.
        self._recover_memo: dict = {}  # R9's results
        self._escape_memo: dict = {}  # T7's, T9's and T10's results (a pure cache, like R9's)
        self._stance_memo: dict = {}  # (entry, x) -> the network's command (None: R5)
        self.reset()

    def reset(self) -> None:
        self.failed_leg: int | None = None
        self._last: tuple[tuple[float, ...], tuple[bool, ...]] | None = None  # (x, command)
        self._fell: dict[tuple[tuple[float, ...], tuple[bool, ...]], int] = {}  # -> decision number
        self._n = 0
        # lookahead: the model state the last decision was made from and the one it predicted
        # (units, stance), exact while the plant does what the model says.
        self._state = None
        self._pred = None
        self._pred_stable = True
        self._last_v = 0.0  # the v_d of the last decision (R9: a steady speed)
        self._last_v_cmd = 0.0  # and the speed it commanded (what the plant walked at)
        self._last_turn = 0.0  # the turn asked for at the last decision (R9: a steady turn)
        self._last_turn_cmd = 0.0  # and the turn it commanded (T2; what the plant walked at)
        self._hold = None  # T5: (v_cmd, turn_cmd) kept by this decision (not state: set and used in decide)
        self._spun = False  # T7: this decision turns on the spot (_hold is its turn; not state either)
        self._stayed = False  # T7: this decision's model state is the last one's (not state: set in decide)
        self._last_walk = (0.0, 0.0)  # T5: (v_cmd, turn_cmd) of the last decision that was not a probe
        self._kept: _Kept | None = None  # T10's way kept
        self._suspects: tuple[int, ...] = ()  # other explanations of the last fall (R2)
        self._evidence = [0] * NUM_LEGS  # per leg: -1 last seen failing, 1 bearing load, 0 not seen
        self._pred_failed: int | None = None  # the failed-leg belief the prediction was made under
        self._last_probe = -PROBE_EVERY  # decision number of the last R10 probe
        self.counts = {"network": 0, "brace": 0, "stand": 0, "alternative": 0, "plan": 0, "recover": 0, "probe": 0}

    # -- the decision -------------------------------------------------------------------------
    def decide(self, v_d: float, x, stable: bool = True, dx: float = 0.0, turn: float = 0.0) -> Decision:
        x = tuple(float(v) for v in x)
        turn = float(turn)
        if self.name == "nearest":
            d = self._nearest(v_d, x, turn)
        else:
            d = self._adaptive(v_d, x, bool(stable), float(dx), turn)
        # The speed the plant is to walk at (the controller's v_cmd): T2's cap of the group that
        # decides (with a leg believed failed, that failure's best walkable speed, R2); a probe
        # tries the walk at six legs' cap.  The turn is the one asked for (T3).
        if self.name == "nearest":
            v_cmd, turn_cmd = v_d, turn
        elif d.source == "probe":
            v_cmd, turn_cmd = min(v_d, speed_limit(1.0, turn)), turn
        elif self._hold is not None:
            v_cmd, turn_cmd = self._hold  # T5
        else:
            _, v_cmd, turn_cmd = self._group(v_d, turn)
        spun, self._spun = self._spun, False
        self._hold = None
        d = replace(d, v_cmd=v_cmd, turn_cmd=turn_cmd)
        if d.source != "probe" and not spun:
            self._last_walk = (v_cmd, turn_cmd)  # T5: what the plant was last told to walk (T7's spin is not)
        if self.name == "lookahead":  # predict the state this command leads to (R7)
            hypothesis = None if d.source == "probe" else self.failed_leg
            self._pred_stable, _, self._pred = self.model.step(self._state, d.stance, v_cmd, self._leg_ok(hypothesis), turn_cmd)
            self._pred_failed = hypothesis
            self._last_v = v_d
            self._last_v_cmd = v_cmd
        self._last_turn = turn
        self._last_turn_cmd = turn_cmd
        self._last = (x, d.stance)
        self.counts[d.source] += 1
        self.counts["alternative"] += d.alternative
        self._n += 1
        return d

    def _remember(self, item) -> None:
        self._fell[item] = self._n
        if len(self._fell) > FALL_MEMORY:
            del self._fell[min(self._fell, key=self._fell.get)]

    def _known_bad(self, item) -> bool:
        n = self._fell.get(item)
        return n is not None and self._n - n <= FORGET_AFTER

    def _nearest(self, v_d: float, x, turn: float = 0.0) -> Decision:
        if v_d == 0.0:
            return Decision(ALL_DOWN, 0, "stand")
        e = min(self._cell(turn), key=lambda e: (abs(e.v_d - v_d), e.v_d))
        return Decision(e.network.output(x), e.network.rule_count, "network", e.v_d)

    def _adaptive(self, v_d: float, x, stable: bool, dx: float, turn: float = 0.0) -> Decision:
        fell = stuck = False
        explained = None
        if self._last is not None:
            last_x, last_cmd = self._last
            if self.name == "lookahead":
                explained = self._explain(x, stable)
            if stable and dx > 0.0:
                self._update_failure(last_cmd, x)
            if not stable:
                fell = True
                self._remember((last_x, last_cmd))
            elif dx == 0.0 and x == last_x and v_d > 0.0:
                # R4 also for standing stuck: a stable step without furthering that left the legs
                # where they were would be repeated for ever, like a fall.
                self._remember((last_x, last_cmd))
                stuck = True
        if self.name == "lookahead":
            state = explained if explained is not None else self._model_state(x, stable)
            self._stayed = state == self._state  # T7: the robot is where it was at the last decision
            self._state = state
        if v_d == 0.0:
            return Decision(ALL_DOWN, 0, "stand", None, self.failed_leg)
        if fell and (self.name != "lookahead" or explained is None):  # R3
            return Decision(ALL_DOWN, 0, "brace", None, self.failed_leg)
        unload = tuple(v > 0.0 for v in x)
        if stuck and self.name != "lookahead" and unload != ALL_DOWN and not self._known_bad((x, unload)):
            return Decision(unload, 0, "brace", None, self.failed_leg)
        group, v, turn_cmd, candidates = self._candidates(v_d, x, turn)
        if self.name == "lookahead":
            d = self._look_ahead(v_d, v, group, candidates, turn, turn_cmd)
            if d is not None:
                return d
        else:
            for i, e, stance in candidates:  # R1, then R4's alternatives
                return Decision(stance, e.network.rule_count, "network", e.v_d, self.failed_leg, i > 0)
        # R4: every network would repeat a fall or a standstill here.  Lift the legs with no
        # travel left (they block any furthering), else brace.
        if unload != ALL_DOWN and not self._known_bad((x, unload)):
            return Decision(unload, 0, "brace", None, self.failed_leg)
        return Decision(ALL_DOWN, 0, "brace", None, self.failed_leg)  # R4: every network would repeat a fall

    def _cell(self, turn: float) -> list[_Entry]:
        """T1: the six-legged networks of the trained turn nearest to ``turn``."""
        return self.cells[nearest_turn(self.turns, turn)]

    def _group(self, v_d: float, turn: float = 0.0):
        """(group, v, κ_cmd): R2's group of networks, and T2's speed and turn to walk at.  With a
        leg believed failed that has networks: those (trained straight) and the leg's
        :meth:`_limit` at ``turn``; else T1's cell of ``turn``, ``min(v_d, speed_limit(1, κ))``
        (= v_d at κ = 0) and the turn asked for."""
        group = self.for_failure.get(self.failed_leg) if self.failed_leg is not None else None
        if group is not None:
            v_max, turn_cmd = self._limit(self.failed_leg, turn)
            return group, min(v_d, v_max), turn_cmd
        return self._cell(turn), min(v_d, speed_limit(1.0, turn)), turn

    def _limit(self, leg: int, turn: float):
        """T2 for failed ``leg`` (with failure networks) at ``turn``: ``(v_max, κ_cmd)``.

        ``V`` = the leg's fastest failure network's v_d (its best walkable speed straight).  At
        κ = 0: ``(V, 0)``.  Without table points for the leg: ``(speed_limit(V, κ), κ)``.  With
        them: the points are ``(0, V)`` and the table's ``(κ_i, v_i)``; the limit at κ is the
        point's v where κ is a point, ``min(v_a, v_b)`` of the neighbouring points where κ lies
        between two, 0 beyond the outermost point.  If that limit is > 0 the answer is
        ``(limit, κ)``; else the turn is capped: the point nearest κ on the way to 0 (the same
        sign, smaller |κ|, 0 included) whose v is > 0, ``(v_i, κ_i)``.
        """
        v_straight = self.for_failure[leg][-1].v_d
        if turn == 0.0:
            return v_straight, turn
        table = self.turn_limits.get(leg)
        if not table:
            return speed_limit(v_straight, turn), turn
        points = sorted(((0.0, v_straight),) + tuple(p for p in table if p[0] != 0.0))
        below = [p for p in points if p[0] <= turn]
        above = [p for p in points if p[0] >= turn]
        if not below or not above:
            lim = 0.0
        elif below[-1][0] == turn:
            lim = below[-1][1]
        else:
            lim = min(below[-1][1], above[0][1])
        if lim > 0.0:
            return lim, turn
        inward = [p for p in points if p[1] > 0.0 and (0.0 <= p[0] < turn if turn > 0.0 else turn < p[0] <= 0.0)]
        k, v = min(inward, key=lambda p: abs(p[0] - turn))
        return v, k

    def _network_stance(self, e: _Entry, x):
        """The network's command for x, or None where no rule covers x (R5)."""
        key = (id(e), x)
        memo = self._stance_memo
        if key in memo:
            stance = memo[key]
        else:
            # A pure function of the (fixed) network and x: the look-ahead asks it for the same
            # model states again and again (R7's proposals).
            if len(memo) >= STANCE_MEMO:
                memo.clear()
            acts = e.network.activations(x)
            stance = memo[key] = tuple(s > 0.0 for s in e.network.leg_sums(acts)) if any(acts) else None
        return None if stance is None else self._reveal(stance)

    def _reveal(self, stance):
        """The failed leg is commanded down: the plant ignores it, and the next furthering step
        shows whether it bore load (R2: repaired or not)."""
        if self.failed_leg is None:
            return stance
        return tuple(s or j + 1 == self.failed_leg for j, s in enumerate(stance))

    def _candidates(self, v_d: float, x, turn: float = 0.0):
        """(group, v, κ_cmd, [(rank, entry, command)]): T2's speed and turn, and the networks'
        commands in R1's order, without those R4-R6 rule out (a failure group's, then the cell of
        κ_cmd's, T1)."""
        group, v, turn = self._group(v_d, turn)
        ranked = self._ranked(group, v)
        cell = self._cell(turn)
        if group is not cell:
            ranked += self._ranked(cell, v)
        out = []
        for i, e in enumerate(ranked):
            stance = self._network_stance(e, x)
            if stance is None:
                continue  # R5: no rule covers x; the all-legs-up output is no learnt decision
            if not self._known_bad((x, stance)) and not self._futile(x, stance):
                out.append((i, e, stance))
        return group, v, turn, out

    # -- lookahead (R7, R8; gait_controller.policy.lookahead) ------------------------------------------
    def _leg_ok(self, failed: int | None = -1):
        """The legs the model lets bear load: all but the failed one (by default the believed one)."""
        failed = self.failed_leg if failed == -1 else failed
        return tuple(j + 1 != failed for j in range(NUM_LEGS))

    def _explain(self, x, stable: bool):
        """R2 with the model: when the plant did not do what the model predicted, find what
        explains what it did: no leg failed, or one leg of the command's stance (or a suspect of
        the last fall) failed (the same step replayed on the model that way gives the same
        stability and, if stable, the very leg positions).  The first explanation in the
        evidence order (see the module docstring)
        becomes the belief, the others the suspects, and the state it predicts is returned.  A
        wrong belief shows as the next surprise and is explained again."""
        if self._state is None or self._pred is None:
            return None
        if stable == self._pred_stable and (not stable or self._shows(self._pred, x)):
            return None  # as predicted
        cmd = self._last[1]
        ev = self._evidence
        # Hypotheses, the likelier first: legs last seen failing, no failure, legs not seen
        # either way, legs last seen bearing load (ties by leg number).
        order = sorted((None,) + tuple(j + 1 for j in range(NUM_LEGS) if cmd[j]),
                       key=lambda leg: 1 if leg is None else (0, 2, 3)[ev[leg - 1] + 1] * 10 + leg)
        # Before them, the other explanations of the last fall (no furthering step since): "no
        # leg failed" cannot explain that fall, and a suspect leg the command lifted fits as it does.
        order = list(self._suspects) + [leg for leg in order if leg not in self._suspects]
        fits = []
        for leg in order:
            if leg == self._pred_failed:
                continue  # the belief the observation just contradicted
            st, _, nxt = self.model.step(self._state, cmd, self._last_v_cmd, self._leg_ok(leg), self._last_turn_cmd)
            if st == stable and (not stable or self._shows(nxt, x)):
                fits.append((leg, nxt))
        if not fits:
            return None
        self.failed_leg = fits[0][0]
        # The other explanations stay suspects until a furthering step tells them apart.
        self._suspects = tuple(leg for leg, _ in fits[1:] if leg is not None)
        return fits[0][1]

    def _shows(self, state, x) -> bool:
        """The model state gives exactly the inputs x (normalised leglim)."""
        m = self.model.max_leglim
        return tuple(u / m for u in state[0]) == x

    def _model_state(self, x, stable: bool):
        """The plant state as the model has it: the predicted one while it matches the inputs."""
        if self._pred is not None:
            guess = self._pred if stable else self._state
            if self._shows(guess, x):
                return guess
            # The plant did something the model did not predict (an unknown failure, a step
            # the master ran differently): rebuild from the inputs.  A leg with travel used is
            # down; a leg at full travel is down if it was (or was commanded) down.
            base = guess[1]
        else:
            base = ALL_DOWN  # the plant's start: all legs down
        ok = self._leg_ok()
        stance = tuple(ok[j] and (x[j] < 1.0 or bool(base[j])) for j in range(NUM_LEGS))
        return self.model.from_inputs(x, stance)

    def _look_ahead(self, v_d: float, v: float, group, candidates, turn: float = 0.0, turn_cmd: float | None = None):
        """R7 vet the networks' commands on the model, R8 plan where none is good; the model steps
        at T2's ``v`` and ``turn_cmd`` (``turn``, the turn asked for, unless T2 capped it)."""
        turn_cmd = turn if turn_cmd is None else turn_cmd
        state = self._state
        ok = self._leg_ok()
        pick = self._ranked(group, v)[0]
        failed = self.failed_leg

        def propose(st):
            m = self.model.max_leglim
            stance = self._network_stance(pick, tuple(u / m for u in st[0]))
            if stance is None:
                return None
            return tuple(s and ok[j] for j, s in enumerate(stance))

        search = Search(self.model, v, v, ok, propose, turn_cmd)  # the plant walks at v (v_cmd), turn_cmd
        if failed is not None and turn_cmd != 0.0:
            _t6(search)  # T6: a leg lost, turning: whole (slow) cycles
        cands = [tuple(s and ok[j] for j, s in enumerate(c)) for _, _, c in candidates]
        accept = safe = None
        # R9 at a steady speed and turn only; its speed is v (= v_d at κ = 0: six legs are not capped)
        steady = self._last is None or (v_d == self._last_v and turn == self._last_turn)
        if failed is None and steady and self.for_failure and v <= max(self._limit(leg, turn)[0] for leg in self.for_failure):
            def accept(st0, c, st):
                return self._tolerant(st0, c, st, v, turn) and self._has_tolerant_step(st, v, v, turn)
        elif self._suspects:
            # After a fall with several explanations the belief is the first; prefer a step from
            # which the robot could still recover were another one true.
            def accept(st0, c, st):
                for leg in self._suspects:
                    vl, kl = self._limit(leg, turn) if leg in self.for_failure else (speed_limit(1.0, turn), turn)
                    vf = min(v_d, vl)
                    ok_j = self._leg_ok(leg)
                    # this step at the speed and turn commanded now; then, that leg believed, at its
                    # speed and turn (T2)
                    if not self._recoverable(self.model.step(st0, c, v, ok_j, turn_cmd)[2], vf, vf, leg, ok_j, kl):
                        return False
                return True

            def safe(st0, c, st):
                for leg in (failed,) + self._suspects:
                    stable, dx, _ = self.model.step(st0, c, v, self._leg_ok(leg), turn_cmd)
                    if not stable or dx <= 0.0:
                        return False
                return True
        found = search.choose(state, cands, accept, safe)
        hv, hk = self._last_walk
        t10 = failed is not None and (turn_cmd != 0.0 or hk != 0.0) and (found is None or (found[1] == "recover" and not self._suspects))
        kept, self._kept = self._kept, None
        if t10 and kept is not None:
            # T10 keeps its way: the next step of the way (and of the walk its check found) while
            # the robot is where it foresaw, for the same walk asked
            i = kept.step
            if (kept.leg == failed and kept.v == v and kept.turn_cmd == turn_cmd and kept.decision == self._n
                    and i < len(kept.steps) and kept.steps[i][0] == state):
                cap, cycles = _t6_limits(turn_cmd != 0.0)
                if not kept.renewed and self._runs_low(kept, horizon(v, turn_cmd, cap, cycles)):
                    # the renewal: half the walk walked, a fresh walk from here is kept instead
                    # (if a check finds one), so that the walk does not run into its end
                    kept = replace(kept, renewed=True)
                    walk = renew_walk(self.model, state, v, turn_cmd, ok, ENTRY_BUDGET, cap, cycles)
                    if walk is not None:
                        kept = _Kept(failed, v, turn_cmd, self._n, 0, self._foresee(state, walk, v, turn_cmd, ok))
                        i = 0
                _, cmd, vm, km, spun = kept.steps[i]
                self._kept = replace(kept, decision=self._n + 1, step=i + 1)
                return self._take_way((cmd, km), vm, failed, spun)
        if t10:
            # T10 *the shortest way by any move*: where no good step walks on, turning (or turned)
            # with a leg lost, the first step of the shortest way to a good walk at (v, turn_cmd)
            # whose steps may also change speed or turn; not a walk T5 holds
            _, v0, _ = self._group(v_d, 0.0)
            way = self._way(state, v, turn_cmd, ok, self._moves(v, turn_cmd, hv, hk, v_d, v0))
            if way is not None:
                steps = self._foresee(state, way[2], v, turn_cmd, ok)
                self._kept = _Kept(failed, v, turn_cmd, self._n + 1, 1, steps)
                _, cmd, vm, km, spun = steps[0]
                return self._take_way((cmd, km), vm, failed, spun)
        if found is None and failed is not None and turn_cmd != hk and hv <= v_d:
            # T5 *hold the turn*: with a leg lost, a new turn that no good walk (nor a recovery to
            # one) can be reached at from here is not started: the last commanded speed and turn
            # are kept while they walk, and the new turn is tried again at the next decision.
            held_search = Search(self.model, hv, hv, ok, propose, hk)
            if hk != 0.0:
                _t6(held_search)
            held = held_search.choose(state, cands)
            if held is not None:
                self._hold = (hv, hk)
                cmd, how = held
                return Decision(self._reveal(cmd), 0, how if how != "network" else "plan", None, failed)
        if found is None and failed is not None and self._stayed:
            way = self._escape(state, v, turn_cmd, ok)
            if way is not None:
                # T7 *a way out of a trap*: the first step of the shortest way (at turn_cmd, or on
                # the spot) to a good walk at (v, turn_cmd)
                return self._take_way(way, v, failed, way[1] != turn_cmd)
            if turn_cmd != 0.0:
                # T9 *walk straight rather than stand*: T7's way to the straight walk at T2's
                # straight speed; a straight first step is the walk so far (T5 may hold it)
                _, v0, _ = self._group(v_d, 0.0)
                way = self._escape(state, v0, 0.0, ok)
                if way is not None:
                    return self._take_way(way, v0, failed, way[1] != 0.0)
        if found is None:
            if failed is not None and self._stayed and self._n - self._last_probe >= PROBE_EVERY:
                # R10 *probe*: stuck braced (the robot stayed) with a leg believed failed; if the
                # leg were repaired a good walk would start: try it (a fall tells the leg is still
                # out, R2 explains it).
                vh = min(v_d, speed_limit(1.0, turn))
                probe = Search(self.model, vh, vh, self._leg_ok(None), None, turn).walk_from(state)
                if probe is not None:
                    self._last_probe = self._n
                    return Decision(probe[0], 0, "probe", None, failed)
            # Nothing reaches a good walk: the most legs down the model says stand (R3's brace, vetted).
            cmd = next((c for c in COMMANDS if search.model.step(state, c, v_d, ok, turn_cmd)[0]), ALL_DOWN)
            return Decision(self._reveal(cmd), 0, "brace", None, failed)
        cmd, how = found
        cmd = self._reveal(cmd)
        if how == "network":
            i, e, _ = candidates[next(n for n, c in enumerate(cands) if c == found[0])]
            return Decision(cmd, e.network.rule_count, "network", e.v_d, failed, i > 0)
        return Decision(cmd, 0, how, None, failed)

    @staticmethod
    def _runs_low(kept: _Kept, h: int) -> bool:
        """T10's kept way is down to its walk's last half: every step left is the walk's (at
        (v, turn_cmd), not spun) and they are at most half of ``h``, the walk's horizon."""
        left = kept.steps[kept.step:]
        return 2 * len(left) <= h and not any(st[4] for st in left)

    def _foresee(self, state, steps, v: float, turn_cmd: float, ok) -> tuple:
        """T10's way kept: its steps (command, move) as (the state the model foresees before the
        step, command, v_m, κ_m, spun), the walk's steps at (v, turn_cmd) and not spun."""
        out = []
        for cmd, move in steps:
            vm, km = move if move is not None else (v, turn_cmd)
            out.append((state, cmd, vm, km, move is not None))
            state = self.model.step(state, cmd, vm, ok, km)[2]
        return tuple(out)

    def _take_way(self, way, v: float, failed: int, spun: bool) -> Decision:
        """T7's, T9's and T10's decision: the way's first step (command, κ), walked at (v, κ); where
        ``spun``, not a walk T5 holds."""
        cmd, k = way
        self._hold, self._spun = (v, k), spun
        return Decision(self._reveal(cmd), 0, "recover", None, failed)

    @staticmethod
    def _moves(v: float, turn_cmd: float, hv: float, hk: float, v_d: float, v0: float) -> tuple:
        """T10's moves, in order: the turn, the held turn at v and at its own speed (if not above
        v_d), on the spot +1 and -1, straight at v and at T2's straight speed v0; each once, speed > 0."""
        out = []
        held = ((v, hk), (hv, hk)) if hv <= v_d else ((v, hk),)
        for m in ((v, turn_cmd),) + held + ((v, 1.0), (v, -1.0), (v, 0.0), (v0, 0.0)):
            if m[0] > 0.0 and m not in out:
                out.append(m)
        return tuple(out)

    def _way(self, state, v: float, turn_cmd: float, ok, moves):
        """T10: :func:`~gait_controller.policy.lookahead.escape_by` at (v, turn_cmd) over ``moves``,
        checks of ENTRY_BUDGET, then of ENTRY_RETRY_BUDGET, the horizon T6's; memoised (a pure
        function)."""
        cap, cycles = _t6_limits(turn_cmd != 0.0)
        key = (state, v, turn_cmd, tuple(ok), moves)
        return self._memoised(key, escape_by, state, v, turn_cmd, ok, moves, (ENTRY_BUDGET, ENTRY_RETRY_BUDGET), cap, cycles)

    def _escape(self, state, v: float, turn_cmd: float, ok):
        """T7 and T9: :func:`~gait_controller.policy.lookahead.escape` at (v, turn_cmd), the horizon's
        cap T6's (they act with a leg believed failed only); memoised (a pure function)."""
        cap, cycles = _t6_limits(turn_cmd != 0.0)
        return self._memoised((state, v, turn_cmd, tuple(ok)), escape, state, v, turn_cmd, ok, cap, cycles)

    def _memoised(self, key, search, *args):
        """``search(self.model, *args)`` remembered under ``key`` (T7's, T9's and T10's searches
        are pure functions; the memo is cleared when full)."""
        memo = self._escape_memo
        if key not in memo:
            if len(memo) >= RECOVER_MEMO:
                memo.clear()
            memo[key] = search(self.model, *args)
        return memo[key]

    def _tolerant(self, st0, c, st, v_d: float, turn: float = 0.0) -> bool:
        """R9 *failure tolerance*: command c from st0 leads to st; were any one leg to fail now
        (during this step, or right after it), a good walk at that failure's speed could still be
        reached from where the robot would be.  A pure function of its arguments; memoised."""
        for leg in sorted(self.for_failure):
            lim, k = self._limit(leg, turn)
            if v_d > lim or k != turn:
                continue  # that failure forces a slow-down (or a smaller turn) anyway: nothing to keep
            ok = self._leg_ok(leg)
            if not self._recoverable(st, v_d, v_d, leg, ok, turn):
                return False
            st_j = self.model.step(st0, c, v_d, ok, turn)[2]
            if st_j != st and not self._recoverable(st_j, v_d, v_d, leg, ok, turn):
                return False
        return True

    def _has_tolerant_step(self, st, v_d, v, turn: float = 0.0) -> bool:
        """From st some good step that R9 accepts exists (so the next decision, still unaware
        of a failure, has a tolerant choice).  Memoised like R9's checks."""
        key = ("step", st, v_d, v, turn)
        r = self._recover_memo.get(key)
        if r is None:
            search = Search(self.model, v_d, v, self._leg_ok(None), None, turn)
            r = search.walk_from(st, (), lambda a, c, b: self._tolerant(a, c, b, v_d, turn)) is not None
            self._recover_memo[key] = r
        return r

    def _recoverable(self, state, v_d, vf, leg, ok, turn: float = 0.0) -> bool:
        key = (state, v_d, vf, leg, turn)
        r = self._recover_memo.get(key)
        if r is None:
            if len(self._recover_memo) >= RECOVER_MEMO:
                self._recover_memo.clear()
            search = Search(self.model, v_d, vf, ok, None, turn)
            search.budget = TOLERANCE_BUDGET
            r = self._recover_memo[key] = search.reaches(state)
        return r

    def _futile(self, x, stance) -> bool:
        """R6: a command that falls whatever the geometry (DESIGN 2): no working leg down on one
        side, so the support polygon has no trace on the centre line."""
        ok = [stance[j] and j + 1 != self.failed_leg for j in range(NUM_LEGS)]
        return not any(ok[:3]) or not any(ok[3:])

    def _update_failure(self, last_cmd, x) -> None:
        """R2: a stable step with dx > 0 has just happened after command ``last_cmd`` (at the
        turn of the last decision; at κ = 1 the left stance legs do not move, at κ = -1 the right
        ones, so those tell nothing).  A believed leg that bore load is out of the belief (it was
        repaired, or it was not the leg that failed); then the first leg seen failing, else the
        first other explanation of the last fall (R2's suspects) that did not bear load, is."""
        suspects, self._suspects = self._suspects, ()
        moved = (self._last_turn_cmd < 1.0, self._last_turn_cmd > -1.0)  # (left, right) stance legs pushed
        failing, bearing = [], set()
        for j in range(NUM_LEGS):
            if not last_cmd[j] or not moved[j >= 3]:
                continue
            self._evidence[j] = -1 if x[j] >= 1.0 else 1  # seen failing / seen bearing load
            (failing.append if x[j] >= 1.0 else bearing.add)(j + 1)
        if self.failed_leg in bearing:
            self.failed_leg = None  # it bore load: repaired, or not the leg that failed
        if self.failed_leg is None:
            if failing:
                self.failed_leg = failing[0]
            else:
                # the first other explanation of the last fall that this step did not rule out
                left = tuple(leg for leg in suspects if leg not in bearing)
                if left:
                    self.failed_leg, self._suspects = left[0], left[1:]

    @staticmethod
    def _ranked(group: list[_Entry], v: float) -> list[_Entry]:
        """R1's pick first (slowest speed >= v, else the fastest), then the rest by speed distance."""
        first = next((e for e in group if e.v_d >= v - SPEED_EPS), group[-1])
        rest = sorted((e for e in group if e is not first), key=lambda e: (abs(e.v_d - v), e.v_d))
        return [first] + rest

    # -- state (FMU get/set state) ------------------------------------------------------------
    def get_state(self) -> dict:
        last = None if self._last is None else {"x": list(self._last[0]), "command": list(self._last[1])}
        return {
            "failed_leg": self.failed_leg,
            "last": last,
            "fell": [{"x": list(fx), "command": list(fc), "at": n} for (fx, fc), n in self._fell.items()],
            "decisions": self._n,
            "turn": self._last_turn,
            "turn_cmd": self._last_turn_cmd,
            "last_walk": list(self._last_walk),
            "kept": None if self._kept is None else {
                "failed_leg": self._kept.leg, "v": self._kept.v, "turn_cmd": self._kept.turn_cmd, "decision": self._kept.decision,
                "step": self._kept.step, "renewed": self._kept.renewed,
                "steps": [{"state": _state_json(st), "command": list(c), "v": vm, "turn": km, "spun": sp}
                          for st, c, vm, km, sp in self._kept.steps],
            },
            "model": None if self._state is None else {
                "state": _state_json(self._state),
                "predicted": None if self._pred is None else _state_json(self._pred),
                "predicted_stable": self._pred_stable,
                "predicted_failed_leg": self._pred_failed,
                "v_d": self._last_v,
                "v_cmd": self._last_v_cmd,
                "last_probe": self._last_probe,
                "evidence": list(self._evidence),
                "suspects": list(self._suspects),
            },
            "counts": dict(self.counts),
        }

    def set_state(self, state: dict) -> None:
        leg = state["failed_leg"]
        self.failed_leg = None if leg is None else int(leg)
        last = state["last"]
        self._last = None if last is None else (tuple(float(v) for v in last["x"]), tuple(bool(v) for v in last["command"]))
        self._fell = {(tuple(float(v) for v in f["x"]), tuple(bool(v) for v in f["command"])): int(f["at"]) for f in state["fell"]}
        self._n = int(state["decisions"])
        self._last_turn = float(state.get("turn", 0.0))  # states from before turning walked straight
        self._last_turn_cmd = float(state.get("turn_cmd", 0.0))
        self._last_walk = tuple(float(v) for v in state.get("last_walk", (0.0, 0.0)))
        kept = state.get("kept")
        self._kept = None if kept is None else _Kept(
            int(kept["failed_leg"]), float(kept["v"]), float(kept["turn_cmd"]), int(kept["decision"]), int(kept["step"]),
            tuple((_state_from_json(k["state"]), tuple(bool(b) for b in k["command"]), float(k["v"]), float(k["turn"]), bool(k["spun"]))
                  for k in kept["steps"]),
            bool(kept.get("renewed", False)))
        model = state.get("model")
        self._state = None if model is None else _state_from_json(model["state"])
        self._pred = None if model is None or model["predicted"] is None else _state_from_json(model["predicted"])
        self._pred_stable = True if model is None else bool(model["predicted_stable"])
        self._last_v = 0.0 if model is None else float(model["v_d"])
        self._last_v_cmd = 0.0 if model is None else float(model["v_cmd"])
        self._pred_failed = None if model is None or model["predicted_failed_leg"] is None else int(model["predicted_failed_leg"])
        self._last_probe = -PROBE_EVERY if model is None else int(model["last_probe"])
        self._evidence = [0] * NUM_LEGS if model is None else [int(v) for v in model["evidence"]]
        self._suspects = () if model is None else tuple(int(v) for v in model["suspects"])
        self.counts = {k: int(v) for k, v in state["counts"].items()}


def _t6_limits(turning: bool) -> tuple[int, int]:
    """T6: the good walk of a turning search with a leg believed failed lasts TURN_CYCLES whole
    cycles of the slower side's legs, up to TURN_HORIZON steps; otherwise one cycle, up to
    MAX_HORIZON.  (horizon cap, cycles); the searches' and T7's, T9's and T10's checks' one source."""
    return (TURN_HORIZON, TURN_CYCLES) if turning else (MAX_HORIZON, 1)


def _t6(search: Search) -> None:
    """T6 on a search (a leg believed failed, turning): :func:`_t6_limits`."""
    search.max_horizon, search.cycles = _t6_limits(True)


def _state_json(state) -> dict:
    return {"leglim": list(state[0]), "stance": list(state[1])}


def _state_from_json(d) -> tuple:
    return (tuple(float(v) for v in d["leglim"]), tuple(bool(v) for v in d["stance"]))
