/* The control step in fixed point: see fz_step_q15.h for the number formats and the rounding. */
#include "fz_step_q15.h"

#define FZ_Q28_ONE UINT32_C(268435456) /* 1.0 as an ESC command m in Q28 */
#define FZ_Q15_ONE 32768U      /* 1.0 as r in Q15 */

#if defined(__GNUC__)
#define FZ_INLINE static inline __attribute__((always_inline))
#else
#define FZ_INLINE static inline
#endif

/* a * b, exact (at most 31 bits). */
FZ_INLINE int32_t fz_mul_su(int16_t a, uint16_t b)
{
    return (int32_t)a * (int32_t)b;
}

/* The int16 with the bits of u (a conforming conversion; compilers emit no code for it). */
FZ_INLINE int16_t fz_s16(uint16_t u)
{
    return u >= 32768u ? (int16_t)((int32_t)u - 65536L) : (int16_t)u;
}

/* The int32 with the bits of u. */
FZ_INLINE int32_t fz_s32(uint32_t u)
{
    return u > (uint32_t)INT32_MAX ? -(int32_t)(~u) - 1 : (int32_t)u;
}

/* floor(v / 2^16), in a way that needs no 32-bit shift loop on 8-bit cores. */
FZ_INLINE int16_t fz_hi16(int32_t v)
{
    return fz_s16((uint16_t)((uint32_t)v >> 16));
}

/* a - b saturated to int32 (overflow when a and b differ in sign and the result differs from a). */
FZ_INLINE int32_t fz_sub_sat(int32_t a, int32_t b)
{
#if defined(__GNUC__) && __GNUC__ >= 5 && !defined(__clang__)
    int32_t d;

    if (__builtin_sub_overflow(a, b, &d)) {
        return a < 0 ? INT32_MIN : INT32_MAX;
    }
    return d;
#else
    const uint32_t r = (uint32_t)a - (uint32_t)b;

    if ((((uint32_t)a ^ (uint32_t)b) & ((uint32_t)a ^ r)) & UINT32_C(0x80000000)) {
        return a < 0 ? INT32_MIN : INT32_MAX;
    }
    return fz_s32(r);
#endif
}

FZ_INLINE int32_t fz_clamp32(int32_t v, int32_t lo, int32_t hi)
{
    if (v < lo) {
        return lo;
    }
    if (v > hi) {
        return hi;
    }
    return v;
}

#if defined(__AVR__) && defined(__AVR_HAVE_MUL__) && !defined(FZ_NO_ASM)
/* AVR: fz_q15_scale() is the assembly of fz_step_q15_avr.S, which reads the structs at these offsets */
#include <stddef.h>
typedef char fz_q15_scale_layout_check[(offsetof(fz_q15_scale_t, hi) == 2 && offsetof(fz_q15_scale_t, pre) == 4
                                        && offsetof(fz_q15_scale_t, mul) == 6 && offsetof(fz_q15_scale_t, add) == 8
                                        && offsetof(fz_fpd_q15_config_t, de) == 12
                                        && offsetof(fz_fpd_q15_config_t, n_out) == 24
                                        && offsetof(fz_fpd_q15_config_t, k_tau) == 25
                                        && offsetof(fz_fpd_q15_config_t, surface) == 29
                                        && offsetof(fz_fpd_q15_state_t, has_prev) == 4)
                                           ? 1 : -1];
#else
int16_t fz_q15_scale(const fz_q15_scale_t *s, int32_t v)
{
    int16_t w;
    int32_t q;

    if (v < (int32_t)s->lo) {
        w = s->lo;
    } else if (v > (int32_t)s->hi) {
        w = s->hi;
    } else {
        w = (int16_t)v;
    }
    w = fz_s16((uint16_t)((uint16_t)w * s->pre)); /* exact: lo * pre and hi * pre are int16 */
    q = (int32_t)w + fz_hi16(fz_mul_su(w, s->mul) + s->add);
    return (int16_t)fz_clamp32(q, -32768L, 32767L);
}
#endif

