/* See rbf_learner.h.  "py:" comments quote the Python each block repeats. */
#include "rbf_learner.h"

#include <math.h>
#include <string.h>

#include "fmu_libm.h"

#define NL RBF_NUM_LEGS

/* Python's min() of two floats keeps the first of equal values (-0.0 vs 0.0). */
static double learner_py_min(double cur, double v) { return (v < cur) ? v : cur; }

static double raw_activation(const double *c, const double *x) {
    /* py: 1.0 - (abs(x0 - c[0]) + ... + abs(x5 - c[5])) / 6.0, summed left to right */
    double s = fabs(x[0] - c[0]);
    s = s + fabs(x[1] - c[1]);
    s = s + fabs(x[2] - c[2]);
    s = s + fabs(x[3] - c[3]);
    s = s + fabs(x[4] - c[4]);
    s = s + fabs(x[5] - c[5]);
    return 1.0 - s / 6.0;
}

/* ---- the learner on the caller's rows ---------------------------------------------------------- */

void learner_strides(double v_d, double turn, double s[NL]) {
    int j;
    if (turn == 0.0) {
        for (j = 0; j < NL; j++) s[j] = v_d;
    } else { /* py: v_d * (1.0 - turn) left (legs 1-3), v_d * (1.0 + turn) right (legs 4-6) */
        double left = v_d * (1.0 - turn), right = v_d * (1.0 + turn);
        for (j = 0; j < NL; j++) s[j] = j < 3 ? left : right;
    }
}

int learner_initial_rows(const RbfLearnerParams *p, PyRandom *rng, double *c, double *w, int max) {
    int i, j;
    for (i = 0; i < p->initial_rules && i < max; i++) {
        for (j = 0; j < NL; j++) c[i * NL + j] = pyrandom_uniform(rng, 0.0, 1.0);
        for (j = 0; j < NL; j++) w[i * NL + j] = pyrandom_uniform(rng, -p->weight_clip, p->weight_clip);
    }
    return i;
}

void learner_network_input(const RbfLearnerParams *p, const double x[NL], double z[NL]) {
    int i;
    if (!p->quantise_input) {
        for (i = 0; i < NL; i++) z[i] = x[i];
        return;
    }
    if (p->input_turn == 0.0) { /* py: min(floor(x / v + 1e-9), k) / k with k = floor(1 / v + 1e-9) */
        double v = p->input_speed;
        double k = floor(1.0 / v + 1e-9);
        for (i = 0; i < NL; i++) {
            double f = floor(x[i] / v + 1e-9);
            z[i] = (k < f ? k : f) / k;
        }
    } else { /* py: the same in each side's stride s (stride_per_leg); k at least 1; s == 0: 1 */
        double s_side[NL];
        learner_strides(p->input_speed, p->input_turn, s_side);
        for (i = 0; i < NL; i++) {
            double s = s_side[i], k, f;
            if (s == 0.0) {
                z[i] = 1.0;
                continue;
            }
            k = floor(1.0 / s + 1e-9);
            if (k < 1.0) k = 1.0;
            f = floor(x[i] / s + 1e-9);
            z[i] = (k < f ? k : f) / k;
        }
    }
}

int learner_rows_need_rule(const RbfLearnerParams *p, const double *c, int n, const double z[NL]) {
    int i;
    for (i = 0; i < n; i++)
        if (!(raw_activation(c + (long)i * NL, z) < p->new_rule_below)) return 0;
    return 1;
}

