/* The FMI 2.0 co-simulation plumbing both native FMUs share: call-order checks, variable access
 * driven by the generated variable table, logging, the gait clock of DESIGN section 5, and FMU
 * state save/restore/serialise.  It mirrors fmu_src/fmu_support.py (SlaveCore, GaitClock): the
 * same refusals with the same message texts, so a test can hold both builds to one standard.
 * The model files (gait_controller_fmu.c, hexapod_plant_fmu.c) supply the hooks at the end.
 */
#ifndef HEXGAIT_FMU_COMMON_H
#define HEXGAIT_FMU_COMMON_H

#include <stddef.h>

#include "fmi2/fmi2Functions.h"

typedef enum { VT_REAL, VT_INTEGER, VT_BOOLEAN } VarType;
typedef enum { CAUS_PARAMETER, CAUS_INPUT, CAUS_OUTPUT } Causality;

/* One row of the variable table, generated into <model>_variables.h by gait_controller/nativebuild.py
 * from the table that also writes modelDescription.xml.  The value reference is the row index. */
typedef struct {
    const char *name;
    VarType type;
    Causality causality;
    double start; /* Booleans and Integers too (exact for the values used here) */
    const char *description; /* meaning [unit], as modelDescription.xml shows it */
    const char *meaning;     /* without the unit: what refusals quote (as fmu_support.VarSpec.check) */
    int has_lo, has_hi; /* legal range of a Real input or parameter */
    double lo, hi;
} VarInfo;

#define FMU_MAX_VARS 48
#define FMU_MESSAGE_SIZE 600

typedef enum { PHASE_INSTANTIATED, PHASE_INITIALISING, PHASE_STEPPING, PHASE_TERMINATED } Phase;

/* The gait clock (fmu_support.GaitClock): communication step n runs from start + n*h to
 * start + (n+1)*h, h is constant and divides the gait period T = per_gait * h. */
typedef struct {
    double period;
    int has_start;
    double start;
    int has_h;
    double h;
    long long per_gait;
    long long n; /* communication steps completed */
} GaitClock;

/* What fmi2GetFMUstate saves: phase, latched failure, clock, every variable value, and after it
 * the model's own state.  No pointers anywhere inside: a state is saved by copying bytes. */
typedef struct {
    int phase;
    int has_start_time;
    double start_time; /* from fmi2SetupExperiment */
    GaitClock clock;
    char failure[FMU_MESSAGE_SIZE]; /* latched refusal ("" = none): every doStep is refused with it */
    double r[FMU_MAX_VARS];
    int iv[FMU_MAX_VARS]; /* Integers and Booleans */
} CommonState;

typedef struct {
    fmi2CallbackFunctions cb;
    char *instance_name;
    int logging_on;
    void *state;     /* MODEL_STATE_SIZE bytes; starts with a CommonState */
    void *resources; /* model-owned, constant after instantiation (e.g. the trained bank) */
    char resource_error[FMU_MESSAGE_SIZE]; /* why the resources could not be loaded ("" = fine) */
} Instance;

#define COMMON(inst) ((CommonState *)(inst)->state)

/* Python's repr() of a float ("0.1", "1e-05", "nan", "inf", "100.0") into buf (>= 32 bytes). */
const char *fmu_repr(double v, char *buf);

/* Log "<model>: <message>" with fmi2Error.  Errors always reach the host's logger (a user must see
 * why a call failed); other messages only when logging is on. */
void fmu_error(Instance *inst, const char *fmt, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 2, 3)))
#endif
    ;
void fmu_info(Instance *inst, const char *fmt, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 2, 3)))
#endif
    ;
/* Log as fmu_error and keep the message: every later doStep is refused with it (until fmi2Reset). */
void fmu_latch(Instance *inst, const char *fmt, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 2, 3)))
#endif
    ;
/* A refusal message for a Real outside its table range, or NULL if the value is fine. */
const char *fmu_range_refusal(int vr, double v, char *buf, size_t size);

/* ---- hooks each model supplies ---------------------------------------------------------- */
extern const char *const MODEL_ID; /* model identifier */
extern const char *const MODEL_GUID_STR;
extern const VarInfo *const MODEL_VARS;
extern const int MODEL_NUM_VARS;
extern const int MODEL_VR_GAIT_PERIOD; /* both FMUs have a gait_period parameter */
extern const size_t MODEL_STATE_SIZE;  /* sizeof the model's state struct (a CommonState first) */

/* Load constant resources (resource_dir: a local folder, NULL if the host gave none).  A failure
 * is written to inst->resource_error and reported at fmi2ExitInitializationMode, as the pythonfmu
 * slave does. */
void model_instantiate(Instance *inst, const char *resource_dir);
void model_free_resources(Instance *inst);
/* Parameters are final and in range: put the model in its start state.  0, or a refusal message
 * written into buf (latched by the caller). */
int model_exit_initialization(Instance *inst, char *buf, size_t size);
/* One communication step.  starts / ends: t or t + h is a gait boundary; k: gait index the step
 * starts in.  0, or a refusal message in buf; on refusal the model state is left unchanged. */
int model_do_step(Instance *inst, int starts, int ends, long long k, char *buf, size_t size);

#endif
