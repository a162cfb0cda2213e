/* The controller model of gait_controller_fmu.c as callables, with its state.
 *
 * GaitController.fmu binds them to the hooks of fmu_common.h one to one (gait_controller_hooks.c); HexapodWalk.fmu
 * (hexapod_walk_fmu.c) holds a ControllerState inside its own state and couples these calls with
 * the plant's (hexapod_plant_fmu.h), so that the one-file system runs the very code of the pair.
 * The Instance passed in has `state` pointing at a ControllerState (its CommonState's values
 * indexed by GaitController's value references) and `resources` at the loaded bank.
 */
#ifndef HEXGAIT_GAIT_CONTROLLER_FMU_H
#define HEXGAIT_GAIT_CONTROLLER_FMU_H

#include "fmu_common.h"
#include "gait_policy.h"
#include "rbf_learner.h"

typedef struct {
    CommonState c;
    int has_last;                     /* a decision is being carried out */
    double last_v_d;                  /* its v_d ... */
    int last_stance[RBF_NUM_LEGS];    /* ... and strokes: the next reward belongs to it (DESIGN 5) */
    int learning;                     /* the learner below is in use */
    RbfLearner learner;
    PolicyState policy;               /* the bank policy's memory (learning = false), the lookahead's
                                         model state and prediction included (pointer-free) */
} ControllerState;

extern const VarInfo *const CONTROLLER_VARS; /* GaitController's variable table (value reference = index) */
extern const int CONTROLLER_NUM_VARS;

/* The fmu_common.h hooks of GaitController.fmu, under their own names. */
void controller_instantiate(Instance *inst, const char *resource_dir);
void controller_free_resources(Instance *inst);
int controller_exit_initialization(Instance *inst, char *buf, size_t size);
int controller_do_step(Instance *inst, int starts, int ends, long long k, char *buf, size_t size);

#endif
