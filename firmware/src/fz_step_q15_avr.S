/*
 * fz_step_q15() and fz_q15_scale() by hand for AVR cores with MUL (the portable C is in
 * fz_step_q15.c, which this file replaces on such cores; fz_step_q15.h describes the numbers,
 * fuzzygen.targets.fixed mirrors them). Same arithmetic, same bits. The routines and macros, one
 * per concern, each with its register contract and cycle count (counted from the code):
 *
 *   FZ_SCALE, fz_q15_scale   the input scale of one table axis (clamp, pre, mul, add, saturate)
 *   FZ_AXES                  the table inputs of one FPD step (e, the saturated rate de, its gap map)
 *   FZ_OUT_SCALE             the output scale floor(v k / 2^14)
 *   FZ_FPD1, FZ_FPD2         one FPD step up to the output scale (the lookups of fz_avr_lookup.h)
 *   FZ_RATIO                 n / d in Q15 by the reciprocal table fz_recip_q15 (fz_step_q15.c)
 *   FZ_COMMAND_Q28, FZ_COMMAND_Q15, FZ_PULSE, FZ_PWM_STAGE    the mixer and the ESC pulses
 *   FZ_SUB_SAT, FZ_E_PSI, FZ_HYST                            saturated errors, hysteresis
 *   fz_step_q15              the supervisor and the step, with the stages expanded in place
 *
 * The struct offsets used below are checked with offsetof in fz_step_q15.c (the typedefs
 * fz_*_layout_check), and the hysteresis thresholds come from fz_step_q15.h.
 */
#if defined(__AVR__) && defined(__AVR_HAVE_MUL__) && !defined(FZ_NO_ASM)

#include "fz_avr_lookup.h"
#include "fz_step_q15.h"

/* FZ_Q15_AVR_INC (a -D flag, or the Arduino library's fz_options.h): the generated include
 * <name>_q15_avr.inc of the one configuration the step is specialised to (fuzzygen.fixed): its
 * input scales (FZ_SCALEI) and output scales (FZ_OUT_SCALEI) become immediate operands instead
 * of loads from cfg. fz_step_q15 then refuses any other cfg (FZ_ERR_CONFIG, outputs not written);
 * the generated <name>_q15.c checks at compile time that its values are the include's. */
#if defined(FZ_Q15_AVR_INC)
#include FZ_Q15_AVR_INC
#endif

/* FZ_MARK n: under FZT_PROFILE (the golden-vector firmware of benchmarks/avr_step_profile.py
 * only) Timer1 into fzt_prof[n], 12 cycles, no register or flag changed; else nothing */
.macro FZ_MARK n
#if defined(FZT_PROFILE)
    push r16
    lds  r16, 0x84             /* TCNT1L (latches TCNT1H) */
    sts  fzt_prof+2*\n, r16
    lds  r16, 0x85
    sts  fzt_prof+2*\n+1, r16
    pop  r16
#endif
.endm


/*
 * FZ_SCALE off, base: fz_q15_scale() (about half the cycles of the compiled C). base + off (base
 * Z unless given) points at the fz_q15_scale_t (RAM), v in r21:r18 -> q in r25:r24; r18..r26, r0
 * clobbered, r1 cleared, base and r27 kept. Outside [lo, hi] (by the sign of v when v is outside
 * int16, else comparing 16-bit words) q is -32768 below lo and 32767 above hi at once: what the
 * C's clamp and arithmetic give there, lo and hi being where q saturates (fz_q15_scale_t;
 * fuzzygen.fixed.derive_scale searches them so, tests/test_targets_fixed.py checks it). Within,
 * w * pre keeps the low 16 bits (exact by construction), add + w * mul accumulates in r25:r22
 * from four 8 x 8 products, and the 16-bit w + hi16(...) saturates on signed overflow. Cycles
 * (counted): 74 for v within [lo, hi] (the range checks 22, w * pre 13, the constants 12, the
 * products 23, the sum 4; 77-78 when the sum saturates), 12-24 outside.
 * fz_q15_scale: the C ABI (s r25:r24, v r23:r20 -> r25:r24), 3 + FZ_SCALE + ret.
 *
 * FZ_AXES (the table inputs of one FPD step) uses it twice: it stores e and has_prev first and
 * keeps a copy of e for the second scale (after a dropout the rate's on Y = the gap's map).
 * FZ_FPD1 / FZ_FPD2 below are the C functions fz_fpd_q15_step1 / _step2 of fz_step_q15.c up to
 * the output scale, which the step does: the table inputs and the lookup (one for a mirrored
 * pair, the joint one for two independent outputs), expanded in the step with the lookup
 * macros of fz_avr_lookup.h (a uniform grid inline; a mesh, under FZ_Q15_MESH_ONLY, a call of
 * fz_mesh_lookup_q15_x, which saves no register). They clobber r2..r7, r16, r17, r28, r29
 * besides the call-clobbered registers.
 */

.macro FZ_SCALE off, base=Z
    mov  r26, r19              /* v within int16? */
    lsl  r26
    sbc  r26, r26
    cp   r20, r26
    cpc  r21, r26
    breq 3f
    tst  r21                   /* no: -32768 for v < 0, else 32767 */
    brmi .Lfz_scale_lo\@
    rjmp .Lfz_scale_hi\@
3:  ldd  r24, \base+\off       /* lo */
    ldd  r25, \base+\off+1
    cp   r18, r24
    cpc  r19, r25
    brlt .Lfz_scale_lo\@                    /* v < lo: -32768 */
    ldd  r24, \base+\off+2     /* hi */
    ldd  r25, \base+\off+3
    cp   r24, r18
    cpc  r25, r19
    brlt .Lfz_scale_hi\@                    /* hi < v: 32767 */
    movw r24, r18
    ldd  r20, \base+\off+4     /* w *= pre, low 16 bits */
    ldd  r21, \base+\off+5
    mul  r24, r20
    movw r18, r0
    mul  r24, r21
    add  r19, r0
    mul  r25, r20
    add  r19, r0
    ldd  r20, \base+\off+6     /* mul */
    ldd  r21, \base+\off+7
    ldd  r22, \base+\off+8     /* acc = add */
    ldd  r23, \base+\off+9
    ldd  r24, \base+\off+10
    ldd  r25, \base+\off+11
    clr  r26
    mul  r18, r20
    add  r22, r0
    adc  r23, r1
    adc  r24, r26
    adc  r25, r26
    mul  r18, r21
    add  r23, r0
    adc  r24, r1
    adc  r25, r26
    mulsu r19, r20
    sbc  r25, r26
    add  r23, r0
    adc  r24, r1
    adc  r25, r26
    mulsu r19, r21
    add  r24, r0
    adc  r25, r1
    clr  r1
    add  r24, r18              /* q = w + hi16(acc) */
    adc  r25, r19
    brvc 2f
    brmi .Lfz_scale_hi\@                    /* wrapped negative: the sum was above 32767 */
.Lfz_scale_lo\@:
    ldi  r24, 0x00
    ldi  r25, 0x80
    rjmp 2f
.Lfz_scale_hi\@:
    ldi  r24, 0xFF
    ldi  r25, 0x7F
2:
.endm
.section .text.fz_q15_scale,"ax",@progbits
.global fz_q15_scale
.type fz_q15_scale, @function
fz_q15_scale:
    movw r30, r24
    movw r18, r20
    movw r20, r22
    FZ_SCALE 0
    ret
.size fz_q15_scale, .-fz_q15_scale

/*
 * FZ_SCALEI s (under FZ_Q15_AVR_INC): FZ_SCALE of the scale whose fields are the assembler
 * symbols s_lo, s_hi, s_p (pre = 2^p), s_mul, s_add of the generated include: the same
 * arithmetic and registers as FZ_SCALE (v r21:r18 -> q r25:r24; r18..r26, r0 clobbered, r1
 * cleared), the clamps compared with immediates (a clamp at the int16 end not tested), w * pre
 * as p shifts, the constants by ldi. Cycles (counted): 74 - 20 + 2 max(p - 8, 0)... for the
 * shipped scales 47-52 with v within [lo, hi] (the range checks 14, w * pre 1-6, the constants
 * 6, the products 23, the sum 4), 12-24 outside.
 */
.macro FZ_SCALEI s
.if (1 << \s\()_p) != \s\()_pre
.error "FZ_SCALEI: pre is not 2^p"
.endif
    mov  r26, r19              /* v within int16? */
    lsl  r26
    sbc  r26, r26
    cp   r20, r26
    cpc  r21, r26
    breq 3f
    tst  r21                   /* no: -32768 for v < 0, else 32767 */
    brmi .Lfz_scalei_lo\@
    rjmp .Lfz_scalei_hi\@
