/* The paper's simplified static-stability hexapod (section 2), able to turn, in C.
 *
 * A line-by-line twin of plant_models/hexapod.py: the same operations in the same order, so that
 * built with -ffp-contract=off (no fused multiply-add) and without -ffast-math it gives the same
 * doubles bit for bit (cos and sin of the pose are the C library's, as Python's math module's:
 * through fmu_libm.h, so a host that has not loaded libm must call fmu_libm_load() first).
 * tests/test_native_equivalence.py checks this on long random command and turn sequences.
 */
#ifndef HEXGAIT_HEXAPOD_PLANT_H
#define HEXGAIT_HEXAPOD_PLANT_H

#define HEX_NUM_LEGS 6
#define HEX_HALF_WIDTH 6.0 /* py: HALF_WIDTH, w: the feet's distance from the centre line, units */

typedef struct {
    double hip_spacing;          /* H, units */
    double max_leglim;           /* units */
    double hip_x[HEX_NUM_LEGS];  /* +H, 0, -H, -H, 0, +H */
    double leglim[HEX_NUM_LEGS]; /* remaining backward travel, units */
    int stance[HEX_NUM_LEGS];    /* 1 = power stroke */
    int leg_ok[HEX_NUM_LEGS];    /* 0 = the leg cannot bear load */
    double x;                    /* body position, units (distance walked) */
    double world_x, world_y;     /* position in the world, units */
    double heading;              /* radians, counter-clockwise, not wrapped */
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
    double d_left, d_right;   /* realised strides of the left / right stance legs (0.0 after a fall) */
} HexStepResult;

/* Geometry and start state; the caller has checked hip_spacing >= 0 and max_leglim > 0. */
void hex_plant_init(HexPlant *p, double hip_spacing, double max_leglim);
/* Start state: all legs down at half travel, all legs able to bear load, counters zero. */
void hex_plant_reset(HexPlant *p);
/* Normalised leglim of leg i (the network input). */
double hex_plant_leglim_normalised(const HexPlant *p, int i);
/* One gait step: commanded strokes (1 = power stroke) at speed v_d in [0, 1] and turn in [-1, 1]
 * (both checked by the caller).  hex_transition_turn plus the counters, the body position and the
 * world pose, as HexapodPlant.step. */
void hex_plant_step_turn(HexPlant *p, const int command[HEX_NUM_LEGS], double v_d, double turn, HexStepResult *out);
/* hex_plant_step_turn with turn 0 (straight). */
void hex_plant_step(HexPlant *p, const int command[HEX_NUM_LEGS], double v_d, HexStepResult *out);

/* py: advance_pose(world_x, world_y, heading, dx, d_left, d_right, max_leglim): the pose after one
 * stable step, in place. */
void hex_advance_pose(double *world_x, double *world_y, double *heading, double dx, double d_left, double d_right, double max_leglim);

/* py: transition(hip_x, max_leglim, leglim, stance_now, leg_ok, command, v_d, turn): one gait step
 * as a pure function.  Fills out and after (the new leglim in units; after a fall the given leglim,
 * unchanged).  after may not alias leglim.  turn == 0 is the straight step, operation for
 * operation.  The plant (hex_plant_step_turn) and the controller's look-ahead (lookahead.c) both
 * step with this one function, as the Python plant and policy do. */
void hex_transition_turn(const double hip_x[HEX_NUM_LEGS], double max_leglim, const double leglim[HEX_NUM_LEGS],
                         const int stance_now[HEX_NUM_LEGS], const int leg_ok[HEX_NUM_LEGS], const int command[HEX_NUM_LEGS],
                         double v_d, double turn, HexStepResult *out, double after[HEX_NUM_LEGS]);
/* hex_transition_turn with turn 0 (py: transition(...) with its default turn). */
void hex_transition(const double hip_x[HEX_NUM_LEGS], double max_leglim, const double leglim[HEX_NUM_LEGS],
                    const int stance_now[HEX_NUM_LEGS], const int leg_ok[HEX_NUM_LEGS], const int command[HEX_NUM_LEGS], double v_d,
                    HexStepResult *out, double after[HEX_NUM_LEGS]);

#endif
