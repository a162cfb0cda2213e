/*
 * hexgait fast path: the whole training loop of gait_controller.training.train(), many seeds per
 * call, in C, bit for bit: paper mode and the improved mode's LearnerParams fields
 * (gait_controller/fastpath.py lists the fields it knows; any other must keep its default).
 *
 * The model is the C core the native FMUs are built from, compiled into this file (#include of
 * the .c files of native/: one translation unit so that the core's small functions inline into the loops):
 *
 *   native/pyrandom.c       random.Random(seed): CPython's MT19937, random(), uniform(), gauss()
 *   native/hexapod_plant.c  plant_models.hexapod.HexapodPlant.step
 *   native/gait_reward.c    gait_controller.reward.reward (Eq. 13)
 *   native/rbf_learner.c    GaitLearner.decide / outcome_reward / reinforce
 *
 * This file adds only the batch glue: seeds in lanes, train()'s loop and stopping rule, replayed
 * draws and result arrays for fastpath.py, and the largest singular value of several lanes at
 * once (gait_controller.network.largest_singular_value, cyclic Jacobi on W^T W): fl_train_batch
 * runs up to MAX_LANES seeds in lockstep and does their Jacobi rotations side by side in vectors
 * (one instruction, the same IEEE operation for every lane), whose long dependency chains
 * (divide, square root) otherwise leave the processor idle.  Normal draws are buffered
 * (pyrandom.h's buffered mode), which changes no value and no order.
 *
 * Build flags (gait_controller/fastpath.py): -O3 -ffp-contract=off -DFMU_LIBM_LINKED, never
 * -ffast-math: a fused multiply-add or a reassociated sum would change the last bits and, after
 * a few thousand steps, the decisions.
 */
#include <math.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>
#if defined(__SSE2__)
#include <emmintrin.h>
#endif

/* The core, compiled into this one translation unit (so that its small functions inline into
 * the loops below); the native FMUs compile the very same files. */
#include "fmu_libm.h"
#include "pyrandom.c"
#include "hexapod_plant.c"
#include "gait_reward.c"
#include "rbf_learner.c"

#define NLEGS 6
#define MAX_LANES 8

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

/* ---- Python's max on two floats ------------------------------------------------------- */

static inline double py_max(double cur, double v) { return (v > cur) ? v : cur; }

/* ---- parameters and results (mirrored by ctypes structures in fastpath.py) ---------------- */

