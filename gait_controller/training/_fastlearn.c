/*
 * hexgait fast path: the whole training loop of gait_controller.training.train(), many seeds per
 * call, in C, bit for bit: paper mode and the improved mode's LearnerParams fields
 * (gait_controller/fastpath.py lists the fields it knows; any other must keep its default).
 *
 * The model is the C core the native FMUs are built from, compiled into this file (#include of
 * the .c files of native/: one translation unit so that the core's small functions inline into the loops):
 *
 *   native/pyrandom.c       random.Random(seed): CPython's MT19937, random(), uniform(), gauss()
 *   native/hexapod_plant.c  plant_models.hexapod.HexapodPlant.step (with its turn)
 *   native/gait_reward.c    gait_controller.reward.reward (Eq. 13)
 *   native/singular_value.c gait_controller.network.largest_singular_value, several lanes at once
 *   native/rbf_learner.c    GaitLearner.decide / outcome_reward / reinforce
 *
 * This file adds only the batch glue: seeds in lanes, train()'s loop and stopping rule, replayed
 * draws and result arrays for fastpath.py.  fl_train_batch runs up to MAX_LANES seeds in
 * lockstep so that singular_value.c does their Jacobi rotations side by side in vectors.  Normal
 * draws are buffered (pyrandom.h's buffered mode), which changes no value and no order.
 *
 * Build flags (gait_controller/fastpath.py): -O3 -ffp-contract=off -DFMU_LIBM_LINKED, never
 * -ffast-math: a fused multiply-add or a reassociated sum would change the last bits and, after
 * a few thousand steps, the decisions.
 */
#include <math.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

/* The core, compiled into this one translation unit (so that its small functions inline into
 * the loops below); the native FMUs compile the very same files. */
#include "fmu_libm.h"
#include "pyrandom.c"
#include "hexapod_plant.c"
#include "gait_reward.c"
#include "singular_value.c"
#include "rbf_learner.c"

#define NLEGS 6
#define MAX_LANES SV_MAX_LANES

/* ---- random.Random: native/pyrandom.c ------------------------------------------------------ */

static void rng_seed(PyRandom *r, const uint32_t *key, int nkey, double twopi) {
    pyrandom_seed_key(r, key, nkey);
    r->twopi = twopi;
}

/* Test hook: a stream of draws, kinds[i] = 0 random(), 1 uniform(a[i], b[i]), 2 gauss(a[i], b[i]);
 * buffered: normals made ahead as in training (uniform draws then rewind the stream). */
int fl_rng_stream(const uint32_t *key, int nkey, double twopi, long n, const int *kinds, const double *a,
                  const double *b, double *out, int buffered) {
    PyRandom *r = malloc(sizeof *r);
    if (!r) return -1;
    rng_seed(r, key, nkey, twopi);
    r->buffered = buffered;
    for (long i = 0; i < n; i++) {
        switch (kinds[i]) {
            case 0: out[i] = pyrandom_random(r); break;
            case 1: out[i] = pyrandom_uniform(r, a[i], b[i]); break;
            default: out[i] = pyrandom_gauss(r, a[i], b[i]); break;
        }
    }
    free(r);
    return 0;
}

/* ---- parameters and results (mirrored by ctypes structures in fastpath.py) ---------------- */

typedef struct {
    RbfLearnerParams learner; /* the learner's parameters, as native/rbf_network.h has them */
    /* plant */
    double hip_spacing;
    double max_leglim;
    /* reward (gait_controller.reward constants; gauss_denominator = 2.0 * GAUSS_WIDTH**2) */
    RewardTerms reward;
    /* training */
    double dx_tolerance;
    int max_steps;
    int window;
    double twopi; /* random.TWOPI */
    double converge_legs_fraction; /* > 0: train()'s stricter stopping rule (beyond the paper) */
    double legs_bound;             /* > 0, turning: the legs-down figure it is a share of (loop.legs_target_bound) */
} fl_params;

typedef struct {
    int steps;
    int converged;
    int rules;
    int window_legs_down; /* sum of legs down over the last min(window, steps) decisions */
    int window_len;
    long draws_used;
    int error; /* 0 ok, 1 out of memory, 2 replay ran out of draws, 3 output buffer too small */
} fl_result;

/* ---- network ------------------------------------------------------------------------------ */

