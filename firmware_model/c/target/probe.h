/* Instruction-count probes with a known count (known_loop.S) and their call sites
 * (probe.c), built the way target_step.h builds the call site of ecu_step: one bl per
 * wrapper, work after it, so the instruction after the bl is the return address. */
#ifndef TARGET_PROBE_H
#define TARGET_PROBE_H

#include <stdint.h>

/* known_loop(n) executes 7 n + 3 instructions, known_nested(n) 14 n + 13 (two calls
 * of known_loop plus 7 of its own); n >= 1. They return n and 2 n. */
uint32_t target_known_loop(uint32_t n);
uint32_t target_known_nested(uint32_t n);

/* Calls of the probes so far (counted after each call). */
extern volatile uint32_t target_probe_calls;

uint32_t target_probe_loop(uint32_t n);
uint32_t target_probe_nested(uint32_t n);

#endif
