/* BBC micro:bit v1, nRF51822 (QEMU `-machine microbit`): Cortex-M0. */
MEMORY
{
  FLASH : ORIGIN = 0x00000000, LENGTH = 256K
  RAM   : ORIGIN = 0x20000000, LENGTH = 16K
}
