/*
 * hexgait fast bank kernel: the loops of gait_controller/bankbuild_adapt.py in C, bit for bit.
 *
 * The failure networks of the adaptive bank (learnt on five legs, adapted from the states in
 * which the policy infers the failure, then chosen by trial) are built from four loops that run
 * a few hundred thousand gait steps in Python.  This file runs the same loops with the C twins of
 * the native FMUs (native/): the plant (hexapod_plant.c = plant_models/hexapod.py), the learner
 * with CPython's Mersenne Twister (rbf_learner.c = learner.py + rng.py), the network
 * (rbf_network.c = network.py) and the adaptive policy (gait_policy.c = policy.py).  Each
 * function below names the Python function it repeats, operation for operation; the plant, the
 * learner and the policy are the twins the native FMUs use, tested against Python there.
 *
 *   fb_check_switch        bankbuild_adapt.check_switch
 *   fb_learn_failure_gait  bankbuild_adapt.learn_failure_gait
 *   fb_adapt_network       bankbuild_adapt.adapt_network (with continue_training)
 *   fb_detection_states    bankbuild_adapt.detection_states (the states; Python removes repeats)
 *   fb_failure_score       bankbuild_adapt.failure_score
 *
 * Built by gait_controller/fastbank.py with -O2 -ffp-contract=off -fno-fast-math, as the native
 * FMUs; fastbank.py compares each function with the Python one on a short case before use.
 */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "gait_policy.h"
#include "gait_reward.h"
#include "hexapod_plant.h"
#include "rbf_learner.h"
#include "rbf_network.h"

#define NL HEX_NUM_LEGS

/* A plant state as HexapodPlant.get_state() gives it (leglim in units). */
typedef struct {
    double leglim[NL];
    int stance[NL];
    int leg_ok[NL];
    double x;
    long long steps;
    long long falls;
} FbState;

/* The constants of Eq. 13 (gait_controller.reward) and the good-step tolerance. */
typedef struct {
    RewardTerms terms; /* gauss_denominator = 2.0 * GAUSS_WIDTH**2, evaluated by Python */
    double dx_tolerance;
} FbReward;

enum { FB_OK = 0, FB_TOO_MANY_RULES = 1, FB_OUT_OF_MEMORY = 2, FB_BAD_BANK = 3 };

/* ---- small twins ------------------------------------------------------------------------------ */

/* reward.reward (Eq. 13): native/gait_reward.c */
static double fb_reward(const FbReward *R, int stable, double dx, double v_d, const int st[NL]) {
    return reward_eq13(&R->terms, stable, dx, v_d, st);
}

/* training.good_step */
static int fb_good(const FbReward *R, int stable, double dx, double v_d) {
    return stable && fabs(dx - v_d) <= R->dx_tolerance;
}

/* bankbuild_adapt._plant(state, leg_ok): HexapodPlant(), restore_state(state), leg_ok. */
static void fb_plant(HexPlant *p, const FbState *s, const int leg_ok[NL]) {
    int i;
    hex_plant_init(p, 12.0, 10.0);
    if (s) {
        for (i = 0; i < NL; i++) {
            p->leglim[i] = s->leglim[i];
            p->stance[i] = s->stance[i] ? 1 : 0;
            p->leg_ok[i] = s->leg_ok[i] ? 1 : 0;
        }
        p->x = s->x;
        p->steps = s->steps;
        p->falls = s->falls;
    }
    for (i = 0; i < NL; i++) p->leg_ok[i] = leg_ok[i] ? 1 : 0;
}

static void fb_input(const HexPlant *p, double x[NL]) {
    int i;
    for (i = 0; i < NL; i++) x[i] = hex_plant_leglim_normalised(p, i); /* py: v / m */
}

/* The learnt network into the caller's arrays (room for `cap` rules), or FB_TOO_MANY_RULES. */
static int fb_export(const RbfLearner *l, int cap, double *centres, double *weights, int *rules) {
    int i, j;
    if (l->rule_count > cap) return FB_TOO_MANY_RULES;
    for (i = 0; i < l->rule_count; i++)
        for (j = 0; j < NL; j++) {
            centres[i * NL + j] = l->centres[i][j];
            weights[i * NL + j] = l->weights[i][j];
        }
    *rules = l->rule_count;
    return FB_OK;
}