/* distance.has_prev after a usable frame: 1 within detect_range (set by the FPD step), 2 beyond */
#define FZ_SEEN_NEAR 1u
#define FZ_SEEN_FAR 2u
/* a far wall whose normal is at least this far off the heading (0.01 deg) no longer lies ahead */
#define FZ_WALL_AHEAD 9000L
/* fz_supervise_q15(): CRUISE, braking for the speed seen (reported as FZ_MODE_CRUISE) */
#define FZ_BRAKE_CRUISE 3u

static void fz_fpd_q15_reset(fz_fpd_q15_state_t *s)
{
    s->prev_e = 0;
    s->has_prev = 0u;
}

/* floor(v * k / 2^14) for k <= 2^14: v itself for k = 2^14, else the high word of v * 4k. */
FZ_INLINE int16_t fz_out_scale(int16_t v, uint16_t k)
{
    if (k >= 16384u) {
        return v;
    }
    return fz_hi16(fz_mul_su(v, (uint16_t)(k << 2)));
}

#if !(defined(__AVR__) && defined(__AVR_HAVE_MUL__) && !defined(FZ_NO_ASM))
/* floor(v / 2^n) without relying on the implementation-defined shift of a negative value */
FZ_INLINE int32_t fz_asr32(int32_t v, uint8_t n)
{
    return v >= 0 ? (int32_t)((uint32_t)v >> n) : (int32_t)~(~(uint32_t)v >> n);
}

/*
 * The table inputs of one FPD step: qx (low half) from e, qy (high half) from de = e - e_prev
 * (0 after a reset), through the gap's rate map after a dropout (gap non-NULL).
 */
static uint32_t fz_fpd_q15_axes(const fz_fpd_q15_config_t *c, fz_fpd_q15_state_t *s, int32_t e,
                                const fz_q15_gap_scale_t *gap)
{
    int32_t de = 0;
    uint16_t qy;

    if (s->has_prev) {
        de = fz_sub_sat(e, s->prev_e);
    } else {
        gap = 0;
    }
    s->prev_e = e;
    s->has_prev = 1u;
    qy = gap != 0 ? (uint16_t)fz_q15_scale(&gap->map, fz_asr32(de, (uint8_t)(gap->shift & 31u)))
                  : (uint16_t)fz_q15_scale(&c->de, de);
    return ((uint32_t)qy << 16) | (uint16_t)fz_q15_scale(&c->e, e);
}

/* One FPD step of a controller whose first output is the only one used (distance, depth). */
static int16_t fz_fpd_q15_step1(const fz_fpd_q15_config_t *c, fz_fpd_q15_state_t *s, int32_t e,
                                const fz_q15_gap_scale_t *gap)
{
    const uint32_t q = fz_fpd_q15_axes(c, s, e, gap);
    const int16_t qx = fz_s16((uint16_t)q);
    const int16_t qy = fz_hi16(fz_s32(q));

    if ((c->n_out & FZ_FPD_Q15_N_OUT) == 0u) {
        return 0;
    }
    /* k_tau <= 2^14, so the result is in [-32768, 32767] */
    return fz_out_scale(fz_lookup_q15(c->surface[0], qx, qy), c->k_tau[0]);
}

/* One FPD step of the orientation controller: RM (low half) and LM (high half), from one lookup when
 * mirrored (LM = -RM before its output scale), else from one joint lookup. */
