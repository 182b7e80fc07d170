/*
 * fz_mesh_lookup_q15() by hand for AVR cores with MUL (the portable C is fz_mesh_lookup_q15_c
 * in fz_mesh.c, which this file falls back to). Same arithmetic, same bits: fz_mesh.c and
 * fuzzygen.sizing.mesh_lookup_q15 describe it. What the assembly handles: the meshes fuzzygen
 * marks fast (fz_mesh_q15_t.fast bit 7: order 1, nx <= 255, nx * ny <= 32768, both maps
 * without scan steps, separable diagonal bits); anything else jumps to the C with the arguments
 * untouched.
 *
 * The struct (RAM) is read with ldd at the offsets below, which fz_mesh.c checks with offsetof;
 * the maps, interval records (fz_mesh_seg_q15_t, 8 bytes) and data are in flash (lpm).
 *
 * Per axis (FZ_MESH_AXIS): bucket u >> (16 - mbits) with one fmul by mmul = 2^(mbits - 1)
 * (mbits <= 8) or two muls by 2^(mbits - 8) (mbits > 8); the map gives the interval i (no scan:
 * every breakpoint is a bucket edge); one pointer Z = seg + 8 i then reads start, pmul, off
 * (and recip): d = u - start, d' = d (pmul & 0x7FFF) (the low word: d < 2^(shift + 1)), s = d'
 * when pmul bit 15 is clear (a power-of-two width), else min((d' recip) >> 15, 32768) out of
 * line. off (the data offset i or j nx, bit 15 the axis's half of the diagonal bit) is summed
 * over the two axes in X: bit 15 of the sum is the cell's diagonal bit (i + j nx < 2^15).
 *
 * The triangle: with the Q15 weights the biased barycentric sum is
 * acc = A * 32768 + s (B - A) + t (D - B) (main diagonal, s >= t; the other three triangles
 * alike, the far one from D with weights 32768 - s, 32768 - t), so the result is
 * base + floor((s d1 + t d2 + 2^14) / 2^15) on the int16 corners. The two signed x unsigned
 * products are summed modulo 2^32 (only bits 15 .. 30 are kept, which the modular sum has
 * right); a corner difference that overflows int16 (V) is the 17-bit difference d -+ 2^16,
 * corrected by -+ w << 16 afterwards.
 */
#if defined(__AVR__) && defined(__AVR_HAVE_MUL__) && !defined(FZ_NO_ASM)

#if defined(__AVR_HAVE_JMP_CALL__)
#define FZ_JMP jmp
#define FZ_CALL call
#else
#define FZ_JMP rjmp
#define FZ_CALL rcall
#endif

/* fz_mesh_q15_t on AVR (checked in fz_mesh.c) */
#define M_FAST 0
#define M_X_MMUL 1
#define M_Y_MMUL 2
#define M_X_MAP 3
#define M_X_SEG 5
#define M_Y_MAP 7
#define M_Y_SEG 9
#define M_DATA 11
#define M_NX 13

/*
 * FZ_MESH_AXIS: one axis. Y = the mesh, r19 = its fast flags, u in uH:uL (biased count; uH is
 * r21 or r23, as fmul wants) -> Q15 fraction in uH:uL (replaces u), X = off (first) or X += off;
 * r0, r1, r16, r17, r18, r24, r25, r30, r31 clobbered.
 * Cycles, counted: 59 for mbits <= 8 and a power-of-two width; mbits > 8: + 10; a width that is
 * not a power of two: + 24.
 */
.macro FZ_MESH_AXIS uL, uH, o_mmul, o_map, o_seg, wide, first
    ldd  r18, Y+\o_mmul
    sbrc r19, \wide
    rjmp 5f                    /* mbits > 8: out of line */
    fmul \uH, r18              /* r1 = u >> (16 - mbits) */
    ldd  r30, Y+\o_map
    ldd  r31, Y+\o_map+1
    add  r30, r1
    clr  r1
    adc  r31, r1
