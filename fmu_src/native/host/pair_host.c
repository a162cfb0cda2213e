/* pair_host: a minimal C co-simulation master for the two hexgait FMUs (no Python anywhere).
 *
 * It loads GaitController and HexapodPlant from two unpacked FMU folders, couples them as in
 * DESIGN section 4 (p_i -> plant; leglim_i, stable, dx -> controller; and, where both FMUs have
 * them, v_cmd, turn_cmd, decisions -> plant v_d, turn, decision; applied -> controller), steps them
 * as in DESIGN 5 (Gauss-Seidel: controller first, its outputs passed on before the plant steps;
 * Jacobi: both from the same exchanged values), and prints one line per gait step:
 *
 *     k p1..p6 leglim1..6 dx x stable falls rule_count      (reals as %.17g: exact round trip)
 *
 * and finally "us_per_gait_step <value>" measured around the stepping loop only.
 *
 *     cc -std=c99 -O2 -I../ -o pair_host pair_host.c -ldl
 *     x86_64-w64-mingw32-gcc -std=c99 -O2 -I../ -o pair_host.exe pair_host.c     (Windows, win64 FMUs)
 *     ./pair_host CONTROLLER_DIR PLANT_DIR GAIT_STEPS STEPS_PER_GAIT gs|jacobi V_D [quiet] [statehash] [statedump=FILE] [NAME=VALUE] [NAME@K=VALUE] [+NAME]
 *
 * NAME@K=VALUE sets variable NAME (Real, Integer, or Boolean as 0/1) of every FMU that has it before
 * the first communication step of gait step K (v_d@101=0.2 goes to both FMUs, leg_ok_3@101=0 to the
 * plant): a scenario's speed profile and leg faults, as the fmpy master of scenarios/master.py
 * applies them.  NAME=VALUE sets it in initialization mode (learning=1 seed=3), +NAME adds output
 * NAME (of the controller, else the plant) to every line (+reward), statehash prints a hash of each
 * FMU's serialized state at the end ("state_fnv1a CONTROLLER PLANT", before us_per_gait_step),
 * statedump=FILE also writes the controller's serialized state to FILE.
 *
 * It is what tests/test_native_hosts.py uses to prove the native FMUs need no Python, what
 * tests/test_win64.py runs under wine (built for Windows, loading binaries/win64/<Model>.dll), and
 * what bench_native() uses to time both FMU builds under one master with no interpreter overhead of
 * its own (the pythonfmu FMUs need the host to provide libpython: run it with LD_PRELOAD then).
 */
#if defined(_WIN32)
#define WIN32_LEAN_AND_MEAN
#include <windows.h>
#define FMU_PLATFORM "win64"
#define FMU_SUFFIX ".dll"
#else
#define _POSIX_C_SOURCE 200809L
#include <dlfcn.h>
#include <time.h>
#define FMU_PLATFORM "linux64"
#define FMU_SUFFIX ".so"
#endif
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2/fmi2Functions.h"

typedef struct {
#if defined(_WIN32)
    HMODULE so;
#else
    void *so;
#endif
    fmi2Component c;
    fmi2InstantiateTYPE *instantiate;
    fmi2SetupExperimentTYPE *setup;
    fmi2EnterInitializationModeTYPE *enter;
    fmi2ExitInitializationModeTYPE *exit_init;
    fmi2DoStepTYPE *do_step;
    fmi2GetRealTYPE *get_real;
    fmi2SetRealTYPE *set_real;
    fmi2GetBooleanTYPE *get_bool;
    fmi2SetBooleanTYPE *set_bool;
    fmi2SetIntegerTYPE *set_int;
    fmi2GetIntegerTYPE *get_int;
    fmi2TerminateTYPE *terminate;
    fmi2GetFMUstateTYPE *get_state;
    fmi2FreeFMUstateTYPE *free_state;
    fmi2SerializedFMUstateSizeTYPE *state_size;
    fmi2SerializeFMUstateTYPE *serialize;
    fmi2FreeInstanceTYPE *free_instance;
    char *xml;
} Fmu;

