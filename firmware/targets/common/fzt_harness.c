/* Golden-vector harness: see fzt_harness.h. */
#include "fzt_harness.h"

#include <string.h>

fzt_vector_t fzt_vector;
fzt_result_t fzt_result;
fz_state_t fzt_state;
fz_input_t fzt_input;
fz_output_t fzt_output;
#if FZ_TABLE_FORMAT == FZ_FORMAT_Q15
fz_state_q15_t fzt_state_q15;
fz_input_q15_t fzt_input_q15;
fz_output_q15_t fzt_output_q15;
#endif

typedef char fzt_vector_size_check[(sizeof(fzt_vector_t) == 60u) ? 1 : -1];

static uint32_t fzt_bits(float f)
{
    uint32_t u;
    memcpy(&u, &f, sizeof u);
    return u;
}

#if FZ_TABLE_FORMAT == FZ_FORMAT_Q15
static uint32_t fzt_word(int32_t v)
{
    return (uint32_t)v;
}
#endif

void fzt_apply(const fz_vehicle_config_t *cfg, const void *cfg_q15)
{
    const fzt_vector_t *v = &fzt_vector;

    if (v->flags & FZT_RESET) {
        fz_state_init(&fzt_state, cfg);
#if FZ_TABLE_FORMAT == FZ_FORMAT_Q15
        fz_state_q15_init(&fzt_state_q15, (const fz_vehicle_q15_t *)cfg_q15);
#endif
    }
    (void)cfg_q15;
    fzt_state.d_ref_m = v->f_d_ref;
    fzt_state.psi_ref_deg = v->f_psi_ref;
    fzt_input.d_hat_m = v->f_d_hat;
    fzt_input.psi_hat_deg = v->f_psi_hat;
    fzt_input.lvs_status = (uint8_t)((v->flags >> FZT_LVS_SHIFT) & 0xFFu);
    fzt_input.depth_m = v->f_depth;
    fzt_input.depth_ref_m = v->f_depth_ref;
    fzt_input.imu_valid = (uint8_t)((v->flags & FZT_IMU_VALID) ? 1u : 0u);
    fzt_input.heading_deg = v->f_heading;
#if FZ_TABLE_FORMAT == FZ_FORMAT_Q15
    fzt_state_q15.d_ref = v->d_ref;
    fzt_state_q15.psi_ref = v->psi_ref;
    fzt_input_q15.d_hat = v->d_hat;
    fzt_input_q15.psi_hat = v->psi_hat;
    fzt_input_q15.depth = v->depth;
    fzt_input_q15.depth_ref = v->depth_ref;
    fzt_input_q15.lvs_status = fzt_input.lvs_status;
    fzt_input_q15.depth_valid = (uint8_t)((v->flags & FZT_DEPTH_VALID) ? 1u : 0u);
    fzt_input_q15.imu_valid = fzt_input.imu_valid;
    fzt_input_q15.heading = v->heading;
#endif
}

void fzt_collect(void)
{
    uint32_t *w = fzt_result.w;
    uint8_t i;

    memset(&fzt_result, 0, sizeof fzt_result);
#if FZ_TABLE_FORMAT == FZ_FORMAT_Q15
    for (i = 0u; i < 3u; ++i) {
        w[i] = fzt_output_q15.pulse_us[i];
        w[3u + i] = fzt_output_q15.command[i];
    }
    w[6] = fzt_word(fzt_output_q15.t_n1);
    w[7] = fzt_word(fzt_output_q15.t_n2_rm);
    w[8] = fzt_word(fzt_output_q15.t_n2_lm);
    w[9] = fzt_word(fzt_output_q15.t_z);
    w[10] = fzt_output_q15.mode;
#endif
    for (i = 0u; i < 3u; ++i) {
        w[11u + i] = fzt_output.pulse_us[i];
        w[15u + i] = fzt_bits(fzt_output.pulse[i]);
    }
    w[14] = fzt_output.mode;
    w[18] = fzt_bits(fzt_output.t_n1);
    w[19] = fzt_bits(fzt_output.t_n2_rm);
    w[20] = fzt_bits(fzt_output.t_n2_lm);
    w[21] = fzt_bits(fzt_output.t_z);
}

fz_status_t fzt_empty_step(const void *cfg, void *s, const void *in, void *out)
{
    __asm__ __volatile__("" : : "r"(cfg), "r"(s), "r"(in), "r"(out) : "memory");
    return FZ_OK;
}

int16_t fzt_empty_lookup(const void *t, int16_t x, int16_t y)
{
    __asm__ __volatile__("" : : "r"(t) : "memory");
    return (int16_t)(x ^ y);
}
