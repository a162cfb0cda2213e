/* See fmu_common.h.  The refusal texts follow fmu_src/fmu_support.py word for word, so that both
 * builds tell a user the same thing.  One deliberate difference: pythonfmu 0.7.0 can only return
 * fmi2Discard from a refused doStep and fmi2OK from a refused setter, while here every refused call
 * returns fmi2Error at once (and, like the Python slave, latches setter and initialisation
 * refusals so that every later doStep is refused with the same message until fmi2Reset). */
#include "fmu_common.h"

#include <locale.h>
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

/* fmu_support.TIME_TOLERANCE / RATIO_TOLERANCE: a communication point may differ from start + n*h
 * by 1e-6 of h (masters counting integer nanoseconds); T/h must be an integer to 1e-9. */
#define TIME_TOLERANCE 1e-6
#define RATIO_TOLERANCE 1e-9

static const char *PHASE_NAMES[] = {"instantiated", "initialising", "stepping", "terminated"};
static const char *KIND_NAMES[] = {"Real", "Integer", "Boolean"};

/* ---- Python-style number text ---------------------------------------------------------------- */

const char *fmu_repr(double v, char *buf) {
    char tmp[40], digits[24];
    int prec, exp10, nd = 0, i;
    char *e, *p;
    char point = localeconv()->decimal_point[0];
    if (isnan(v)) return strcpy(buf, "nan");
    if (isinf(v)) return strcpy(buf, v > 0 ? "inf" : "-inf");
    if (v == 0.0) return strcpy(buf, signbit(v) ? "-0.0" : "0.0");
    /* Shortest digit string that reads back as v (what repr() prints). */
    for (prec = 1; prec <= 17; prec++) {
        snprintf(tmp, sizeof tmp, "%.*e", prec - 1, v);
        if (strtod(tmp, NULL) == v) break;
    }
    /* tmp = [-]d[.ddd]e[+-]XX */
    p = tmp;
    if (*p == '-') p++;
    e = strchr(p, 'e');
    exp10 = atoi(e + 1);
    for (; p < e; p++)
        if (*p >= '0' && *p <= '9') digits[nd++] = *p;
    while (nd > 1 && digits[nd - 1] == '0') nd--;
    digits[nd] = '\0';
    p = buf;
    if (v < 0) *p++ = '-';
    if (exp10 < -4 || exp10 >= 16) {
        /* 1e-05, 1.5e+16 */
        *p++ = digits[0];
        if (nd > 1) {
            *p++ = '.';
            for (i = 1; i < nd; i++) *p++ = digits[i];
        }
        sprintf(p, "e%c%02d", exp10 < 0 ? '-' : '+', exp10 < 0 ? -exp10 : exp10);
    } else if (exp10 < 0) {
        *p++ = '0';
        *p++ = '.';
        for (i = 0; i < -exp10 - 1; i++) *p++ = '0';
        for (i = 0; i < nd; i++) *p++ = digits[i];
        *p = '\0';
    } else {
        for (i = 0; i <= exp10; i++) *p++ = i < nd ? digits[i] : '0';
        *p++ = '.';
        if (nd > exp10 + 1)
            for (i = exp10 + 1; i < nd; i++) *p++ = digits[i];
        else
            *p++ = '0';
        *p = '\0';
    }
    (void)point; /* %e above may print the locale's point; only digits are copied from it */
    return buf;
}

/* Python's format(v, "g") for the range text ("0", "1", "0.5"): C's %g, with a '.' point. */
static void fmt_g(double v, char *buf, size_t size) {
    char *c;
    char point = localeconv()->decimal_point[0];
    snprintf(buf, size, "%g", v);
    for (c = buf; *c; c++)
        if (*c == point) *c = '.';
}

/* ---- logging -------------------------------------------------------------------------------- */

