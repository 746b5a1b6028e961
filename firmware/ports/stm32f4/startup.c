/* Reset and the vector table.  Reset copies .data from flash, clears
 * .bss and calls main(); every interrupt without a handler lands in
 * Default_Handler, which waits for the watchdog (all outputs are then off
 * by the pins' reset state: the vent valve is normally open). */
#include <stdint.h>

extern uint32_t _sidata, _sdata, _edata, _sbss, _ebss, _estack;
int main(void);

void Reset_Handler(void);
void Default_Handler(void);
void SysTick_Handler(void);
void USART1_IRQHandler(void);
void EXTI_IRQHandler(void);

void Default_Handler(void)
{
    for (;;)
        ;
}

void Reset_Handler(void)
{
    uint32_t *src = &_sidata, *dst = &_sdata;
    while (dst < &_edata)
        *dst++ = *src++;
    for (dst = &_sbss; dst < &_ebss;)
        *dst++ = 0;
    main();
    for (;;)
        ;
}

#define N_IRQ 82
typedef void (*vector)(void);

/* Index = exception number: 16 core exceptions, then IRQ 0..81. */
__attribute__((section(".isr_vector"), used))
static const vector vectors[16 + N_IRQ] = {
    [0] = (vector)(uintptr_t)&_estack,
    [1] = Reset_Handler,
    [2] = Default_Handler,   /* NMI */
    [3] = Default_Handler,   /* HardFault */
    [4] = Default_Handler,   /* MemManage */
    [5] = Default_Handler,   /* BusFault */
    [6] = Default_Handler,   /* UsageFault */
    [11] = Default_Handler,  /* SVCall */
    [14] = Default_Handler,  /* PendSV */
    [15] = SysTick_Handler,
    [16 + 6] = EXTI_IRQHandler,   /* EXTI0 */
    [16 + 7] = EXTI_IRQHandler,   /* EXTI1 */
    [16 + 8] = EXTI_IRQHandler,   /* EXTI2 */
    [16 + 9] = EXTI_IRQHandler,   /* EXTI3 */
    [16 + 10] = EXTI_IRQHandler,  /* EXTI4 */
    [16 + 23] = EXTI_IRQHandler,  /* EXTI9_5 */
    [16 + 37] = USART1_IRQHandler,
    [16 + 40] = EXTI_IRQHandler,  /* EXTI15_10 */
};
