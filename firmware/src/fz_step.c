/* FPD controllers, supervisor and control step: see fz_step.h. */
#include "fz_step.h"

/* distance.has_prev after a usable frame: 1 within detect_range (set by the FPD step), 2 beyond */
#define FZ_SEEN_NEAR 1u
#define FZ_SEEN_FAR 2u
/* a far wall whose normal is at least this far off the heading no longer lies ahead: forgotten */
#define FZ_WALL_AHEAD_DEG 90.0f
/* fz_supervise(): CRUISE, braking for the speed seen (reported as FZ_MODE_CRUISE) */
#define FZ_BRAKE_CRUISE 3u

void fz_fpd_reset(fz_fpd_state_t *s)
{
    s->prev_e = 0.0f;
    s->has_prev = 0u;
}

void fz_fpd_step(const fz_fpd_config_t *c, fz_fpd_state_t *s, float e, float period_s, float out[])
{
    float de = 0.0f;
    float en;
    float den;
    uint8_t i;

    if (!FZ_ISFINITE(e)) {
        for (i = 0u; i < c->n_out; ++i) {
            out[i] = 0.0f;
        }
        fz_fpd_reset(s);
        return;
    }
    if (s->has_prev) {
        de = (e - s->prev_e) / period_s;
    }
    s->prev_e = e;
    s->has_prev = 1u;
    en = e / c->k_e;
    den = de / c->k_de;
    for (i = 0u; i < c->n_out; ++i) {
        out[i] = c->k_tau[i] * fz_surface_eval(c->surface[i], en, den);
    }
}

void fz_state_init(fz_state_t *s, const fz_vehicle_config_t *cfg)
{
    fz_fpd_reset(&s->distance);
    fz_fpd_reset(&s->orientation);
    fz_fpd_reset(&s->depth);
    fz_fpd_reset(&s->heading);
    s->heading_hold_deg = 0.0f;
    s->dir_n1 = 0;
    s->dir_n2 = 0;
    s->d_ref_m = cfg->d_ref_m;
    s->psi_ref_deg = cfg->psi_ref_deg;
    s->cruise_thrust = cfg->cruise_thrust;
    s->blind_steps = 0u;
    s->mode = (uint8_t)FZ_MODE_CRUISE;
    s->wall_heading_deg = 0.0f;
    s->wall_heading_ok = 0u;
}

/*
 * A wall seen is not forgotten: after a usable measurement (the distance FPD has a previous
 * error, set in AVOID and recorded in CRUISE) a lost frame gives HOLD -- horizontal neutral,
 * depth held -- for as long as the frames stay lost; only a usable measurement leaves HOLD.
 */
void fz_forget_obstacle(fz_state_t *s)
{
    if (s != 0) {
        fz_fpd_reset(&s->distance);
        fz_fpd_reset(&s->orientation);
    }
}

/*
 * No chatter: a command near zero is 0 until it exceeds on (either sign), then it passes while
 * its sign stays and |v| >= off; the state dir is the sign that passes (0: none).
 */
static float fz_hysteresis(int8_t *dir, float v, float on, float off)
{
    const float a = v < 0.0f ? -v : v;
    const int8_t sg = (int8_t)(v > 0.0f ? 1 : (v < 0.0f ? -1 : 0));

    if (!(a >= on) && !(sg == *dir && sg != 0 && a >= off)) {
        *dir = 0;
        return 0.0f;
    }
    *dir = sg;
    return v;
}

/* x (|x| < 2^23) rounded to the nearest integer, halves away from zero */
static int32_t fz_round_mm(float x)
{
    return x >= 0.0f ? (int32_t)(x + 0.5f) : -(int32_t)(0.5f - x);
}

/*
 * Brake for the speed seen: a usable frame beyond detect_range right after a usable one (has_prev
 * set, no lost frame between) enters (or stays in) AVOID when the distance left to d_ref is within
 * the stopping distance of the closing step seen. In whole mm, as fz_step_q15() decides (both
 * steps agree on mm inputs): only with d_hat, d_ref and e_last within [0, 65.535] m.
 */
