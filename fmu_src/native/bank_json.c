/* Reading the trained bank (resources/bank.json) in C: a small JSON reader and the bank checks.
 *
 * The controller FMU carries the very JSON file the pythonfmu controller reads, so both builds run
 * the same weights.  The reader is purpose-built: it keeps the whole document as a tree (the bank is
 * small), reports the line and column of a syntax error, and its checks follow
 * gait_controller/bank.py (same keys, same limits), each message naming the file, the place and the
 * bad value.  Numbers are converted by strtod, which glibc and the MSVC runtime round correctly, so
 * the shortest round-trip reprs Python writes come back as the very same doubles; the decimal point
 * is swapped for the C locale's own first, so a host that called setlocale() cannot change them.
 */
#include "fmu_common.h" /* fmu_repr */
#include "gait_policy.h"
#include "learner_defaults.h"
#include "rbf_network.h"

#include <errno.h>
#include <locale.h>
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

typedef enum { J_NULL, J_FALSE, J_TRUE, J_NUMBER, J_STRING, J_ARRAY, J_OBJECT } JType;

typedef struct JValue {
    JType type;
    double num;
    int integer;           /* J_NUMBER written without fraction or exponent (Python's json reads an int) */
    char *str;             /* J_STRING */
    int n;                 /* J_ARRAY, J_OBJECT: number of items */
    struct JValue *items;  /* J_ARRAY, J_OBJECT */
    char **keys;           /* J_OBJECT */
} JValue;

typedef struct {
    const char *s;
    size_t len, pos;
    int depth;
    char err[256];
} JParser;

#define J_MAX_DEPTH 64

static void j_free(JValue *v) {
    int i;
    if (v->type == J_STRING) free(v->str);
    if (v->type == J_ARRAY || v->type == J_OBJECT) {
        for (i = 0; i < v->n; i++) {
            j_free(&v->items[i]);
            if (v->type == J_OBJECT) free(v->keys[i]);
        }
        free(v->items);
        free(v->keys);
    }
    v->type = J_NULL;
}

static void j_error(JParser *p, const char *what) {
    size_t i;
    int line = 1, col = 1;
    if (p->err[0]) return; /* keep the first error */
    for (i = 0; i < p->pos && i < p->len; i++) {
        if (p->s[i] == '\n') {
            line++;
            col = 1;
        } else {
            col++;
        }
    }
    /* The wording of Python's json.JSONDecodeError, so both builds report a broken file alike. */
    snprintf(p->err, sizeof p->err, "%s: line %d column %d (char %lu)", what, line, col, (unsigned long)p->pos);
}

static void j_skip_ws(JParser *p) {
    while (p->pos < p->len) {
        char c = p->s[p->pos];
        if (c == ' ' || c == '\t' || c == '\n' || c == '\r') p->pos++;
        else break;
    }
}

static int j_literal(JParser *p, const char *word) {
    size_t n = strlen(word);
    if (p->len - p->pos >= n && memcmp(p->s + p->pos, word, n) == 0) {
        p->pos += n;
        return 1;
    }
    return 0;
}

static int j_parse_value(JParser *p, JValue *out);

static int j_hex4(JParser *p, unsigned *cp) {
    unsigned v = 0;
    int k;
    if (p->len - p->pos < 4) return 0;
    for (k = 0; k < 4; k++) {
        char c = p->s[p->pos + k];
        v <<= 4;
        if (c >= '0' && c <= '9') v |= (unsigned)(c - '0');
        else if (c >= 'a' && c <= 'f') v |= (unsigned)(c - 'a' + 10);
        else if (c >= 'A' && c <= 'F') v |= (unsigned)(c - 'A' + 10);
        else return 0;
    }
    p->pos += 4;
    *cp = v;
    return 1;
}

