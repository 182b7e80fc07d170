/*
 * The bare-metal program of `make firmware`: one control step per loop on inputs the compiler
 * cannot see through, so nothing of the step is optimised away.
 *
 * Which step it runs follows the table format of the build (fz_table.h):
 *  - FZ_FORMAT_Q15 (ATmega2560, Cortex-M0+, and the Cortex-M4F, where it is the faster one,
 *    docs/targets.md): fz_step_q15(), integers only, inputs in mm and 0.01 deg; link
 *    fz_step_q15.c and the generated <name>_q15.c.
 *  - FZ_FORMAT_F32: fz_step() with float32 tables.
 */
#include "openrov_tables.h"

#if FZ_TABLE_FORMAT == FZ_FORMAT_Q15
#include "openrov_q15.h"

volatile int32_t fz_in_d = 800;          /* mm */
volatile int32_t fz_in_psi = 8500;       /* 0.01 deg */
volatile int32_t fz_in_depth = 2000;     /* mm */
volatile int32_t fz_in_depth_ref = 2500; /* mm */
volatile uint16_t fz_out_pulse[FZ_N_THRUSTERS];

int main(void)
{
    fz_state_q15_t st;
    fz_output_q15_t out;
    fz_input_q15_t in;
    uint8_t i;

    fz_state_q15_init(&st, &fz_openrov_vehicle_q15);
    for (;;) {
        in.d_hat = fz_in_d;
        in.psi_hat = fz_in_psi;
        in.depth = fz_in_depth;
        in.depth_ref = fz_in_depth_ref;
        in.imu_valid = 0u;
        in.heading = 0;
        in.lvs_status = (uint8_t)FZ_LVS_D_PSI;
        in.depth_valid = 1u;
        if (fz_step_q15(&fz_openrov_vehicle_q15, &st, &in, &out) == FZ_OK) {
            for (i = 0u; i < (uint8_t)FZ_N_THRUSTERS; ++i) {
                fz_out_pulse[i] = out.pulse_us[i];
            }
        }
    }
}

#else /* FZ_FORMAT_F32 */

volatile float fz_in_d = 0.8f;
volatile float fz_in_psi = 85.0f;
volatile float fz_in_depth = 2.0f;
volatile float fz_in_depth_ref = 2.5f;
volatile uint16_t fz_out_pulse[FZ_N_THRUSTERS];

int main(void)
{
    fz_state_t st;
    fz_output_t out;
    fz_input_t in;
    uint8_t i;

    fz_state_init(&st, &fz_openrov_vehicle);
    for (;;) {
        in.d_hat_m = fz_in_d;
        in.psi_hat_deg = fz_in_psi;
        in.lvs_status = (uint8_t)FZ_LVS_D_PSI;
        in.depth_m = fz_in_depth;
        in.depth_ref_m = fz_in_depth_ref;
        in.imu_valid = 0u;
        in.heading_deg = 0.0f;
        if (fz_step(&fz_openrov_vehicle, &st, &in, &out) == FZ_OK) {
            for (i = 0u; i < (uint8_t)FZ_N_THRUSTERS; ++i) {
                fz_out_pulse[i] = out.pulse_us[i];
            }
        }
    }
}

#endif
