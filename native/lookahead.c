/* See lookahead.h.  Each function names the lookahead.py code it repeats ("py:"). */
#include "lookahead.h"

#include <math.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

/* py: COMMANDS = sorted(all 64, key=(-legs down, bit pattern)) */
const int LA_COMMANDS[64] = {
    63, 31, 47, 55, 59, 61, 62, 15, 23, 27, 29, 30, 39, 43, 45, 46, 51, 53, 54, 57, 58, 60,
    7,  11, 13, 14, 19, 21, 22, 25, 26, 28, 35, 37, 38, 41, 42, 44, 49, 50, 52, 56, 3,  5,
    6,  9,  10, 12, 17, 18, 20, 24, 33, 34, 36, 40, 48, 1,  2,  4,  8,  16, 32, 0,
};

static const double HIP_X[LA_NUM_LEGS] = {LA_HIP_SPACING, 0.0, -LA_HIP_SPACING, -LA_HIP_SPACING, 0.0, LA_HIP_SPACING};

static int popcount6(int c) {
    int n = 0, j;
    for (j = 0; j < LA_NUM_LEGS; j++) n += c >> j & 1;
    return n;
}

/* py: not any(c[:3]) or not any(c[3:]) */
static int one_side_empty(int c) { return (c & 7) == 0 || (c & 56) == 0; }

/* ---- the failure memo: a dict keyed by the exact state ------------------------------------ */

typedef struct {
    unsigned gen; /* valid when equal to the work's generation */
    int depth;
    LaState state;
} LaEntry;

struct LaMemo {
    LaEntry *table;
    size_t cap; /* a power of two */
    size_t count;
    unsigned gen;
};
typedef struct LaMemo LaWorkMemo;

typedef struct {
    int used, leg, result;
    double v_d, vf, turn;
    LaState state;
} LaCacheEntry;

#define LA_CACHE_CAP ((size_t)1 << 17)

struct LaWork {
    struct LaMemo memo[3];
    LaCacheEntry *cache;
    size_t cache_count;
};

#define LA_INITIAL_CAP ((size_t)1 << 16) /* > NODE_BUDGET / load 1/2: no growth in practice */

LaWork *la_work_new(void) {
    LaWork *w = (LaWork *)calloc(1, sizeof(LaWork));
    int i;
    if (!w) return NULL;
    w->cache = (LaCacheEntry *)calloc(LA_CACHE_CAP, sizeof(LaCacheEntry));
    for (i = 0; i < 3; i++) {
        w->memo[i].table = (LaEntry *)calloc(LA_INITIAL_CAP, sizeof(LaEntry));
        w->memo[i].cap = LA_INITIAL_CAP;
    }
    if (!w->cache || !w->memo[0].table || !w->memo[1].table || !w->memo[2].table) {
        la_work_free(w);
        return NULL;
    }
    return w;
}

void la_work_free(LaWork *w) {
    if (!w) return;
    free(w->memo[0].table);
    free(w->memo[1].table);
    free(w->memo[2].table);
    free(w->cache);
    free(w);
}

LaMemo *la_work_memo(LaWork *w, int which) { return &w->memo[which]; }

/* Python's dict compares float keys with ==: -0.0 and 0.0 are one key.  Hash them alike. */
static uint64_t hash_state(const LaState *s) {
    uint64_t h = 1469598103934665603ULL;
    int j;
    for (j = 0; j < LA_NUM_LEGS; j++) {
        double d = s->leglim[j];
        uint64_t b;
        if (d == 0.0) d = 0.0;
        memcpy(&b, &d, sizeof b);
        h ^= b + 0x9e3779b97f4a7c15ULL + (h << 6) + (h >> 2);
        h *= 1099511628211ULL;
    }
    for (j = 0; j < LA_NUM_LEGS; j++) h = (h ^ (uint64_t)(s->stance[j] != 0)) * 1099511628211ULL;
    h ^= h >> 29;
    return h;
}