static int j_parse_string(JParser *p, char **out) {
    /* The decoded text is never longer than the raw text. */
    size_t start = ++p->pos, cap, n = 0;
    char *buf;
    size_t end = start;
    while (end < p->len && p->s[end] != '"') end += p->s[end] == '\\' ? 2 : 1;
    cap = end - start + 1;
    buf = (char *)malloc(cap + 4);
    if (!buf) {
        j_error(p, "out of memory");
        return 0;
    }
    for (;;) {
        char c;
        if (p->pos >= p->len) {
            free(buf);
            j_error(p, "Unterminated string");
            return 0;
        }
        c = p->s[p->pos++];
        if (c == '"') break;
        if ((unsigned char)c < 0x20) {
            p->pos--;
            free(buf);
            j_error(p, "Invalid control character in string");
            return 0;
        }
        if (c != '\\') {
            buf[n++] = c;
            continue;
        }
        if (p->pos >= p->len) {
            free(buf);
            j_error(p, "Unterminated string");
            return 0;
        }
        c = p->s[p->pos++];
        switch (c) {
        case '"': buf[n++] = '"'; break;
        case '\\': buf[n++] = '\\'; break;
        case '/': buf[n++] = '/'; break;
        case 'b': buf[n++] = '\b'; break;
        case 'f': buf[n++] = '\f'; break;
        case 'n': buf[n++] = '\n'; break;
        case 'r': buf[n++] = '\r'; break;
        case 't': buf[n++] = '\t'; break;
        case 'u': {
            unsigned cp;
            if (!j_hex4(p, &cp)) {
                free(buf);
                j_error(p, "Invalid \\uXXXX escape");
                return 0;
            }
            /* Non-ASCII text is never compared by the bank checks; keep it as UTF-8 anyway
             * (a lone surrogate becomes U+FFFD). */
            if (cp >= 0xD800 && cp <= 0xDFFF) cp = 0xFFFD;
            if (cp < 0x80) {
                buf[n++] = (char)cp;
            } else if (cp < 0x800) {
                buf[n++] = (char)(0xC0 | (cp >> 6));
                buf[n++] = (char)(0x80 | (cp & 0x3F));
            } else {
                buf[n++] = (char)(0xE0 | (cp >> 12));
                buf[n++] = (char)(0x80 | ((cp >> 6) & 0x3F));
                buf[n++] = (char)(0x80 | (cp & 0x3F));
            }
            break;
        }
        default:
            p->pos--;
            free(buf);
            j_error(p, "Invalid \\escape");
            return 0;
        }
    }
    buf[n] = '\0';
    *out = buf;
    return 1;
}

static int j_parse_number(JParser *p, JValue *out) {
    char tok[64];
    size_t start = p->pos, n;
    char point = localeconv()->decimal_point[0];
    char *end;
    const char *s = p->s;
    if (p->pos < p->len && s[p->pos] == '-') p->pos++;
    if (j_literal(p, "Infinity")) { /* Python's json reads these; the checks refuse them */
        out->type = J_NUMBER;
        out->num = s[start] == '-' ? -HUGE_VAL : HUGE_VAL;
        return 1;
    }
    if (p->pos >= p->len || s[p->pos] < '0' || s[p->pos] > '9') {
        p->pos = start;
        j_error(p, "Expecting value");
        return 0;
    }
    if (s[p->pos] == '0') p->pos++;
    else while (p->pos < p->len && s[p->pos] >= '0' && s[p->pos] <= '9') p->pos++;
    if (p->pos < p->len && s[p->pos] == '.') {
        p->pos++;
        if (p->pos >= p->len || s[p->pos] < '0' || s[p->pos] > '9') {
            j_error(p, "Invalid number");
            return 0;
        }
        while (p->pos < p->len && s[p->pos] >= '0' && s[p->pos] <= '9') p->pos++;
    }
    if (p->pos < p->len && (s[p->pos] == 'e' || s[p->pos] == 'E')) {
        p->pos++;
        if (p->pos < p->len && (s[p->pos] == '+' || s[p->pos] == '-')) p->pos++;
        if (p->pos >= p->len || s[p->pos] < '0' || s[p->pos] > '9') {
            j_error(p, "Invalid number");
            return 0;
        }
        while (p->pos < p->len && s[p->pos] >= '0' && s[p->pos] <= '9') p->pos++;
    }
    n = p->pos - start;
    if (n >= sizeof tok) {
        p->pos = start;
        j_error(p, "Number too long");
        return 0;
    }
    memcpy(tok, s + start, n);
    tok[n] = '\0';
    {
        char *dot = strchr(tok, '.');
        if (dot) *dot = point;
    }
    out->type = J_NUMBER;
    out->num = strtod(tok, &end);
    out->integer = strpbrk(tok, "eE") == NULL && strchr(tok, point) == NULL;
    return 1;
}

