/**
 * @file fz_step_q15.h
 * @brief The control step of fz_step.h in fixed point, for MCUs without an FPU (AVR, Cortex-M0+).
 *
 * fz_step_q15() makes the same decisions as fz_step() (supervisor, FPD controllers, mixing with
 * ratio-preserving desaturation, ESC map) with integers only: no float operation, no heap, no
 * division. It needs a build with FZ_TABLE_FORMAT == FZ_FORMAT_Q15 (the default on AVR) and the generated configuration `<name>_q15.h` / `<name>_q15.c` (fuzzygen generate).
 *
 * Number formats (all rounding listed here is what the Python mirror fuzzygen.targets.fixed
 * reproduces bit for bit):
 *
 *  - Measurements are integers: lengths in mm (FZ_Q15_UNITS_PER_M), angles in 0.01 deg
 *    (FZ_Q15_UNITS_PER_DEG). Differences (errors e and their change per period) saturate to
 *    int32 instead of wrapping.
 *  - Table inputs (fz_q15_scale_t): w = clamp(v, lo, hi) * pre, q = sat16(w + floor((w * mul + add) / 2^16)),
 *    i.e. v times a 17-bit multiplier pre * (1 + mul / 2^16), pre = 2^p. The generator picks them
 *    so that q is within 0.25 count (before the floor) of the exact map floor(v / (k * units) *
 *    32768 + 0.5) the float path's fz_input_q15() computes; [lo, hi] are where q saturates.
 *  - Supervisor: the same rules as fz_step() (a usable frame beyond detect_range records the
 *    errors, distance has_prev 2, and wall_heading = sat(heading - sat(9000 - psi_hat)) with
 *    imu_valid; a lost frame after a near sighting holds while the frames stay lost, with
 *    min(0, T_N1(e_last, 0)) for hold_steps periods; after a far one too, neutral, until
 *    off = sat(heading - wall_heading), wrapped once by 36000 into [-18000, 18000], reaches
 *    |off| >= 9000 with imu_valid: then the wall is forgotten, CRUISE). lvs_status: usable
 *    with FZ_LVS_D_ONLY or FZ_LVS_D_PSI, psi_hat read only with FZ_LVS_D_PSI; nothing seen
 *    and a missing frame (FZ_LVS_NO_FRAME or a value above FZ_LVS_D_PSI): HOLD, neutral,
 *    heading held; nothing seen and FZ_LVS_NO_WALL: CRUISE. A far sighting with FZ_LVS_D_ONLY
 *    records e_d, resets the orientation FPD and sets wall_heading = heading. Braking for the
 *    speed seen in CRUISE with brake_k, in the same whole mm as fz_step().
 *  - Heading hold in CRUISE and in HOLD after a far sighting (fz_step()'s rule): with imu_valid,
 *    heading_hold = heading on the first such step after AVOID, a near HOLD, an IMU outage or
 *    init (heading.has_prev 0), then
 *    e = sat(heading - heading_hold), minus 36000 above 18000, plus 36000 below -18000, doubled
 *    (saturated to int32), goes through the orientation FPD (its maps, no gap map) with the state s->heading. The
 *    same hold runs in HOLD with nothing seen, in AVOID with FZ_LVS_D_ONLY (instead of the
 *    orientation FPD, whose state is reset) and in a near HOLD while heading.has_prev is set
 *    (the AVOID step before it held the heading). Every other AVOID step and near HOLD step,
 *    and every step without imu_valid, clears heading.has_prev.
 *  - No chatter (fz_step()'s rule): T_N1 and T_N2,RM pass only from |T| >= FZ_HYST_*_ON_Q15 on
 *    and while their sign stays and |T| >= FZ_HYST_*_OFF_Q15, else they are 0 (LM with RM);
 *    the passing signs are s->dir_n1, s->dir_n2.
 *  - Rate after a dropout: like fz_step(), HOLD keeps the distance and orientation FPD states,
 *    and the first AVOID step after n HOLD periods maps the change e - e_prev over the n + 1
 *    periods with the gap's own rate map (fz_q15_gap_scale_t, gap_de[k][n - 1]; n is capped at
 *    hold_steps; a longer gap uses the hold_steps map).
 *  - Table outputs: fz_lookup_q15() (see fz_table.h), Q15 of the output span. A mirrored second
 *    output (FZ_FPD_Q15_MIRROR) takes -y of the first's lookup y, saturated to 32767.
 *  - Thrust: Q15 of full thrust. FPD output = floor(v * k_tau_q14 / 2^14), int16, with
 *    k_tau_q14 = round(k_tau * span * 2^14) <= 2^14 (one controller commands at most full thrust).
 *    The vertical command is the depth output plus vertical_trim (Q15, round half up of the
 *    float), saturated to int16: within [-1, 1), as fz_step()'s clamp.
 *  - ESC command: m = |T| * modifier, |T| saturated to 65535 (just under 2 full thrust; the
 *    horizontal sums T_N1 + T_N2 reach 2 only when both saturate), modifier Q13 (< 4), so m is
 *    Q28 in uint32. Desaturation of the horizontal pair: when max(m_R, m_L) > 2^28 the larger
 *    command becomes exactly 1 and the other r ~ 2^15 m / max without a division: max is
 *    normalised to [2^31, 2^32), both cut to their top 16 bits, and r = min((m_h * V + 2^15) >> 16,
 *    2^15) with V ~ 2^31 / max_h interpolated in a 257-knot table (fz_recip_q15); within 2.62 LSB
 *    of the exact ratio. Otherwise r = (m + 2^12) >> 13, capped at 32768 (= 1.0). r is Q15.
 *  - Zero band: r < zb (zb = round(zero_band * modifier * 2^15)) gives exactly neutral, which is
 *    |thrust after desaturation| < zero_band of fz_pwm_pulse().
 *  - Pulse: Q19 microseconds, base + r * span for T > 0 and base - r * span otherwise
 *    (base = neutral +- deadband in Q19, span in Q4 us); pulse_us = (pulse + 2^18) >> 19, which
 *    is the float path's (uint16_t)(pulse + 0.5f). Every pulse lies in [min_us, max_us].
 *
 * On AVR cores with MUL (unless FZ_NO_ASM) the stages are hand-written, with the same results:
 * the table inputs of each FPD (fz_q15_scale() twice, the rate through the gap's map after a
 * dropout), the lookup (one for a mirrored pair, else one fz_lookup2_q15() for the two
 * orientation surfaces, which share their inputs and grid), the FPD output scale, and the whole
 * PWM stage (commands, desaturation ratio, zero band, pulses), and the step around them
 * (supervisor, errors, resets, sequencing). docs/targets.md has the cycle counts.
 *
 * The bound against the float path (fz_step() with float32 tables) is derived in
 * docs/targets.md: away from the zero-band and deadband discontinuities the pulses differ by less
 * than 1 us before rounding, so the whole-µs pulses by at most 1.
 */
