/*
 * Host checks of the C core, built with -fsanitize=address,undefined (tests/test_sanitize.py,
 * tests/test_fuzz.py):
 *
 *   fzt_host_check vectors FILE     golden vectors (hex words, one vector per line) through
 *                                   fzt_apply / fz_step_q15 / fz_step; prints the 22 result words
 *   fzt_host_check random N SEED    N steps from a xorshift byte stream through fzt_fuzz_bytes()
 *
 * Built with -DFZT_LIBFUZZER and -fsanitize=fuzzer the same fzt_fuzz_bytes() is the libFuzzer
 * target. It reads arbitrary bytes as raw float32 / int32 inputs and states (NaN, Inf,
 * denormals, INT32_MIN included) and checks after every step: FZ_OK; every pulse within
 * [min_us, max_us] of its thruster; a known mode; no AVOID without a usable LVS measurement;
 * the fail-safes: NaN/Inf depth or depth_ref (depth_valid == 0) -> vertical neutral.
 * A violation aborts, which the sanitizers / libFuzzer report.
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fzt_harness.h"
#include "fzt_host_config.h"

static unsigned long fzt_steps;

static void fzt_fail(const char *what)
{
    fprintf(stderr, "fzt_host_check: invariant violated: %s\n", what);
    abort();
}

static uint16_t fzt_round_us(float v)
{
    return (uint16_t)(v + 0.5f);
}

typedef struct {
    const uint8_t *p;
    size_t n;
} fzt_stream_t;

static void fzt_take(fzt_stream_t *s, void *dst, size_t k)
{
    memset(dst, 0, k);
    if (s->n < k) {
        k = s->n;
    }
    memcpy(dst, s->p, k);
    s->p += k;
    s->n -= k;
}

static float fzt_take_f32(fzt_stream_t *s)
{
    float f;
    fzt_take(s, &f, sizeof f);
    return f;
}

#if FZ_TABLE_FORMAT == FZ_FORMAT_Q15
static int32_t fzt_take_i32(fzt_stream_t *s)
{
    int32_t v;
    fzt_take(s, &v, sizeof v);
    return v;
}
#endif

static uint8_t fzt_take_u8(fzt_stream_t *s)
{
    uint8_t v;
    fzt_take(s, &v, sizeof v);
    return v;
}

static void fzt_check_pulses(const uint16_t pulse_us[FZ_N_THRUSTERS])
{
    uint8_t i;

    for (i = 0u; i < (uint8_t)FZ_N_THRUSTERS; ++i) {
        const fz_pwm_config_t *p = &FZT_VEHICLE.pwm[i];
        if (pulse_us[i] < fzt_round_us(p->min_us) || pulse_us[i] > fzt_round_us(p->max_us)) {
            fzt_fail("pulse outside [min_us, max_us]");
        }
    }
}

/* One float step from the stream. */
static void fzt_float_step(fzt_stream_t *s, fz_state_t *st)
{
    fz_input_t in;
    fz_output_t out;
    const uint8_t flags = fzt_take_u8(s);

    in.d_hat_m = fzt_take_f32(s);
    in.psi_hat_deg = fzt_take_f32(s);
    in.lvs_status = (uint8_t)(flags >> 4); /* 0..15: every FZ_LVS_* and unknown values */
    in.depth_m = fzt_take_f32(s);
    in.depth_ref_m = fzt_take_f32(s);
    in.imu_valid = (uint8_t)((flags >> 3) & 1u);
    in.heading_deg = in.imu_valid ? fzt_take_f32(s) : 0.0f;
    if (flags & 2u) { /* change a setpoint between steps, to anything */
        st->psi_ref_deg = fzt_take_f32(s);
    }
    if (fz_step(&FZT_VEHICLE, st, &in, &out) != FZ_OK) {
        fzt_fail("fz_step failed");
    }
    ++fzt_steps;
    fzt_check_pulses(out.pulse_us);
    if (out.mode > (uint8_t)FZ_MODE_HOLD) {
        fzt_fail("unknown mode");
    }
    if (out.mode == (uint8_t)FZ_MODE_AVOID
        && !((in.lvs_status == (uint8_t)FZ_LVS_D_ONLY || in.lvs_status == (uint8_t)FZ_LVS_D_PSI)
             && isfinite(in.d_hat_m))) {
        fzt_fail("AVOID without a usable LVS measurement");
    }
    if (!(isfinite(in.depth_m) && isfinite(in.depth_ref_m))) {
        if (out.pulse_us[FZ_VERTICAL] != fzt_round_us(FZT_VEHICLE.pwm[FZ_VERTICAL].neutral_us) || out.t_z < 0.0f
            || out.t_z > 0.0f) {
            fzt_fail("non-finite depth did not give the neutral vertical pulse");
        }
    }
    if (!(out.pulse[0] >= FZT_VEHICLE.pwm[0].min_us && out.pulse[0] <= FZT_VEHICLE.pwm[0].max_us)) {
        fzt_fail("unrounded pulse outside the limits");
    }
}

