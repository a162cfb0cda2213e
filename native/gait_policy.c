/* See gait_policy.h.  Each function names the policy.py code it repeats ("py:"). */
#include "gait_policy.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

/* ---- the bank's groups (GaitPolicy.__init__) ------------------------------------------------ */

int policy_prepare(RbfBank *bank, char *err, int err_size) {
    int i, leg, k = 0, c, n = bank->count > 0 ? bank->count : 1;
    /* groups, then T1's cells, their starts and sizes: one allocation (callers free groups) */
    bank->groups = (int *)malloc(sizeof(int) * 4 * (size_t)n);
    if (!bank->groups) {
        snprintf(err, (size_t)err_size, "out of memory while grouping the bank");
        return -1;
    }
    bank->cells = bank->groups + n;
    bank->cell_start = bank->groups + 2 * n;
    bank->cell_size = bank->groups + 3 * n;
    bank->cell_count = 0;
    bank->cell_straight = -1;
    /* py: healthy = sorted(e for e in entries if e.failed_leg is None, key=v_d); the bank is
     * sorted stably by v_d already, so filtering keeps Python's order.  Same for each failed leg. */
    for (leg = 0; leg <= RBF_NUM_LEGS; leg++) {
        bank->group_start[leg] = k;
        for (i = 0; i < bank->count; i++)
            if (bank->networks[i].failed_leg == leg) bank->groups[k++] = i;
        bank->group_size[leg] = k - bank->group_start[leg];
    }
    if (bank->group_size[0] == 0) {
        snprintf(err, (size_t)err_size, "the bank holds no network for six working legs");
        return -1;
    }
    /* py: cells = the six-legged entries by turn (each sorted by v_d: the bank's order, filtered);
     * turns = sorted(cells).  First the distinct turns (== on the doubles, as the dict's keys) in
     * ascending order, each by one network of that turn (held in cell_size for now); then each
     * cell's networks. */
    for (i = 0; i < bank->count; i++) {
        const RbfNetwork *e = &bank->networks[i];
        int p;
        if (e->failed_leg) continue;
        for (c = 0; c < bank->cell_count; c++)
            if (bank->networks[bank->cell_size[c]].turn == e->turn) break;
        if (c < bank->cell_count) continue;
        for (p = bank->cell_count; p > 0 && bank->networks[bank->cell_size[p - 1]].turn > e->turn; p--)
            bank->cell_size[p] = bank->cell_size[p - 1];
        bank->cell_size[p] = i;
        bank->cell_count++;
    }
    k = 0;
    for (c = 0; c < bank->cell_count; c++) {
        double turn = bank->networks[bank->cell_size[c]].turn;
        bank->cell_start[c] = k;
        for (i = 0; i < bank->count; i++)
            if (!bank->networks[i].failed_leg && bank->networks[i].turn == turn) bank->cells[k++] = i;
        bank->cell_size[c] = k - bank->cell_start[c];
        if (turn == 0.0) bank->cell_straight = c;
    }
    if (bank->cell_straight < 0) {
        snprintf(err, (size_t)err_size, "the bank holds no network for six working legs walking straight (turn 0)");
        return -1;
    }
    if (bank->policy == BANK_POLICY_LOOKAHEAD && !bank->lookahead_work) {
        bank->lookahead_work = la_work_new();
        if (!bank->lookahead_work) {
            snprintf(err, (size_t)err_size, "out of memory for the look-ahead's search table");
            return -1;
        }
    }
    if (bank->policy == BANK_POLICY_NEAREST) {
        /* py: the first failed-leg network in file order (records sorted by v_d) is named */
        for (i = 0; i < bank->count; i++) {
            if (bank->networks[i].failed_leg) {
                snprintf(err, (size_t)err_size, "the bank holds a network for failed leg %d but policy 'nearest' cannot use it",
                         bank->networks[i].failed_leg);
                return -1;
            }
        }
    }
    return 0;
}

void policy_reset(PolicyState *s) {
    memset(s, 0, sizeof *s);
    s->pred_stable = 1; /* py: self._pred_stable = True */
    s->last_probe = -POLICY_PROBE_EVERY;
}

/* ---- R4's memory (GaitPolicy._fell, a dict in insertion order) ------------------------------ */

static int same_item(const PolicyItem *it, const double x[RBF_NUM_LEGS], const int cmd[RBF_NUM_LEGS]) {
    int j;
    for (j = 0; j < RBF_NUM_LEGS; j++)
        if (!(it->x[j] == x[j]) || (it->command[j] != 0) != (cmd[j] != 0)) return 0;
    return 1;
}

static PolicyItem *find_item(PolicyState *s, const double x[RBF_NUM_LEGS], const int cmd[RBF_NUM_LEGS]) {
    int i;
    for (i = 0; i < s->fell_count; i++)
        if (same_item(&s->fell[i], x, cmd)) return &s->fell[i];
    return NULL;
}

/* py: _remember: _fell[item] = _n (an existing key keeps its place); over FALL_MEMORY, drop the
 * first key with the smallest decision number (min() returns the first minimum). */
static void remember(PolicyState *s, const double x[RBF_NUM_LEGS], const int cmd[RBF_NUM_LEGS]) {
    PolicyItem *it = find_item(s, x, cmd);
    int j;
    if (!it) {
        it = &s->fell[s->fell_count++];
        for (j = 0; j < RBF_NUM_LEGS; j++) {
            it->x[j] = x[j];
            it->command[j] = cmd[j] != 0;
        }
    }
    it->at = s->decisions;
    if (s->fell_count > POLICY_FALL_MEMORY) {
        int oldest = 0, i;
        for (i = 1; i < s->fell_count; i++)
            if (s->fell[i].at < s->fell[oldest].at) oldest = i;
        memmove(&s->fell[oldest], &s->fell[oldest + 1], sizeof(PolicyItem) * (size_t)(s->fell_count - oldest - 1));
        s->fell_count--;
    }
}

/* py: _known_bad */
static int known_bad(PolicyState *s, const double x[RBF_NUM_LEGS], const int cmd[RBF_NUM_LEGS]) {
    const PolicyItem *it = find_item(s, x, cmd);
    return it != NULL && s->decisions - it->at <= POLICY_FORGET_AFTER;
}

/* ---- the rules ------------------------------------------------------------------------------ */

