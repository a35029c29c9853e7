/* Memory map of QEMU's mps2-an386 (Cortex-M4), hw/arm/mps2.c:
 *   0x00000000 .. 0x003FFFFF  ZBT SSRAM1, 4 MiB: code (the image QEMU loads; "flash" here)
 *   0x20000000 .. 0x203FFFFF  ZBT SSRAM2/3, 4 MiB: data, bss, stack
 * The vector table sits at 0x0 (VTOR reset value); the reset handler copies .data from
 * its load address in code memory and zeroes .bss (startup.c). */
MEMORY
{
    FLASH (rx) : ORIGIN = 0x00000000, LENGTH = 4M
    RAM (rwx)  : ORIGIN = 0x20000000, LENGTH = 4M
}

TARGET_STACK_SIZE_BYTES = 64K;

ENTRY(Reset_Handler)

SECTIONS
{
    .vectors :
    {
        KEEP(*(.vectors))
    } > FLASH

    .text :
    {
        *(.text .text.*)
        *(.glue_7 .glue_7t .vfp11_veneer .v4_bx)
    } > FLASH

    .rodata :
    {
        . = ALIGN(4);
        *(.rodata .rodata.*)
        . = ALIGN(4);
    } > FLASH

    .ARM.exidx :
    {
        *(.ARM.exidx* .gnu.linkonce.armexidx.*)
    } > FLASH

    .data :
    {
        . = ALIGN(4);
        _sdata = .;
        *(.data .data.*)
        . = ALIGN(4);
        _edata = .;
    } > RAM AT > FLASH
    _sidata = LOADADDR(.data);

    .bss (NOLOAD) :
    {
        . = ALIGN(4);
        _sbss = .;
        *(.bss .bss.* COMMON)
        . = ALIGN(4);
        _ebss = .;
    } > RAM

    _estack = ORIGIN(RAM) + LENGTH(RAM);
    _stack_limit = _estack - TARGET_STACK_SIZE_BYTES;
    ASSERT(_ebss <= _stack_limit, "data + bss overlap the stack")

    /DISCARD/ : { *(.ARM.attributes.discard) }
}