3:
.if \s\()_lo > -32768
    cpi  r18, lo8(\s\()_lo)    /* v < lo: -32768 */
    ldi  r24, hi8(\s\()_lo)
    cpc  r19, r24
    brlt .Lfz_scalei_lo\@
.endif
.if \s\()_hi < 32767
    cpi  r18, lo8(\s\()_hi + 1) /* hi < v: 32767 */
    ldi  r24, hi8(\s\()_hi + 1)
    cpc  r19, r24
    brge .Lfz_scalei_hi\@
.endif
.if \s\()_p >= 8               /* w = v * 2^p, low 16 bits */
    mov  r19, r18
    clr  r18
.rept \s\()_p - 8
    lsl  r19
.endr
.else
.rept \s\()_p
    lsl  r18
    rol  r19
.endr
.endif
    ldi  r20, lo8(\s\()_mul)
    ldi  r21, hi8(\s\()_mul)
    ldi  r22, lo8(\s\()_add)   /* acc = add */
    ldi  r23, hi8(\s\()_add)
    ldi  r24, hlo8(\s\()_add)
    ldi  r25, hhi8(\s\()_add)
    clr  r26
    mul  r18, r20
    add  r22, r0
    adc  r23, r1
    adc  r24, r26
    adc  r25, r26
    mul  r18, r21
    add  r23, r0
    adc  r24, r1
    adc  r25, r26
    mulsu r19, r20
    sbc  r25, r26
    add  r23, r0
    adc  r24, r1
    adc  r25, r26
    mulsu r19, r21
    add  r24, r0
    adc  r25, r1
    clr  r1
    add  r24, r18              /* q = w + hi16(acc) */
    adc  r25, r19
    brvc 2f
    brmi .Lfz_scalei_hi\@
.Lfz_scalei_lo\@:
    ldi  r24, 0x00
    ldi  r25, 0x80
    rjmp 2f
.Lfz_scalei_hi\@:
    ldi  r24, 0xFF
    ldi  r25, 0x7F
2:
.endm
/* FZ_SCALE_AT off, s: FZ_SCALEI s under FZ_Q15_AVR_INC, else FZ_SCALE off (the fields at Z + off) */
.macro FZ_SCALE_AT off, s
#if defined(FZ_Q15_AVR_INC)
    FZ_SCALEI \s
#else
    FZ_SCALE \off
#endif
.endm
/* FZ_AXES gapoff: the table inputs of one FPD step: c in Z (kept), s in X, e r21:r18
 * (kept in r5:r2), r7:r6 (kept) 0 or, after n lost periods, 0x8000 | 13 (n - 1): then de goes
 * through the map gap_de[k][n - 1], k's pointer at cfg + gapoff with cfg the step's r11:r10;
 * gapoff -1: no map, r7:r6 not read, the depth FPD) -> qx r23:r22, qy r25:r24; r2..r5, r16, r17,
 * r28, r29 are clobbered besides the call-clobbered registers. Cycles (counted): 39 + two
 * FZ_SCALE (187 with both inputs within their clamps) with a previous e and no gap, 36 + two
 * FZ_SCALE for gapoff -1 (+ 9 when de saturates); after a dropout with a rate map + 20, + 7 per shift of it (the
 * shipped maps shift by 0 or 1); without a previous e (de = 0) 35 + two FZ_SCALE */
.macro FZ_AXES gapoff, k
    movw r2, r18               /* e, kept for qx */
    movw r4, r20
    ld   r22, X+               /* prev_e */
    ld   r23, X+
    ld   r24, X+
    ld   r25, X+
    ld   r0, X                 /* has_prev */
    ldi  r16, 1
    st   X, r16                /* has_prev = 1 */
    st   -X, r21               /* prev_e = e */
    st   -X, r20
    st   -X, r19
    st   -X, r18
    tst  r0
    brne 60f
.if \gapoff >= 0
    rjmp 64f
.else
    clr  r18                   /* no previous e: de = 0 */
    clr  r19
    movw r20, r18
    rjmp 5f
.endif
67: lsl  r21                   /* de overflowed int32: saturated (out of the common path) */
    sbc  r18, r18
    mov  r19, r18
    mov  r20, r18
    mov  r21, r18
    subi r21, 0x80
    rjmp 6f
60: sub  r18, r22              /* de = e - prev_e, saturated */
    sbc  r19, r23
    sbc  r20, r24
    sbc  r21, r25
    brvs 67b
6:
.if \gapoff >= 0
    sbrs r7, 7                 /* after a dropout (r7:r6 = 0x8000 | 13 (n - 1) for n lost */
    rjmp 5f                    /* periods, at most hold_steps): the gap's map, gap_de[k][n - 1] */
61: movw r28, r10              /* cfg (the step's r11:r10) */
    subi r28, lo8(-(\gapoff))
    sbci r29, hi8(-(\gapoff))
    ld   r16, Y
    ldd  r17, Y+1
    movw r28, r16
    or   r16, r17              /* NULL: the rate of the last period */
    brne 66f
    rjmp 5f
66: add  r28, r6               /* Y += 13 (n - 1) */
    adc  r29, r7
    subi r29, 0x80
    ldd  r16, Y+12             /* d >>= shift (arithmetic) */
    andi r16, 31
    breq 63f
62: asr  r21
    ror  r20
    ror  r19
    ror  r18
    dec  r16
    brne 62b
63: FZ_SCALE 0, Y              /* qy */
    rjmp 65f
64: clr  r18                   /* no previous e: de = 0 */
    clr  r19
    movw r20, r18
.endif
5:  FZ_SCALE_AT 12, \k\()_de     /* qy */
65: movw r16, r24
    movw r18, r2               /* e */
    movw r20, r4
    FZ_SCALE_AT 0, \k\()_e       /* qx */
    movw r22, r24
    movw r24, r16
.endm
/* FZ_OUT_SCALE: floor(v * k / 2^14): v r25:r24, k r19:r18 -> r25:r24 (v for k = 2^14, v >> 1 for
 * k = 2^13, else the high word of v * 4k, from two products when the low byte of 4k is 0);
 * r18..r23, r30, r31, r0 clobbered, r1 cleared. Cycles (counted): 6 for k = 2^13 or 2^14, 27
 * with two products, 35 with four */
.macro FZ_OUT_SCALE
    cpi  r19, 0x20
    cpc  r18, r1
    breq 40f
    cpi  r19, 0x40
    brsh 41f
    movw r22, r24
    lsl  r18
    rol  r19
    lsl  r18
    rol  r19
    clr  r21
    tst  r18
    breq 42f
    mulsu r23, r19
    movw r30, r0
    mul  r22, r18
    mov  r20, r1
    mulsu r23, r18
    sbc  r31, r21
    add  r20, r0
    adc  r30, r1
    adc  r31, r21
    mul  r22, r19
    add  r20, r0
    adc  r30, r1
    adc  r31, r21
    clr  r1
    movw r24, r30
    rjmp 41f
42: mul  r22, r19              /* (v * kh) >> 8 = v_hi * kh + ((v_lo * kh) >> 8) */
    mov  r20, r1
    mulsu r23, r19
    add  r0, r20
    adc  r1, r21
    movw r24, r0
    clr  r1
    rjmp 41f
40: asr  r25                   /* k = 2^13 (k_tau * span = 1/2) */
    ror  r24
41:
.endm
/* FZ_OUT_SCALEI k (under FZ_Q15_AVR_INC): FZ_OUT_SCALE of the constant k: nothing for k = 2^14,
 * v >> 1 for k = 2^13 (2 cycles), else k by ldi and FZ_OUT_SCALE */
.macro FZ_OUT_SCALEI k
.if \k == 16384
.elseif \k == 8192
    asr  r25
    ror  r24
.else
    ldi  r18, lo8(\k)
    ldi  r19, hi8(\k)
    FZ_OUT_SCALE
.endif
.endm
/* FZ_FPD1 gapoff (the lookup, before the output scale, in r25:r24) / FZ_FPD2 gapoff (the two
 * lookups before the output scales, RM in r5:r4, LM in r25:r24; LM = -RM, saturated, with
 * FZ_FPD_Q15_MIRROR): fz_fpd_q15_step1 / _step2 of fz_step_q15.c, expanded in the step with
 * the lookups of fz_avr_lookup.h; gapoff: offset of the FPD's gap_de pointer in cfg (-1: none,
 * FZ_FPD1's default); c in Z,
 * s in X, e r21:r18, gap r7:r6; Z = c after FZ_AXES. Registers: those of FZ_AXES and of the
 * lookup (under FZ_Q15_MESH_ONLY a call of fz_mesh_lookup_q15_x, fz_mesh_avr.S, which keeps
 * r2..r17, r28, r29). Cycles (counted, under FZ_Q15_MESH_ONLY): FZ_FPD1 FZ_AXES + 20 + the mesh
 * lookup (its ret included); FZ_FPD2 mirrored FZ_AXES + 26 + the mesh lookup, two tables
 * FZ_AXES + about 48 + two lookups */