static void die(const char *fmt, ...) {
    va_list ap;
    va_start(ap, fmt);
    fprintf(stderr, "pair_host: ");
    vfprintf(stderr, fmt, ap);
    fprintf(stderr, "\n");
    va_end(ap);
    exit(1);
}

static void logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status, fmi2String category, fmi2String message, ...) {
    (void)env;
    fprintf(stderr, "[%s] status %d %s: %s\n", name, (int)status, category, message);
}

static char *read_file(const char *path) {
    FILE *f = fopen(path, "rb");
    long n;
    char *s;
    if (!f) die("cannot open %s", path);
    fseek(f, 0, SEEK_END);
    n = ftell(f);
    fseek(f, 0, SEEK_SET);
    s = (char *)malloc((size_t)n + 1);
    if (!s || fread(s, 1, (size_t)n, f) != (size_t)n) die("cannot read %s", path);
    s[n] = '\0';
    fclose(f);
    return s;
}

/* The value of attribute attr inside the tag that starts at tag (copied into out). */
static int attr(const char *tag, const char *attr_name, char *out, size_t size) {
    const char *end = strchr(tag, '>'), *p;
    char key[64];
    snprintf(key, sizeof key, " %s=\"", attr_name);
    p = strstr(tag, key);
    if (!p || (end && p > end)) return 0;
    p += strlen(key);
    {
        size_t n = strcspn(p, "\"");
        if (n >= size) n = size - 1;
        memcpy(out, p, n);
        out[n] = '\0';
    }
    return 1;
}

static fmi2ValueReference vr_of(const Fmu *f, const char *name) {
    const char *p = f->xml;
    char buf[128];
    while ((p = strstr(p, "<ScalarVariable")) != NULL) {
        if (attr(p, "name", buf, sizeof buf) && strcmp(buf, name) == 0 && attr(p, "valueReference", buf, sizeof buf))
            return (fmi2ValueReference)strtoul(buf, NULL, 10);
        p++;
    }
    die("no variable %s", name);
    return 0;
}

static void *sym(Fmu *f, const char *name) {
#if defined(_WIN32)
    void *s = (void *)GetProcAddress(f->so, name);
#else
    void *s = dlsym(f->so, name);
#endif
    if (!s) die("missing %s", name);
    return s;
}

/* Wall clock in microseconds (monotonic). */
static double now_us(void) {
#if defined(_WIN32)
    LARGE_INTEGER t, f;
    QueryPerformanceCounter(&t);
    QueryPerformanceFrequency(&f);
    return (double)t.QuadPart * 1e6 / (double)f.QuadPart;
#else
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return (double)t.tv_sec * 1e6 + (double)t.tv_nsec / 1e3;
#endif
}

/* The type element (Real, Boolean, ...) of variable vr's ScalarVariable; 0 if it has none. */
static char kind_of(const Fmu *f, const char *name) {
    const char *p = f->xml;
    char buf[128];
    while ((p = strstr(p, "<ScalarVariable")) != NULL) {
        if (attr(p, "name", buf, sizeof buf) && strcmp(buf, name) == 0) {
            const char *t = strchr(p, '>');
            if (t && (t = strchr(t, '<')) != NULL) return t[1];
            return 0;
        }
        p++;
    }
    return 0;
}

static void check(fmi2Status s, const char *what) {
    if (s > fmi2Warning) die("%s returned status %d", what, (int)s);
}

/* NAME@K=VALUE: set variable NAME of every FMU that has it, before gait step K (K = 0: in
 * initialization mode, from NAME=VALUE). */
typedef struct {
    long k;
    char name[64];
    double value;
} Event;

static void apply_event(Fmu *f, const Event *e) {
    char kind = kind_of(f, e->name);
    fmi2ValueReference vr;
    if (!kind) return;
    vr = vr_of(f, e->name);
    if (kind == 'R') {
        check(f->set_real(f->c, &vr, 1, &e->value), "fmi2SetReal (event)");
    } else if (kind == 'I') {
        fmi2Integer i = (fmi2Integer)e->value;
        check(f->set_int(f->c, &vr, 1, &i), "fmi2SetInteger (event)");
    } else if (kind == 'B') {
        fmi2Boolean b = e->value != 0.0;
        check(f->set_bool(f->c, &vr, 1, &b), "fmi2SetBoolean (event)");
    } else {
        die("event %s: only Real, Integer and Boolean variables can be set", e->name);
    }
}

