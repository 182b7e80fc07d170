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
#if defined(__AVR__) && !defined(FZ_NO_ASM)
    /* on signed overflow (V) the wrapped result has the wrong sign: negative means a - b > INT32_MAX */
    int32_t d;

    __asm__("sub  %A0, %A2\n\t"
            "sbc  %B0, %B2\n\t"
            "sbc  %C0, %C2\n\t"
            "sbc  %D0, %D2\n\t"
            "brvc 1f\n\t"
            "lsl  %D0\n\t"
            "sbc  %A0, %A0\n\t"
            "mov  %B0, %A0\n\t"
            "mov  %C0, %A0\n\t"
            "mov  %D0, %A0\n\t"
            "subi %D0, 0x80\n"
            "1:"
            : "=d"(d)
            : "0"(a), "r"(b));
    return d;
#elif defined(__GNUC__) && __GNUC__ >= 5 && !defined(__clang__)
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
/*
 * AVR: fz_q15_scale() by hand (about half the cycles of the compiled C), as the macro FZ_SCALE
 * off, base: base + off (base Z unless given) points at the fz_q15_scale_t, v in r21:r18, q in
 * r25:r24; r18..r26, r0 are
 * clobbered, r1 is cleared. The clamp takes lo or hi by the sign of v when v is outside int16
 * and compares 16-bit words otherwise, w * pre keeps the low 16 bits (exact by construction),
 * add + w * mul accumulates in r25:r22 from four 8 x 8 products, and the 16-bit
 * w + hi16(...) saturates on signed overflow.
 *
 * FZ_AXES (the table inputs of one FPD step) uses it twice: it stores e and has_prev first and
 * keeps a copy of e for the second scale (after a dropout the rate's on Y = the gap's map).
 * FZ_FPD1 / FZ_FPD2 below are the C functions fz_fpd_q15_step1 / _step2 up to the output scale,
 * which the step does: the table inputs and the lookup (one for a mirrored pair, the joint one
 * for two independent outputs), expanded in the step with the lookup bodies of
 * fz_avr_lookup.h inline (no call, no saved register). They clobber r2..r7, r16, r17, r28, r29
 * besides the call-clobbered registers.
 */
#include <stddef.h>
typedef char fz_q15_scale_layout_check[(offsetof(fz_q15_scale_t, hi) == 2 && offsetof(fz_q15_scale_t, pre) == 4
                                        && offsetof(fz_q15_scale_t, mul) == 6 && offsetof(fz_q15_scale_t, add) == 8
                                        && offsetof(fz_fpd_q15_config_t, de) == 12
                                        && offsetof(fz_fpd_q15_config_t, n_out) == 24
                                        && offsetof(fz_fpd_q15_config_t, k_tau) == 25
                                        && offsetof(fz_fpd_q15_config_t, surface) == 29
                                        && offsetof(fz_fpd_q15_state_t, has_prev) == 4)
                                           ? 1 : -1];