#if FZ_TABLE_FORMAT == FZ_FORMAT_Q15
static void fzt_fixed_step(fzt_stream_t *s, fz_state_q15_t *st)
{
    fz_input_q15_t in;
    fz_output_q15_t out;
    const uint8_t flags = fzt_take_u8(s);

    in.d_hat = fzt_take_i32(s);
    in.psi_hat = fzt_take_i32(s);
    in.depth = fzt_take_i32(s);
    in.depth_ref = fzt_take_i32(s);
    in.lvs_status = (uint8_t)(flags >> 4);
    in.depth_valid = (uint8_t)((flags >> 1) & 1u);
    in.imu_valid = (uint8_t)((flags >> 3) & 1u);
    in.heading = in.imu_valid ? fzt_take_i32(s) : 0;
    if (flags & 4u) {
        st->psi_ref = fzt_take_i32(s);
        st->cruise_thrust = (int16_t)fzt_take_i32(s);
    }
    if (fz_step_q15(&FZT_VEHICLE_Q15, st, &in, &out) != FZ_OK) {
        fzt_fail("fz_step_q15 failed");
    }
    ++fzt_steps;
    fzt_check_pulses(out.pulse_us);
    if (out.mode > (uint8_t)FZ_MODE_HOLD || (out.mode == (uint8_t)FZ_MODE_AVOID
                                             && in.lvs_status != (uint8_t)FZ_LVS_D_ONLY
                                             && in.lvs_status != (uint8_t)FZ_LVS_D_PSI)) {
        fzt_fail("fixed-point mode");
    }
    if (!in.depth_valid && (out.t_z != 0 || out.pulse_us[FZ_VERTICAL] != fzt_round_us(FZT_VEHICLE.pwm[2].neutral_us))) {
        fzt_fail("invalid depth did not give the neutral vertical pulse");
    }
    if (out.command[0] > 32768u || out.command[1] > 32768u || out.command[2] > 32768u) {
        fzt_fail("command above 1");
    }
}
#endif

/* The fuzz target: arbitrary initial states (raw bytes), then steps until the bytes run out. */
int fzt_fuzz_bytes(const uint8_t *data, size_t size);
int fzt_fuzz_bytes(const uint8_t *data, size_t size)
{
    fzt_stream_t s;
    fz_state_t st;
    unsigned k;

    s.p = data;
    s.n = size;
    fz_state_init(&st, &FZT_VEHICLE);
    fzt_take(&s, &st, sizeof st); /* any bits: NaN setpoints, garbage mode and counters */
#if FZ_TABLE_FORMAT == FZ_FORMAT_Q15
    {
        fz_state_q15_t sq;
        fz_state_q15_init(&sq, &FZT_VEHICLE_Q15);
        fzt_take(&s, &sq, sizeof sq);
        for (k = 0; k < 64u && s.n > 0u; ++k) {
            fzt_float_step(&s, &st);
            fzt_fixed_step(&s, &sq);
        }
    }
#else
    for (k = 0; k < 64u && s.n > 0u; ++k) {
        fzt_float_step(&s, &st);
    }
#endif
    return 0;
}

