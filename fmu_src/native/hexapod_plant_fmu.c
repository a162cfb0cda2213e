/* HexapodPlant.fmu in C: hexapod_plant.c behind the FMI interface of DESIGN 4, doing what
 * fmu_src/hexgait_plant_fmu.py does.
 *
 * Timing (DESIGN 5): gait step k+1 happens in the communication step that ends at the gait
 * boundary (k+1)*T; it applies the strokes p_1..p_6, v_d and leg_ok_1..6 present at the inputs
 * during that doStep.  Every other doStep holds the outputs.
 */
#include <stdio.h>
#include <string.h>

#include "hexapod_plant_fmu.h"
#include "HexapodPlant_variables.h"
#include "hexapod_plant.h"
#include "fmu_libm.h"

const VarInfo *const PLANT_VARS = VARIABLES;
const int PLANT_NUM_VARS = NUM_VARIABLES;

static const int VR_P[HEX_NUM_LEGS] = {VR_p_1, VR_p_2, VR_p_3, VR_p_4, VR_p_5, VR_p_6};
static const int VR_LEG_OK[HEX_NUM_LEGS] = {VR_leg_ok_1, VR_leg_ok_2, VR_leg_ok_3, VR_leg_ok_4, VR_leg_ok_5, VR_leg_ok_6};
static const int VR_LEGLIM[HEX_NUM_LEGS] = {VR_leglim_1, VR_leglim_2, VR_leglim_3, VR_leglim_4, VR_leglim_5, VR_leglim_6};

void plant_instantiate(Instance *inst, const char *resource_dir) {
    /* cos and sin of the pose while turning; NULL unless built to find libm at run time and it is not there */
    const char *libm_error = fmu_libm_load();
    (void)resource_dir; /* the plant needs no resources */
    if (libm_error) {
        strncpy(inst->resource_error, libm_error, sizeof inst->resource_error - 1);
        inst->resource_error[sizeof inst->resource_error - 1] = '\0';
    }
}

void plant_free_resources(Instance *inst) { (void)inst; }

int plant_exit_initialization(Instance *inst, char *buf, size_t size) {
    PlantState *s = (PlantState *)inst->state;
    double m = s->c.r[VR_max_leglim];
    char rv[40];
    /* The table's ranges (checked by the caller) say >= 0; the plant needs more (PlantError text). */
    if (m <= 0.0) {
        snprintf(buf, size, "max_leglim must be positive, got %s", fmu_repr(m, rv));
        return 1;
    }
    hex_plant_init(&s->plant, s->c.r[VR_hip_spacing], m);
    return 0;
}

int plant_do_step(Instance *inst, int starts, int ends, long long k, char *buf, size_t size) {
    PlantState *s = (PlantState *)inst->state;
    HexPlant *p = &s->plant;
    int command[HEX_NUM_LEGS], i, down = 0;
    HexStepResult res;
    (void)starts;
    (void)k;
    (void)buf;
    (void)size;
    if (!ends) return 0; /* hold */
    for (i = 0; i < HEX_NUM_LEGS; i++) {
        command[i] = s->c.iv[VR_P[i]];
        p->leg_ok[i] = s->c.iv[VR_LEG_OK[i]];
    }
    /* v_d and turn lie in their ranges (the table's, checked by the caller) */
    hex_plant_step_turn(p, command, s->c.r[VR_v_d], s->c.r[VR_turn], &res);
    s->c.iv[VR_applied] = s->c.iv[VR_decision];
    for (i = 0; i < HEX_NUM_LEGS; i++) {
        s->c.r[VR_LEGLIM[i]] = hex_plant_leglim_normalised(p, i);
        down += p->stance[i];
    }
    s->c.r[VR_x] = p->x;
    s->c.r[VR_world_x] = p->world_x;
    s->c.r[VR_world_y] = p->world_y;
    s->c.r[VR_heading] = p->heading;
    s->c.r[VR_dx] = res.dx;
    s->c.iv[VR_stable] = res.stable;
    s->c.iv[VR_falls] = (int)p->falls;
    s->c.iv[VR_steps] = (int)p->steps;
    s->c.r[VR_lim_p] = res.lim_p;
    s->c.r[VR_lim_l] = res.lim_l;
    s->c.iv[VR_legs_down] = down;
    s->c.iv[VR_sply] = res.sply;
    return 0;
}
