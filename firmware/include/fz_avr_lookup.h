/*
 * Internal to the fuzzygen core (not an API): the AVR lookup bodies as assembler macros, for
 * fz_table.c (fz_lookup_q15(), fz_lookup_q15_ns(), fz_lookup2_q15()) and for the hand-written
 * fz_step_q15() of fz_step_q15.c, which expands them in place. Including it emits the macro
 * definitions into the translation unit's assembly. Only for AVR cores with MUL,
 * without FZ_NO_ASM; fz_table.c describes the arithmetic.
 */
#ifndef FZ_AVR_LOOKUP_H
#define FZ_AVR_LOOKUP_H

#if !(defined(__AVR__) && defined(__AVR_HAVE_MUL__)) || defined(FZ_NO_ASM)
#error "fz_avr_lookup.h is internal to the AVR assembly of fz_table.c and fz_step_q15.c"
#endif

#if defined(__AVR_HAVE_JMP_CALL__)
#define FZ_AVR_JMP "jmp"
#define FZ_AVR_CALL "call"
#else
#define FZ_AVR_JMP "rjmp"
#define FZ_AVR_CALL "rcall"
#endif

/* the guard keeps the definitions single when -flto joins the units' assembly into one file */
__asm__(
    ".ifndef fz_avr_lookup_macros\n"
    ".set fz_avr_lookup_macros, 1\n"
    /* branch to lbl when the table at Z has a mesh (its mesh pointer, at Z+36, is not NULL);
     * r0 clobbered */
    ".macro FZ_IF_MESH lbl\n"
    "    ldd  r0, Z+36\n"
    "    tst  r0\n"
    "    brne \\lbl\n"
    "    ldd  r0, Z+37\n"
    "    tst  r0\n"
    "    brne \\lbl\n"
    ".endm\n"
    ".macro FZ_LERP_PRODUCT dL, dH, fL, fH\n"
    "    mulsu \\dH, \\fH\n"
    "    movw r16, r0\n"
    "    mul  \\dL, \\fL\n"
    "    ldi  r29, 0x80\n"
    "    add  r29, r1\n"
    "    adc  r16, r28\n"
    "    adc  r17, r28\n"
    "    mulsu \\dH, \\fL\n"
    "    sbc  r17, r28\n"
    "    add  r29, r0\n"
    "    adc  r16, r1\n"
    "    adc  r17, r28\n"
    "    mul  \\dL, \\fH\n"
    "    add  r29, r0\n"
    "    adc  r16, r1\n"
    "    adc  r17, r28\n"
    ".endm\n"
    ".macro FZ_LERP aL, aH, dL, dH, fL, fH\n"
    "    sub  \\dL, \\aL\n"
    "    sbc  \\dH, \\aH\n"
    "    brvc 1f\n"
    "    FZ_LERP_PRODUCT \\dL, \\dH, \\fL, \\fH\n"
    "    sbrs \\dH, 7\n"
    "    rjmp 6f\n"
    "    add  r16, \\fL\n"
    "    adc  r17, \\fH\n"
    "    rjmp 9f\n"
    "6:  sub  r16, \\fL\n"
    "    sbc  r17, \\fH\n"
    "    rjmp 9f\n"
    "1:  FZ_LERP_PRODUCT \\dL, \\dH, \\fL, \\fH\n"
    "9:  add  \\aL, r16\n"
    "    adc  \\aH, r17\n"
    ".endm\n"
    /* the value of one cell: Z at its top-left entry, the row step (2 nx - 4, < 256) in the
     * register step, fx r23:r22, fy r21:r20, r28 = 0 -> r25:r24 (top and bottom row along x,
     * then along y); r16..r19, r26, r27, r29, r30, r31, r0, r1 clobbered */
    ".macro FZ_CELL step\n"
    "    lpm  r26, Z+\n"
    "    lpm  r27, Z+\n"
    "    lpm  r18, Z+\n"
    "    lpm  r19, Z+\n"
    "    add  r30, \\step\n"
    "    adc  r31, r28\n"
    "    FZ_LERP r26, r27, r18, r19, r22, r23\n"
    "    movw r24, r26\n"          /* top */
    "    lpm  r26, Z+\n"
    "    lpm  r27, Z+\n"
    "    lpm  r18, Z+\n"
    "    lpm  r19, Z\n"
    "    FZ_LERP r26, r27, r18, r19, r22, r23\n"
    "    movw r18, r26\n"          /* bottom */
    "    FZ_LERP r24, r25, r18, r19, r20, r21\n"
    ".endm\n"
    /* the lookup with Z = t, r19:r18 = nx, r27:r26 = ny (both checked), x r23:r22, y r21:r20
     * -> r25:r24; r16, r17, r18..r31, r0 clobbered, r1 cleared */
    ".macro FZ_LOOKUP1\n"
    "    clr  r28\n"
    "    ldd  r24, Z+34\n"         /* data */
    "    ldd  r25, Z+35\n"
    "    subi r23, 0x80\n"         /* x + 32768 */
    "    subi r21, 0x80\n"         /* y + 32768 */
    "    dec  r26\n"               /* (y + 32768) * (ny - 1): iy in r31, fy in r21:r20 */
    "    mul  r21, r26\n"
    "    movw r30, r0\n"
    "    mul  r20, r26\n"
    "    mov  r20, r0\n"
    "    add  r30, r1\n"
    "    mov  r21, r30\n"
    "    adc  r31, r28\n"
    "    mov  r26, r18\n"          /* (x + 32768) * (nx - 1): ix in r17, fx in r23:r22 */
    "    dec  r26\n"
    "    mul  r23, r26\n"
    "    movw r16, r0\n"
    "    mul  r22, r26\n"
    "    mov  r22, r0\n"
    "    add  r16, r1\n"
    "    mov  r23, r16\n"
    "    adc  r17, r28\n"
    "    mul  r31, r18\n"          /* Z = data + 2 (iy nx + ix) */
    "    add  r0, r17\n"
    "    adc  r1, r28\n"
    "    lsl  r0\n"
    "    rol  r1\n"
    "    add  r0, r24\n"
    "    adc  r1, r25\n"
    "    movw r30, r0\n"
    "    mov  r24, r18\n"          /* r24 = 2 nx - 4 (< 256), from the end of row iy to row iy + 1 */
    "    lsl  r24\n"
    "    subi r24, 4\n"
    "    FZ_CELL r24\n"
    "    clr  r1\n"
    ".endm\n"
#if defined(FZ_Q15_MESH_ONLY)
    /* every table is a mesh (fz_table.c): FZ_LOOKUP1_NS is the call of fz_mesh_lookup_q15_ns on
     * t->mesh (t r25:r24, x r23:r22, y r21:r20 -> r25:r24; 9 cycles besides the mesh lookup), and
     * FZ_LOOKUP2 0 two calls of fz_mesh_lookup_q15 (the C ABI: r2..r17, r28, r29 kept, so b, x and
     * y wait in r3:r2, r7:r6, r17:r16; 27 cycles besides the two lookups); no uniform-grid code */
    ".macro FZ_LOOKUP1_NS\n"
    "    movw r30, r24\n"
    "    ldd  r24, Z+36\n"        /* t->mesh */
    "    ldd  r25, Z+37\n"
    "    " FZ_AVR_CALL " fz_mesh_lookup_q15_ns\n"
    ".endm\n"
    ".macro FZ_LOOKUP2 save\n"
    ".if \\save\n"
    ".error \"FZ_LOOKUP2 1: the uniform-grid fz_lookup2_q15 (not built with FZ_Q15_MESH_ONLY)\"\n"
    ".endif\n"
    "    movw r2, r22\n"          /* b */
    "    movw r6, r20\n"          /* x */
    "    movw r16, r18\n"         /* y */
    "    movw r30, r24\n"
    "    ldd  r24, Z+36\n"        /* a->mesh */
    "    ldd  r25, Z+37\n"
    "    movw r22, r20\n"
    "    movw r20, r18\n"
    "    " FZ_AVR_CALL " fz_mesh_lookup_q15\n"
    "    movw r4, r24\n"          /* a's result */
    "    movw r30, r2\n"
    "    ldd  r24, Z+36\n"        /* b->mesh */
    "    ldd  r25, Z+37\n"
    "    movw r22, r6\n"
    "    movw r20, r16\n"
    "    " FZ_AVR_CALL " fz_mesh_lookup_q15\n"
    ".endm\n"
#else
    /* FZ_LOOKUP1_NS: fz_lookup_q15_ns() inline: t r25:r24, x r23:r22, y r21:r20 -> r25:r24 */
    ".macro FZ_LOOKUP1_NS\n"
    "    movw r30, r24\n"          /* Z = t */
    "    FZ_IF_MESH 76f\n"         /* a mesh: fz_mesh_lookup_q15_ns (fz_mesh_avr.S) */
    "    ld   r18, Z\n"            /* nx */
    "    ldd  r19, Z+1\n"
    "    ldd  r26, Z+2\n"          /* ny */
    "    ldd  r27, Z+3\n"
    "    cpi  r18, 130\n"
    "    cpc  r19, r1\n"
    "    brsh 78f\n"
    "    cpi  r26, 130\n"
    "    cpc  r27, r1\n"
    "    brlo 77f\n"
    "78: " FZ_AVR_CALL " fz_lookup_q15_c\n"
    "    rjmp 79f\n"
    "76: ldd  r24, Z+36\n"        /* t->mesh */
    "    ldd  r25, Z+37\n"
    "    " FZ_AVR_CALL " fz_mesh_lookup_q15_ns\n"
    "    rjmp 79f\n"
    "77: FZ_LOOKUP1\n"
    "79:\n"
    ".endm\n"
    /* fz_lookup2_q15: a r25:r24, b r23:r22, x r21:r20, y r19:r18, out r17:r16. Cell and fractions
     * as above, once; the second table reads the same cell of its data (r7:r6) with the same
     * row step (r2). Different grids or larger tables go to the C. FZ_LOOKUP2 save: the
     * body, for save 1 with the results in out and the fallback restoring what the entry
     * saved, for save 0 with the results in r5:r4 and r25:r24; it clobbers r2..r7, r16, r17,
     * r28, r29 besides the call-clobbered registers. */
    ".macro FZ_LOOKUP2 save\n"
    ".if \\save\n"
    "    movw r4, r16\n"          /* out */
    ".endif\n"
    "    movw r2, r22\n"          /* b */
    "    movw r30, r22\n"
    "    ld   r16, Z\n"           /* b->nx */
    "    ldd  r17, Z+1\n"
    "    ldd  r28, Z+2\n"         /* b->ny */
    "    ldd  r29, Z+3\n"
    "    ldd  r6, Z+34\n"         /* b->data */
    "    ldd  r7, Z+35\n"
    "    movw r22, r20\n"         /* x */
    "    movw r20, r18\n"         /* y */
    "    FZ_IF_MESH 8f\n"         /* b is a mesh: the C */
    "    movw r30, r24\n"         /* Z = a */
    "    FZ_IF_MESH 8f\n"
    "    ld   r18, Z\n"           /* nx */
    "    ldd  r19, Z+1\n"
    "    ldd  r26, Z+2\n"         /* ny */
    "    ldd  r27, Z+3\n"
    "    cp   r18, r16\n"
    "    cpc  r19, r17\n"
    "    brne 8f\n"
    "    cp   r26, r28\n"
    "    cpc  r27, r29\n"
    "    brne 8f\n"
    "    cpi  r18, 130\n"
    "    cpc  r19, r1\n"
    "    brsh 8f\n"
    "    cpi  r26, 130\n"
    "    cpc  r27, r1\n"
    "    brlo 7f\n"
    "8:  movw r18, r20\n"         /* restore the arguments */
    "    movw r20, r22\n"
    "    movw r22, r2\n"
    ".if \\save\n"
    "    pop  r29\n"
    "    pop  r28\n"
    "    pop  r17\n"
    "    pop  r16\n"
    "    pop  r7\n"
    "    pop  r6\n"
    "    pop  r5\n"
    "    pop  r4\n"
    "    pop  r3\n"
    "    pop  r2\n"
    "    " FZ_AVR_JMP " fz_lookup2_q15_c\n"
    ".else\n"
    "    push r1\n"               /* the results via int16_t v[2] on the stack */
    "    push r1\n"
    "    push r1\n"
    "    push r1\n"
    "    in   r16, __SP_L__\n"
    "    in   r17, __SP_H__\n"
    "    subi r16, 0xFF\n"
    "    sbci r17, 0xFF\n"
    "    " FZ_AVR_CALL " fz_lookup2_q15_c\n"
    "    pop  r4\n"
    "    pop  r5\n"
    "    pop  r24\n"
    "    pop  r25\n"
    "    rjmp 79f\n"
    ".endif\n"
    "7:  clr  r28\n"
    "    ldd  r24, Z+34\n"        /* a->data */
    "    ldd  r25, Z+35\n"
    "    subi r23, 0x80\n"
    "    subi r21, 0x80\n"
    "    dec  r26\n"
    "    mul  r21, r26\n"
    "    movw r30, r0\n"
    "    mul  r20, r26\n"
    "    mov  r20, r0\n"
    "    add  r30, r1\n"
    "    mov  r21, r30\n"
    "    adc  r31, r28\n"
    "    mov  r26, r18\n"
    "    dec  r26\n"
    "    mul  r23, r26\n"
    "    movw r16, r0\n"
    "    mul  r22, r26\n"
    "    mov  r22, r0\n"
    "    add  r16, r1\n"
    "    mov  r23, r16\n"
    "    adc  r17, r28\n"
    "    mul  r31, r18\n"         /* 2 (iy nx + ix) */
    "    add  r0, r17\n"
    "    adc  r1, r28\n"
    "    lsl  r0\n"
    "    rol  r1\n"
    "    add  r6, r0\n"          /* the cell in b */
    "    adc  r7, r1\n"
    "    add  r0, r24\n"          /* the cell in a */
    "    adc  r1, r25\n"
    "    movw r30, r0\n"
    "    mov  r2, r18\n"         /* row step */
    "    lsl  r2\n"
    "    ldi  r24, 4\n"
    "    sub  r2, r24\n"
    "    FZ_CELL r2\n"
    ".if \\save\n"
    "    movw r30, r4\n"
    "    st   Z, r24\n"           /* out[0] */
    "    std  Z+1, r25\n"
    ".else\n"
    "    movw r4, r24\n"
    ".endif\n"
    "    movw r30, r6\n"
    "    FZ_CELL r2\n"
    ".if \\save\n"
    "    movw r30, r4\n"
    "    std  Z+2, r24\n"         /* out[1] */
    "    std  Z+3, r25\n"
    ".endif\n"
    "    clr  r1\n"
    "79:\n"
    ".endm\n"
#endif
    ".endif\n");

#endif