/* py: GaitLearner._new_rule_row(z, best), from the network before the rule is added. */
static void new_rule_row(const RbfLearnerParams *p, const double *c, const double *w, int n, int best, const double z[NL],
                         double row[NL]) {
    int j, r;
    if (p->new_rule_kind == 3) {
        /* GaitLearner._leg_level_row(z): per leg, the mean of w[j] over the rules with
         * |c[j] - z[j]| < 1e-9, summed left to right from 0.0 in rule order, divided by the count;
         * new_rule_weight where no rule matches. */
        for (j = 0; j < NL; j++) {
            double total = 0.0;
            int cnt = 0;
            for (r = 0; r < n; r++) {
                if (fabs(c[(long)r * NL + j] - z[j]) < 1e-9) {
                    total += w[(long)r * NL + j];
                    cnt++;
                }
            }
            row[j] = cnt ? total / (double)cnt : p->new_rule_weight;
        }
        return;
    }
    for (j = 0; j < NL; j++) {
        if (p->new_rule_kind == 0) row[j] = 0.0;
        else if (p->new_rule_kind == 1 || n == 0) row[j] = p->new_rule_weight;
        else row[j] = w[(long)best * NL + j];
    }
}

void learner_decide_rows(const RbfLearnerParams *p, PyRandom *rng, double *c, double *w, int *n_rules, const double z[NL],
                         double *acts, int stance[NL]) {
    double sums[NL] = {0.0, 0.0, 0.0, 0.0, 0.0, 0.0};
    double mx = 0.0, floor_ = p->activation_floor;
    int n = *n_rules, best = 0, r, j, wta = p->winner_take_all;
    /* py: raw activations; max(range(n), key=raw.__getitem__): the first rule of highest activation */
    for (r = 0; r < n; r++) {
        acts[r] = raw_activation(c + (long)r * NL, z);
        if (r == 0 || acts[r] > mx) {
            mx = acts[r];
            best = r;
        }
    }
    if (n == 0 || mx < p->new_rule_below) {
        /* py: add a rule at z + N(0, centre_noise_sd) with the weights of _new_rule_row */
        double row[NL], *cn = c + (long)n * NL, *wn = w + (long)n * NL;
        new_rule_row(p, c, w, n, best, z, row);
        if (p->centre_noise_sd > 0.0 || !p->quantise_input) {
            for (j = 0; j < NL; j++) cn[j] = z[j] + pyrandom_gauss(rng, 0.0, p->centre_noise_sd);
        } else { /* quantised input without centre noise: the rule sits on the input, no draw */
            for (j = 0; j < NL; j++) cn[j] = z[j];
        }
        for (j = 0; j < NL; j++) wn[j] = row[j];
        acts[n] = raw_activation(cn, z);
        n++;
        *n_rules = n;
    }
    if (wta) { /* py: the first rule of highest raw activation, unfloored; others 0 */
        int b = 0;
        for (r = 1; r < n; r++)
            if (acts[r] > acts[b]) b = r;
        for (r = 0; r < n; r++)
            if (r != b) acts[r] = 0.0;
    }
    for (r = 0; r < n; r++) {
        double a = wta ? acts[r] : (acts[r] > floor_ ? acts[r] : 0.0);
        acts[r] = a;
        if (a != 0.0) {
            const double *wr = w + (long)r * NL;
            for (j = 0; j < NL; j++) sums[j] += wr[j] * a;
        }
    }
    for (j = 0; j < NL; j++) stance[j] = sums[j] > 0.0;
}

/* py: GaitLearner._share: each given leg with probability q (uniform(0, 1) < q, in leg order), at
 * least one (then idx[min(int(uniform(0, len)), len - 1)]); fewer than two legs or q >= 1: all. */
static void share(PyRandom *rng, int legs[NL], double q) {
    int idx[NL], keep[NL] = {0, 0, 0, 0, 0, 0}, n = 0, any = 0, j, t;
    for (j = 0; j < NL; j++)
        if (legs[j]) idx[n++] = j;
    if (q >= 1.0 || n <= 1) return;
    for (t = 0; t < n; t++)
        if (pyrandom_uniform(rng, 0.0, 1.0) < q) {
            keep[idx[t]] = 1;
            any = 1;
        }
    if (!any) {
        double u = pyrandom_uniform(rng, 0.0, (double)n);
        long long m = (long long)u; /* int() truncates toward zero; u >= 0 */
        if (m > n - 1) m = n - 1;
        keep[idx[m]] = 1;
    }
    for (j = 0; j < NL; j++) legs[j] = keep[j];
}

