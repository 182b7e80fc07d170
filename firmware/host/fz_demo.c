/*
 * fz_demo: run the generated OpenROV controller on measurements and print the ESC pulses.
 *
 *   fz_demo D_HAT PSI_HAT VALID DEPTH DEPTH_REF      one step from the arguments
 *   fz_demo < measurements.txt                       one step per line of 5 numbers
 *
 * Output per step: mode pulse_RM pulse_LM pulse_V (µs) and T_N1 T_N2,RM T_N2,LM T_z.
 */
#include <stdio.h>
#include <stdlib.h>

#include "openrov_tables.h"

static const char *const mode_names[] = {"cruise", "avoid", "hold"};

static int run_step(fz_state_t *st, const fz_input_t *in)
{
    fz_output_t out;

    if (fz_step(&fz_openrov_vehicle, st, in, &out) != FZ_OK) {
        fprintf(stderr, "fz_demo: fz_step failed\n");
        return 1;
    }
    printf("%-6s %4u %4u %4u  % .4f % .4f % .4f % .4f\n", mode_names[out.mode], (unsigned)out.pulse_us[FZ_RIGHT],
           (unsigned)out.pulse_us[FZ_LEFT], (unsigned)out.pulse_us[FZ_VERTICAL], (double)out.t_n1,
           (double)out.t_n2_rm, (double)out.t_n2_lm, (double)out.t_z);
    return 0;
}

static int parse(const char *s, float *v)
{
    char *end;
    *v = strtof(s, &end);
    return end != s && *end == '\0';
}

int main(int argc, char **argv)
{
    fz_state_t st;
    fz_input_t in;
    float v[5];
    int i;
    unsigned long line = 0;
    char buf[256];

    fz_state_init(&st, &fz_openrov_vehicle);
    if (argc == 6) {
        for (i = 0; i < 5; ++i) {
            if (!parse(argv[i + 1], &v[i])) {
                fprintf(stderr, "fz_demo: argument %d: '%s' is not a number\n", i + 1, argv[i + 1]);
                return 2;
            }
        }
        in.d_hat_m = v[0];
        in.psi_hat_deg = v[1];
        in.lvs_status = (v[2] >= 0.0f && v[2] <= 255.0f) ? (uint8_t)v[2] : (uint8_t)FZ_LVS_NO_FRAME;
        in.depth_m = v[3];
        in.depth_ref_m = v[4];
        in.imu_valid = 0u; /* no IMU in the demo input */
        return run_step(&st, &in);
    }
    if (argc != 1) {
        fprintf(stderr, "usage: %s [D_HAT_M PSI_HAT_DEG LVS_STATUS DEPTH_M DEPTH_REF_M]\n"
                        "       (without arguments: one step per stdin line of those 5 numbers)\n", argv[0]);
        return 2;
    }
    printf("# mode   RM   LM    V     T_N1    T_N2RM  T_N2LM  T_z\n");
    while (fgets(buf, sizeof buf, stdin) != NULL) {
        int valid;
        ++line;
        if (buf[0] == '#' || buf[0] == '\n') {
            continue;
        }
        if (sscanf(buf, "%f %f %d %f %f", &v[0], &v[1], &valid, &v[3], &v[4]) != 5) {
            fprintf(stderr, "fz_demo: stdin:%lu: expected 5 numbers: d_hat psi_hat lvs_status depth depth_ref\n", line);
            return 2;
        }
        in.d_hat_m = v[0];
        in.psi_hat_deg = v[1];
        in.lvs_status = (valid >= 0 && valid <= 255) ? (uint8_t)valid : (uint8_t)FZ_LVS_NO_FRAME;
        in.depth_m = v[3];
        in.depth_ref_m = v[4];
        in.imu_valid = 0u; /* no IMU in the demo input */
        if (run_step(&st, &in) != 0) {
            return 1;
        }
    }
    return 0;
}
