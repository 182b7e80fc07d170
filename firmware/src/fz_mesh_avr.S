/*
 * fz_mesh_lookup_q15() by hand for AVR cores with MUL (the portable C is fz_mesh_lookup_q15_c
 * in fz_mesh.c, which this file falls back to). Same arithmetic, same bits: fz_mesh.c and
 * fuzzygen.sizing.mesh_lookup_q15 describe it. What the assembly handles: order-1 meshes
 * with 3 .. 255 nodes per axis and both maps (any mbits); anything else (order 2, binary
 * search, larger meshes) jumps to the C with the arguments untouched.
 *
 * The struct (RAM) is read with ldd at the offsets below, which fz_mesh.c checks with offsetof;
 * the arrays are in flash (lpm).
 *
 * Per axis (FZ_MESH_AXIS): bucket u >> (16 - mbits) (for mbits <= 8 the high byte shifted
 * right by 8 - mbits); the interval i from the map, the forward scan over start[i + 1] <= u;
 * then with d = u - start[i] < width < 2^(shift + 1), d' = d << (15 - shift) fits 16 bits
 * (two 8 x 8 multiplies by p = 2^((15 - shift) mod 8) from a byte table: for shift < 8,
 * d < 256 and d' = (d p) << 8) and min((d * recip) >> shift, 32768) =
 * min((d' * recip) >> 15, 32768); recip = 32768 (a power-of-two width) gives min(d', 32768)
 * without the product.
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
#define M_NX 0
#define M_NY 2
#define M_MBITS_X 4
#define M_MBITS_Y 5
#define M_ORDER 6
#define M_X_START 35
#define M_X_RECIP 37
#define M_X_SHIFT 39
#define M_Y_START 41
#define M_Y_RECIP 43
#define M_Y_SHIFT 45
#define M_X_MAP 47
#define M_Y_MAP 49
#define M_DIAG 51
#define M_DATA 53

#define ZERO r17

    .section .progmem.fz_mesh_avr, "a", @progbits
    .p2align 5                 /* 24 bytes inside one 256-byte page: no carry into ZH */
    .type fz_mesh_avr_pow2, @object
fz_mesh_avr_pow2: /* 2^((15 - k) mod 8) = 0x80 >> (k mod 8), k = 0 .. 15 */
    .byte 0x80, 0x40, 0x20, 0x10, 0x08, 0x04, 0x02, 0x01
    .byte 0x80, 0x40, 0x20, 0x10, 0x08, 0x04, 0x02, 0x01
    .size fz_mesh_avr_pow2, . - fz_mesh_avr_pow2
    .type fz_mesh_avr_bit, @object
fz_mesh_avr_bit: /* 1 << k, k = 0 .. 7 */
    .byte 0x01, 0x02, 0x04, 0x08, 0x10, 0x20, 0x40, 0x80
    .size fz_mesh_avr_bit, . - fz_mesh_avr_bit

/*
 * FZ_MESH_AXIS: one axis. Y = the mesh, u in uH:uL (biased count), ZERO = 0 ->
 * interval in ix, Q15 fraction in uH:uL (replaces u); r0, r1, r24..r27, r30, r31 clobbered.
 * Cycles, counted: 96 for mbits 8, shift >= 8, recip = 32768 and no scan step; mbits < 8:
 * 94 + 4 (8 - mbits); + 19 per scan step, + 18 when recip != 32768, - 5 when shift < 8;
 * mbits > 8: about 20 + 5 (16 - mbits) more.
 * The scan reads start[i + 1] before it checks i < n - 2: at i = n - 2 that word lies past
 * the array (a harmless flash read) and only the bound decides.
 */
.macro FZ_MESH_AXIS uL, uH, ix, o_mbits, o_n, o_start, o_recip, o_shift, o_map
    ldd  r24, Y+\o_mbits       /* bucket = uH >> (8 - mbits) in r26 */
    mov  r26, \uH
    subi r24, 8
    brcs 1f
    breq 2f
    rjmp 12f                   /* mbits > 8: out of line */