/* py: GaitLearner._draw_one: of the given legs, one, idx[min(int(uniform(0, n)), n - 1)] (a draw only
 * when there are two or more; else the legs are left as they are) */
static void draw_one(PyRandom *rng, int legs[NL]) {
    int idx[NL], n = 0, j;
    for (j = 0; j < NL; j++)
        if (legs[j]) idx[n++] = j;
    if (n >= 2) {
        double u = pyrandom_uniform(rng, 0.0, (double)n);
        long long k = (long long)u;
        if (k > n - 1) k = n - 1;
        for (j = 0; j < NL; j++) legs[j] = j == idx[k];
    }
}

/* py: GaitLearner._pick_one_lifted (forced_blame_pick 1 "sync", 2 "one", 3 "front"): of the given
 * legs, one becomes the only leg given: drawn (idx[min(int(uniform(0, n)), n - 1)], only when n >= 2)
 * among those with a partner among them on their own side at the same travel (to 1e-9) ("sync" and
 * "front", when there are such legs), else among all of them; "front" keeps of these only the
 * front-most leg of each side (legs 1, 2, 3; 6, 5, 4) before the draw. */
static void pick_one_lifted(PyRandom *rng, int kind, int legs[NL], const double x[NL]) {
    int idx[NL], n = 0, j, m;
    if (kind == 1 || kind == 3)
        for (j = 0; j < NL; j++) {
            int in_step = 0;
            if (!legs[j]) continue;
            for (m = (j < 3 ? 0 : 3); m < (j < 3 ? 3 : 6); m++)
                if (m != j && legs[m] && fabs(x[m] - x[j]) <= 1e-9) in_step = 1;
            if (in_step) idx[n++] = j;
        }
    if (n > 0) /* the legs in step, else all the given legs */
        for (j = 0; j < NL; j++) legs[j] = 0;
    for (j = 0; j < n; j++) legs[idx[j]] = 1;
    if (kind == 3) { /* per side only the front-most: 0 then 1 then 2 (left), 5 then 4 then 3 (right) */
        for (j = 0; j < 3; j++)
            if (legs[j]) { for (m = j + 1; m < 3; m++) legs[m] = 0; break; }
        for (j = 5; j >= 3; j--)
            if (legs[j]) { for (m = j - 1; m >= 3; m--) legs[m] = 0; break; }
    }
    draw_one(rng, legs);
}

void learner_per_leg_reward(const RbfLearnerParams *p, const RewardTerms *t, PyRandom *rng, int stable, double dx,
                            double v_d, double turn, const int st[NL], const double x[NL], int stagnating, double out[NL]) {
    double main = reward_main_term(t, stable, dx, v_d, st);
    const double tol = 1e-9;
    double need[NL], done[NL]; /* py: stride_per_leg(v_d, turn), stride_per_leg(dx, turn) */
    int j;
    learner_strides(v_d, turn, need);
    learner_strides(dx, turn, done);
    if (!stable) {
        int could[NL], any = 0;
        for (j = 0; j < NL; j++) {
            could[j] = !st[j] && x[j] >= need[j] - tol;
            any |= could[j];
        }
        if (!any) {
            for (j = 0; j < NL; j++) could[j] = !st[j];
            if (turn != 0.0 && p->forced_blame_pick != 0) pick_one_lifted(rng, p->forced_blame_pick, could, x);
            else share(rng, could, p->fall_blame_share);
        }
        for (j = 0; j < NL; j++) out[j] = could[j] ? main : (st[j] ? main * p->fall_blame_down : 0.0);
    } else {
        int limited = 0;
        if (dx < v_d - tol)
            for (j = 0; j < NL; j++) limited |= st[j] && x[j] <= done[j] + tol;
        if (limited) {
            for (j = 0; j < NL; j++) out[j] = (st[j] && x[j] <= done[j] + tol) ? p->limiter_penalty : 0.0;
        } else if (dx < v_d - tol && p->short_step_penalty < 0.0) {
            double v = learner_py_min(main, p->short_step_penalty);
            for (j = 0; j < NL; j++) out[j] = v;
        } else if (turn != 0.0 && p->early_lift_penalty < 0.0 && !(dx < v_d - tol)) {
            /* py: a full step: a leg lifted with travel for the step gets early_lift_penalty */
            for (j = 0; j < NL; j++) out[j] = (!st[j] && x[j] >= need[j] - tol) ? p->early_lift_penalty : main;
        } else {
            for (j = 0; j < NL; j++) out[j] = main;
        }
    }
    { /* py: turn_stance_bonus at a turn where set, else stance_bonus */
        double bonus = (turn != 0.0 && p->turn_stance_bonus > 0.0) ? p->turn_stance_bonus : p->stance_bonus;
        for (j = 0; j < NL; j++)
            if (x[j] >= need[j] - tol) out[j] += st[j] ? bonus : -bonus;
    }
    if (stagnating && p->stagnant_lift_penalty < 0.0 && turn != 0.0 && stable && !(dx < v_d - tol))
        for (j = 0; j < NL; j++) /* py: a good step's leg lifted with travel for it */
            if (!st[j] && x[j] >= need[j] - tol) out[j] = p->stagnant_lift_penalty;
}