.macro FZ_FPD1 gapoff, mark, k
    FZ_AXES \gapoff, \k
    FZ_MARK \mark
#if defined(FZ_Q15_AVR_INC)
.if (\k\()_n_out & 0x7F) == 0
    clr  r24                   /* no output */
    clr  r25
.else
    movw r20, r24
    ldi  r24, lo8(\k\()_s0)  /* surface[0] */
    ldi  r25, hi8(\k\()_s0)
    FZ_LOOKUP1_NS
.endif
#else
    ldd  r18, Z+24             /* n_out, without FZ_FPD_Q15_MIRROR */
    andi r18, 0x7F
    brne 71f
    clr  r24                   /* no output */
    clr  r25
    rjmp 72f
71: movw r20, r24
    ldd  r24, Z+29             /* surface[0] */
    ldd  r25, Z+30
    FZ_LOOKUP1_NS
72:
#endif
.endm
.macro FZ_FPD2 gapoff, k
    FZ_AXES \gapoff, \k
    FZ_MARK 5
#if defined(FZ_Q15_AVR_INC)
.if \k\()_n_out >= 0x82        /* mirrored (the baked n_out): RM's lookup, LM = -RM */
    movw r20, r24              /* y */
    ldi  r24, lo8(\k\()_s0)  /* surface[0] */
    ldi  r25, hi8(\k\()_s0)
    FZ_LOOKUP1_NS
    movw r4, r24
    com  r25                   /* -RM, 32767 for -32768 */
    neg  r24
    sbci r25, 0xFF
    brvc 74f
    ldi  r24, 0xFF
    ldi  r25, 0x7F
.else
#endif
    ldd  r18, Z+24             /* n_out */
    cpi  r18, 0x82             /* FZ_FPD_Q15_MIRROR with two outputs (n_out >= 0x82): RM's lookup, */
#if defined(FZ_Q15_MESH_ONLY)
    brlo 70f                   /* LM = -RM */
#else
    brsh 68f                   /* the uniform-grid lookup inline: 70 beyond the reach of a branch */
    rjmp 70f
68:
#endif
    movw r20, r24              /* y */
    ldd  r24, Z+29             /* surface[0] */
    ldd  r25, Z+30
    FZ_LOOKUP1_NS
    movw r4, r24
    com  r25                   /* -RM, 32767 for -32768 */
    neg  r24
    sbci r25, 0xFF
#if defined(FZ_Q15_MESH_ONLY)
    brvc 74f
#else
    brvs 69f                   /* 74 beyond the reach of a branch */
    rjmp 74f
#endif
69: ldi  r24, 0xFF
    ldi  r25, 0x7F
    rjmp 74f
70: andi r18, 0x7F
    cpi  r18, 2
    brsh 76f
    rjmp 73f                   /* beyond the reach of a branch */
76: movw r18, r24              /* y */
    movw r20, r22              /* x */
    ldd  r24, Z+29             /* surface[0], surface[1] */
    ldd  r25, Z+30
    ldd  r22, Z+31
    ldd  r23, Z+32
    FZ_LOOKUP2 0
    rjmp 74f
73: clr  r4                    /* fewer than two outputs: RM only (0 without outputs), LM 0 */
    clr  r5
    tst  r18
    breq 75f
    movw r20, r24
    ldd  r24, Z+29
    ldd  r25, Z+30
    FZ_CALL fz_lookup_q15_ns
    movw r4, r24
75: clr  r24
    clr  r25
#if defined(FZ_Q15_AVR_INC)
.endif
#endif
74:
.endm
.text

/*
 * FZ_RATIO: fz_ratio_q15() of fz_step_q15.c (expanded in the PWM stage for each of the two
 * cases), on the knots fz_recip_q15 there. n in r25:r22, d in r21:r18 -> r25:r24; only the top
 * three bytes of each are shifted (the fourth cannot reach the top 16 bits for s <= 3); r0,
 * r18..r27 are clobbered, r1 cleared; Z is kept (the PWM stage relies on it). Cycles (counted):
 * 54 + the normalisation (3 for s = 0, 11, 19, 24 for s = 1, 2, 3).
 *
 * FZ_SHL24: a <<= 1 and b <<= 1 for the 24-bit a2:a1:a0 and b2:b1:b0 (6 cycles).
 */

.macro FZ_SHL24 a0, a1, a2, b0, b1, b2
    lsl  \a0
    rol  \a1
    rol  \a2
    lsl  \b0
    rol  \b1
    rol  \b2
.endm
.macro FZ_RATIO
    sbrc r21, 7                /* normalise: d's bit 31 set by s = 0..3 shifts, n shifted alike */
    rjmp 62f
    sbrc r21, 6
    rjmp 61f
    sbrc r21, 5
    rjmp 60f
    FZ_SHL24 r19, r20, r21, r23, r24, r25
60: FZ_SHL24 r19, r20, r21, r23, r24, r25
61: FZ_SHL24 r19, r20, r21, r23, r24, r25
62: movw r26, r20              /* i = (dh - 2^15) >> 7 in r27, 2 f = 2 (dh mod 128) in r20 */
    lsl  r26
    rol  r27
    mov  r20, r26
    movw r18, r30              /* Z kept in r19:r18 */
    ldi  r30, lo8(fz_recip_q15)
    ldi  r31, hi8(fz_recip_q15)
    add  r30, r27
    adc  r31, r1
    add  r30, r27
    adc  r31, r1
    lpm  r22, Z+               /* k[i] in r23:r22 */
    lpm  r23, Z+
    lpm  r26, Z                /* low byte of k[i + 1]: k[i] - k[i + 1] < 256 */
    movw r30, r18
    mov  r27, r22
    sub  r27, r26
    mul  r27, r20              /* t = ((k[i] - k[i + 1]) f) >> 7 = ((k[i] - k[i + 1]) 2 f) >> 8, in r1 */
    sub  r22, r1               /* V = k[i] - t in r23:r22 */
    sbci r23, 0
    clr  r21                   /* p = nh * V + 2^15: bytes 1..3 in r20, r26, r27 */
    mul  r25, r23
    movw r26, r0
    mul  r24, r22
    ldi  r20, 0x80
    add  r20, r1
    adc  r26, r21
    adc  r27, r21
    mul  r24, r23
    add  r20, r0
    adc  r26, r1
    adc  r27, r21
    mul  r25, r22
    add  r20, r0
    adc  r26, r1
    adc  r27, r21
    clr  r1
    ldi  r22, 0x80
    cpi  r26, 1                /* at most 2^15 */
    cpc  r27, r22
    brlo 63f
    ldi  r26, 0x00
    ldi  r27, 0x80
63: movw r24, r26
.endm

/*
 * FZ_PWM_STAGE: fz_pwm_q15_stage() of fz_step_q15.c, expanded at the end of fz_step_q15():
 * pwm in Z (the right entry for right and left, offset 24, then the vertical one; the ldd
 * offsets of one entry reach 23), tn1 r23:r22, rm r21:r20, lm r19:r18, tz r17:r16 (only read),
 * out in Y (only read); r2..r12 are clobbered besides the call-clobbered registers. The thrusts
 * are 24-bit (sums of two int16); r10, r11, r12 hold SREG after 0 - t of right, left, vertical
 * (its S bit is t > 0), r4:r2 t_r, r9:r6 m_l, then r7:r6 r_l. The per-thruster steps are macros
 * (FZ_COMMAND_Q28, FZ_COMMAND_Q15, FZ_PULSE), with the offset of the entry from Z where they
 * read it. Cycles (counted): 358 with every thrust forward, above its zero band and no
 * desaturation (sums and signs 29, three commands 78, three Q15 roundings 43, three pulses 153,
 * the rest moves and stores); + 7 per reversed left or right thrust, + 2 for a reversed vertical
 * one (its command on 16 bits), + 1 per reversed pulse; desaturation
 * turns the 31 cycles of the two roundings into one FZ_RATIO + 13-15, and the pulse of its 1.0
 * side takes 12 fewer (FZ_PULSE one = 1; 2 more for the jump over the common sequence when
 * m_r > m_l).
 *
 * FZ_MUL_UU: r25:r22 = r19:r18 * r21:r20 (r26 = 0, r1 cleared; 18 cycles).
 */

