/*
 * Golden-vector harness shared by the target test images (ATmega2560 under simavr, Cortex-M4F
 * and Cortex-M0+ under Unicorn). A vector is one control period: integer measurements for
 * fz_step_q15(), the same measurements as float32 for fz_step(), and the setpoints. The runner
 * (fuzzygen.targets) writes or embeds vectors, calls fzt_apply(), the two step functions on the
 * fzt_* objects, then fzt_collect(), and compares fzt_result with the Python / host results.
 */
#ifndef FZT_HARNESS_H
#define FZT_HARNESS_H

#include <stdint.h>

#include "fz_step.h"
#if FZ_TABLE_FORMAT == FZ_FORMAT_Q15
#include "fz_step_q15.h"
#endif

#define FZT_RESET 1u       /* initialise both states before this step */
#define FZT_DEPTH_VALID 4u /* depth_valid (the float inputs carry NaN when it is clear) */
#define FZT_IMU_VALID 8u   /* imu_valid (the heading) */
#define FZT_LVS_SHIFT 4u   /* flags bits 4-11: lvs_status (FZ_LVS_*, any byte) */

/* 15 words, no padding on any of the targets. */
typedef struct {
    uint32_t flags;
    int32_t d_hat, psi_hat, depth, depth_ref, d_ref, psi_ref; /* mm, 0.01 deg */
    float f_d_hat, f_psi_hat, f_depth, f_depth_ref, f_d_ref, f_psi_ref; /* m, deg */
    int32_t heading;  /* 0.01 deg */
    float f_heading;  /* deg */
} fzt_vector_t;

#define FZT_RESULT_WORDS 22

/* Results as 32-bit words: [0..10] fz_step_q15 (zero in float32 builds), [11..21] fz_step. */
typedef struct {
    uint32_t w[FZT_RESULT_WORDS];
} fzt_result_t;

extern fzt_vector_t fzt_vector;
extern fzt_result_t fzt_result;
extern fz_state_t fzt_state;
extern fz_input_t fzt_input;
extern fz_output_t fzt_output;
#if FZ_TABLE_FORMAT == FZ_FORMAT_Q15
extern fz_state_q15_t fzt_state_q15;
extern fz_input_q15_t fzt_input_q15;
extern fz_output_q15_t fzt_output_q15;
#endif

/* Set up the inputs (and states, on FZT_RESET) from fzt_vector. */
void fzt_apply(const fz_vehicle_config_t *cfg, const void *cfg_q15);

/* Copy the outputs of both steps into fzt_result. */
void fzt_collect(void);

/* Same signatures as the measured functions, doing nothing: call overhead for the cycle counts. */
fz_status_t fzt_empty_step(const void *cfg, void *s, const void *in, void *out);
int16_t fzt_empty_lookup(const void *t, int16_t x, int16_t y);

#endif /* FZT_HARNESS_H */
