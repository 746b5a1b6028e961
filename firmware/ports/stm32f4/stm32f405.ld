/* STM32F405: 1 MiB flash at 0x08000000, 128 KiB SRAM1+SRAM2 at 0x20000000
 * (the 64 KiB CCM is unused: DMA cannot reach it).  The firmware's own
 * budget is smaller (128 KiB flash, 32 KiB RAM), checked after the link. */
ENTRY(Reset_Handler)

MEMORY
{
    FLASH (rx) : ORIGIN = 0x08000000, LENGTH = 1024K
    RAM (rwx)  : ORIGIN = 0x20000000, LENGTH = 128K
}

STACK_SIZE = 4K;

SECTIONS
{
    .isr_vector : { KEEP(*(.isr_vector)) } > FLASH
    .text : {
        *(.text*)
        *(.rodata*)
        . = ALIGN(4);
    } > FLASH
    .ARM.exidx : { *(.ARM.exidx*) } > FLASH
    _sidata = LOADADDR(.data);
    .data : {
        _sdata = .;
        *(.data*)
        . = ALIGN(4);
        _edata = .;
    } > RAM AT > FLASH
    .bss (NOLOAD) : {
        _sbss = .;
        *(.bss*)
        *(COMMON)
        . = ALIGN(4);
        _ebss = .;
    } > RAM
    /* The stack counts against the RAM budget like any other RAM. */
    .stack (NOLOAD) : {
        . = ALIGN(8);
        . = . + STACK_SIZE;
        _estack = .;
    } > RAM
}
