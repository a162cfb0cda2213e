/* GaitController.fmu in C: the trained bank's RBF networks, and online learning, behind the FMI
 * interface of DESIGN 4, doing what fmu_src/hexgait_controller_fmu.py does.
 *
 * Timing (DESIGN 5): in the doStep that starts at gait boundary k*T the controller reads v_d,
 * leglim_1..6 and the stable/dx of the step just walked, and decides the strokes p_1..p_6 of gait
 * step k+1 with the bank's policy (gait_policy.c, the twin of gait_controller/policy.py):
 * "nearest" (banks without a policy: the network trained nearest to v_d, the slower one on a
 * tie), "adaptive" (rules R1-R6, failed-leg inference, fall memory) or "lookahead" (the bank
 * `hexgait build` makes: adaptive plus R7-R8, the commands vetted on the plant's own transition,
 * lookahead.c); v_d = 0 means stand still, all legs down.  A bank naming any other policy is refused at
 * fmi2ExitInitializationMode, naming it.  The policy's memory is part of the FMU state.  The
 * strokes show from the end of that doStep on and are held in every other doStep.  At each boundary k > 0
 * it first shows the Eq. 13 reward of the previous decision, from the stable and dx inputs.
 *
 * The turn input (kappa in [-1, 1], read with v_d at the boundary) goes to the policy: it picks
 * the six-legged networks trained at the nearest turn, caps the speed so that the faster side's
 * stride can be held, and its look-ahead's model steps the turning plant.  With each decision it
 * shows v_cmd (the speed the plant is to walk at: v_d, or the policy's cap), turn_cmd (the turn
 * the plant is to walk at) and decided_by.  Before deciding it checks DESIGN 5's handshake: a
 * connected applied input (not -1) must be the decision shown since boundary k-1 (at boundary 0:
 * no step yet).  A hip_spacing or
 * max_leglim other than the bank's geometry (the look-ahead's model, lookahead.c, has it built in:
 * LA_HIP_SPACING, LA_MAX_LEGLIM) unless learning = true.  Texts as in the pythonfmu slave.
 *
 * learning = true: online reinforcement learning from scratch with rbf_learner.c, the twin of the
 * Python learner core: two random rules from random.Random(seed), and at each boundary k > 0 the
 * previous decision is first credited with the Eq. 13 reward of the stable and dx inputs, then
 * the next one is made.  The decisions equal `hexgait train --vd V --seed S` step by step.
 * Limits of the native build: at most LEARNER_MAX_RULES rules (a doStep that would need more is
 * refused), and only the learner constants rbf_learner.c implements (paper mode; any other
 * LearnerParams field must keep its default, see learner_defaults.h), else learning is refused.
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "gait_controller_fmu.h"
#include "fmu_libm.h"
#include "GaitController_variables.h"
#include "gait_policy.h"
#include "gait_reward.h"
#include "rbf_learner.h"
#include "rbf_network.h"


const VarInfo *const CONTROLLER_VARS = VARIABLES;
const int CONTROLLER_NUM_VARS = NUM_VARIABLES;

#define BANK_RESOURCE "gait_bank.json"

#define NOT_CONNECTED (-1) /* the applied input's default: no plant reports back, no late-command check */
#define BANK_HIP_SPACING 12.0 /* bank.TRAINED_HIP_SPACING, TRAINED_MAX_LEGLIM: the geometry every bank is trained on */
#define BANK_MAX_LEGLIM 10.0

/* py: DECIDED_BY, indexed by the policy's decision source (SOURCE_*; alternative is no source) */
static const int DECIDED_BY[SOURCE_COUNTS] = {1, 4, 0, -1, 2, 3, 5};
#define DECIDED_BY_STAND 0
#define DECIDED_BY_NETWORK 1