static int j_parse_container(JParser *p, JValue *out, int is_object) {
    int cap = 0;
    char close = is_object ? '}' : ']';
    out->type = is_object ? J_OBJECT : J_ARRAY;
    out->n = 0;
    out->items = NULL;
    out->keys = NULL;
    if (++p->depth > J_MAX_DEPTH) {
        j_error(p, "Nesting too deep");
        return 0;
    }
    p->pos++; /* the opening bracket */
    j_skip_ws(p);
    if (p->pos < p->len && p->s[p->pos] == close) {
        p->pos++;
        p->depth--;
        return 1;
    }
    for (;;) {
        char *key = NULL;
        j_skip_ws(p);
        if (is_object) {
            if (p->pos >= p->len || p->s[p->pos] != '"') {
                j_error(p, "Expecting property name enclosed in double quotes");
                return 0;
            }
            if (!j_parse_string(p, &key)) return 0;
            j_skip_ws(p);
            if (p->pos >= p->len || p->s[p->pos] != ':') {
                free(key);
                j_error(p, "Expecting ':' delimiter");
                return 0;
            }
            p->pos++;
        }
        if (out->n == cap) {
            int ncap = cap ? 2 * cap : 8;
            JValue *items = (JValue *)realloc(out->items, sizeof(JValue) * (size_t)ncap);
            char **keys;
            if (!items) {
                free(key);
                j_error(p, "out of memory");
                return 0;
            }
            out->items = items;
            keys = (char **)realloc(out->keys, sizeof(char *) * (size_t)ncap);
            if (!keys) {
                free(key);
                j_error(p, "out of memory");
                return 0;
            }
            out->keys = keys;
            cap = ncap;
        }
        out->keys[out->n] = key;
        out->items[out->n].type = J_NULL;
        out->n++;
        if (!j_parse_value(p, &out->items[out->n - 1])) return 0;
        j_skip_ws(p);
        if (p->pos < p->len && p->s[p->pos] == ',') {
            p->pos++;
            continue;
        }
        if (p->pos < p->len && p->s[p->pos] == close) {
            p->pos++;
            p->depth--;
            return 1;
        }
        j_error(p, is_object ? "Expecting ',' delimiter or '}'" : "Expecting ',' delimiter or ']'");
        return 0;
    }
}

static int j_parse_value(JParser *p, JValue *out) {
    char c;
    out->type = J_NULL;
    j_skip_ws(p);
    if (p->pos >= p->len) {
        j_error(p, "Expecting value");
        return 0;
    }
    c = p->s[p->pos];
    if (c == '{') return j_parse_container(p, out, 1);
    if (c == '[') return j_parse_container(p, out, 0);
    if (c == '"') {
        out->type = J_STRING;
        out->str = NULL;
        if (!j_parse_string(p, &out->str)) {
            out->type = J_NULL;
            return 0;
        }
        return 1;
    }
    if (j_literal(p, "true")) { out->type = J_TRUE; return 1; }
    if (j_literal(p, "false")) { out->type = J_FALSE; return 1; }
    if (j_literal(p, "null")) { out->type = J_NULL; return 1; }
    if (j_literal(p, "NaN")) { out->type = J_NUMBER; out->num = NAN; return 1; }
    return j_parse_number(p, out);
}

static const JValue *j_get(const JValue *obj, const char *key) {
    int i;
    if (obj->type != J_OBJECT) return NULL;
    for (i = 0; i < obj->n; i++)
        if (strcmp(obj->keys[i], key) == 0) return &obj->items[i];
    return NULL;
}

/* ---- bank checks -------------------------------------------------------------------------- */

static int fail(char *err, int err_size, const char *fmt, ...) {
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(err, (size_t)err_size, fmt, ap);
    va_end(ap);
    return -1;
}

static const char *type_name(const JValue *v) {
    switch (v->type) {
    case J_NULL: return "null";
    case J_TRUE:
    case J_FALSE: return "bool";
    case J_NUMBER: return "number";
    case J_STRING: return "str";
    case J_ARRAY: return "list";
    default: return "dict";
    }
}

static int is_string(const JValue *v, const char *s) { return v && v->type == J_STRING && strcmp(v->str, s) == 0; }

static int read_rows(const JValue *rows, const char *name, const char *where, int count, double *dst, char *err, int es) {
    int i, j;
    for (i = 0; i < count; i++) {
        const JValue *row = &rows->items[i];
        if (row->type != J_ARRAY || row->n != RBF_NUM_LEGS)
            return fail(err, es, "%s: %s row %d has %d values, expected 6", where, name, i + 1,
                        row->type == J_ARRAY ? row->n : 0);
        for (j = 0; j < RBF_NUM_LEGS; j++) {
            const JValue *v = &row->items[j];
            if (v->type != J_NUMBER)
                return fail(err, es, "%s: %s row %d holds a non-numeric value (a JSON %s)", where, name, i + 1, type_name(v));
            if (!isfinite(v->num))
                return fail(err, es, "%s: %s row %d holds a non-finite value %g", where, name, i + 1, v->num);
            dst[i * RBF_NUM_LEGS + j] = v->num;
        }
    }
    return 0;
}

