/* Online reinforcement learning of paper section 4 (Eq. 11-12) in C, for the native controller.
 *
 * A twin of gait_controller/learner.py (GaitLearner.decide / reinforce, paper-mode parameters)
 * drawing from pyrandom.h (gait_controller/rng.py's SeededRandom: CPython's Mersenne Twister).  Same draws in the
 * same order, same operations in the same order: a native co-simulation that learns from scratch
 * makes the decisions `hexgait train` makes, bit for bit (tests/test_native_learning.py).
 *
 * The network lives in fixed arrays (at most LEARNER_MAX_RULES rules) so that the whole learner
 * is plain bytes: FMU state save/restore/serialise copy it as it is.
 */
#ifndef HEXGAIT_RBF_LEARNER_H
#define HEXGAIT_RBF_LEARNER_H

#include <stdint.h>

#include "gait_reward.h"
#include "pyrandom.h"
#include "rbf_network.h"
#include "singular_value.h"

#define LEARNER_MAX_RULES 1024


typedef struct {
    PyRandom rng;
    RbfLearnerParams params;
    int rule_count;
    double centres[LEARNER_MAX_RULES][RBF_NUM_LEGS];
    double weights[LEARNER_MAX_RULES][RBF_NUM_LEGS];
    int has_pending;                 /* a decision waits for its reward */
    double pending_acts[LEARNER_MAX_RULES];
    int pending_stance[RBF_NUM_LEGS];
} RbfLearner;

/* The learner on a network held by the caller: rows c[i*6 + j] (centres) and w[i*6 + j]
 * (weights), n rules.  The native GaitController holds them in an RbfLearner (below), the fast
 * path (gait_controller/_fastlearn.c) in growing arrays of its lanes. */

/* py: GaitLearner.initial_network: initial_rules rows (at most max), each six centre values
 * uniform in [0, 1] then six weights; returns the count. */
int learner_initial_rows(const RbfLearnerParams *p, PyRandom *rng, double *c, double *w, int max);
/* py: stride_per_leg(v_d, turn): each leg's side's stride, v_d (1 - turn) left, v_d (1 + turn)
 * right (turn == 0: v_d for every leg). */
void learner_strides(double v_d, double turn, double s[RBF_NUM_LEGS]);
/* py: GaitLearner.network_input: x, or with quantise_input whole steps of travel at input_speed
 * (counted in each side's stride at input_turn). */
void learner_network_input(const RbfLearnerParams *p, const double x[RBF_NUM_LEGS], double z[RBF_NUM_LEGS]);
/* Would deciding for input z add a rule?  (max(raw) < new_rule_below, or no rules.) */
int learner_rows_need_rule(const RbfLearnerParams *p, const double *c, int n, const double z[RBF_NUM_LEGS]);
/* py: GaitLearner.decide for input z: adds a rule when needed (room for n + 1 rows and
 * activations: the caller's), then acts[0 .. *n) (floored; winner_take_all: one) and the strokes. */
void learner_decide_rows(const RbfLearnerParams *p, PyRandom *rng, double *c, double *w, int *n,
                         const double z[RBF_NUM_LEGS], double *acts, int stance[RBF_NUM_LEGS]);
/* py: GaitLearner.outcome_reward with reward = "per_leg" (Eq. 13's terms credited leg by leg; x is
 * the unquantised travel; turn = kappa, 0 straight); the six values go to out. */
void learner_per_leg_reward(const RbfLearnerParams *p, const RewardTerms *t, PyRandom *rng, int stable, double dx,
                            double v_d, double turn, const int stance[RBF_NUM_LEGS], const double x[RBF_NUM_LEGS],
                            int stagnating, double out[RBF_NUM_LEGS]);
/* py: GaitLearner._stagnating: stagnant_lift_penalty < 0, turn != 0, and the last stagnant_lift_window
 * steps were all good (good_run: the current run of good steps) and held down_sum legs down, fewer
 * than share (LearnerParams.converge_legs_fraction) of the per-side bound 3k_L/(k_L+1) +
 * 3k_R/(k_R+1) times the window. */