static uint32_t fz_fpd_q15_step2(const fz_fpd_q15_config_t *c, fz_fpd_q15_state_t *s, int32_t e,
                                 const fz_q15_gap_scale_t *gap)
{
    const uint32_t q = fz_fpd_q15_axes(c, s, e, gap);
    const int16_t qx = fz_s16((uint16_t)q);
    const int16_t qy = fz_hi16(fz_s32(q));
    const uint8_t n = c->n_out & FZ_FPD_Q15_N_OUT;
    int16_t v[2] = {0, 0};

    if (n >= 2u && (c->n_out & FZ_FPD_Q15_MIRROR) != 0u) {
        v[0] = fz_lookup_q15(c->surface[0], qx, qy);
        v[1] = fz_out_scale(v[0] == INT16_MIN ? INT16_MAX : (int16_t)-v[0], c->k_tau[1]);
    } else if (n >= 2u) {
        fz_lookup2_q15(c->surface[0], c->surface[1], qx, qy, v);
        v[1] = fz_out_scale(v[1], c->k_tau[1]);
    } else if (n == 1u) {
        v[0] = fz_lookup_q15(c->surface[0], qx, qy);
    } else {
        return 0u;
    }
    return ((uint32_t)(uint16_t)v[1] << 16) | (uint16_t)fz_out_scale(v[0], c->k_tau[0]);
}
#endif

void fz_state_q15_init(fz_state_q15_t *s, const fz_vehicle_q15_t *cfg)
{
    fz_fpd_q15_reset(&s->distance);
    fz_fpd_q15_reset(&s->orientation);
    fz_fpd_q15_reset(&s->depth);
    fz_fpd_q15_reset(&s->heading);
    s->heading_hold = 0;
    s->dir_n1 = 0;
    s->dir_n2 = 0;
    s->d_ref = cfg->d_ref;
    s->psi_ref = cfg->psi_ref;
    s->cruise_thrust = cfg->cruise_thrust;
    s->blind_steps = 0u;
    s->mode = (uint8_t)FZ_MODE_CRUISE;
    s->wall_heading = 0;
    s->wall_heading_ok = 0u;
}

void fz_forget_obstacle_q15(fz_state_q15_t *s)
{
    if (s != 0) {
        fz_fpd_q15_reset(&s->distance);
        fz_fpd_q15_reset(&s->orientation);
    }
}

/* a * b for unsigned 16-bit operands. */
FZ_INLINE uint32_t fz_mul_uu(uint16_t a, uint16_t b)
{
    return (uint32_t)a * b;
}

#if !(defined(__AVR__) && defined(__AVR_HAVE_MUL__) && !defined(FZ_NO_ASM))
/* fz_step()'s hysteresis: v passes from |v| >= on, then while its sign stays and |v| >= off. */
static int16_t fz_hyst_q15(int8_t *dir, int16_t v, int16_t on, int16_t off)
{
    const int32_t a = v < 0 ? -(int32_t)v : (int32_t)v;
    const int8_t sg = (int8_t)(v > 0 ? 1 : (v < 0 ? -1 : 0));

    if (a < on && !(sg == *dir && sg != 0 && a >= off)) {
        *dir = 0;
        return 0;
    }
    *dir = sg;
    return v;
}

