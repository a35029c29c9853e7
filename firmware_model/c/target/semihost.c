/* ARM semihosting calls: operation in r0, argument block pointer in r1, result in r0. */
#include "semihost.h"

#define SYS_OPEN 0x01u
#define SYS_CLOSE 0x02u
#define SYS_WRITE0 0x04u
#define SYS_WRITE 0x05u
#define SYS_READ 0x06u
#define SYS_EXIT_EXTENDED 0x20u
#define ADP_STOPPED_APPLICATION_EXIT 0x20026u

static uint32_t sh_call(uint32_t op, const void *arg_block)
{
    register uint32_t r0 __asm__("r0") = op;
    register const void *r1 __asm__("r1") = arg_block;
    __asm__ volatile("bkpt 0xAB" : "+r"(r0) : "r"(r1) : "memory");
    return r0;
}

static uint32_t strlen_bytes(const char *text)
{
    uint32_t n = 0u;
    while (text[n] != '\0') {
        n++;
    }
    return n;
}

int32_t sh_open(const char *path, uint32_t mode)
{
    const uint32_t block[3] = {(uint32_t)(uintptr_t)path, mode, strlen_bytes(path)};
    return (int32_t)sh_call(SYS_OPEN, block);
}

uint32_t sh_read(int32_t handle, void *buf, uint32_t len_bytes)
{
    const uint32_t block[3] = {(uint32_t)handle, (uint32_t)(uintptr_t)buf, len_bytes};
    return sh_call(SYS_READ, block);
}

uint32_t sh_write(int32_t handle, const void *buf, uint32_t len_bytes)
{
    const uint32_t block[3] = {(uint32_t)handle, (uint32_t)(uintptr_t)buf, len_bytes};
    return sh_call(SYS_WRITE, block);
}

int32_t sh_close(int32_t handle)
{
    const uint32_t block[1] = {(uint32_t)handle};
    return (int32_t)sh_call(SYS_CLOSE, block);
}

void sh_write0(const char *text)
{
    (void)sh_call(SYS_WRITE0, text);
}

void sh_exit(uint32_t exit_code)
{
    const uint32_t block[2] = {ADP_STOPPED_APPLICATION_EXIT, exit_code};
    (void)sh_call(SYS_EXIT_EXTENDED, block);
    for (;;) {
    }
}
