/* The paper's simplified static-stability hexapod (section 2, DESIGN section 2) in C.
 *
 * A line-by-line twin of plant_models/hexapod.py: the same operations in the same order, so that
 * built with -ffp-contract=off (no fused multiply-add) and without -ffast-math it gives the same
 * doubles bit for bit.  tests/test_native_plant.py checks this on long random command sequences.
 */
#ifndef HEXGAIT_HEXAPOD_PLANT_H
#define HEXGAIT_HEXAPOD_PLANT_H

#define HEX_NUM_LEGS 6

typedef struct {
    double hip_spacing;          /* H, units */
    double max_leglim;           /* units */
    double hip_x[HEX_NUM_LEGS];  /* +H, 0, -H, -H, 0, +H */
    double leglim[HEX_NUM_LEGS]; /* remaining backward travel, units */
    int stance[HEX_NUM_LEGS];    /* 1 = power stroke */
    int leg_ok[HEX_NUM_LEGS];    /* 0 = the leg cannot bear load */
    double x;                    /* body position, units */
    long long steps;
    long long falls;
} HexPlant;

typedef struct {
    int stable;
    double dx;    /* normalised by max_leglim */
    double lim_p; /* 0.0 where undefined, as the Python StepResult */
    double lim_l;
    int sply;
    int traces_overlap;
    int stance[HEX_NUM_LEGS]; /* the stance set that was tried */
} HexStepResult;

/* Geometry and start state; the caller has checked hip_spacing >= 0 and max_leglim > 0. */
void hex_plant_init(HexPlant *p, double hip_spacing, double max_leglim);
/* Start state: all legs down at half travel, all legs able to bear load, counters zero. */
void hex_plant_reset(HexPlant *p);
/* Normalised leglim of leg i (the network input). */
double hex_plant_leglim_normalised(const HexPlant *p, int i);
/* One gait step: commanded strokes (1 = power stroke) at speed v_d in [0, 1] (checked by caller).
 * hex_transition plus the counters and the body position, as HexapodPlant.step. */
void hex_plant_step(HexPlant *p, const int command[HEX_NUM_LEGS], double v_d, HexStepResult *out);

/* py: transition(hip_x, max_leglim, leglim, stance_now, leg_ok, command, v_d): one gait step as a
 * pure function.  Fills out and after (the new leglim in units; after a fall the given leglim,
 * unchanged).  after may not alias leglim.  The plant (hex_plant_step) and the controller's
 * look-ahead (lookahead.c) both step with this one function, as the Python plant and policy do. */
void hex_transition(const double hip_x[HEX_NUM_LEGS], double max_leglim, const double leglim[HEX_NUM_LEGS],
                    const int stance_now[HEX_NUM_LEGS], const int leg_ok[HEX_NUM_LEGS], const int command[HEX_NUM_LEGS], double v_d,
                    HexStepResult *out, double after[HEX_NUM_LEGS]);

#endif