1:  lsr  r26
    inc  r24
    brne 1b
2:  ldd  r30, Y+\o_map
    ldd  r31, Y+\o_map+1
    add  r30, r26
    adc  r31, ZERO
    add  r30, r26
    adc  r31, ZERO
13: lpm  \ix, Z                /* map[bucket] (< 255: its low byte) */
    .subsection 1
12: movw r26, \uL              /* mbits 9 .. 16: bucket = u >> (16 - mbits), 16 bits */
    subi r24, 8
    breq 15f
14: lsr  r27
    ror  r26
    inc  r24
    brne 14b
15: ldd  r30, Y+\o_map
    ldd  r31, Y+\o_map+1
    add  r30, r26
    adc  r31, r27
    add  r30, r26
    adc  r31, r27
    rjmp 13b
    .subsection 0
    ldd  r30, Y+\o_start
    ldd  r31, Y+\o_start+1
    add  r30, \ix
    adc  r31, ZERO
    add  r30, \ix
    adc  r31, ZERO
    lpm  r24, Z+               /* start[i] */
    lpm  r25, Z+
3:  lpm  r26, Z+               /* start[i + 1] <= u and i < n - 2: ++i */
    lpm  r27, Z+
    cp   \uL, r26
    cpc  \uH, r27
    brlo 4f
    ldd  r1, Y+\o_n
    dec  r1
    dec  r1
    cp   \ix, r1
    brsh 4f
    movw r24, r26
    inc  \ix
    rjmp 3b
4:  sub  \uL, r24              /* d = u - start[i] */
    sbc  \uH, r25
    ldd  r30, Y+\o_recip
    ldd  r31, Y+\o_recip+1
    add  r30, \ix
    adc  r31, ZERO
    add  r30, \ix
    adc  r31, ZERO
    lpm  r26, Z+               /* recip */
    lpm  r27, Z
    ldd  r30, Y+\o_shift
    ldd  r31, Y+\o_shift+1
    add  r30, \ix
    adc  r31, ZERO
    lpm  r24, Z                /* shift (<= 15: n >= 3) */
    ldi  r30, lo8(fz_mesh_avr_pow2)
    ldi  r31, hi8(fz_mesh_avr_pow2)
    add  r30, r24              /* the table does not cross a 256-byte page */
    lpm  r0, Z                 /* p = 2^((15 - shift) mod 8) */
    cpi  r24, 8
    brlo 5f
    mov  r24, r0               /* shift >= 8: d' = d p (low word) in r25:r24 */
    mul  \uH, r24
    mov  r25, r0
    mul  \uL, r24
    add  r25, r1
    mov  r24, r0
    rjmp 6f
5:  mul  \uL, r0               /* shift < 8: d < 256, d' = (d p) << 8 */
    mov  r25, r0
    clr  r24
6:  cpi  r27, 0x80
    cpc  r26, ZERO
    brne 7f
    movw \uL, r24              /* recip = 32768: s = d' */
    rjmp 8f
7:  mul  r25, r27              /* (d' * recip) >> 15: bytes 1..3 in uH:uL:r30 */
    movw \uL, r0
    mul  r24, r26
    mov  r30, r1
    mul  r25, r26
    add  r30, r0
    adc  \uL, r1
    adc  \uH, ZERO
    mul  r24, r27
    add  r30, r0
    adc  \uL, r1
    adc  \uH, ZERO
    lsl  r30
    rol  \uL
    rol  \uH
    brcs 9f                    /* >= 65536 */
8:  cpi  \uL, 0x01             /* min(s, 32768) */
    ldi  r30, 0x80
    cpc  \uH, r30
    brlo 10f
9:  ldi  \uL, 0x00
    ldi  \uH, 0x80