typedef struct {
    double *c; /* rules x 6 */
    double *w; /* rules x 6 */
    int n, cap;
} net_t;

/* Room for `need` rules. */
static int net_reserve(net_t *net, int need) {
    if (need <= net->cap) return 0;
    int cap = net->cap ? net->cap * 2 : 64;
    while (cap < need) cap *= 2;
    double *c = realloc(net->c, sizeof(double) * NLEGS * (size_t)cap);
    if (!c) return -1;
    net->c = c;
    double *w = realloc(net->w, sizeof(double) * NLEGS * (size_t)cap);
    if (!w) return -1;
    net->w = w;
    net->cap = cap;
    return 0;
}

/* Test hook for the singular value alone. */
double fl_largest_sv(const double *rows, int n) { return sv_largest(rows, n); }

/* ---- training: one lane = one seed's train() ---------------------------------------------- */

typedef struct {
    int *stance, *rules, *stable;
    double *dx, *reward;
    double *centres, *weights;
    int cap_rules;
} fl_outputs;

#define FL_TRACE_MAX 16  /* fastpath.TRACE_MAX: the longest failure trace the kernel keeps */
#define FL_EARLY_MAX 256 /* fastpath.STAGNANT_LIFT_MAX: the longest stagnation window it counts */

typedef struct {
    PyRandom rng;
    net_t net;
    HexPlant pl;
    double *acts;
    int acts_cap;
    double *noise; /* the update's draws */
    int noise_cap;
    int *win;
    int win_cap;
    double v_d;
    double turn;          /* kappa of the turning plant, 0 = straight */
    int n, run, wsum, converged, err;
    int st[NLEGS], down, bits, stable;
    double dx, r;
    double x[NLEGS];      /* the input of the pending decision */
    double rleg[NLEGS];   /* per-leg reward (reward_per_leg) */
    /* lookback_penalty: the last credited decision (winning rule, activation, stance, input,
     * credit) and the pending step's correction for it (py: GaitLearner._prev, _lookback) */
    int prev_best, prev_st[NLEGS], has_lb;
    double prev_a, prev_x[NLEGS], prev_r[NLEGS], lb[NLEGS];
    /* trace_steps: the last decisions (winning rule, activation, stance, input), a ring, newest at
     * tr_head - 1, and whether the pending step starts the trace (py: GaitLearner._trace) */
    int tr_rule[FL_TRACE_MAX], tr_st[FL_TRACE_MAX][NLEGS], tr_head, tr_count, tr_due;
    double tr_a[FL_TRACE_MAX], tr_x[FL_TRACE_MAX][NLEGS];
    /* stagnant_lift_penalty: the learner's own count of good steps and legs down of its last steps
     * (py: GaitLearner._good_run, _recent_down), a ring of FL_EARLY_MAX */
    int el_run, el_n, el_down[FL_EARLY_MAX];
    double legs_needed;   /* converge_legs_fraction * 6k/(k+1) * window, 0 = paper stopping rule */
    const RbfLearnerParams *lp; /* the learner's parameters (from fl_params) */
    fl_result *res;
    fl_outputs out;
} lane_t;

static int ensure_d(double **p, int *cap, int need) {
    if (*cap >= need) return 0;
    int c = need * 2;
    double *q = realloc(*p, sizeof(double) * (size_t)c);
    if (!q) return -1;
    *p = q;
    *cap = c;
    return 0;
}

static void lane_free(lane_t *L) {
    free(L->net.c);
    free(L->net.w);
    free(L->acts);
    free(L->noise);
    free(L->win);
}

