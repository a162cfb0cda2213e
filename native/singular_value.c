/* See singular_value.h.
 *
 * With GCC or Clang the Jacobi sweeps of up to SV_MAX_LANES matrices run side by side, entry
 * (p, q) of every lane in one vector (vector extension): one instruction does the same IEEE
 * operation for every lane, and the long dependency chains of one lane (divide, square root)
 * no longer leave the processor idle.  Each lane's numbers are computed exactly as alone: a lane
 * that must not rotate (converged, or a[p][q] == 0 where Python says `continue`) keeps its bits
 * through a bitwise select, never through arithmetic.  Two widths: 8 lanes, and 2 for a batch
 * of one or two.  Other C99 compilers get the same code with one lane of plain doubles. */
#include "singular_value.h"

#include <math.h>
#include <string.h>

#include "fmu_libm.h"

/* SV_PORTABLE: the one-lane code even with GCC or Clang (to test it). */
#if (defined(__GNUC__) || defined(__clang__)) && !defined(SV_PORTABLE)
#define SV_VECTORS 1
#else
#define SV_VECTORS 0
#endif

#if SV_VECTORS && defined(__SSE2__)
#include <emmintrin.h>
#endif

/* Python's max() of two floats keeps the first of equal values. */
static double sv_py_max(double cur, double v) { return (v > cur) ? v : cur; }

void sv_gram(SvGram g, const double *rows, int n) {
    int i, p, q;
    for (p = 0; p < SV_N; p++)
        for (q = 0; q < SV_N; q++) g[p][q] = 0.0;
    for (i = 0; i < n; i++) {
        const double *r = rows + (long)i * SV_N;
        for (p = 0; p < SV_N; p++) {
            double rp = r[p];
            if (rp != 0.0)
                for (q = p; q < SV_N; q++) g[p][q] += rp * r[q];
        }
    }
    for (p = 0; p < SV_N; p++)
        for (q = 0; q < p; q++) g[p][q] = g[q][p];
}

/* py: network._jacobi_eigenvalues on g[0..k-1] (k <= W lanes), then sqrt(max(eigenvalues)).
 * Needs per width W: types vd##W (W doubles) and vm##W (W masks: all bits set or none), and the
 * macros SV_LANE (lane l of a value), SV_MASK (a comparison as a mask), SV_SQRT (square roots in
 * place), SV_SELECT (mask ? yes : no, bit for bit), SV_SIGN_ONE (copysign(1, t)), SV_ABS (fabs). */
#define SV_DEFINE_JACOBI(W)                                                                        \
    static void sv_jacobi##W(SvGram *g, int k, double *out) {                                      \
        vd##W a[SV_N][SV_N];                                                                       \
        int on[W], sweep, p, q, kk, l, i;                                                          \
        for (l = 0; l < W; l++) on[l] = l < k;                                                     \
        for (p = 0; p < SV_N; p++)                                                                 \
            for (q = 0; q < SV_N; q++)                                                             \
                for (l = 0; l < W; l++) /* idle lanes: harmless numbers, masked off */            \
                    SV_LANE(a[p][q], l) = l < k ? g[l][p][q] : (p == q ? 1.0 : 0.0);               \
        for (sweep = 0; sweep < 50; sweep++) {                                                     \
            vd##W off = {0}, scale = {0};                                                          \
            vm##W onm;                                                                             \
            int any = 0;                                                                           \
            for (p = 0; p < SV_N; p++)                                                             \
                for (q = p + 1; q < SV_N; q++) off += a[p][q] * a[p][q];                           \
            for (p = 0; p < SV_N; p++) scale += a[p][p] * a[p][p];                                 \
            for (l = 0; l < W; l++) {                                                              \
                if (on[l] && (SV_LANE(off, l) <= 1e-30 * SV_LANE(scale, l) || SV_LANE(off, l) == 0.0)) \
                    on[l] = 0;                                                                     \
                any |= on[l];                                                                      \
                SV_LANE(onm, l) = on[l] ? -1LL : 0LL;                                              \
            }                                                                                      \
            if (!any) break;                                                                       \
            for (p = 0; p < SV_N - 1; p++) {                                                       \
                for (q = p + 1; q < SV_N; q++) {                                                   \
                    vm##W act = SV_MASK(a[p][q] != 0.0) & onm;                                     \
                    vd##W apq, theta, t, c, s, root;                                               \
                    int any_act = 0;                                                               \
                    for (l = 0; l < W; l++) any_act |= SV_LANE(act, l) != 0;                       \
                    if (!any_act) continue;                                                        \
                    apq = a[p][q];                                                                 \
                    theta = (a[q][q] - a[p][p]) / (2.0 * apq);                                     \
                    root = theta * theta + 1.0;                                                    \
                    SV_SQRT(W, root);                                                              \
                    t = SV_SIGN_ONE(W, theta) / (SV_ABS(W, theta) + root);                         \
                    root = t * t + 1.0;                                                            \
                    SV_SQRT(W, root);                                                              \
                    c = 1.0 / root;                                                                \
                    s = t * c;                                                                     \
                    for (kk = 0; kk < SV_N; kk++) {                                                \
                        vd##W akp = a[kk][p], akq = a[kk][q];                                      \
                        a[kk][p] = SV_SELECT(W, act, c * akp - s * akq, akp);                        \
                        a[kk][q] = SV_SELECT(W, act, s * akp + c * akq, akq);                        \
                    }                                                                              \
                    for (kk = 0; kk < SV_N; kk++) {                                                \
                        vd##W apk = a[p][kk], aqk = a[q][kk];                                      \
                        a[p][kk] = SV_SELECT(W, act, c * apk - s * aqk, apk);                        \
                        a[q][kk] = SV_SELECT(W, act, s * apk + c * aqk, aqk);                        \
                    }                                                                              \
                }                                                                                  \
            }                                                                                      \
        }                                                                                          \
        for (l = 0; l < k; l++) { /* py: max(eigenvalues): the first of the largest */            \
            double m = SV_LANE(a[0][0], l);                                                        \
            for (i = 1; i < SV_N; i++) m = sv_py_max(m, SV_LANE(a[i][i], l));                      \
            out[l] = fmu_sqrt(m);                                                                  \
        }                                                                                          \
    }