/* FNV-1a hash of the FMU's serialized state (weights, clock, everything), in hex; the bytes go to
 * dump too if it is not NULL. */
static void print_state_hash(Fmu *f, const char *dump) {
    fmi2FMUstate st = NULL;
    size_t n = 0, i;
    fmi2Byte *buf;
    unsigned long long h = 1469598103934665603ULL;
    check(f->get_state(f->c, &st), "fmi2GetFMUstate");
    check(f->state_size(f->c, st, &n), "fmi2SerializedFMUstateSize");
    buf = (fmi2Byte *)malloc(n ? n : 1);
    if (!buf) die("out of memory");
    check(f->serialize(f->c, st, buf, n), "fmi2SerializeFMUstate");
    for (i = 0; i < n; i++) h = (h ^ (unsigned char)buf[i]) * 1099511628211ULL;
    printf(" %016llx(%lu bytes)", h, (unsigned long)n);
    if (dump) {
        FILE *out = fopen(dump, "wb");
        if (!out || fwrite(buf, 1, n, out) != n || fclose(out) != 0) die("cannot write %s", dump);
    }
    free(buf);
    check(f->free_state(f->c, &st), "fmi2FreeFMUstate");
}

/* +NAME: print output NAME of the first FMU that has it after each gait step. */
static void print_output(Fmu *f, const char *name) {
    fmi2ValueReference vr = vr_of(f, name);
    char kind = kind_of(f, name);
    if (kind == 'R') {
        fmi2Real v;
        check(f->get_real(f->c, &vr, 1, &v), "fmi2GetReal (+)");
        printf(" %.17g", v);
    } else if (kind == 'I') {
        fmi2Integer v;
        check(f->get_int(f->c, &vr, 1, &v), "fmi2GetInteger (+)");
        printf(" %d", (int)v);
    } else {
        fmi2Boolean v;
        check(f->get_bool(f->c, &vr, 1, &v), "fmi2GetBoolean (+)");
        printf(" %d", v ? 1 : 0);
    }
}