static uint8_t fz_supervise_q15(const fz_vehicle_q15_t *cfg, fz_state_q15_t *s, const fz_input_q15_t *in)
{
    if (in->lvs_status == (uint8_t)FZ_LVS_D_ONLY || in->lvs_status == (uint8_t)FZ_LVS_D_PSI) {
        const uint16_t gap = s->blind_steps;

        s->blind_steps = 0u;
        if (in->d_hat <= cfg->detect_range) {
            return (uint8_t)FZ_MODE_AVOID;
        }
        /* brake for the speed seen (fz_step.h): right after a usable frame, within the stopping
         * distance of the closing step st = e_last - e: e <= st + (st^2 brake_k >> 16) + margin */
        if (s->distance.has_prev != 0u && gap == 0u && cfg->brake_k != 0u && in->d_hat <= 65535L
            && s->d_ref >= 0 && s->d_ref <= 65535L && s->distance.prev_e >= 0 && s->distance.prev_e <= 65535L) {
            const int32_t e = in->d_hat - s->d_ref;
            int32_t st = s->distance.prev_e - e;

            if (st > 0) {
                uint16_t sq;

                if (st > FZ_BRAKE_STEP_MAX_MM) {
                    st = FZ_BRAKE_STEP_MAX_MM;
                }
                sq = (uint16_t)((uint16_t)st * (uint16_t)st);
                if (e <= st + (int32_t)(fz_mul_uu(sq, cfg->brake_k) >> 16) + FZ_BRAKE_MARGIN_MM) {
                    return FZ_BRAKE_CRUISE;
                }
            }
        }
        return (uint8_t)FZ_MODE_CRUISE;
    }
    if (s->distance.has_prev == FZ_SEEN_NEAR) { /* a near wall is not forgotten: hold */
        if (s->blind_steps < 0xFFFFu) {
            s->blind_steps++;
        }
        return (uint8_t)FZ_MODE_HOLD;
    }
    if (s->distance.has_prev == FZ_SEEN_FAR) {
        int away = 0;

        if (s->wall_heading_ok && in->imu_valid) {
            int32_t off = fz_sub_sat(in->heading, s->wall_heading);

            if (off > 18000L) {
                off -= 36000L;
            } else if (off < -18000L) {
                off += 36000L;
            }
            away = off >= FZ_WALL_AHEAD || off <= -FZ_WALL_AHEAD;
        }
        if (!away) {
            if (s->blind_steps < 0xFFFFu) { /* a far wall lost: HOLD while the frames stay lost */
                s->blind_steps++;
            }
            return (uint8_t)FZ_MODE_HOLD;
        }
        fz_fpd_q15_reset(&s->distance); /* turned away from the far wall: forgotten, then as */
        fz_fpd_q15_reset(&s->orientation); /* with nothing seen */
    }
    if (in->lvs_status == (uint8_t)FZ_LVS_NO_WALL) {
        return (uint8_t)FZ_MODE_CRUISE; /* a frame arrived and saw nothing in range */
    }
    if (s->blind_steps < 0xFFFFu) { /* nothing seen, no frame: HOLD, never CRUISE blind */
        s->blind_steps++;
    }
    return (uint8_t)FZ_MODE_HOLD;
}
#endif

/* |t| saturated to 65535 (just under 2 full thrust), for t the sum of two int16. */
FZ_INLINE uint16_t fz_mag16(int32_t t)
{
    if (t > 0) {
        return (uint16_t)t; /* t <= 65534 */
    }
    return t < -65535L ? 65535u : (uint16_t)-t;
}

/* The ESC command m = |t| * modifier (Q28) of thrust t, |t| saturated to 65535. */
FZ_INLINE uint32_t fz_command_q28(const fz_pwm_q15_t *p, int32_t t)
{
    return fz_mul_uu(fz_mag16(t), p->modifier[t > 0 ? 0 : 1]);
}

/* A command that needs no desaturation: round to Q15, at most 1.0. */
FZ_INLINE uint16_t fz_command_q15(uint32_t m)
{
    uint32_t u;

    if (m >= FZ_Q28_ONE) {
        return (uint16_t)FZ_Q15_ONE;
    }
    u = m + UINT32_C(4096); /* (u >> 13) from the two halves, no 32-bit shift loop */
    return (uint16_t)((uint16_t)((uint16_t)(u >> 16) << 3) | (uint16_t)((uint16_t)u >> 13));
}

/*
 * n / d in Q15 for n < d, d > 2^28 (the desaturation ratio), without a division: d is normalised
 * to [2^31, 2^32) by a left shift s <= 3, both operands are cut to their top 16 bits nh, dh, and
 * r = min((nh * V(dh) + 2^15) >> 16, 2^15) with V(dh) ~ 2^31 / dh, the linear interpolation
 * between the knots fz_recip_q15[j] = floor((2^31 - 1) / (2^15 + 128 j)) (j = 0..256; neighbours
 * differ by less than 256): V = k[i] - (((k[i] - k[i + 1]) * f) >> 7), i = (dh - 2^15) >> 7,
 * f = dh mod 128. |V - 2^31 / dh| <= 1.12 over every dh, so |r - 2^15 n / d| <= 2.62 LSB
 * (fuzzygen.targets.fixed.RATIO_ERR_LSB: truncation 1, reciprocal 1.12, rounding 0.5).
 */