.macro FZ_MUL_UU
    clr  r26
    mul  r18, r20
    movw r22, r0
    mul  r19, r21
    movw r24, r0
    mul  r18, r21
    add  r23, r0
    adc  r24, r1
    adc  r25, r26
    mul  r19, r20
    add  r23, r0
    adc  r24, r1
    adc  r25, r26
    clr  r1
.endm
/* FZ_COMMAND_Q28 o: m = |t| * modifier[t > 0 ? 0 : 1], t in r22:r20 -> r25:r22, |t| saturated
 * to 65535 (t = 0 gives 0 with either modifier); Z = the entry; r18..r21, r26, r0 clobbered.
 * Cycles (counted): 26 for t >= 0, 33 for t < 0 */
/* FZ_LDK reg, off, val: reg = val (ldi, 1 cycle) under FZ_Q15_AVR_INC, else the byte at Z + off
 * (ldd, 2 cycles): the PWM stage's constants of cfg->pwm */
.macro FZ_LDK reg, off, val
#if defined(FZ_Q15_AVR_INC)
    ldi  \reg, \val
#else
    ldd  \reg, Z+\off
#endif
.endm
.macro FZ_COMMAND_Q28 o, t
    tst  r22
    brmi 2f
    FZ_LDK r18, \o+0, lo8(fzq_pwm\t\()_mod0)             /* t >= 0: modifier[0] (t = 0 gives 0 with it too) */
    FZ_LDK r19, \o+1, hi8(fzq_pwm\t\()_mod0)
    rjmp 1f
2:  FZ_LDK r18, \o+2, lo8(fzq_pwm\t\()_mod1) /* t < 0: modifier[1] */
    FZ_LDK r19, \o+3, hi8(fzq_pwm\t\()_mod1)
    com  r22                   /* -t, 24 bits */
    com  r21
    neg  r20
    sbci r21, 0xFF
    sbci r22, 0xFF
    tst  r22
    breq 1f
    ldi  r20, 0xFF             /* -t = 65536 */
    ldi  r21, 0xFF
1:  FZ_MUL_UU
.endm
/* FZ_COMMAND_Q15 sat: r = m < 2^28 ? (m + 2^12) >> 13 : 2^15, m in r25:r22 -> r25:r24 (r23, r26
 * clobbered); sat 0: m <= 2^28 is known, where the rounding alone gives at most 2^15. Cycles
 * (counted): 13 (sat 0), 17 (sat 1; 5 when saturated) */
.macro FZ_COMMAND_Q15 sat
.if \sat
    cpi  r25, 0x10
    brsh 31f
.endif
    ldi  r26, 0x10             /* m + 2^12 */
    add  r23, r26
    adc  r24, r1
    adc  r25, r1
    lsl  r23                   /* bits 13..28 into r25:r24 */
    rol  r24
    rol  r25
    lsl  r23
    rol  r24
    rol  r25
    lsl  r23
    rol  r24
    rol  r25
.if \sat
    rjmp 32f
31: ldi  r24, 0x00
    ldi  r25, 0x80
32:
.endif
.endm
/* FZ_PULSE o[, one]: pulse_us from T = forward and r in r19:r18 -> r21:r20 (r18..r26, r0
 * clobbered): q19 is neutral below the zero band, else base[k] +- r * span[k], then
 * (q19 + 2^18) >> 19 from its high half; one = 1 where r = 32768 is known (a desaturated side):
 * r * span = span << 15 by a shift. Cycles (counted): 51 forward, 52 reverse (39, 40 with
 * one = 1), 23-24 below the zero band */
.macro FZ_SPAN_PRODUCT one      /* r25:r22 = r * span (r19:r18, r21:r20): 18 cycles, 6 for r = 2^15 */
.if \one
    movw r24, r20              /* span << 15 */
    clr  r23
    lsr  r25
    ror  r24
    ror  r23
    clr  r22
.else
    FZ_MUL_UU
.endif
.endm
.macro FZ_PULSE o, one, t
    brts 33f
    FZ_LDK r24, \o+6, lo8(fzq_pwm\t\()_zb1)           /* reverse: zero_band[1] */
    FZ_LDK r25, \o+7, hi8(fzq_pwm\t\()_zb1)
    cp   r18, r24
    cpc  r19, r25
    brlo 35f
    FZ_LDK r20, \o+18, lo8(fzq_pwm\t\()_span1)          /* span[1] */
    FZ_LDK r21, \o+19, hi8(fzq_pwm\t\()_span1)
    FZ_SPAN_PRODUCT \one
    FZ_LDK r18, \o+12, lo8(fzq_pwm\t\()_base1)          /* base[1] - r * span[1] */
    FZ_LDK r19, \o+13, hi8(fzq_pwm\t\()_base1)
    FZ_LDK r20, \o+14, hlo8(fzq_pwm\t\()_base1)
    FZ_LDK r21, \o+15, hhi8(fzq_pwm\t\()_base1)
    sub  r18, r22
    sbc  r19, r23
    sbc  r20, r24
    sbc  r21, r25
    rjmp 36f
35: FZ_LDK r20, \o+22, hlo8(fzq_pwm\t\()_neutral) /* neutral: only bytes 2, 3 matter for the rounding */
    FZ_LDK r21, \o+23, hhi8(fzq_pwm\t\()_neutral)
    rjmp 36f
33: FZ_LDK r24, \o+4, lo8(fzq_pwm\t\()_zb0) /* forward: zero_band[0] */
    FZ_LDK r25, \o+5, hi8(fzq_pwm\t\()_zb0)
    cp   r18, r24
    cpc  r19, r25
    brlo 35b
    FZ_LDK r20, \o+16, lo8(fzq_pwm\t\()_span0)          /* span[0] */
    FZ_LDK r21, \o+17, hi8(fzq_pwm\t\()_span0)
    FZ_SPAN_PRODUCT \one
    FZ_LDK r18, \o+8, lo8(fzq_pwm\t\()_base0)           /* + base[0] */
    FZ_LDK r19, \o+9, hi8(fzq_pwm\t\()_base0)
    FZ_LDK r20, \o+10, hlo8(fzq_pwm\t\()_base0)
    FZ_LDK r21, \o+11, hhi8(fzq_pwm\t\()_base0)
    add  r18, r22
    adc  r19, r23
    adc  r20, r24
    adc  r21, r25
36: subi r20, 0xFC             /* (q19 + 2^18) >> 19 from the high half: + 4 */
    sbci r21, 0xFF
    lsr  r21
    ror  r20
    lsr  r21
    ror  r20
    lsr  r21
    ror  r20
.endm
/* FZ_PULSE_LR one_r, one_l: the commands r_r (r19:r18), r_l (r25:r24) to out (Y) and the right
 * and left pulses (FZ_PULSE, one = 1 where that command is known to be 1.0); Z = the right
 * entry; r6, r7 clobbered besides FZ_PULSE's registers. Cycles (counted): 22 + the two pulses */
.macro FZ_PULSE_LR one_r, one_l
    std  Y+6, r18              /* command[0] = r_r (r19:r18), command[1] = r_l (r25:r24, kept in r7:r6) */
    std  Y+7, r19
    std  Y+8, r24
    std  Y+9, r25
    movw r6, r24
    bst  r10, 4
    FZ_PULSE 0, \one_r, 0      /* pulse right */
    std  Y+0, r20
    std  Y+1, r21
    movw r18, r6
    bst  r11, 4
    FZ_PULSE 24, \one_l, 1     /* pulse left */
    std  Y+2, r20
    std  Y+3, r21
.endm
.macro FZ_PWM_STAGE
    clr  r26                   /* sign extensions of tn1, rm, lm */
    sbrc r23, 7
    com  r26
    clr  r4
    sbrc r21, 7
    com  r4
    clr  r27
    sbrc r19, 7
    com  r27
    movw r2, r22               /* t_r = tn1 + rm */
    add  r2, r20
    adc  r3, r21
    adc  r4, r26
    movw r20, r22              /* t_l = tn1 + lm */
    add  r20, r18
    adc  r21, r19
    adc  r27, r26
    mov  r22, r27
    cp   r1, r2                /* forward flags: S of 0 - t is t > 0 */
    cpc  r1, r3
    cpc  r1, r4
    in   r10, __SREG__
    cp   r1, r20
    cpc  r1, r21
    cpc  r1, r22
    in   r11, __SREG__
    cp   r1, r16
    cpc  r1, r17
    in   r12, __SREG__
    FZ_COMMAND_Q28 24, 1       /* left (Z + 24) */
    movw r6, r22               /* m_l */
    movw r8, r24
    movw r20, r2
    mov  r22, r4
    FZ_COMMAND_Q28 0, 0        /* right: m_r in r25:r22 */
    cpi  r22, 1                /* either above 2^28: desaturate */
    cpc  r23, r1
    cpc  r24, r1
    ldi  r26, 0x10
    cpc  r25, r26
    brsh 2f
    ldi  r26, 1
    cp   r6, r26
    cpc  r7, r1
    cpc  r8, r1
    ldi  r26, 0x10
    cpc  r9, r26
    brsh 2f
    FZ_COMMAND_Q15 0           /* r_r (m_r, m_l <= 2^28 here) */
    movw r18, r24
    movw r22, r6
    movw r24, r8
    FZ_COMMAND_Q15 0           /* r_l */
    rjmp 4f
