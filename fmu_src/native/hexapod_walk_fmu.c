/* HexapodWalk.fmu: the closed loop as one FMU, the controller and the plant coupled inside it.
 *
 * Not a re-implementation: it holds a ControllerState and a PlantState (the very structs of
 * GaitController.fmu and HexapodPlant.fmu) inside its own state and calls the very model code of
 * the pair (gait_controller_fmu.c, hexapod_plant_fmu.c through their headers; the pair's own hooks,
 * *_hooks.c, stay out of this library).  fmu_common.c is the FMI layer, with the hooks below, so
 * clock, step-size refusals, call-order checks and FMU state are the pair's too.
 *
 * Each communication step (h = T/n, as for the pair) is the pair's Gauss-Seidel step, controller
 * first (DESIGN 5): the system inputs are copied to the parts (ROUTES), the controller steps, its
 * outputs go to the plant (LINKS), the plant steps, its outputs go to the controller, and the
 * parts' outputs are copied to the system outputs.  The wiring is the pair's own table
 * (scenarios.master.CONNECTIONS), generated into HexapodWalk_coupling.h, so the loop inside is
 * coupled exactly as a correct master couples the pair, for any h = T/n in any master.
 *
 * The whole state (parts included) is plain bytes, so fmi2GetFMUstate / serialise copy it as is.
 */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmu_common.h"
#include "HexapodWalk_variables.h"
#include "HexapodWalk_coupling.h"
#include "gait_controller_fmu.h"
#include "hexapod_plant_fmu.h"

typedef struct {
    CommonState c;              /* HexapodWalk's own variables, by its value references */
    ControllerState controller; /* the parts, each with its values by its own value references */
    PlantState plant;
} WalkState;

/* Views of the parts as the model code expects them: an Instance whose state is the part's state
 * inside WalkState, which logs through the host's logger under this instance's name. */
typedef struct {
    Instance part[NUM_PARTS];
} WalkResources;

const char *const MODEL_ID = MODEL_IDENTIFIER_STR;
const char *const MODEL_GUID_STR = MODEL_GUID;
const VarInfo *const MODEL_VARS = VARIABLES;
const int MODEL_NUM_VARS = NUM_VARIABLES;
const int MODEL_VR_GAIT_PERIOD = VR_gait_period;
const size_t MODEL_STATE_SIZE = sizeof(WalkState);

static const VarInfo *part_vars(int part) { return part == PART_CONTROLLER ? CONTROLLER_VARS : PLANT_VARS; }
static int part_num_vars(int part) { return part == PART_CONTROLLER ? CONTROLLER_NUM_VARS : PLANT_NUM_VARS; }

/* The parts' views, brought up to date (the host may switch logging on or off at any time). */
static Instance *parts(Instance *inst) {
    WalkResources *res = (WalkResources *)inst->resources;
    int i;
    for (i = 0; i < NUM_PARTS; i++) res->part[i].logging_on = inst->logging_on;
    return res->part;
}

static CommonState *part_values(Instance *part) { return (CommonState *)part->state; }

static void copy_value(CommonState *to, int to_vr, const CommonState *from, int from_vr, VarType type) {
    if (type == VT_REAL) to->r[to_vr] = from->r[from_vr];
    else to->iv[to_vr] = from->iv[from_vr];
}

/* System inputs (and, at initialisation, parameters) -> the parts. */
static void routes_in(Instance *inst, Instance *part, int parameters_too) {
    int i;
    for (i = 0; i < NUM_ROUTES; i++) {
        const SystemRoute *r = &ROUTES[i];
        Causality c = VARIABLES[r->vr].causality;
        if (c == CAUS_INPUT || (parameters_too && c == CAUS_PARAMETER))
            copy_value(part_values(&part[r->part]), r->part_vr, COMMON(inst), r->vr, r->type);
    }
}

/* The parts' outputs -> the system outputs. */
static void routes_out(Instance *inst, Instance *part) {
    int i;
    for (i = 0; i < NUM_ROUTES; i++) {
        const SystemRoute *r = &ROUTES[i];
        if (VARIABLES[r->vr].causality == CAUS_OUTPUT) copy_value(COMMON(inst), r->vr, part_values(&part[r->part]), r->part_vr, r->type);
    }
}

/* The wiring into part `to` (-1: into both), as a master passes outputs on. */
static void links(Instance *part, int to) {
    int i;
    for (i = 0; i < NUM_LINKS; i++) {
        const SystemLink *k = &LINKS[i];
        if (to < 0 || k->dst == to) copy_value(part_values(&part[k->dst]), k->dst_vr, part_values(&part[k->src]), k->src_vr, k->type);
    }
}