/* The learner constants, defaults as LearnerParams.  A key the native learner does not know, or a
 * choice it does not implement, only rules out native online learning (inference needs none). */
static int read_params(const JValue *params, const char *where, RbfLearnerParams *lp, char *err, int es) {
    static const char *reals[] = {"activation_floor", "new_rule_below", "centre_noise_sd", "weight_noise_sd", "gamma_factor", "weight_clip"};
    double *dst[6];
    int i, k;
    memset(lp, 0, sizeof *lp); /* the fields beyond the paper at their paper values */
    lp->activation_floor = 0.78;
    lp->new_rule_below = 0.8;
    lp->centre_noise_sd = 0.05;
    lp->weight_noise_sd = 0.01;
    lp->gamma_factor = 0.01;
    lp->weight_clip = 1.0;
    lp->initial_rules = 2;
    lp->noise_on_inactive_rules = 1;
    lp->unsupported[0] = '\0';
    dst[0] = &lp->activation_floor;
    dst[1] = &lp->new_rule_below;
    dst[2] = &lp->centre_noise_sd;
    dst[3] = &lp->weight_noise_sd;
    dst[4] = &lp->gamma_factor;
    dst[5] = &lp->weight_clip;
    for (i = 0; i < params->n; i++) {
        const char *key = params->keys[i];
        const JValue *v = &params->items[i];
        int known = 0;
        for (k = 0; k < 6; k++) {
            if (strcmp(key, reals[k]) == 0) {
                if (v->type != J_NUMBER || !isfinite(v->num))
                    return fail(err, es, "%s: params.%s must be a finite number, got a JSON %s", where, key, type_name(v));
                *dst[k] = v->num;
                known = 1;
            }
        }
        if (known || strcmp(key, "mode") == 0) continue;
        if (strcmp(key, "initial_rules") == 0 && v->type == J_NUMBER && v->num >= 0 && v->num <= 1024 && v->num == (double)(int)v->num) {
            lp->initial_rules = (int)v->num;
        } else if (strcmp(key, "noise_on_inactive_rules") == 0 && (v->type == J_TRUE || v->type == J_FALSE)) {
            lp->noise_on_inactive_rules = v->type == J_TRUE;
        } else if (!lp->unsupported[0]) {
            /* Any other LearnerParams field must keep the default the native learner was written for. */
            const LearnerDefault *d = NULL;
            for (k = 0; k < (int)(sizeof LEARNER_DEFAULTS / sizeof LEARNER_DEFAULTS[0]); k++)
                if (strcmp(LEARNER_DEFAULTS[k].key, key) == 0) d = &LEARNER_DEFAULTS[k];
            if (!d) {
                snprintf(lp->unsupported, sizeof lp->unsupported, "params.%s (unknown to the native learner)", key);
            } else if (!(d->kind == 's' ? v->type == J_STRING && strcmp(v->str, d->text) == 0
                         : d->kind == 'b' ? (v->type == J_TRUE || v->type == J_FALSE) && (v->type == J_TRUE) == (d->number != 0.0)
                                          : v->type == J_NUMBER && v->num == d->number)) {
                char shown[64];
                if (v->type == J_STRING) snprintf(shown, sizeof shown, "%s", v->str);
                else if (v->type == J_NUMBER) snprintf(shown, sizeof shown, "%.17g", v->num);
                else snprintf(shown, sizeof shown, "a JSON %s", type_name(v));
                snprintf(lp->unsupported, sizeof lp->unsupported, "params.%s = %s (the native learner implements only %s)", key, shown,
                         d->kind == 's' ? d->text : d->kind == 'b' ? (d->number != 0.0 ? "true" : "false") : d->text);
            }
        }
    }
    return 0;
}

/* Optional "failed_leg": 1..6 (bank.py accepts any JSON number equal to one of them, not a bool);
 * absent or null: a six-legged network. */