static void emit(Instance *inst, fmi2Status status, const char *category, const char *msg) {
    char out[FMU_MESSAGE_SIZE * 2 + 64];
    size_t n = 0;
    const char *c;
    if (!inst || !inst->cb.logger) return;
    /* A host formats the message printf-style: double every '%' (as fmu_support.log_text). */
    for (c = msg; *c && n < sizeof out - 3; c++) {
        out[n++] = *c;
        if (*c == '%') out[n++] = '%';
    }
    out[n] = '\0';
    inst->cb.logger(inst->cb.componentEnvironment, inst->instance_name, status, category, out);
}

static void vformat(char *buf, size_t size, const char *fmt, va_list ap) { vsnprintf(buf, size, fmt, ap); }

void fmu_error(Instance *inst, const char *fmt, ...) {
    char msg[FMU_MESSAGE_SIZE], line[FMU_MESSAGE_SIZE + 40];
    va_list ap;
    va_start(ap, fmt);
    vformat(msg, sizeof msg, fmt, ap);
    va_end(ap);
    snprintf(line, sizeof line, "%s: %s", MODEL_ID, msg);
    emit(inst, fmi2Error, "logStatusError", line);
}

void fmu_info(Instance *inst, const char *fmt, ...) {
    char msg[FMU_MESSAGE_SIZE];
    va_list ap;
    if (!inst || !inst->logging_on) return;
    va_start(ap, fmt);
    vformat(msg, sizeof msg, fmt, ap);
    va_end(ap);
    emit(inst, fmi2OK, "logAll", msg);
}

void fmu_latch(Instance *inst, const char *fmt, ...) {
    char msg[FMU_MESSAGE_SIZE];
    va_list ap;
    va_start(ap, fmt);
    vformat(msg, sizeof msg, fmt, ap);
    va_end(ap);
    fmu_error(inst, "%s", msg);
    if (COMMON(inst)->failure[0] == '\0') {
        memcpy(COMMON(inst)->failure, msg, sizeof msg); /* vsnprintf terminated msg within its size */
    }
}

const char *fmu_range_refusal(int vr, double v, char *buf, size_t size) {
    const VarInfo *s = &MODEL_VARS[vr];
    char rv[40], lo[32], hi[32], range[96];
    if (isfinite(v) && !(s->has_lo && v < s->lo) && !(s->has_hi && v > s->hi)) return NULL;
    fmt_g(s->lo, lo, sizeof lo);
    fmt_g(s->hi, hi, sizeof hi);
    if (s->has_lo && s->has_hi) snprintf(range, sizeof range, "a finite number in [%s, %s]", lo, hi);
    else if (s->has_lo) snprintf(range, sizeof range, "a finite number >= %s", lo);
    else snprintf(range, sizeof range, "a finite number");
    snprintf(buf, size, "%s = %s refused: must be %s (%s)", s->name, fmu_repr(v, rv), range, s->meaning);
    return buf;
}

/* ---- helpers -------------------------------------------------------------------------------- */

static void start_state(Instance *inst) {
    CommonState *s = COMMON(inst);
    int i;
    memset(inst->state, 0, MODEL_STATE_SIZE);
    for (i = 0; i < MODEL_NUM_VARS; i++) {
        if (MODEL_VARS[i].type == VT_REAL) s->r[i] = MODEL_VARS[i].start;
        else s->iv[i] = (int)MODEL_VARS[i].start;
    }
    s->phase = PHASE_INSTANTIATED;
    s->clock.period = 1.0;
}

static int hexval(char c) {
    if (c >= '0' && c <= '9') return c - '0';
    if (c >= 'a' && c <= 'f') return c - 'a' + 10;
    if (c >= 'A' && c <= 'F') return c - 'A' + 10;
    return -1;
}