#ifndef FZ_STEP_Q15_H
#define FZ_STEP_Q15_H

#define FZ_Q15_UNITS_PER_M 1000   /**< length input units per metre (mm) */
#define FZ_Q15_UNITS_PER_DEG 100  /**< angle input units per degree (0.01 deg) */

/* The hysteresis thresholds of fz_step.h in Q15 thrust: round(FZ_HYST_* * 32768). */
#define FZ_HYST_N1_ON_Q15 229
#define FZ_HYST_N1_OFF_Q15 115
#define FZ_HYST_N2_ON_Q15 2621
#define FZ_HYST_N2_OFF_Q15 1311

#if !defined(__ASSEMBLER__) /* the AVR assembly (fz_step_q15_avr.S) reads only the constants above */
#include <stdint.h>

#include "fz_step.h"
#include "fz_table.h"

#ifdef __cplusplus
extern "C" {
#endif

/** Physical input -> Q15 table axis: w = clamp(v, lo, hi) * pre, q = sat16(w + floor((w * mul + add) / 2^16)). */
typedef struct {
    int16_t lo;   /**< clamp of the input, input units (q is -32768 there: the AVR assembly gives it below lo without the arithmetic) */
    int16_t hi;   /**< clamp of the input (q is 32767 there: likewise above hi) */
    uint16_t pre; /**< 2^p, with hi * pre and lo * pre inside int16 */
    uint16_t mul; /**< fraction of the multiplier: counts per input unit = pre * (1 + mul / 2^16) */
    int32_t add;  /**< offset and rounding (0.5 count), times 2^16 */
} fz_q15_scale_t;

/**
 * Flag in fz_fpd_q15_config_t::n_out: with two outputs, the second is the first's negation (its
 * lookup value is -y, 32767 for y = -32768) and surface[1] is not read. The generator sets it
 * when the rule base makes the outputs antisymmetric by construction (fuzzygen.lint
 * antisymmetric_outputs: mirrored output terms, universe and rules, as the paper's RM / LM pair).
 */
#define FZ_FPD_Q15_MIRROR 0x80u
#define FZ_FPD_Q15_N_OUT 0x7Fu /**< the number of outputs in n_out */

/** One FPD controller in fixed point. */
typedef struct {
    fz_q15_scale_t e;                             /**< e (input units) -> table x */
    fz_q15_scale_t de;                            /**< e - e_prev (input units per period) -> table y */
    uint8_t n_out;                                /**< number of outputs, | FZ_FPD_Q15_MIRROR */
    uint16_t k_tau[FZ_FPD_MAX_OUT];               /**< k_tau * output span, Q14, at most 2^14 */
    const fz_table_q15_t *surface[FZ_FPD_MAX_OUT]; /**< one table per output */
} fz_fpd_q15_config_t;

/** ESC map of one thruster in fixed point (index 0: forward, T > 0; 1: reverse, T <= 0). */
typedef struct {
    uint16_t modifier[2];  /**< forward / reverse modifier, Q13 */
    uint16_t zero_band[2]; /**< r below this is neutral, Q15 */
    int32_t base[2];       /**< neutral + deadband / neutral - deadband, Q19 us */
    uint16_t span[2];      /**< max - neutral - deadband / neutral - min - deadband, Q4 us */
    int32_t neutral;       /**< neutral, Q19 us */
} fz_pwm_q15_t;

/**
 * The rate map of the first AVOID step after n lost periods: the change d = e - e_last over the
 * n + 1 periods goes straight to the table axis, q = fz_q15_scale(&map, floor(d / 2^shift)), with
 * map the rate map's slope divided by n + 1 (times 2^shift: the fewest bits that keep at least
 * one count per input unit). One rounding, no division.
 */
typedef struct {
    fz_q15_scale_t map; /**< the rate map over n + 1 periods */
    uint8_t shift;      /**< low bits of d dropped first (arithmetic shift) */
} fz_q15_gap_scale_t;

/** Everything fz_step_q15() needs that is fixed at build time (generated). */
typedef struct {
    fz_fpd_q15_config_t distance;      /**< 1 output: T_N1 */
    fz_fpd_q15_config_t orientation;   /**< 2 outputs: T_N2,RM then T_N2,LM */
    fz_fpd_q15_config_t depth;         /**< 1 output: T_z */
    fz_pwm_q15_t pwm[FZ_N_THRUSTERS];  /**< ESC map per thruster */
    int32_t detect_range;              /**< avoidance acts at d_hat <= this, mm */
    int32_t d_ref;                     /**< distance to hold, mm */
    int32_t psi_ref;                   /**< orientation to hold, 0.01 deg */
    int16_t cruise_thrust;             /**< thrust while nothing is in range, Q15 */
    uint16_t hold_steps;               /**< longest gap (lost periods) with its own rate map */
    int16_t vertical_trim;             /**< Q15 thrust added to T_z while depth is valid */
    /** distance, orientation: the rate maps after n = 1 .. hold_steps lost periods (hold_steps
     *  entries; NULL: the rate spans only the last period) */
    const fz_q15_gap_scale_t *gap_de[2];
    uint16_t brake_k;                  /**< stopping distance, Q16 mm per (mm per period)^2 (fz_step.h; 0: off) */
} fz_vehicle_q15_t;

/** Measurements of one control period (integers; see the file comment for the units). */
typedef struct {
    int32_t d_hat;       /**< LVS distance to the wall, mm */
    int32_t psi_hat;     /**< LVS orientation to the wall, 0.01 deg */
    int32_t depth;       /**< measured depth, mm, positive down */
    int32_t depth_ref;   /**< depth to hold, mm */
    uint8_t lvs_status;  /**< FZ_LVS_NO_FRAME, FZ_LVS_NO_WALL, FZ_LVS_D_ONLY or FZ_LVS_D_PSI (fz_step.h) */
    uint8_t depth_valid; /**< nonzero when depth and depth_ref are valid (else T_z = 0, FPD reset) */
    uint8_t imu_valid;   /**< nonzero when heading is valid (else no heading hold) */
    int32_t heading;     /**< IMU heading, 0.01 deg, clockwise seen from above, in [0, 36000) or [-18000, 18000) */
} fz_input_q15_t;

/** Results of one step. */
typedef struct {
    uint16_t pulse_us[FZ_N_THRUSTERS]; /**< ESC pulses, whole us */
    uint16_t command[FZ_N_THRUSTERS];  /**< |ESC command| after desaturation and clamping, Q15 (32768 = 1) */
    int16_t t_n1;                      /**< distance controller output (or cruise thrust), Q15 */
    int16_t t_n2_rm;                   /**< orientation controller output, RM, Q15 */
    int16_t t_n2_lm;                   /**< orientation controller output, LM, Q15 */
    int16_t t_z;                       /**< depth controller output, Q15 */
    uint8_t mode;                      /**< fz_mode_t of this step */
} fz_output_q15_t;

/** Caller-owned state of one FPD controller. */
typedef struct {
    int32_t prev_e;   /**< e of the previous step, input units */
    uint8_t has_prev; /**< 0 until the first step after a reset */
} fz_fpd_q15_state_t;

/** Caller-owned state of the whole step. Setpoints may be changed between steps. */
typedef struct {
    fz_fpd_q15_state_t distance;
    fz_fpd_q15_state_t orientation;
    fz_fpd_q15_state_t depth;
    int32_t d_ref;          /**< distance setpoint, mm (initialised from the config) */
    int32_t psi_ref;        /**< orientation setpoint, 0.01 deg */
    int16_t cruise_thrust;  /**< thrust in FZ_MODE_CRUISE, Q15 */
    uint16_t blind_steps;   /**< periods without a usable LVS measurement (saturates at 0xFFFF) */
    uint8_t mode;           /**< fz_mode_t of the last step */
    fz_fpd_q15_state_t heading; /**< the orientation FPD's state for the heading hold in CRUISE */
    int32_t heading_hold;   /**< heading held in CRUISE, 0.01 deg (captured when heading.has_prev is 0) */
    int8_t dir_n1;          /**< sign of T_N1 passed by the hysteresis (0: none) */
    int8_t dir_n2;          /**< sign of T_N2,RM passed by the hysteresis (0: none) */
    int32_t wall_heading;   /**< heading that faces the far wall last seen, 0.01 deg: heading - (9000 - psi_hat), saturated */
    uint8_t wall_heading_ok; /**< nonzero when wall_heading was recorded (imu_valid at that sighting) */
} fz_state_q15_t;

/** Map an input onto a Q15 table axis (see fz_q15_scale_t). */
int16_t fz_q15_scale(const fz_q15_scale_t *s, int32_t v);

/** Initialise the state from the config (setpoints, mode CRUISE, FPD reset). */
void fz_state_q15_init(fz_state_q15_t *s, const fz_vehicle_q15_t *cfg);

/** fz_forget_obstacle() of the fixed-point state: lost frames give CRUISE again. */
void fz_forget_obstacle_q15(fz_state_q15_t *s);

/**
 * One control step in fixed point: measurements -> three ESC pulses.
 *
 * Any state and input values are safe (no overflow, no out-of-range access); pulses are always
 * within each thruster's [min_us, max_us].
 *
 * @return FZ_OK, or FZ_ERR_NULL if a pointer is NULL (outputs are not written), or on AVR with the
 *         step specialised to one generated configuration (FZ_Q15_AVR_INC, fz_step_q15_avr.S)
 *         FZ_ERR_CONFIG if cfg is not that one (outputs are not written)
 */
FZ_NODISCARD fz_status_t fz_step_q15(const fz_vehicle_q15_t *cfg, fz_state_q15_t *s, const fz_input_q15_t *in,
                                     fz_output_q15_t *out);

#ifdef __cplusplus
}
#endif
#endif /* !__ASSEMBLER__ */

#endif /* FZ_STEP_Q15_H */
