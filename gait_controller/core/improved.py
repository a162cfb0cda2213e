"""Improved learner mode (``--mode improved``): the paper's learner with its weak points fixed.

Same core as paper mode (:class:`gait_controller.core.learner.GaitLearner`, RBF rules, the sign update of
Eq. 11-12, standard library only, JSON state), same plant, same 3000-step limit and 50-step
convergence window.  Every departure from the paper is one field of
:class:`~gait_controller.core.learner.LearnerParams` whose default is the paper's behaviour; this module
only chooses values.  The learner still learns from the plant's answer (stable, dx) to what it
tried: nothing tells it which stance patterns are stable or what the best gait is.  The stopping
rule uses the plant-independent bound 6k/(k+1) (DESIGN 3), not the optimum of
:mod:`gait_controller.policy.optimal` (turning: see the end, where the optimum is below the per-side bound).

The changes, each with the reason.  Numbers are measurements over seeds 0-99 (each
ablation below reverts one change at a time at v_d 0.9, 0.4, 0.1, 0.05; with all changes:
100 % converged, median 126 / 74 / 80 / 96.5 steps):

1. **Per-leg credit** (``reward="per_leg"``).  Eq. 11 gives one number to all six legs, so a step
   spoilt by one leg pushes all six towards the opposite stroke, the five that were right too.
   Improved mode hands Eq. 13's terms to the legs the plant's own equations name as the cause
   (with the paper's scalar reward instead: 45 % converge at 0.1, 37 % at 0.05):

   - *short step by lim_l* (Eq. 4): the stance legs whose travel x_j equals dx set the limit; they
     get ``limiter_penalty`` (-2.5), the other legs 0;
   - *fall*: putting a leg down never makes a configuration less stable (the polygon can only grow
     and its centre-line trace only widen, Eq. 2-3), so only lifted legs are blamed
     (``fall_blame_down=0``; blaming the legs down too: 99 % converge at 0.1); those that had
     travel for the step (x_j >= v_d) take Eq. 13's penalty; if none had, a random 70 % of the
     lifted legs (``fall_blame_share``) take it, so that they do not all come down together and
     all go up together again (blaming all of them: median 256 instead of 126 steps at 0.9);
   - *good step*: Eq. 13's main term (3.0) for every leg;
   - plus ``stance_bonus`` (1.0), the leg-level form of Eq. 13's 0.35 per leg down: +1 for a leg
     kept down that had travel for the step, -1 for such a leg lifted early.  Legs without travel
     for the step are not charged, so a leg is never pushed to stay down beyond its travel.
     (The medians hardly depend on it; without it 1 of seeds 0-199 at 0.1 does not converge.)
2. **Short steps are penalties** (``short_step_penalty=-2.5``): Eq. 13's Gaussian pays a near miss
   (dx = 0.50 at v_d = 0.55 earns +0.84), so a gait that walks a little short every step is
   reinforced for ever; a stable step short of v_d that no leg's travel explains (lim_p, Eq. 5)
   now costs every leg -2.5.  Without it 89 % converge at 0.1, 84 % at 0.05 (e.g. trapped in
   the wrong tripod pair {1,2,4}/{3,5,6}, which walks 0.50 per step at v_d = 0.55).
3. **Whole-step input** (``quantise_input``): the rules see each leg's travel in whole steps at the
   desired speed, z_j = min(floor(x_j / v_d), k) / k, and a new rule is made for every new z
   (``new_rule_below=0.999999``, no centre jitter).  A leg's right stroke hinges on whether it has
   travel for one more step; with the paper's raw x and 1 - L1/6 activation, travel 0.45 and 0.55
   at v_d = 0.55 differ by 0.017 in activation and share a rule although they need opposite
   strokes.  The quantised states are exactly the lattice states of the exact search, so the
   network tells apart what the plant tells apart, no more (median 14-58 rules).  Raw input with
   the paper's thresholds: 69 % converge at 0.4, 82 % at 0.1.
4. **Winner takes all** (``winner_take_all``): only the most active rule decides and learns, so
   neighbouring rules do not pull each other's decisions (summing all rules above 0.78: none of
   100 seeds converges at 0.1 or 0.05, where a cycle has 11-21 neighbouring states).
5. **Fixed learning step** (``gamma_fixed=0.1``): the paper's gamma = 0.01 norm(W) grows with the
   number of rules (norm(W) ~ sqrt(N) for weights near +-1), so learning gets faster and rougher as
   the network grows; a fixed step moves a weight by 0.25 for a -2.5 reward, enough to flip a
   fresh rule in one step and small against the clip at +-1 (paper gamma: median 162.5 instead
   of 126 at 0.9, 93 % converge at 0.05).
6. **New rules start from what was learnt per leg** (``new_rule_weights="leg_level"``): the
   paper's zero row leaves every leg's sum at 0 when no other rule is active, i.e. all legs lift, a
   certain fall.  A new rule's weight for leg j is instead the mean weight of leg j over the rules
   whose input has leg j at the same travel level (what the network has learnt about a leg with
   that many steps of travel left, whatever the other legs do); a level no rule has seen yet
   starts at 0.05, i.e. down (six legs down is always stable: its polygon contains every other).
   This is the network's only generalisation between states (zero rows: median 288.5 steps at 0.9,
   309.5 at 0.4; all legs down for every new rule: 200.5 and 114.5).
7. **Stop at a good gait, not the first stable one** (``converge_legs_fraction=0.98``): converged
   also needs mean legs down over the 50-step window >= 98 % of 6k/(k+1).  Without it the paper's
   rule stops at the first gait that keeps dx = v_d, however few legs it keeps down.  With the
   per-leg credit the first such gait already has the legs down (the ablation's row 7 changes
   nothing), so this is a guarantee, not a source of the numbers.

Exploration is the paper's (N(0, 0.01) on every weight, Eq. 11): stronger noise on the deciding
rule only (sd 0.05) was a large gain before change 6 and is none after it (same medians within a
few steps over seeds 0-199, 100 % convergence either way), so it was dropped.

Tried and not adopted (worse or no better in 40-100-seed measurements): copying the nearest rule's
weights into a new rule (``"nearest"``), exploration noise decaying with a rule's updates,
restarting the plant from the start configuration after a run of bad steps, undoing short steps like falls, a one-step
look-ahead value credit, rule resolution scaled with v_d on the raw input (superseded by 3), a
random share of the blame among several lim_l limiters, a penalty for many legs running out of
travel in the same step.

Turning (kappa = ``turn``, the plant's differential strides): the task is (v_d, kappa), a network
per cell, the input still the six leg travels.  What changes is only what "a step of travel" means:
leg j's side pushes ``s_j = v_d (1 - kappa)`` (left) or ``v_d (1 + kappa)`` (right), so the whole-step
input counts each leg's travel in its side's stride (``input_turn``; a side with stride 0 sees 1,
always a step left), the per-leg credit asks ``x_j >= s_j`` for "had travel for the step" and
``x_j <= d_j`` (the side's realised stride) for "limited the step", and the stopping rule's bound is
the per-side ``3k_L/(k_L+1) + 3k_R/(k_R+1)``.  kappa = 0 is every straight number above, bit for bit.

Turning-only additions for the cells where the exact optimum is below that per-side bound
(v_d 0.5 and 0.6 at kappa +-0.25, v_d 0.5 at kappa +-0.5: the sides must lift legs that still have
travel, to keep each other stable; before them none of 100 seeds converged there), switched on
only there by ``training.loop.task_params`` (the learner is told this much by the exact search):

- the stopping rule's figure is the exact optimum there (``training.loop.legs_target_bound``): no
  gait reaches the per-side bound, so 98 % of it could never be met;
- a look-back credit (``lookback_penalty = -20``): when a step fails because legs ran out of travel
  together (a fall no lifted leg could have prevented, or a short step set by a leg down without
  travel), the previous decision's winning rule is charged for the legs it kept down part-way
  through their stance (travel below full, at least a step): their credit of that step is replaced
  by ``lookback_penalty``.  The immediate credit blames the step that had no good choice left; the
  choice was earlier.  Charging every leg it finds (``lookback_pick = "all"``) is kept there; in
  the other cells it made things worse (20 seeds at the ten slow cells: 76 of 200 converged,
  against 190 without it);
- a failure trace (``trace_steps = 5``, ``trace_penalty = -7.5``, ``trace_on = "forced"``,
  ``trace_spread``): the same failure also charges the winning rules of the last five decisions,
  gamma * -7.5 * activation on the weight of every leg each kept down part-way through its stance,
  divided by k_j - 1 for a side whose stance has k_j > 2 steps.  A failing seed's history (v_d 0.6,
  kappa 0.25) shows the forced fall up to five decisions after the left leg that stayed down.  The
  six cells went from 31-75 % to 99-100 % converged (medians 91-175 steps, seeds 0-99).  Switched on
  in every turning cell it breaks those whose optimum is the bound (20 seeds: 0-4 of 20 at v_d 0.1
  and 0.4), where the best gait keeps every leg down while it has travel.

In every other turning cell (the optimum is the per-side bound: each leg down while it has travel)
the look-back credit stays on with two changes, and four more help leave a dead end (all six off
where the optimum is below the bound, ``training.loop.task_params``); the slow
cells there (v_d 0.2 and 0.3 at kappa +-0.25, +-0.5, and 0.4 at +-0.25) are slow because the two
sides' stance periods differ, their phases drift, and a side whose legs are in step (the same whole
steps of travel) or in the wrong order meets a step where legs that must lift together cannot:

- ``lookback_pick = "sync"``: the look-back charges ONE of the legs it finds, drawn among those in
  step with another of them on their own side (if none is, among all).  Two legs that ran out
  together were in step; charging both lifts both early, together, and they stay in step;
  charging one puts them out of step for good;
- ``early_lift_penalty = -1``: on a full step a leg lifted while it had travel for the step gets -1
  instead of Eq. 13's +3.  Without it the sign rule reinforces on every good step the early lift the
  look-back set, and the seed settles below the legs-down figure (one-leg look-back of -10 without
  it, 20 seeds: legs down 4.16-4.26 against the 4.31 needed at v_d 0.3, kappa -0.25, the seeds
  that did not converge).  The failure trace is off in these cells: switched on there with these
  two it converged 174 of 200 (20 seeds at the ten slow cells) against 200;
- ``fall_flip = 0.05``: a fall leaves the plant as it was, so the next decision is made from the same
  state, and the sign rule's step (0.25 for a fall) repeated the same fall 1-4 times until the
  blamed weights crossed 0.  After a fall, a blamed leg whose weight in the winning rule still gives
  the stroke it tried is set to 0.05 on the other side, so the next decision differs at once;
- ``forced_blame_pick = "sync"`` (first; "front" now, below): in a fall no lifted leg could have
  prevented (none had a step of travel), one lifted leg is blamed (pushed to stay down) instead of a
  random 70 % of them, drawn among those in step with another lifted leg of their side (the same
  travel) when there are such.
  The way out of such a fall is a short step with one spent leg down; it then lifts a step after its
  partners, out of step with them, where the share brought most of them down and up together.
  With both, the mean bad episode (falls and short steps in a row) is 1.8 instead of 3.0 steps at
  v_d 0.3, kappa 0.5 (seeds 0-29), and the median seed meets 32 dead ends instead of 55.5.  Each alone
  is a small gain (seeds 0-99 at the ten slow cells, sum of the ten medians 4072 before: the one-leg
  blame alone 3853, the flip alone 4054; both 3075);
- ``forced_blame_pick = "front"`` (since): of those candidates the leg kept down is the front-most
  of its side (legs 1, 2, 3 on the left, 6, 5, 4 on the right, front to rear; a draw only between
  the two sides).  The spent legs of a side stand at the rear end of their travel, the front one's
  foot still ahead of the others'.  It is a fixed rule about the robot's geometry, the same in
  every cell, not the exact search's answer; what it does is give each side a rear-to-front lift
  order (the rear leg of a dead end lifts a step before the front one), which is the order of the
  exact optimum in these cells (``hexgait optimal --vd 0.3 --turn 0.5``), the metachronal wave of
  walking insects.  A random pick made the learner try both orders about at random: that was most
  of what kept the ten cells slow (the front pick alone takes the sum of their ten medians from 3075
  to 1607, seeds 0-99);
- ``turn_stance_bonus = 2`` (since): at a turn the stance bonus (a leg down with travel for the step
  gets it, such a leg lifted loses it) is 2 instead of ``stance_bonus`` 1.  In these cells the best
  gait keeps every leg down while it has travel; the larger bonus holds a gait in the front pick's
  order down longer.  Alone it does nothing measurable (seeds 0-99 at the ten slow cells, sum of
  the ten medians 3204.5 against 3075); with the front pick 1065.5 against 1607 with the front pick
  alone (1.5: 1381.5, 2.5: 1236.5, 3: 1346).  Where the optimum is below the bound it is off: there
  it cost convergence ((0.5, -0.5): 98 of 100).

In every turning cell (kappa != 0): a stagnant-lift credit (``stagnant_lift_penalty = -0.5``,
``stagnant_lift_window = 50``): after 50 good steps in a row whose legs down stay below
``converge_legs_fraction`` of the per-side bound, a leg lifted with travel for a good step gets
-0.5 instead of the main term less the stance bonus, so that a stable gait that lifts legs early
(3.5 legs down at v_d 0.5, kappa 0.5, optimum 3.8) does not stay reinforced for ever.

100 seeds at the ten slow cells (v_d 0.2 and 0.3 at kappa +-0.25, +-0.5, 0.4 at +-0.25): 100 %
converge, medians 91-125.5 steps (245.5-385 with the "sync" pick and the stance bonus 1, 294-526
before the two dead-end changes, 290-1006 before the look-back changes); seeds 100-199 and 200-299:
1000 of 1000 each, medians 91-114.5 and 100-116.5.  With all of these, all 33 reachable cells of the
turning goal meet it on seeds 0-99 (>= 99 % converged, medians 55-175).  Without the fall flip the
ten medians sum to 1154.5, without the early-lift penalty 1423 (98 of 100 at (0.3, -0.25)), without
the look-back 1269 (medians 231.5 and 299 at (0.3, +-0.5)): each is still needed.  The ablations
before the front pick and the rest that was tried (a new-rule floor, the look-back over a side's
rules, a side-age pick, a tabular TD critic, the told order...): docs/beyond-the-paper.md,
"Learning to turn".

Using it elsewhere: call ``learner.outcome_reward(stable, dx, v_d, turn)`` and pass the result to
``reinforce`` (paper mode: it is Eq. 13 itself), build the learner with
``params.for_speed(v_d, turn)`` (it stores the speed and turn the input is quantised with), and play
a trained improved network with ``learner.act(x)``, not ``network.output(x)``.
"""

from __future__ import annotations

from .learner import LearnerParams

IMPROVED = LearnerParams(
    mode="improved",
    reward="per_leg",
    stance_bonus=1.0,
    fall_blame_down=0.0,
    limiter_penalty=-2.5,
    short_step_penalty=-2.5,
    fall_blame_share=0.7,
    gamma_fixed=0.1,
    new_rule_weights="leg_level",
    new_rule_weight=0.05,
    winner_take_all=True,
    quantise_input=True,
    new_rule_below=0.999999,
    centre_noise_sd=0.0,
    converge_legs_fraction=0.98,
    lookback_penalty=-20.0,
    trace_steps=5,
    trace_penalty=-7.5,
    trace_on="forced",
    trace_spread=True,
    stagnant_lift_penalty=-0.5,
    stagnant_lift_window=50,
    lookback_pick="sync",
    early_lift_penalty=-1.0,
    fall_flip=0.05,
    forced_blame_pick="front",
    turn_stance_bonus=2.0,
)