/* py: _futile (R6): no working leg down on one side. */
static int futile(const PolicyState *s, const int stance[RBF_NUM_LEGS]) {
    int ok[RBF_NUM_LEGS], j;
    for (j = 0; j < RBF_NUM_LEGS; j++) ok[j] = stance[j] && j + 1 != s->failed_leg;
    return !(ok[0] || ok[1] || ok[2]) || !(ok[3] || ok[4] || ok[5]);
}

/* py: _update_failure (R2), after a stable step with dx > 0 that followed command last_command
 * at turn last_turn_cmd (at turn 1 the left stance legs do not move, at -1 the right ones: they tell
 * nothing).  A believed leg that bore load leaves the belief; then the first leg seen failing, else
 * the first suspect of the last fall that did not bear load, is believed. */
static void update_failure(PolicyState *s, const double x[RBF_NUM_LEGS]) {
    int j, k, moved[2], first_failing = 0, bearing[RBF_NUM_LEGS + 1] = {0}, nsusp = s->suspect_count, susp[RBF_NUM_LEGS];
    for (k = 0; k < nsusp; k++) susp[k] = s->suspects[k];
    s->suspect_count = 0; /* py: suspects, self._suspects = self._suspects, () */
    moved[0] = s->last_turn_cmd < 1.0; /* (left, right) stance legs pushed */
    moved[1] = s->last_turn_cmd > -1.0;
    for (j = 0; j < RBF_NUM_LEGS; j++) {
        if (!s->last_command[j] || !moved[j >= 3]) continue;
        s->evidence[j] = x[j] >= 1.0 ? -1 : 1; /* seen failing / seen bearing load */
        if (x[j] >= 1.0) {
            if (first_failing == 0) first_failing = j + 1;
        } else {
            bearing[j + 1] = 1;
        }
    }
    if (s->failed_leg != 0 && bearing[s->failed_leg]) s->failed_leg = 0; /* it bore load: repaired, or not the leg that failed */
    if (s->failed_leg == 0) {
        if (first_failing != 0) {
            s->failed_leg = first_failing;
        } else {
            /* the first other explanation of the last fall that this step did not rule out */
            for (k = 0; k < nsusp; k++) {
                if (bearing[susp[k]]) continue;
                if (s->failed_leg == 0) s->failed_leg = susp[k];
                else s->suspects[s->suspect_count++] = susp[k];
            }
        }
    }
}

/* Python's tuple order of the keys (abs(v_d - v), v_d): a before b? */
static int key_less(double da, double va, double db, double vb) {
    if (da != db) return da < db;
    return va < vb;
}

/* A group of networks (py: a list of _Entry): network indices in v_d order. */
typedef struct {
    const int *g;
    int size;
} Group;

static Group failure_group(const RbfBank *bank, int leg) {
    Group r;
    r.g = bank->groups + bank->group_start[leg];
    r.size = bank->group_size[leg];
    return r;
}

/* the fastest v_d of a group (py: group[-1].v_d) */
static double group_top(const RbfBank *bank, Group grp) { return bank->networks[grp.g[grp.size - 1]].v_d; }

/* py: speed_limit(v_straight, turn) (T2): v_straight / (1 + |turn|); turn 0 gives v_straight */
static double speed_limit(double v_straight, double turn) { return v_straight / (1.0 + fabs(turn)); }

/* py: min(a, b): a unless b < a */
static double py_min(double a, double b) { return b < a ? b : a; }

/* py: _cell(turn) = cells[nearest_turn(turns, turn)] (T1): min over the ascending turns by
 * (abs(t - turn), abs(t), t), the first minimum. */
static Group cell_for(const RbfBank *bank, double turn) {
    Group r;
    int c, best = 0;
    for (c = 1; c < bank->cell_count; c++) {
        double t = bank->networks[bank->cells[bank->cell_start[c]]].turn;
        double b = bank->networks[bank->cells[bank->cell_start[best]]].turn;
        double dt = fabs(t - turn), db = fabs(b - turn);
        if (dt < db || (dt == db && (fabs(t) < fabs(b) || (fabs(t) == fabs(b) && t < b)))) best = c;
    }
    r.g = bank->cells + bank->cell_start[best];
    r.size = bank->cell_size[best];
    return r;
}

/* py: _limit(leg, turn) (T2 for a failed leg with networks): v_max, and *turn_cmd.  The points
 * are (0, V) and the bank's turn_limits of the leg with a turn other than 0; their turns are
 * distinct, so Python's sorted list's neighbours of turn are the nearest points below and above,
 * and its min() by distance has a single answer. */
static double limit_for(const RbfBank *bank, int leg, double turn, double *turn_cmd) {
    double v_straight = group_top(bank, failure_group(bank, leg)), lim, best_k = 0.0, best_v = v_straight;
    const double *tk = bank->limit_turn + bank->limit_start[leg], *tv = bank->limit_v + bank->limit_start[leg];
    int n = bank->limit_size[leg], i, has_below = 0, has_above = 0, has_best = 0;
    double below_k = 0.0, below_v = 0.0, above_k = 0.0, above_v = 0.0;
    *turn_cmd = turn;
    if (turn == 0.0) return v_straight;
    if (n == 0) return speed_limit(v_straight, turn);
    for (i = -1; i < n; i++) { /* i = -1: the point (0, V) */
        double k = i < 0 ? 0.0 : tk[i], v = i < 0 ? v_straight : tv[i];
        if (i >= 0 && k == 0.0) continue; /* py: p[0] != 0.0 */
        if (k <= turn && (!has_below || k > below_k)) {
            has_below = 1;
            below_k = k;
            below_v = v;
        }
        if (k >= turn && (!has_above || k < above_k)) {
            has_above = 1;
            above_k = k;
            above_v = v;
        }
    }
    if (!has_below || !has_above) lim = 0.0;
    else if (below_k == turn) lim = below_v;
    else lim = py_min(below_v, above_v);
    if (lim > 0.0) return lim;
    /* py: the point nearest turn on the way to 0 (0 included) with v > 0: the turn is capped */
    for (i = -1; i < n; i++) {
        double k = i < 0 ? 0.0 : tk[i], v = i < 0 ? v_straight : tv[i];
        if (i >= 0 && k == 0.0) continue;
        if (!(v > 0.0 && (turn > 0.0 ? 0.0 <= k && k < turn : turn < k && k <= 0.0))) continue;
        if (!has_best || fabs(k - turn) < fabs(best_k - turn)) {
            has_best = 1;
            best_k = k;
            best_v = v;
        }
    }
    /* (no such point only for a failure network trained at v_d 0, where Python has none either) */
    *turn_cmd = best_k;
    return best_v;
}