/* "file:///a/b/resources/", "file:/a/b" or "file://localhost/a/b" -> "/a/b/resources" (malloc'd). */
static char *resource_dir_from_uri(const char *uri) {
    const char *p = uri;
    char *out, *o;
    if (!uri) return NULL;
    if (strncmp(p, "file:", 5) == 0) {
        p += 5;
        if (strncmp(p, "//localhost/", 12) == 0) p += 11;
        else if (strncmp(p, "///", 3) == 0) p += 2;
    }
#if defined(_WIN32)
    if (p[0] == '/' && p[1] && p[2] == ':') p++; /* /C:/x -> C:/x */
#endif
    out = (char *)malloc(strlen(p) + 1);
    if (!out) return NULL;
    for (o = out; *p; p++) {
        if (*p == '%' && hexval(p[1]) >= 0 && hexval(p[2]) >= 0) {
            *o++ = (char)(hexval(p[1]) * 16 + hexval(p[2]));
            p += 2;
        } else {
            *o++ = *p;
        }
    }
    *o = '\0';
    while (o > out + 1 && (o[-1] == '/' || o[-1] == '\\')) *--o = '\0';
    return out;
}

/* ---- lifecycle ------------------------------------------------------------------------------ */

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t nCategories, const fmi2String categories[]) {
    Instance *inst = (Instance *)c;
    (void)nCategories;
    (void)categories;
    if (!inst) return fmi2Error;
    inst->logging_on = loggingOn ? 1 : 0;
    return fmi2OK;
}

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID, fmi2String fmuResourceLocation,
                              const fmi2CallbackFunctions *functions, fmi2Boolean visible, fmi2Boolean loggingOn) {
    Instance *inst;
    char *dir;
    (void)visible;
    inst = (Instance *)calloc(1, sizeof(Instance));
    if (!inst) return NULL;
    if (functions) inst->cb = *functions;
    inst->logging_on = loggingOn ? 1 : 0;
    inst->instance_name = (char *)malloc(strlen(instanceName ? instanceName : "") + 1);
    inst->state = calloc(1, MODEL_STATE_SIZE);
    if (!inst->instance_name || !inst->state) goto fail;
    strcpy(inst->instance_name, instanceName ? instanceName : "");
    start_state(inst);
    if (fmuType != fmi2CoSimulation) {
        fmu_error(inst, "this is a co-simulation FMU; fmi2Instantiate was asked for model exchange");
        goto fail;
    }
    if (!fmuGUID || strcmp(fmuGUID, MODEL_GUID_STR) != 0) {
        fmu_error(inst, "GUID mismatch: this binary is %s, the host passed %s (modelDescription.xml and binary from different builds?)",
                  MODEL_GUID_STR, fmuGUID ? fmuGUID : "(null)");
        goto fail;
    }
    dir = resource_dir_from_uri(fmuResourceLocation);
    model_instantiate(inst, dir);
    free(dir);
    return inst;
fail:
    free(inst->instance_name);
    free(inst->state);
    free(inst);
    return NULL;
}

void fmi2FreeInstance(fmi2Component c) {
    Instance *inst = (Instance *)c;
    if (!inst) return;
    model_free_resources(inst);
    free(inst->instance_name);
    free(inst->state);
    free(inst);
}

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined, fmi2Real tolerance, fmi2Real startTime,
                               fmi2Boolean stopTimeDefined, fmi2Real stopTime) {
    Instance *inst = (Instance *)c;
    (void)toleranceDefined;
    (void)tolerance;
    (void)stopTimeDefined;
    (void)stopTime;
    if (!inst) return fmi2Error;
    COMMON(inst)->has_start_time = 1;
    COMMON(inst)->start_time = startTime;
    return fmi2OK;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c) {
    Instance *inst = (Instance *)c;
    CommonState *s;
    if (!inst) return fmi2Error;
    s = COMMON(inst);
    if (s->phase != PHASE_INSTANTIATED) {
        fmu_latch(inst, "fmi2EnterInitializationMode called in phase '%s'", PHASE_NAMES[s->phase]);
        s->phase = PHASE_INITIALISING;
        return fmi2Error;
    }
    s->phase = PHASE_INITIALISING;
    return fmi2OK;
}

