/**
 * @file fz_step.h
 * @brief FPD controllers, the collision-avoidance supervisor and the control step of a
 *        three-thruster ROV (right RM, left LM, vertical).
 *
 * One call of fz_step() per control period turns the measurements into three ESC pulses:
 *
 *  1. Supervisor (the paper's Fig. 10, with a memory of the wall). lvs_status says what the
 *     LVS delivered this period (FZ_LVS_*): the measurement is usable when it is FZ_LVS_D_ONLY
 *     or FZ_LVS_D_PSI and d_hat is finite; psi_hat is trusted (read at all) only with
 *     FZ_LVS_D_PSI and psi_hat finite. A status of FZ_LVS_NO_FRAME, any value above
 *     FZ_LVS_D_PSI, or a non-finite d_hat is a missing frame.
 *     - usable and d_hat <= detect_range_m: FZ_MODE_AVOID, the distance and orientation
 *       FPD controllers drive the horizontal thrusters;
 *     - usable and d_hat > detect_range_m: FZ_MODE_CRUISE, both horizontal thrusters get
 *       cruise_thrust (plus the heading hold below); the errors e_d and e_psi of the wall seen
 *       are recorded as the FPDs' previous errors (a wall seen is not forgotten);
 *       Brake for the speed seen: right after a usable measurement (has_prev set, no lost
 *       frame between), closing in, and the distance left to d_ref within the stopping distance
 *       of the closing step seen -- e <= s + (s^2 brake_k >> 16) + FZ_BRAKE_MARGIN_MM in whole mm
 *       (e = d_hat - d_ref, s = e_last - e per period, at most FZ_BRAKE_STEP_MAX_MM; s + s^2
 *       brake_k / 2^16 = v T + v^2 / (2 a_brake) for v = s / T; d_hat, d_ref and e_last in [0,
 *       65535] mm, else no such test) -- T_N1 is the distance FPD's output at (e, de over the
 *       period), at most cruise_thrust, instead of cruise_thrust; the mode stays FZ_MODE_CRUISE
 *       (heading hold and the record of the wall as above). The same integers as fz_step_q15(),
 *       so both decide alike; brake_k = 0 (no vehicle.supervisor.brake_decel_mps2): off;
 *     - not usable after a usable measurement within detect_range_m (the distance FPD's
 *       has_prev is 1): FZ_MODE_HOLD for as long as the frames stay lost -- for the first
 *       hold_steps periods T_N1 = min(0, distance table at (e_last, de = 0)), the thrust that held
 *       the vehicle off the wall, reverse only; then T_N1 = 0 (T_N2 from the heading hold), depth held. A camera
 *       that dies near a wall ends here, never in CRUISE towards what it last saw; only a usable
 *       measurement (or fz_forget_obstacle()) leaves HOLD;
 *     - not usable after a usable measurement beyond detect_range_m (has_prev 2): FZ_MODE_HOLD,
 *       T_N1 = 0 (heading held), for as long as the frames stay lost; the wall is forgotten (FPDs
 *       reset, FZ_MODE_CRUISE) only when the IMU heading has turned FZ_WALL_AHEAD_DEG (90) or more
 *       from wall_heading_deg, the heading that faced it at the last sighting (heading + psi_hat
 *       - 90): the wall no longer lies ahead. Without a valid IMU (now or at the sighting) it is
 *       never forgotten this way: a dead sensor ends in HOLD;
 *     - not usable otherwise (nothing has been seen): FZ_MODE_CRUISE when a frame arrived and
 *       saw nothing in range (FZ_LVS_NO_WALL); on a missing frame FZ_MODE_HOLD, T_N1 = 0
 *       (heading held), so a camera dead from the start, or dead while nothing was in range,
 *       stops the vehicle instead of cruising blind: never CRUISE on a missing frame.
 *     psi_hat untrusted (FZ_LVS_D_ONLY) in AVOID: no orientation FPD step (its state is
 *     reset, so the next trusted step has de = 0); the heading hold below holds the heading
 *     of the first untrusted step instead, and keeps holding it in the near HOLD that follows
 *     (a near HOLD after a trusted step has no yaw action, as before). A far sighting with
 *     psi_hat untrusted records e_d only (orientation FPD reset) and wall_heading_deg =
 *     heading (the wall taken as ahead).
 *     The first AVOID step after CRUISE or HOLD rates the change since the last usable
 *     measurement, de = (e - e_last) / ((n + 1) period_s) after n lost periods (n capped at
 *     hold_steps), so neither a dropped frame nor the entry into AVOID erases the closing
 *     speed while braking. Only with nothing seen (after fz_state_init(), fz_forget_obstacle()
 *     or a far wall forgotten) does the first
 *     AVOID step have de = 0.
 *     Heading hold (FZ_MODE_CRUISE, FZ_MODE_HOLD after a far sighting -- distance has_prev
 *     2 -- or with nothing seen, FZ_MODE_AVOID with psi_hat untrusted and the near HOLD after
 *     it, while imu_valid is set and heading_deg is finite): the first such step captures
 *     heading_hold_deg = heading_deg (at start, after every AVOID or near-HOLD step and after an
 *     IMU outage); then the orientation FPD (its
 *     tables, k_e, k_de, k_tau; its own state s->heading, no gap rate) gets e = 2 (heading_deg -
 *     heading_hold_deg), the difference wrapped once into [-180, 180] (e > 0: turned to
 *     starboard, turn left, as e_psi; twice the error: the tables at k_e / 2, k_de / 2) and gives T_N2,RM / T_N2,LM, added to CRUISE's cruise_thrust or HOLD's T_N1 = 0. So a
 *     thrust mismatch does not turn the vehicle while it cruises, and a vehicle that is unstable
 *     in yaw does not spin while it coasts after losing a far wall. A HOLD after a trusted near
 *     sighting has no yaw action (a turn-away that lost the wall keeps turning). Without a valid IMU,
 *     CRUISE and HOLD have T_N2 = 0 (as before the IMU input existed).
 *  2. FPD: e and de = (e - e_prev) / period_s, normalised by k_e and k_de, looked up in
 *     the tables, scaled by k_tau:
 *     - distance:    e = d_hat - d_ref        (> 0 wall far: forward)  -> T_N1
 *     - orientation: e = psi_ref - psi_hat    (> 0: turn left)        -> T_N2,RM, T_N2,LM
 *     - depth:       e = depth_ref - depth    (> 0 too shallow: down) -> T_z
 *     Depth runs in every mode while depth and depth_ref are finite, and its output gets
 *     vertical_trim added (the thrust that holds the vehicle's net buoyancy, so the PD does
 *     not need a steady error for it); otherwise T_z = 0.
 *  3. No chatter: T_N1 and T_N2,RM each pass a hysteresis before mixing -- 0 until |T| >=
 *     FZ_HYST_*_ON, then T while its sign stays and |T| >= FZ_HYST_*_OFF, else 0 again (the
 *     passing signs are s->dir_n1, s->dir_n2; T_N2,LM is 0 whenever T_N2,RM is), so sensor noise
 *     around a held setpoint does not flip the ESCs between forward and reverse every period.
 *  4. Mixing (Fig. 6): T_RM = T_N1 + T_N2,RM, T_LM = T_N1 + T_N2,LM, desaturated together
 *     with one gain (fz_mix_desaturate()), then fz_pwm_pulse_us() per thruster.
 *
 * Angles are degrees, psi_hat = 90 when the vehicle axis is perpendicular to the wall,
 * > 90 when the nose is turned to port (left). Distances and depth are metres, depth
 * positive down. Thrust is a fraction of full forward thrust, positive = forward / down.
 */
