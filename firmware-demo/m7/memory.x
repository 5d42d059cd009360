/* STM32F746 (TurtleBot3 OpenCR): 1 MiB flash, 320 KiB SRAM (DTCM 64 K + SRAM1 240 K + SRAM2 16 K,
 * contiguous from 0x2000_0000). The sizes are the F746's, so the link fails if the firmware would
 * not fit the chip.
 *
 * The origins are chosen for QEMU's `mps2-an500` (the only Cortex-M7 machine Debian's
 * qemu-system-arm has), whose map has ZBT SSRAM1 (4 MiB) at 0x0000_0000 and ZBT SSRAM2&3 (4 MiB)
 * at 0x2000_0000 (hw/arm/mps2.c). RAM sits where the F746's does. The F746's flash is at
 * 0x0800_0000 (also reachable at 0x0020_0000 through the ITCM); QEMU has nothing there, so FLASH
 * starts at 0x0, where the M7 reads its reset vector table (VTOR = 0). For the real chip, only
 * FLASH's ORIGIN changes. */
MEMORY
{
  FLASH : ORIGIN = 0x00000000, LENGTH = 1024K
  RAM   : ORIGIN = 0x20000000, LENGTH = 320K
}
