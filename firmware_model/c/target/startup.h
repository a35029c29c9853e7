/* Symbols of the linker script an386.ld and the harness's fault exit code. */
#ifndef TARGET_STARTUP_H
#define TARGET_STARTUP_H

#include <stdint.h>

/* QEMU exit status when the core takes a fault (HardFault, MemManage, BusFault, ...) */
#define TARGET_EXIT_FAULT 70u

/* Addresses only (arrays of unknown size): the regions are measured as address
 * differences, never by comparing pointers into different objects. */
extern uint32_t _sidata[]; /* load address of .data in code memory */
extern uint32_t _sdata[];
extern uint32_t _edata[];
extern uint32_t _sbss[];
extern uint32_t _ebss[];
extern uint32_t _estack[];      /* initial stack pointer: top of data SRAM */
extern uint32_t _stack_limit[]; /* lowest address of the stack region */

/* Words between two linker-script addresses. */
#define TARGET_WORDS_BETWEEN(lo, hi) (((uintptr_t)(hi) - (uintptr_t)(lo)) / sizeof(uint32_t))

int main(void);

#endif
