/* See hexapod_plant.h.  Comments "py:" quote the Python line each block mirrors. */
#include "hexapod_plant.h"

#include "fmu_libm.h"

static const int LEFT_LEGS[3] = {0, 1, 2};
static const int RIGHT_LEGS[3] = {3, 4, 5};

void hex_plant_init(HexPlant *p, double hip_spacing, double max_leglim) {
    double h = hip_spacing;
    p->hip_spacing = hip_spacing;
    p->max_leglim = max_leglim;
    p->hip_x[0] = h;
    p->hip_x[1] = 0.0;
    p->hip_x[2] = -h;
    p->hip_x[3] = -h;
    p->hip_x[4] = 0.0;
    p->hip_x[5] = h;
    hex_plant_reset(p);
}

void hex_plant_reset(HexPlant *p) {
    int i;
    for (i = 0; i < HEX_NUM_LEGS; i++) {
        p->leglim[i] = p->max_leglim / 2.0;
        p->stance[i] = 1;
        p->leg_ok[i] = 1;
    }
    p->x = 0.0;
    p->world_x = 0.0;
    p->world_y = 0.0;
    p->heading = 0.0;
    p->steps = 0;
    p->falls = 0;
}

double hex_plant_leglim_normalised(const HexPlant *p, int i) { return p->leglim[i] / p->max_leglim; }

/* Python's min()/max() over a list keep the first element unless a later one is strictly
 * smaller/larger; these do the same, so ties and signed zeros come out identical. */
static double py_min2(double a, double b) { return b < a ? b : a; }
static double py_max2(double a, double b) { return b > a ? b : a; }

/* py: centre_line_trace(foot_x, stance) -> (lo, hi) or None (returns 0). */
static int centre_line_trace(const double feet[HEX_NUM_LEGS], const int stance[HEX_NUM_LEGS], double *lo, double *hi) {
    double lmin = 0.0, lmax = 0.0, rmin = 0.0, rmax = 0.0;
    int nl = 0, nr = 0, k;
    for (k = 0; k < 3; k++) {
        int i = LEFT_LEGS[k];
        if (!stance[i]) continue;
        if (nl == 0) {
            lmin = lmax = feet[i];
        } else {
            lmin = py_min2(lmin, feet[i]);
            lmax = py_max2(lmax, feet[i]);
        }
        nl++;
    }
    for (k = 0; k < 3; k++) {
        int i = RIGHT_LEGS[k];
        if (!stance[i]) continue;
        if (nr == 0) {
            rmin = rmax = feet[i];
        } else {
            rmin = py_min2(rmin, feet[i]);
            rmax = py_max2(rmax, feet[i]);
        }
        nr++;
    }
    if (nl == 0 || nr == 0) return 0;
    *lo = (lmin + rmin) / 2.0;
    *hi = (lmax + rmax) / 2.0;
    return 1;
}

/* py: min(leglim[i] for i in side if new[i]); the caller knows there is one. */
static double side_min(const int side[3], const double leglim[HEX_NUM_LEGS], const int new_stance[HEX_NUM_LEGS]) {
    double v = 0.0;
    int k, n = 0;
    for (k = 0; k < 3; k++) {
        int i = side[k];
        if (!new_stance[i]) continue;
        v = n == 0 ? leglim[i] : py_min2(v, leglim[i]);
        n++;
    }
    return v;
}