#include "fz_avr_lookup.h"
__asm__(
    ".macro FZ_SCALE off, base=Z\n"
    "    mov  r26, r19\n"           /* v within int16? */
    "    lsl  r26\n"
    "    sbc  r26, r26\n"
    "    cp   r20, r26\n"
    "    cpc  r21, r26\n"
    "    breq 3f\n"
    "    ldd  r24, \\base+\\off\n"       /* no: w = lo for v < 0, else hi */
    "    ldd  r25, \\base+\\off+1\n"
    "    tst  r21\n"
    "    brmi 1f\n"
    "    ldd  r24, \\base+\\off+2\n"
    "    ldd  r25, \\base+\\off+3\n"
    "    rjmp 1f\n"
    "3:  ldd  r24, \\base+\\off\n"       /* lo */
    "    ldd  r25, \\base+\\off+1\n"
    "    cp   r18, r24\n"
    "    cpc  r19, r25\n"
    "    brlt 1f\n"                 /* v < lo: w = lo */
    "    ldd  r24, \\base+\\off+2\n"     /* hi */
    "    ldd  r25, \\base+\\off+3\n"
    "    cp   r24, r18\n"
    "    cpc  r25, r19\n"
    "    brlt 1f\n"                 /* hi < v: w = hi */
    "    movw r24, r18\n"
    "1:  ldd  r20, \\base+\\off+4\n"     /* w *= pre, low 16 bits */
    "    ldd  r21, \\base+\\off+5\n"
    "    mul  r24, r20\n"
    "    movw r18, r0\n"
    "    mul  r24, r21\n"
    "    add  r19, r0\n"
    "    mul  r25, r20\n"
    "    add  r19, r0\n"
    "    ldd  r20, \\base+\\off+6\n"     /* mul */
    "    ldd  r21, \\base+\\off+7\n"
    "    ldd  r22, \\base+\\off+8\n"     /* acc = add */
    "    ldd  r23, \\base+\\off+9\n"
    "    ldd  r24, \\base+\\off+10\n"
    "    ldd  r25, \\base+\\off+11\n"
    "    clr  r26\n"
    "    mul  r18, r20\n"
    "    add  r22, r0\n"
    "    adc  r23, r1\n"
    "    adc  r24, r26\n"
    "    adc  r25, r26\n"
    "    mul  r18, r21\n"
    "    add  r23, r0\n"
    "    adc  r24, r1\n"
    "    adc  r25, r26\n"
    "    mulsu r19, r20\n"
    "    sbc  r25, r26\n"
    "    add  r23, r0\n"
    "    adc  r24, r1\n"
    "    adc  r25, r26\n"
    "    mulsu r19, r21\n"
    "    add  r24, r0\n"
    "    adc  r25, r1\n"
    "    clr  r1\n"
    "    add  r24, r18\n"           /* q = w + hi16(acc) */
    "    adc  r25, r19\n"
    "    brvc 2f\n"
    "    ldi  r24, 0xFF\n"
    "    ldi  r25, 0x7F\n"
    "    brmi 2f\n"                 /* wrapped negative: the sum was above 32767 */
    "    ldi  r24, 0x00\n"
    "    ldi  r25, 0x80\n"
    "2:\n"
    ".endm\n"
    ".section .text.fz_q15_scale,\"ax\",@progbits\n"
    ".global fz_q15_scale\n"
    ".type fz_q15_scale, @function\n"
    "fz_q15_scale:\n"
    "    movw r30, r24\n"
    "    movw r18, r20\n"
    "    movw r20, r22\n"
    "    FZ_SCALE 0\n"
    "    ret\n"
    ".size fz_q15_scale, .-fz_q15_scale\n"
    /* the table inputs of one FPD step: c r25:r24 (kept in Z), s r23:r22, e r21:r18 (kept in
     * r5:r2), the lost periods before this step r7:r6 (kept; then de goes through the map
     * gap_de[k][n - 1], k's pointer at cfg + gapoff with cfg the step's r11:r10) -> qx r23:r22,
     * qy r25:r24; r2..r5, r16, r17, r28, r29 are clobbered */
    ".macro FZ_AXES gapoff\n"
    "    movw r30, r24\n"           /* Z = c */
    "    movw r26, r22\n"           /* X = s */
    "    movw r2, r18\n"            /* e, kept for qx */
    "    movw r4, r20\n"
    "    ld   r22, X+\n"            /* prev_e */
    "    ld   r23, X+\n"
    "    ld   r24, X+\n"
    "    ld   r25, X+\n"
    "    ld   r0, X\n"              /* has_prev */
    "    ldi  r16, 1\n"
    "    st   X, r16\n"             /* has_prev = 1 */
    "    st   -X, r21\n"            /* prev_e = e */
    "    st   -X, r20\n"
    "    st   -X, r19\n"
    "    st   -X, r18\n"
    "    tst  r0\n"
    "    brne 60f\n"
    "    rjmp 64f\n"
    "60: sub  r18, r22\n"           /* de = e - prev_e, saturated */
    "    sbc  r19, r23\n"
    "    sbc  r20, r24\n"
    "    sbc  r21, r25\n"
    "    brvc 6f\n"
    "    lsl  r21\n"
    "    sbc  r18, r18\n"
    "    mov  r19, r18\n"
    "    mov  r20, r18\n"
    "    mov  r21, r18\n"
    "    subi r21, 0x80\n"
    "6:  cp   r6, r1\n"             /* after a dropout (n = r7:r6 lost periods, at most hold_steps): */
    "    cpc  r7, r1\n"             /* the gap's rate map, gap_de[k][n - 1] */
    "    brne 61f\n"
    "    rjmp 5f\n"
    "61: movw r28, r10\n"           /* cfg (the step's r11:r10) */
    "    subi r28, lo8(-(\\gapoff))\n"
    "    sbci r29, hi8(-(\\gapoff))\n"
    "    ld   r16, Y\n"
    "    ldd  r17, Y+1\n"
    "    movw r28, r16\n"
    "    cp   r28, r1\n"             /* NULL: the rate of the last period */
    "    cpc  r29, r1\n"
    "    brne 66f\n"
    "    rjmp 5f\n"
    "66:\n"
    "    movw r16, r6\n"            /* Y += 13 (n - 1) */
    "    subi r16, 1\n"
    "    sbc  r17, r1\n"
    "    ldi  r26, 13\n"
    "    mul  r17, r26\n"
    "    add  r29, r0\n"
    "    mul  r16, r26\n"
    "    add  r28, r0\n"
    "    adc  r29, r1\n"
    "    clr  r1\n"
    "    ldd  r16, Y+12\n"          /* d >>= shift (arithmetic) */
    "    andi r16, 31\n"
    "    breq 63f\n"
    "62: asr  r21\n"
    "    ror  r20\n"
    "    ror  r19\n"
    "    ror  r18\n"
    "    dec  r16\n"
    "    brne 62b\n"
    "63: FZ_SCALE 0, Y\n"          /* qy */
    "    rjmp 65f\n"
    "64: clr  r18\n"                /* no previous e: de = 0 */
    "    clr  r19\n"
    "    movw r20, r18\n"
    "5:  FZ_SCALE 12\n"             /* qy */
    "65: movw r16, r24\n"
    "    movw r18, r2\n"            /* e */
    "    movw r20, r4\n"
    "    FZ_SCALE 0\n"              /* qx */
    "    movw r22, r24\n"
    "    movw r24, r16\n"
    ".endm\n"
    /* floor(v * k / 2^14): v r25:r24, k r19:r18 -> r25:r24 (v for k = 2^14, v >> 1 for k = 2^13,
     * else the high word of v * 4k, from two products when the low byte of 4k is 0); r18..r23,
     * r30, r31, r0 clobbered, r1 cleared */
    ".macro FZ_OUT_SCALE\n"
    "    cpi  r19, 0x20\n"
    "    cpc  r18, r1\n"
    "    brne 43f\n"
    "    asr  r25\n"                /* k = 2^13 (k_tau * span = 1/2) */
    "    ror  r24\n"
    "    rjmp 41f\n"
    "43: cpi  r19, 0x40\n"
    "    brsh 41f\n"
    "    movw r22, r24\n"
    "    lsl  r18\n"
    "    rol  r19\n"
    "    lsl  r18\n"
    "    rol  r19\n"
    "    clr  r21\n"
    "    tst  r18\n"
    "    breq 42f\n"
    "    mulsu r23, r19\n"
    "    movw r30, r0\n"
    "    mul  r22, r18\n"
    "    mov  r20, r1\n"
    "    mulsu r23, r18\n"
    "    sbc  r31, r21\n"
    "    add  r20, r0\n"
    "    adc  r30, r1\n"
    "    adc  r31, r21\n"
    "    mul  r22, r19\n"
    "    add  r20, r0\n"
    "    adc  r30, r1\n"
    "    adc  r31, r21\n"
    "    clr  r1\n"
    "    movw r24, r30\n"
    "    rjmp 41f\n"
    "42: mul  r22, r19\n"           /* (v * kh) >> 8 = v_hi * kh + ((v_lo * kh) >> 8) */
    "    mov  r20, r1\n"
    "    mulsu r23, r19\n"
    "    add  r0, r20\n"
    "    adc  r1, r21\n"
    "    movw r24, r0\n"
    "    clr  r1\n"
    "41:\n"
    ".endm\n"
    /* FZ_FPD1 gapoff (the lookup, before the output scale, in r25:r24) / FZ_FPD2 gapoff (the two
     * lookups before the output scales, RM in r5:r4, LM in r25:r24; LM = -RM, saturated, with
     * FZ_FPD_Q15_MIRROR): fz_fpd_q15_step1 / _step2 of the C below, expanded in the step with
     * the lookups inline; gapoff: offset of the FPD's gap_de pointer in cfg; c r25:r24, s r23:r22, e r21:r18, gap
     * r7:r6. Z = c after FZ_AXES */
    ".macro FZ_FPD1 gapoff=0\n"
    "    FZ_AXES \\gapoff\n"
    "    ldd  r18, Z+24\n"          /* n_out, without FZ_FPD_Q15_MIRROR */
    "    andi r18, 0x7F\n"
    "    brne 71f\n"
    "    clr  r24\n"                /* no output */
    "    clr  r25\n"
    "    rjmp 72f\n"
    "71: movw r20, r24\n"
    "    ldd  r24, Z+29\n"          /* surface[0] */
    "    ldd  r25, Z+30\n"
    "    FZ_LOOKUP1_NS\n"
    "72:\n"
    ".endm\n"
    ".macro FZ_FPD2 gapoff\n"
    "    FZ_AXES \\gapoff\n"
    "    ldd  r18, Z+24\n"          /* n_out */
    "    sbrs r18, 7\n"
    "    rjmp 70f\n"
    "    andi r18, 0x7F\n"          /* FZ_FPD_Q15_MIRROR with two outputs: RM's lookup, LM = -RM */
    "    cpi  r18, 2\n"
    "    brsh 68f\n"
    "    rjmp 70f\n"
    "68: movw r20, r24\n"           /* y */
    "    ldd  r24, Z+29\n"          /* surface[0] */
    "    ldd  r25, Z+30\n"
    "    FZ_LOOKUP1_NS\n"
    "    movw r4, r24\n"
    "    com  r25\n"                /* -RM, 32767 for -32768 */
    "    neg  r24\n"
    "    sbci r25, 0xFF\n"
    "    brvs 69f\n"
    "    rjmp 74f\n"
    "69: ldi  r24, 0xFF\n"
    "    ldi  r25, 0x7F\n"
    "    rjmp 74f\n"
    "70: andi r18, 0x7F\n"
    "    cpi  r18, 2\n"
    "    brsh 76f\n"
    "    rjmp 73f\n"                /* beyond the reach of a branch */
    "76: movw r18, r24\n"           /* y */
    "    movw r20, r22\n"           /* x */
    "    ldd  r24, Z+29\n"          /* surface[0], surface[1] */
    "    ldd  r25, Z+30\n"
    "    ldd  r22, Z+31\n"
    "    ldd  r23, Z+32\n"
    "    FZ_LOOKUP2 0\n"
    "    rjmp 74f\n"
    "73: clr  r4\n"                 /* fewer than two outputs: RM only (0 without outputs), LM 0 */
    "    clr  r5\n"
    "    tst  r18\n"
    "    breq 75f\n"
    "    movw r20, r24\n"
    "    ldd  r24, Z+29\n"
    "    ldd  r25, Z+30\n"
    "    " FZ_AVR_CALL " fz_lookup_q15_ns\n"
    "    movw r4, r24\n"
    "75: clr  r24\n"
    "    clr  r25\n"
    "74:\n"
    ".endm\n"
    ".text\n");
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
    if (in->lvs_valid) {
        s->blind_steps = 0u;
        return (uint8_t)(in->d_hat <= cfg->detect_range ? FZ_MODE_AVOID : FZ_MODE_CRUISE);
    }
    if (s->distance.has_prev == FZ_SEEN_NEAR) { /* a near wall is not forgotten: hold */
        if (s->blind_steps < 0xFFFFu) {
            s->blind_steps++;
        }
        return (uint8_t)FZ_MODE_HOLD;
    }
    if (s->distance.has_prev == FZ_SEEN_FAR) {
        if (s->wall_heading_ok && in->imu_valid) {
            int32_t off = fz_sub_sat(in->heading, s->wall_heading);

            if (off > 18000L) {
                off -= 36000L;
            } else if (off < -18000L) {
                off += 36000L;
            }
            if (off >= FZ_WALL_AHEAD || off <= -FZ_WALL_AHEAD) {
                fz_fpd_q15_reset(&s->distance); /* turned away from the far wall: cruise */
                fz_fpd_q15_reset(&s->orientation);
                return (uint8_t)FZ_MODE_CRUISE;
            }
        }
        if (s->blind_steps < 0xFFFFu) { /* a far wall lost: HOLD while the frames stay lost */
            s->blind_steps++;
        }
        return (uint8_t)FZ_MODE_HOLD;
    }
    return (uint8_t)FZ_MODE_CRUISE;
}
#endif