6:  lpm  r18, Z                /* i = map[bucket] */
    ldi  r24, 8
    mul  r18, r24
    ldd  r30, Y+\o_seg
    ldd  r31, Y+\o_seg+1
    add  r30, r0               /* Z = &seg[i] */
    adc  r31, r1
    lpm  r24, Z+               /* start */
    lpm  r25, Z+
    sub  \uL, r24              /* d = u - start */
    sbc  \uH, r25
    lpm  r24, Z+               /* pmul */
    lpm  r25, Z+
    bst  r25, 7                /* T: recip != 32768 */
    andi r25, 0x7F
    mul  \uL, r24              /* d' = d * pmul, low word, in r17:r16 */
    movw r16, r0
    mul  \uL, r25
    add  r17, r0
    mul  \uH, r24
    add  r17, r0
    lpm  r24, Z+               /* off */
    lpm  r25, Z+
.if \first
    movw r26, r24
.else
    add  r26, r24
    adc  r27, r25
.endif
    movw \uL, r16              /* s = d' (a power-of-two width: d' < 32768) */
    brtc 8f
    rjmp 7f
8:
    .subsection 1
5:  mul  \uL, r18              /* mbits 9 .. 15: bucket = uH p + hi(uL p), p = 2^(mbits - 8) */
    mov  r24, r1
    mul  \uH, r18
    clr  r25
    add  r0, r24
    adc  r1, r25
    ldd  r30, Y+\o_map
    ldd  r31, Y+\o_map+1
    add  r30, r0
    adc  r31, r1
    rjmp 6b
7:  lpm  r24, Z+               /* recip: s = (d' * recip) >> 15 */
    lpm  r25, Z
    clr  r31                   /* zero */
    mul  r17, r25              /* bytes 1..3 of d' * recip in uH:uL:r30 */
    movw \uL, r0
    mul  r16, r24
    mov  r30, r1
    mul  r17, r24
    add  r30, r0
    adc  \uL, r1
    adc  \uH, r31
    mul  r16, r25
    add  r30, r0
    adc  \uL, r1
    adc  \uH, r31
    lsl  r30                   /* the C's min(s, 32768) never acts: d < width and recip < 32768 */
    rol  \uL                   /* give d' recip < 2^31 and (d recip) >> shift <= 32768 for every */
    rol  \uH                   /* width 2 .. 65536 (checked exhaustively in tests/test_mesh_avr.py) */
    rjmp 8b
    .subsection 0
.endm

/*
 * FZ_MESH_PRODUCTS: acc = (dA * wA + dB * wB + 2^14) mod 2^32 in r31:r30:r29:r28 for signed
 * dA, dB and unsigned wA, wB; r26 = 0; r0, r1 clobbered. 41 cycles.
 */
.macro FZ_MESH_PRODUCTS aL, aH, waL, waH, bL, bH, wbL, wbH
    mulsu \aH, \waH
    movw r30, r0
    mul  \aL, \waL
    movw r28, r0
    subi r29, 0xC0             /* + 2^14 */
    sbci r30, 0xFF
    sbci r31, 0xFF
    mulsu \aH, \waL
    sbc  r31, r26
    add  r29, r0
    adc  r30, r1
    adc  r31, r26
    mul  \aL, \waH
    add  r29, r0
    adc  r30, r1
    adc  r31, r26
    mul  \bL, \wbL
    add  r28, r0
    adc  r29, r1
    adc  r30, r26
    adc  r31, r26
    mulsu \bH, \wbH
    add  r30, r0
    adc  r31, r1
    mulsu \bH, \wbL
    sbc  r31, r26
    add  r29, r0
    adc  r30, r1
    adc  r31, r26
    mul  \bL, \wbH
    add  r29, r0
    adc  r30, r1
    adc  r31, r26
.endm

