"""Building and running the C core on MCU instruction sets: golden vectors, builds for
ATmega2560 / Cortex-M4F / Cortex-M0+, simavr and Unicorn runners, measurements (docs/targets.md).
The fixed-point configuration the integer step runs on is derived in :mod:`fuzzygen.fixed`."""