int learner_stagnating(const RbfLearnerParams *p, double share, double v_d, double turn, int good_run, int down_sum);

/* py: metrics.turning_legs_down_bound(v_d, turn) at turn != 0: 3k_L/(k_L+1) + 3k_R/(k_R+1), a side
 * with no stride 3. */
double learner_turning_bound(double v_d, double turn);
/* Does the update use norm(W)?  (The per-leg update with gamma_fixed > 0 does not.) */
/* py: the look-back part of GaitLearner.outcome_reward (lookback_penalty < 0, turn != 0): for the
 * step (stable, dx) of stance st from travel x, the correction lb of the previous decision (stance
 * pst from travel px, credited pr); returns 1 if some lb[j] != 0.  lookback_pick 1: one of the legs,
 * drawn from rng (uniform(0, n)) when there are two or more. */
int learner_lookback(const RbfLearnerParams *p, PyRandom *rng, double turn, int stable, double dx, double v_d, const int st[RBF_NUM_LEGS],
                     const double x[RBF_NUM_LEGS], const int pst[RBF_NUM_LEGS], const double px[RBF_NUM_LEGS],
                     const double pr[RBF_NUM_LEGS], double lb[RBF_NUM_LEGS]);
/* py: GaitLearner._trace_due: does the step (stable, dx) at (v_d, turn) start the failure trace
 * (trace_penalty < 0, trace_steps > 0, turn != 0, and a fall or a short step)? */
int learner_trace_due(const RbfLearnerParams *p, double turn, int stable, double dx, double v_d, const int st[RBF_NUM_LEGS],
                      const double x[RBF_NUM_LEGS]);
/* py: GaitLearner._trace_charge: the traced decision (stance pst from travel px, winning rule row
 * w of activation a), `back` decisions before the failing one (1 = the one before): each leg it
 * kept down part-way through its stance (s_j <= px_j < 1) gets gamma * trace_penalty *
 * trace_decay^(back - 1) * a, clipped. */
void learner_trace_charge(const RbfLearnerParams *p, double gamma, double v_d, double turn, int back,
                          const int pst[RBF_NUM_LEGS], const double px[RBF_NUM_LEGS], double a, double *w);
/* py: the fall flip of GaitLearner._reinforce_per_leg (fall_flip > 0, turn != 0, a fall): in the
 * winning rule's row w (activation a > 0), each leg whose credit r_j < 0 and whose weight still gives
 * the stroke st_j it tried is set to fall_flip on the other side (-fall_flip for a leg down). */
void learner_fall_flip(const RbfLearnerParams *p, double turn, int stable, const int st[RBF_NUM_LEGS],
                       const double r[RBF_NUM_LEGS], double a, double *w);
int learner_needs_sv(const RbfLearnerParams *p);
/* py: GaitLearner.reinforce of a decision (acts, stance) with reward r (per leg: rleg) and
 * gamma = gamma_factor * sv, sv = sv_largest of the weights (singular_value.h) (ignored when
 * !learner_needs_sv).  noise: NULL, or room for 6 n values: the draws are then made all at once
 * first (the same values in the same order; faster from a buffered PyRandom). */
void learner_reinforce_rows(const RbfLearnerParams *p, PyRandom *rng, double *w, int n, const double *acts,
                            const int stance[RBF_NUM_LEGS], double r, const double *rleg, double sv, double *noise);

/* GaitLearner(params, SeededRandom(seed)): the initial random rules. */
void learner_init(RbfLearner *l, const RbfLearnerParams *params, long long seed);
/* Would deciding for x add a rule beyond LEARNER_MAX_RULES?  (Checked before anything changes.) */
int learner_would_outgrow(const RbfLearner *l, const double x[RBF_NUM_LEGS]);
/* GaitLearner.decide: 0 and the strokes in out, or -1 when a new rule would pass LEARNER_MAX_RULES. */
int learner_decide(RbfLearner *l, const double x[RBF_NUM_LEGS], int out[RBF_NUM_LEGS]);
/* GaitLearner.reinforce for the pending decision (Eq. 11-12). */
void learner_reinforce(RbfLearner *l, double r);

#endif