fmi2Status fmi2ExitInitializationMode(fmi2Component c) {
    Instance *inst = (Instance *)c;
    CommonState *s;
    char msg[FMU_MESSAGE_SIZE], rv[40];
    int i;
    double period;
    if (!inst) return fmi2Error;
    s = COMMON(inst);
    s->phase = PHASE_STEPPING;
    if (inst->resource_error[0]) {
        fmu_latch(inst, "%s", inst->resource_error);
        return fmi2Error;
    }
    for (i = 0; i < MODEL_NUM_VARS; i++) {
        if (MODEL_VARS[i].causality == CAUS_PARAMETER && MODEL_VARS[i].type == VT_REAL &&
            fmu_range_refusal(i, s->r[i], msg, sizeof msg)) {
            fmu_latch(inst, "%s", msg);
            return fmi2Error;
        }
    }
    if (model_exit_initialization(inst, msg, sizeof msg) != 0) {
        fmu_latch(inst, "%s", msg);
        return fmi2Error;
    }
    period = s->r[MODEL_VR_GAIT_PERIOD];
    if (!(period > 0.0)) {
        fmu_latch(inst, "gait_period = %s refused: it must be a positive number of seconds", fmu_repr(period, rv));
        return fmi2Error;
    }
    memset(&s->clock, 0, sizeof s->clock);
    s->clock.period = period;
    s->clock.has_start = s->has_start_time;
    s->clock.start = s->start_time;
    return fmi2OK;
}

fmi2Status fmi2Terminate(fmi2Component c) {
    Instance *inst = (Instance *)c;
    if (!inst) return fmi2Error;
    COMMON(inst)->phase = PHASE_TERMINATED;
    return fmi2OK;
}

fmi2Status fmi2Reset(fmi2Component c) {
    Instance *inst = (Instance *)c;
    if (!inst) return fmi2Error;
    start_state(inst); /* the resources stay: they are constant */
    return fmi2OK;
}

/* ---- variable access ------------------------------------------------------------------------ */

static const char *value_text(VarType type, double v, char *buf) {
    if (type == VT_BOOLEAN) return strcpy(buf, v != 0.0 ? "True" : "False");
    if (type == VT_INTEGER) {
        sprintf(buf, "%d", (int)v);
        return buf;
    }
    return fmu_repr(v, buf);
}

/* 0 if vr may be set to v now; otherwise the refusal is latched (as the Python setter does). */
static int refuse_set(Instance *inst, fmi2ValueReference vr, VarType type, double v) {
    CommonState *s = COMMON(inst);
    char tv[40], cur[40];
    const VarInfo *spec;
    if (vr >= (fmi2ValueReference)MODEL_NUM_VARS || MODEL_VARS[vr].type != type) {
        fmu_latch(inst, "value reference %u is not a %s variable of %s (tried %s)", (unsigned)vr, KIND_NAMES[type], MODEL_ID,
                  value_text(type, v, tv));
        return 1;
    }
    spec = &MODEL_VARS[vr];
    if (spec->causality == CAUS_OUTPUT) {
        fmu_latch(inst, "%s is an output of %s; a master must not set it (tried %s)", spec->name, MODEL_ID, value_text(type, v, tv));
        return 1;
    }
    if (spec->causality == CAUS_PARAMETER && s->phase != PHASE_INSTANTIATED && s->phase != PHASE_INITIALISING) {
        fmu_latch(inst, "parameter %s cannot be changed after initialisation (tried %s, keeps %s); set it before fmi2ExitInitializationMode",
                  spec->name, value_text(type, v, tv), value_text(type, type == VT_REAL ? s->r[vr] : (double)s->iv[vr], cur));
        return 1;
    }
    return 0;
}

static int refuse_get(Instance *inst, fmi2ValueReference vr, VarType type) {
    if (vr >= (fmi2ValueReference)MODEL_NUM_VARS || MODEL_VARS[vr].type != type) {
        fmu_latch(inst, "value reference %u is not a %s variable of %s", (unsigned)vr, KIND_NAMES[type], MODEL_ID);
        return 1;
    }
    return 0;
}

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Real value[]) {
    Instance *inst = (Instance *)c;
    size_t k;
    if (!inst) return fmi2Error;
    for (k = 0; k < nvr; k++) {
        if (refuse_get(inst, vr[k], VT_REAL)) return fmi2Error;
        value[k] = COMMON(inst)->r[vr[k]];
    }
    return fmi2OK;
}

fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Integer value[]) {
    Instance *inst = (Instance *)c;
    size_t k;
    if (!inst) return fmi2Error;
    for (k = 0; k < nvr; k++) {
        if (refuse_get(inst, vr[k], VT_INTEGER)) return fmi2Error;
        value[k] = COMMON(inst)->iv[vr[k]];
    }
    return fmi2OK;
}

fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Boolean value[]) {
    Instance *inst = (Instance *)c;
    size_t k;
    if (!inst) return fmi2Error;
    for (k = 0; k < nvr; k++) {
        if (refuse_get(inst, vr[k], VT_BOOLEAN)) return fmi2Error;
        value[k] = COMMON(inst)->iv[vr[k]] ? fmi2True : fmi2False;
    }
    return fmi2OK;
}

fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2String value[]) {
    Instance *inst = (Instance *)c;
    (void)value;
    if (!inst) return fmi2Error;
    if (nvr > 0) {
        fmu_latch(inst, "value reference %u is not a String variable of %s", (unsigned)vr[0], MODEL_ID);
        return fmi2Error;
    }
    return fmi2OK;
}

/* Setters are all or nothing: every value is checked before any is stored. */
fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Real value[]) {
    Instance *inst = (Instance *)c;
    size_t k;
    if (!inst) return fmi2Error;
    for (k = 0; k < nvr; k++)
        if (refuse_set(inst, vr[k], VT_REAL, value[k])) return fmi2Error;
    for (k = 0; k < nvr; k++) COMMON(inst)->r[vr[k]] = value[k];
    return fmi2OK;
}

fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Integer value[]) {
    Instance *inst = (Instance *)c;
    size_t k;
    if (!inst) return fmi2Error;
    for (k = 0; k < nvr; k++)
        if (refuse_set(inst, vr[k], VT_INTEGER, (double)value[k])) return fmi2Error;
    for (k = 0; k < nvr; k++) COMMON(inst)->iv[vr[k]] = value[k];
    return fmi2OK;
}

fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Boolean value[]) {
    Instance *inst = (Instance *)c;
    size_t k;
    if (!inst) return fmi2Error;
    for (k = 0; k < nvr; k++)
        if (refuse_set(inst, vr[k], VT_BOOLEAN, value[k] ? 1.0 : 0.0)) return fmi2Error;
    for (k = 0; k < nvr; k++) COMMON(inst)->iv[vr[k]] = value[k] ? 1 : 0;
    return fmi2OK;
}

fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2String value[]) {
    Instance *inst = (Instance *)c;
    if (!inst) return fmi2Error;
    if (nvr > 0) {
        fmu_latch(inst, "value reference %u is not a String variable of %s (tried '%s')", (unsigned)vr[0], MODEL_ID,
                  value[0] ? value[0] : "");
        return fmi2Error;
    }
    return fmi2OK;
}

/* ---- stepping: the gait clock of DESIGN section 5 -------------------------------------------- */

/* fmu_support.GaitClock.check_step_size: T / h as an integer, or 0 with the refusal in msg. */
/* Python's round(x) for a double: the nearest integer, ties to the even one (what nearbyint gives in
 * the default rounding mode), without libm so that the plant needs only the C library.  |x| >= 2^52,
 * inf and nan are returned as they are (such doubles are integers already, or not numbers);
 * below that x - trunc(x) is exact. */
static double round_half_even(double x) {
    long long i;
    double d;
    if (!(x > -4503599627370496.0 && x < 4503599627370496.0)) return x;
    i = (long long)x; /* truncation toward zero */
    d = x - (double)i;
    if (d > 0.5 || (d == 0.5 && (i & 1))) i += 1;
    else if (d < -0.5 || (d == -0.5 && (i & 1))) i -= 1;
    return (double)i;
}