int la_same_state(const LaState *a, const LaState *b) {
    int j;
    for (j = 0; j < LA_NUM_LEGS; j++)
        if (!(a->leglim[j] == b->leglim[j]) || (a->stance[j] != 0) != (b->stance[j] != 0)) return 0;
    return 1;
}

static LaEntry *memo_slot(LaMemo *w, const LaState *s) {
    size_t mask = w->cap - 1, i = (size_t)hash_state(s) & mask;
    for (;;) {
        LaEntry *e = &w->table[i];
        if (e->gen != w->gen || la_same_state(&e->state, s)) return e;
        i = (i + 1) & mask;
    }
}

/* An empty memo (py: a new dict): a new generation of the table. */
static void memo_clear(LaMemo *w) {
    w->gen++;
    if (w->gen == 0) {
        memset(w->table, 0, w->cap * sizeof(LaEntry));
        w->gen = 1;
    }
    w->count = 0;
}

/* py: self.failed.get(state, 0) */
static int memo_get(LaMemo *w, const LaState *s) {
    LaEntry *e = memo_slot(w, s);
    return e->gen == w->gen ? e->depth : 0;
}

static void memo_grow(LaMemo *w) {
    size_t cap = w->cap * 2, i;
    LaEntry *old = w->table, *t = (LaEntry *)calloc(cap, sizeof(LaEntry));
    size_t old_cap = w->cap;
    if (!t) return; /* keep the old table; memo_set refuses to fill it completely */
    w->table = t;
    w->cap = cap;
    for (i = 0; i < old_cap; i++) {
        if (old[i].gen == w->gen) *memo_slot(w, &old[i].state) = old[i];
    }
    free(old);
}

/* py: self.failed[state] = depth */
static void memo_set(LaMemo *w, const LaState *s, int depth) {
    LaEntry *e = memo_slot(w, s);
    if (e->gen != w->gen) {
        if ((w->count + 1) * 2 > w->cap) {
            memo_grow(w);
            e = memo_slot(w, s);
            if (w->count + 2 > w->cap) return; /* out of memory and full: cannot happen within NODE_BUDGET */
        }
        e->gen = w->gen;
        e->state = *s;
        w->count++;
    }
    e->depth = depth;
}

/* ---- R9's cache of recovery results (pure: cleared when half full) ------------------------- */

static size_t cache_slot(LaWork *w, const LaState *st, double v_d, double vf, int leg, double turn) {
    uint64_t h = hash_state(st);
    double a = v_d == 0.0 ? 0.0 : v_d, b = vf == 0.0 ? 0.0 : vf, t = turn == 0.0 ? 0.0 : turn;
    uint64_t ba, bb, bt;
    size_t mask = LA_CACHE_CAP - 1, i;
    memcpy(&ba, &a, sizeof ba);
    memcpy(&bb, &b, sizeof bb);
    memcpy(&bt, &t, sizeof bt);
    h = (h ^ ba) * 1099511628211ULL;
    h = (h ^ bb) * 1099511628211ULL;
    h = (h ^ bt) * 1099511628211ULL;
    h = (h ^ (uint64_t)leg) * 1099511628211ULL;
    h ^= h >> 31;
    for (i = (size_t)h & mask;; i = (i + 1) & mask) {
        LaCacheEntry *e = &w->cache[i];
        if (!e->used || (e->leg == leg && e->v_d == v_d && e->vf == vf && e->turn == turn && la_same_state(&e->state, st))) return i;
    }
}

int la_cache_get(LaWork *w, const LaState *state, double v_d, double vf, int leg, double turn) {
    LaCacheEntry *e = &w->cache[cache_slot(w, state, v_d, vf, leg, turn)];
    return e->used ? e->result : -1;
}

void la_cache_set(LaWork *w, const LaState *state, double v_d, double vf, int leg, double turn, int result) {
    LaCacheEntry *e;
    if (w->cache_count * 2 >= LA_CACHE_CAP) {
        memset(w->cache, 0, LA_CACHE_CAP * sizeof(LaCacheEntry));
        w->cache_count = 0;
    }
    e = &w->cache[cache_slot(w, state, v_d, vf, leg, turn)];
    if (!e->used) w->cache_count++;
    e->used = 1;
    e->leg = leg;
    e->v_d = v_d;
    e->vf = vf;
    e->turn = turn;
    e->state = *state;
    e->result = result;
}