static const int VR_P[RBF_NUM_LEGS] = {VR_p_1, VR_p_2, VR_p_3, VR_p_4, VR_p_5, VR_p_6};
static const int VR_LEGLIM[RBF_NUM_LEGS] = {VR_leglim_1, VR_leglim_2, VR_leglim_3, VR_leglim_4, VR_leglim_5, VR_leglim_6};

void controller_instantiate(Instance *inst, const char *resource_dir) {
    const char *dir = resource_dir ? resource_dir : ".";
    const char *libm_error = fmu_libm_load(); /* NULL unless built to find libm at run time and it is not there */
    char *path;
    RbfBank *bank;
    if (libm_error) {
        strncpy(inst->resource_error, libm_error, sizeof inst->resource_error - 1);
        inst->resource_error[sizeof inst->resource_error - 1] = '\0';
        return;
    }
    path = (char *)malloc(strlen(dir) + sizeof("/" BANK_RESOURCE));
    bank = (RbfBank *)calloc(1, sizeof(RbfBank));
    if (!path || !bank) {
        free(path);
        free(bank);
        strcpy(inst->resource_error, "out of memory while loading the weights resource");
        return;
    }
    sprintf(path, "%s/%s", dir, BANK_RESOURCE);
    if (rbf_bank_load(path, BANK_RESOURCE, bank, inst->resource_error, (int)sizeof inst->resource_error) != 0) {
        free(bank);
    } else {
        inst->resources = bank;
        fmu_info(inst, "loaded %d networks from %s", bank->count, path);
    }
    free(path);
}

void controller_free_resources(Instance *inst) {
    if (inst->resources) {
        rbf_bank_free((RbfBank *)inst->resources);
        free(inst->resources);
        inst->resources = NULL;
    }
}

int controller_exit_initialization(Instance *inst, char *buf, size_t size) {
    ControllerState *s = (ControllerState *)inst->state;
    const RbfBank *bank = (const RbfBank *)inst->resources;
    s->has_last = 0;
    s->learning = 0;
    policy_reset(&s->policy);
    if (!s->c.iv[VR_learning] && (s->c.r[VR_hip_spacing] != BANK_HIP_SPACING || s->c.r[VR_max_leglim] != BANK_MAX_LEGLIM)) {
        /* py: geometry_refusal */
        char hv[40], mv[40], bh[40], bm[40];
        snprintf(buf, size,
                 "geometry hip_spacing = %s, max_leglim = %s refused: the bank was trained on hip_spacing = %s, max_leglim = %s, "
                 "and its networks and the look-ahead's model of the plant hold only for that geometry; use a plant with it (and "
                 "these parameters at their defaults)",
                 fmu_repr(s->c.r[VR_hip_spacing], hv), fmu_repr(s->c.r[VR_max_leglim], mv), fmu_repr(BANK_HIP_SPACING, bh),
                 fmu_repr(BANK_MAX_LEGLIM, bm));
        return 1;
    }
    if (s->c.iv[VR_learning]) {
        /* py: GaitLearner(self.params, SeededRandom(seed)), params of the bank's first network */
        const RbfLearnerParams *params = &bank->networks[0].params;
        if (params->unsupported[0]) {
            snprintf(buf, size, "learning = True refused: the bank's learner constants include %s, which the native learner "
                                "does not implement; use the pythonfmu GaitController.fmu (hexgait build) for this bank",
                     params->unsupported);
            return 1;
        }
        learner_init(&s->learner, params, (long long)s->c.iv[VR_seed]);
        s->learning = 1;
        fmu_info(inst, "GaitController: learning from scratch, seed %d", s->c.iv[VR_seed]);
    }
    return 0;
}

