/* QEMU's MPS2-AN386 maps 4 MiB of code RAM at 0 and 4 MiB of data RAM at 0x20000000; the regions
   are cut to the project's budget (flash <= 256 KiB, RAM <= 64 KiB) so that the link fails when
   the firmware outgrows it. The nRF52840 (1 MiB flash at 0, 256 KiB RAM at 0x20000000) holds the
   same layout: its build uses no SoftDevice and probe-rs flashes it from address 0. */
MEMORY
{
  FLASH : ORIGIN = 0x00000000, LENGTH = 256K
  RAM   : ORIGIN = 0x20000000, LENGTH = 64K
}