#ifndef FZ_STEP_H
#define FZ_STEP_H

#include <stdint.h>

#include "fz_mixer.h"
#include "fz_table.h"

#ifdef __cplusplus
extern "C" {
#endif

#define FZ_FPD_MAX_OUT 2 /**< outputs per FPD controller */

/* The no-chatter hysteresis (file comment, 3.; fz_step_q15.h has them in Q15, fuzzygen.fixed.HYST_*) */
#define FZ_HYST_N1_ON 0.007f  /**< |T_N1| that starts passing (thrust fraction) */
#define FZ_HYST_N1_OFF 0.0035f /**< |T_N1| below which a passing T_N1 stops */
#define FZ_HYST_N2_ON 0.08f   /**< |T_N2,RM| that starts passing */
#define FZ_HYST_N2_OFF 0.04f  /**< |T_N2,RM| below which a passing T_N2 stops */
/** Brake for the speed seen (fz_step_q15.h too): the stopping distance's margin, mm */
#define FZ_BRAKE_MARGIN_MM 500
/** ... and the closing step (mm per period) it saturates at (1.275 m/s at 5 Hz) */
#define FZ_BRAKE_STEP_MAX_MM 255
/** the float step rounds d_hat, d_ref and e_last to whole mm only within +-this (m); the test
 *  itself needs all three in [0, 65535] mm (fz_step_q15() alike) */
#define FZ_BRAKE_DOMAIN_M 1000.0f

enum {
    FZ_RIGHT = 0,    /**< right horizontal thruster RM */
    FZ_LEFT = 1,     /**< left horizontal thruster LM */
    FZ_VERTICAL = 2, /**< vertical thruster */
    FZ_N_THRUSTERS = 3
};

/** Supervisor modes. */
typedef enum {
    FZ_MODE_CRUISE = 0, /**< no obstacle in range: cruise_thrust forward */
    FZ_MODE_AVOID = 1,  /**< obstacle in range: distance + orientation FPD */
    FZ_MODE_HOLD = 2    /**< lost sight of an obstacle, or no frame: T_N1 reverse only or 0, heading held */
} fz_mode_t;

/** What the LVS delivered in one control period: fz_input_t.lvs_status, fz_input_q15_t.lvs_status. */
enum {
    FZ_LVS_NO_FRAME = 0, /**< no frame arrived (dropped, camera dead): d_hat, psi_hat ignored; never CRUISE */
    FZ_LVS_NO_WALL = 1,  /**< a frame arrived and saw nothing usable in range: d_hat, psi_hat ignored */
    FZ_LVS_D_ONLY = 2,   /**< d_hat valid, psi_hat not trusted (ignored) */
    FZ_LVS_D_PSI = 3     /**< d_hat valid and psi_hat trusted */
};

/** Return codes: 0 is success, negative values are errors. */
typedef enum {
    FZ_OK = 0,
    FZ_ERR_NULL = -1,  /**< a required pointer was NULL; outputs are not written */
    FZ_ERR_CONFIG = -2 /**< fz_step_q15 specialised to one configuration (FZ_Q15_AVR_INC) got another; outputs are not written */
} fz_status_t;

/** One FPD controller: two inputs (e, de), up to FZ_FPD_MAX_OUT surfaces. */
typedef struct {
    float k_e;                                /**< e normalisation (Table 3 k_e) */
    float k_de;                               /**< de normalisation (k_de, per second) */
    uint8_t n_out;                            /**< number of outputs */
    float k_tau[FZ_FPD_MAX_OUT];              /**< output scaling */
    const fz_surface_t *surface[FZ_FPD_MAX_OUT]; /**< one table per output */
} fz_fpd_config_t;

/** Caller-owned state of one FPD controller. */
typedef struct {
    float prev_e;     /**< e of the previous step */
    uint8_t has_prev; /**< 0 until the first step after a reset */
} fz_fpd_state_t;

/** Everything the step needs that is fixed at build time (generated from the YAML). */
typedef struct {
    float period_s;                       /**< control period */
    fz_fpd_config_t distance;             /**< 1 output: T_N1 */
    fz_fpd_config_t orientation;          /**< 2 outputs: T_N2,RM then T_N2,LM */
    fz_fpd_config_t depth;                /**< 1 output: T_z */
    fz_pwm_config_t pwm[FZ_N_THRUSTERS];  /**< ESC map per thruster */
    float detect_range_m;                 /**< avoidance acts at d_hat <= this */
    float d_ref_m;                        /**< distance to hold */
    float psi_ref_deg;                    /**< orientation to hold (90 = perpendicular) */
    float cruise_thrust;                  /**< thrust while nothing is in range */
    uint16_t hold_steps;                  /**< longest gap (lost periods) whose rate spans the gap */
    float vertical_trim;                  /**< thrust added to T_z while depth is valid (buoyancy) */
    uint16_t brake_k;                     /**< 2^16 / (2 brake_decel_mps2 period_s^2 in mm): the
                                               stopping distance's mm per (mm per period)^2, Q16 */
} fz_vehicle_config_t;

/** Measurements of one control period. */
typedef struct {
    float d_hat_m;      /**< LVS distance to the wall */
    float psi_hat_deg;  /**< LVS orientation to the wall */
    uint8_t lvs_status; /**< FZ_LVS_NO_FRAME, FZ_LVS_NO_WALL, FZ_LVS_D_ONLY or FZ_LVS_D_PSI */
    float depth_m;      /**< measured depth, positive down */
    float depth_ref_m;  /**< depth to hold */
    float heading_deg;  /**< IMU heading (yaw), deg, increasing clockwise seen from above, always in [0, 360) or always in [-180, 180) */
    uint8_t imu_valid;  /**< nonzero when heading_deg is valid (else no heading hold) */
} fz_input_t;

/** Results of one step (pulses plus the intermediate signals, for logging and tests). */
typedef struct {
    uint16_t pulse_us[FZ_N_THRUSTERS]; /**< ESC pulses, whole µs */
    float pulse[FZ_N_THRUSTERS];       /**< ESC pulses before rounding */
    float thrust[FZ_N_THRUSTERS];      /**< thrust commands after desaturation */
    float t_n1;                        /**< distance controller output */
    float t_n2_rm;                     /**< orientation controller output, RM */
    float t_n2_lm;                     /**< orientation controller output, LM */
    float t_z;                         /**< depth controller output */
    float gain;                        /**< desaturation gain of RM/LM */
    uint8_t mode;                      /**< fz_mode_t of this step */
} fz_output_t;

/** Caller-owned state of the whole step. Setpoints may be changed between steps. */
typedef struct {
    fz_fpd_state_t distance;
    fz_fpd_state_t orientation;
    fz_fpd_state_t depth;
    float d_ref_m;       /**< distance setpoint (initialised from the config) */
    float psi_ref_deg;   /**< orientation setpoint */
    float cruise_thrust; /**< thrust in FZ_MODE_CRUISE */
    uint16_t blind_steps;/**< periods without a usable LVS measurement */
    uint8_t mode;        /**< fz_mode_t of the last step */
    fz_fpd_state_t heading; /**< the orientation FPD's state for the heading hold */
    float heading_hold_deg; /**< heading held in CRUISE (captured when heading.has_prev is 0) */
    int8_t dir_n1;       /**< sign of T_N1 passed by the hysteresis (0: none) */
    int8_t dir_n2;       /**< sign of T_N2,RM passed by the hysteresis (0: none) */
    float wall_heading_deg; /**< heading that faces the far wall last seen: heading + (psi_hat - 90) */
    uint8_t wall_heading_ok; /**< nonzero when wall_heading_deg was recorded (IMU valid at that sighting) */
} fz_state_t;

/** Forget the previous error: the next step has de = 0. */
void fz_fpd_reset(fz_fpd_state_t *s);

/**
 * One FPD step.
 *
 * @param[in]     c         controller
 * @param[in,out] s         its state
 * @param[in]     e         error in physical units (non-finite: outputs 0, state reset)
 * @param[in]     period_s  control period
 * @param[out]    out       c->n_out outputs, k_tau * table(e / k_e, de / k_de)
 */
void fz_fpd_step(const fz_fpd_config_t *c, fz_fpd_state_t *s, float e, float period_s, float out[]);

/** Initialise the state from the config (setpoints, mode CRUISE, FPD reset). */
void fz_state_init(fz_state_t *s, const fz_vehicle_config_t *cfg);

/**
 * Forget the wall last seen (the mission's decision, e.g. after a turn-away has put it beside
 * the vehicle): the distance and orientation FPDs are reset, so lost frames give CRUISE again
 * instead of HOLD. Setpoints and depth are kept.
 */
void fz_forget_obstacle(fz_state_t *s);

/**
 * One control step: measurements -> three ESC pulses (see the file comment).
 *
 * @param[in]     cfg  generated configuration
 * @param[in,out] s    state from fz_state_init()
 * @param[in]     in   measurements
 * @param[out]    out  pulses and intermediate signals
 * @return FZ_OK, or FZ_ERR_NULL if a pointer is NULL
 */
FZ_NODISCARD fz_status_t fz_step(const fz_vehicle_config_t *cfg, fz_state_t *s, const fz_input_t *in,
                                 fz_output_t *out);

#ifdef __cplusplus
}
#endif

#endif /* FZ_STEP_H */
