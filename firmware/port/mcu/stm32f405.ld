/* STM32F405RG: 1 MiB flash, 128 KiB SRAM (the 64 KiB CCM is unused). Two stacks at the bottom of the SRAM: the
   main loop runs on the process stack (PSP, ._stack), right at the start of RAM, so an overflow runs off into
   reserved space and faults instead of silently overwriting .data and .bss; interrupts and the fault handler run on
   the main stack (MSP, ._hstack) above it, so a fault is still handled when the process stack is gone
   (mcu_fault.c). Reset_Handler paints both; the images measure the high-water marks (port/pil). */
ENTRY(Reset_Handler)

MEMORY
{
  FLASH (rx)  : ORIGIN = 0x08000000, LENGTH = 1024K
  RAM   (rwx) : ORIGIN = 0x20000000, LENGTH = 128K
}

/* 8 KiB unless the image says otherwise (-Wl,--defsym=_stack_size=...): fin_frame_encode_msg keeps a payload on it.
   The handler stack holds the interrupt handlers and the fault report (which encodes two frames). */
_stack_size = DEFINED(_stack_size) ? _stack_size : 0x2000;
_hstack_size = DEFINED(_hstack_size) ? _hstack_size : 0x800;
_sram = ORIGIN(RAM);
_eram = ORIGIN(RAM) + LENGTH(RAM);

SECTIONS
{
  .isr_vector : { KEEP(*(.isr_vector)) } > FLASH
  .text : { *(.text*) *(.rodata*) KEEP(*(.init)) KEEP(*(.fini)) . = ALIGN(4); } > FLASH
  .ARM.exidx : { *(.ARM.exidx*) } > FLASH
  ._stack (NOLOAD) : { . = ALIGN(8); _sstack = .; . = . + _stack_size; . = ALIGN(8); _estack = .; } > RAM
  ._hstack (NOLOAD) : { . = ALIGN(8); _shstack = .; . = . + _hstack_size; . = ALIGN(8); _ehstack = .; } > RAM
  _sidata = LOADADDR(.data);
  .data : { _sdata = .; *(.data*) . = ALIGN(4); _edata = .; } > RAM AT > FLASH
  .bss (NOLOAD) : { _sbss = .; *(.bss*) *(COMMON) . = ALIGN(4); _ebss = .; } > RAM
  /* No heap is used; newlib's snprintf (host_config.c in the PIL image) merely links malloc, whose sbrk needs this. */
  PROVIDE(end = _ebss);
}