/* py: _group(v_d, turn): R2's group, T2's speed *v and turn *turn_cmd; *is_cell when it is T1's
 * cell (py: group is cell). */
static Group group_for(const RbfBank *bank, const PolicyState *s, double v_d, double turn, double *v, double *turn_cmd,
                       int *is_cell) {
    if (s->failed_leg != 0 && bank->group_size[s->failed_leg] > 0) {
        Group g = failure_group(bank, s->failed_leg);
        *v = py_min(v_d, limit_for(bank, s->failed_leg, turn, turn_cmd));
        *is_cell = 0;
        return g;
    }
    *v = py_min(v_d, speed_limit(1.0, turn));
    *turn_cmd = turn;
    *is_cell = 1;
    return cell_for(bank, turn);
}

/* py: _ranked: R1's pick first (slowest speed >= v - SPEED_EPS, else the fastest), then the rest
 * of the group sorted stably by (abs(v_d - v), v_d).  Appends to out, returns the new length. */
static int ranked(const RbfBank *bank, Group grp, double v, int *out, int n) {
    const int *g = grp.g;
    int size = grp.size, first = g[size - 1], i, start = n;
    for (i = 0; i < size; i++) {
        if (bank->networks[g[i]].v_d >= v - POLICY_SPEED_EPS) {
            first = g[i];
            break;
        }
    }
    out[n++] = first;
    for (i = 0; i < size; i++) {
        int e = g[i], p;
        double de, ve = bank->networks[e].v_d;
        if (e == first) continue;
        de = fabs(ve - v);
        /* stable insertion: move past every element whose key is not greater than e's */
        p = n;
        while (p > start + 1) {
            const RbfNetwork *q = &bank->networks[out[p - 1]];
            if (!key_less(de, ve, fabs(q->v_d - v), q->v_d)) break;
            out[p] = out[p - 1];
            p--;
        }
        out[p] = e;
        n++;
    }
    return n;
}

static void set_decision(PolicyDecision *d, const int stance[RBF_NUM_LEGS], int rule_count, int source, int network, int failed_leg,
                         int alternative) {
    int j;
    for (j = 0; j < RBF_NUM_LEGS; j++) d->stance[j] = stance[j] != 0;
    d->rule_count = rule_count;
    d->source = source;
    d->network = network;
    d->failed_leg = failed_leg;
    d->alternative = alternative;
    d->held = 0;
    d->spun = 0;
}

static const int ALL_DOWN[RBF_NUM_LEGS] = {1, 1, 1, 1, 1, 1};

static int all_down(const int stance[RBF_NUM_LEGS]) {
    int j;
    for (j = 0; j < RBF_NUM_LEGS; j++)
        if (!stance[j]) return 0;
    return 1;
}

/* py: _nearest */
static void decide_nearest(const RbfBank *bank, double v_d, double turn, const double x[RBF_NUM_LEGS], PolicyDecision *d) {
    Group cell;
    const int *g;
    int best, i, out[RBF_NUM_LEGS];
    if (v_d == 0.0) {
        set_decision(d, ALL_DOWN, 0, SOURCE_STAND, -1, 0, 0);
        return;
    }
    cell = cell_for(bank, turn);
    g = cell.g;
    best = g[0];
    /* py: min(self._cell(turn), key=(abs(e.v_d - v_d), e.v_d)): the first minimum */
    for (i = 1; i < cell.size; i++) {
        const RbfNetwork *e = &bank->networks[g[i]], *b = &bank->networks[best];
        if (key_less(fabs(e->v_d - v_d), e->v_d, fabs(b->v_d - v_d), b->v_d)) best = g[i];
    }
    rbf_output(&bank->networks[best], x, out);
    set_decision(d, out, bank->networks[best].rule_count, SOURCE_NETWORK, best, 0, 0);
}

/* ---- lookahead (R7, R8; lookahead.c) ------------------------------------------------------ */

/* py: _leg_ok(failed): all legs but the failed one (0 = none) */
static void leg_ok_for(int failed, int ok[RBF_NUM_LEGS]) {
    int j;
    for (j = 0; j < RBF_NUM_LEGS; j++) ok[j] = j + 1 != failed;
}

static int to_mask(const int stance[RBF_NUM_LEGS]) {
    int j, c = 0;
    for (j = 0; j < RBF_NUM_LEGS; j++)
        if (stance[j]) c |= 1 << j;
    return c;
}

static void from_mask(int c, int stance[RBF_NUM_LEGS]) {
    int j;
    for (j = 0; j < RBF_NUM_LEGS; j++) stance[j] = c >> j & 1;
}

/* py: _reveal: the failed leg is commanded down */
static int reveal(int failed_leg, int c) { return failed_leg ? c | 1 << (failed_leg - 1) : c; }

/* py: _explain(x, stable): 1 and *out when a belief (the last fall's suspects first, then none or
 * one leg of the command's stance failed) reproduces what the plant did (failed_leg updated); 0 when
 * as predicted or unexplained. */
static int explain(PolicyState *s, const double x[RBF_NUM_LEGS], int stable, LaState *out) {
    static const int weight[3] = {0, 2, 3};
    int cmd, k, n, ok[RBF_NUM_LEGS], order[2 * RBF_NUM_LEGS + 1], key[RBF_NUM_LEGS + 1];
    int nfits = 0, first_leg = 0, nsusp = 0, suspects[RBF_NUM_LEGS + 1];
    if (!s->has_model_state || !s->has_pred) return 0;
    if (stable == s->pred_stable && (!stable || la_state_shows(&s->pred, x))) return 0; /* as predicted */
    cmd = to_mask(s->last_command);
    /* py: sorted((None,) + legs of the command's stance, key=1 for None, else
     * (0, 2, 3)[evidence + 1] * 10 + leg), stable: the likelier hypotheses first */
    n = 0;
    order[n] = 0;
    key[n++] = 1;
    for (k = 1; k <= RBF_NUM_LEGS; k++) {
        if (!(cmd >> (k - 1) & 1)) continue;
        order[n] = k;
        key[n++] = weight[s->evidence[k - 1] + 1] * 10 + k;
    }
    for (k = 1; k < n; k++) {
        int o = order[k], kk = key[k], p = k;
        while (p > 0 && kk < key[p - 1]) {
            order[p] = order[p - 1];
            key[p] = key[p - 1];
            p--;
        }
        order[p] = o;
        key[p] = kk;
    }
    {
        /* py: before them, the other explanations of the last fall (no furthering step since) */
        int merged[2 * RBF_NUM_LEGS + 1], m = 0, i, q;
        for (i = 0; i < s->suspect_count; i++) merged[m++] = s->suspects[i];
        for (i = 0; i < n; i++) {
            int listed = 0;
            for (q = 0; q < s->suspect_count; q++) listed |= order[i] == s->suspects[q];
            if (!listed) merged[m++] = order[i];
        }
        n = m;
        for (i = 0; i < n; i++) order[i] = merged[i];
    }
    for (k = 0; k < n; k++) {
        int leg = order[k], st;
        double dx;
        LaState nxt;
        if (leg == s->pred_failed) continue; /* the belief the observation just contradicted */
        leg_ok_for(leg, ok);
        st = la_model_step(&s->model_state, cmd, s->last_v_cmd, ok, s->last_turn_cmd, &dx, &nxt);
        if (st == stable && (!stable || la_state_shows(&nxt, x))) {
            /* py: fits.append((leg, nxt)) */
            if (nfits == 0) {
                first_leg = leg;
                *out = nxt;
            } else if (leg != 0) {
                suspects[nsusp++] = leg; /* py: the other explanations stay suspects */
            }
            nfits++;
        }
    }
    if (nfits == 0) return 0;
    s->failed_leg = first_leg;
    s->suspect_count = nsusp;
    for (k = 0; k < nsusp; k++) s->suspects[k] = suspects[k];
    return 1;
}