/* py: GaitLearner._spent_together: the legs that ran out of travel together in a failed step (a
 * fall no lifted leg with travel could have prevented: the lifted legs without travel; a short step:
 * the legs down whose travel set it), else none.  The look-back's and the "forced" trace's condition. */
static int spent_together(double turn, int stable, double dx, double v_d, const int st[NL], const double x[NL],
                          int spent[NL]) {
    const double tol = 1e-9;
    double need[NL], done[NL];
    int j, any = 0;
    learner_strides(v_d, turn, need);
    learner_strides(dx, turn, done);
    if (!stable) {
        int helped = 0; /* some lifted leg could have helped: its own fault */
        for (j = 0; j < NL; j++) {
            spent[j] = !st[j] && x[j] < need[j] - tol;
            helped |= !st[j] && !spent[j];
        }
        if (helped)
            for (j = 0; j < NL; j++) spent[j] = 0;
    } else if (dx < v_d - tol) {
        for (j = 0; j < NL; j++) spent[j] = st[j] && x[j] <= done[j] + tol;
    } else {
        for (j = 0; j < NL; j++) spent[j] = 0;
    }
    for (j = 0; j < NL; j++) any |= spent[j];
    return any;
}

int learner_lookback(const RbfLearnerParams *p, PyRandom *rng, double turn, int stable, double dx, double v_d, const int st[NL],
                     const double x[NL], const int pst[NL], const double px[NL], const double pr[NL], double lb[NL]) {
    const double tol = 1e-9;
    double need[NL];
    int spent[NL], j, any = 0;
    for (j = 0; j < NL; j++) lb[j] = 0.0;
    if (!(p->lookback_penalty < 0.0) || turn == 0.0) return 0;
    learner_strides(v_d, turn, need);
    spent_together(turn, stable, dx, v_d, st, x, spent);
    /* py: lookback_pick "one" / "sync": one of the legs it would charge, idx[min(int(uniform(0, n)), n - 1)]
     * (a draw only when there are two or more); "sync" draws among those in step with another of
     * them on their own side (the same whole steps of travel), when there are such legs. */
    if (p->lookback_pick != 0) {
        int cand[NL];
        for (j = 0; j < NL; j++) cand[j] = spent[j] && pst[j] && need[j] - tol <= px[j] && px[j] < 1.0 - tol;
        if (p->lookback_pick == 2) { /* "sync": only legs in step with another of them on their side, if any */
            int synced[NL], anys = 0, m;
            for (j = 0; j < NL; j++) {
                synced[j] = 0;
                if (!cand[j]) continue;
                for (m = (j < 3 ? 0 : 3); m < (j < 3 ? 3 : 6); m++) /* a side of stride 0 has no whole steps */
                    if (m != j && cand[m] && need[j] > 0.0 && floor(px[m] / need[m] + 1e-9) == floor(px[j] / need[j] + 1e-9))
                        synced[j] = 1;
                anys |= synced[j];
            }
            if (anys)
                for (j = 0; j < NL; j++) cand[j] = synced[j];
        }
        draw_one(rng, cand);
        for (j = 0; j < NL; j++) spent[j] = cand[j];
    }
    for (j = 0; j < NL; j++)
        if (spent[j] && pst[j] && need[j] - tol <= px[j] && px[j] < 1.0 - tol) {
            lb[j] = p->lookback_penalty - pr[j];
            any |= lb[j] != 0.0;
        }
    return any;
}