2:  cp   r22, r6               /* m_r vs m_l */
    cpc  r23, r7
    cpc  r24, r8
    cpc  r25, r9
    brlo 6f
    rjmp 3f                    /* beyond the reach of a branch */
6:  movw r18, r6               /* r_r = ratio(m_r, m_l), r_l = 1.0 */
    movw r20, r8
    FZ_RATIO
    movw r18, r24
    ldi  r24, 0x00
    ldi  r25, 0x80
    FZ_PULSE_LR 0, 1
    rjmp 8f
3:  brne 7f
    ldi  r24, 0x00             /* equal: both 1.0 */
    ldi  r25, 0x80
    movw r18, r24
    rjmp 4f
7:  movw r18, r22              /* r_l = ratio(m_l, m_r), r_r = 1.0 */
    movw r20, r24
    movw r22, r6
    movw r24, r8
    FZ_RATIO
    ldi  r18, 0x00
    ldi  r19, 0x80
    FZ_PULSE_LR 1, 0
    rjmp 8f
4:  FZ_PULSE_LR 0, 0
8:  adiw r30, 48               /* vertical: |T_z| <= 32768, no desaturation */
    movw r20, r16              /* FZ_COMMAND_Q28 on 16 bits: |T_z| needs no saturation */
    tst  r21
    brmi 2f
    FZ_LDK r18, 0, lo8(fzq_pwm2_mod0) /* T_z >= 0: modifier[0] */
    FZ_LDK r19, 1, hi8(fzq_pwm2_mod0)
    rjmp 1f
2:  FZ_LDK r18, 2, lo8(fzq_pwm2_mod1) /* T_z < 0: modifier[1], |T_z| as uint16 (32768 for -32768) */
    FZ_LDK r19, 3, hi8(fzq_pwm2_mod1)
    com  r21
    neg  r20
    sbci r21, 0xFF
1:  FZ_MUL_UU
    FZ_COMMAND_Q15 1
    movw r18, r24
    std  Y+10, r24
    std  Y+11, r25
    bst  r12, 4
    FZ_PULSE 0, 0, 2
    std  Y+4, r20
    std  Y+5, r21
.endm

/*
 * AVR: the step itself by hand (fz_step_q15() of fz_step_q15.c, the same results). All callee-saved registers are
 * saved here once, and the stages (FPD steps, lookups, PWM stage) are expanded in place. cfg is kept
 * in r11:r10, s in r9:r8 and in Y (restored after each FPD step), in in r13:r12, out in r15:r14;
 * the controller outputs go to out at once (after their output scale, done here) and are read
 * back for the PWM stage, the mode goes to s->mode and out->mode. d_hat is kept from the
 * supervisor for e_d. The gap (blind_steps before this step, at most hold_steps) goes to the
 * distance and orientation FPD steps in r7:r6 as 0x8000 | 13 (gap - 1), the offset of the gap's
 * entry in each rate map (0 without a gap, and for depth), which map de with it. The PWM
 * stage gets Y = out and Z = cfg->pwm.
 *
 * fz_step_q15: the C ABI (cfg r25:r24, s r23:r22, in r21:r20, out r19:r18 -> r25:r24; r2..r17,
 * r28, r29 saved and restored, 72 cycles of push / pop). Cycles of an AVOID step, measured on
 * the golden vectors of the shipped controller (mean; the step cut short after each stage under
 * simavr) before the mesh lookup's rewrite: entry, NULL checks, saves, supervisor and e_d 108;
 * distance FZ_AXES 202 (182-245), its lookup 268 (the call included), the output scale and e_psi
 * 47; orientation FZ_AXES 204, its lookup and the negation 256, the two output scales 36;
 * hysteresis 44; depth (error, FPD, lookup) 477, its output scale and trim 35; FZ_PWM_STAGE 363
 * (302-434); restores and return 46: 2,083 in all, of which the three lookups took about 750.
 * Since, each lookup takes 12-14 fewer on average (the mesh lookups 221-231 plus 10 for the call,
 * fz_avr_lookup.h) and an input outside its map's clamps 12-24 instead of 65-77 (FZ_SCALE): 1,998
 * on average over the golden vectors (datasheet). Then the worst path shortened (the cuts are in
 * docs/targets.md): golden mean 1,980, max 2,115; random extremes (datasheet seeds) max 2,143.
 * The worst steps (benchmarks/avr_step_profile.py, the FZ_MARK points below) are the first AVOID
 * steps after a dropout, every input scale within its clamps (six FZ_SCALE of 74), with a
 * desaturation and reversed thrusts: supervisor about 136, each FPD's FZ_AXES 209-216, the
 * three lookups with their calls about 740, FZ_PWM_STAGE about 450. Under FZ_Q15_AVR_INC (the
 * step specialised to the generated configuration, every AVR build of the tree): golden mean
 * 1,780, max 1,943; random extremes (datasheet seeds) max 1,971 (docs/targets.md).
 */

/* FZ_SUB_SAT: a -= b saturated to int32 (a in upper registers; 6 cycles, 11 when saturating) */
.macro FZ_SUB_SAT a0, a1, a2, a3, b0, b1, b2, b3
    sub  \a0, \b0
    sbc  \a1, \b1
    sbc  \a2, \b2
    sbc  \a3, \b3
    brvc 1f
    lsl  \a3
    sbc  \a0, \a0
    mov  \a1, \a0
    mov  \a2, \a0
    mov  \a3, \a0
    subi \a3, 0x80
1:
.endm
/* FZ_E_PSI: e_psi = psi_ref - psi_hat into e0..e3 (in r13:r12, s in Y; Z, r24..r27 clobbered;
 * 23 cycles) */
.macro FZ_E_PSI e0, e1, e2, e3
    movw r30, r12
    ldd  r24, Z+4
    ldd  r25, Z+5
    ldd  r26, Z+6
    ldd  r27, Z+7
    ldd  \e0, Y+19
    ldd  \e1, Y+20
    ldd  \e2, Y+21
    ldd  \e3, Y+22
    FZ_SUB_SAT \e0, \e1, \e2, \e3, r24, r25, r26, r27
.endm
/* FZ_HYST o, d, on, off[, o2]: fz_hyst_q15 of the output at out (Z = r15:r14) + o with the passing
 * sign at s (Y) + d, on and off constants with 0 < off <= on <= 32767 (so v = 0 never passes and
 * its sign need not be 0); a blocked output is cleared, and with o2 the output at out + o2 too
 * (LM follows RM's band). a = |v| and sg are formed once, by the sign of v. r18..r20, r26, r27,
 * Z (= out on entry, kept) read. Cycles (counted): 15 when v > 0 passes (a >= on), 18 when v < 0
 * does; 23-35 otherwise */
.macro FZ_HYST o, d, on, off, o2=-1
.if (\off <= 0) || (\on < \off) || (\on > 32767)
.error "FZ_HYST: needs 0 < off <= on <= 32767"
.endif
    ldd  r18, Z+\o
    ldd  r19, Z+\o+1
    ldi  r27, 1                /* sg for v > 0 */
    sbrs r19, 7
    rjmp 1f
    ldi  r27, 0xFF             /* v < 0: sg = -1, a = -v (32768 for -32768, unsigned) */
    com  r19
    neg  r18
    sbci r19, 0xFF
1:  cpi  r18, lo8(\on)         /* a >= on: passes */
    ldi  r20, hi8(\on)
    cpc  r19, r20
    brsh 4f
    ldd  r26, Y+\d             /* the same sign as before and a >= off (so v != 0): passes */
    cp   r27, r26
    brne 3f
    cpi  r18, lo8(\off)
    ldi  r20, hi8(\off)
    cpc  r19, r20
    brsh 4f
3:  std  Z+\o, r1              /* else 0, no sign */
    std  Z+\o+1, r1
.if \o2 >= 0
    std  Z+\o2, r1
    std  Z+\o2+1, r1
.endif
    std  Y+\d, r1
    rjmp 5f