/* py: _model_state(x, stable) */
static void model_state(const PolicyState *s, const double x[RBF_NUM_LEGS], int stable, LaState *out) {
    int base[RBF_NUM_LEGS], ok[RBF_NUM_LEGS], stance[RBF_NUM_LEGS], j;
    if (s->has_pred) {
        const LaState *guess = stable ? &s->pred : &s->model_state;
        if (la_state_shows(guess, x)) {
            *out = *guess;
            return;
        }
        for (j = 0; j < RBF_NUM_LEGS; j++) base[j] = guess->stance[j];
    } else {
        for (j = 0; j < RBF_NUM_LEGS; j++) base[j] = 1; /* the plant's start: all legs down */
    }
    leg_ok_for(s->failed_leg, ok);
    for (j = 0; j < RBF_NUM_LEGS; j++) stance[j] = ok[j] && (x[j] < 1.0 || base[j]);
    la_from_inputs(x, stance, out);
}

typedef struct {
    const RbfNetwork *pick;
    int failed_leg;
    int ok[RBF_NUM_LEGS];
} ProposeCtx;

/* py: propose(st) in _look_ahead: R1's pick's command at st (revealed, masked to working legs) */
static int propose(void *ctx, const LaState *st) {
    const ProposeCtx *p = (const ProposeCtx *)ctx;
    double x[RBF_NUM_LEGS];
    int stance[RBF_NUM_LEGS], j;
    for (j = 0; j < RBF_NUM_LEGS; j++) x[j] = st->leglim[j] / LA_MAX_LEGLIM;
    if (rbf_output_active(p->pick, x, stance) == 0) return -1;
    return reveal(p->failed_leg, to_mask(stance)) & to_mask(p->ok);
}

typedef struct {
    const RbfBank *bank;
    double v_d, turn;
} TolerantCtx;

/* py: _recoverable(state, v_d, vf, leg, ok, turn): memoised (a pure cache) */
static int recoverable(const RbfBank *bank, const LaState *state, double v_d, double vf, int leg, const int ok[RBF_NUM_LEGS],
                       double turn) {
    int r = la_cache_get(bank->lookahead_work, state, v_d, vf, leg, turn);
    if (r < 0) {
        LaSearch search;
        la_search_init(&search, la_work_memo(bank->lookahead_work, 2), v_d, vf, ok, NULL, NULL, turn);
        search.budget = POLICY_TOLERANCE_BUDGET;
        r = la_reaches(&search, state, LA_RECOVERY_DEPTH);
        la_cache_set(bank->lookahead_work, state, v_d, vf, leg, turn, r);
    }
    return r;
}

/* py: _tolerant(st0, c, st, v_d, turn) (R9): were any one leg to fail now, a good walk at that
 * failure's speed could still be reached. */
static int tolerant(void *ctx, const LaState *st0, int c, const LaState *st) {
    const TolerantCtx *t = (const TolerantCtx *)ctx;
    const RbfBank *bank = t->bank;
    double v_d = t->v_d, turn = t->turn;
    int leg;
    for (leg = 1; leg <= RBF_NUM_LEGS; leg++) { /* py: sorted(self.for_failure) */
        int ok[RBF_NUM_LEGS];
        double dx;
        LaState st_j;
        double lim, k;
        if (bank->group_size[leg] == 0) continue;
        /* that failure forces a slow-down (or a smaller turn) anyway: nothing to keep */
        lim = limit_for(bank, leg, turn, &k);
        if (v_d > lim || k != turn) continue;
        leg_ok_for(leg, ok);
        if (!recoverable(bank, st, v_d, v_d, leg, ok, turn)) return 0;
        (void)la_model_step(st0, c, v_d, ok, turn, &dx, &st_j);
        if (!la_same_state(&st_j, st) && !recoverable(bank, &st_j, v_d, v_d, leg, ok, turn)) return 0;
    }
    return 1;
}

/* py: _has_tolerant_step(st, v_d, v, turn): from st some good step R9 accepts exists; memoised. */
static int has_tolerant_step(const RbfBank *bank, const LaState *st, double v_d, double v, double turn) {
    int r = la_cache_get(bank->lookahead_work, st, v_d, v, 0, turn);
    if (r < 0) {
        LaSearch search;
        TolerantCtx t;
        int ok[RBF_NUM_LEGS], how;
        t.bank = bank;
        t.v_d = v_d;
        t.turn = turn;
        leg_ok_for(0, ok);
        la_search_init(&search, la_work_memo(bank->lookahead_work, 1), v_d, v, ok, NULL, NULL, turn);
        r = la_walk_from_accept(&search, st, tolerant, &t, &how) >= 0;
        la_cache_set(bank->lookahead_work, st, v_d, v, 0, turn, r);
    }
    return r;
}

typedef struct {
    const RbfBank *bank;
    const PolicyState *s;
    double v_d, v, turn, turn_cmd;
} AcceptCtx;

/* py: accept = _tolerant(st0, c, st, v, turn) and _has_tolerant_step(st, v, v, turn) (R9 at the
 * speed walked, v: v_d at turn 0) */