/* A fresh train(): seed the stream, two random rules (six centre values, then six weights). */
static int lane_start(lane_t *L, const fl_params *P, const RbfLearnerParams *lp, double v_d, double turn, const uint32_t *key, int nkey,
                      const double *draws, long ndraws, fl_result *res, const fl_outputs *out) {
    rng_seed(&L->rng, key, nkey, P->twopi);
    L->rng.buffered = 1;
    if (draws) {
        L->rng.draws = draws;
        L->rng.ndraws = ndraws;
    }
    L->net.n = 0;
    L->lp = lp;
    L->v_d = v_d;
    L->turn = turn;
    L->legs_needed = 0.0;
    if (P->converge_legs_fraction != 0.0 && turn == 0.0) { /* metrics.legs_down_bound */
        double k = floor(1.0 / v_d + 1e-9);
        L->legs_needed = P->converge_legs_fraction * (6.0 * k / (k + 1.0)) * (double)P->window;
    } else if (P->converge_legs_fraction != 0.0 && P->legs_bound > 0.0) { /* loop.legs_target_bound, given */
        L->legs_needed = P->converge_legs_fraction * P->legs_bound * (double)P->window;
    } else if (P->converge_legs_fraction != 0.0) { /* metrics.turning_legs_down_bound: per side */
        L->legs_needed = P->converge_legs_fraction * learner_turning_bound(v_d, turn) * (double)P->window;
    }
    L->n = L->run = L->wsum = L->converged = L->err = 0;
    L->el_run = L->el_n = 0;
    L->prev_best = -1;
    L->has_lb = 0;
    L->tr_head = L->tr_count = L->tr_due = 0;
    L->res = res;
    if (out) L->out = *out;
    else memset(&L->out, 0, sizeof L->out);
    memset(res, 0, sizeof *res);
    if (L->win_cap < P->window) {
        int *w = realloc(L->win, sizeof(int) * (size_t)P->window);
        if (!w) return L->err = 1;
        L->win = w;
        L->win_cap = P->window;
    }
    if (net_reserve(&L->net, P->learner.initial_rules)) return L->err = 1;
    L->net.n = learner_initial_rows(lp, &L->rng, L->net.c, L->net.w, P->learner.initial_rules);
    if (L->rng.exhausted) return L->err = 2;
    hex_plant_init(&L->pl, P->hip_spacing, P->max_leglim);
    return 0;
}

/* GaitLearner.decide, the plant step and the reward of one gait step. */
static int lane_decide(lane_t *L, const fl_params *P) {
    net_t *net = &L->net;
    double z[NLEGS];
    for (int i = 0; i < NLEGS; i++) L->x[i] = hex_plant_leglim_normalised(&L->pl, i);
    learner_network_input(L->lp, L->x, z);
    /* room for one more rule and its activation */
    if (net_reserve(net, net->n + 1) || ensure_d(&L->acts, &L->acts_cap, net->n + 1)) return L->err = 1;
    learner_decide_rows(L->lp, &L->rng, net->c, net->w, &net->n, z, L->acts, L->st);
    L->down = L->bits = 0;
    for (int j = 0; j < NLEGS; j++) {
        L->down += L->st[j];
        L->bits |= L->st[j] << j;
    }
    HexStepResult step;
    hex_plant_step_turn(&L->pl, L->st, L->v_d, L->turn, &step);
    L->stable = step.stable;
    L->dx = step.dx;
    L->r = reward_eq13(&P->reward, L->stable, L->dx, L->v_d, L->st);
    if (L->lp->reward_per_leg) {
        int stag = 0;
        if (L->lp->stagnant_lift_penalty < 0.0 && L->turn != 0.0) { /* py: GaitLearner._stagnating */
            int we = L->lp->stagnant_lift_window, sum = 0;
            if (we > 0 && L->el_run >= we)
                for (int b = 1; b <= we; b++) sum += L->el_down[(L->el_n - b + FL_EARLY_MAX) % FL_EARLY_MAX];
            stag = learner_stagnating(L->lp, P->converge_legs_fraction, L->v_d, L->turn, L->el_run, sum);
        }
        learner_per_leg_reward(L->lp, &P->reward, &L->rng, L->stable, L->dx, L->v_d, L->turn, L->st, L->x, stag, L->rleg);
        if (L->lp->stagnant_lift_penalty < 0.0 && L->turn != 0.0) { /* py: the end of outcome_reward */
            L->el_down[L->el_n % FL_EARLY_MAX] = L->down;
            L->el_n = (L->el_n + 1) % FL_EARLY_MAX;
            L->el_run = (L->stable && fabs(L->dx - L->v_d) <= P->dx_tolerance) ? L->el_run + 1 : 0;
        }
    }
    if (L->lp->reward_per_leg && L->lp->lookback_penalty < 0.0)
        L->has_lb = L->prev_best >= 0 && learner_lookback(L->lp, &L->rng, L->turn, L->stable, L->dx, L->v_d, L->st, L->x, L->prev_st,
                                                          L->prev_x, L->prev_r, L->lb);
    if (L->lp->reward_per_leg)
        L->tr_due = learner_trace_due(L->lp, L->turn, L->stable, L->dx, L->v_d, L->st, L->x);
    return 0;
}