typedef struct {
    double activation_floor;
    double new_rule_below;
    double centre_noise_sd;
    double weight_noise_sd;
    double gamma_factor;
    double weight_clip;
    int initial_rules;
    int noise_on_inactive_rules;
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
    /* beyond the paper (gait_controller.learner.LearnerParams; defaults = paper behaviour) */
    int reward_per_leg;            /* reward = "per_leg": GaitLearner.outcome_reward, six values */
    double stance_bonus;
    double fall_blame_down;
    double limiter_penalty;
    double gamma_fixed;            /* > 0: fixed step in the per-leg update */
    int new_rule_kind;             /* new_rule_weights: 0 "zero", 1 "stance", 2 "nearest", 3 "leg_level" */
    double new_rule_weight;
    double converge_legs_fraction; /* > 0: train()'s stricter stopping rule */
    double fall_blame_share;       /* per_leg, < 1: random share of the lifted legs blamed */
    double short_step_penalty;     /* per_leg, < 0: reward of a short step no leg's travel limited */
    int winner_take_all;           /* only the most active rule decides and learns */
    int quantise_input;            /* the rules see whole steps of travel at input_speed */
    double input_speed;            /* LearnerParams.for_speed(v_d) sets it to v_d */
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

/* ---- largest singular value: network.largest_singular_value, same order of operations ----- */

/* The largest singular values of up to MAX_LANES seeds at once.  The Gram matrix of each is made
 * exactly as network.largest_singular_value makes it; the Jacobi sweeps then run on all of them
 * side by side, entry (p, q) of every lane in one vector (GCC/Clang vector extension), so that one
 * instruction does the same IEEE operation for several lanes.  Each lane's numbers are computed
 * exactly as alone: a lane that must not rotate (converged, or a[p][q] == 0 where Python says
 * `continue`) keeps its bits through a bitwise select, never through arithmetic.  Two widths: 8
 * lanes, and 2 for the tail of a batch when few seeds are left. */
typedef double mat6[NLEGS][NLEGS];

static void gram(mat6 g, const double *rows, int n) {
    for (int p = 0; p < NLEGS; p++)
        for (int q = 0; q < NLEGS; q++) g[p][q] = 0.0;
    for (int i = 0; i < n; i++) {
        const double *r = rows + (size_t)i * NLEGS;
        for (int p = 0; p < NLEGS; p++) {
            double rp = r[p];
            if (rp != 0.0) {
                for (int q = p; q < NLEGS; q++) g[p][q] += rp * r[q];
            }
        }
    }
    for (int p = 0; p < NLEGS; p++)
        for (int q = 0; q < p; q++) g[p][q] = g[q][p];
}

#define DEFINE_JACOBI(W)                                                                           \
    typedef double vd##W __attribute__((vector_size(8 * W)));                                      \
    typedef long long vm##W __attribute__((vector_size(8 * W)));                                   \
                                                                                                   \
    /* square roots lane by lane: sqrtpd is the same correctly rounded operation as sqrt() */     \
    static inline vd##W vsqrt##W(vd##W x) {                                                        \
        VSQRT_BODY(W)                                                                              \
    }                                                                                              \
                                                                                                   \
    static inline vd##W vselect##W(vm##W mask, vd##W yes, vd##W no) {                              \
        return (vd##W)(((vm##W)yes & mask) | ((vm##W)no & ~mask));                                 \
    }                                                                                              \
                                                                                                   \
    /* _jacobi_eigenvalues for g[0..k-1] (k <= W); out[l] = sqrt(max eigenvalue of g[l]) */        \
    static void jacobi##W(mat6 *g, int k, double *out) {                                           \
        vd##W a[NLEGS][NLEGS];                                                                     \
        const vm##W SIGN = (vm##W){0} + (long long)0x8000000000000000ULL; /* sign bit */          \
        const vm##W ONE = (vm##W){0} + 0x3ff0000000000000LL;              /* bits of 1.0 */       \
        int on[W];                                                                                 \
        for (int l = 0; l < W; l++) on[l] = l < k;                                                 \
        for (int p = 0; p < NLEGS; p++)                                                            \
            for (int q = 0; q < NLEGS; q++)                                                        \
                for (int l = 0; l < W; l++) /* idle lanes: harmless numbers, masked off */        \
                    a[p][q][l] = l < k ? g[l][p][q] : (p == q ? 1.0 : 0.0);                        \
        for (int sweep = 0; sweep < 50; sweep++) {                                                 \
            vd##W off = {0}, scale = {0};                                                          \
            for (int p = 0; p < NLEGS; p++)                                                        \
                for (int q = p + 1; q < NLEGS; q++) off += a[p][q] * a[p][q];                      \
            for (int p = 0; p < NLEGS; p++) scale += a[p][p] * a[p][p];                            \
            int any = 0;                                                                           \
            vm##W onm;                                                                             \
            for (int l = 0; l < W; l++) {                                                          \
                if (on[l] && (off[l] <= 1e-30 * scale[l] || off[l] == 0.0)) on[l] = 0;             \
                any |= on[l];                                                                      \
                onm[l] = on[l] ? -1LL : 0LL;                                                       \
            }                                                                                      \
            if (!any) break;                                                                       \
            for (int p = 0; p < NLEGS - 1; p++) {                                                  \
                for (int q = p + 1; q < NLEGS; q++) {                                              \
                    vm##W act = (a[p][q] != 0.0) & onm;                                            \
                    int any_act = 0;                                                               \
                    for (int l = 0; l < W; l++) any_act |= act[l] != 0;                            \
                    if (!any_act) continue;                                                        \
                    vd##W apq = a[p][q];                                                           \
                    vd##W theta = (a[q][q] - a[p][p]) / (2.0 * apq);                               \
                    vd##W sign_one = (vd##W)(((vm##W)theta & SIGN) | ONE); /* copysign(1, th) */   \
                    vd##W abs_theta = (vd##W)((vm##W)theta & ~SIGN);       /* fabs(theta) */       \
                    vd##W t = sign_one / (abs_theta + vsqrt##W(theta * theta + 1.0));              \
                    vd##W c = 1.0 / vsqrt##W(t * t + 1.0);                                         \
                    vd##W s = t * c;                                                               \
                    for (int kk = 0; kk < NLEGS; kk++) {                                           \
                        vd##W akp = a[kk][p], akq = a[kk][q];                                      \
                        a[kk][p] = vselect##W(act, c * akp - s * akq, akp);                        \
                        a[kk][q] = vselect##W(act, s * akp + c * akq, akq);                        \
                    }                                                                              \
                    for (int kk = 0; kk < NLEGS; kk++) {                                           \
                        vd##W apk = a[p][kk], aqk = a[q][kk];                                      \
                        a[p][kk] = vselect##W(act, c * apk - s * aqk, apk);                        \
                        a[q][kk] = vselect##W(act, s * apk + c * aqk, aqk);                        \
                    }                                                                              \
                }                                                                                  \
            }                                                                                      \
        }                                                                                          \
        for (int l = 0; l < k; l++) {                                                              \
            double m = a[0][0][l];                                                                 \
            for (int i = 1; i < NLEGS; i++) m = py_max(m, a[i][i][l]);                             \
            out[l] = sqrt(m);                                                                      \
        }                                                                                          \
    }