static int read_failed_leg(const JValue *leg, const char *where, RbfNetwork *net, char *err, int es) {
    net->failed_leg = 0;
    if (!leg || leg->type == J_NULL) return 0;
    if (leg->type == J_NUMBER && leg->num >= 1.0 && leg->num <= 6.0 && leg->num == (double)(int)leg->num) {
        net->failed_leg = (int)leg->num;
        return 0;
    }
    if (leg->type == J_NUMBER) return fail(err, es, "%s: failed_leg must be a leg number 1..6, got %.17g", where, leg->num);
    if (leg->type == J_STRING) return fail(err, es, "%s: failed_leg must be a leg number 1..6, got '%s'", where, leg->str);
    if (leg->type == J_TRUE || leg->type == J_FALSE)
        return fail(err, es, "%s: failed_leg must be a leg number 1..6, got %s", where, leg->type == J_TRUE ? "True" : "False");
    return fail(err, es, "%s: failed_leg must be a leg number 1..6, got a JSON %s", where, type_name(leg));
}

/* Python's repr of what json read, for a message: numbers (an int as an int), strings, True,
 * False, None; arrays and objects are named by their JSON type. */
static const char *py_repr(const JValue *v, char *buf, size_t size) {
    if (!v) snprintf(buf, size, "None");
    else if (v->type == J_NUMBER && v->integer && fabs(v->num) < 1e16) snprintf(buf, size, "%.0f", v->num);
    else if (v->type == J_NUMBER) fmu_repr(v->num, buf);
    else if (v->type == J_STRING) snprintf(buf, size, "'%s'", v->str);
    else if (v->type == J_TRUE || v->type == J_FALSE) snprintf(buf, size, "%s", v->type == J_TRUE ? "True" : "False");
    else if (v->type == J_NULL) snprintf(buf, size, "None");
    else snprintf(buf, size, "a JSON %s", type_name(v));
    return buf;
}

/* Optional "turn": a number in [-1, 1] (bank.py: an int or float, not a bool, finite); absent: 0,
 * straight.  The message shows the value as Python's repr of what json read. */
static int read_turn(const JValue *turn, const char *where, RbfNetwork *net, char *err, int es) {
    char shown[200];
    net->turn = 0.0;
    if (!turn) return 0;
    if (turn->type == J_NUMBER && isfinite(turn->num) && turn->num >= -1.0 && turn->num <= 1.0) {
        net->turn = turn->num; /* py: float(turn) */
        return 0;
    }
    return fail(err, es, "%s: turn must be a number in [-1, 1], got %s", where, py_repr(turn, shown, sizeof shown));
}

/* py: bank.turn_limits_from: the bank's optional "turn_limits" (absent or null: none), each entry
 * {"failed_leg": 1..6, "turn": [-1, 1], "v_max": [0, 1]}, checked in file order as Python does,
 * no (failed_leg, turn) twice; kept sorted by (leg, turn, v_max). */
