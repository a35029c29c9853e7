/* ARM semihosting (bkpt 0xAB on M-profile): the few host calls the QEMU harness needs.
 *
 * Every call traps into the emulator (-semihosting-config enable=on,target=native);
 * on a target without a debugger attached the bkpt would fault, so these calls
 * belong to the test harness only, never to the firmware.
 */
#ifndef TARGET_SEMIHOST_H
#define TARGET_SEMIHOST_H

#include <stddef.h>
#include <stdint.h>

/* SYS_OPEN modes (ISO C fopen modes by index) */
#define SH_MODE_READ_BINARY 1u  /* "rb" */
#define SH_MODE_WRITE_BINARY 5u /* "wb" */

/* A host file handle, or -1 on failure. */
int32_t sh_open(const char *path, uint32_t mode);
/* 0 when all len_bytes were read; else the number NOT read (0 < n <= len_bytes at EOF). */
uint32_t sh_read(int32_t handle, void *buf, uint32_t len_bytes);
/* 0 when all len_bytes were written; else the number NOT written. */
uint32_t sh_write(int32_t handle, const void *buf, uint32_t len_bytes);
int32_t sh_close(int32_t handle);
/* Writes a NUL-terminated string to the host console (stderr of QEMU's process). */
void sh_write0(const char *text);
/* Ends the emulation with exit_code as QEMU's process exit status (SYS_EXIT_EXTENDED). */
void sh_exit(uint32_t exit_code) __attribute__((noreturn));

#endif
