/* Instruction-count probes with a known count, in Thumb-2 assembly so the compiler
 * cannot change them. An IT block is inside the loop: its IT and both conditional
 * instructions (one of which fails its condition) each count as executed, as on the
 * Cortex-M4 where a failed conditional instruction still takes its issue cycle.
 *
 * target_known_loop(n), n >= 1: 1 + 7 n + 2 instructions, returns n.
 * target_known_nested(n), n >= 1: push, mov, bl, loop, mov, bl, loop, pop
 *   = 7 + 2 (7 n + 3) = 14 n + 13 instructions (callees included), returns 2 n. */
    .syntax unified
    .cpu cortex-m4
    .thumb
    .text

    .global target_known_loop
    .type target_known_loop, %function
    .thumb_func
target_known_loop:
    movs r1, #0
1:  adds r1, r1, #1
    cmp r1, #2
    ite eq
    addeq r2, r2, #1
    addne r3, r3, #1
    subs r0, r0, #1
    bne 1b
    mov r0, r1
    bx lr
    .size target_known_loop, . - target_known_loop

    .global target_known_nested
    .type target_known_nested, %function
    .thumb_func
target_known_nested:
    push {r4, lr}
    mov r4, r0
    bl target_known_loop
    mov r0, r4
    bl target_known_loop
    lsls r0, r0, #1
    pop {r4, pc}
    .size target_known_nested, . - target_known_nested
