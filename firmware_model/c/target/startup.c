/* Cortex-M4 start-up for QEMU mps2-an386: vector table, reset handler, fault exit. */
#include "semihost.h"
#include "startup.h"

typedef void (*target_handler_t)(void);

typedef struct {
    uint32_t *initial_sp;
    target_handler_t handlers[15]; /* Reset .. SysTick (ARMv7-M exceptions 1..15) */
} target_vector_table_t;

void Reset_Handler(void);
void Fault_Handler(void);

void Reset_Handler(void)
{
    const uintptr_t data_words = TARGET_WORDS_BETWEEN(_sdata, _edata);
    const uintptr_t bss_words = TARGET_WORDS_BETWEEN(_sbss, _ebss);
    uintptr_t i;
    for (i = 0u; i < data_words; i++) {
        _sdata[i] = _sidata[i];
    }
    for (i = 0u; i < bss_words; i++) {
        _sbss[i] = 0u;
    }
    sh_exit((uint32_t)main());
}

/* Every exception other than reset: the harness has no interrupts enabled, so any
 * exception is a fault (or a stray NMI); report it and stop the emulation. */
void Fault_Handler(void)
{
    sh_write0("target: fault exception\n");
    sh_exit(TARGET_EXIT_FAULT);
}

__attribute__((section(".vectors"), used))
const target_vector_table_t target_vector_table = {
    _estack,
    {
        Reset_Handler, Fault_Handler, Fault_Handler, Fault_Handler, Fault_Handler,
        Fault_Handler, 0, 0, 0, 0, Fault_Handler, Fault_Handler, 0, Fault_Handler,
        Fault_Handler,
    },
};