4:  std  Y+\d, r27
5:
.endm
/* FZ_FAR_JMP: the jumps between the AVOID path and the HOLD / CRUISE blocks placed after the
 * depth stage: rjmp under FZ_Q15_MESH_ONLY, else (the uniform-grid lookups expanded in the step,
 * which then spans more than an rjmp's 4 KB) jmp, 1 cycle more */
#if defined(FZ_Q15_MESH_ONLY) || !defined(__AVR_HAVE_JMP_CALL__)
#define FZ_FAR_JMP rjmp
#else
#define FZ_FAR_JMP jmp
#endif
.section .text.fz_step_q15,"ax",@progbits
.global fz_step_q15
.type fz_step_q15, @function
fz_step_q15:
    FZ_MARK 0
#if !defined(FZ_Q15_AVR_INC)
    sbiw r24, 0                /* NULL checks (cfg's: with FZ_Q15_AVR_INC at 95, as != the baked one) */
    breq 90f
#endif
    cp   r22, r1
    cpc  r23, r1
    breq 90f
    cp   r20, r1
    cpc  r21, r1
    breq 90f
    cp   r18, r1
    cpc  r19, r1
    brne 91f
90: ldi  r24, 0xFF             /* FZ_ERR_NULL */
    ldi  r25, 0xFF
    ret
#if defined(FZ_Q15_AVR_INC)
95: sbiw r24, 0                /* not the baked cfg: FZ_ERR_NULL for NULL, else FZ_ERR_CONFIG */
    breq 90b
    ldi  r24, 0xFE
    ldi  r25, 0xFF
    ret
#endif
23: FZ_FAR_JMP 20f             /* in reach of the branches below */
33: FZ_FAR_JMP 27f             /* beyond detect_range: the speed test, then CRUISE */
91:
#if defined(FZ_Q15_AVR_INC)
    cpi  r24, lo8(FZ_Q15_AVR_CFG) /* the step is specialised to this cfg: refuse any other */
    ldi  r26, hi8(FZ_Q15_AVR_CFG)
    cpc  r25, r26
    brne 95b
#endif
    push r2
    push r3
    push r4
    push r5
    push r6
    push r7
    push r8
    push r9
    push r10
    push r11
    push r12
    push r13
    push r14
    push r15
    push r16
    push r17
    push r28
    push r29
    movw r10, r24              /* cfg */
    movw r28, r22              /* s */
    movw r8, r22
    movw r12, r20              /* in */
    movw r14, r18              /* out */
    movw r30, r20
    ldd  r24, Z+16             /* lvs_status: usable with FZ_LVS_D_ONLY (2), FZ_LVS_D_PSI (3) */
    subi r24, 2
    cpi  r24, 2
    brsh 23b
    ldd  r26, Y+25             /* gap = blind_steps, then 0 */
    ldd  r27, Y+26
    std  Y+25, r1
    std  Y+26, r1
    ld   r18, Z                /* d_hat (kept for e_d) <= detect_range: AVOID, else CRUISE */
    ldd  r19, Z+1
    ldd  r20, Z+2
    ldd  r21, Z+3
    movw r30, r10
    subi r30, lo8(-171)
    sbci r31, hi8(-171)
    ld   r22, Z
    ldd  r23, Z+1
    ldd  r24, Z+2
    ldd  r25, Z+3
    cp   r22, r18
    cpc  r23, r19
    cpc  r24, r20
    cpc  r25, r21
    brlt 33b
    ldi  r24, 1                /* AVOID */
    std  Y+27, r24
    cp   r26, r1               /* gap, for the distance and orientation FPD steps: */
    cpc  r27, r1               /* at most hold_steps (a longer gap: over hold_steps + 1) */
    breq 59f
    ldd  r24, Z+14             /* hold_steps (Z = cfg + 171, detect_range) */
    ldd  r25, Z+15
    cp   r24, r26
    cpc  r25, r27
    brsh 92f
    movw r26, r24
92: sbiw r26, 1                /* r7:r6 = 0x8000 | 13 (n - 1), the offset of the gap's map entry */
    brcc 93f                   /* (below 2^15: the maps are in RAM) and the flag of a gap */
    adiw r26, 1                /* n = 0 (hold_steps 0): no gap */
    rjmp 59f
93: ldi  r24, 13
    mul  r27, r24
    mov  r25, r0
    mul  r26, r24
    movw r26, r0
    add  r27, r25
    clr  r1
    ori  r27, 0x80
59: movw r6, r26
    ldd  r24, Y+15             /* e_d = d_hat - d_ref */
    ldd  r25, Y+16
    ldd  r26, Y+17
    ldd  r27, Y+18
    FZ_SUB_SAT r18, r19, r20, r21, r24, r25, r26, r27
44: FZ_MARK 1
    movw r30, r10              /* &cfg->distance, &s->distance (HOLD joins here) */
    movw r26, r28
    FZ_FPD1 189, 2, fzq_d      /* gap_de[0] at cfg + 189 */
    movw r28, r8
    FZ_MARK 3
#if defined(FZ_Q15_AVR_INC)
    FZ_OUT_SCALEI fzq_d_k0
#else
    movw r30, r10
    ldd  r18, Z+25             /* k_tau[0] */
    ldd  r19, Z+26
    FZ_OUT_SCALE
#endif
    movw r30, r14
    ldd  r18, Y+27             /* HOLD (2): reverse only, no orientation step; 3: braking in CRUISE */
    cpi  r18, 2
    brlo 46f
    FZ_FAR_JMP 45f
80: FZ_FAR_JMP 81f             /* in reach of the branch below */
46: std  Z+12, r24             /* t_n1 */
    std  Z+13, r25
    movw r30, r12              /* psi_hat untrusted (lvs_status not FZ_LVS_D_PSI): the heading */
    ldd  r18, Z+16             /* hold instead of the orientation FPD */
    cpi  r18, 3
    brne 80b
    std  Y+32, r1              /* trusted: heading.has_prev = 0 (captured again afterwards) */
    FZ_E_PSI r18, r19, r20, r21
    ldi  r22, 5                /* &s->orientation */
48: FZ_MARK 4
    movw r30, r10              /* &cfg->orientation, s + r22 (CRUISE's heading hold joins */
    adiw r30, 33               /* here with e_h, s->heading and no gap) */
    movw r26, r28
    add  r26, r22
    adc  r27, r1
    FZ_FPD2 191, fzq_o         /* gap_de[1] at cfg + 191 */
    movw r28, r8
    FZ_MARK 6
#if defined(FZ_Q15_AVR_INC)
    FZ_OUT_SCALEI fzq_o_k1     /* the output scales: LM (r25:r24) */
#else
    movw r30, r10              /* the output scales: LM (r25:r24) */
    ldd  r18, Z+60             /* orientation.k_tau[1] */
    ldd  r19, Z+61
    FZ_OUT_SCALE
#endif
    movw r30, r14
    std  Z+16, r24             /* t_n2_lm */
    std  Z+17, r25
    movw r24, r4               /* RM */
#if defined(FZ_Q15_AVR_INC)
    FZ_OUT_SCALEI fzq_o_k0
#else
    movw r30, r10
    ldd  r18, Z+58             /* orientation.k_tau[0] */
    ldd  r19, Z+59
    FZ_OUT_SCALE
#endif
    movw r30, r14
    std  Z+14, r24             /* t_n2_rm */
    std  Z+15, r25
50: FZ_MARK 7                 /* Z = out on every path here */
    FZ_HYST 12, 37, FZ_HYST_N1_ON_Q15, FZ_HYST_N1_OFF_Q15
    FZ_HYST 14, 38, FZ_HYST_N2_ON_Q15, FZ_HYST_N2_OFF_Q15, 16   /* T_N2,RM in the band: LM too */
    FZ_MARK 8
    movw r30, r12              /* depth */
    ldd  r24, Z+17             /* depth_valid */
    tst  r24
    brne 51f
    rjmp 55f
51:
    ldd  r18, Z+12             /* depth_ref - depth */
    ldd  r19, Z+13
    ldd  r20, Z+14
    ldd  r21, Z+15
    ldd  r24, Z+8
    ldd  r25, Z+9
    ldd  r26, Z+10
    ldd  r27, Z+11
    FZ_SUB_SAT r18, r19, r20, r21, r24, r25, r26, r27
    movw r30, r10              /* &cfg->depth, &s->depth (no gap: FZ_FPD1 without its map) */
    subi r30, lo8(-66)
    sbci r31, hi8(-66)
    movw r26, r28
    adiw r26, 10
    FZ_FPD1 -1, 9, fzq_z
    movw r28, r8
    FZ_MARK 10
#if defined(FZ_Q15_AVR_INC)
    FZ_OUT_SCALEI fzq_z_k0
    ldi  r18, lo8(fzq_trim)    /* T_z += vertical_trim, saturated to int16 */
    ldi  r19, hi8(fzq_trim)
