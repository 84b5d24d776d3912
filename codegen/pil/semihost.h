/* Minimal ARM semihosting for qemu (the open-loop replay tests and processor-in-the-loop): no libc. */
#ifndef PNEUCASCADE_SEMIHOST_H
#define PNEUCASCADE_SEMIHOST_H

#include <stdint.h>

/* Print a NUL-terminated string on the host (SYS_WRITE0). */
void semihost_write0(const char *text);
/* End the emulation: status 0 reports success to qemu, anything else failure (SYS_EXIT). */
void semihost_exit(int status);

/* Open the host console ":tt" for reading (mode 0) or writing (mode 4); returns a handle or -1 (SYS_OPEN). */
int32_t semihost_open_console(uint32_t mode);
/* Read exactly `n` bytes from `handle` into `buf` (SYS_READ, repeated); returns 0, or -1 at end of input. */
int semihost_read_all(int32_t handle, void *buf, uint32_t n);
/* Write `n` bytes (SYS_WRITE); returns 0, or -1 when the host took fewer. */
int semihost_write(int32_t handle, const void *buf, uint32_t n);

#endif /* PNEUCASCADE_SEMIHOST_H */