void hex_transition_turn(const double hip_x[HEX_NUM_LEGS], double max_leglim, const double leglim[HEX_NUM_LEGS],
                         const int stance_now[HEX_NUM_LEGS], const int leg_ok[HEX_NUM_LEGS], const int command[HEX_NUM_LEGS],
                         double v_d, double turn, HexStepResult *out, double after[HEX_NUM_LEGS]) {
    int new_stance[HEX_NUM_LEGS];
    double feet[HEX_NUM_LEGS];
    double m = max_leglim;
    double half = m / 2.0;
    double old_lo = 0.0, old_hi = 0.0, new_lo = 0.0, new_hi = 0.0;
    double lim_p, lim_l, dx, travel;
    int has_old, has_new, sply, overlap, i, ndown = 0;

    for (i = 0; i < HEX_NUM_LEGS; i++) {
        /* py: new = [bool(s) and ok for s, ok in zip(command, leg_ok)] */
        new_stance[i] = (command[i] != 0) && (leg_ok[i] != 0);
        out->stance[i] = new_stance[i];
        /* py: hx + lim - half  (left to right) */
        feet[i] = (hip_x[i] + leglim[i]) - half;
    }
    has_old = centre_line_trace(feet, stance_now, &old_lo, &old_hi);
    has_new = centre_line_trace(feet, new_stance, &new_lo, &new_hi);

    sply = has_new && new_lo <= 0.0 && 0.0 <= new_hi;
    overlap = has_old && has_new && py_max2(old_lo, new_lo) <= py_min2(old_hi, new_hi);
    lim_p = has_new ? py_max2(new_hi, 0.0) / m : 0.0;
    lim_l = 0.0;
    {
        double down_min = 0.0;
        for (i = 0; i < HEX_NUM_LEGS; i++) {
            if (!new_stance[i]) continue;
            down_min = ndown == 0 ? leglim[i] : py_min2(down_min, leglim[i]);
            ndown++;
        }
        if (ndown > 0) lim_l = down_min / m;
    }
    out->lim_p = lim_p;
    out->lim_l = lim_l;
    out->sply = sply;
    out->traces_overlap = overlap;

    if (!(sply && overlap)) {
        out->stable = 0;
        out->dx = 0.0;
        out->d_left = 0.0;
        out->d_right = 0.0;
        for (i = 0; i < HEX_NUM_LEGS; i++) after[i] = leglim[i];
        return;
    }
    out->stable = 1;
    if (turn == 0.0) {
        /* py: dx = min(v_d, lim_p, lim_l) */
        dx = py_min2(py_min2(v_d, lim_p), lim_l);
        travel = dx * m;
        for (i = 0; i < HEX_NUM_LEGS; i++) {
            /* Eq. 6; the clamp absorbs the last-bit rounding of (lim_l * m) when dx == lim_l. */
            after[i] = new_stance[i] ? py_max2(leglim[i] - travel, 0.0) : m;
        }
        out->dx = dx;
        out->d_left = dx;
        out->d_right = dx;
        return;
    }
    {
        /* Turning: one scale factor sigma on both sides' strides (a stable step has stance legs
         * on both sides, so lim_left and lim_right exist). */
        double s_left = v_d * (1.0 - turn);
        double s_right = v_d * (1.0 + turn);
        double lim_left = side_min(LEFT_LEGS, leglim, new_stance) / m;
        double lim_right = side_min(RIGHT_LEGS, leglim, new_stance) / m;
        double sigma, d_left, d_right, travel_left, travel_right;
        if (v_d == 0.0) {
            sigma = 0.0;
        } else {
            sigma = py_min2(1.0, lim_p / v_d);
            if (s_left != 0.0) sigma = py_min2(sigma, lim_left / s_left);
            if (s_right != 0.0) sigma = py_min2(sigma, lim_right / s_right);
        }
        d_left = sigma * s_left;
        d_right = sigma * s_right;
        dx = sigma * v_d;
        travel_left = d_left * m;
        travel_right = d_right * m;
        for (i = 0; i < HEX_NUM_LEGS; i++) {
            /* legs 0-2 are the left ones (LEFT_LEGS) */
            after[i] = new_stance[i] ? py_max2(leglim[i] - (i < 3 ? travel_left : travel_right), 0.0) : m;
        }
        out->dx = dx;
        out->d_left = d_left;
        out->d_right = d_right;
    }
}

void hex_transition(const double hip_x[HEX_NUM_LEGS], double max_leglim, const double leglim[HEX_NUM_LEGS],
                    const int stance_now[HEX_NUM_LEGS], const int leg_ok[HEX_NUM_LEGS], const int command[HEX_NUM_LEGS], double v_d,
                    HexStepResult *out, double after[HEX_NUM_LEGS]) {
    hex_transition_turn(hip_x, max_leglim, leglim, stance_now, leg_ok, command, v_d, 0.0, out, after);
}

void hex_advance_pose(double *world_x, double *world_y, double *heading, double dx, double d_left, double d_right, double max_leglim) {
    /* py: dpsi = (d_right - d_left) * max_leglim / (2.0 * HALF_WIDTH) */
    double dpsi = (d_right - d_left) * max_leglim / (2.0 * HEX_HALF_WIDTH);
    double mid = *heading + dpsi / 2.0;
    double c, s, travel;
    if (mid == 0.0) {
        /* cos(+-0) = 1 and sin(+-0) = +-0 exactly: a straight walk needs no libm */
        c = 1.0;
        s = mid;
    } else {
        c = fmu_cos(mid);
        s = fmu_sin(mid);
    }
    travel = dx * max_leglim;
    *world_x = *world_x + travel * c;
    *world_y = *world_y + travel * s;
    *heading = *heading + dpsi;
}

void hex_plant_step_turn(HexPlant *p, const int command[HEX_NUM_LEGS], double v_d, double turn, HexStepResult *out) {
    double after[HEX_NUM_LEGS];
    double m = p->max_leglim;
    int i;
    p->steps += 1;
    hex_transition_turn(p->hip_x, p->max_leglim, p->leglim, p->stance, p->leg_ok, command, v_d, turn, out, after);
    if (!out->stable) {
        p->falls += 1;
        return;
    }
    for (i = 0; i < HEX_NUM_LEGS; i++) {
        p->leglim[i] = after[i];
        p->stance[i] = out->stance[i];
    }
    /* py: self.x += res.dx * m */
    p->x += out->dx * m;
    hex_advance_pose(&p->world_x, &p->world_y, &p->heading, out->dx, out->d_left, out->d_right, m);
}

void hex_plant_step(HexPlant *p, const int command[HEX_NUM_LEGS], double v_d, HexStepResult *out) {
    hex_plant_step_turn(p, command, v_d, 0.0, out);
}