static uint8_t fz_brake_entry(const fz_vehicle_config_t *cfg, const fz_state_t *s, float d_hat, uint16_t gap)
{
    const float e_last = s->distance.prev_e;

    if (s->distance.has_prev != 0u && gap == 0u && cfg->brake_k != 0u && d_hat < FZ_BRAKE_DOMAIN_M
        && s->d_ref_m > -FZ_BRAKE_DOMAIN_M && s->d_ref_m < FZ_BRAKE_DOMAIN_M && e_last > -FZ_BRAKE_DOMAIN_M
        && e_last < FZ_BRAKE_DOMAIN_M) {
        const int32_t dh = fz_round_mm(d_hat * 1000.0f);
        const int32_t dr = fz_round_mm(s->d_ref_m * 1000.0f);
        const int32_t el = fz_round_mm(e_last * 1000.0f);

        if (dh <= 65535L && dr >= 0 && dr <= 65535L && el >= 0 && el <= 65535L) {
            const int32_t e = dh - dr;
            int32_t step = el - e;

            if (step > 0) {
                if (step > FZ_BRAKE_STEP_MAX_MM) {
                    step = FZ_BRAKE_STEP_MAX_MM;
                }
                if (e <= step + (int32_t)(((uint32_t)step * (uint32_t)step * cfg->brake_k) >> 16)
                             + FZ_BRAKE_MARGIN_MM) {
                    return FZ_BRAKE_CRUISE;
                }
            }
        }
    }
    return (uint8_t)FZ_MODE_CRUISE;
}

/* lvs_status (fz_step.h): d_hat usable (FZ_LVS_D_ONLY or FZ_LVS_D_PSI, d_hat finite) */
static int fz_lvs_usable(const fz_input_t *in)
{
    return (in->lvs_status == (uint8_t)FZ_LVS_D_ONLY || in->lvs_status == (uint8_t)FZ_LVS_D_PSI)
           && FZ_ISFINITE(in->d_hat_m);
}

static uint8_t fz_supervise(const fz_vehicle_config_t *cfg, fz_state_t *s, const fz_input_t *in)
{
    const int usable = fz_lvs_usable(in);

    if (usable) {
        const uint16_t gap = s->blind_steps;

        s->blind_steps = 0u;
        if (in->d_hat_m <= cfg->detect_range_m) {
            return (uint8_t)FZ_MODE_AVOID;
        }
        return fz_brake_entry(cfg, s, in->d_hat_m, gap);
    }
    if (s->distance.has_prev == FZ_SEEN_NEAR) {
        if (s->blind_steps < 0xFFFFu) {
            s->blind_steps++;
        }
        return (uint8_t)FZ_MODE_HOLD;
    }
    if (s->distance.has_prev == FZ_SEEN_FAR) {
        int away = 0;

        if (s->wall_heading_ok && in->imu_valid && FZ_ISFINITE(in->heading_deg)) {
            float off = in->heading_deg - s->wall_heading_deg;

            if (off > 180.0f) {
                off -= 360.0f;
            } else if (off < -180.0f) {
                off += 360.0f;
            }
            away = off >= FZ_WALL_AHEAD_DEG || off <= -FZ_WALL_AHEAD_DEG;
        }
        if (!away) {
            /* a far wall lost: HOLD (neutral, heading held) for as long as the frames stay lost */
            if (s->blind_steps < 0xFFFFu) {
                s->blind_steps++;
            }
            return (uint8_t)FZ_MODE_HOLD;
        }
        /* the vehicle has turned away from the far wall (it no longer lies ahead): forgotten,
         * then as with nothing seen */
        fz_fpd_reset(&s->distance);
        fz_fpd_reset(&s->orientation);
    }
    if (in->lvs_status == (uint8_t)FZ_LVS_NO_WALL) {
        return (uint8_t)FZ_MODE_CRUISE; /* a frame arrived and saw nothing in range */
    }
    /* nothing seen and no frame (a camera dead from the start, or since nothing was in range):
     * HOLD, neutral, heading held -- never CRUISE on a missing frame */
    if (s->blind_steps < 0xFFFFu) {
        s->blind_steps++;
    }
    return (uint8_t)FZ_MODE_HOLD;
}