static int accept_tolerant(void *ctx, const LaState *st0, int c, const LaState *st) {
    const AcceptCtx *a = (const AcceptCtx *)ctx;
    TolerantCtx t;
    t.bank = a->bank;
    t.v_d = a->v;
    t.turn = a->turn;
    return tolerant(&t, st0, c, st) && has_tolerant_step(a->bank, st, a->v, a->v, a->turn);
}

/* py: accept after a fall with several explanations: recoverable were another one true */
static int accept_suspects(void *ctx, const LaState *st0, int c, const LaState *st) {
    const AcceptCtx *a = (const AcceptCtx *)ctx;
    const RbfBank *bank = a->bank;
    double v_d = a->v_d, v = a->v, turn = a->turn;
    int k;
    (void)st;
    for (k = 0; k < a->s->suspect_count; k++) {
        int leg = a->s->suspects[k], ok_j[RBF_NUM_LEGS];
        double vl, kl, vf, dx;
        LaState nxt;
        /* py: vl, kl = _limit(leg, turn) if leg in for_failure else (speed_limit(1.0, turn), turn) */
        if (bank->group_size[leg] > 0) {
            vl = limit_for(bank, leg, turn, &kl);
        } else {
            vl = speed_limit(1.0, turn);
            kl = turn;
        }
        vf = py_min(v_d, vl);
        leg_ok_for(leg, ok_j);
        /* py: this step at the speed and turn commanded now; then, that leg believed, at its
         * speed and turn (T2) */
        (void)la_model_step(st0, c, v, ok_j, a->turn_cmd, &dx, &nxt);
        if (!recoverable(bank, &nxt, vf, vf, leg, ok_j, kl)) return 0;
    }
    return 1;
}

/* py: safe after a fall with several explanations: the step is stable, with dx > 0, under the
 * belief and under every other explanation (R9's step that cannot fall) */
static int safe_suspects(void *ctx, const LaState *st0, int c, const LaState *st) {
    const AcceptCtx *a = (const AcceptCtx *)ctx;
    int k;
    for (k = -1; k < a->s->suspect_count; k++) {
        int ok_j[RBF_NUM_LEGS];
        double dx;
        LaState nxt;
        leg_ok_for(k < 0 ? a->s->failed_leg : a->s->suspects[k], ok_j);
        if (!la_model_step(st0, c, a->v, ok_j, a->turn_cmd, &dx, &nxt) || dx <= 0.0) return 0;
    }
    (void)st;
    return 1;
}

/* T6: the good walk of a turning search with a leg believed failed lasts LA_TURN_CYCLES whole
 * cycles of the slower side's legs, up to LA_TURN_HORIZON steps; otherwise one cycle, up to
 * LA_MAX_HORIZON (py: _t6_limits) */
static void t6_limits(int turning, int *cap, int *cycles) {
    *cap = turning ? LA_TURN_HORIZON : LA_MAX_HORIZON;
    *cycles = turning ? LA_TURN_CYCLES : 1;
}

/* py: _escape(state, v, turn_cmd, ok): T7's and T9's (command, turn) or -1, memoised in R9's cache
 * (a pure cache) under leg -failed: result 0 = none, else 1 + command + 64 * t, t = 0 for turn_cmd,
 * 1 for +1, 2 for -1 */
static int escape_memo(const RbfBank *bank, int failed, const LaState *state, double v, double turn_cmd, const int ok[RBF_NUM_LEGS],
                       double *turn_out) {
    double spin[3] = {0.0, 1.0, -1.0}; /* t = 1, 2 */
    int r = la_cache_get(bank->lookahead_work, state, v, v, -failed, turn_cmd);
    if (r < 0) {
        double k = 0.0;
        int cap, cycles;
        t6_limits(turn_cmd != 0.0, &cap, &cycles);
        int c = la_escape(bank->lookahead_work, state, v, turn_cmd, ok, cap, cycles, &k);
        r = c < 0 ? 0 : 1 + c + 64 * (k == turn_cmd ? 0 : k == 1.0 ? 1 : 2);
        la_cache_set(bank->lookahead_work, state, v, v, -failed, turn_cmd, r);
    }
    if (r == 0) return -1;
    *turn_out = (r - 1) / 64 == 0 ? turn_cmd : spin[(r - 1) / 64];
    return (r - 1) % 64;
}

/* T7's, T9's and T10's decision: the first step (cmd) of a way, walked at (v, k); not a walk T5 holds
 * where spun (py: _take_way) */
static void way_decision(PolicyDecision *d, int failed, int cmd, double v, double k, int spun) {
    int stance[RBF_NUM_LEGS];
    from_mask(reveal(failed, cmd), stance);
    set_decision(d, stance, 0, SOURCE_RECOVER, -1, failed, 0);
    d->held = 1;
    d->spun = spun;
    d->v_cmd = v;
    d->turn_cmd = k;
}

/* py: _moves(v, turn_cmd, hv, hk, v_d, v0): T10's moves, in order: the turn, the held turn at v and
 * at its own speed (if not above v_d), on the spot +1 and -1, straight at v and at T2's straight
 * speed v0; each once, speed > 0 */
static int t10_moves(double v, double turn_cmd, double hv, double hk, double v_d, double v0, double out[7][2]) {
    double all[7][2] = {{v, turn_cmd}, {v, hk}, {hv, hk}, {v, 1.0}, {v, -1.0}, {v, 0.0}, {v0, 0.0}};
    int n = 0, i, k, known;
    for (i = 0; i < 7; i++) {
        if (i == 2 && !(hv <= v_d)) continue; /* the held walk at its own speed only if not above v_d */
        if (!(all[i][0] > 0.0)) continue;
        for (known = 0, k = 0; k < n; k++) known |= out[k][0] == all[i][0] && out[k][1] == all[i][1];
        if (known) continue;
        out[n][0] = all[i][0];
        out[n++][1] = all[i][1];
    }
    return n;
}

/* py: _foresee(state, steps, v, turn_cmd, ok): T10's way kept, each step with the state the model
 * foresees before it; the walk's steps (move -1) at (v, turn_cmd) and not spun */
static void foresee(PolicyState *s, const LaWay *way, const double moves[][2], double v, double turn_cmd, const int ok[RBF_NUM_LEGS]) {
    LaState st = s->model_state;
    int q;
    for (q = 0; q < way->n; q++) {
        double vm = way->move[q] >= 0 ? moves[way->move[q]][0] : v, km = way->move[q] >= 0 ? moves[way->move[q]][1] : turn_cmd, dx;
        s->kept_state[q] = st;
        s->kept_command[q] = way->command[q];
        s->kept_vm[q] = vm;
        s->kept_km[q] = km;
        s->kept_spun[q] = way->move[q] >= 0;
        la_model_step(&st, way->command[q], vm, ok, km, &dx, &st);
    }
    s->kept_n = way->n;
}

