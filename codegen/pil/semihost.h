/* Minimal ARM semihosting for the qemu tests: no libc. */
#ifndef PNEUCASCADE_SEMIHOST_H
#define PNEUCASCADE_SEMIHOST_H

#include <stdint.h>

/* Print a NUL-terminated string on the host (SYS_WRITE0). */
void semihost_write0(const char *text);
/* End the emulation: status 0 reports success to qemu, anything else failure (SYS_EXIT). */
void semihost_exit(int status);

#endif /* PNEUCASCADE_SEMIHOST_H */