/* FZ_MESH_DIFF: d -= x (int16) with bit of r27 set when it overflows (the 17-bit case) */
.macro FZ_MESH_DIFF dL, dH, xL, xH, bit
    sub  \dL, \xL
    sbc  \dH, \xH
    brvc 1f
    ori  r27, \bit
1:
.endm

/*
 * FZ_MESH_TRI: base r25:r24 + floor((dA wA + dB wB + 2^14) / 2^15) and return, dA in
 * r17:r16, dB in r19:r18 (int16 differences, r27 bit 0 / bit 1: the difference overflowed,
 * its true value is dA -+ 2^16 by the sign of dA); r0, r28..r31 clobbered, r26 = 0, r1 cleared.
 * 54 cycles with the return, without a 17-bit difference (each one: about 8 more).
 */
.macro FZ_MESH_TRI waL, waH, wbL, wbH
    FZ_MESH_PRODUCTS r16, r17, \waL, \waH, r18, r19, \wbL, \wbH
    tst  r27
    brne 5f
3:  lsl  r29                   /* bits 15 .. 30 */
    rol  r30
    rol  r31
    add  r24, r30
    adc  r25, r31
    clr  r1
    ret
5:  sbrs r27, 0                /* dA + 2^16 when dA < 0 (acc += wA << 16), else dA - 2^16 */
    rjmp 6f
    sbrs r17, 7
    rjmp 51f
    add  r30, \waL
    adc  r31, \waH
    rjmp 6f
51: sub  r30, \waL
    sbc  r31, \waH
6:  sbrs r27, 1
    rjmp 3b
    sbrs r19, 7
    rjmp 61f
    add  r30, \wbL
    adc  r31, \wbH
    rjmp 3b
61: sub  r30, \wbL
    sbc  r31, \wbH
    rjmp 3b
.endm

/* Z += 2 nx (nx in r27, r26 = 0) */
.macro FZ_MESH_ROW
    add  r30, r27
    adc  r31, r26
    add  r30, r27
    adc  r31, r26
.endm

/*
 * fz_mesh_lookup_q15_ns: m r25:r24, x r23:r22, y r21:r20 -> r25:r24 (the C ABI, except that
 * r16, r17, r28, r29 are clobbered too, as FZ_LOOKUP1 of fz_avr_lookup.h; r1 is cleared;
 * r2..r15 kept). For the hand-written FPD step of fz_step_q15.c. Meshes without the fast flag
 * jump to fz_mesh_lookup_q15_c (which keeps r16, r17, r28, r29).
 * Cycles, counted (mbits <= 8, power-of-two widths): entry 7, the two axes 2 x 57, the triangle
 * about 97 (diagonal bit and data pointer 12, the choice of the triangle 5 .. 17, three corners
 * 24, the differences 9, FZ_MESH_TRI 54; the far anti-diagonal triangle 8 more): about 218.
 */
    .section .text.fz_mesh_lookup_q15_ns, "ax", @progbits
    .global fz_mesh_lookup_q15_ns
    .type fz_mesh_lookup_q15_ns, @function
fz_mesh_lookup_q15_ns:
    movw r28, r24              /* Y = m */
    ld   r19, Y                /* fast */
    sbrs r19, 7
90: FZ_JMP fz_mesh_lookup_q15_c
    subi r23, 0x80             /* biased counts */
    subi r21, 0x80
    FZ_MESH_AXIS r22, r23, M_X_MMUL, M_X_MAP, M_X_SEG, 0, 1 /* s r23:r22, X = off_x */
    FZ_MESH_AXIS r20, r21, M_Y_MMUL, M_Y_MAP, M_Y_SEG, 1, 0 /* t r21:r20, X += off_y */
    lsl  r26                   /* X = 2 k, C = the diagonal bit */
    rol  r27
    ldd  r30, Y+M_DATA
    ldd  r31, Y+M_DATA+1
    brcs 11f
    add  r30, r26              /* Z = &data[k] (A; B = A + 1, C = A + nx, D = C + 1) */
    adc  r31, r27
    ldd  r27, Y+M_NX           /* nx (< 256) */
    clr  r26                   /* the zero of the triangle part */