static void load(Fmu *f, const char *dir, const char *instance, double v_d, const Event *events, int n_events) {
    char path[4096], id[128], guid[128], uri[4200];
    static fmi2CallbackFunctions cb = {logger, calloc, free, NULL, NULL};
    snprintf(path, sizeof path, "%s/modelDescription.xml", dir);
    f->xml = read_file(path);
    {
        const char *cs = strstr(f->xml, "<CoSimulation");
        const char *root = strstr(f->xml, "<fmiModelDescription");
        if (!cs || !attr(cs, "modelIdentifier", id, sizeof id) || !root || !attr(root, "guid", guid, sizeof guid))
            die("%s: not an FMI 2.0 co-simulation FMU", dir);
    }
    snprintf(path, sizeof path, "%s/binaries/" FMU_PLATFORM "/%s" FMU_SUFFIX, dir, id);
#if defined(_WIN32)
    f->so = LoadLibraryA(path);
    if (!f->so) die("LoadLibrary %s failed (error %lu)", path, (unsigned long)GetLastError());
#else
    f->so = dlopen(path, RTLD_NOW | RTLD_LOCAL);
    if (!f->so) die("dlopen %s: %s", path, dlerror());
#endif
    f->instantiate = (fmi2InstantiateTYPE *)sym(f, "fmi2Instantiate");
    f->setup = (fmi2SetupExperimentTYPE *)sym(f, "fmi2SetupExperiment");
    f->enter = (fmi2EnterInitializationModeTYPE *)sym(f, "fmi2EnterInitializationMode");
    f->exit_init = (fmi2ExitInitializationModeTYPE *)sym(f, "fmi2ExitInitializationMode");
    f->do_step = (fmi2DoStepTYPE *)sym(f, "fmi2DoStep");
    f->get_real = (fmi2GetRealTYPE *)sym(f, "fmi2GetReal");
    f->set_real = (fmi2SetRealTYPE *)sym(f, "fmi2SetReal");
    f->get_bool = (fmi2GetBooleanTYPE *)sym(f, "fmi2GetBoolean");
    f->set_bool = (fmi2SetBooleanTYPE *)sym(f, "fmi2SetBoolean");
    f->get_int = (fmi2GetIntegerTYPE *)sym(f, "fmi2GetInteger");
    f->set_int = (fmi2SetIntegerTYPE *)sym(f, "fmi2SetInteger");
    f->get_state = (fmi2GetFMUstateTYPE *)sym(f, "fmi2GetFMUstate");
    f->free_state = (fmi2FreeFMUstateTYPE *)sym(f, "fmi2FreeFMUstate");
    f->state_size = (fmi2SerializedFMUstateSizeTYPE *)sym(f, "fmi2SerializedFMUstateSize");
    f->serialize = (fmi2SerializeFMUstateTYPE *)sym(f, "fmi2SerializeFMUstate");
    f->terminate = (fmi2TerminateTYPE *)sym(f, "fmi2Terminate");
    f->free_instance = (fmi2FreeInstanceTYPE *)sym(f, "fmi2FreeInstance");
#if defined(_WIN32)
    /* C:\a\b or C:/a/b -> file:///C:/a/b/resources */
    snprintf(uri, sizeof uri, "file:///%s/resources", dir);
    {
        char *q;
        for (q = uri; *q; q++)
            if (*q == '\\') *q = '/';
    }
#else
    snprintf(uri, sizeof uri, "file://%s/resources", dir);
#endif
    f->c = f->instantiate(instance, fmi2CoSimulation, guid, uri, &cb, fmi2False, fmi2False);
    if (!f->c) die("%s: fmi2Instantiate failed", dir);
    check(f->setup(f->c, fmi2False, 0.0, 0.0, fmi2False, 0.0), "fmi2SetupExperiment");
    check(f->enter(f->c), "fmi2EnterInitializationMode");
    {
        fmi2ValueReference vr = vr_of(f, "v_d");
        int i;
        check(f->set_real(f->c, &vr, 1, &v_d), "fmi2SetReal v_d");
        for (i = 0; i < n_events; i++)
            if (events[i].k == 0) apply_event(f, &events[i]);
    }
    check(f->exit_init(f->c), "fmi2ExitInitializationMode");
}

/* Couplings of the closed loop beyond strokes/leglim/stable/dx (the controller commands the plant's
 * speed and turn; the late-command handshake), used where both FMUs have the variables. */
typedef struct {
    int to_plant;
    const char *src, *dst;
    char kind;
    fmi2ValueReference vs, vd;
} Link;
static const struct {
    int to_plant;
    const char *src, *dst;
} LINKS[] = {{1, "v_cmd", "v_d"}, {1, "turn_cmd", "turn"}, {1, "decisions", "decision"}, {0, "applied", "applied"}};
#define N_LINKS ((int)(sizeof LINKS / sizeof LINKS[0]))
static Link links[N_LINKS];
static int n_links;

static void find_links(Fmu *ctl, Fmu *plant) {
    int i;
    for (i = 0; i < N_LINKS; i++) {
        Fmu *from = LINKS[i].to_plant ? ctl : plant, *to = LINKS[i].to_plant ? plant : ctl;
        char kind = kind_of(from, LINKS[i].src);
        if (!kind || kind != kind_of(to, LINKS[i].dst)) continue;
        links[n_links].to_plant = LINKS[i].to_plant;
        links[n_links].src = LINKS[i].src;
        links[n_links].dst = LINKS[i].dst;
        links[n_links].kind = kind;
        links[n_links].vs = vr_of(from, LINKS[i].src);
        links[n_links].vd = vr_of(to, LINKS[i].dst);
        n_links++;
    }
}

/* Is NAME of the plant (is_plant) or the controller driven by a coupling? */
static int coupled(int is_plant, const char *name) {
    int i;
    for (i = 0; i < n_links; i++)
        if (links[i].to_plant == is_plant && strcmp(links[i].dst, name) == 0) return 1;
    return 0;
}