static int read_turn_limits(const JValue *root, const char *path, RbfBank *bank, char *err, int es) {
    const JValue *raw = j_get(root, "turn_limits");
    char w[4096 + 64], shown[200];
    int i, j, n, leg;
    int *legs;
    if (!raw || raw->type == J_NULL) return 0;
    if (raw->type != J_ARRAY) return fail(err, es, "%s: 'turn_limits' must be a list", path);
    n = raw->n;
    legs = (int *)malloc(sizeof(int) * (size_t)(n > 0 ? n : 1));
    bank->limit_turn = (double *)malloc(sizeof(double) * (size_t)(n > 0 ? n : 1));
    bank->limit_v = (double *)malloc(sizeof(double) * (size_t)(n > 0 ? n : 1));
    if (!legs || !bank->limit_turn || !bank->limit_v) {
        free(legs);
        return fail(err, es, "%s: out of memory", path);
    }
    for (i = 0; i < n; i++) {
        const JValue *e = &raw->items[i], *lv, *kv, *vv;
        const char *names[2] = {"turn", "v_max"};
        const JValue *vals[2];
        snprintf(w, sizeof w, "%s: turn_limits[%d]", path, i);
        if (e->type != J_OBJECT) {
            free(legs);
            return fail(err, es, "%s: expected a JSON object", w);
        }
        lv = j_get(e, "failed_leg");
        kv = j_get(e, "turn");
        vv = j_get(e, "v_max");
        /* py: isinstance(leg, bool) or leg not in range(1, 7) (a float equal to one of them is in) */
        if (!lv || lv->type != J_NUMBER || !(lv->num >= 1.0 && lv->num <= 6.0 && lv->num == (double)(int)lv->num)) {
            free(legs);
            return fail(err, es, "%s: failed_leg must be a leg number 1..6, got %s", w, py_repr(lv, shown, sizeof shown));
        }
        vals[0] = kv;
        vals[1] = vv;
        for (j = 0; j < 2; j++) {
            if (!vals[j] || vals[j]->type != J_NUMBER || !isfinite(vals[j]->num)) {
                free(legs);
                return fail(err, es, "%s: %s must be a number, got %s", w, names[j], py_repr(vals[j], shown, sizeof shown));
            }
        }
        if (!(kv->num >= -1.0 && kv->num <= 1.0)) {
            free(legs);
            return fail(err, es, "%s: turn must lie in [-1, 1], got %s", w, py_repr(kv, shown, sizeof shown));
        }
        if (!(vv->num >= 0.0 && vv->num <= 1.0)) {
            free(legs);
            return fail(err, es, "%s: v_max must lie in [0, 1], got %s", w, py_repr(vv, shown, sizeof shown));
        }
        legs[i] = (int)lv->num;
        bank->limit_turn[i] = kv->num;
        bank->limit_v[i] = vv->num;
    }
    for (i = 0; i < n; i++)
        for (j = 0; j < i; j++)
            if (legs[i] == legs[j] && bank->limit_turn[i] == bank->limit_turn[j]) {
                free(legs);
                return fail(err, es, "%s: turn_limits names a (failed_leg, turn) twice", path);
            }
    /* py: tuple(sorted(out)): by (leg, turn, v_max); (leg, turn) is unique */
    for (i = 1; i < n; i++) {
        int l = legs[i];
        double k = bank->limit_turn[i], v = bank->limit_v[i];
        for (j = i - 1; j >= 0 && (legs[j] > l || (legs[j] == l && bank->limit_turn[j] > k)); j--) {
            legs[j + 1] = legs[j];
            bank->limit_turn[j + 1] = bank->limit_turn[j];
            bank->limit_v[j + 1] = bank->limit_v[j];
        }
        legs[j + 1] = l;
        bank->limit_turn[j + 1] = k;
        bank->limit_v[j + 1] = v;
    }
    for (leg = 0; leg <= RBF_NUM_LEGS; leg++) {
        bank->limit_start[leg] = 0;
        bank->limit_size[leg] = 0;
    }
    for (i = n - 1; i >= 0; i--) {
        bank->limit_start[legs[i]] = i;
        bank->limit_size[legs[i]]++;
    }
    free(legs);
    return 0;
}

/* py: GaitPolicy's _entries: a failed-leg network trained at a turn is refused (the first in the
 * bank's v_d order, as the pythonfmu controller passes the records). */
static int check_failed_leg_turns(const RbfBank *bank, char *err, int es) {
    int i;
    for (i = 0; i < bank->count; i++) {
        const RbfNetwork *e = &bank->networks[i];
        if (e->failed_leg && e->turn != 0.0) {
            char shown[40];
            return fail(err, es,
                        "the bank holds a network for failed leg %d trained at turn %s; the policy plays failed-leg networks "
                        "trained straight (turn 0) only",
                        e->failed_leg, fmu_repr(e->turn, shown));
        }
    }
    return 0;
}

/* The bank's "policy" (bank.bank_policy): absent = nearest; any name this C code does not
 * implement is refused, naming it, rather than played as some other policy. */
static int read_policy(const JValue *root, const char *path, RbfBank *bank, char *err, int es) {
    const JValue *policy = j_get(root, "policy");
    bank->policy = BANK_POLICY_NEAREST;
    if (!policy) return 0;
    if (is_string(policy, "nearest")) return 0;
    if (is_string(policy, "adaptive")) {
        bank->policy = BANK_POLICY_ADAPTIVE;
        return 0;
    }
    if (is_string(policy, "lookahead")) {
        bank->policy = BANK_POLICY_LOOKAHEAD;
        return 0;
    }
    if (policy->type == J_STRING)
        return fail(err, es, "%s: unknown policy '%s' (known: nearest, adaptive, lookahead)", path, policy->str);
    return fail(err, es, "%s: unknown policy (a JSON %s; known: nearest, adaptive, lookahead)", path, type_name(policy));
}

