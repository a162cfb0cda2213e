/* The look-ahead of the "lookahead" bank policy: the twin of gait_controller/lookahead.py.
 *
 * The controller steps a model of the plant before it commands: the plant's own transition
 * function (hexapod_plant.c, hex_transition_turn at the decision's turn: the native plant steps with
 * the same code) with the
 * geometry the bank was trained against (hip_spacing 12, max_leglim 10, KinematicModel's
 * defaults).  Search repeats lookahead.Search line by line: good_commands and its stable order,
 * good_commands' per-side travel (need_left, need_right), can_walk with its failure memo (keyed by the exact state: == on the doubles, as a Python dict of
 * float tuples) and the NODE_BUDGET model steps per decision (every model step counts, the
 * budget checks sit where the Python has them), walk_from, choose with its recovery,
 * _stable_moves and _reaches.  Commands are 6-bit masks (bit j = leg j + 1 down).
 */
#ifndef HEXGAIT_LOOKAHEAD_H
#define HEXGAIT_LOOKAHEAD_H

#include "hexapod_plant.h"

#define LA_NUM_LEGS HEX_NUM_LEGS
#define LA_DX_TOLERANCE 1e-9   /* lookahead.DX_TOLERANCE */
#define LA_MAX_HORIZON 12      /* lookahead.MAX_HORIZON */
#define LA_TURN_HORIZON 48     /* lookahead.TURN_HORIZON (rule T6) */
#define LA_TURN_CYCLES 2       /* lookahead.TURN_CYCLES (rule T6) */
#define LA_NODE_BUDGET 20000   /* lookahead.NODE_BUDGET */
#define LA_RECOVERY_DEPTH 2    /* lookahead.RECOVERY_DEPTH */
#define LA_ESCAPE_DEPTH 5          /* lookahead.ESCAPE_DEPTH (rule T7) */
#define LA_ESCAPE_STATES 10000     /* lookahead.ESCAPE_STATES */
#define LA_ESCAPE_BUDGET 2000      /* lookahead.ESCAPE_BUDGET */
/* T10's budgets and the searches' total.  The shipped builds take them as written; a test build
 * may scale them down (-DLA_ENTRY_BUDGET=... with the Python constants patched alike:
 * tests/test_native_turning_policy.py), so that its open-loop comparison meets the budgets' edges
 * at a tenth of the cost. */
#ifndef LA_ENTRY_BUDGET
#define LA_ENTRY_BUDGET 100000      /* lookahead.ENTRY_BUDGET (rule T10's checks) */
#endif
#ifndef LA_ENTRY_RETRY_BUDGET
#define LA_ENTRY_RETRY_BUDGET 10000 /* lookahead.ENTRY_RETRY_BUDGET (rule T10's second pass) */
#endif
#ifndef LA_ESCAPE_NODE_BUDGET
#define LA_ESCAPE_NODE_BUDGET 1000000L /* lookahead.ESCAPE_NODE_BUDGET */
#endif
#define LA_HIP_SPACING 12.0    /* KinematicModel(transition) defaults */
#define LA_MAX_LEGLIM 10.0
#define LA_ALL_DOWN 63

/* A model state: leglim in units and stance, exactly as the plant keeps them. */
typedef struct {
    double leglim[LA_NUM_LEGS];
    int stance[LA_NUM_LEGS]; /* 0 or 1 */
} LaState;

/* Search how: who chose the command. */
enum { LA_NETWORK = 0, LA_PLAN = 1, LA_RECOVER = 2 };

/* A search's failure memo (a table reused per search: a new generation is an empty dict). */
typedef struct LaMemo LaMemo;

/* The per-instance work space (allocated once per controller instance, reused per decision):
 * the memo of the decision's search, the memo of the nested R9 recovery searches, and R9's
 * cache of recovery results (policy._recover_memo: a pure cache, not FMU state). */
typedef struct LaWork LaWork;
LaWork *la_work_new(void);
void la_work_free(LaWork *w);
/* 0: the decision's search (and R10's probe), 1: R9's _has_tolerant_step search, 2: R9's
 * recovery searches (_recoverable), which never nest further */
LaMemo *la_work_memo(LaWork *w, int which);
/* R9 cache: 1/0 when (state, v_d, vf, leg, turn) is known, -1 when not; leg 0 keys
 * _has_tolerant_step's ("step", state, v_d, v, turn) with vf = v. */
int la_cache_get(LaWork *w, const LaState *state, double v_d, double vf, int leg, double turn);
void la_cache_set(LaWork *w, const LaState *state, double v_d, double vf, int leg, double turn, int result);

/* The network's command at a state (a mask), or -1 (py: propose(state) is None). */
typedef int (*LaPropose)(void *ctx, const LaState *state);
/* py: accept(state, command, next state) of walk_from/choose. */
typedef int (*LaAccept)(void *ctx, const LaState *from, int command, const LaState *to);