/* py: _runs_low(kept, h): T10's kept way down to its walk's last half (every step left,
 * kept_i = i on, the walk's, not spun, and at most half of h, the walk's horizon) */
static int runs_low(const PolicyState *s, int kn, int i, int h) {
    int q;
    if (2 * (kn - i) > h) return 0;
    for (q = i; q < kn; q++)
        if (s->kept_spun[q]) return 0;
    return 1;
}

/* T6 on a search (a leg believed failed, turning): t6_limits (py: _t6) */
static void t6(LaSearch *search) { t6_limits(1, &search->max_horizon, &search->cycles); }

/* py: _look_ahead(v_d, v, group, candidates, turn, turn_cmd): the model steps at T2's v and
 * turn_cmd; R9 and R10 at the turn asked for */
static void look_ahead(const RbfBank *bank, PolicyState *s, double v_d, double v, double turn, double turn_cmd, int pick,
                       const int *cand_rank, const int *cand_net, const int *cand_cmd, int ncand, int stayed, PolicyDecision *d) {
    LaSearch search;
    ProposeCtx ctx;
    int ok[RBF_NUM_LEGS], stance[RBF_NUM_LEGS], stack_cands[64], *cands, k, found, how = LA_PLAN, failed = s->failed_leg, t10;
    leg_ok_for(failed, ok);
    ctx.pick = &bank->networks[pick];
    ctx.failed_leg = failed;
    for (k = 0; k < RBF_NUM_LEGS; k++) ctx.ok[k] = ok[k];
    /* the plant walks at v (v_cmd), turn_cmd */
    la_search_init(&search, la_work_memo(bank->lookahead_work, 0), v, v, ok, propose, &ctx, turn_cmd);
    if (failed != 0 && turn_cmd != 0.0) t6(&search); /* T6: a leg lost, turning: whole (slow) cycles */
    cands = ncand <= 64 ? stack_cands : (int *)malloc(sizeof(int) * (size_t)ncand);
    if (!cands) ncand = 0; /* cannot happen with any real bank */
    for (k = 0; k < ncand; k++) cands[k] = cand_cmd[k] & to_mask(ok);
    {
        /* py: accept (R9) when no failure is believed and v is within some failure's speed at turn */
        AcceptCtx actx;
        int leg, any = 0, steady;
        double top = 0.0;
        for (leg = 1; leg <= RBF_NUM_LEGS; leg++) {
            double vf, kf;
            if (bank->group_size[leg] == 0) continue;
            vf = limit_for(bank, leg, turn, &kf); /* py: max(self._limit(leg, turn)[0] for leg in for_failure) */
            if (!any || vf > top) top = vf; /* py: max() keeps the first of equals: same value */
            any = 1;
        }
        actx.bank = bank;
        actx.s = s;
        actx.v_d = v_d;
        actx.v = v;
        actx.turn = turn;
        actx.turn_cmd = turn_cmd;
        /* py: steady = self._last is None or (v_d == self._last_v and turn == self._last_turn) */
        steady = !s->has_last || (v_d == s->last_v && turn == s->last_turn);
        if (failed == 0 && steady && any && v <= top)
            found = la_choose(&search, &s->model_state, cands, ncand, accept_tolerant, &actx, &how);
        else if (s->suspect_count > 0)
            found = la_choose_safe(&search, &s->model_state, cands, ncand, accept_suspects, &actx, safe_suspects, &actx, &how);
        else
            found = la_choose(&search, &s->model_state, cands, ncand, NULL, NULL, &how);
    }
    t10 = failed != 0 && (turn_cmd != 0.0 || s->last_walk_turn != 0.0) && (found < 0 || (how == LA_RECOVER && s->suspect_count == 0));
    {
        /* py: kept, self._kept = self._kept, None */
        int kn = s->kept_n, i = s->kept_i;
        s->kept_n = 0;
        if (t10 && kn > 0 && s->kept_failed == failed && s->kept_v == v && s->kept_turn == turn_cmd && s->kept_at == s->decisions && i < kn &&
            la_same_state(&s->kept_state[i], &s->model_state)) {
            /* T10 keeps its way: the next step of the way (and of the walk its check found) while
             * the robot is where it foresaw, for the same walk asked */
            int cap, cycles;
            t6_limits(turn_cmd != 0.0, &cap, &cycles);
            if (!s->kept_renewed && runs_low(s, kn, i, la_horizon(v, turn_cmd, cap, cycles))) {
                /* the renewal: half the walk walked, a fresh walk from here is kept instead (if a
                 * check finds one), so that the walk does not run into its end */
                LaWay way;
                s->kept_renewed = 1;
                if (la_renew_walk(bank->lookahead_work, &s->model_state, v, turn_cmd, ok, LA_ENTRY_BUDGET, cap, cycles, &way)) {
                    foresee(s, &way, NULL, v, turn_cmd, ok); /* sets kept_n */
                    kn = s->kept_n;
                    i = 0;
                    s->kept_renewed = 0;
                }
            }
            s->kept_n = kn;
            s->kept_i = i + 1;
            s->kept_at = s->decisions + 1;
            way_decision(d, failed, s->kept_command[i], s->kept_vm[i], s->kept_km[i], s->kept_spun[i]);
            if (cands != stack_cands) free(cands);
            return;
        }
    }
    if (t10) {
        /* T10 the shortest way by any move: where no good step walks on, turning (or turned) with a
         * leg lost, the first step of the shortest way to a good walk at (v, turn_cmd) whose steps
         * may also change speed or turn; not a walk T5 holds */
        static const long checks[2] = {LA_ENTRY_BUDGET, LA_ENTRY_RETRY_BUDGET}; /* py: (ENTRY_BUDGET, ENTRY_RETRY_BUDGET) */
        double moves[7][2], v0, k0;
        int nm, m = 0, wc, is_cell, cap, cycles;
        LaWay way;
        group_for(bank, s, v_d, 0.0, &v0, &k0, &is_cell);
        nm = t10_moves(v, turn_cmd, s->last_walk_v, s->last_walk_turn, v_d, v0, moves);
        t6_limits(turn_cmd != 0.0, &cap, &cycles);
        wc = la_escape_by(bank->lookahead_work, &s->model_state, v, turn_cmd, ok, (const double(*)[2])moves, nm, checks, 2, cap, cycles, &m,
                          &way);
        if (wc >= 0) {
            foresee(s, &way, (const double(*)[2])moves, v, turn_cmd, ok);
            s->kept_failed = failed;
            s->kept_v = v;
            s->kept_turn = turn_cmd;
            s->kept_at = s->decisions + 1;
            s->kept_i = 1;
            s->kept_renewed = 0;
            way_decision(d, failed, s->kept_command[0], s->kept_vm[0], s->kept_km[0], s->kept_spun[0]);
            if (cands != stack_cands) free(cands);
            return;
        }
    }
    if (found < 0 && failed != 0 && turn_cmd != s->last_walk_turn && s->last_walk_v <= v_d) {
        LaSearch held;
        int hhow = LA_PLAN, hc;
        double hv = s->last_walk_v, hk = s->last_walk_turn;
        /* T5 hold the turn: with a leg lost, a new turn that no good walk (nor a recovery to one)
         * can be reached at from here is not started: the last commanded speed and turn are kept
         * while they walk, and the new turn is tried again at the next decision. */
        la_search_init(&held, la_work_memo(bank->lookahead_work, 0), hv, hv, ok, propose, &ctx, hk);
        if (hk != 0.0) t6(&held); /* T6 */
        hc = la_choose(&held, &s->model_state, cands, ncand, NULL, NULL, &hhow);
        if (hc >= 0) {
            from_mask(reveal(failed, hc), stance);
            /* py: how if how != "network" else "plan" */
            set_decision(d, stance, 0, hhow == LA_RECOVER ? SOURCE_RECOVER : SOURCE_PLAN, -1, failed, 0);
            d->held = 1;
            d->v_cmd = hv;
            d->turn_cmd = hk;
            if (cands != stack_cands) free(cands);
            return;
        }
    }
    if (found < 0 && failed != 0 && stayed) {
        /* T7 a way out of a trap (the robot is where it was at the last decision): the first step
         * of the shortest way (at turn_cmd, or on the spot) to a good walk at (v, turn_cmd) */
        double k = 0.0;
        int sc = escape_memo(bank, failed, &s->model_state, v, turn_cmd, ok, &k);
        if (sc >= 0) {
            way_decision(d, failed, sc, v, k, k != turn_cmd);
            if (cands != stack_cands) free(cands);
            return;
        }
        if (turn_cmd != 0.0) {
            /* T9 walk straight rather than stand: T7's way to the straight walk at T2's straight
             * speed; a straight first step is the walk so far (T5 may hold it), one on the spot not */
            double v0, k0;
            int is_cell;
            group_for(bank, s, v_d, 0.0, &v0, &k0, &is_cell);
            sc = escape_memo(bank, failed, &s->model_state, v0, 0.0, ok, &k);
            if (sc >= 0) {
                way_decision(d, failed, sc, v0, k, k != 0.0);
                if (cands != stack_cands) free(cands);
                return;
            }
        }
    }
    if (found < 0 && failed != 0 && stayed && s->decisions - s->last_probe >= POLICY_PROBE_EVERY) {
        /* R10 probe: stuck braced (the robot stayed) with a leg believed failed; if the leg were
         * repaired a good walk would start: try it (a fall tells the leg is still out, R2 explains
         * it). */
        LaSearch probe;
        int all_ok[RBF_NUM_LEGS], phow, pc;
        double vh = py_min(v_d, speed_limit(1.0, turn));
        leg_ok_for(0, all_ok);
        la_search_init(&probe, la_work_memo(bank->lookahead_work, 0), vh, vh, all_ok, NULL, NULL, turn);
        pc = la_walk_from(&probe, &s->model_state, &phow);
        if (pc >= 0) {
            s->last_probe = s->decisions;
            from_mask(pc, stance);
            set_decision(d, stance, 0, SOURCE_PROBE, -1, failed, 0);
            if (cands != stack_cands) free(cands);
            return;
        }
    }
    if (found < 0) {
        /* Nothing reaches a good walk: the most legs down the model says stand (R3's brace, vetted). */
        int cmd = LA_ALL_DOWN;
        for (k = 0; k < 64; k++) {
            double dx;
            LaState nxt;
            if (la_model_step(&s->model_state, LA_COMMANDS[k], v_d, ok, turn_cmd, &dx, &nxt)) {
                cmd = LA_COMMANDS[k];
                break;
            }
        }
        from_mask(reveal(failed, cmd), stance);
        set_decision(d, stance, 0, SOURCE_BRACE, -1, failed, 0);
    } else {
        from_mask(reveal(failed, found), stance);
        if (how == LA_NETWORK) {
            for (k = 0; k < ncand && cands[k] != found; k++) {
            }
            set_decision(d, stance, bank->networks[cand_net[k]].rule_count, SOURCE_NETWORK, cand_net[k], failed, cand_rank[k] > 0);
        } else {
            set_decision(d, stance, 0, how == LA_RECOVER ? SOURCE_RECOVER : SOURCE_PLAN, -1, failed, 0);
        }
    }
    if (cands != stack_cands) free(cands);
}