10:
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
 * r2..r15 kept). For the hand-written FPD step of fz_step_q15.c. Unsupported meshes jump to
 * fz_mesh_lookup_q15_c (which keeps r16, r17, r28, r29).
 * Cycles, counted (recip = 32768, shift >= 8, no scan step): entry checks 35, the two axes
 * 2 x 96 for mbits 8 (+ 4 per bucket shift below 8), the triangle about 140 (cell index 7,
 * diagonal bit 27, data pointer and the choice of the triangle 17, three corners 24, the
 * differences 9, FZ_MESH_TRI 54; the far anti-diagonal triangle 8 more): about 367 for
 * mbits 8 / 8. Measured on the golden vectors through fz_lookup_q15: 423 mean, 460 max.
 */
    .section .text.fz_mesh_lookup_q15_ns, "ax", @progbits
    .global fz_mesh_lookup_q15_ns
    .type fz_mesh_lookup_q15_ns, @function
fz_mesh_lookup_q15_ns:
    movw r28, r24              /* Y = m */
    ldd  r18, Y+M_ORDER        /* order 1 */
    dec  r18
    ldd  r19, Y+M_NX+1         /* nx, ny < 256 */
    or   r18, r19
    ldd  r19, Y+M_NY+1
    or   r18, r19
    brne 90f
    ldd  r18, Y+M_NX           /* nx, ny >= 3 (every shift <= 15) */
    cpi  r18, 3
    brlo 90f
    ldd  r18, Y+M_NY
    cpi  r18, 3
    brlo 90f
    ldd  r18, Y+M_X_MAP        /* both maps */
    ldd  r19, Y+M_X_MAP+1
    or   r18, r19
    breq 90f
    ldd  r18, Y+M_Y_MAP
    ldd  r19, Y+M_Y_MAP+1
    or   r18, r19
    brne 10f
90: FZ_JMP fz_mesh_lookup_q15_c
10: clr  ZERO
    subi r23, 0x80             /* biased counts */
    subi r21, 0x80
    FZ_MESH_AXIS r22, r23, r16, M_MBITS_X, M_NX, M_X_START, M_X_RECIP, M_X_SHIFT, M_X_MAP /* i r16, s r23:r22 */
    FZ_MESH_AXIS r20, r21, r18, M_MBITS_Y, M_NY, M_Y_START, M_Y_RECIP, M_Y_SHIFT, M_Y_MAP /* j r18, t r21:r20 */
    ldd  r19, Y+M_NX           /* k = j nx + i in r27:r26 */
    mul  r18, r19
    movw r26, r0
    add  r26, r16
    adc  r27, ZERO
    movw r24, r26              /* k' = k - j = j (nx - 1) + i: the diagonal bit */
    sub  r24, r18
    sbc  r25, ZERO
    mov  r16, r24
    andi r16, 7
    lsr  r25
    ror  r24
    lsr  r25
    ror  r24
    lsr  r25
    ror  r24
    ldd  r30, Y+M_DIAG
    ldd  r31, Y+M_DIAG+1
    add  r30, r24
    adc  r31, r25
    lpm  r18, Z                /* diag[k' >> 3] */
    ldi  r30, lo8(fz_mesh_avr_bit)
    ldi  r31, hi8(fz_mesh_avr_bit)
    add  r30, r16
    lpm  r16, Z
    and  r18, r16              /* Z flag: main diagonal */
    ldd  r30, Y+M_DATA         /* Z = &data[k] (A; B = A + 1, C = A + nx, D = C + 1) */
    ldd  r31, Y+M_DATA+1
    lsl  r26
    rol  r27
    add  r30, r26
    adc  r31, r27
    clr  r26                   /* the zero of the triangle part */
    mov  r27, r19              /* nx */
    tst  r18
    breq 12f
    rjmp 40f
12: cp   r22, r20              /* main diagonal: s >= t? */
    cpc  r23, r21
    brsh 13f
    rjmp 20f
13:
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