/* a * b for unsigned 16-bit operands. */
FZ_INLINE uint32_t fz_mul_uu(uint16_t a, uint16_t b)
{
    return (uint32_t)a * b;
}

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
/* read by the assembly below only ('used' keeps it) */
const uint16_t fz_recip_q15[257] FZ_PROGMEM __attribute__((used)) = {
    FZ_RK64(0), FZ_RK64(64), FZ_RK64(128), FZ_RK64(192), FZ_RK(256)};
/*
 * AVR: the same by hand, as the macro FZ_RATIO (expanded in the PWM stage for each of the two
 * cases). n in r25:r22, d in r21:r18 -> r25:r24; only the top three bytes of each are shifted
 * (the fourth cannot reach the top 16 bits for s <= 3); r0, r18..r27 are clobbered, r1
 * cleared; Z is kept (the PWM stage relies on it).
 */
__asm__(
    /* a <<= 1 and b <<= 1 for the 24-bit a2:a1:a0 and b2:b1:b0 */
    ".macro FZ_SHL24 a0, a1, a2, b0, b1, b2\n"
    "    lsl  \\a0\n"
    "    rol  \\a1\n"
    "    rol  \\a2\n"
    "    lsl  \\b0\n"
    "    rol  \\b1\n"
    "    rol  \\b2\n"
    ".endm\n"
    ".macro FZ_RATIO\n"
    "    sbrc r21, 7\n"             /* normalise: d's bit 31 set by s = 0..3 shifts, n shifted alike */
    "    rjmp 62f\n"
    "    sbrc r21, 6\n"
    "    rjmp 61f\n"
    "    sbrc r21, 5\n"
    "    rjmp 60f\n"
    "    FZ_SHL24 r19, r20, r21, r23, r24, r25\n"
    "60: FZ_SHL24 r19, r20, r21, r23, r24, r25\n"
    "61: FZ_SHL24 r19, r20, r21, r23, r24, r25\n"
    "62: movw r26, r20\n"           /* i = (dh - 2^15) >> 7 in r27, f = dh mod 128 in r20 */
    "    lsl  r26\n"
    "    rol  r27\n"
    "    andi r20, 0x7F\n"
    "    movw r18, r30\n"           /* Z kept in r19:r18 */
    "    ldi  r30, lo8(fz_recip_q15)\n"
    "    ldi  r31, hi8(fz_recip_q15)\n"
    "    add  r30, r27\n"
    "    adc  r31, r1\n"
    "    add  r30, r27\n"
    "    adc  r31, r1\n"
    "    lpm  r22, Z+\n"            /* k[i] in r23:r22 */
    "    lpm  r23, Z+\n"
    "    lpm  r26, Z\n"             /* low byte of k[i + 1]: k[i] - k[i + 1] < 256 */
    "    movw r30, r18\n"
    "    mov  r27, r22\n"
    "    sub  r27, r26\n"
    "    mul  r27, r20\n"           /* t = ((k[i] - k[i + 1]) f) >> 7 < 256, in r1 */
    "    lsl  r0\n"
    "    rol  r1\n"
    "    sub  r22, r1\n"            /* V = k[i] - t in r23:r22 */
    "    sbci r23, 0\n"
    "    clr  r21\n"                /* p = nh * V + 2^15: bytes 1..3 in r20, r26, r27 */
    "    mul  r25, r23\n"
    "    movw r26, r0\n"
    "    mul  r24, r22\n"
    "    ldi  r20, 0x80\n"
    "    add  r20, r1\n"
    "    adc  r26, r21\n"
    "    adc  r27, r21\n"
    "    mul  r24, r23\n"
    "    add  r20, r0\n"
    "    adc  r26, r1\n"
    "    adc  r27, r21\n"
    "    mul  r25, r22\n"
    "    add  r20, r0\n"
    "    adc  r26, r1\n"
    "    adc  r27, r21\n"
    "    clr  r1\n"
    "    ldi  r22, 0x80\n"
    "    cpi  r26, 1\n"             /* at most 2^15 */
    "    cpc  r27, r22\n"
    "    brlo 63f\n"
    "    ldi  r26, 0x00\n"
    "    ldi  r27, 0x80\n"
    "63: movw r24, r26\n"
    "    movw r30, r18\n"
    ".endm\n");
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
/*
 * AVR: the whole PWM stage by hand, the macro FZ_PWM_STAGE expanded at the end of fz_step_q15():
 * pwm in Z (the right entry for right and left, offset 24, then the vertical one; the ldd
 * offsets of one entry reach 23), tn1 r23:r22, rm r21:r20, lm r19:r18, tz r17:r16 (only read),
 * out in Y (only read); r2..r12 are clobbered besides the call-clobbered registers. The thrusts are 24-bit (sums of two
 * int16); r10, r11, r12 hold SREG after 0 - t of right, left, vertical (its S bit is t > 0),
 * r4:r2 t_r, r9:r6 m_l, then r7:r6 r_l. The per-thruster steps are macros (FZ_COMMAND_Q28,
 * FZ_COMMAND_Q15, FZ_PULSE), with the offset of the entry from Z where they read it.
 */
typedef char fz_pwm_q15_layout_check[(offsetof(fz_pwm_q15_t, zero_band) == 4 && offsetof(fz_pwm_q15_t, base) == 8
                                      && offsetof(fz_pwm_q15_t, span) == 16 && offsetof(fz_pwm_q15_t, neutral) == 20
                                      && sizeof(fz_pwm_q15_t) == 24 && offsetof(fz_output_q15_t, command) == 6)
                                         ? 1 : -1];