/* py: _adaptive (and its lookahead branches) */
static void decide_adaptive(const RbfBank *bank, PolicyState *s, double v_d, double turn, const double x[RBF_NUM_LEGS], int stable,
                            double dx, PolicyDecision *d) {
    int lookahead = bank->policy == BANK_POLICY_LOOKAHEAD;
    int fell = 0, stuck = 0, unload[RBF_NUM_LEGS], j, n = 0, i, nc = 0, explained = 0, is_cell, stayed = 0;
    double turn_cmd;
    Group group;
    int *ranked_nets, *cand_rank, *cand_net, *cand_cmd, *heap = NULL;
    int stack[4 * 64];
    LaState explained_state;
    double v;
    if (s->has_last) {
        if (lookahead) explained = explain(s, x, stable, &explained_state);
        if (stable && dx > 0.0) update_failure(s, x);
        if (!stable) {
            fell = 1;
            remember(s, s->last_x, s->last_command);
        } else if (dx == 0.0 && v_d > 0.0) {
            int same = 1;
            for (j = 0; j < RBF_NUM_LEGS; j++)
                if (!(x[j] == s->last_x[j])) same = 0;
            if (same) {
                /* R4 also for standing stuck: it would be repeated for ever, like a fall */
                remember(s, s->last_x, s->last_command);
                stuck = 1;
            }
        }
    }
    if (lookahead) {
        /* py: state = explained if explained is not None else self._model_state(x, stable);
         * self._stayed = state == self._state (T7); self._state = state */
        LaState state;
        if (explained) state = explained_state;
        else model_state(s, x, stable, &state);
        stayed = s->has_model_state && la_same_state(&state, &s->model_state);
        s->model_state = state;
        s->has_model_state = 1;
    }
    if (v_d == 0.0) {
        set_decision(d, ALL_DOWN, 0, SOURCE_STAND, -1, s->failed_leg, 0);
        return;
    }
    if (fell && (!lookahead || !explained)) { /* R3 */
        set_decision(d, ALL_DOWN, 0, SOURCE_BRACE, -1, s->failed_leg, 0);
        return;
    }
    for (j = 0; j < RBF_NUM_LEGS; j++) unload[j] = x[j] > 0.0;
    if (stuck && !lookahead && !all_down(unload) && !known_bad(s, x, unload)) {
        set_decision(d, unload, 0, SOURCE_BRACE, -1, s->failed_leg, 0);
        return;
    }
    /* py: group, v, turn_cmd = _group(v_d, turn): a failure's group or T1's cell, T2's v and turn */
    group = group_for(bank, s, v_d, turn, &v, &turn_cmd, &is_cell);
    if (bank->count <= 64) {
        ranked_nets = stack;
    } else {
        heap = (int *)malloc(sizeof(int) * 4 * (size_t)bank->count);
        if (!heap) { /* cannot happen with any real bank; brace rather than guess */
            set_decision(d, ALL_DOWN, 0, SOURCE_BRACE, -1, s->failed_leg, 0);
            return;
        }
        ranked_nets = heap;
    }
    cand_rank = ranked_nets + (bank->count <= 64 ? 64 : bank->count);
    cand_net = cand_rank + (bank->count <= 64 ? 64 : bank->count);
    cand_cmd = cand_net + (bank->count <= 64 ? 64 : bank->count);
    /* py: _candidates: R1's order (the group, then T1's cell of turn_cmd), without R4-R6's */
    n = ranked(bank, group, v, ranked_nets, 0);
    if (!is_cell) n = ranked(bank, cell_for(bank, turn_cmd), v, ranked_nets, n);
    for (i = 0; i < n; i++) {
        const RbfNetwork *e = &bank->networks[ranked_nets[i]];
        int stance[RBF_NUM_LEGS];
        if (rbf_output_active(e, x, stance) == 0) continue; /* R5: no rule covers x */
        if (s->failed_leg != 0) stance[s->failed_leg - 1] = 1; /* _reveal */
        if (!known_bad(s, x, stance) && !futile(s, stance)) {
            if (!lookahead) { /* R1, then R4's alternatives: the first candidate decides */
                set_decision(d, stance, e->rule_count, SOURCE_NETWORK, ranked_nets[i], s->failed_leg, i > 0);
                free(heap);
                return;
            }
            cand_rank[nc] = i;
            cand_net[nc] = ranked_nets[i];
            cand_cmd[nc] = to_mask(stance);
            nc++;
        }
    }
    if (lookahead) { /* py: _look_ahead(v_d, v, group, candidates); pick = _ranked(group, v)[0] */
        look_ahead(bank, s, v_d, v, turn, turn_cmd, ranked_nets[0], cand_rank, cand_net, cand_cmd, nc, stayed, d);
        free(heap);
        return;
    }
    free(heap);
    /* R4: every network would repeat a fall or a standstill here: unload, else brace */
    if (!all_down(unload) && !known_bad(s, x, unload)) {
        set_decision(d, unload, 0, SOURCE_BRACE, -1, s->failed_leg, 0);
        return;
    }
    set_decision(d, ALL_DOWN, 0, SOURCE_BRACE, -1, s->failed_leg, 0);
}