/* ---- the model (KinematicModel) ------------------------------------------------------------ */

int la_model_step(const LaState *state, int command, double v_d, const int leg_ok[LA_NUM_LEGS], double turn, double *dx,
                  LaState *next) {
    int cmd[LA_NUM_LEGS], j;
    double after[LA_NUM_LEGS];
    HexStepResult res;
    for (j = 0; j < LA_NUM_LEGS; j++) cmd[j] = command >> j & 1;
    /* py: self.transition(hip_x, max_leglim, leglim, stance, leg_ok, command, v_d, turn) */
    hex_transition_turn(HIP_X, LA_MAX_LEGLIM, state->leglim, state->stance, leg_ok, cmd, v_d, turn, &res, after);
    if (!res.stable) {
        *dx = 0.0;
        if (next != state) *next = *state;
        return 0;
    }
    *dx = res.dx;
    for (j = 0; j < LA_NUM_LEGS; j++) {
        next->leglim[j] = after[j];
        next->stance[j] = res.stance[j] != 0;
    }
    return 1;
}

void la_from_inputs(const double x[LA_NUM_LEGS], const int stance[LA_NUM_LEGS], LaState *out) {
    int j;
    for (j = 0; j < LA_NUM_LEGS; j++) {
        out->leglim[j] = x[j] * LA_MAX_LEGLIM; /* py: v * m */
        out->stance[j] = stance[j] != 0;
    }
}

int la_state_shows(const LaState *state, const double x[LA_NUM_LEGS]) {
    int j;
    for (j = 0; j < LA_NUM_LEGS; j++)
        if (!(state->leglim[j] / LA_MAX_LEGLIM == x[j])) return 0;
    return 1;
}

int la_horizon(double v, double turn, int cap, int cycles) {
    /* py: s = v * (1.0 - abs(turn)); cap for s <= 0; else min(cycles * (int(math.floor(1.0 / s)) + 2),
     * cap) (1.0 / s = inf included).  Without libm's floor: for an integer n, floor(q) < n
     * exactly when q < n, and below that bound q >= 0 truncates to floor(q) (a negative q,
     * impossible here, is rounded down by hand).  At turn 0, s = v * 1.0 = v exactly. */
    double s = v * (1.0 - fabs(turn)), q;
    int f;
    if (s <= 0.0) return cap;
    q = 1.0 / s;
    if (!(q < (double)(cap - 2))) return cap;
    f = (int)q;
    if ((double)f > q) f -= 1;
    return cycles * (f + 2) < cap ? cycles * (f + 2) : cap;
}

/* ---- the search (Search) ------------------------------------------------------------------- */

void la_search_init(LaSearch *s, LaMemo *work, double v_d, double v, const int leg_ok[LA_NUM_LEGS], LaPropose propose, void *ctx,
                    double turn) {
    int j;
    s->v_d = v_d;
    s->v = v;
    s->turn = turn;
    for (j = 0; j < LA_NUM_LEGS; j++) s->leg_ok[j] = leg_ok[j] != 0;
    s->propose = propose;
    s->ctx = ctx;
    s->budget = LA_NODE_BUDGET;
    s->max_horizon = LA_MAX_HORIZON;
    s->cycles = 1;
    s->memo = work;
    s->m = LA_MAX_LEGLIM;
    s->path = NULL;
    memo_clear(work);
}

/* py: Search._step */
static int search_step(LaSearch *s, const LaState *state, int c, double *dx, LaState *next) {
    s->budget -= 1;
    return la_model_step(state, c, s->v_d, s->leg_ok, s->turn, dx, next);
}