#if defined(FZT_LIBFUZZER)
int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);
int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    return fzt_fuzz_bytes(data, size);
}

static void fzt_report(void)
{
    fprintf(stderr, "fzt_host_check: %lu steps\n", fzt_steps);
}

__attribute__((constructor)) static void fzt_at_start(void)
{
    atexit(fzt_report);
}
#else
static int fzt_vectors(const char *path)
{
    FILE *f = fopen(path, "r");
    char line[512];
    unsigned long n = 0;

    if (f == NULL) {
        perror(path);
        return 2;
    }
    while (fgets(line, sizeof line, f) != NULL) {
        uint32_t w[15];
        unsigned i;
        char *p = line;
        for (i = 0; i < 15u; ++i) {
            char *end;
            w[i] = (uint32_t)strtoul(p, &end, 16);
            if (end == p) {
                fprintf(stderr, "%s:%lu: expected 15 hex words\n", path, n + 1);
                fclose(f);
                return 2;
            }
            p = end;
        }
        memcpy(&fzt_vector, w, sizeof fzt_vector);
        fzt_apply(&FZT_VEHICLE, FZT_VEHICLE_Q15_PTR);
#if FZ_TABLE_FORMAT == FZ_FORMAT_Q15
        if (fz_step_q15(&FZT_VEHICLE_Q15, &fzt_state_q15, &fzt_input_q15, &fzt_output_q15) != FZ_OK) {
            fzt_fail("fz_step_q15");
        }
#endif
        if (fz_step(&FZT_VEHICLE, &fzt_state, &fzt_input, &fzt_output) != FZ_OK) {
            fzt_fail("fz_step");
        }
        fzt_collect();
        for (i = 0; i < (unsigned)FZT_RESULT_WORDS; ++i) {
            printf("%s%08lx", i ? " " : "", (unsigned long)fzt_result.w[i]);
        }
        printf("\n");
        ++n;
    }
    fclose(f);
    return 0;
}

static int fzt_random(unsigned long steps, unsigned long seed)
{
    uint8_t buf[1024];
    uint64_t x = 0x9E3779B97F4A7C15ull ^ seed;

    while (fzt_steps < steps) {
        size_t i;
        const size_t n = 16u + (size_t)(x % 1000u);
        for (i = 0; i < n; ++i) {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            buf[i] = (uint8_t)(x >> 32);
            if ((x & 0xF000u) == 0u && i + 4u <= n) { /* a special float: NaN, Inf, -0, denormal, huge */
                static const uint32_t special[] = {0x7FC00000u, 0x7F800000u, 0xFF800000u, 0x80000000u,
                                                   0x00000001u, 0x7F7FFFFFu, 0x3F800000u, 0x80000001u};
                memcpy(&buf[i], &special[(x >> 20) & 7u], 4);
                i += 3u;
            } else if ((x & 0x300u) == 0u && i + 4u <= n) { /* an in-range value: a float or an int32 */
                const float f = (float)((int32_t)(x >> 40) % 20000) / 1000.0f;
                const int32_t v = (int32_t)((x >> 40) % 40000u) - 20000;
                if (x & 0x400u) {
                    memcpy(&buf[i], &f, 4);
                } else {
                    memcpy(&buf[i], &v, 4);
                }
                i += 3u;
            }
        }
        (void)fzt_fuzz_bytes(buf, n);
    }
    printf("fzt_host_check: %lu steps, 0 failures\n", fzt_steps);
    return 0;
}

int main(int argc, char **argv)
{
    if (argc == 3 && strcmp(argv[1], "vectors") == 0) {
        return fzt_vectors(argv[2]);
    }
    if (argc == 4 && strcmp(argv[1], "random") == 0) {
        return fzt_random(strtoul(argv[2], 0, 10), strtoul(argv[3], 0, 10));
    }
    fprintf(stderr, "usage: %s vectors FILE | random STEPS SEED\n", argv[0]);
    return 2;
}
#endif