/* One learning step: decide, step, reinforce with Eq. 13.  -1 when the network would outgrow. */
static int fb_learn_step(RbfLearner *l, HexPlant *p, const FbReward *R, double v_d, HexStepResult *res) {
    double x[NL];
    int cmd[NL];
    fb_input(p, x);
    if (learner_decide(l, x, cmd) != 0) return -1;
    hex_plant_step(p, cmd, v_d, res);
    /* py: reward(res.stable, res.dx, v_d, stance): stance = the commanded configuration */
    learner_reinforce(l, fb_reward(R, res->stable, res->dx, v_d, cmd));
    return 0;
}

/* ---- check_switch --------------------------------------------------------------------------- */

static int check_switch(const RbfNetwork *net, const FbState *state, double v_d, const int leg_ok[NL], int steps, int settle,
                        const FbReward *R, int *falls_out) {
    HexPlant p;
    HexStepResult res;
    double x[NL];
    int cmd[NL], n, falls = 0, ok = 1;
    fb_plant(&p, state, leg_ok);
    for (n = 1; n <= steps; n++) {
        fb_input(&p, x);
        rbf_output(net, x, cmd);
        hex_plant_step(&p, cmd, v_d, &res);
        falls += !res.stable;
        if (!res.stable || (n >= settle && !fb_good(R, res.stable, res.dx, v_d))) ok = 0;
    }
    if (falls_out) *falls_out = falls;
    return ok && falls == 0;
}

static void fb_net(RbfNetwork *net, const double *centres, const double *weights, int rules, double floor) {
    memset(net, 0, sizeof *net);
    net->rule_count = rules;
    net->centres = (double *)centres;
    net->weights = (double *)weights;
    net->activation_floor = floor;
}

int fb_check_switch(const double *centres, const double *weights, int rules, double floor, const FbState *state, double v_d,
                    const int leg_ok[NL], int steps, int settle, const FbReward *R, int *falls) {
    RbfNetwork net;
    fb_net(&net, centres, weights, rules, floor);
    return check_switch(&net, state, v_d, leg_ok, steps, settle, R, falls);
}

/* ---- learn_failure_gait ---------------------------------------------------------------------- */

int fb_learn_failure_gait(const RbfLearnerParams *P, long long seed, double v_d, const FbState *start, const int leg_ok[NL], int budget,
                          int window, int stuck, const FbReward *R, double *centres, double *weights, int cap, int *rules,
                          int *converged, int *steps) {
    RbfLearner *l = (RbfLearner *)malloc(sizeof(RbfLearner));
    HexPlant p;
    HexStepResult res;
    int n, run = 0, idle = 0, rc = FB_OK;
    if (!l) return FB_OUT_OF_MEMORY;
    learner_init(l, P, seed); /* py: GaitLearner(params, SeededRandom(seed)) */
    fb_plant(&p, start, leg_ok);
    *converged = 0;
    *steps = budget;
    for (n = 1; n <= budget; n++) {
        if (fb_learn_step(l, &p, R, v_d, &res) != 0) {
            rc = FB_TOO_MANY_RULES;
            break;
        }
        if (fb_good(R, res.stable, res.dx, v_d)) {
            run += 1;
            idle = 0;
        } else {
            run = 0;
            idle += 1;
        }
        if (run >= window) {
            *converged = 1;
            *steps = n;
            break;
        }
        if (idle >= stuck) {
            fb_plant(&p, start, leg_ok);
            idle = 0;
        }
    }
    if (rc == FB_OK) rc = fb_export(l, cap, centres, weights, rules);
    free(l);
    return rc;
}

/* ---- adapt_network (continue_training inside) ------------------------------------------------- */

/* continue_training on the learner's network, with its random stream as it stands. */
static int continue_training(RbfLearner *l, const FbState *state, double v_d, const int leg_ok[NL], int check_steps, int settle,
                             int budget, const FbReward *R, int *used_out) {
    HexPlant p;
    HexStepResult res;
    int used = 0, n;
    while (used < budget) {
        int walked = 1;
        fb_plant(&p, state, leg_ok);
        for (n = 1; n <= check_steps; n++) {
            if (fb_learn_step(l, &p, R, v_d, &res) != 0) return -1;
            used += 1;
            if (!res.stable || (n >= settle && !fb_good(R, res.stable, res.dx, v_d))) {
                walked = 0;
                break;
            }
        }
        if (walked) break;
    }
    *used_out = used;
    return 0;
}