/* py: Search.good_commands: fills out, returns the count. */
static int good_commands(const LaSearch *s, const LaState *state, int out[64]) {
    /* py: a_left, a_right = 1 - turn, 1 + turn; need_x = v * a_x * m - DX_TOLERANCE * a_x * m (left
     * to right: at turn 0 both are the straight v * m - DX_TOLERANCE * m bit for bit) */
    double a_left = 1.0 - s->turn, a_right = 1.0 + s->turn;
    double need_left = s->v * a_left * s->m - LA_DX_TOLERANCE * a_left * s->m;
    double need_right = s->v * a_right * s->m - LA_DX_TOLERANCE * a_right * s->m;
    double key[64];
    int able[LA_NUM_LEGS], n = 0, k, j;
    for (j = 0; j < LA_NUM_LEGS; j++) able[j] = s->leg_ok[j] && state->leglim[j] >= (j < 3 ? need_left : need_right);
    for (k = 0; k < 64; k++) {
        int c = LA_COMMANDS[k], bad = 0;
        for (j = 0; j < LA_NUM_LEGS; j++)
            if ((c >> j & 1) && !able[j]) bad = 1;
        if (bad || one_side_empty(c)) continue;
        out[n++] = c;
    }
    /* py: out.sort(key=(-sum(c), sum(leglim[j] for lifted working legs))), stable.  The sum runs
     * left to right from 0 as CPython 3.11's sum() of floats does. */
    for (k = 0; k < n; k++) {
        double sum = 0.0;
        for (j = 0; j < LA_NUM_LEGS; j++)
            if (!(out[k] >> j & 1) && s->leg_ok[j]) sum = sum + state->leglim[j];
        key[k] = sum;
    }
    for (k = 1; k < n; k++) { /* stable insertion sort: move before strictly greater keys only */
        int c = out[k], pc = -popcount6(c), p = k;
        double kc = key[k];
        while (p > 0) {
            int pq = -popcount6(out[p - 1]);
            double kq = key[p - 1];
            if (!(pc < pq || (pc == pq && kc < kq))) break;
            out[p] = out[p - 1];
            key[p] = key[p - 1];
            p--;
        }
        out[p] = c;
        key[p] = kc;
    }
    return n;
}

/* py: Search.good: 1 and *next if the command makes a good step. */
static int good(LaSearch *s, const LaState *state, int c, LaState *next) {
    double dx;
    int stable = search_step(s, state, c, &dx, next);
    return stable && dx >= s->v - LA_DX_TOLERANCE;
}

/* py: Search.can_walk */
static int can_walk(LaSearch *s, const LaState *state, int n) {
    int order[64], count, first, k, prev;
    LaState nxt;
    if (n <= 0) return 1;
    if (memo_get(s->memo, state) >= n) return 0;
    first = s->propose ? s->propose(s->ctx, state) : -1;
    count = good_commands(s, state, order);
    if (first >= 0) {
        for (k = 0; k < count; k++) {
            if (order[k] == first) { /* py: order.remove(first); order.insert(0, first) */
                memmove(order + 1, order, sizeof(int) * (size_t)k);
                order[0] = first;
                break;
            }
        }
    }
    for (k = 0; k < count; k++) {
        if (s->budget <= 0) return 0;
        if (good(s, state, order[k], &nxt) && can_walk(s, &nxt, n - 1)) {
            if (s->path && n < LA_WAY_MAX) s->path[n] = order[k]; /* py: self.path[n] = c */
            return 1;
        }
    }
    if (s->budget > 0) { /* a search cut by the budget proves nothing */
        prev = memo_get(s->memo, state);
        memo_set(s->memo, state, prev > n ? prev : n); /* py: max(self.failed.get(state, 0), n) */
    }
    return 0;
}

