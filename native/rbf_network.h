/* RBF network inference of paper section 3 (Eq. 7-10) and the trained bank, in C.
 *
 * A twin of gait_controller/network.py (RBFNetwork.output): activation
 *   a_i = 1 - (|x0-c0| + |x1-c1| + ... + |x5-c5|) / 6      (summed left to right, as Python does)
 * set to 0 unless a_i > floor (0.78), then leg j is in power stroke when sum_i w_ij a_i > 0, the
 * sum running over the rules in order and skipping inactive ones.  Same operations, same order:
 * bit-for-bit equal results (tests/test_native_controller.py).
 */
#ifndef HEXGAIT_RBF_NETWORK_H
#define HEXGAIT_RBF_NETWORK_H

#define RBF_NUM_LEGS 6

/* The learner constants of a network file ("params", gait_controller.learner.LearnerParams). */
typedef struct {
    double activation_floor, new_rule_below, centre_noise_sd, weight_noise_sd, gamma_factor, weight_clip;
    int initial_rules;
    int noise_on_inactive_rules;
    /* Beyond the paper (LearnerParams' improved-mode fields; all 0 = the paper's learner; the
     * native GaitController refuses a bank that sets them, the fast path trains with them). */
    int reward_per_leg;        /* reward = "per_leg": GaitLearner.outcome_reward, six values */
    double stance_bonus;
    double fall_blame_down;
    double limiter_penalty;
    double gamma_fixed;        /* > 0: fixed step in the per-leg update */
    int new_rule_kind;         /* new_rule_weights: 0 "zero", 1 "stance", 2 "nearest", 3 "leg_level" */
    double new_rule_weight;
    double fall_blame_share;   /* per_leg, < 1: random share of the lifted legs blamed */
    double short_step_penalty; /* per_leg, < 0: reward of a short step no leg's travel limited */
    int winner_take_all;       /* only the most active rule decides and learns */
    int quantise_input;        /* the rules see whole steps of travel at input_speed */
    double input_speed;
    double input_turn;         /* the turn whole steps are counted at (each side's stride); 0 straight */
    double lookback_penalty;   /* per_leg, turning only, < 0: look-back credit (learner_lookback) */
    int trace_steps;           /* per_leg, turning only: decisions the failure trace reaches back (0 = off) */
    double trace_penalty;      /* per_leg, turning only, < 0: the trace's credit (learner_trace_due/charge) */
    double trace_decay;        /* the trace's credit shrinks by this factor per decision further back */
    int trace_on;              /* which steps start it: 0 "failure" (fall or short), 1 "fall", 2 "forced" */
    int trace_spread;          /* the trace's credit of leg j divided by k_j - 1 (its mid-stance decisions) */
    double stagnant_lift_penalty; /* per_leg, turning only, < 0: credit of a leg lifted with travel in a good
                                * step while the learner stagnates (learner_stagnating) */
    int stagnant_lift_window;     /* the stagnation window: that many good steps, legs down below the share */
    int lookback_pick;         /* lookback_pick: 0 "all" the legs it finds, 1 "one" of them, 2 "sync" (learner_lookback) */
    double early_lift_penalty; /* per_leg, turning only, < 0: a full step's credit for a leg lifted with travel for it */
    double fall_flip;          /* per_leg, turning only, > 0: a fall's blamed legs flip in the winning rule (learner_fall_flip) */
    int forced_blame_pick;     /* per_leg, turning only: a forced fall blames 0 a random share of the lifted legs ("share"),
                                * 1 one of them, in step with another if any ("sync"), 2 one of them ("one"),
                                * 3 as "sync", the front-most of a side only ("front") */
    double turn_stance_bonus;  /* per_leg, turning only, > 0: the stance bonus at a turn instead of stance_bonus */
    char unsupported[160]; /* why the native learner cannot run with these ("" = it can) */
} RbfLearnerParams;

typedef struct {
    RbfLearnerParams params;
    double v_d;              /* the speed the network was trained for */
    double activation_floor; /* params.activation_floor of the network file */
    int rule_count;
    double *centres;         /* rule_count x 6, row-major */
    double *weights;         /* rule_count x 6, row-major: weights[i*6+j] = w_ij */
    int failed_leg;          /* "failed_leg" of the network file: trained with leg 1..6 failed; 0 = six legs */
    double turn;             /* "turn" of the network file: the turn kappa it was trained at (absent: 0, straight) */
} RbfNetwork;

typedef enum { BANK_POLICY_NEAREST = 0, BANK_POLICY_ADAPTIVE = 1, BANK_POLICY_LOOKAHEAD = 2 } BankPolicy;

typedef struct {
    int count;
    RbfNetwork *networks; /* sorted by v_d (stably, as Python's sorted) */
    BankPolicy policy;    /* the bank's "policy" (absent: nearest); gait_policy.h */
    /* Network indices grouped by gait_policy.c's policy_prepare, each group in v_d order: the
     * six-legged networks first (group 0), then those for failed leg L (group L). */
    int *groups;
    int group_start[RBF_NUM_LEGS + 1], group_size[RBF_NUM_LEGS + 1];
    /* T1's cells (py: GaitPolicy.cells): the six-legged networks by the turn they were trained at,
     * cell c holding cells[cell_start[c] .. + cell_size[c]) in v_d order, cells in ascending turn
     * (py: self.turns); cell_straight is the turn-0 one.  The three arrays point into the groups
     * allocation (one free). */
    int cell_count, cell_straight;
    int *cells, *cell_start, *cell_size;
    /* T2's table (py: GaitPolicy.turn_limits, the bank's "turn_limits"): per failed leg L the
     * (turn, v_max) points limit_turn/limit_v[limit_start[L] .. + limit_size[L]), by turn; NULL
     * and 0 without a table.  Read by bank_json.c, freed by rbf_bank_free. */
    double *limit_turn, *limit_v;
    int limit_start[RBF_NUM_LEGS + 1], limit_size[RBF_NUM_LEGS + 1];
    /* lookahead policy: the search's failure-memo table (lookahead.h LaWork), one per instance
     * (the bank is loaded per instance), reused by every decision; NULL for the other policies. */
    struct LaWork *lookahead_work;
} RbfBank;

/* The commanded configuration for input x (six normalised leglim values): out[j] = 1 for power stroke. */
void rbf_output(const RbfNetwork *net, const double x[RBF_NUM_LEGS], int out[RBF_NUM_LEGS]);

/* As rbf_output, and returns how many rules are active for x (activation above the floor and not
 * 0.0: py any(net.activations(x)) is this > 0); out as tuple(s > 0.0 for s in leg_sums(acts)). */
int rbf_output_active(const RbfNetwork *net, const double x[RBF_NUM_LEGS], int out[RBF_NUM_LEGS]);


/* Read a bank JSON file (format "hexgait.bank", as gait_controller/bank.py writes it), sorted by v_d, with
 * its policy and the networks' failed_leg and turn fields, grouped for the policy (policy_prepare).  Returns 0 on success; otherwise fills err with the message the pythonfmu controller gives for the
 * same fault (missing, unreadable, not JSON, not a valid bank, a policy it cannot
 * play, e.g. one the native code does not know), naming the file and the bad value. */
int rbf_bank_load(const char *path, const char *resource_name, RbfBank *bank, char *err, int err_size);
void rbf_bank_free(RbfBank *bank);

#endif