/* A part's variables at their start values (fmu_common.c does the same for a standalone FMU). */
static void part_start_values(Instance *part, int which) {
    const VarInfo *vars = part_vars(which);
    CommonState *s = part_values(part);
    int i;
    for (i = 0; i < part_num_vars(which); i++) {
        if (vars[i].type == VT_REAL) s->r[i] = vars[i].start;
        else s->iv[i] = (int)vars[i].start;
    }
}

/* The generated routes and links name the parts' variables; a sources/ folder whose headers come
 * from different builds would couple the wrong values, so refuse it. */
static int coupling_mismatch(char *buf, size_t size) {
    int i;
    for (i = 0; i < NUM_ROUTES; i++) {
        const SystemRoute *r = &ROUTES[i];
        if (r->part_vr >= part_num_vars(r->part) || strcmp(part_vars(r->part)[r->part_vr].name, r->part_name) != 0) {
            snprintf(buf, size, "HexapodWalk_coupling.h does not match the parts' variable tables (%s); rebuild the FMU", r->part_name);
            return 1;
        }
    }
    for (i = 0; i < NUM_LINKS; i++) {
        const SystemLink *k = &LINKS[i];
        if (k->src_vr >= part_num_vars(k->src) || k->dst_vr >= part_num_vars(k->dst) ||
            strcmp(part_vars(k->src)[k->src_vr].name, k->src_name) != 0 || strcmp(part_vars(k->dst)[k->dst_vr].name, k->dst_name) != 0) {
            snprintf(buf, size, "HexapodWalk_coupling.h does not match the parts' variable tables (%s -> %s); rebuild the FMU",
                     k->src_name, k->dst_name);
            return 1;
        }
    }
    return 0;
}

void model_instantiate(Instance *inst, const char *resource_dir) {
    WalkState *s = (WalkState *)inst->state;
    WalkResources *res = (WalkResources *)calloc(1, sizeof(WalkResources));
    int i;
    if (!res) {
        strcpy(inst->resource_error, "out of memory while instantiating the parts");
        return;
    }
    for (i = 0; i < NUM_PARTS; i++) {
        res->part[i].cb = inst->cb;
        res->part[i].instance_name = inst->instance_name;
        res->part[i].logging_on = inst->logging_on;
    }
    res->part[PART_CONTROLLER].state = &s->controller;
    res->part[PART_PLANT].state = &s->plant;
    inst->resources = res;
    if (coupling_mismatch(inst->resource_error, sizeof inst->resource_error)) return;
    controller_instantiate(&res->part[PART_CONTROLLER], resource_dir);
    plant_instantiate(&res->part[PART_PLANT], resource_dir);
    for (i = 0; i < NUM_PARTS && !inst->resource_error[0]; i++)
        if (res->part[i].resource_error[0]) memcpy(inst->resource_error, res->part[i].resource_error, sizeof inst->resource_error);
}

void model_free_resources(Instance *inst) {
    WalkResources *res = (WalkResources *)inst->resources;
    if (!res) return;
    controller_free_resources(&res->part[PART_CONTROLLER]);
    plant_free_resources(&res->part[PART_PLANT]);
    free(res);
    inst->resources = NULL;
}

int model_exit_initialization(Instance *inst, char *buf, size_t size) {
    Instance *part = parts(inst);
    part_start_values(&part[PART_CONTROLLER], PART_CONTROLLER);
    part_start_values(&part[PART_PLANT], PART_PLANT);
    routes_in(inst, part, 1);
    if (controller_exit_initialization(&part[PART_CONTROLLER], buf, size) != 0) return 1;
    if (plant_exit_initialization(&part[PART_PLANT], buf, size) != 0) return 1;
    links(part, -1); /* a master's first exchange, after both parts are initialised */
    routes_out(inst, part);
    return 0;
}

int model_do_step(Instance *inst, int starts, int ends, long long k, char *buf, size_t size) {
    Instance *part = parts(inst);
    routes_in(inst, part, 0);
    /* The controller refuses before it changes anything, so a refused step leaves the state as it was. */
    if (controller_do_step(&part[PART_CONTROLLER], starts, ends, k, buf, size) != 0) return 1;
    links(part, PART_PLANT);
    if (plant_do_step(&part[PART_PLANT], starts, ends, k, buf, size) != 0) {
        /* The controller has stepped already: this instance cannot go on, every later doStep is refused. */
        CommonState *s = COMMON(inst);
        if (!s->failure[0]) snprintf(s->failure, sizeof s->failure, "%s", buf);
        return 1;
    }
    links(part, PART_CONTROLLER);
    routes_out(inst, part);
    return 0;
}
