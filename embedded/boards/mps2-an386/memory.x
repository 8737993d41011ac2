/* Arm MPS2 with the AN386 image (QEMU `-machine mps2-an386`): Cortex-M4F. */
MEMORY
{
  FLASH : ORIGIN = 0x00000000, LENGTH = 4M
  RAM   : ORIGIN = 0x20000000, LENGTH = 4M
}