int controller_do_step(Instance *inst, int starts, int ends, long long k, char *buf, size_t size) {
    ControllerState *s = (ControllerState *)inst->state;
    const RbfBank *bank = (const RbfBank *)inst->resources;
    double x[RBF_NUM_LEGS], v_d, v_cmd, turn = s->c.r[VR_turn], turn_cmd;
    int out[RBF_NUM_LEGS], j, rules, decided_by;
    (void)ends;
    if (!starts) return 0; /* hold */
    if (s->c.iv[VR_applied] != NOT_CONNECTED && (k == 0 || s->c.iv[VR_applied] != s->c.iv[VR_decisions])) {
        /* py: DESIGN 5's handshake, late_command_refusal: at boundary k >= 1 the plant reports the
         * decision shown since boundary k-1; at boundary 0 it has not stepped yet */
        if (k == 0)
            snprintf(buf, size,
                     "late command at gait boundary 0: the plant's applied = %d, but no gait step can have ended before the first "
                     "decision (its start value is -1): the plant was stepped before the controller, or the master did not pass "
                     "the plant's start outputs on; use h <= T/2 with Jacobi, or Gauss-Seidel with the controller stepped first, "
                     "and pass every output on before the first step", s->c.iv[VR_applied]);
        else
            snprintf(buf, size,
                     "late command at gait boundary %lld: the plant's applied = %d, but the decision it had to carry out in the "
                     "gait step just ended is number %d: the master delivered the command one macro step late (Jacobi with "
                     "h = T, or Gauss-Seidel with the plant stepped first); use h <= T/2 with Jacobi, or Gauss-Seidel with the "
                     "controller stepped first", k, s->c.iv[VR_applied], s->c.iv[VR_decisions]);
        return 1;
    }
    v_d = s->c.r[VR_v_d];
    for (j = 0; j < RBF_NUM_LEGS; j++) x[j] = s->c.r[VR_LEGLIM[j]];
    if (s->learning && v_d != 0.0 && learner_would_outgrow(&s->learner, x)) {
        snprintf(buf, size, "online learning needs more than %d rules, the native limit; use the pythonfmu GaitController.fmu "
                            "(hexgait build) for longer learning runs", LEARNER_MAX_RULES);
        return 1; /* refused before anything changed */
    }
    if (s->has_last) {
        RewardTerms terms;
        double r;
        reward_terms_paper(&terms);
        r = reward_eq13(&terms, s->c.iv[VR_stable], s->c.r[VR_dx], s->last_v_d, s->last_stance);
        s->c.r[VR_reward] = r;
        if (s->learning && s->learner.has_pending) learner_reinforce(&s->learner, r);
    }
    if (v_d == 0.0 && s->learning) {
        for (j = 0; j < RBF_NUM_LEGS; j++) out[j] = 1; /* stand still: all legs down */
        rules = s->learner.rule_count;
        v_cmd = 0.0;
        turn_cmd = turn;
        decided_by = DECIDED_BY_STAND;
    } else if (s->learning) {
        learner_decide(&s->learner, x, out);
        rules = s->learner.rule_count;
        v_cmd = v_d;
        turn_cmd = turn;
        decided_by = DECIDED_BY_NETWORK;
    } else {
        /* py: self.policy.decide(v_d, x, stable, dx, turn); v_d = 0 stands still inside the policy,
         * which still updates its memory (R2, R4) from the step just walked */
        PolicyDecision d;
        policy_decide_turn(bank, &s->policy, v_d, turn, x, s->c.iv[VR_stable], s->c.r[VR_dx], &d);
        for (j = 0; j < RBF_NUM_LEGS; j++) out[j] = d.stance[j];
        rules = d.rule_count;
        v_cmd = d.v_cmd;
        turn_cmd = d.turn_cmd;
        decided_by = DECIDED_BY[d.source];
    }
    s->has_last = 1;
    s->last_v_d = v_d;
    for (j = 0; j < RBF_NUM_LEGS; j++) {
        s->last_stance[j] = out[j];
        s->c.iv[VR_P[j]] = out[j];
    }
    s->c.iv[VR_rule_count] = rules;
    s->c.r[VR_v_cmd] = v_cmd;
    s->c.r[VR_turn_cmd] = turn_cmd;
    s->c.iv[VR_decided_by] = decided_by;
    s->c.iv[VR_decisions] = (int)(k + 1);
    return 0;
}