/* py: Search.walk_from: the command or -1; *how LA_NETWORK or LA_PLAN. */
static int walk_from(LaSearch *s, const LaState *state, const int *cands, int ncand, LaAccept accept, void *actx, int *how) {
    int h = la_horizon(s->v, s->turn, s->max_horizon, s->cycles) - 1, tried[64], order[64], count, k;
    LaState nxt;
    memset(tried, 0, sizeof tried);
    for (k = 0; k < ncand; k++) {
        tried[cands[k]] = 1;
        if (good(s, state, cands[k], &nxt) && can_walk(s, &nxt, h) && (!accept || accept(actx, state, cands[k], &nxt))) {
            *how = LA_NETWORK;
            return cands[k];
        }
    }
    count = good_commands(s, state, order);
    for (k = 0; k < count; k++) {
        if (tried[order[k]] || s->budget <= 0) continue;
        if (good(s, state, order[k], &nxt) && can_walk(s, &nxt, h) && (!accept || accept(actx, state, order[k], &nxt))) {
            *how = LA_PLAN;
            return order[k];
        }
    }
    return -1;
}

typedef struct {
    int command;
    double key; /* -dx */
    LaState next;
} LaMove;

/* py: Search._stable_moves: fills out (furthest first, then COMMANDS order), returns the count. */
static int stable_moves(LaSearch *s, const LaState *state, LaMove out[64]) {
    int n = 0, k, p;
    for (k = 0; k < 64; k++) {
        int c = LA_COMMANDS[k];
        double dx;
        LaMove mv;
        if (one_side_empty(c) || s->budget <= 0) continue;
        if (!search_step(s, state, c, &dx, &mv.next) || la_same_state(&mv.next, state)) continue;
        mv.command = c;
        mv.key = -dx;
        /* py: out.sort() on (-dx, index, ...): stable insertion by -dx */
        p = n;
        while (p > 0 && mv.key < out[p - 1].key) {
            out[p] = out[p - 1];
            p--;
        }
        out[p] = mv;
        n++;
    }
    return n;
}

/* py: Search._reaches */
static int reaches(LaSearch *s, const LaState *state, int depth) {
    LaMove moves[64];
    int n, k, how;
    if (walk_from(s, state, NULL, 0, NULL, NULL, &how) >= 0) return 1;
    if (depth <= 0 || s->budget <= 0) return 0;
    n = stable_moves(s, state, moves);
    for (k = 0; k < n; k++)
        if (reaches(s, &moves[k].next, depth - 1)) return 1;
    return 0;
}

int la_walk_from(LaSearch *s, const LaState *state, int *how) { return walk_from(s, state, NULL, 0, NULL, NULL, how); }

int la_walk_from_accept(LaSearch *s, const LaState *state, LaAccept accept, void *actx, int *how) {
    return walk_from(s, state, NULL, 0, accept, actx, how);
}

int la_reaches(LaSearch *s, const LaState *state, int depth) { return reaches(s, state, depth); }

typedef struct {
    LaState state;
    int depth;
    int parent, command, move; /* the entry it was reached from (-1 at the start) and by which step (command, move index) */
} LaEscapeNode;

int la_escape(LaWork *work, const LaState *state, double v, double turn, const int leg_ok[LA_NUM_LEGS], int max_horizon, int cycles,
              double *turn_out) {
    /* py: turns = (turn,) + tuple(k for k in (1.0, -1.0) if k != turn) */
    static const long checks[1] = {LA_ESCAPE_BUDGET};
    double moves[3][2];
    int n = 0, t, m = 0, c;
    moves[n][0] = v;
    moves[n++][1] = turn;
    for (t = 0; t < 2; t++) {
        double spin = t == 0 ? 1.0 : -1.0;
        if (spin == turn) continue;
        moves[n][0] = v;
        moves[n++][1] = spin;
    }
    c = la_escape_by(work, state, v, turn, leg_ok, (const double(*)[2])moves, n, checks, 1, max_horizon, cycles, &m, NULL);
    if (c >= 0) *turn_out = moves[m][1];
    return c;
}

typedef char la_way_fits[LA_WAY_MAX >= LA_ESCAPE_DEPTH + LA_TURN_HORIZON ? 1 : -1]; /* way_steps never truncates */

/* py: _walk_steps(walk, path, h): a check's good walk (walk, then path[h] .. path[1]) appended to
 * out, move -1 */