#else
    movw r30, r10
    subi r30, lo8(-91)         /* cfg->depth.k_tau[0] */
    sbci r31, hi8(-91)
    ld   r18, Z
    ldd  r19, Z+1
    FZ_OUT_SCALE
    movw r30, r10              /* T_z += cfg->vertical_trim, saturated to int16 */
    subi r30, lo8(-187)
    sbci r31, hi8(-187)
    ld   r18, Z
    ldd  r19, Z+1
#endif
    add  r24, r18
    adc  r25, r19
    brvc 57f
    ldi  r24, 0xFF             /* overflow: the trim's sign says which end */
    ldi  r25, 0x7F
    sbrc r19, 7
    adiw r24, 1
57: movw r26, r24
    rjmp 56f
/* HOLD and CRUISE, out of the AVOID path (which falls through into 50) */
45: cpi  r18, 3               /* braking in CRUISE (s->mode 3 from the speed test below) */
    breq 29f
    sbrc r25, 7                /* HOLD: T_N1 kept when negative, else 0 */
    rjmp 47f
    clr  r24
    clr  r25
47: std  Z+12, r24
    std  Z+13, r25
    ldd  r24, Y+32             /* near HOLD: the heading hold only after an untrusted AVOID */
    tst  r24                   /* step (heading.has_prev set), else none */
    brne 1f
    rjmp 32f
1:  rjmp 49f
81: std  Y+5, r1               /* AVOID, psi_hat untrusted: orientation FPD reset, heading hold */
    std  Y+6, r1
    std  Y+7, r1
    std  Y+8, r1
    std  Y+9, r1
    rjmp 49f
29: ldd  r18, Y+23             /* braking in CRUISE: T_N1 = min(distance FPD, cruise thrust) */
    ldd  r19, Y+24
    cp   r24, r18
    cpc  r25, r19
    brlt 28f
    movw r24, r18
28: std  Z+12, r24
    std  Z+13, r25
    rjmp 98f                   /* the CRUISE record after e_last (the FPD stored e_d); s->mode 3
                                  makes it skip the cruise thrust at 37 */
97: rjmp 30f                   /* the speed test's first exits (30 is out of a branch's reach) */
/* Brake for the speed seen (fz_step.h): a usable frame beyond detect_range right after a usable
 * one (distance has_prev set, gap 0), with d_hat, d_ref and e_last in [0, 65535] mm: st = e_last
 * - e (at most 255), R = e - st - 500; braking when R <= 0 or R <= (st^2 brake_k) >> 16. Then the
 * distance FPD runs as in HOLD from 59, with s->mode 3 until the CRUISE record at 30. In:
 * r21:r18 d_hat, r27:r26 gap, Z = cfg + 171. */
27:
#if defined(FZ_Q15_AVR_INC)
.if fzq_brake_k
#endif
    ldd  r24, Y+4              /* distance has_prev */
    tst  r24
    breq 97b
    or   r26, r27              /* gap 0 (r26 = 0 then) */
    brne 97b
    mov  r24, r20              /* d_hat < 2^16 (it is > detect_range >= 0): r20 = r21 = 0 */
    or   r24, r21
    brne 97b
    ldd  r24, Y+17             /* 0 <= d_ref < 2^16 */
    ldd  r25, Y+18
    or   r24, r25
    brne 97b
    ldd  r24, Y+2              /* 0 <= e_last < 2^16 */
    ldd  r25, Y+3
    or   r24, r25
    brne 30f
#if defined(FZ_Q15_AVR_INC)
    ldi  r16, lo8(fzq_brake_k)
    ldi  r17, hi8(fzq_brake_k)
#else
    ldd  r16, Z+22             /* brake_k (cfg + 193); 0: off */
    ldd  r17, Z+23
    mov  r24, r16
    or   r24, r17
    breq 30f
#endif
    ldd  r24, Y+15             /* e = d_hat - d_ref in r24:r22 (24-bit) */
    ldd  r25, Y+16
    movw r22, r18
    sub  r22, r24
    sbc  r23, r25
    sbc  r24, r24
    ldd  r26, Y+0              /* st = e_last - e in r25:r26 (24-bit) */
    ldd  r27, Y+1
    sub  r26, r22
    sbc  r27, r23
    ldi  r25, 0
    sbc  r25, r24
    brmi 30f                   /* st < 0: not closing */
    or   r25, r27
    breq 26f
    ldi  r26, 0xFF             /* st > 255: 255 */
26: tst  r26
    breq 30f                   /* st = 0 */
    sub  r22, r26              /* R = e - st - 500 */
    sbc  r23, r20
    sbc  r24, r20
    subi r22, lo8(500)         /* FZ_BRAKE_MARGIN_MM (fz_step_q15.c checks it is 500) */
    sbci r23, hi8(500)
    sbci r24, 0
    brmi 25f                   /* R < 0: brake */
    breq 25f                   /* R = 0 */
    mul  r26, r26              /* sq = st^2 */
    movw r26, r0
    mul  r26, r16              /* (sq brake_k) >> 16 in r31:r30 (r20 = 0) */
    mov  r25, r1
    mul  r27, r17
    movw r30, r0
    mul  r26, r17
    add  r25, r0
    adc  r30, r1
    adc  r31, r20
    mul  r27, r16
    add  r25, r0
    adc  r30, r1
    adc  r31, r20
    clr  r1
    cp   r30, r22              /* R <= (sq brake_k) >> 16: brake */
    cpc  r31, r23
    cpc  r20, r24
    brlo 30f
25: ldi  r24, 3                /* braking: the distance FPD as in HOLD, gap 0 */
    std  Y+27, r24
    clr  r26
    clr  r27
    FZ_FAR_JMP 59b
#if defined(FZ_Q15_AVR_INC)
.endif
#endif
30: ldd  r24, Y+15             /* CRUISE with a usable frame: e_d and e_psi recorded */
    ldd  r25, Y+16             /* as the FPDs' previous errors (has_prev = 1) */
    ldd  r26, Y+17
    ldd  r27, Y+18
    FZ_SUB_SAT r18, r19, r20, r21, r24, r25, r26, r27
    std  Y+0, r18
    std  Y+1, r19
    std  Y+2, r20
    std  Y+3, r21
98: ldi  r24, 2                /* distance has_prev = FZ_SEEN_FAR (braking joins here) */
    std  Y+4, r24
    ldd  r16, Y+27             /* 3: braking, T_N1 stored at 28 */
    std  Y+27, r1
    movw r30, r12
    ldd  r24, Z+16             /* psi_hat untrusted: orientation FPD reset, wall_heading = heading */
    cpi  r24, 3
    breq 82f
    std  Y+5, r1
    std  Y+6, r1
    std  Y+7, r1
    std  Y+8, r1
    std  Y+9, r1
    ldd  r22, Z+19
    ldd  r23, Z+20
    ldd  r24, Z+21
    ldd  r25, Z+22
    rjmp 83f
82: FZ_E_PSI r18, r19, r20, r21
    std  Y+5, r18
    std  Y+6, r19
    std  Y+7, r20
    std  Y+8, r21
    ldi  r24, 1
    std  Y+9, r24
    movw r30, r12              /* wall_heading = heading - (9000 - psi_hat), saturated */
    ldi  r18, lo8(9000)
    ldi  r19, hi8(9000)
    clr  r20
    clr  r21
    ldd  r24, Z+4
    ldd  r25, Z+5
    ldd  r26, Z+6
    ldd  r27, Z+7
    FZ_SUB_SAT r18, r19, r20, r21, r24, r25, r26, r27
    ldd  r22, Z+19
    ldd  r23, Z+20
    ldd  r24, Z+21
    ldd  r25, Z+22
    FZ_SUB_SAT r22, r23, r24, r25, r18, r19, r20, r21
83: std  Y+39, r22
    std  Y+40, r23
    std  Y+41, r24
    std  Y+42, r25
    ldd  r24, Z+18             /* wall_heading_ok = imu_valid */
    std  Y+43, r24
    cpi  r16, 3                /* braking: T_N1 stored at 28 */
    breq 99f
    rjmp 37f
99: rjmp 49f
20: ldd  r24, Y+4              /* no measurement: distance has_prev 1 (near wall): HOLD */
    ldd  r18, Y+25             /* as long as the frames stay lost; 2 (far wall): the same */
    ldd  r19, Y+26             /* until the heading turns away from it; 0: CRUISE */
    movw r30, r10
    subi r30, lo8(-185)
    sbci r31, hi8(-185)
    ld   r22, Z                /* hold_steps */
    ldd  r23, Z+1
    cpi  r24, 1
    brne 86f
    rjmp 24f                   /* beyond the reach of a branch */