#if defined(__SSE2__)
#define VSQRT_BODY(W)                                          \
    union {                                                    \
        vd##W v;                                               \
        __m128d h[W / 2];                                      \
    } u;                                                       \
    u.v = x;                                                   \
    for (int i = 0; i < W / 2; i++) u.h[i] = _mm_sqrt_pd(u.h[i]); \
    return u.v;
#else
#define VSQRT_BODY(W)                              \
    for (int i = 0; i < W; i++) x[i] = sqrt(x[i]); \
    return x;
#endif

DEFINE_JACOBI(2)
DEFINE_JACOBI(8)

static void largest_sv_many(mat6 *g, int k, double *out) {
    if (k <= 2) jacobi2(g, k, out);
    else jacobi8(g, k, out);
}

/* Test hook for the singular value alone. */
double fl_largest_sv(const double *rows, int n) {
    mat6 g;
    double out;
    gram(g, rows, n);
    largest_sv_many(&g, 1, &out);
    return out;
}

/* ---- training: one lane = one seed's train() ---------------------------------------------- */

typedef struct {
    int *stance, *rules, *stable;
    double *dx, *reward;
    double *centres, *weights;
    int cap_rules;
} fl_outputs;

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
    int n, run, wsum, converged, err;
    int st[NLEGS], down, bits, stable;
    double dx, r;
    double x[NLEGS];      /* the input of the pending decision */
    double rleg[NLEGS];   /* per-leg reward (reward_per_leg) */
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
static int lane_start(lane_t *L, const fl_params *P, const RbfLearnerParams *lp, double v_d, const uint32_t *key, int nkey,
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
    L->legs_needed = 0.0;
    if (P->converge_legs_fraction != 0.0) { /* metrics.legs_down_bound */
        double k = floor(1.0 / v_d + 1e-9);
        L->legs_needed = P->converge_legs_fraction * (6.0 * k / (k + 1.0)) * (double)P->window;
    }
    L->n = L->run = L->wsum = L->converged = L->err = 0;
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
    if (net_reserve(&L->net, P->initial_rules)) return L->err = 1;
    L->net.n = learner_initial_rows(lp, &L->rng, L->net.c, L->net.w, P->initial_rules);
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
    hex_plant_step(&L->pl, L->st, L->v_d, &step);
    L->stable = step.stable;
    L->dx = step.dx;
    L->r = reward_eq13(&P->reward, L->stable, L->dx, L->v_d, L->st);
    if (L->lp->reward_per_leg)
        learner_per_leg_reward(L->lp, &P->reward, &L->rng, L->stable, L->dx, L->v_d, L->st, L->x, L->rleg);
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

/* The learner's part of fl_params, as native/rbf_learner.h takes it. */
static void fl_learner_params(const fl_params *P, RbfLearnerParams *lp) {
    memset(lp, 0, sizeof *lp);
    lp->activation_floor = P->activation_floor;
    lp->new_rule_below = P->new_rule_below;
    lp->centre_noise_sd = P->centre_noise_sd;
    lp->weight_noise_sd = P->weight_noise_sd;
    lp->gamma_factor = P->gamma_factor;
    lp->weight_clip = P->weight_clip;
    lp->initial_rules = P->initial_rules;
    lp->noise_on_inactive_rules = P->noise_on_inactive_rules;
    lp->reward_per_leg = P->reward_per_leg;
    lp->stance_bonus = P->stance_bonus;
    lp->fall_blame_down = P->fall_blame_down;
    lp->limiter_penalty = P->limiter_penalty;
    lp->gamma_fixed = P->gamma_fixed;
    lp->new_rule_kind = P->new_rule_kind;
    lp->new_rule_weight = P->new_rule_weight;
    lp->fall_blame_share = P->fall_blame_share;
    lp->short_step_penalty = P->short_step_penalty;
    lp->winner_take_all = P->winner_take_all;
    lp->quantise_input = P->quantise_input;
    lp->input_speed = P->input_speed;
}

/*
 * n train() runs, `lanes` of them in lockstep (1..MAX_LANES).  Seed i's key words are
 * keys[key_off[i] .. key_off[i] + nkey[i]); draws (replay, NULL = the seed's stream) and out
 * (NULL = none) are per seed or NULL.  Results go to res[i]; the return value is the number of
 * seeds that failed (res[i].error != 0).
 */
int fl_train_batch(const fl_params *P, int n, const double *v_d, const uint32_t *keys, const int *key_off,
                   const int *nkey, const double *const *draws, const long *ndraws, fl_result *res,
                   const fl_outputs *out, int lanes) {
    if (P->max_steps < 1 || P->window < 1) return n;
    if (lanes < 1) lanes = 1;
    if (lanes > MAX_LANES) lanes = MAX_LANES;
    lane_t *L = calloc((size_t)lanes, sizeof *L);
    if (!L) return n;
    RbfLearnerParams lp;
    fl_learner_params(P, &lp);
    int slot_seed[MAX_LANES];
    int next = 0, active = 0, failed = 0;
    for (int l = 0; l < lanes; l++) slot_seed[l] = -1;
    for (;;) {
        /* fill idle lanes */
        for (int l = 0; l < lanes; l++) {
            while (slot_seed[l] < 0 && next < n) {
                int i = next++;
                if (lane_start(&L[l], P, &lp, v_d[i], keys + key_off[i], nkey[i], draws ? draws[i] : NULL,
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
        mat6 g[MAX_LANES];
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
            if (learner_needs_sv(&lp)) gram(g[k], L[l].net.w, L[l].net.n);
            idx[k++] = l;
        }
        double sv[MAX_LANES];
        if (learner_needs_sv(&lp)) largest_sv_many(g, k, sv);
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