static void walk_steps(int walk, const int *path, int h, LaWay *out) {
    int q;
    if (out->n < LA_WAY_MAX) {
        out->command[out->n] = walk;
        out->move[out->n++] = -1;
    }
    for (q = h; q >= 1 && out->n < LA_WAY_MAX; q--) {
        out->command[out->n] = path[q];
        out->move[out->n++] = -1;
    }
}

/* py: _check_search(model, v, turn, leg_ok, max_horizon, cycles): the search of la_escape_by's and
 * la_renew_walk's checks (memo 0), its path kept in path */
static void check_search_init(LaSearch *goal, LaWork *work, double v, double turn, const int leg_ok[LA_NUM_LEGS], int max_horizon,
                              int cycles, int *path) {
    la_search_init(goal, la_work_memo(work, 0), v, v, leg_ok, NULL, NULL, turn);
    goal->max_horizon = max_horizon;
    goal->cycles = cycles;
    goal->path = path;
}

/* py: _way_steps(queue, i, command, move, walk, path, h): the way to queue entry i's state and its
 * last step, then the check's walk (walk, then path[h] .. path[1]) */
static void way_steps(const LaEscapeNode *queue, size_t i, int command, int move, int walk, const int *path, int h, LaWay *out) {
    int rc[LA_WAY_MAX], rm[LA_WAY_MAX], n = 0, q;
    rc[n] = command;
    rm[n++] = move;
    while (i > 0 && n < LA_WAY_MAX) {
        rc[n] = queue[i].command;
        rm[n++] = queue[i].move;
        i = (size_t)queue[i].parent;
    }
    out->n = 0;
    for (q = n - 1; q >= 0; q--) { /* py: way.reverse() */
        out->command[out->n] = rc[q];
        out->move[out->n++] = rm[q];
    }
    walk_steps(walk, path, h, out);
}

/* py: _escape_pass(model, state, leg_ok, moves, check, goal, h): one pass of la_escape_by with
 * checks of check model steps; the command of the way's first step (-1: none) */
static int escape_pass(LaWork *work, const LaState *state, const int leg_ok[LA_NUM_LEGS], const double moves[][2], int nmoves, long check,
                       LaSearch *goal, int h, LaEscapeNode *queue, int *move_out, LaWay *way_out) {
    int t, k, n, how, result = -1;
    long left = LA_ESCAPE_NODE_BUDGET;
    size_t head = 0, tail = 0, seen_count = 1;
    LaMemo *seen = la_work_memo(work, 1);
    LaSearch moves_search;
    LaMove found[64];
    /* py: seen = {state} (memo 1 emptied: depth 1 = seen) */
    memo_clear(seen);
    memo_set(seen, state, 1);
    queue[tail].state = *state;
    queue[tail].depth = 0;
    queue[tail].parent = -1;
    tail++;
    while (head < tail) {
        LaEscapeNode node = queue[head++];
        if (node.depth >= LA_ESCAPE_DEPTH) break;
        for (t = 0; t < nmoves; t++) {
            la_search_init(&moves_search, la_work_memo(work, 2), moves[t][0], moves[t][0], leg_ok, NULL, NULL, moves[t][1]);
            n = stable_moves(&moves_search, &node.state, found);
            left -= LA_NODE_BUDGET - moves_search.budget;
            for (k = 0; k < n; k++) {
                long b0;
                int walk;
                if (memo_get(seen, &found[k].next) >= 1) continue;
                if (seen_count >= LA_ESCAPE_STATES || left <= 0) return -1;
                memo_set(seen, &found[k].next, 1);
                seen_count++;
                b0 = left < check ? left : check; /* py: min(check, left) */
                goal->budget = b0;
                walk = walk_from(goal, &found[k].next, NULL, 0, NULL, NULL, &how);
                left -= b0 - goal->budget;
                if (walk >= 0) { /* py: steps = _way_steps(...); steps[0] + (steps,) */
                    LaWay way;
                    way_steps(queue, head - 1, found[k].command, t, walk, goal->path, h, &way);
                    result = way.command[0];
                    *move_out = way.move[0];
                    if (way_out) *way_out = way;
                    return result;
                }
                /* seen_count <= LA_ESCAPE_STATES - 1 here, and tail < seen_count: room in the queue */
                queue[tail].state = found[k].next;
                queue[tail].depth = node.depth + 1;
                queue[tail].parent = (int)(head - 1);
                queue[tail].command = found[k].command;
                queue[tail].move = t;
                tail++;
            }
        }
    }
    return result;
}

