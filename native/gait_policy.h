/* Which bank network decides, step by step: the twin of gait_controller/policy.py (GaitPolicy).
 *
 * Three policies, named by the bank's "policy" key (bank_json.c reads it; absent = "nearest"):
 *   nearest   the network trained nearest to v_d decides (ties: the slower); v_d = 0 stands still.
 * With a turn kappa (the controller's turn input) the six-legged networks are those trained at
 * the turn nearest to kappa (T1), the speed is capped so that the faster side's stride can be held
 * (T2, speed_limit; with a failed leg the bank's turn_limits, and the turn itself is capped where
 * no speed holds it), the plant is commanded that turn and the look-ahead's model steps at it
 * (T3, T4); kappa = 0 is every straight decision, operation for operation.
 *   adaptive  rules R1-R6 of policy.py: speed pick (R1), failed-leg inference from the inputs (R2),
 *             brace after a fall (R3), no known fall or standstill twice (R4), no output where
 *             nothing was learnt (R5), never a side without support (R6).
 *   lookahead adaptive plus the model of the plant (lookahead.c): R7 vet the networks' commands,
 *             R8 plan or recover where none is good (else a brace vetted on the model), R9 prefer
 *             failure-tolerant steps, R10 probe for a repaired leg, R2 explains surprises with the
 *             model (_explain, hypotheses ordered by evidence), the model state is kept.
 * Same float comparisons, same tie rules and the same iteration order as the Python module, so
 * both controllers make the same decision at every step (tests/test_native_policy.py).
 *
 * The policy's memory (believed failed leg, last input and command, remembered falls, decision
 * count) is a plain struct without pointers, held inside the FMU state: fmi2GetFMUstate and the
 * serialised state carry it by copying bytes.
 */
#ifndef HEXGAIT_GAIT_POLICY_H
#define HEXGAIT_GAIT_POLICY_H

#include "lookahead.h"
#include "rbf_network.h"

#define POLICY_FALL_MEMORY 64   /* policy.FALL_MEMORY */
#define POLICY_FORGET_AFTER 40  /* policy.FORGET_AFTER */
#define POLICY_SPEED_EPS 1e-12  /* policy.SPEED_EPS */
#define POLICY_TOLERANCE_BUDGET 2000 /* policy.TOLERANCE_BUDGET */
#define POLICY_PROBE_EVERY 10   /* policy.PROBE_EVERY */

/* Decision sources, in the order of GaitPolicy.counts. */
enum {
    SOURCE_NETWORK = 0, SOURCE_BRACE = 1, SOURCE_STAND = 2, SOURCE_ALTERNATIVE = 3, SOURCE_PLAN = 4, SOURCE_RECOVER = 5,
    SOURCE_PROBE = 6, SOURCE_COUNTS = 7
};

/* One remembered (leg positions, command) pair and the decision number it was remembered at. */
typedef struct {
    double x[RBF_NUM_LEGS];
    int command[RBF_NUM_LEGS];
    long long at;
} PolicyItem;

typedef struct {
    int failed_leg;                      /* believed failed leg 1..6, 0 = none */
    int has_last;                        /* last decision's (x, command) below are set */
    double last_x[RBF_NUM_LEGS];
    int last_command[RBF_NUM_LEGS];
    int fell_count;                      /* entries of fell[] in use, in insertion order (dict order) */
    PolicyItem fell[POLICY_FALL_MEMORY + 1];
    long long decisions;                 /* GaitPolicy._n */
    long long counts[SOURCE_COUNTS];     /* network, brace, stand, alternative, plan, recover, probe */
    /* lookahead: the model state the last decision was made from (GaitPolicy._state), the one it
     * predicted (_pred, _pred_stable) and that decision's v_d (_last_v) */
    int has_model_state;
    LaState model_state;
    int has_pred;
    LaState pred;
    int pred_stable;
    double last_v;
    double last_v_cmd;                   /* _last_v_cmd: the speed that decision commanded (the plant walked at) */
    double last_turn;                    /* _last_turn: the turn asked for at the last decision (every policy) */
    double last_turn_cmd;                /* _last_turn_cmd: the turn it commanded (T2; what the plant walked at) */
    double last_walk_v, last_walk_turn;  /* _last_walk: (v_cmd, turn_cmd) of the last decision not a probe (T5) */
    int pred_failed;                     /* _pred_failed: the belief the prediction was made under, 0 = none */
    long long last_probe;                /* _last_probe: decision number of the last R10 probe */
    int evidence[RBF_NUM_LEGS];          /* _evidence: -1 last seen failing, 1 bearing load, 0 not seen */
    int suspect_count;                   /* _suspects: other explanations of the last fall (R2) */
    int suspects[RBF_NUM_LEGS];
    /* _kept: T10's way kept (kept_n = 0: none): for failed leg kept_failed, the walk at (kept_v,
     * kept_turn), decision kept_at, at step kept_i of its kept_n steps; kept_renewed: its renewal
     * was tried (py: _Kept.renewed) */
    int kept_n, kept_i, kept_failed, kept_renewed;
    long long kept_at;
    double kept_v, kept_turn;
    LaState kept_state[LA_WAY_MAX];
    int kept_command[LA_WAY_MAX], kept_spun[LA_WAY_MAX];
    double kept_vm[LA_WAY_MAX], kept_km[LA_WAY_MAX];
} PolicyState;

typedef struct {
    int stance[RBF_NUM_LEGS];
    int rule_count;
    int source;       /* SOURCE_NETWORK, SOURCE_BRACE, SOURCE_STAND, SOURCE_PLAN, SOURCE_RECOVER or SOURCE_PROBE */
    int network;      /* index into bank->networks of the deciding network, -1 for none */
    int failed_leg;   /* believed failed leg when deciding, 0 = none */
    int alternative;  /* a network other than R1's pick decided */
    double v_cmd;     /* the speed the plant is to walk this step at (py: Decision.v_cmd, T2's cap) */
    double turn_cmd;  /* the turn the plant is to walk this step at (py: Decision.turn_cmd, T3) */
    int held;         /* T5 kept the last (v_cmd, turn_cmd), set in v_cmd and turn_cmd (py: GaitPolicy._hold) */
    int spun;         /* T7 turns on the spot or T10 steps along a way: not a walk T5 holds (py: GaitPolicy._spun) */
} PolicyDecision;

/* Check the bank can be played with its policy and group its networks (six legs by trained turn:
 * T1's cells; per failed leg), as GaitPolicy.__init__ does (its refusal of a failed-leg network
 * trained at a turn is bank_json.c's, which can print the turn as Python's repr); a lookahead bank also gets its search table (bank->lookahead_work,
 * freed by rbf_bank_free).  bank must already be sorted by v_d (stably).  0, or -1 with the
 * PolicyError text in err. */
int policy_prepare(RbfBank *bank, char *err, int err_size);

void policy_reset(PolicyState *s);

/* GaitPolicy.decide(v_d, x, stable, dx, turn): turn in [-1, 1] (checked by the caller). */
void policy_decide_turn(const RbfBank *bank, PolicyState *s, double v_d, double turn, const double x[RBF_NUM_LEGS], int stable,
                        double dx, PolicyDecision *d);
/* policy_decide_turn with turn 0 (straight). */
void policy_decide(const RbfBank *bank, PolicyState *s, double v_d, const double x[RBF_NUM_LEGS], int stable, double dx,
                   PolicyDecision *d);

#endif