void policy_decide_turn(const RbfBank *bank, PolicyState *s, double v_d, double turn, const double x[RBF_NUM_LEGS], int stable,
                        double dx, PolicyDecision *d) {
    int j;
    if (bank->policy == BANK_POLICY_NEAREST) decide_nearest(bank, v_d, turn, x, d);
    else decide_adaptive(bank, s, v_d, turn, x, stable != 0, dx, d);
    /* py: (v_cmd, turn_cmd) = (v_d, turn) for nearest; (min(v_d, speed_limit(1, turn)), turn) for
     * a probe (six legs' cap); else _group(v_d, turn)[1:] (T2 of the group that decides) */
    if (bank->policy == BANK_POLICY_NEAREST) {
        d->v_cmd = v_d;
        d->turn_cmd = turn;
    } else if (d->source == SOURCE_PROBE) {
        d->v_cmd = py_min(v_d, speed_limit(1.0, turn));
        d->turn_cmd = turn;
    } else if (d->held) {
        /* T5: v_cmd and turn_cmd are the held ones, set by look_ahead */
    } else {
        int is_cell;
        (void)group_for(bank, s, v_d, turn, &d->v_cmd, &d->turn_cmd, &is_cell);
    }
    if (bank->policy == BANK_POLICY_LOOKAHEAD) {
        /* py: predict the state this command leads to (R7) */
        int ok[RBF_NUM_LEGS];
        double pdx;
        int hypothesis = d->source == SOURCE_PROBE ? 0 : s->failed_leg;
        leg_ok_for(hypothesis, ok);
        s->pred_stable = la_model_step(&s->model_state, to_mask(d->stance), d->v_cmd, ok, d->turn_cmd, &pdx, &s->pred);
        s->pred_failed = hypothesis;
        s->has_pred = 1;
        s->last_v = v_d;
        s->last_v_cmd = d->v_cmd;
    }
    if (d->source != SOURCE_PROBE && !d->spun) { /* T5: what the plant was last told to walk (T7's spin is not) */
        s->last_walk_v = d->v_cmd;
        s->last_walk_turn = d->turn_cmd;
    }
    s->last_turn = turn;
    s->last_turn_cmd = d->turn_cmd;
    /* py: self._last = (x, d.stance); counts; _n += 1 */
    s->has_last = 1;
    for (j = 0; j < RBF_NUM_LEGS; j++) {
        s->last_x[j] = x[j];
        s->last_command[j] = d->stance[j];
    }
    s->counts[d->source]++;
    s->counts[SOURCE_ALTERNATIVE] += d->alternative;
    s->decisions++;
}

void policy_decide(const RbfBank *bank, PolicyState *s, double v_d, const double x[RBF_NUM_LEGS], int stable, double dx,
                   PolicyDecision *d) {
    policy_decide_turn(bank, s, v_d, 0.0, x, stable, dx, d);
}