static long long check_step_size(double T, double h, char *msg, size_t size) {
    char hv[40], tv[40], rv[40];
    double ratio, per_gait;
    if (!isfinite(h) || h <= 0.0) {
        snprintf(msg, size, "communication step size h = %s refused: it must be positive and finite", fmu_repr(h, hv));
        return 0;
    }
    if (h > T * (1.0 + RATIO_TOLERANCE)) {
        snprintf(msg, size,
                 "communication step size h = %s refused: it exceeds the gait period T = %s; use h = T / n for an integer n >= 1 "
                 "(n >= 2 for Jacobi masters)", fmu_repr(h, hv), fmu_repr(T, tv));
        return 0;
    }
    ratio = T / h;
    per_gait = round_half_even(ratio); /* as Python's round() */
    if (per_gait < 1.0 || fabs(per_gait * h - T) > RATIO_TOLERANCE * T) {
        snprintf(msg, size,
                 "communication step size h = %s refused: T / h = %s is not an integer (gait period T = %s); use h = T / n for an integer n",
                 fmu_repr(h, hv), fmu_repr(ratio, rv), fmu_repr(T, tv));
        return 0;
    }
    return (long long)per_gait;
}

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean noSetFMUStatePriorToCurrentPoint) {
    Instance *inst = (Instance *)c;
    CommonState *s;
    GaitClock *clk;
    char msg[FMU_MESSAGE_SIZE], tv[40], hv[40], ev[40], sv[40];
    long long per_gait, n;
    double start, expected;
    int i;
    (void)noSetFMUStatePriorToCurrentPoint;
    if (!inst) return fmi2Error;
    s = COMMON(inst);
    clk = &s->clock;
    if (s->failure[0]) {
        fmu_error(inst, "doStep refused, the instance failed earlier: %s", s->failure);
        return fmi2Error;
    }
    if (s->phase == PHASE_INSTANTIATED || s->phase == PHASE_INITIALISING) {
        fmu_error(inst, "doStep at t = %s called before initialisation finished (phase '%s'): call fmi2EnterInitializationMode and "
                        "fmi2ExitInitializationMode first", fmu_repr(t, tv), PHASE_NAMES[s->phase]);
        return fmi2Error;
    }
    if (s->phase == PHASE_TERMINATED) {
        fmu_error(inst, "doStep at t = %s called after fmi2Terminate", fmu_repr(t, tv));
        return fmi2Error;
    }
    /* Every Real input is checked in every doStep, so a bad value is reported when it arrives. */
    for (i = 0; i < MODEL_NUM_VARS; i++) {
        if (MODEL_VARS[i].causality == CAUS_INPUT && MODEL_VARS[i].type == VT_REAL && fmu_range_refusal(i, s->r[i], msg, sizeof msg)) {
            fmu_error(inst, "%s", msg);
            return fmi2Error;
        }
    }
    if (!clk->has_h) {
        per_gait = check_step_size(clk->period, h, msg, sizeof msg);
        if (per_gait == 0) {
            fmu_error(inst, "%s", msg);
            return fmi2Error;
        }
        start = clk->has_start ? clk->start : t;
    } else {
        if (fabs(h - clk->h) > RATIO_TOLERANCE * clk->h) {
            fmu_error(inst, "communication step size changed from %s to %s: this FMU needs one constant step size h = T / n "
                            "(canHandleVariableCommunicationStepSize = false)", fmu_repr(clk->h, ev), fmu_repr(h, hv));
            return fmi2Error;
        }
        per_gait = clk->per_gait;
        start = clk->start;
    }
    /* Time is start + n*h, never a running sum of h (which drifts). */
    expected = start + (double)clk->n * (clk->has_h ? clk->h : h);
    if (fabs(t - expected) > TIME_TOLERANCE * h) {
        fmu_error(inst, "expected currentCommunicationPoint = %s (step %lld of h = %s from t = %s) but was %s: steps must follow each "
                        "other without gaps or repeats", fmu_repr(expected, ev), clk->n, fmu_repr(h, hv), fmu_repr(start, sv), fmu_repr(t, tv));
        return fmi2Error;
    }
    if (!clk->has_h) {
        clk->has_h = 1;
        clk->h = h;
        clk->per_gait = per_gait;
        clk->has_start = 1;
        clk->start = start;
    }
    n = clk->n;
    if (model_do_step(inst, n % per_gait == 0, (n + 1) % per_gait == 0, n / per_gait, msg, sizeof msg) != 0) {
        fmu_error(inst, "%s", msg);
        return fmi2Error;
    }
    clk->n += 1;
    return fmi2OK;
}