#define FZ_RK(j) (uint16_t)(UINT32_C(0x7FFFFFFF) / (UINT32_C(32768) + UINT32_C(128) * (uint32_t)(j)))
#define FZ_RK4(j) FZ_RK(j), FZ_RK((j) + 1), FZ_RK((j) + 2), FZ_RK((j) + 3)
#define FZ_RK16(j) FZ_RK4(j), FZ_RK4((j) + 4), FZ_RK4((j) + 8), FZ_RK4((j) + 12)
#define FZ_RK64(j) FZ_RK16(j), FZ_RK16((j) + 16), FZ_RK16((j) + 32), FZ_RK16((j) + 48)
#if defined(__AVR__) && defined(__AVR_HAVE_MUL__) && !defined(FZ_NO_ASM)
/* read by the assembly of fz_step_q15_avr.S only (FZ_RATIO; 'used' keeps it) */
const uint16_t fz_recip_q15[257] FZ_PROGMEM __attribute__((used)) = {
    FZ_RK64(0), FZ_RK64(64), FZ_RK64(128), FZ_RK64(192), FZ_RK(256)};
#else
static const uint16_t fz_recip_q15[257] FZ_PROGMEM = {
    FZ_RK64(0), FZ_RK64(64), FZ_RK64(128), FZ_RK64(192), FZ_RK(256)};

#if defined(__AVR__)
#define FZ_READ_U16(p) pgm_read_word(p)
#else
#define FZ_READ_U16(p) (*(p))
#endif

static uint16_t fz_ratio_q15(uint32_t n, uint32_t d)
{
    uint16_t nh;
    uint16_t dh;
    uint16_t k0;
    uint16_t v;
    uint16_t r;
    uint8_t i;

    while (d < UINT32_C(0x80000000)) { /* at most 3 times: d > 2^28 */
        d <<= 1;
        n <<= 1;
    }
    nh = (uint16_t)(n >> 16);
    dh = (uint16_t)(d >> 16);
    i = (uint8_t)((dh - 32768u) >> 7);
    k0 = FZ_READ_U16(&fz_recip_q15[i]);
    v = (uint16_t)(k0 - (uint16_t)(((uint16_t)(k0 - FZ_READ_U16(&fz_recip_q15[i + 1])) * (dh & 127u)) >> 7));
    r = (uint16_t)((fz_mul_uu(nh, v) + UINT32_C(32768)) >> 16);
    return r > FZ_Q15_ONE ? (uint16_t)FZ_Q15_ONE : r;
}
#endif

#if !(defined(__AVR__) && defined(__AVR_HAVE_MUL__) && !defined(FZ_NO_ASM))
/* Whole-us pulse of one thruster from the sign of its thrust t (forward: t > 0) and its command r. */
FZ_INLINE uint16_t fz_pulse_q15(const fz_pwm_q15_t *p, int32_t t, uint16_t r)
{
    uint32_t q19;

    if (t > 0) {
        q19 = r < p->zero_band[0] ? (uint32_t)p->neutral : (uint32_t)p->base[0] + fz_mul_uu(r, p->span[0]);
    } else {
        q19 = r < p->zero_band[1] ? (uint32_t)p->neutral : (uint32_t)p->base[1] - fz_mul_uu(r, p->span[1]);
    }
    return (uint16_t)((uint16_t)((q19 + UINT32_C(262144)) >> 16) >> 3);
}

