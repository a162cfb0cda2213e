/* GaitController.fmu's hooks of fmu_common.h: the model of gait_controller_fmu.c as it is.  HexapodWalk.fmu
 * compiles gait_controller_fmu.c without this file and supplies hooks of its own (hexapod_walk_fmu.c). */
#include "gait_controller_fmu.h"
#include "GaitController_variables.h"

const char *const MODEL_ID = MODEL_IDENTIFIER_STR;
const char *const MODEL_GUID_STR = MODEL_GUID;
const VarInfo *const MODEL_VARS = VARIABLES;
const int MODEL_NUM_VARS = NUM_VARIABLES;
const int MODEL_VR_GAIT_PERIOD = VR_gait_period;
const size_t MODEL_STATE_SIZE = sizeof(ControllerState);

void model_instantiate(Instance *inst, const char *resource_dir) { controller_instantiate(inst, resource_dir); }
void model_free_resources(Instance *inst) { controller_free_resources(inst); }
int model_exit_initialization(Instance *inst, char *buf, size_t size) { return controller_exit_initialization(inst, buf, size); }
int model_do_step(Instance *inst, int starts, int ends, long long k, char *buf, size_t size) {
    return controller_do_step(inst, starts, ends, k, buf, size);
}
