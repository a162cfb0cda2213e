/* The largest singular value of a network's weights, twin of gait_controller/core/network.py
 * (largest_singular_value: sqrt of the largest eigenvalue of W^T W by cyclic Jacobi,
 * _jacobi_eigenvalues), for several networks at once.
 *
 * The one implementation of the C code: the learner (rbf_learner.c, a batch of one) and the fast
 * path's lanes (gait_controller/training/_fastlearn.c, up to SV_MAX_LANES seeds in lockstep) both call it.
 * Same operations in the same order as Python, lane by lane: bit for bit equal results
 * (tests/test_fastpath.py, tests/test_native_learning.py).
 */
#ifndef HEXGAIT_SINGULAR_VALUE_H
#define HEXGAIT_SINGULAR_VALUE_H

#define SV_N 6         /* columns of the weight matrix: the legs */
#define SV_MAX_LANES 8 /* networks per sv_largest_many call */

typedef double SvGram[SV_N][SV_N];

/* py: the Gram matrix W^T W of rows[i*6 + j] (n rows), as largest_singular_value makes it. */
void sv_gram(SvGram g, const double *rows, int n);
/* out[l] = sqrt(max eigenvalue of g[l]) for l < k (1 <= k <= SV_MAX_LANES); g is overwritten. */
void sv_largest_many(SvGram *g, int k, double *out);
/* py: network.largest_singular_value(rows): one network (a batch of one). */
double sv_largest(const double *rows, int n);

#endif
