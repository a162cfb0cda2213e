/* See rbf_network.h. */
#include "rbf_network.h"

#include <math.h>

void rbf_output(const RbfNetwork *net, const double x[RBF_NUM_LEGS], int out[RBF_NUM_LEGS]) {
    double sums[RBF_NUM_LEGS] = {0.0, 0.0, 0.0, 0.0, 0.0, 0.0};
    int i, j;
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
        for (j = 0; j < RBF_NUM_LEGS; j++) sums[j] += w[j] * a;
    }
    for (j = 0; j < RBF_NUM_LEGS; j++) out[j] = sums[j] > 0.0;
}

int rbf_bank_select(const RbfBank *bank, double v_d) {
    int best = 0, i;
    double best_d = fabs(bank->networks[0].v_d - v_d);
    for (i = 1; i < bank->count; i++) {
        double d = fabs(bank->networks[i].v_d - v_d);
        if (d < best_d) {
            best = i;
            best_d = d;
        }
    }
    return best;
}
