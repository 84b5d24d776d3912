/* Cortex-M4F start-up for the qemu tests: vector table, .data copy, .bss clear, FPU enable. */
#include <stdint.h>

#include "semihost.h"

extern uint32_t __data_start__, __data_end__, __data_load__, __bss_start__, __bss_end__, __stack_top__;
int main(void);
void Reset_Handler(void);
void Fault_Handler(void);

#define SCB_CPACR (*(volatile uint32_t *)0xE000ED88u)

void Reset_Handler(void)
{
    const uint32_t *src = &__data_load__;
    uint32_t *dst;
    for (dst = &__data_start__; dst < &__data_end__; ++dst) {
        *dst = *src++;
    }
    for (dst = &__bss_start__; dst < &__bss_end__; ++dst) {
        *dst = 0u;
    }
    SCB_CPACR |= (0xFu << 20); /* full access to CP10 and CP11: the FPU */
    __asm__ volatile("dsb\n\tisb" ::: "memory");
    semihost_exit(main());
}

void Fault_Handler(void)
{
    semihost_write0("fault\n");
    semihost_exit(1);
}

/* Initial stack pointer, reset and the fault handlers (NMI, HardFault, MemManage, BusFault, UsageFault). */
__attribute__((section(".vectors"), used)) static void (*const vector_table[8])(void) = {
    (void (*)(void))(uintptr_t)&__stack_top__, Reset_Handler, Fault_Handler, Fault_Handler,
    Fault_Handler, Fault_Handler, Fault_Handler, 0,
};