/* Commands and pulses of the three thrusters from the controller outputs. */
static void fz_pwm_q15_stage(const fz_pwm_q15_t pwm[FZ_N_THRUSTERS], int16_t tn1, int16_t rm, int16_t lm, int16_t tz,
                             fz_output_q15_t *out)
{
    { /* vertical: |T_z| <= 32768, no desaturation */
        const fz_pwm_q15_t *pv = &pwm[FZ_VERTICAL];
        const uint16_t r_v = fz_command_q15(fz_command_q28(pv, tz));

        out->pulse_us[FZ_VERTICAL] = fz_pulse_q15(pv, tz, r_v);
        out->command[FZ_VERTICAL] = r_v;
    }
    {
        const int32_t t_r = (int32_t)tn1 + rm;
        const int32_t t_l = (int32_t)tn1 + lm;
        const uint32_t m_r = fz_command_q28(&pwm[FZ_RIGHT], t_r);
        const uint32_t m_l = fz_command_q28(&pwm[FZ_LEFT], t_l);
        uint16_t r_r;
        uint16_t r_l;

        if (m_r > FZ_Q28_ONE || m_l > FZ_Q28_ONE) { /* ratio-preserving desaturation of RM / LM */
            r_r = m_r >= m_l ? (uint16_t)FZ_Q15_ONE : fz_ratio_q15(m_r, m_l);
            r_l = m_l >= m_r ? (uint16_t)FZ_Q15_ONE : fz_ratio_q15(m_l, m_r);
        } else {
            r_r = fz_command_q15(m_r);
            r_l = fz_command_q15(m_l);
        }
        out->pulse_us[FZ_RIGHT] = fz_pulse_q15(&pwm[FZ_RIGHT], t_r, r_r);
        out->pulse_us[FZ_LEFT] = fz_pulse_q15(&pwm[FZ_LEFT], t_l, r_l);
        out->command[FZ_RIGHT] = r_r;
        out->command[FZ_LEFT] = r_l;
    }
}

#else
/* AVR: the PWM stage is the macro FZ_PWM_STAGE of fz_step_q15_avr.S (these offsets) */
typedef char fz_pwm_q15_layout_check[(offsetof(fz_pwm_q15_t, zero_band) == 4 && offsetof(fz_pwm_q15_t, base) == 8
                                      && offsetof(fz_pwm_q15_t, span) == 16 && offsetof(fz_pwm_q15_t, neutral) == 20
                                      && sizeof(fz_pwm_q15_t) == 24 && offsetof(fz_output_q15_t, command) == 6)
                                         ? 1 : -1];
#endif