static void learner_net(const RbfLearner *l, RbfNetwork *net) {
    fb_net(net, &l->centres[0][0], &l->weights[0][0], l->rule_count, l->params.activation_floor);
}

/* report[0] rounds, report[1] training steps, report[2] failing cases at the end. */
int fb_adapt_network(const RbfLearnerParams *P, long long seed, const double *centres_in, const double *weights_in, int rules_in,
                     const FbState *cases, const double *case_v, int ncases, const int leg_ok[NL], int rounds, int check_steps,
                     int settle, int episode_budget, const FbReward *R, double *centres, double *weights, int cap, int *rules,
                     long long report[3]) {
    RbfLearner *l;
    RbfNetwork net;
    int *failing, r, k, i, j, nfail = -1, completed = 0, rc = FB_OK;
    if (rules_in > LEARNER_MAX_RULES) return FB_TOO_MANY_RULES;
    l = (RbfLearner *)malloc(sizeof(RbfLearner));
    failing = (int *)malloc(sizeof(int) * (size_t)(ncases > 0 ? ncases : 1));
    if (!l || !failing) {
        free(l);
        free(failing);
        return FB_OUT_OF_MEMORY;
    }
    /* py: GaitLearner(params, SeededRandom(seed), network=net.copy()): no initial rules drawn */
    memset(l, 0, sizeof *l);
    l->params = *P;
    pyrandom_seed(&l->rng, seed);
    for (i = 0; i < rules_in; i++)
        for (j = 0; j < NL; j++) {
            l->centres[i][j] = centres_in[i * NL + j];
            l->weights[i][j] = weights_in[i * NL + j];
        }
    l->rule_count = rules_in;
    report[0] = report[1] = 0;
    report[2] = -1;
    for (r = 0; r < rounds && rc == FB_OK; r++) {
        learner_net(l, &net);
        nfail = 0;
        for (k = 0; k < ncases; k++)
            if (!check_switch(&net, &cases[k], case_v[k], leg_ok, check_steps, settle, R, NULL)) failing[nfail++] = k;
        report[2] = nfail;
        if (nfail == 0) {
            completed = 1;
            break;
        }
        report[0] = r + 1;
        for (i = 0; i < nfail; i++) {
            int used = 0;
            if (continue_training(l, &cases[failing[i]], case_v[failing[i]], leg_ok, check_steps, settle, episode_budget, R, &used) != 0) {
                rc = FB_TOO_MANY_RULES;
                break;
            }
            report[1] += used;
        }
    }
    if (rc == FB_OK && !completed) {
        /* py: the for loop's else: count the failing cases once more */
        learner_net(l, &net);
        nfail = 0;
        for (k = 0; k < ncases; k++)
            if (!check_switch(&net, &cases[k], case_v[k], leg_ok, check_steps, settle, R, NULL)) nfail++;
        report[2] = nfail;
    }
    if (rc == FB_OK) rc = fb_export(l, cap, centres, weights, rules);
    free(l);
    free(failing);
    return rc;
}

/* ---- the adaptive policy over a bank (detection_states, failure_score) ------------------------- */

static void fb_bank_free(RbfBank *bank, PolicyState *s) {
    free(s);
    free(bank->networks);
    free(bank->groups);
}

/* A bank from flat arrays (network k has rules[k] rows starting at row offset[k]) and a policy
 * state to play it with (*s, on the heap; fb_bank_free frees both).  FB_OK or an error code, with
 * nothing left allocated. */