double learner_turning_bound(double v_d, double turn) {
    double total = 0.0;
    int i;
    for (i = 0; i < 2; i++) { /* py: for s in (v_d (1 - turn), v_d (1 + turn)), summed left to right */
        double s = i == 0 ? v_d * (1.0 - turn) : v_d * (1.0 + turn), k;
        if (s <= 0.0) {
            total += 3.0;
            continue;
        }
        k = floor(1.0 / s + 1e-9);
        total += 3.0 * k / (k + 1.0);
    }
    return total;
}

int learner_stagnating(const RbfLearnerParams *p, double share, double v_d, double turn, int good_run, int down_sum) {
    int w = p->stagnant_lift_window;
    if (!(p->stagnant_lift_penalty < 0.0) || turn == 0.0 || w <= 0 || good_run < w) return 0;
    return (double)down_sum < share * learner_turning_bound(v_d, turn) * (double)w - 1e-9;
}

int learner_trace_due(const RbfLearnerParams *p, double turn, int stable, double dx, double v_d, const int st[NL],
                      const double x[NL]) {
    const double tol = 1e-9;
    int spent[NL];
    if (!(p->trace_penalty < 0.0) || p->trace_steps <= 0 || turn == 0.0) return 0;
    if (p->trace_on == 0) return !stable || dx < v_d - tol;
    if (p->trace_on == 1) return !stable;
    /* "forced": legs ran out of travel together (the look-back's condition) */
    return spent_together(turn, stable, dx, v_d, st, x, spent);
}

void learner_trace_charge(const RbfLearnerParams *p, double gamma, double v_d, double turn, int back,
                          const int pst[NL], const double px[NL], double a, double *w) {
    const double tol = 1e-9, clip = p->weight_clip;
    double need[NL], f = p->trace_penalty;
    int j, t;
    learner_strides(v_d, turn, need);
    for (t = 1; t < back; t++) f = f * p->trace_decay; /* py: pen * decay * decay ..., left to right */
    for (j = 0; j < NL; j++)
        if (pst[j] && need[j] - tol <= px[j] && px[j] < 1.0 - tol) {
            double fj = f, v;
            if (p->trace_spread) { /* py: spread over the leg's k - 1 mid-stance decisions */
                double k = floor(1.0 / need[j] + 1e-9);
                if (k > 2.0) fj = f / (k - 1.0);
            }
            v = w[j] + gamma * fj * a;
            w[j] = v > clip ? clip : (v < -clip ? -clip : v);
        }
}

void learner_fall_flip(const RbfLearnerParams *p, double turn, int stable, const int st[NL], const double r[NL], double a,
                       double *w) {
    int j;
    if (!(p->fall_flip > 0.0) || turn == 0.0 || stable || !(a > 0.0)) return;
    for (j = 0; j < NL; j++) /* py: a blamed leg (credit < 0) whose weight still gives its stroke */
        if (r[j] < 0.0 && (st[j] ? w[j] > 0.0 : !(w[j] > 0.0))) w[j] = st[j] ? -p->fall_flip : p->fall_flip;
}

int learner_needs_sv(const RbfLearnerParams *p) { return !(p->reward_per_leg && p->gamma_fixed > 0.0); }