static int read_network(const JValue *d, const char *where, RbfNetwork *net, char *err, int es) {
    static const char *required[] = {"v_d", "seed", "steps", "converged", "params", "centres", "weights"};
    const JValue *fmt, *ver, *v_d, *params, *floor, *centres, *weights;
    char missing[128] = "";
    size_t k;
    if (d->type != J_OBJECT) return fail(err, es, "%s: expected a JSON object, got %s", where, type_name(d));
    fmt = j_get(d, "format");
    if (!is_string(fmt, "hexgait.network"))
        return fail(err, es, "%s: 'format' must be 'hexgait.network', got %s", where,
                    fmt && fmt->type == J_STRING ? fmt->str : (fmt ? type_name(fmt) : "nothing"));
    ver = j_get(d, "format_version");
    if (!ver || ver->type != J_NUMBER || ver->num != 1.0)
        return fail(err, es, "%s: unsupported format_version (this hexgait reads 1)", where);
    for (k = 0; k < sizeof required / sizeof required[0]; k++) {
        if (!j_get(d, required[k])) {
            if (missing[0]) strncat(missing, ", ", sizeof missing - strlen(missing) - 1);
            strncat(missing, required[k], sizeof missing - strlen(missing) - 1);
        }
    }
    if (missing[0]) return fail(err, es, "%s: missing key(s) %s", where, missing);
    v_d = j_get(d, "v_d");
    if (v_d->type != J_NUMBER || !isfinite(v_d->num) || v_d->num < 0.0 || v_d->num > 1.0) {
        if (v_d->type == J_NUMBER) return fail(err, es, "%s: v_d must be a number in [0, 1], got %.17g", where, v_d->num);
        return fail(err, es, "%s: v_d must be a number in [0, 1], got a JSON %s", where, type_name(v_d));
    }
    params = j_get(d, "params");
    floor = j_get(params, "activation_floor");
    if (params->type != J_OBJECT) return fail(err, es, "%s: 'params' must be an object, got %s", where, type_name(params));
    /* LearnerParams defaults the floor to 0.78 when the key is absent. */
    if (floor && (floor->type != J_NUMBER || !isfinite(floor->num)))
        return fail(err, es, "%s: params.activation_floor must be a finite number", where);
    if (read_params(params, where, &net->params, err, es)) return -1;
    centres = j_get(d, "centres");
    weights = j_get(d, "weights");
    if (centres->type != J_ARRAY) return fail(err, es, "%s: 'centres' must be a list, got %s", where, type_name(centres));
    if (weights->type != J_ARRAY) return fail(err, es, "%s: 'weights' must be a list, got %s", where, type_name(weights));
    if (centres->n != weights->n) return fail(err, es, "%s: %d centres but %d weight rows", where, centres->n, weights->n);
    if (centres->n == 0) return fail(err, es, "%s: the network has no rules", where);
    net->v_d = v_d->num;
    net->activation_floor = floor ? floor->num : 0.78;
    net->rule_count = centres->n;
    net->centres = (double *)calloc((size_t)centres->n * RBF_NUM_LEGS, sizeof(double));
    net->weights = (double *)calloc((size_t)centres->n * RBF_NUM_LEGS, sizeof(double));
    if (!net->centres || !net->weights) return fail(err, es, "%s: out of memory", where);
    if (read_rows(centres, "centre", where, centres->n, net->centres, err, es)) return -1;
    if (read_rows(weights, "weight", where, weights->n, net->weights, err, es)) return -1;
    if (read_failed_leg(j_get(d, "failed_leg"), where, net, err, es)) return -1;
    return read_turn(j_get(d, "turn"), where, net, err, es); /* py: after failed_leg, as from_dict */
}

static int read_bank(const JValue *root, const char *path, RbfBank *bank, char *err, int es) {
    const JValue *fmt = j_get(root, "format"), *ver, *nets;
    char where[4096 + 64];
    int i;
    if (root->type != J_OBJECT || !is_string(fmt, "hexgait.bank"))
        return fail(err, es, "%s: not a hexgait bank ('format' must be 'hexgait.bank')", path);
    ver = j_get(root, "format_version");
    if (!ver || ver->type != J_NUMBER || ver->num != 1.0)
        return fail(err, es, "%s: unsupported format_version (this hexgait reads 1)", path);
    nets = j_get(root, "networks");
    if (!nets || nets->type != J_ARRAY || nets->n == 0) return fail(err, es, "%s: 'networks' must be a non-empty list", path);
    bank->networks = (RbfNetwork *)calloc((size_t)nets->n, sizeof(RbfNetwork));
    if (!bank->networks) return fail(err, es, "%s: out of memory", path);
    bank->count = nets->n;
    for (i = 0; i < nets->n; i++) {
        snprintf(where, sizeof where, "%s: networks[%d]", path, i);
        if (read_network(&nets->items[i], where, &bank->networks[i], err, es)) return -1;
    }
    /* py: after the networks, as bank_from_dict: the policy, then the turn_limits */
    if (read_policy(root, path, bank, err, es)) return -1;
    return read_turn_limits(root, path, bank, err, es);
}