/* GaitLearner.reinforce with gamma = gamma_factor * sv, then the bookkeeping of train().
 * Returns 1 when this seed's run is over (converged, out of steps or failed). */
static int lane_update(lane_t *L, const fl_params *P, double sv) {
    net_t *net = &L->net;
    if (ensure_d(&L->noise, &L->noise_cap, NLEGS * net->n + 1)) {
        L->err = 1;
        return 1;
    }
    learner_reinforce_rows(L->lp, &L->rng, net->w, net->n, L->acts, L->st, L->r, L->rleg, sv, L->noise);
    /* py: best, the winning rule of this decision (the first of equals; the fall flip, the look-back
     * and the trace remember it) */
    int best = -1;
    if (L->lp->reward_per_leg)
        for (int k = 0; k < net->n; k++)
            if (best < 0 || L->acts[k] > L->acts[best]) best = k;
    if (L->lp->reward_per_leg && L->lp->fall_flip > 0.0 && !L->stable) { /* py: the fall flip, the winning rule */
        if (best >= 0) learner_fall_flip(L->lp, L->turn, L->stable, L->st, L->rleg, L->acts[best], net->w + (long)best * NLEGS);
    }
    if (L->lp->reward_per_leg && L->lp->lookback_penalty < 0.0) {
        /* py: GaitLearner._reinforce_per_leg's look-back: the previous rule, legs it kept down */
        double gamma = L->lp->gamma_fixed > 0.0 ? L->lp->gamma_fixed : L->lp->gamma_factor * sv, clip = L->lp->weight_clip;
        if (L->has_lb && L->prev_best >= 0) {
            double *pw = net->w + (long)L->prev_best * NLEGS;
            for (int j = 0; j < NLEGS; j++)
                if (L->lb[j] != 0.0) {
                    double v = pw[j] + gamma * L->lb[j] * L->prev_a;
                    pw[j] = v > clip ? clip : (v < -clip ? -clip : v);
                }
        }
        L->has_lb = 0;
        if (best >= 0 && L->acts[best] > 0.0) {
            L->prev_best = best;
            L->prev_a = L->acts[best];
            for (int j = 0; j < NLEGS; j++) {
                L->prev_st[j] = L->st[j];
                L->prev_x[j] = L->x[j];
                L->prev_r[j] = L->rleg[j];
            }
        } else {
            L->prev_best = -1;
        }
    }
    if (L->lp->reward_per_leg && L->lp->trace_steps > 0 && L->lp->trace_penalty < 0.0) {
        /* py: GaitLearner._reinforce_per_leg's failure trace, then the decision joins the trace */
        double gamma = L->lp->gamma_fixed > 0.0 ? L->lp->gamma_fixed : L->lp->gamma_factor * sv;
        int depth = L->lp->trace_steps < FL_TRACE_MAX ? L->lp->trace_steps : FL_TRACE_MAX;
        if (L->tr_due)
            for (int back = 1; back <= L->tr_count; back++) {
                int i = (L->tr_head - back + FL_TRACE_MAX) % FL_TRACE_MAX;
                learner_trace_charge(L->lp, gamma, L->v_d, L->turn, back, L->tr_st[i], L->tr_x[i], L->tr_a[i],
                                     net->w + (long)L->tr_rule[i] * NLEGS);
            }
        L->tr_due = 0;
        if (best >= 0 && L->acts[best] > 0.0) {
            int i = L->tr_head;
            L->tr_rule[i] = best;
            L->tr_a[i] = L->acts[best];
            for (int j = 0; j < NLEGS; j++) {
                L->tr_st[i][j] = L->st[j];
                L->tr_x[i][j] = L->x[j];
            }
            L->tr_head = (i + 1) % FL_TRACE_MAX;
            if (L->tr_count < depth) L->tr_count++;
        }
    }
    if (L->rng.exhausted) {
        L->err = 2;
        return 1;
    }
    int n = L->n;
    if (L->out.stance) L->out.stance[n] = L->bits;
    if (L->out.rules) L->out.rules[n] = net->n;
    if (L->out.stable) L->out.stable[n] = L->stable;
    if (L->out.dx) L->out.dx[n] = L->dx;
    if (L->out.reward) L->out.reward[n] = L->r;
    int slot = n % P->window;
    if (n >= P->window) L->wsum -= L->win[slot];
    L->win[slot] = L->down;
    L->wsum += L->down;
    L->n = n + 1;
    L->run = (L->stable && fabs(L->dx - L->v_d) <= P->dx_tolerance) ? L->run + 1 : 0;
    if (L->legs_needed != 0.0) { /* the window must also hold enough legs down */
        if (L->run >= P->window && (double)L->wsum >= L->legs_needed - 1e-9) {
            L->converged = 1;
            return 1;
        }
    } else if (L->run >= P->window) {
        L->converged = 1;
        return 1;
    }
    return L->n >= P->max_steps;
}