void learner_reinforce_rows(const RbfLearnerParams *p, PyRandom *rng, double *w, int n, const double *acts,
                            const int stance[NL], double r, const double *rleg, double sv, double *noise) {
    double gamma = p->gamma_factor * sv, clip = p->weight_clip, sd = p->weight_noise_sd, g[NL], own[NL];
    /* the per-leg update draws no noise when sd is 0 (py: GaitLearner._reinforce_per_leg) */
    int per_leg = p->reward_per_leg, draws = !per_leg || sd > 0.0, k, j, used = 0;
    if (noise && draws) { /* all the draws first, in the loop's order (rule by rule, leg by leg) */
        int need = 0;
        for (k = 0; k < n; k++)
            if (!(acts[k] == 0.0 && !p->noise_on_inactive_rules)) need += NL;
        pyrandom_gauss_fill(rng, noise, need, 0.0, sd);
    }
    if (per_leg) {
        if (p->gamma_fixed > 0.0) gamma = p->gamma_fixed;
        for (j = 0; j < NL; j++) g[j] = gamma * (stance[j] ? rleg[j] : -rleg[j]);
    }
    for (k = 0; k < n; k++) {
        double a = acts[k], step = gamma * r * a, *wk = w + (long)k * NL; /* py: (gamma * r) * a */
        const double *z = own;
        if (a == 0.0 && !p->noise_on_inactive_rules) continue;
        if (draws) {
            if (noise) {
                z = noise + used;
                used += NL;
            } else {
                pyrandom_gauss_fill(rng, own, NL, 0.0, sd);
            }
        }
        if (!per_leg) {
            /* py: v = w[j] + step * (1 or -1) + normal(sd), clipped to [-clip, clip] */
            for (j = 0; j < NL; j++) {
                double v = wk[j] + step * (stance[j] ? 1.0 : -1.0) + z[j];
                wk[j] = v > clip ? clip : (v < -clip ? -clip : v);
            }
        } else {
            /* py: v = w[j] + g[j] * a (+ normal(sd)), clipped */
            for (j = 0; j < NL; j++) {
                double v = wk[j] + g[j] * a + (draws ? z[j] : 0.0);
                wk[j] = v > clip ? clip : (v < -clip ? -clip : v);
            }
        }
    }
}

/* ---- the native GaitController's learner: the rows in fixed arrays ----------------------------- */

void learner_init(RbfLearner *l, const RbfLearnerParams *params, long long seed) {
    memset(l, 0, sizeof *l);
    l->params = *params;
    pyrandom_seed(&l->rng, seed);
    l->rule_count = learner_initial_rows(params, &l->rng, &l->centres[0][0], &l->weights[0][0], LEARNER_MAX_RULES);
}

int learner_would_outgrow(const RbfLearner *l, const double x[NL]) {
    double z[NL];
    if (l->rule_count < LEARNER_MAX_RULES) return 0;
    learner_network_input(&l->params, x, z);
    return learner_rows_need_rule(&l->params, &l->centres[0][0], l->rule_count, z);
}

int learner_decide(RbfLearner *l, const double x[NL], int out[NL]) {
    double z[NL];
    int j;
    if (learner_would_outgrow(l, x)) return -1;
    learner_network_input(&l->params, x, z);
    learner_decide_rows(&l->params, &l->rng, &l->centres[0][0], &l->weights[0][0], &l->rule_count, z, l->pending_acts,
                        l->pending_stance);
    for (j = 0; j < NL; j++) out[j] = l->pending_stance[j];
    l->has_pending = 1;
    return 0;
}

void learner_reinforce(RbfLearner *l, double r) {
    double sv;
    if (!l->has_pending) return;
    l->has_pending = 0;
    sv = learner_needs_sv(&l->params) ? sv_largest(&l->weights[0][0], l->rule_count) : 0.0;
    learner_reinforce_rows(&l->params, &l->rng, &l->weights[0][0], l->rule_count, l->pending_acts, l->pending_stance, r,
                           NULL, sv, NULL);
}