static int fb_bank(RbfBank *bank, PolicyState **s, int count, const double *v_d, const double *floor, const int *rules,
                   const int *failed_leg, const double *centres, const double *weights) {
    int k, off = 0;
    char err[200];
    memset(bank, 0, sizeof *bank);
    bank->networks = (RbfNetwork *)calloc((size_t)(count > 0 ? count : 1), sizeof(RbfNetwork));
    if (!bank->networks) return FB_OUT_OF_MEMORY;
    bank->count = count;
    bank->policy = BANK_POLICY_ADAPTIVE;
    for (k = 0; k < count; k++) {
        RbfNetwork *n = &bank->networks[k];
        fb_net(n, centres + (long)off * NL, weights + (long)off * NL, rules[k], floor[k]);
        n->v_d = v_d[k];
        n->failed_leg = failed_leg[k];
        off += rules[k];
    }
    if (policy_prepare(bank, err, (int)sizeof err) != 0) {
        fb_bank_free(bank, NULL);
        return FB_BAD_BANK;
    }
    *s = (PolicyState *)malloc(sizeof(PolicyState));
    if (!*s) {
        fb_bank_free(bank, NULL);
        return FB_OUT_OF_MEMORY;
    }
    return FB_OK;
}

/* Writes up to `phases` states (phase order; Python drops repeats), returns how many or -code. */
int fb_detection_states(int count, const double *nv, const double *nfloor, const int *nrules, const int *nleg, const double *centres,
                        const double *weights, double v_d, int leg, int phases, int steady, int limit, FbState *out) {
    RbfBank bank;
    PolicyState *s;
    PolicyDecision d;
    HexPlant p;
    HexStepResult res;
    static const int all_ok[NL] = {1, 1, 1, 1, 1, 1};
    double x[NL];
    int phase, n, found = 0, i, rc = fb_bank(&bank, &s, count, nv, nfloor, nrules, nleg, centres, weights);
    if (rc != FB_OK) return -rc;
    for (phase = 0; phase < phases; phase++) {
        int stable = 1, fail_at = steady - phases + phase;
        double dx = 0.0;
        policy_reset(s);
        fb_plant(&p, NULL, all_ok);
        for (n = 0; n < fail_at + limit; n++) {
            if (n == fail_at) p.leg_ok[leg - 1] = 0;
            fb_input(&p, x);
            policy_decide(&bank, s, v_d, x, stable, dx, &d);
            if (n > fail_at && s->failed_leg == leg) {
                FbState *st = &out[found++];
                for (i = 0; i < NL; i++) {
                    st->leglim[i] = p.leglim[i];
                    st->stance[i] = p.stance[i];
                    st->leg_ok[i] = p.leg_ok[i];
                }
                st->x = p.x;
                st->steps = p.steps;
                st->falls = p.falls;
                break;
            }
            hex_plant_step(&p, d.stance, v_d, &res);
            stable = res.stable;
            dx = res.dx;
        }
    }
    fb_bank_free(&bank, s);
    return found;
}

/* failure_score: out[0] falls, out[1] good steps of the last score_steps of lead + score_steps
 * steps after the failure, summed over the phases.  0 or an error code. */
int fb_failure_score(int count, const double *nv, const double *nfloor, const int *nrules, const int *nleg, const double *centres,
                     const double *weights, double v_d, int leg, int phases, int steady, int lead, int score_steps,
                     const FbReward *R, long long out[2]) {
    RbfBank bank;
    PolicyState *s;
    PolicyDecision d;
    HexPlant p;
    HexStepResult res;
    static const int all_ok[NL] = {1, 1, 1, 1, 1, 1};
    double x[NL];
    long long falls = 0, good = 0;
    int phase, n, rc = fb_bank(&bank, &s, count, nv, nfloor, nrules, nleg, centres, weights);
    if (rc != FB_OK) return rc;
    for (phase = 0; phase < phases; phase++) {
        int stable = 1, fail_at = steady - phases + phase;
        double dx = 0.0;
        policy_reset(s);
        fb_plant(&p, NULL, all_ok);
        for (n = 0; n < fail_at + lead + score_steps; n++) {
            if (n == fail_at) p.leg_ok[leg - 1] = 0;
            fb_input(&p, x);
            policy_decide(&bank, s, v_d, x, stable, dx, &d);
            hex_plant_step(&p, d.stance, v_d, &res);
            stable = res.stable;
            dx = res.dx;
            if (n >= fail_at + lead) {
                falls += !res.stable;
                good += fb_good(R, res.stable, res.dx, v_d);
            }
        }
    }
    fb_bank_free(&bank, s);
    out[0] = falls;
    out[1] = good;
    return FB_OK;
}