__asm__(
    /* r25:r22 = r19:r18 * r21:r20 (r26 = 0, r1 cleared) */
    ".macro FZ_MUL_UU\n"
    "    clr  r26\n"
    "    mul  r18, r20\n"
    "    movw r22, r0\n"
    "    mul  r19, r21\n"
    "    movw r24, r0\n"
    "    mul  r18, r21\n"
    "    add  r23, r0\n"
    "    adc  r24, r1\n"
    "    adc  r25, r26\n"
    "    mul  r19, r20\n"
    "    add  r23, r0\n"
    "    adc  r24, r1\n"
    "    adc  r25, r26\n"
    "    clr  r1\n"
    ".endm\n"
    /* m = |t| * modifier[t > 0 ? 0 : 1], t in r22:r20 -> r25:r22, |t| saturated to 65535
     * (t = 0 gives 0 with either modifier); Z = the entry; r18..r21, r26, r0 clobbered */
    ".macro FZ_COMMAND_Q28 o\n"
    "    ldd  r18, Z+\\o\n"
    "    ldd  r19, Z+\\o+1\n"
    "    tst  r22\n"
    "    brpl 1f\n"
    "    ldd  r18, Z+\\o+2\n"
    "    ldd  r19, Z+\\o+3\n"
    "    com  r22\n"                /* -t, 24 bits */
    "    com  r21\n"
    "    neg  r20\n"
    "    sbci r21, 0xFF\n"
    "    sbci r22, 0xFF\n"
    "    tst  r22\n"
    "    breq 1f\n"
    "    ldi  r20, 0xFF\n"          /* -t = 65536 */
    "    ldi  r21, 0xFF\n"
    "1:  FZ_MUL_UU\n"
    ".endm\n"
    /* r = m < 2^28 ? (m + 2^12) >> 13 : 2^15, m in r25:r22 -> r25:r24 (r23, r26 clobbered);
     * sat 0: m <= 2^28 is known, where the rounding alone gives at most 2^15 */
    ".macro FZ_COMMAND_Q15 sat\n"
    ".if \\sat\n"
    "    cpi  r25, 0x10\n"
    "    brsh 31f\n"
    ".endif\n"
    "    ldi  r26, 0x10\n"          /* m + 2^12 */
    "    add  r23, r26\n"
    "    adc  r24, r1\n"
    "    adc  r25, r1\n"
    "    lsl  r23\n"                /* bits 13..28 into r25:r24 */
    "    rol  r24\n"
    "    rol  r25\n"
    "    lsl  r23\n"
    "    rol  r24\n"
    "    rol  r25\n"
    "    lsl  r23\n"
    "    rol  r24\n"
    "    rol  r25\n"
    ".if \\sat\n"
    "    rjmp 32f\n"
    "31: ldi  r24, 0x00\n"
    "    ldi  r25, 0x80\n"
    "32:\n"
    ".endif\n"
    ".endm\n"
    /* pulse_us from T = forward and r in r19:r18 -> r25:r24 (r18..r26, r0 clobbered): q19 is
     * neutral below the zero band, else base[k] +- r * span[k] */
    ".macro FZ_PULSE o\n"
    "    brtc 33f\n"
    "    ldd  r24, Z+\\o+4\n"           /* zero_band[0] */
    "    ldd  r25, Z+\\o+5\n"
    "    cp   r18, r24\n"
    "    cpc  r19, r25\n"
    "    brlo 35f\n"
    "    ldd  r20, Z+\\o+16\n"          /* span[0] */
    "    ldd  r21, Z+\\o+17\n"
    "    FZ_MUL_UU\n"
    "    ldd  r18, Z+\\o+8\n"           /* + base[0] */
    "    ldd  r19, Z+\\o+9\n"
    "    ldd  r20, Z+\\o+10\n"
    "    ldd  r21, Z+\\o+11\n"
    "    add  r22, r18\n"
    "    adc  r23, r19\n"
    "    adc  r24, r20\n"
    "    adc  r25, r21\n"
    "    rjmp 36f\n"
    "33: ldd  r24, Z+\\o+6\n"           /* zero_band[1] */
    "    ldd  r25, Z+\\o+7\n"
    "    cp   r18, r24\n"
    "    cpc  r19, r25\n"
    "    brlo 35f\n"
    "    ldd  r20, Z+\\o+18\n"          /* span[1] */
    "    ldd  r21, Z+\\o+19\n"
    "    FZ_MUL_UU\n"
    "    ldd  r18, Z+\\o+12\n"          /* base[1] - r * span[1] */
    "    ldd  r19, Z+\\o+13\n"
    "    ldd  r20, Z+\\o+14\n"
    "    ldd  r21, Z+\\o+15\n"
    "    sub  r18, r22\n"
    "    sbc  r19, r23\n"
    "    sbc  r20, r24\n"
    "    sbc  r21, r25\n"
    "    movw r24, r20\n"
    "    rjmp 36f\n"
    "35: ldd  r24, Z+\\o+22\n"          /* neutral: only bytes 2, 3 matter for the rounding */
    "    ldd  r25, Z+\\o+23\n"
    "36: adiw r24, 4\n"             /* (q19 + 2^18) >> 19 from the high half */
    "    lsr  r25\n"
    "    ror  r24\n"
    "    lsr  r25\n"
    "    ror  r24\n"
    "    lsr  r25\n"
    "    ror  r24\n"
    ".endm\n"
    ".macro FZ_PWM_STAGE\n"
    "    clr  r26\n"                /* sign extensions of tn1, rm, lm */
    "    sbrc r23, 7\n"
    "    com  r26\n"
    "    clr  r4\n"
    "    sbrc r21, 7\n"
    "    com  r4\n"
    "    clr  r27\n"
    "    sbrc r19, 7\n"
    "    com  r27\n"
    "    movw r2, r22\n"            /* t_r = tn1 + rm */
    "    add  r2, r20\n"
    "    adc  r3, r21\n"
    "    adc  r4, r26\n"
    "    movw r20, r22\n"           /* t_l = tn1 + lm */
    "    add  r20, r18\n"
    "    adc  r21, r19\n"
    "    adc  r27, r26\n"
    "    mov  r22, r27\n"
    "    cp   r1, r2\n"             /* forward flags: S of 0 - t is t > 0 */
    "    cpc  r1, r3\n"
    "    cpc  r1, r4\n"
    "    in   r10, __SREG__\n"
    "    cp   r1, r20\n"
    "    cpc  r1, r21\n"
    "    cpc  r1, r22\n"
    "    in   r11, __SREG__\n"
    "    cp   r1, r16\n"
    "    cpc  r1, r17\n"
    "    in   r12, __SREG__\n"
    "    FZ_COMMAND_Q28 24\n"       /* left (Z + 24) */
    "    movw r6, r22\n"            /* m_l */
    "    movw r8, r24\n"
    "    movw r20, r2\n"
    "    mov  r22, r4\n"
    "    FZ_COMMAND_Q28 0\n"        /* right: m_r in r25:r22 */
    "    cpi  r22, 1\n"             /* either above 2^28: desaturate */
    "    cpc  r23, r1\n"
    "    cpc  r24, r1\n"
    "    ldi  r26, 0x10\n"
    "    cpc  r25, r26\n"
    "    brsh 2f\n"
    "    ldi  r26, 1\n"
    "    cp   r6, r26\n"
    "    cpc  r7, r1\n"
    "    cpc  r8, r1\n"
    "    ldi  r26, 0x10\n"
    "    cpc  r9, r26\n"
    "    brsh 2f\n"
    "    FZ_COMMAND_Q15 0\n"       /* r_r (m_r, m_l <= 2^28 here) */
    "    movw r18, r24\n"
    "    movw r22, r6\n"
    "    movw r24, r8\n"
    "    FZ_COMMAND_Q15 0\n"       /* r_l */
    "    rjmp 4f\n"
    "2:  cp   r22, r6\n"            /* m_r vs m_l */
    "    cpc  r23, r7\n"
    "    cpc  r24, r8\n"
    "    cpc  r25, r9\n"
    "    brlo 6f\n"
    "    rjmp 3f\n"                 /* beyond the reach of a branch */
    "6:  movw r18, r6\n"            /* r_r = ratio(m_r, m_l), r_l = 1.0 */
    "    movw r20, r8\n"
    "    FZ_RATIO\n"
    "    movw r18, r24\n"
    "    ldi  r24, 0x00\n"
    "    ldi  r25, 0x80\n"
    "    rjmp 4f\n"
    "3:  brne 7f\n"
    "    ldi  r24, 0x00\n"          /* equal: both 1.0 */
    "    ldi  r25, 0x80\n"
    "    movw r18, r24\n"
    "    rjmp 4f\n"
    "7:  movw r18, r22\n"           /* r_l = ratio(m_l, m_r), r_r = 1.0 */
    "    movw r20, r24\n"
    "    movw r22, r6\n"
    "    movw r24, r8\n"
    "    FZ_RATIO\n"
    "    ldi  r18, 0x00\n"
    "    ldi  r19, 0x80\n"
    "4:  std  Y+6, r18\n"           /* command[0] = r_r (r19:r18), command[1] = r_l (r25:r24, kept in r7:r6) */
    "    std  Y+7, r19\n"
    "    std  Y+8, r24\n"
    "    std  Y+9, r25\n"
    "    movw r6, r24\n"
    "    bst  r10, 4\n"
    "    FZ_PULSE 0\n"              /* pulse right */
    "    std  Y+0, r24\n"
    "    std  Y+1, r25\n"
    "    movw r18, r6\n"
    "    bst  r11, 4\n"
    "    FZ_PULSE 24\n"             /* pulse left */
    "    std  Y+2, r24\n"
    "    std  Y+3, r25\n"
    "    adiw r30, 48\n"            /* vertical: |T_z| <= 32768, no desaturation */
    "    movw r20, r16\n"
    "    clr  r22\n"
    "    sbrc r17, 7\n"
    "    com  r22\n"
    "    FZ_COMMAND_Q28 0\n"
    "    FZ_COMMAND_Q15 1\n"
    "    movw r18, r24\n"
    "    std  Y+10, r24\n"
    "    std  Y+11, r25\n"
    "    bst  r12, 4\n"
    "    FZ_PULSE 0\n"
    "    std  Y+4, r24\n"
    "    std  Y+5, r25\n"
    ".endm\n");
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

    if (cfg == 0 || s == 0 || in == 0 || out == 0) {
        return FZ_ERR_NULL;
    }
    gap = s->blind_steps; /* periods without a usable measurement before this one */
    mode = fz_supervise_q15(cfg, s, in);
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
        tn2 = fz_fpd_q15_step2(&cfg->orientation, &s->orientation, e_psi, go);
    } else if (mode == (uint8_t)FZ_MODE_CRUISE) {
        if (in->lvs_valid) { /* a wall seen beyond detect_range: record its errors */
            s->distance.prev_e = fz_sub_sat(in->d_hat, s->d_ref);
            s->distance.has_prev = FZ_SEEN_FAR;
            s->orientation.prev_e = fz_sub_sat(s->psi_ref, in->psi_hat);
            s->wall_heading = fz_sub_sat(in->heading, fz_sub_sat(9000L, in->psi_hat));
            s->wall_heading_ok = in->imu_valid;
            s->orientation.has_prev = 1u;
        } else {
            fz_fpd_q15_reset(&s->distance);
            fz_fpd_q15_reset(&s->orientation);
        }
        tn1 = s->cruise_thrust;
    } else if (s->distance.has_prev == FZ_SEEN_NEAR && s->blind_steps <= cfg->hold_steps) {
        /* FZ_MODE_HOLD near the wall, first hold_steps periods: the distance table at (e_last, de = 0),
         * reverse only */
        tn1 = fz_fpd_q15_step1(&cfg->distance, &s->distance, s->distance.prev_e, 0);
        if (tn1 > 0) {
            tn1 = 0;
        }
    }
    /* FZ_MODE_HOLD after hold_steps: T_N1 = 0; the FPDs keep their last error */
    if ((mode == (uint8_t)FZ_MODE_CRUISE || s->distance.has_prev == FZ_SEEN_FAR) && in->imu_valid) {
        /* heading hold in CRUISE and in HOLD after a far sighting: the orientation FPD on the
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
        s->heading.has_prev = 0u; /* AVOID, near HOLD or no IMU: captured again afterwards */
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
/*
 * AVR: the step itself by hand (the C above, the same results). All callee-saved registers are
 * saved here once, and the stages (FPD steps, lookups, PWM stage) are expanded in place. cfg is kept
 * in r11:r10, s in r9:r8 and in Y (restored after each FPD step), in in r13:r12, out in r15:r14;
 * the controller outputs go to out at once (after their output scale, done here) and are read
 * back for the PWM stage, the mode goes to s->mode and out->mode. d_hat is kept from the
 * supervisor for e_d. The gap (blind_steps before this step, at most hold_steps) goes to the
 * distance and orientation FPD steps in r7:r6 (0 for depth), which map de with its rate map. The PWM
 * stage gets Y = out and Z = cfg->pwm.
 */
#define FZ_STR_(x) #x
#define FZ_STR(x) FZ_STR_(x)
typedef char fz_step_q15_layout_check[(offsetof(fz_vehicle_q15_t, orientation) == 33
                                       && offsetof(fz_vehicle_q15_t, depth) == 66 && offsetof(fz_vehicle_q15_t, pwm) == 99
                                       && offsetof(fz_vehicle_q15_t, detect_range) == 171
                                       && offsetof(fz_vehicle_q15_t, hold_steps) == 185
                                       && offsetof(fz_vehicle_q15_t, vertical_trim) == 187
                                       && offsetof(fz_vehicle_q15_t, gap_de) == 189
                                       && sizeof(fz_q15_gap_scale_t) == 13
                                       && offsetof(fz_q15_gap_scale_t, shift) == 12
                                       && offsetof(fz_state_q15_t, orientation) == 5 && offsetof(fz_state_q15_t, depth) == 10
                                       && offsetof(fz_state_q15_t, d_ref) == 15 && offsetof(fz_state_q15_t, psi_ref) == 19
                                       && offsetof(fz_state_q15_t, cruise_thrust) == 23
                                       && offsetof(fz_state_q15_t, blind_steps) == 25 && offsetof(fz_state_q15_t, mode) == 27
                                       && offsetof(fz_input_q15_t, psi_hat) == 4 && offsetof(fz_input_q15_t, depth) == 8
                                       && offsetof(fz_input_q15_t, depth_ref) == 12
                                       && offsetof(fz_input_q15_t, lvs_valid) == 16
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
__asm__(
    /* a -= b saturated to int32 (a in upper registers) */
    ".macro FZ_SUB_SAT a0, a1, a2, a3, b0, b1, b2, b3\n"
    "    sub  \\a0, \\b0\n"
    "    sbc  \\a1, \\b1\n"
    "    sbc  \\a2, \\b2\n"
    "    sbc  \\a3, \\b3\n"
    "    brvc 1f\n"
    "    lsl  \\a3\n"
    "    sbc  \\a0, \\a0\n"
    "    mov  \\a1, \\a0\n"
    "    mov  \\a2, \\a0\n"
    "    mov  \\a3, \\a0\n"
    "    subi \\a3, 0x80\n"
    "1:\n"
    ".endm\n"
    /* e_psi = psi_ref - psi_hat into e0..e3 (Z, r24..r27 clobbered) */
    ".macro FZ_E_PSI e0, e1, e2, e3\n"
    "    movw r30, r12\n"
    "    ldd  r24, Z+4\n"
    "    ldd  r25, Z+5\n"
    "    ldd  r26, Z+6\n"
    "    ldd  r27, Z+7\n"
    "    ldd  \\e0, Y+19\n"
    "    ldd  \\e1, Y+20\n"
    "    ldd  \\e2, Y+21\n"
    "    ldd  \\e3, Y+22\n"
    "    FZ_SUB_SAT \\e0, \\e1, \\e2, \\e3, r24, r25, r26, r27\n"
    ".endm\n"
    /* the hysteresis of one output: out (Z = r15:r14) + o, s (Y) + d the passing sign; r18..r20,
     * r24..r27 clobbered */
    ".macro FZ_HYST o, d, on, off\n"
    "    movw r30, r14\n"
    "    ldd  r24, Z+\\o\n"
    "    ldd  r25, Z+\\o+1\n"
    "    ldd  r26, Y+\\d\n"
    "    movw r18, r24\n"             /* a = |v|, unsigned (32768 for -32768) */
    "    sbrs r25, 7\n"
    "    rjmp 1f\n"
    "    com  r19\n"
    "    neg  r18\n"
    "    sbci r19, 0xFF\n"
    "1:  clr  r27\n"                 /* sg */
    "    cp   r24, r1\n"
    "    cpc  r25, r1\n"
    "    breq 2f\n"
    "    ldi  r27, 1\n"
    "    sbrc r25, 7\n"
    "    ldi  r27, 0xFF\n"
    "2:  cpi  r18, lo8(\\on)\n"      /* a >= on: passes */
    "    ldi  r20, hi8(\\on)\n"
    "    cpc  r19, r20\n"
    "    brsh 4f\n"
    "    tst  r27\n"                 /* same nonzero sign and a >= off: passes */
    "    breq 3f\n"
    "    cp   r27, r26\n"
    "    brne 3f\n"
    "    cpi  r18, lo8(\\off)\n"
    "    ldi  r20, hi8(\\off)\n"
    "    cpc  r19, r20\n"
    "    brsh 4f\n"
    "3:  std  Z+\\o, r1\n"            /* else 0, no sign */
    "    std  Z+\\o+1, r1\n"
    "    std  Y+\\d, r1\n"
    "    rjmp 5f\n"
    "4:  std  Y+\\d, r27\n"
    "5:\n"
    ".endm\n"
    ".section .text.fz_step_q15,\"ax\",@progbits\n"
    ".global fz_step_q15\n"
    ".type fz_step_q15, @function\n"
    "fz_step_q15:\n"
    "    sbiw r24, 0\n"              /* NULL checks */
    "    breq 90f\n"
    "    cp   r22, r1\n"
    "    cpc  r23, r1\n"
    "    breq 90f\n"
    "    cp   r20, r1\n"
    "    cpc  r21, r1\n"
    "    breq 90f\n"
    "    cp   r18, r1\n"
    "    cpc  r19, r1\n"
    "    brne 91f\n"
    "90: ldi  r24, 0xFF\n"           /* FZ_ERR_NULL */
    "    ldi  r25, 0xFF\n"
    "    ret\n"
    "23: rjmp 20f\n"                /* in reach of the branches below */
    "33: rjmp 30f\n"
    "91: push r2\n"
    "    push r3\n"
    "    push r4\n"
    "    push r5\n"
    "    push r6\n"
    "    push r7\n"
    "    push r8\n"
    "    push r9\n"
    "    push r10\n"
    "    push r11\n"
    "    push r12\n"
    "    push r13\n"
    "    push r14\n"
    "    push r15\n"
    "    push r16\n"
    "    push r17\n"
    "    push r28\n"
    "    push r29\n"
    "    movw r10, r24\n"            /* cfg */
    "    movw r28, r22\n"            /* s */
    "    movw r8, r22\n"
    "    movw r12, r20\n"            /* in */
    "    movw r14, r18\n"            /* out */
    "    movw r30, r20\n"
    "    ldd  r24, Z+16\n"           /* lvs_valid */
    "    tst  r24\n"
    "    breq 23b\n"
    "    ldd  r26, Y+25\n"           /* gap = blind_steps, then 0 */
    "    ldd  r27, Y+26\n"
    "    std  Y+25, r1\n"
    "    std  Y+26, r1\n"
    "    ld   r18, Z\n"              /* d_hat (kept for e_d) <= detect_range: AVOID, else CRUISE */
    "    ldd  r19, Z+1\n"
    "    ldd  r20, Z+2\n"
    "    ldd  r21, Z+3\n"
    "    movw r30, r10\n"
    "    subi r30, lo8(-171)\n"
    "    sbci r31, hi8(-171)\n"
    "    ld   r22, Z\n"
    "    ldd  r23, Z+1\n"
    "    ldd  r24, Z+2\n"
    "    ldd  r25, Z+3\n"
    "    cp   r22, r18\n"
    "    cpc  r23, r19\n"
    "    cpc  r24, r20\n"
    "    cpc  r25, r21\n"
    "    brlt 33b\n"
    "    ldi  r24, 1\n"              /* AVOID */
    "    std  Y+27, r24\n"
    "    std  Y+32, r1\n"             /* heading.has_prev = 0 (captured again in CRUISE) */
    "    cp   r26, r1\n"             /* gap, for the distance and orientation FPD steps: */
    "    cpc  r27, r1\n"             /* at most hold_steps (a longer gap: over hold_steps + 1) */
    "    breq 59f\n"
    "    movw r30, r10\n"
    "    subi r30, lo8(-185)\n"
    "    sbci r31, hi8(-185)\n"
    "    ld   r24, Z\n"
    "    ldd  r25, Z+1\n"
    "    cp   r24, r26\n"
    "    cpc  r25, r27\n"
    "    brsh 59f\n"
    "    movw r26, r24\n"
    "59: movw r6, r26\n"
    "    ldd  r24, Y+15\n"           /* e_d = d_hat - d_ref */
    "    ldd  r25, Y+16\n"
    "    ldd  r26, Y+17\n"
    "    ldd  r27, Y+18\n"
    "    FZ_SUB_SAT r18, r19, r20, r21, r24, r25, r26, r27\n"
    "44: movw r24, r10\n"            /* &cfg->distance, &s->distance (HOLD joins here) */
    "    movw r22, r28\n"
    "    FZ_FPD1 189\n"              /* gap_de[0] at cfg + 189 */
    "    movw r28, r8\n"
    "    movw r30, r10\n"
    "    ldd  r18, Z+25\n"           /* k_tau[0] */
    "    ldd  r19, Z+26\n"
    "    FZ_OUT_SCALE\n"
    "    movw r30, r14\n"
    "    ldd  r18, Y+27\n"           /* HOLD: reverse only, no orientation step */
    "    cpi  r18, 2\n"
    "    brne 46f\n"
    "    rjmp 45f\n"
    "46: std  Z+12, r24\n"           /* t_n1 */
    "    std  Z+13, r25\n"
    "    FZ_E_PSI r18, r19, r20, r21\n"
    "    ldi  r22, 5\n"              /* &s->orientation */
    "48: movw r24, r10\n"            /* &cfg->orientation, s + r22 (CRUISE's heading hold joins */
    "    adiw r24, 33\n"             /* here with e_h, s->heading and no gap) */
    "    add  r22, r28\n"
    "    mov  r23, r29\n"
    "    adc  r23, r1\n"
    "    FZ_FPD2 191\n"              /* gap_de[1] at cfg + 191 */
    "    movw r28, r8\n"
    "    movw r30, r10\n"           /* the output scales: LM (r25:r24) */
    "    ldd  r18, Z+60\n"           /* orientation.k_tau[1] */
    "    ldd  r19, Z+61\n"
    "    FZ_OUT_SCALE\n"
    "    movw r30, r14\n"
    "    std  Z+16, r24\n"           /* t_n2_lm */
    "    std  Z+17, r25\n"
    "    movw r24, r4\n"             /* RM */
    "    movw r30, r10\n"
    "    ldd  r18, Z+58\n"           /* orientation.k_tau[0] */
    "    ldd  r19, Z+59\n"
    "    FZ_OUT_SCALE\n"
    "    movw r30, r14\n"
    "    std  Z+14, r24\n"           /* t_n2_rm */
    "    std  Z+15, r25\n"
    "    rjmp 50f\n"
    "45: sbrc r25, 7\n"             /* HOLD: T_N1 kept when negative, else 0 */
    "    rjmp 47f\n"
    "    clr  r24\n"
    "    clr  r25\n"
    "47: std  Z+12, r24\n"
    "    std  Z+13, r25\n"
    "    std  Y+32, r1\n"             /* near HOLD: no heading hold (heading.has_prev = 0) */
    "    rjmp 32f\n"
    "30: ldd  r24, Y+15\n"           /* CRUISE with a usable frame: e_d and e_psi recorded */
    "    ldd  r25, Y+16\n"           /* as the FPDs' previous errors (has_prev = 1) */
    "    ldd  r26, Y+17\n"
    "    ldd  r27, Y+18\n"
    "    FZ_SUB_SAT r18, r19, r20, r21, r24, r25, r26, r27\n"
    "    std  Y+0, r18\n"
    "    std  Y+1, r19\n"
    "    std  Y+2, r20\n"
    "    std  Y+3, r21\n"
    "    FZ_E_PSI r18, r19, r20, r21\n"
    "    std  Y+5, r18\n"
    "    std  Y+6, r19\n"
    "    std  Y+7, r20\n"
    "    std  Y+8, r21\n"
    "    ldi  r24, 1\n"
    "    std  Y+9, r24\n"
    "    ldi  r24, 2\n"              /* distance has_prev = FZ_SEEN_FAR */
    "    std  Y+4, r24\n"
    "    std  Y+27, r1\n"
    "    movw r30, r12\n"            /* wall_heading = heading - (9000 - psi_hat), saturated */
    "    ldi  r18, lo8(9000)\n"
    "    ldi  r19, hi8(9000)\n"
    "    clr  r20\n"
    "    clr  r21\n"
    "    ldd  r24, Z+4\n"
    "    ldd  r25, Z+5\n"
    "    ldd  r26, Z+6\n"
    "    ldd  r27, Z+7\n"
    "    FZ_SUB_SAT r18, r19, r20, r21, r24, r25, r26, r27\n"
    "    ldd  r22, Z+19\n"
    "    ldd  r23, Z+20\n"
    "    ldd  r24, Z+21\n"
    "    ldd  r25, Z+22\n"
    "    FZ_SUB_SAT r22, r23, r24, r25, r18, r19, r20, r21\n"
    "    std  Y+39, r22\n"
    "    std  Y+40, r23\n"
    "    std  Y+41, r24\n"
    "    std  Y+42, r25\n"
    "    ldd  r24, Z+18\n"           /* wall_heading_ok = imu_valid */
    "    std  Y+43, r24\n"
    "    rjmp 37f\n"
    "20: ldd  r24, Y+4\n"            /* no measurement: distance has_prev 1 (near wall): HOLD */
    "    ldd  r18, Y+25\n"           /* as long as the frames stay lost; 2 (far wall): the same */
    "    ldd  r19, Y+26\n"           /* until the heading turns away from it; 0: CRUISE */
    "    movw r30, r10\n"
    "    subi r30, lo8(-185)\n"
    "    sbci r31, hi8(-185)\n"
    "    ld   r22, Z\n"              /* hold_steps */
    "    ldd  r23, Z+1\n"
    "    cpi  r24, 1\n"
    "    brne 86f\n"
    "    rjmp 24f\n"                 /* beyond the reach of a branch */
    "86: cpi  r24, 2\n"
    "    breq 87f\n"
    "    rjmp 31f\n"
    "87: ldd  r25, Y+43\n"           /* far wall: forgotten once the heading is turned 90 deg */
    "    tst  r25\n"                 /* away from the one that faces it (both IMU valid) */
    "    breq 24f\n"
    "    movw r30, r12\n"
    "    ldd  r25, Z+18\n"
    "    tst  r25\n"
    "    breq 24f\n"
    "    ldd  r20, Z+19\n"           /* off = heading - wall_heading, saturated */
    "    ldd  r21, Z+20\n"
    "    ldd  r22, Z+21\n"
    "    ldd  r23, Z+22\n"
    "    ldd  r24, Y+39\n"
    "    ldd  r25, Y+40\n"
    "    ldd  r26, Y+41\n"
    "    ldd  r27, Y+42\n"
    "    FZ_SUB_SAT r20, r21, r22, r23, r24, r25, r26, r27\n"
    "    ldi  r24, lo8(18000)\n"     /* 18000 < off: off -= 36000 */
    "    ldi  r25, hi8(18000)\n"
    "    cp   r24, r20\n"
    "    cpc  r25, r21\n"
    "    cpc  r1, r22\n"
    "    cpc  r1, r23\n"
    "    brge 84f\n"
    "    subi r20, lo8(36000)\n"
    "    sbci r21, hi8(36000)\n"
    "    sbci r22, hlo8(36000)\n"
    "    sbci r23, hhi8(36000)\n"
    "    rjmp 85f\n"
    "84: ldi  r24, lo8(-18000)\n"    /* off < -18000: off += 36000 */
    "    ldi  r25, hi8(-18000)\n"
    "    ldi  r26, 0xFF\n"
    "    cp   r20, r24\n"
    "    cpc  r21, r25\n"
    "    cpc  r22, r26\n"
    "    cpc  r23, r26\n"
    "    brge 85f\n"
    "    subi r20, lo8(-36000)\n"
    "    sbci r21, hi8(-36000)\n"
    "    sbci r22, hlo8(-36000)\n"
    "    sbci r23, hhi8(-36000)\n"
    "85: ldi  r24, lo8(9000)\n"      /* off >= 9000: forget it, CRUISE */
    "    ldi  r25, hi8(9000)\n"
    "    cp   r20, r24\n"
    "    cpc  r21, r25\n"
    "    cpc  r22, r1\n"
    "    cpc  r23, r1\n"
    "    brge 31f\n"
    "    ldi  r24, lo8(-9000)\n"     /* off <= -9000: likewise */
    "    ldi  r25, hi8(-9000)\n"
    "    ldi  r26, 0xFF\n"
    "    cp   r24, r20\n"
    "    cpc  r25, r21\n"
    "    cpc  r26, r22\n"
    "    cpc  r26, r23\n"
    "    brge 31f\n"
    "    ldi  r24, 2\n"
    "24: subi r18, 0xFF\n"           /* blind_steps + 1, saturated at 0xFFFF */
    "    sbci r19, 0xFF\n"
    "    brne 21f\n"
    "    ldi  r18, 0xFF\n"
    "    ldi  r19, 0xFF\n"
    "21: std  Y+25, r18\n"
    "    std  Y+26, r19\n"
    "    ldi  r25, 2\n"              /* HOLD: the FPDs keep their state */
    "    std  Y+27, r25\n"
    "    cpi  r24, 1\n"              /* near, blind_steps <= hold_steps: the distance FPD at */
    "    brne 22f\n"                 /* e = e_last (de = 0, no gap), reverse only */
    "    cp   r22, r18\n"
    "    cpc  r23, r19\n"
    "    brlo 22f\n"
    "    ld   r18, Y\n"
    "    ldd  r19, Y+1\n"
    "    ldd  r20, Y+2\n"
    "    ldd  r21, Y+3\n"
    "    clr  r6\n"
    "    clr  r7\n"
    "    rjmp 44b\n"
    "22: movw r30, r14\n"            /* later: T_N1 = 0 */
    "    std  Z+12, r1\n"
    "    std  Z+13, r1\n"
    "    ldd  r24, Y+4\n"            /* HOLD after a far sighting: the heading hold */
    "    cpi  r24, 2\n"
    "    breq 49f\n"
    "    std  Y+32, r1\n"             /* near: none (heading.has_prev = 0) */
    "    rjmp 32f\n"
    "31: std  Y+27, r1\n"            /* CRUISE, nothing seen: FPDs reset, cruise thrust */
    "    std  Y+0, r1\n"
    "    std  Y+1, r1\n"
    "    std  Y+2, r1\n"
    "    std  Y+3, r1\n"
    "    std  Y+4, r1\n"
    "    std  Y+5, r1\n"
    "    std  Y+6, r1\n"
    "    std  Y+7, r1\n"
    "    std  Y+8, r1\n"
    "    std  Y+9, r1\n"
    "37: ldd  r24, Y+23\n"
    "    ldd  r25, Y+24\n"
    "    movw r30, r14\n"
    "    std  Z+12, r24\n"
    "    std  Z+13, r25\n"
    "49: movw r30, r12\n"            /* CRUISE, HOLD: the heading hold while imu_valid */
    "    ldd  r24, Z+18\n"
    "    tst  r24\n"
    "    brne 38f\n"
    "    std  Y+32, r1\n"             /* no IMU: heading.has_prev = 0, T_N2 = 0 */
    "    movw r30, r14\n"
    "    rjmp 32f\n"
    "38: ldd  r18, Z+19\n"           /* heading */
    "    ldd  r19, Z+20\n"
    "    ldd  r20, Z+21\n"
    "    ldd  r21, Z+22\n"
    "    ldd  r24, Y+32\n"           /* first step of the hold: heading_hold = heading */
    "    tst  r24\n"
    "    brne 39f\n"
    "    std  Y+33, r18\n"
    "    std  Y+34, r19\n"
    "    std  Y+35, r20\n"
    "    std  Y+36, r21\n"
    "39: ldd  r24, Y+33\n"           /* e_h = heading - heading_hold, saturated */
    "    ldd  r25, Y+34\n"
    "    ldd  r26, Y+35\n"
    "    ldd  r27, Y+36\n"
    "    FZ_SUB_SAT r18, r19, r20, r21, r24, r25, r26, r27\n"
    "    ldi  r24, lo8(18000)\n"     /* 18000 < e_h: e_h -= 36000 */
    "    ldi  r25, hi8(18000)\n"
    "    cp   r24, r18\n"
    "    cpc  r25, r19\n"
    "    cpc  r1, r20\n"
    "    cpc  r1, r21\n"
    "    brge 34f\n"
    "    subi r18, lo8(36000)\n"
    "    sbci r19, hi8(36000)\n"
    "    sbci r20, hlo8(36000)\n"
    "    sbci r21, hhi8(36000)\n"
    "    rjmp 35f\n"
    "34: ldi  r24, lo8(-18000)\n"    /* e_h < -18000: e_h += 36000 */
    "    ldi  r25, hi8(-18000)\n"
    "    ldi  r26, 0xFF\n"
    "    cp   r18, r24\n"
    "    cpc  r19, r25\n"
    "    cpc  r20, r26\n"
    "    cpc  r21, r26\n"
    "    brge 35f\n"
    "    subi r18, lo8(-36000)\n"
    "    sbci r19, hi8(-36000)\n"
    "    sbci r20, hlo8(-36000)\n"
    "    sbci r21, hhi8(-36000)\n"
    "35: lsl  r18\n"                 /* e_h *= 2, saturated */
    "    rol  r19\n"
    "    rol  r20\n"
    "    rol  r21\n"
    "    brvc 36f\n"
    "    lsl  r21\n"                 /* wrapped to the other sign: negative means above INT32_MAX */
    "    sbc  r18, r18\n"
    "    mov  r19, r18\n"
    "    mov  r20, r18\n"
    "    mov  r21, r18\n"
    "    subi r21, 0x80\n"
    "36: clr  r6\n"                 /* no gap */
    "    clr  r7\n"
    "    ldi  r22, 28\n"             /* &s->heading */
    "    rjmp 48b\n"
    "32: std  Z+14, r1\n"
    "    std  Z+15, r1\n"
    "    std  Z+16, r1\n"
    "    std  Z+17, r1\n"
    "50: FZ_HYST 12, 37, " FZ_STR(FZ_HYST_N1_ON_Q15) ", " FZ_STR(FZ_HYST_N1_OFF_Q15) "\n"
    "    FZ_HYST 14, 38, " FZ_STR(FZ_HYST_N2_ON_Q15) ", " FZ_STR(FZ_HYST_N2_OFF_Q15) "\n"
    "    ldd  r27, Y+38\n"           /* T_N2,RM in the band (no passing sign): LM too */
    "    tst  r27\n"
    "    brne 58f\n"
    "    std  Z+16, r1\n"
    "    std  Z+17, r1\n"
    "58: movw r30, r12\n"            /* depth */
    "    ldd  r24, Z+17\n"           /* depth_valid */
    "    tst  r24\n"
    "    brne 51f\n"
    "    rjmp 55f\n"
    "51:\n"
    "    ldd  r18, Z+12\n"           /* depth_ref - depth */
    "    ldd  r19, Z+13\n"
    "    ldd  r20, Z+14\n"
    "    ldd  r21, Z+15\n"
    "    ldd  r24, Z+8\n"
    "    ldd  r25, Z+9\n"
    "    ldd  r26, Z+10\n"
    "    ldd  r27, Z+11\n"
    "    FZ_SUB_SAT r18, r19, r20, r21, r24, r25, r26, r27\n"
    "    clr  r6\n"                 /* no gap for depth */
    "    clr  r7\n"
    "    movw r24, r10\n"            /* &cfg->depth, &s->depth */
    "    subi r24, lo8(-66)\n"
    "    sbci r25, hi8(-66)\n"
    "    movw r22, r28\n"
    "    subi r22, 0xF6\n"
    "    sbci r23, 0xFF\n"
    "    FZ_FPD1\n"
    "    movw r28, r8\n"
    "    movw r30, r10\n"
    "    subi r30, lo8(-91)\n"       /* cfg->depth.k_tau[0] */
    "    sbci r31, hi8(-91)\n"
    "    ld   r18, Z\n"
    "    ldd  r19, Z+1\n"
    "    FZ_OUT_SCALE\n"
    "    movw r30, r10\n"            /* T_z += cfg->vertical_trim, saturated to int16 */
    "    subi r30, lo8(-187)\n"
    "    sbci r31, hi8(-187)\n"
    "    ld   r18, Z\n"
    "    ldd  r19, Z+1\n"
    "    add  r24, r18\n"
    "    adc  r25, r19\n"
    "    brvc 57f\n"
    "    ldi  r24, 0xFF\n"           /* overflow: the trim's sign says which end */
    "    ldi  r25, 0x7F\n"
    "    sbrc r19, 7\n"
    "    adiw r24, 1\n"
    "57: movw r26, r24\n"
    "    rjmp 56f\n"
    "55: std  Y+10, r1\n"            /* no depth: T_z = 0, FPD reset */
    "    std  Y+11, r1\n"
    "    std  Y+12, r1\n"
    "    std  Y+13, r1\n"
    "    std  Y+14, r1\n"
    "    clr  r26\n"
    "    clr  r27\n"
    "56: movw r30, r14\n"            /* PWM stage: cfg->pwm, tn1, rm, lm, tz (r17:r16), out */
    "    ldd  r22, Z+12\n"
    "    ldd  r23, Z+13\n"
    "    ldd  r20, Z+14\n"
    "    ldd  r21, Z+15\n"
    "    ldd  r18, Z+16\n"
    "    ldd  r19, Z+17\n"
    "    movw r16, r26\n"
    "    ldd  r26, Y+27\n"           /* out->mode = s->mode */
    "    std  Z+20, r26\n"
    "    std  Z+18, r16\n"           /* t_z */
    "    std  Z+19, r17\n"
    "    movw r28, r14\n"            /* Y = out, Z = cfg->pwm for the PWM stage */
    "    movw r30, r10\n"
    "    subi r30, lo8(-99)\n"
    "    sbci r31, hi8(-99)\n"
    "    FZ_PWM_STAGE\n"
    "    clr  r24\n"                 /* FZ_OK */
    "    clr  r25\n"
    "    pop  r29\n"
    "    pop  r28\n"
    "    pop  r17\n"
    "    pop  r16\n"
    "    pop  r15\n"
    "    pop  r14\n"
    "    pop  r13\n"
    "    pop  r12\n"
    "    pop  r11\n"
    "    pop  r10\n"
    "    pop  r9\n"
    "    pop  r8\n"
    "    pop  r7\n"
    "    pop  r6\n"
    "    pop  r5\n"
    "    pop  r4\n"
    "    pop  r3\n"
    "    pop  r2\n"
    "    ret\n"
    ".size fz_step_q15, .-fz_step_q15\n"
    ".text\n");
#endif