12: cp   r22, r20              /* main diagonal: s >= t? */
    cpc  r23, r21
    brlo 20f
    lpm  r24, Z+               /* A + s (B - A) + t (D - B) */
    lpm  r25, Z+
    lpm  r16, Z+
    lpm  r17, Z+
    FZ_MESH_ROW
    sbiw r30, 2
    lpm  r18, Z+
    lpm  r19, Z
    clr  r27                   /* overflow flags */
    FZ_MESH_DIFF r18, r19, r16, r17, 2
    FZ_MESH_DIFF r16, r17, r24, r25, 1
    rjmp 60f
20: lpm  r24, Z+               /* A + s (D - C) + t (C - A) */
    lpm  r25, Z+
    FZ_MESH_ROW
    sbiw r30, 2
    lpm  r18, Z+
    lpm  r19, Z+
    lpm  r16, Z+
    lpm  r17, Z
    clr  r27                   /* overflow flags */
    FZ_MESH_DIFF r16, r17, r18, r19, 1
    FZ_MESH_DIFF r18, r19, r24, r25, 2
    rjmp 60f
11: add  r30, r26
    adc  r31, r27
    ldd  r27, Y+M_NX
    clr  r26
40: movw r16, r22              /* anti-diagonal: s + t <= 32768? */
    add  r16, r20
    adc  r17, r21
    brcs 41f
    cpi  r16, 0x01
    ldi  r18, 0x80
    cpc  r17, r18
    brlo 42f
41: rjmp 50f
42:
    lpm  r24, Z+               /* A + s (B - A) + t (C - A) */
    lpm  r25, Z+
    lpm  r16, Z+
    lpm  r17, Z+
    FZ_MESH_ROW
    sbiw r30, 4
    lpm  r18, Z+
    lpm  r19, Z
    clr  r27                   /* overflow flags */
    FZ_MESH_DIFF r18, r19, r24, r25, 2
    FZ_MESH_DIFF r16, r17, r24, r25, 1
    rjmp 60f
50: subi r23, 0x80             /* D + (32768 - s) (C - D) + (32768 - t) (B - D) */
    com  r23
    neg  r22
    sbci r23, 0xFF
    subi r21, 0x80
    com  r21
    neg  r20
    sbci r21, 0xFF
    adiw r30, 2
    lpm  r18, Z+               /* B */
    lpm  r19, Z+
    FZ_MESH_ROW
    sbiw r30, 4
    lpm  r16, Z+               /* C */
    lpm  r17, Z+
    lpm  r24, Z+               /* D */
    lpm  r25, Z
    clr  r27                   /* overflow flags */
    FZ_MESH_DIFF r18, r19, r24, r25, 2
    FZ_MESH_DIFF r16, r17, r24, r25, 1
60: FZ_MESH_TRI r22, r23, r20, r21 /* the four triangles: dA (weight s) r17:r16, dB (t) r19:r18 */
    .size fz_mesh_lookup_q15_ns, . - fz_mesh_lookup_q15_ns

/*
 * fz_mesh_lookup_q15: the C ABI (m r25:r24, x r23:r22, y r21:r20 -> r25:r24; r16, r17, r28,
 * r29 saved): fz_mesh_lookup_q15_ns plus 26 cycles.
 */
    .section .text.fz_mesh_lookup_q15, "ax", @progbits
    .global fz_mesh_lookup_q15
    .type fz_mesh_lookup_q15, @function
fz_mesh_lookup_q15:
    push r16
    push r17
    push r28
    push r29
    FZ_CALL fz_mesh_lookup_q15_ns
    pop  r29
    pop  r28
    pop  r17
    pop  r16
    ret
    .size fz_mesh_lookup_q15, . - fz_mesh_lookup_q15

#endif
