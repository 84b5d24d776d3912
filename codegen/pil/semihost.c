/* ARM semihosting calls (bkpt 0xAB, operation in r0, argument in r1). */
#include "semihost.h"

#define SYS_OPEN 0x01u
#define SYS_WRITE 0x05u
#define SYS_READ 0x06u
#define SYS_WRITE0 0x04u
#define SYS_EXIT 0x18u
#define ADP_STOPPED_APPLICATION_EXIT 0x20026u
#define ADP_STOPPED_RUNTIME_ERROR 0x20023u

static uint32_t semihost_call(uint32_t op, uint32_t arg)
{
    register uint32_t r0 __asm__("r0") = op;
    register uint32_t r1 __asm__("r1") = arg;
    __asm__ volatile("bkpt 0xAB" : "+r"(r0) : "r"(r1) : "memory");
    return r0;
}

void semihost_write0(const char *text)
{
    (void)semihost_call(SYS_WRITE0, (uint32_t)(uintptr_t)text);
}

int32_t semihost_open_console(uint32_t mode)
{
    static const char name[] = ":tt";
    uint32_t block[3];
    block[0] = (uint32_t)(uintptr_t)name;
    block[1] = mode;
    block[2] = 3u; /* strlen(":tt") */
    return (int32_t)semihost_call(SYS_OPEN, (uint32_t)(uintptr_t)block);
}

int semihost_read_all(int32_t handle, void *buf, uint32_t n)
{
    uint8_t *p = (uint8_t *)buf;
    while (n > 0u) {
        uint32_t block[3];
        uint32_t left;
        block[0] = (uint32_t)handle;
        block[1] = (uint32_t)(uintptr_t)p;
        block[2] = n;
        left = semihost_call(SYS_READ, (uint32_t)(uintptr_t)block); /* bytes NOT read */
        if (left >= n) return -1;                                  /* nothing read: end of input */
        p += n - left;
        n = left;
    }
    return 0;
}

int semihost_write(int32_t handle, const void *buf, uint32_t n)
{
    uint32_t block[3];
    block[0] = (uint32_t)handle;
    block[1] = (uint32_t)(uintptr_t)buf;
    block[2] = n;
    return semihost_call(SYS_WRITE, (uint32_t)(uintptr_t)block) == 0u ? 0 : -1;
}

void semihost_exit(int status)
{
    (void)semihost_call(SYS_EXIT, status == 0 ? ADP_STOPPED_APPLICATION_EXIT : ADP_STOPPED_RUNTIME_ERROR);
    for (;;) {
    }
}