static void lane_finish(lane_t *L, const fl_params *P) {
    fl_result *res = L->res;
    res->steps = L->n;
    res->converged = L->converged;
    res->rules = L->net.n;
    res->window_legs_down = L->wsum;
    res->window_len = L->n < P->window ? L->n : P->window;
    res->draws_used = L->rng.pos;
    res->error = L->err;
    if (!L->err && (L->out.centres || L->out.weights)) {
        if (L->net.n > L->out.cap_rules) {
            res->error = 3;
        } else {
            if (L->out.centres) memcpy(L->out.centres, L->net.c, sizeof(double) * NLEGS * (size_t)L->net.n);
            if (L->out.weights) memcpy(L->out.weights, L->net.w, sizeof(double) * NLEGS * (size_t)L->net.n);
        }
    }
}

/*
 * n train() runs, `lanes` of them in lockstep (1..MAX_LANES), run i at speed v_d[i] and turn
 * turn[i] (NULL: all straight).  Seed i's key words are
 * keys[key_off[i] .. key_off[i] + nkey[i]); draws (replay, NULL = the seed's stream) and out
 * (NULL = none) are per seed or NULL.  Results go to res[i]; the return value is the number of
 * seeds that failed (res[i].error != 0).
 */
int fl_train_batch(const fl_params *P, int n, const double *v_d, const double *turn, const uint32_t *keys, const int *key_off,
                   const int *nkey, const double *const *draws, const long *ndraws, fl_result *res,
                   const fl_outputs *out, int lanes) {
    if (P->max_steps < 1 || P->window < 1) return n;
    if (lanes < 1) lanes = 1;
    if (lanes > MAX_LANES) lanes = MAX_LANES;
    lane_t *L = calloc((size_t)lanes, sizeof *L);
    if (!L) return n;
    const RbfLearnerParams *lp = &P->learner;
    int slot_seed[MAX_LANES];
    int next = 0, active = 0, failed = 0;
    for (int l = 0; l < lanes; l++) slot_seed[l] = -1;
    for (;;) {
        /* fill idle lanes */
        for (int l = 0; l < lanes; l++) {
            while (slot_seed[l] < 0 && next < n) {
                int i = next++;
                if (lane_start(&L[l], P, lp, v_d[i], turn ? turn[i] : 0.0, keys + key_off[i], nkey[i], draws ? draws[i] : NULL,
                               ndraws ? ndraws[i] : 0, &res[i], out ? &out[i] : NULL)) {
                    lane_finish(&L[l], P);
                    failed++;
                    continue;
                }
                slot_seed[l] = i;
                active++;
            }
        }
        if (!active) break;
        SvGram g[MAX_LANES];
        int idx[MAX_LANES], k = 0;
        for (int l = 0; l < lanes; l++) {
            if (slot_seed[l] < 0) continue;
            if (lane_decide(&L[l], P)) {
                lane_finish(&L[l], P);
                failed++;
                slot_seed[l] = -1;
                active--;
                continue;
            }
            if (learner_needs_sv(lp)) sv_gram(g[k], L[l].net.w, L[l].net.n);
            idx[k++] = l;
        }
        double sv[MAX_LANES];
        if (learner_needs_sv(lp)) sv_largest_many(g, k, sv);
        else
            for (int j = 0; j < k; j++) sv[j] = 0.0;
        for (int j = 0; j < k; j++) {
            int l = idx[j];
            if (lane_update(&L[l], P, sv[j])) {
                lane_finish(&L[l], P);
                if (L[l].err) failed++;
                slot_seed[l] = -1;
                active--;
            }
        }
    }
    for (int l = 0; l < lanes; l++) lane_free(&L[l]);
    free(L);
    return failed;
}