#if !(defined(__AVR__) && defined(__AVR_HAVE_MUL__) && !defined(FZ_NO_ASM))
fz_status_t fz_step_q15(const fz_vehicle_q15_t *cfg, fz_state_q15_t *s, const fz_input_q15_t *in,
                        fz_output_q15_t *out)
{
    int16_t tn1 = 0;
    uint32_t tn2 = 0u; /* RM in the low half, LM in the high half */
    int16_t tz = 0;
    uint16_t gap;
    uint8_t mode;
    uint8_t brake;

    if (cfg == 0 || s == 0 || in == 0 || out == 0) {
        return FZ_ERR_NULL;
    }
    gap = s->blind_steps; /* periods without a usable measurement before this one */
    mode = fz_supervise_q15(cfg, s, in);
    brake = (uint8_t)(mode == FZ_BRAKE_CRUISE);
    if (brake) {
        mode = (uint8_t)FZ_MODE_CRUISE;
    }
    if (mode == (uint8_t)FZ_MODE_AVOID) {
        const int32_t e_d = fz_sub_sat(in->d_hat, s->d_ref);
        const int32_t e_psi = fz_sub_sat(s->psi_ref, in->psi_hat);

        const fz_q15_gap_scale_t *gd = 0;
        const fz_q15_gap_scale_t *go = 0;

        if (gap > cfg->hold_steps) {
            gap = cfg->hold_steps; /* a longer gap is rated over hold_steps + 1 periods */
        }
        if (gap != 0u) {
            gd = cfg->gap_de[0] != 0 ? &cfg->gap_de[0][gap - 1u] : 0;
            go = cfg->gap_de[1] != 0 ? &cfg->gap_de[1][gap - 1u] : 0;
        }
        tn1 = fz_fpd_q15_step1(&cfg->distance, &s->distance, e_d, gd);
        if (in->lvs_status == (uint8_t)FZ_LVS_D_PSI) {
            tn2 = fz_fpd_q15_step2(&cfg->orientation, &s->orientation, e_psi, go);
        } else {
            fz_fpd_q15_reset(&s->orientation); /* psi_hat untrusted: the heading hold below */
        }
    } else if (mode == (uint8_t)FZ_MODE_CRUISE) {
        if (in->lvs_status == (uint8_t)FZ_LVS_D_ONLY || in->lvs_status == (uint8_t)FZ_LVS_D_PSI) {
            /* a wall seen beyond detect_range: record its errors */
            tn1 = s->cruise_thrust;
            if (brake) { /* braking for the speed seen: the distance FPD, at most the cruise thrust */
                const int16_t t = fz_fpd_q15_step1(&cfg->distance, &s->distance, fz_sub_sat(in->d_hat, s->d_ref), 0);

                if (t < tn1) {
                    tn1 = t;
                }
            }
            s->distance.prev_e = fz_sub_sat(in->d_hat, s->d_ref);
            s->distance.has_prev = FZ_SEEN_FAR;
            s->wall_heading_ok = in->imu_valid;
            if (in->lvs_status == (uint8_t)FZ_LVS_D_PSI) {
                s->orientation.prev_e = fz_sub_sat(s->psi_ref, in->psi_hat);
                s->wall_heading = fz_sub_sat(in->heading, fz_sub_sat(9000L, in->psi_hat));
                s->orientation.has_prev = 1u;
            } else {
                fz_fpd_q15_reset(&s->orientation); /* psi_hat untrusted: the wall taken as ahead */
                s->wall_heading = in->heading;
            }
        } else {
            fz_fpd_q15_reset(&s->distance);
            fz_fpd_q15_reset(&s->orientation);
            tn1 = s->cruise_thrust;
        }
    } else if (s->distance.has_prev == FZ_SEEN_NEAR && s->blind_steps <= cfg->hold_steps) {
        /* FZ_MODE_HOLD near the wall, first hold_steps periods: the distance table at (e_last, de = 0),
         * reverse only */
        tn1 = fz_fpd_q15_step1(&cfg->distance, &s->distance, s->distance.prev_e, 0);
        if (tn1 > 0) {
            tn1 = 0;
        }
    }
    /* FZ_MODE_HOLD after hold_steps: T_N1 = 0; the FPDs keep their last error */
    if ((mode == (uint8_t)FZ_MODE_AVOID ? in->lvs_status != (uint8_t)FZ_LVS_D_PSI
                                        : (s->distance.has_prev != FZ_SEEN_NEAR || s->heading.has_prev))
        && in->imu_valid) {
        /* heading hold in CRUISE, in HOLD after a far sighting or with nothing seen, in AVOID
         * with psi_hat untrusted and the near HOLD after it: the orientation FPD on the
         * heading change */
        int32_t e_h;

        if (!s->heading.has_prev) {
            s->heading_hold = in->heading;
        }
        e_h = fz_sub_sat(in->heading, s->heading_hold);
        if (e_h > 18000L) {
            e_h -= 36000L;
        } else if (e_h < -18000L) {
            e_h += 36000L;
        }
        /* twice the heading error, saturated (fz_step()'s 2 e_h) */
        e_h = e_h > INT32_MAX / 2 ? INT32_MAX : (e_h < INT32_MIN / 2 ? INT32_MIN : e_h * 2);
        tn2 = fz_fpd_q15_step2(&cfg->orientation, &s->heading, e_h, 0);
    } else {
        s->heading.has_prev = 0u; /* trusted AVOID, near HOLD or no IMU: captured again afterwards */
    }
    tn1 = fz_hyst_q15(&s->dir_n1, tn1, FZ_HYST_N1_ON_Q15, FZ_HYST_N1_OFF_Q15);
    if (fz_hyst_q15(&s->dir_n2, fz_s16((uint16_t)tn2), FZ_HYST_N2_ON_Q15, FZ_HYST_N2_OFF_Q15) == 0) {
        tn2 = 0u; /* LM follows RM's band */
    }
    s->mode = mode;
    if (in->depth_valid) {
        int32_t t = (int32_t)fz_fpd_q15_step1(&cfg->depth, &s->depth, fz_sub_sat(in->depth_ref, in->depth), 0)
                    + cfg->vertical_trim;

        tz = (int16_t)(t > 32767 ? 32767 : (t < -32768 ? -32768 : t));
    } else {
        fz_fpd_q15_reset(&s->depth);
    }
    out->t_n1 = tn1;
    out->t_n2_rm = fz_s16((uint16_t)tn2);
    out->t_n2_lm = fz_hi16(fz_s32(tn2));
    fz_pwm_q15_stage(cfg->pwm, tn1, out->t_n2_rm, out->t_n2_lm, tz, out);
    out->t_z = tz;
    out->mode = mode;
    return FZ_OK;
}
#else
/* AVR: fz_step_q15() is the assembly of fz_step_q15_avr.S, which reads the structs at these offsets */
typedef char fz_step_q15_layout_check[(offsetof(fz_vehicle_q15_t, orientation) == 33
                                       && offsetof(fz_vehicle_q15_t, depth) == 66 && offsetof(fz_vehicle_q15_t, pwm) == 99
                                       && offsetof(fz_vehicle_q15_t, detect_range) == 171
                                       && offsetof(fz_vehicle_q15_t, hold_steps) == 185
                                       && offsetof(fz_vehicle_q15_t, vertical_trim) == 187
                                       && offsetof(fz_vehicle_q15_t, gap_de) == 189
                                       && offsetof(fz_vehicle_q15_t, brake_k) == 193
                                       && FZ_BRAKE_MARGIN_MM == 500 && FZ_BRAKE_STEP_MAX_MM == 255
                                       && sizeof(fz_q15_gap_scale_t) == 13
                                       && offsetof(fz_q15_gap_scale_t, shift) == 12
                                       && offsetof(fz_state_q15_t, orientation) == 5 && offsetof(fz_state_q15_t, depth) == 10
                                       && offsetof(fz_state_q15_t, d_ref) == 15 && offsetof(fz_state_q15_t, psi_ref) == 19
                                       && offsetof(fz_state_q15_t, cruise_thrust) == 23
                                       && offsetof(fz_state_q15_t, blind_steps) == 25 && offsetof(fz_state_q15_t, mode) == 27
                                       && offsetof(fz_input_q15_t, psi_hat) == 4 && offsetof(fz_input_q15_t, depth) == 8
                                       && offsetof(fz_input_q15_t, depth_ref) == 12
                                       && offsetof(fz_input_q15_t, lvs_status) == 16
                                       && FZ_LVS_NO_FRAME == 0 && FZ_LVS_NO_WALL == 1
                                       && FZ_LVS_D_ONLY == 2 && FZ_LVS_D_PSI == 3
                                       && offsetof(fz_input_q15_t, depth_valid) == 17
                                       && offsetof(fz_input_q15_t, imu_valid) == 18
                                       && offsetof(fz_input_q15_t, heading) == 19
                                       && offsetof(fz_state_q15_t, heading) == 28
                                       && offsetof(fz_state_q15_t, heading_hold) == 33
                                       && offsetof(fz_state_q15_t, dir_n1) == 37
                                       && offsetof(fz_state_q15_t, dir_n2) == 38
                                       && offsetof(fz_state_q15_t, wall_heading) == 39
                                       && offsetof(fz_state_q15_t, wall_heading_ok) == 43
                                       && offsetof(fz_output_q15_t, t_n1) == 12 && offsetof(fz_output_q15_t, t_n2_rm) == 14
                                       && offsetof(fz_output_q15_t, t_n2_lm) == 16 && offsetof(fz_output_q15_t, t_z) == 18
                                       && offsetof(fz_output_q15_t, mode) == 20 && FZ_MODE_CRUISE == 0
                                       && FZ_MODE_AVOID == 1 && FZ_MODE_HOLD == 2 && FZ_OK == 0 && FZ_ERR_NULL == -1)
                                          ? 1 : -1];
#endif
