/*
 * ATmega2560 golden-vector firmware (run under simavr by fuzzygen.targets.avr).
 *
 * fzt_data.h (written by the runner) holds the vectors and lookup probes in flash and names the
 * vehicle configurations. For each vector: fzt_apply(), fz_step_q15() and fz_step() each timed
 * with Timer1 (prescaler 1, overflows counted, so 32-bit cycle counts), fzt_collect(), and one
 * UART line "V index words... cycles_q15 cycles_float" in hex. Then one line per probe
 * "L index result cycles", the call overhead of empty functions with the same signatures
 * "E step lookup", and "D". Then sleep with interrupts off, which ends the simulation.
 */
#include <avr/interrupt.h>
#include <avr/io.h>
#include <avr/pgmspace.h>
#include <avr/sleep.h>
#include <string.h>

#include "fzt_harness.h"
#include "fzt_data.h"

static volatile uint16_t fzt_overflows;
#if defined(FZT_PROFILE)
/* Timer1 at the FZ_MARK points of fz_step_q15_avr.S (benchmarks/avr_step_profile.py) */
volatile uint16_t fzt_prof[16];
#endif

ISR(TIMER1_OVF_vect)
{
    fzt_overflows++;
}

static void fzt_putc(char c)
{
    while (!(UCSR0A & _BV(UDRE0))) {
    }
    UDR0 = (uint8_t)c;
}

static void fzt_hex(uint32_t v)
{
    static const char digits[] = "0123456789abcdef";
    uint8_t i;

    fzt_putc(' ');
    for (i = 0; i < 8u; ++i) {
        fzt_putc(digits[(uint8_t)(v >> 28)]);
        v <<= 4;
    }
}

static void fzt_timer_start(void)
{
    TCCR1B = 0;
    TCNT1 = 0;
    fzt_overflows = 0;
    TIFR1 = _BV(TOV1);
    TCCR1B = _BV(CS10);
}

static uint32_t fzt_timer_stop(void)
{
    uint16_t lo;
    uint16_t hi;

    lo = TCNT1;
    TCCR1B = 0;
    cli();
    hi = fzt_overflows;
    if (TIFR1 & _BV(TOV1)) {
        hi++;
        TIFR1 = _BV(TOV1);
    }
    sei();
    return ((uint32_t)hi << 16) | lo;
}

#if defined(FZT_OTHER_CFG)
/* tests/test_targets_avr.py: the step gets a copy of the configuration at another address (the
 * step specialised to the generated one, FZ_Q15_AVR_INC, must refuse it: FZ_ERR_CONFIG) */
static fz_vehicle_q15_t fzt_other_cfg;
#define FZT_STEP_CFG (&fzt_other_cfg)
#else
#define FZT_STEP_CFG (&FZT_VEHICLE_Q15)
#endif

int main(void)
{
    uint16_t k;
    uint8_t i;
    uint32_t c_q;
    uint32_t c_f;
    int16_t r;
    fz_status_t rc;
    int16_t probe[3];

    UCSR0A = _BV(U2X0); /* 2 Mbaud at 16 MHz */
    UBRR0 = 0;
    UCSR0B = _BV(TXEN0);
    UCSR0C = _BV(UCSZ01) | _BV(UCSZ00);
    TCCR1A = 0;
    TIMSK1 = _BV(TOIE1);
    sei();

#if defined(FZT_OTHER_CFG)
    fzt_other_cfg = FZT_VEHICLE_Q15;
#endif
    fzt_putc('S');
    fzt_hex(FZT_N_VECTORS);
    fzt_hex(FZT_N_PROBES);
    fzt_putc('\n');
    for (k = 0; k < FZT_N_VECTORS; ++k) {
        memcpy_PF(&fzt_vector, pgm_get_far_address(fzt_vector_words) + (uint32_t)k * sizeof(fzt_vector_t),
                  sizeof(fzt_vector_t));
        fzt_apply(&FZT_VEHICLE, &FZT_VEHICLE_Q15);
#if defined(FZT_PROFILE)
        for (i = 0; i < 16u; ++i) {
            fzt_prof[i] = 0;
        }
#endif
        fzt_timer_start();
        rc = fz_step_q15(FZT_STEP_CFG, &fzt_state_q15, &fzt_input_q15, &fzt_output_q15);
        c_q = fzt_timer_stop();
        fzt_timer_start();
        rc |= fz_step(&FZT_VEHICLE, &fzt_state, &fzt_input, &fzt_output);
        c_f = fzt_timer_stop();
        fzt_collect();
        fzt_putc('V');
        fzt_hex(k);
        for (i = 0; i < FZT_RESULT_WORDS; ++i) {
            fzt_hex(fzt_result.w[i]);
        }
        fzt_hex(c_q);
        fzt_hex(c_f);
        fzt_hex((uint32_t)rc);
        fzt_putc('\n');
#if defined(FZT_PROFILE)
        fzt_putc('P');
        for (i = 0; i < 16u; ++i) {
            fzt_hex(fzt_prof[i]);
        }
        fzt_putc('\n');
#endif
    }
    for (k = 0; k < FZT_N_PROBES; ++k) {
        memcpy_PF(probe, pgm_get_far_address(fzt_probe_words) + (uint32_t)k * sizeof probe, sizeof probe);
        fzt_timer_start();
        r = fz_lookup_q15(fzt_tables[probe[0]], probe[1], probe[2]);
        c_q = fzt_timer_stop();
        fzt_putc('L');
        fzt_hex(k);
        fzt_hex((uint32_t)(int32_t)r);
        fzt_hex(c_q);
        fzt_putc('\n');
    }
    fzt_timer_start();
    rc = fzt_empty_step(&FZT_VEHICLE_Q15, &fzt_state_q15, &fzt_input_q15, &fzt_output_q15);
    c_q = fzt_timer_stop();
    fzt_timer_start();
    r = fzt_empty_lookup(fzt_tables[probe[0]], probe[1], probe[2]);
    c_f = fzt_timer_stop();
    fzt_putc('E');
    fzt_hex(c_q);
    fzt_hex(c_f);
    fzt_hex((uint32_t)rc + (uint32_t)(uint16_t)r);
    fzt_putc('\n');
    fzt_putc('D');
    fzt_putc('\n');
    while (!(UCSR0A & _BV(TXC0))) {
    }
    cli();
    sleep_enable();
    sleep_cpu();
    for (;;) {
    }
}