#if SV_VECTORS

#define SV_LANE(v, l) ((v)[l])
#define SV_MASK(cmp) (cmp)
#define SV_SIGNBIT(W) ((vm##W){0} + (long long)0x8000000000000000ULL)
#define SV_SELECT(W, mask, yes, no) ((vd##W)(((vm##W)(yes) & (mask)) | ((vm##W)(no) & ~(mask))))
/* copysign(1.0, t): the sign bit of t on the bits of 1.0; fabs(t): the sign bit cleared */
#define SV_SIGN_ONE(W, t) ((vd##W)(((vm##W)(t) & SV_SIGNBIT(W)) | ((vm##W){0} + 0x3ff0000000000000LL)))
#define SV_ABS(W, t) ((vd##W)((vm##W)(t) & ~SV_SIGNBIT(W)))
#if defined(__SSE2__)
/* sqrtpd is the same correctly rounded operation as sqrt() */
#define SV_SQRT(W, v)                                                                              \
    do {                                                                                           \
        union {                                                                                    \
            vd##W whole;                                                                           \
            __m128d half[W / 2];                                                                   \
        } u_;                                                                                      \
        int i_;                                                                                    \
        u_.whole = (v);                                                                            \
        for (i_ = 0; i_ < W / 2; i_++) u_.half[i_] = _mm_sqrt_pd(u_.half[i_]);                     \
        (v) = u_.whole;                                                                            \
    } while (0)
#else
#define SV_SQRT(W, v)                                                                              \
    do {                                                                                           \
        int i_;                                                                                    \
        for (i_ = 0; i_ < W; i_++) (v)[i_] = fmu_sqrt((v)[i_]);                                    \
    } while (0)
#endif
#define SV_DEFINE_LANES(W)                                                                         \
    typedef double vd##W __attribute__((vector_size(8 * W)));                                      \
    typedef long long vm##W __attribute__((vector_size(8 * W)));                                   \
    SV_DEFINE_JACOBI(W)

SV_DEFINE_LANES(2)
SV_DEFINE_LANES(8)

void sv_largest_many(SvGram *g, int k, double *out) {
    if (k <= 2) sv_jacobi2(g, k, out);
    else sv_jacobi8(g, k, out);
}

#else /* any other C99 compiler: one lane of plain doubles */

typedef double vd1;
typedef long long vm1;
#define SV_LANE(v, l) (v)
#define SV_MASK(cmp) ((cmp) ? -1LL : 0LL)
#define SV_SQRT(W, v) ((v) = fmu_sqrt(v))
#define SV_SELECT(W, mask, yes, no) ((mask) ? (yes) : (no))
#define SV_SIGN_ONE(W, t) copysign(1.0, (t))
#define SV_ABS(W, t) fabs(t)
SV_DEFINE_JACOBI(1)

void sv_largest_many(SvGram *g, int k, double *out) {
    int l;
    for (l = 0; l < k; l++) sv_jacobi1(g + l, 1, out + l);
}

#endif

double sv_largest(const double *rows, int n) {
    SvGram g;
    double out;
    sv_gram(g, rows, n);
    sv_largest_many(&g, 1, &out);
    return out;
}