fmi2Status fmi2CancelStep(fmi2Component c) {
    fmu_error((Instance *)c, "fmi2CancelStep: every doStep finishes synchronously, there is nothing to cancel");
    return fmi2Error;
}

fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Integer order[],
                                       const fmi2Real value[]) {
    (void)vr;
    (void)nvr;
    (void)order;
    (void)value;
    fmu_error((Instance *)c, "fmi2SetRealInputDerivatives: inputs are not interpolated (canInterpolateInputs = false)");
    return fmi2Error;
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Integer order[],
                                        fmi2Real value[]) {
    (void)vr;
    (void)nvr;
    (void)order;
    (void)value;
    fmu_error((Instance *)c, "fmi2GetRealOutputDerivatives: there are no output derivatives (maxOutputDerivativeOrder = 0)");
    return fmi2Error;
}

fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference vUnknown_ref[], size_t nUnknown,
                                        const fmi2ValueReference vKnown_ref[], size_t nKnown, const fmi2Real dvKnown[],
                                        fmi2Real dvUnknown[]) {
    (void)vUnknown_ref;
    (void)nUnknown;
    (void)vKnown_ref;
    (void)nKnown;
    (void)dvKnown;
    (void)dvUnknown;
    fmu_error((Instance *)c, "fmi2GetDirectionalDerivative: no directional derivatives are provided");
    return fmi2Error;
}

static fmi2Status no_status(fmi2Component c, const char *call) {
    fmu_error((Instance *)c, "%s: every doStep finishes synchronously; there is no pending status to ask for", call);
    return fmi2Discard;
}

fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *value) {
    (void)s;
    (void)value;
    return no_status(c, "fmi2GetStatus");
}

fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *value) {
    Instance *inst = (Instance *)c;
    if (inst && s == fmi2LastSuccessfulTime) {
        const GaitClock *clk = &COMMON(inst)->clock;
        *value = clk->start + (double)clk->n * clk->h;
        return fmi2OK;
    }
    return no_status(c, "fmi2GetRealStatus");
}

fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *value) {
    (void)s;
    (void)value;
    return no_status(c, "fmi2GetIntegerStatus");
}

fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value) {
    Instance *inst = (Instance *)c;
    if (inst && s == fmi2Terminated) {
        *value = fmi2False;
        return fmi2OK;
    }
    return no_status(c, "fmi2GetBooleanStatus");
}

fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *value) {
    (void)s;
    (void)value;
    return no_status(c, "fmi2GetStringStatus");
}

/* ---- FMU state ------------------------------------------------------------------------------ */

/* A saved state is a tag (so a foreign pointer or blob is refused) followed by the state bytes.
 * Serialised, it is the same bytes: the tag holds the model identifier, a format version and the
 * state size, so a blob from another model, build layout or architecture is refused, not misread. */
typedef struct {
    char magic[16]; /* "HEXGAIT-STATE-1" */
    char model[32];
    unsigned long long size;
} StateTag;

static void fill_tag(StateTag *t) {
    memset(t, 0, sizeof *t);
    strcpy(t->magic, "HEXGAIT-STATE-1");
    strncpy(t->model, MODEL_ID, sizeof t->model - 1);
    t->size = (unsigned long long)MODEL_STATE_SIZE;
}