86: cpi  r24, 2
    breq 87f
    rjmp 88f
87: ldd  r25, Y+43             /* far wall: forgotten once the heading is turned 90 deg */
    tst  r25                   /* away from the one that faces it (both IMU valid) */
    breq 24f
    movw r30, r12
    ldd  r25, Z+18
    tst  r25
    breq 24f
    ldd  r20, Z+19             /* off = heading - wall_heading, saturated */
    ldd  r21, Z+20
    ldd  r22, Z+21
    ldd  r23, Z+22
    ldd  r24, Y+39
    ldd  r25, Y+40
    ldd  r26, Y+41
    ldd  r27, Y+42
    FZ_SUB_SAT r20, r21, r22, r23, r24, r25, r26, r27
    ldi  r24, lo8(18000)       /* 18000 < off: off -= 36000 */
    ldi  r25, hi8(18000)
    cp   r24, r20
    cpc  r25, r21
    cpc  r1, r22
    cpc  r1, r23
    brge 84f
    subi r20, lo8(36000)
    sbci r21, hi8(36000)
    sbci r22, hlo8(36000)
    sbci r23, hhi8(36000)
    rjmp 85f
84: ldi  r24, lo8(-18000)      /* off < -18000: off += 36000 */
    ldi  r25, hi8(-18000)
    ldi  r26, 0xFF
    cp   r20, r24
    cpc  r21, r25
    cpc  r22, r26
    cpc  r23, r26
    brge 85f
    subi r20, lo8(-36000)
    sbci r21, hi8(-36000)
    sbci r22, hlo8(-36000)
    sbci r23, hhi8(-36000)
85: ldi  r24, lo8(9000)        /* off >= 9000: forget it, CRUISE */
    ldi  r25, hi8(9000)
    cp   r20, r24
    cpc  r21, r25
    cpc  r22, r1
    cpc  r23, r1
    brge 88f
    ldi  r24, lo8(-9000)       /* off <= -9000: likewise */
    ldi  r25, hi8(-9000)
    ldi  r26, 0xFF
    cp   r24, r20
    cpc  r25, r21
    cpc  r26, r22
    cpc  r26, r23
    brge 88f
    ldi  r24, 2
24: subi r18, 0xFF             /* blind_steps + 1, saturated at 0xFFFF */
    sbci r19, 0xFF
    brne 21f
    ldi  r18, 0xFF
    ldi  r19, 0xFF
21: std  Y+25, r18
    std  Y+26, r19
    ldi  r25, 2                /* HOLD: the FPDs keep their state */
    std  Y+27, r25
    cpi  r24, 1                /* near, blind_steps <= hold_steps: the distance FPD at */
    brne 22f                   /* e = e_last (de = 0, no gap), reverse only */
    cp   r22, r18
    cpc  r23, r19
    brlo 22f
    ld   r18, Y
    ldd  r19, Y+1
    ldd  r20, Y+2
    ldd  r21, Y+3
    clr  r6
    clr  r7
    FZ_FAR_JMP 44b
22: movw r30, r14              /* later: T_N1 = 0 */
    std  Z+12, r1
    std  Z+13, r1
    ldd  r24, Y+4              /* HOLD after a far sighting or with nothing seen: the heading */
    cpi  r24, 1                /* hold; near: only after an untrusted AVOID step (heading.has_prev) */
    brne 49f
    ldd  r24, Y+32
    tst  r24
    brne 49f
    rjmp 32f
88: movw r30, r12              /* nothing seen (or a far wall forgotten): CRUISE on a frame with */
    ldd  r25, Z+16             /* nothing in range (FZ_LVS_NO_WALL), else HOLD, neutral, */
    cpi  r25, 1                /* heading held, FPDs reset: never CRUISE on a missing frame */
    breq 31f
    std  Y+0, r1
    std  Y+1, r1
    std  Y+2, r1
    std  Y+3, r1
    std  Y+4, r1
    std  Y+5, r1
    std  Y+6, r1
    std  Y+7, r1
    std  Y+8, r1
    std  Y+9, r1
    clr  r24
    rjmp 24b
31: std  Y+27, r1              /* CRUISE, nothing seen: FPDs reset, cruise thrust */
    std  Y+0, r1
    std  Y+1, r1
    std  Y+2, r1
    std  Y+3, r1
    std  Y+4, r1
    std  Y+5, r1
    std  Y+6, r1
    std  Y+7, r1
    std  Y+8, r1
    std  Y+9, r1
37: ldd  r24, Y+23
    ldd  r25, Y+24
    movw r30, r14
    std  Z+12, r24
    std  Z+13, r25
49: movw r30, r12              /* CRUISE, HOLD: the heading hold while imu_valid */
    ldd  r24, Z+18
    tst  r24
    brne 38f
    std  Y+32, r1              /* no IMU: heading.has_prev = 0, T_N2 = 0 */
    movw r30, r14
    rjmp 32f
38: ldd  r18, Z+19             /* heading */
    ldd  r19, Z+20
    ldd  r20, Z+21
    ldd  r21, Z+22
    ldd  r24, Y+32             /* first step of the hold: heading_hold = heading */
    tst  r24
    brne 39f
    std  Y+33, r18
    std  Y+34, r19
    std  Y+35, r20
    std  Y+36, r21
39: ldd  r24, Y+33             /* e_h = heading - heading_hold, saturated */
    ldd  r25, Y+34
    ldd  r26, Y+35
    ldd  r27, Y+36
    FZ_SUB_SAT r18, r19, r20, r21, r24, r25, r26, r27
    ldi  r24, lo8(18000)       /* 18000 < e_h: e_h -= 36000 */
    ldi  r25, hi8(18000)
    cp   r24, r18
    cpc  r25, r19
    cpc  r1, r20
    cpc  r1, r21
    brge 34f
    subi r18, lo8(36000)
    sbci r19, hi8(36000)
    sbci r20, hlo8(36000)
    sbci r21, hhi8(36000)
    rjmp 35f
34: ldi  r24, lo8(-18000)      /* e_h < -18000: e_h += 36000 */
    ldi  r25, hi8(-18000)
    ldi  r26, 0xFF
    cp   r18, r24
    cpc  r19, r25
    cpc  r20, r26
    cpc  r21, r26
    brge 35f
    subi r18, lo8(-36000)
    sbci r19, hi8(-36000)
    sbci r20, hlo8(-36000)
    sbci r21, hhi8(-36000)
35: lsl  r18                   /* e_h *= 2, saturated */
    rol  r19
    rol  r20
    rol  r21
    brvc 36f
    lsl  r21                   /* wrapped to the other sign: negative means above INT32_MAX */
    sbc  r18, r18
    mov  r19, r18
    mov  r20, r18
    mov  r21, r18
    subi r21, 0x80
36: clr  r6                    /* no gap */
    clr  r7
    ldi  r22, 28               /* &s->heading */
    FZ_FAR_JMP 48b
32: std  Z+14, r1
    std  Z+15, r1
    std  Z+16, r1
    std  Z+17, r1
    FZ_FAR_JMP 50b
55: std  Y+10, r1              /* no depth: T_z = 0, FPD reset */
    std  Y+11, r1
    std  Y+12, r1
    std  Y+13, r1
    std  Y+14, r1
    clr  r26
    clr  r27
56: FZ_MARK 11
    movw r30, r14              /* PWM stage: cfg->pwm, tn1, rm, lm, tz (r17:r16), out */
    ldd  r22, Z+12
    ldd  r23, Z+13
    ldd  r20, Z+14
    ldd  r21, Z+15
    ldd  r18, Z+16
    ldd  r19, Z+17
    movw r16, r26
    ldd  r26, Y+27             /* out->mode = s->mode */
    std  Z+20, r26
    std  Z+18, r16             /* t_z */
    std  Z+19, r17
    movw r28, r14              /* Y = out, Z = cfg->pwm for the PWM stage */
    movw r30, r10
    subi r30, lo8(-99)
    sbci r31, hi8(-99)
    FZ_PWM_STAGE
    FZ_MARK 12
    clr  r24                   /* FZ_OK */
    clr  r25
    pop  r29
    pop  r28
    pop  r17
    pop  r16
    pop  r15
    pop  r14
    pop  r13
    pop  r12
    pop  r11
    pop  r10
    pop  r9
    pop  r8
    pop  r7
    pop  r6
    pop  r5
    pop  r4
    pop  r3
    pop  r2
    FZ_MARK 13
    ret
.size fz_step_q15, .-fz_step_q15
.text

#endif /* __AVR__ && __AVR_HAVE_MUL__ && !FZ_NO_ASM */