static void pass_links(Fmu *from, Fmu *to, int to_plant) {
    int i;
    for (i = 0; i < n_links; i++) {
        if (links[i].to_plant != to_plant) continue;
        if (links[i].kind == 'R') {
            fmi2Real v;
            check(from->get_real(from->c, &links[i].vs, 1, &v), links[i].src);
            check(to->set_real(to->c, &links[i].vd, 1, &v), links[i].dst);
        } else if (links[i].kind == 'I') {
            fmi2Integer v;
            check(from->get_int(from->c, &links[i].vs, 1, &v), links[i].src);
            check(to->set_int(to->c, &links[i].vd, 1, &v), links[i].dst);
        } else {
            fmi2Boolean v;
            check(from->get_bool(from->c, &links[i].vs, 1, &v), links[i].src);
            check(to->set_bool(to->c, &links[i].vd, 1, &v), links[i].dst);
        }
    }
}

int main(int argc, char **argv) {
    Fmu ctl, plant;
    fmi2ValueReference c_p[6], p_p[6], c_leg[7 + 1], p_leg[8], c_stable, p_stable, p_x, p_falls, c_rules;
    fmi2Boolean strokes[6], stable;
    fmi2Real leg[8], x;
    fmi2Integer falls, rules;
    long k, n, gait_steps, per_gait;
    const char *state_dump = NULL;
    int jacobi, quiet = 0, state_hash = 0, i, a, n_events = 0, n_shown = 0;
    Event *events;
    const char **shown;
    double v_d, h, t;
    double t0, t1;
    char name[32];

    if (argc < 7) die("usage: pair_host CONTROLLER_DIR PLANT_DIR GAIT_STEPS STEPS_PER_GAIT gs|jacobi V_D [quiet] [statehash] [statedump=FILE] [NAME=VALUE] [NAME@K=VALUE] [+NAME]");
    gait_steps = atol(argv[3]);
    per_gait = atol(argv[4]);
    jacobi = strcmp(argv[5], "jacobi") == 0;
    v_d = strtod(argv[6], NULL);
    events = (Event *)calloc((size_t)argc, sizeof(Event));
    shown = (const char **)calloc((size_t)argc, sizeof(char *));
    if (!events || !shown) die("out of memory");
    for (a = 7; a < argc; a++) {
        const char *at = strchr(argv[a], '@'), *eq = strchr(argv[a], '='), *end;
        if (strcmp(argv[a], "quiet") == 0) {
            quiet = 1;
            continue;
        }
        if (strcmp(argv[a], "statehash") == 0) {
            state_hash = 1;
            continue;
        }
        if (strncmp(argv[a], "statedump=", 10) == 0) {
            state_hash = 1;
            state_dump = argv[a] + 10;
            continue;
        }
        if (argv[a][0] == '+') {
            shown[n_shown++] = argv[a] + 1;
            continue;
        }
        end = at && eq && at < eq ? at : eq;
        if (!eq || end == argv[a] || (size_t)(end - argv[a]) >= sizeof events[0].name)
            die("bad argument %s (want quiet, +NAME, NAME=VALUE or NAME@K=VALUE)", argv[a]);
        memcpy(events[n_events].name, argv[a], (size_t)(end - argv[a]));
        events[n_events].k = end == at ? atol(at + 1) : 0;
        if (end == at && events[n_events].k < 1) die("bad argument %s (gait steps count from 1)", argv[a]);
        events[n_events].value = strtod(eq + 1, NULL);
        n_events++;
    }
    memset(&ctl, 0, sizeof ctl);
    memset(&plant, 0, sizeof plant);
    load(&ctl, argv[1], "controller", v_d, events, n_events);
    load(&plant, argv[2], "plant", v_d, events, n_events);
    for (i = 0; i < n_shown; i++)
        if (!kind_of(&ctl, shown[i]) && !kind_of(&plant, shown[i])) die("+%s: no such variable", shown[i]);
    find_links(&ctl, &plant);
    /* Coupled variables: six leglim plus dx, in one call each way. */
    for (i = 0; i < 6; i++) {
        snprintf(name, sizeof name, "p_%d", i + 1);
        c_p[i] = vr_of(&ctl, name);
        p_p[i] = vr_of(&plant, name);
        snprintf(name, sizeof name, "leglim_%d", i + 1);
        c_leg[i] = vr_of(&ctl, name);
        p_leg[i] = vr_of(&plant, name);
    }
    c_leg[6] = vr_of(&ctl, "dx");
    p_leg[6] = vr_of(&plant, "dx");
    c_stable = vr_of(&ctl, "stable");
    p_stable = vr_of(&plant, "stable");
    p_x = vr_of(&plant, "x");
    p_falls = vr_of(&plant, "falls");
    c_rules = vr_of(&ctl, "rule_count");

    h = 1.0 / (double)per_gait;
    t0 = now_us();
    for (k = 1; k <= gait_steps; k++) {
        for (i = 0; i < n_events; i++)
            if (events[i].k == k) {
                if (!coupled(0, events[i].name)) apply_event(&ctl, &events[i]);
                if (!coupled(1, events[i].name)) apply_event(&plant, &events[i]); /* v_d: from v_cmd where coupled */
            }
        for (n = (k - 1) * per_gait; n < k * per_gait; n++) {
            t = (double)n * h;
            if (jacobi) {
                check(ctl.do_step(ctl.c, t, h, fmi2True), "controller fmi2DoStep");
                check(plant.do_step(plant.c, t, h, fmi2True), "plant fmi2DoStep");
                check(ctl.get_bool(ctl.c, c_p, 6, strokes), "get p");
                check(plant.get_real(plant.c, p_leg, 7, leg), "get leglim");
                check(plant.get_bool(plant.c, &p_stable, 1, &stable), "get stable");
                check(plant.set_bool(plant.c, p_p, 6, strokes), "set p");
                check(ctl.set_real(ctl.c, c_leg, 7, leg), "set leglim");
                check(ctl.set_bool(ctl.c, &c_stable, 1, &stable), "set stable");
                pass_links(&ctl, &plant, 1);
                pass_links(&plant, &ctl, 0);
            } else {
                check(ctl.do_step(ctl.c, t, h, fmi2True), "controller fmi2DoStep");
                check(ctl.get_bool(ctl.c, c_p, 6, strokes), "get p");
                check(plant.set_bool(plant.c, p_p, 6, strokes), "set p");
                pass_links(&ctl, &plant, 1);
                check(plant.do_step(plant.c, t, h, fmi2True), "plant fmi2DoStep");
                check(plant.get_real(plant.c, p_leg, 7, leg), "get leglim");
                check(plant.get_bool(plant.c, &p_stable, 1, &stable), "get stable");
                check(ctl.set_real(ctl.c, c_leg, 7, leg), "set leglim");
                check(ctl.set_bool(ctl.c, &c_stable, 1, &stable), "set stable");
                pass_links(&plant, &ctl, 0);
            }
        }
        if (!quiet) {
            check(plant.get_real(plant.c, &p_x, 1, &x), "get x");
            check(plant.get_int(plant.c, &p_falls, 1, &falls), "get falls");
            check(ctl.get_int(ctl.c, &c_rules, 1, &rules), "get rule_count");
            printf("%ld", k);
            for (i = 0; i < 6; i++) printf(" %d", strokes[i] ? 1 : 0);
            for (i = 0; i < 7; i++) printf(" %.17g", leg[i]);
            printf(" %.17g %d %d %d", x, stable ? 1 : 0, (int)falls, (int)rules);
            for (i = 0; i < n_shown; i++) print_output(kind_of(&ctl, shown[i]) ? &ctl : &plant, shown[i]);
            printf("\n");
        }
    }
    t1 = now_us();
    if (state_hash) {
        printf("state_fnv1a");
        print_state_hash(&ctl, state_dump);
        print_state_hash(&plant, NULL);
        printf("\n");
    }
    printf("us_per_gait_step %.6g\n", (t1 - t0) / (double)gait_steps);
    ctl.terminate(ctl.c);
    plant.terminate(plant.c);
    ctl.free_instance(ctl.c);
    plant.free_instance(plant.c);
    free(events);
    free(shown);
    return 0;
}