/* Learner modes must agree across the bank (one set of learner constants per bank). */
static int check_modes(const JValue *root, const char *path, char *err, int es) {
    const JValue *nets = j_get(root, "networks");
    const char *first = NULL, *other = NULL;
    int i;
    for (i = 0; i < nets->n; i++) {
        const JValue *params = j_get(&nets->items[i], "params");
        const JValue *mode = params ? j_get(params, "mode") : NULL;
        const char *m = mode && mode->type == J_STRING ? mode->str : "paper"; /* LearnerParams default */
        if (!first) first = m;
        else if (strcmp(first, m) != 0 && !other) other = m;
    }
    if (other) {
        const char *a = strcmp(first, other) < 0 ? first : other, *b = a == first ? other : first;
        return fail(err, es, "weights resource %s mixes learner modes ['%s', '%s', ...]", path, a, b);
    }
    return 0;
}

/* Stable sort by v_d, as Python's sorted(records, key=v_d): the order decides ties. */
static void sort_by_speed(RbfBank *bank) {
    int i, j;
    for (i = 1; i < bank->count; i++) {
        RbfNetwork key = bank->networks[i];
        for (j = i - 1; j >= 0 && bank->networks[j].v_d > key.v_d; j--) bank->networks[j + 1] = bank->networks[j];
        bank->networks[j + 1] = key;
    }
}

int rbf_bank_load(const char *path, const char *resource_name, RbfBank *bank, char *err, int err_size) {
    FILE *f;
    char *text;
    long size;
    size_t got;
    JParser p;
    JValue root;
    int rc;
    char bank_err[1024];

    bank->count = 0;
    bank->networks = NULL;
    bank->groups = NULL;
    bank->lookahead_work = NULL;
    bank->limit_turn = NULL;
    bank->limit_v = NULL;
    memset(bank->limit_start, 0, sizeof bank->limit_start);
    memset(bank->limit_size, 0, sizeof bank->limit_size);
    bank->policy = BANK_POLICY_NEAREST;
    f = fopen(path, "rb");
    if (!f) {
        if (errno == ENOENT) return fail(err, err_size, "weights resource %s is missing (looked for %s)", resource_name, path);
        return fail(err, err_size, "weights resource %s cannot be read: %s", path, strerror(errno));
    }
    if (fseek(f, 0, SEEK_END) != 0 || (size = ftell(f)) < 0 || fseek(f, 0, SEEK_SET) != 0) {
        fclose(f);
        return fail(err, err_size, "weights resource %s cannot be read: %s", path, strerror(errno));
    }
    text = (char *)malloc((size_t)size + 1);
    if (!text) {
        fclose(f);
        return fail(err, err_size, "weights resource %s cannot be read: out of memory (%ld bytes)", path, size);
    }
    got = fread(text, 1, (size_t)size, f);
    fclose(f);
    text[got] = '\0';

    memset(&p, 0, sizeof p);
    p.s = text;
    p.len = got;
    rc = j_parse_value(&p, &root);
    if (rc) {
        j_skip_ws(&p);
        if (p.pos != p.len) {
            j_error(&p, "Extra data");
            rc = 0;
        }
    }
    if (!rc) {
        j_free(&root);
        free(text);
        return fail(err, err_size, "weights resource %s is corrupt: not valid JSON (%s)", path, p.err);
    }
    /* The order of the pythonfmu controller's checks: bank, then policy (GaitPolicy), then modes. */
    rc = read_bank(&root, path, bank, bank_err, (int)sizeof bank_err);
    if (!rc) {
        sort_by_speed(bank);
        rc = check_failed_leg_turns(bank, bank_err, (int)sizeof bank_err);
        if (!rc) rc = policy_prepare(bank, bank_err, (int)sizeof bank_err);
    }
    if (rc) fail(err, err_size, "weights resource is corrupt: %s", bank_err);
    else rc = check_modes(&root, path, err, err_size);
    j_free(&root);
    free(text);
    if (rc) rbf_bank_free(bank);
    return rc;
}

void rbf_bank_free(RbfBank *bank) {
    int i;
    for (i = 0; i < bank->count; i++) {
        free(bank->networks[i].centres);
        free(bank->networks[i].weights);
    }
    free(bank->networks);
    free(bank->groups);
    free(bank->limit_turn);
    free(bank->limit_v);
    bank->limit_turn = bank->limit_v = NULL;
    memset(bank->limit_size, 0, sizeof bank->limit_size);
    la_work_free(bank->lookahead_work);
    bank->lookahead_work = NULL;
    bank->groups = NULL;
    bank->networks = NULL;
    bank->count = 0;
}