fz_status_t fz_step(const fz_vehicle_config_t *cfg, fz_state_t *s, const fz_input_t *in, fz_output_t *out)
{
    float tn2[FZ_FPD_MAX_OUT] = {0.0f, 0.0f};
    float tz[FZ_FPD_MAX_OUT] = {0.0f, 0.0f};
    float tn1 = 0.0f;
    const fz_pwm_config_t *horizontal[2];
    uint16_t gap;
    uint8_t mode;
    uint8_t brake;
    uint8_t i;
    int psi_ok;

    if (cfg == 0 || s == 0 || in == 0 || out == 0) {
        return FZ_ERR_NULL;
    }
    /* psi_hat trusted this period (else the heading hold replaces the orientation FPD in AVOID) */
    psi_ok = in->lvs_status == (uint8_t)FZ_LVS_D_PSI && FZ_ISFINITE(in->psi_hat_deg);
    gap = s->blind_steps; /* periods without a usable measurement before this one */
    mode = fz_supervise(cfg, s, in);
    brake = (uint8_t)(mode == FZ_BRAKE_CRUISE);
    if (brake) {
        mode = (uint8_t)FZ_MODE_CRUISE;
    }
    if (gap > cfg->hold_steps) {
        gap = cfg->hold_steps; /* the rate of a longer gap is taken over hold_steps + 1 periods */
    }
    if (mode == (uint8_t)FZ_MODE_AVOID) {
        /* after a dropout the rate spans the whole gap since the last measurement */
        const float dt = cfg->period_s * (float)((uint32_t)gap + 1u);
        fz_fpd_step(&cfg->distance, &s->distance, in->d_hat_m - s->d_ref_m, dt, &tn1);
        if (psi_ok) {
            fz_fpd_step(&cfg->orientation, &s->orientation, s->psi_ref_deg - in->psi_hat_deg, dt, tn2);
        } else {
            fz_fpd_reset(&s->orientation); /* psi_hat untrusted: the heading hold below */
        }
    } else if (mode == (uint8_t)FZ_MODE_CRUISE) {
        if (fz_lvs_usable(in)) {
            /* a wall seen beyond detect_range: its errors are recorded, so the first AVOID
             * step has the closing rate and a lost frame afterwards holds */
            if (brake) {
                /* within the stopping distance of the closing speed seen: the distance FPD's
                 * thrust (its rate over the last period), never more forward than cruising */
                fz_fpd_step(&cfg->distance, &s->distance, in->d_hat_m - s->d_ref_m, cfg->period_s, &tn1);
                if (tn1 > s->cruise_thrust) {
                    tn1 = s->cruise_thrust;
                }
            } else {
                tn1 = s->cruise_thrust;
            }
            s->distance.prev_e = in->d_hat_m - s->d_ref_m;
            s->distance.has_prev = FZ_SEEN_FAR;
            /* the heading that faces it (psi_hat > 90: the nose is turned to port of its normal) */
            s->wall_heading_ok = (uint8_t)(in->imu_valid && FZ_ISFINITE(in->heading_deg));
            s->wall_heading_deg = in->heading_deg;
            if (psi_ok) {
                s->wall_heading_deg += in->psi_hat_deg - 90.0f;
                s->orientation.prev_e = s->psi_ref_deg - in->psi_hat_deg;
                s->orientation.has_prev = 1u;
            } else {
                fz_fpd_reset(&s->orientation); /* psi_hat untrusted: the wall taken as ahead */
            }
        } else {
            fz_fpd_reset(&s->distance);
            fz_fpd_reset(&s->orientation);
            tn1 = s->cruise_thrust;
        }
    } else if (s->distance.has_prev == FZ_SEEN_NEAR && s->blind_steps <= cfg->hold_steps) {
        /* FZ_MODE_HOLD, the first hold_steps periods: the distance table at the last error with
         * de = 0 (the thrust that held the vehicle there, e.g. against a current), reverse only,
         * never forward; no yaw action. The FPD states keep their last error. */
        fz_fpd_step(&cfg->distance, &s->distance, s->distance.prev_e, cfg->period_s, &tn1);
        if (tn1 > 0.0f) {
            tn1 = 0.0f;
        }
    }
    /* FZ_MODE_HOLD after hold_steps: T_N1 = 0 (a dead sensor ends here) */
    if ((mode == (uint8_t)FZ_MODE_AVOID ? !psi_ok
                                        : (s->distance.has_prev != FZ_SEEN_NEAR || s->heading.has_prev))
        && in->imu_valid && FZ_ISFINITE(in->heading_deg)) {
        /* heading hold in CRUISE, in HOLD after a far sighting or with nothing seen, in AVOID
         * with psi_hat untrusted and in the near HOLD after such a step: the orientation FPD on
         * the heading change since the hold began (captured on the first such step after a
         * trusted AVOID step, a near HOLD, init or an IMU outage) */
        float e_h;

        if (!s->heading.has_prev) {
            s->heading_hold_deg = in->heading_deg;
        }
        e_h = in->heading_deg - s->heading_hold_deg;
        if (e_h > 180.0f) {
            e_h -= 360.0f;
        } else if (e_h < -180.0f) {
            e_h += 360.0f;
        }
        /* twice the heading error (and so its rate): the orientation tables with k_e / 2, k_de / 2 */
        fz_fpd_step(&cfg->orientation, &s->heading, 2.0f * e_h, cfg->period_s, tn2);
    } else {
        fz_fpd_reset(&s->heading); /* trusted AVOID, near HOLD or no IMU: captured again afterwards */
    }
    tn1 = fz_hysteresis(&s->dir_n1, tn1, FZ_HYST_N1_ON, FZ_HYST_N1_OFF);
    tn2[0] = fz_hysteresis(&s->dir_n2, tn2[0], FZ_HYST_N2_ON, FZ_HYST_N2_OFF);
    if (s->dir_n2 == 0) {
        tn2[1] = 0.0f; /* LM follows RM's band */
    }
    s->mode = mode;
    {
        const float e_z = in->depth_ref_m - in->depth_m;

        fz_fpd_step(&cfg->depth, &s->depth, e_z, cfg->period_s, tz);
        if (FZ_ISFINITE(e_z)) {
            tz[0] += cfg->vertical_trim;
        }
    }

    out->mode = mode;
    out->t_n1 = tn1;
    out->t_n2_rm = tn2[0];
    out->t_n2_lm = tn2[1];
    out->t_z = tz[0];
    out->thrust[FZ_RIGHT] = tn1 + tn2[0];
    out->thrust[FZ_LEFT] = tn1 + tn2[1];
    out->thrust[FZ_VERTICAL] = tz[0];
    horizontal[0] = &cfg->pwm[FZ_RIGHT];
    horizontal[1] = &cfg->pwm[FZ_LEFT];
    out->gain = fz_mix_desaturate(horizontal, out->thrust, 2u);
    if (out->thrust[FZ_VERTICAL] > 1.0f) {
        out->thrust[FZ_VERTICAL] = 1.0f;
    } else if (out->thrust[FZ_VERTICAL] < -1.0f) {
        out->thrust[FZ_VERTICAL] = -1.0f;
    }
    for (i = 0u; i < (uint8_t)FZ_N_THRUSTERS; ++i) {
        out->pulse[i] = fz_pwm_pulse(&cfg->pwm[i], out->thrust[i]);
        out->pulse_us[i] = (uint16_t)(out->pulse[i] + 0.5f);
    }
    return FZ_OK;
}
