/* The plant model of hexapod_plant_fmu.c as callables, with its state (see gait_controller_fmu.h:
 * HexapodPlant.fmu binds them to the fmu_common.h hooks (hexapod_plant_hooks.c), HexapodWalk.fmu couples them with the
 * controller's).  The Instance passed in has `state` pointing at a PlantState. */
#ifndef HEXGAIT_HEXAPOD_PLANT_FMU_H
#define HEXGAIT_HEXAPOD_PLANT_FMU_H

#include "fmu_common.h"
#include "hexapod_plant.h"

typedef struct {
    CommonState c;
    HexPlant plant;
} PlantState;

extern const VarInfo *const PLANT_VARS; /* HexapodPlant's variable table (value reference = index) */
extern const int PLANT_NUM_VARS;

/* The fmu_common.h hooks of HexapodPlant.fmu, under their own names. */
void plant_instantiate(Instance *inst, const char *resource_dir);
void plant_free_resources(Instance *inst);
int plant_exit_initialization(Instance *inst, char *buf, size_t size);
int plant_do_step(Instance *inst, int starts, int ends, long long k, char *buf, size_t size);

#endif
