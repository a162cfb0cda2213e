/* See rbf_network.h. */
#include "rbf_network.h"

#include <math.h>

int rbf_output_active(const RbfNetwork *net, const double x[RBF_NUM_LEGS], int out[RBF_NUM_LEGS]) {
    double sums[RBF_NUM_LEGS] = {0.0, 0.0, 0.0, 0.0, 0.0, 0.0};
    int i, j, active = 0;
    for (i = 0; i < net->rule_count; i++) {
        const double *c = net->centres + (long)i * RBF_NUM_LEGS;
        const double *w = net->weights + (long)i * RBF_NUM_LEGS;
        /* py: 1.0 - (abs(x0 - c[0]) + abs(x1 - c[1]) + ... + abs(x5 - c[5])) / 6.0 */
        double s = fabs(x[0] - c[0]);
        double a;
        s = s + fabs(x[1] - c[1]);
        s = s + fabs(x[2] - c[2]);
        s = s + fabs(x[3] - c[3]);
        s = s + fabs(x[4] - c[4]);
        s = s + fabs(x[5] - c[5]);
        a = 1.0 - s / 6.0;
        /* py: a if a > floor else 0.0, then only rules with a != 0.0 contribute */
        if (!(a > net->activation_floor)) continue;
        if (a == 0.0) continue; /* only possible with a negative floor; Python skips it too */
        active++;
        for (j = 0; j < RBF_NUM_LEGS; j++) sums[j] += w[j] * a;
    }
    for (j = 0; j < RBF_NUM_LEGS; j++) out[j] = sums[j] > 0.0;
    return active;
}

void rbf_output(const RbfNetwork *net, const double x[RBF_NUM_LEGS], int out[RBF_NUM_LEGS]) {
    (void)rbf_output_active(net, x, out);
}