typedef struct {
    double v_d, v;
    double turn; /* the turn the model steps at (py: Search.turn, the decision's turn_cmd) */
    int leg_ok[LA_NUM_LEGS];
    LaPropose propose; /* may be NULL */
    void *ctx;
    long budget;
    int max_horizon; /* py: Search.max_horizon (LA_MAX_HORIZON; LA_TURN_HORIZON in rule T6) */
    int cycles;      /* py: Search.cycles (1; LA_TURN_CYCLES in rule T6) */
    LaMemo *memo;
    double m;
    int *path; /* py: Search.path: can_walk's good walk found, its command at each depth (NULL: not kept) */
} LaSearch;

/* py: escape_by's steps: the whole way, then the good walk of the horizon its check found from the
 * way's end; move[i] the index of the step's move, -1 for the walk's steps (at the search's goal).
 * At most LA_ESCAPE_DEPTH + LA_TURN_HORIZON steps. */
#define LA_WAY_MAX 64
typedef struct {
    int n;
    int command[LA_WAY_MAX];
    int move[LA_WAY_MAX];
} LaWay;

/* lookahead.COMMANDS: most legs down first, then by the bit pattern. */
extern const int LA_COMMANDS[64];

/* py: KinematicModel.step(state, command, v_d, leg_ok, turn): stable?; dx and next (after a fall
 * the state itself, dx 0.0).  next may alias state.  The model steps hex_transition_turn (turn 0:
 * the straight step, operation for operation). */
int la_model_step(const LaState *state, int command, double v_d, const int leg_ok[LA_NUM_LEGS], double turn, double *dx,
                  LaState *next);

/* py: KinematicModel.from_inputs(x, stance) */
void la_from_inputs(const double x[LA_NUM_LEGS], const int stance[LA_NUM_LEGS], LaState *out);

/* py: tuple(u / m for u in state[0]) == x */
int la_state_shows(const LaState *state, const double x[LA_NUM_LEGS]);

/* py: Search(model, v_d, v, leg_ok, propose, turn): a fresh search (budget, empty memo). */
void la_search_init(LaSearch *s, LaMemo *memo, double v_d, double v, const int leg_ok[LA_NUM_LEGS], LaPropose propose, void *ctx,
                    double turn);

/* py: Search.choose(state, candidates, accept): the command (mask) and *how, or -1 (None);
 * accept may be NULL. */
int la_choose(LaSearch *s, const LaState *state, const int *candidates, int ncandidates, LaAccept accept, void *actx, int *how);
/* py: Search.choose(state, candidates, accept, safe): first a good step safe accepts, then the
 * shortest recovery whose first step safe accepts, then as la_choose. */
int la_choose_safe(LaSearch *s, const LaState *state, const int *candidates, int ncandidates, LaAccept accept, void *actx,
                   LaAccept safe, void *sctx, int *how);

/* py: Search.walk_from(state) (no candidates, no accept): the command or -1. */
int la_walk_from(LaSearch *s, const LaState *state, int *how);

/* py: Search.walk_from(state, (), accept) */
int la_walk_from_accept(LaSearch *s, const LaState *state, LaAccept accept, void *actx, int *how);

/* py: Search.reaches(state, depth) */
int la_reaches(LaSearch *s, const LaState *state, int depth);

/* py: lookahead.escape(model, state, v, turn, leg_ok, max_horizon, cycles) (rules T7, T9): the first
 * step of the shortest way out of a trap, its command returned (-1: none) and its turn in
 * *turn_out.  Uses the work's memos 0 (the checks), 1 (the states seen) and 2 (the moves). */
int la_escape(LaWork *work, const LaState *state, double v, double turn, const int leg_ok[LA_NUM_LEGS], int max_horizon, int cycles,
              double *turn_out);

/* py: lookahead.escape_by(model, state, v, turn, leg_ok, moves, checks, max_horizon, cycles)
 * (rules T7, T9, T10): the first step of the shortest way, each step at one of the nmoves (speed, turn)
 * moves, to a good walk at (v, turn); its command returned (-1: none) and its move's index in
 * *move_out, and where way_out is not NULL its steps (py: the result's third item).  One pass per
 * check budget of checks[0 .. nchecks - 1], the next only where a pass found none.  Memos as
 * la_escape's. */
int la_escape_by(LaWork *work, const LaState *state, double v, double turn, const int leg_ok[LA_NUM_LEGS],
                 const double moves[][2], int nmoves, const long *checks, int nchecks, int max_horizon, int cycles, int *move_out,
                 LaWay *way_out);

/* py: lookahead.renew_walk(model, state, v, turn, leg_ok, check, max_horizon, cycles) (rule T10's
 * renewal of a kept walk): 1 and the good walk of the horizon found from state by one search of at
 * most check model steps in *way_out (every move -1), or 0.  Uses the work's memo 0. */
int la_renew_walk(LaWork *work, const LaState *state, double v, double turn, const int leg_ok[LA_NUM_LEGS], long check, int max_horizon,
                  int cycles, LaWay *way_out);

/* py: state != other (== on the doubles) */
int la_same_state(const LaState *a, const LaState *b);

/* py: horizon(v, turn, cap, cycles) */
int la_horizon(double v, double turn, int cap, int cycles);

#endif
