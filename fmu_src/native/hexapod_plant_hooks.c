/* HexapodPlant.fmu's hooks of fmu_common.h: the model of hexapod_plant_fmu.c as it is.  HexapodWalk.fmu
 * compiles hexapod_plant_fmu.c without this file and supplies hooks of its own (hexapod_walk_fmu.c). */
#include "hexapod_plant_fmu.h"
#include "HexapodPlant_variables.h"

const char *const MODEL_ID = MODEL_IDENTIFIER_STR;
const char *const MODEL_GUID_STR = MODEL_GUID;
const VarInfo *const MODEL_VARS = VARIABLES;
const int MODEL_NUM_VARS = NUM_VARIABLES;
const int MODEL_VR_GAIT_PERIOD = VR_gait_period;
const size_t MODEL_STATE_SIZE = sizeof(PlantState);

void model_instantiate(Instance *inst, const char *resource_dir) { plant_instantiate(inst, resource_dir); }
void model_free_resources(Instance *inst) { plant_free_resources(inst); }
int model_exit_initialization(Instance *inst, char *buf, size_t size) { return plant_exit_initialization(inst, buf, size); }
int model_do_step(Instance *inst, int starts, int ends, long long k, char *buf, size_t size) {
    return plant_do_step(inst, starts, ends, k, buf, size);
}