int la_escape_by(LaWork *work, const LaState *state, double v, double turn, const int leg_ok[LA_NUM_LEGS],
                 const double moves[][2], int nmoves, const long *checks, int nchecks, int max_horizon, int cycles, int *move_out,
                 LaWay *way_out) {
    int h, q, result = -1, path[LA_WAY_MAX];
    LaEscapeNode *queue = (LaEscapeNode *)malloc(sizeof(LaEscapeNode) * (size_t)LA_ESCAPE_STATES);
    LaSearch goal;
    if (!queue) return -1; /* cannot happen: 0.8 MB */
    /* py: one search for every check: what it shows unable to walk holds for all */
    check_search_init(&goal, work, v, turn, leg_ok, max_horizon, cycles, path);
    h = la_horizon(v, turn, max_horizon, cycles) - 1;
    for (q = 0; q < nchecks && result < 0; q++) /* py: for check in checks: the next pass where none was found */
        result = escape_pass(work, state, leg_ok, moves, nmoves, checks[q], &goal, h, queue, move_out, way_out);
    free(queue);
    return result;
}

int la_renew_walk(LaWork *work, const LaState *state, double v, double turn, const int leg_ok[LA_NUM_LEGS], long check, int max_horizon,
                  int cycles, LaWay *way_out) {
    int how, walk, path[LA_WAY_MAX];
    LaSearch goal;
    check_search_init(&goal, work, v, turn, leg_ok, max_horizon, cycles, path);
    goal.budget = check;
    walk = walk_from(&goal, state, NULL, 0, NULL, NULL, &how);
    if (walk < 0) return 0;
    way_out->n = 0;
    walk_steps(walk, path, la_horizon(v, turn, max_horizon, cycles) - 1, way_out);
    return 1;
}

/* py: Search._recovery(state, first): the first step of the shortest recovery whose step first
 * accepts (NULL: any), *how = LA_RECOVER; or -1 */
static int recovery(LaSearch *s, const LaState *state, LaAccept first, void *fctx, int *how) {
    LaMove moves[64];
    int depth, n, k;
    for (depth = 1; depth <= LA_RECOVERY_DEPTH; depth++) { /* shortest recovery first */
        n = stable_moves(s, state, moves);
        for (k = 0; k < n; k++) {
            if ((!first || first(fctx, state, moves[k].command, &moves[k].next)) && reaches(s, &moves[k].next, depth - 1)) {
                *how = LA_RECOVER;
                return moves[k].command;
            }
        }
    }
    return -1;
}

/* py: Search.choose(state, candidates, accept, safe): with safe, first a good step it accepts,
 * then the shortest recovery whose first step it accepts, then as la_choose */
int la_choose_safe(LaSearch *s, const LaState *state, const int *candidates, int ncandidates, LaAccept accept, void *actx,
                   LaAccept safe, void *sctx, int *how) {
    int found = walk_from(s, state, candidates, ncandidates, safe, sctx, how);
    if (found < 0) found = recovery(s, state, safe, sctx, how);
    if (found >= 0) return found;
    return la_choose(s, state, candidates, ncandidates, accept, actx, how);
}

int la_choose(LaSearch *s, const LaState *state, const int *candidates, int ncandidates, LaAccept accept, void *actx, int *how) {
    int found;
    if (accept) { /* py: with accept, a good step it accepts is looked for first */
        found = walk_from(s, state, candidates, ncandidates, accept, actx, how);
        if (found >= 0) return found;
    }
    found = walk_from(s, state, candidates, ncandidates, NULL, NULL, how);
    if (found >= 0) return found;
    return recovery(s, state, NULL, NULL, how);
}
