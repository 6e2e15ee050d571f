/* STM32H7B3LI: 2 MiB flash (bank 1 + 2 contiguous at 0x08000000); RAM is the 1 MiB AXI SRAM at
   0x24000000, which the LTDC reads the frame buffer from (DTCM is CPU-only). */
MEMORY
{
  FLASH : ORIGIN = 0x08000000, LENGTH = 2048K
  RAM   : ORIGIN = 0x24000000, LENGTH = 1024K
}