static int tag_ok(const StateTag *t) {
    StateTag want;
    fill_tag(&want);
    return memcmp(t, &want, sizeof want) == 0;
}

#define BLOB_SIZE (sizeof(StateTag) + MODEL_STATE_SIZE)

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *FMUstate) {
    Instance *inst = (Instance *)c;
    StateTag *t;
    if (!inst || !FMUstate) return fmi2Error;
    t = (StateTag *)*FMUstate;
    if (!t) {
        t = (StateTag *)malloc(BLOB_SIZE);
        if (!t) {
            fmu_error(inst, "fmi2GetFMUstate: out of memory");
            return fmi2Error;
        }
    } else if (!tag_ok(t)) {
        fmu_error(inst, "fmi2GetFMUstate refused: the state passed in for reuse is not a %s state", MODEL_ID);
        return fmi2Error;
    }
    fill_tag(t);
    memcpy(t + 1, inst->state, MODEL_STATE_SIZE);
    *FMUstate = t;
    return fmi2OK;
}

fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate FMUstate) {
    Instance *inst = (Instance *)c;
    const StateTag *t = (const StateTag *)FMUstate;
    if (!inst) return fmi2Error;
    if (!t || !tag_ok(t)) {
        fmu_error(inst, "fmi2SetFMUstate refused: not a %s state", MODEL_ID);
        return fmi2Error;
    }
    memcpy(inst->state, t + 1, MODEL_STATE_SIZE);
    return fmi2OK;
}

fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *FMUstate) {
    (void)c;
    if (FMUstate && *FMUstate) {
        free(*FMUstate);
        *FMUstate = NULL;
    }
    return fmi2OK;
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate FMUstate, size_t *size) {
    (void)FMUstate;
    if (!c) return fmi2Error;
    *size = BLOB_SIZE;
    return fmi2OK;
}

fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate FMUstate, fmi2Byte serializedState[], size_t size) {
    Instance *inst = (Instance *)c;
    const StateTag *t = (const StateTag *)FMUstate;
    if (!inst) return fmi2Error;
    if (!t || !tag_ok(t)) {
        fmu_error(inst, "fmi2SerializeFMUstate refused: not a %s state", MODEL_ID);
        return fmi2Error;
    }
    if (size < BLOB_SIZE) {
        fmu_error(inst, "fmi2SerializeFMUstate refused: buffer of %lu bytes, the state needs %lu", (unsigned long)size,
                  (unsigned long)BLOB_SIZE);
        return fmi2Error;
    }
    memcpy(serializedState, t, BLOB_SIZE);
    return fmi2OK;
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte serializedState[], size_t size, fmi2FMUstate *FMUstate) {
    Instance *inst = (Instance *)c;
    StateTag *t;
    const CommonState *cs;
    if (!inst || !FMUstate) return fmi2Error;
    if (size != BLOB_SIZE || !tag_ok((const StateTag *)serializedState)) {
        fmu_error(inst, "fmi2DeSerializeFMUstate refused: %lu bytes that are not a serialised %s state of this build (%lu bytes "
                        "starting with HEXGAIT-STATE-1)", (unsigned long)size, MODEL_ID, (unsigned long)BLOB_SIZE);
        return fmi2Error;
    }
    cs = (const CommonState *)(serializedState + sizeof(StateTag));
    if (cs->phase < PHASE_INSTANTIATED || cs->phase > PHASE_TERMINATED || memchr(cs->failure, '\0', sizeof cs->failure) == NULL) {
        fmu_error(inst, "fmi2DeSerializeFMUstate refused: corrupt %s state bytes", MODEL_ID);
        return fmi2Error;
    }
    t = (StateTag *)malloc(BLOB_SIZE);
    if (!t) {
        fmu_error(inst, "fmi2DeSerializeFMUstate: out of memory");
        return fmi2Error;
    }
    memcpy(t, serializedState, BLOB_SIZE);
    *FMUstate = t;
    return fmi2OK;
}
