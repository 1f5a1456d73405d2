/* ARM semihosting (BKPT 0xAB) for the emulator-only image: its command line, a console, the host clock, exit codes. */
#include "pil_semihost.h"

#define SYS_WRITE0 0x04u
#define SYS_CLOCK 0x10u
#define SYS_GET_CMDLINE 0x15u
#define SYS_EXIT_EXTENDED 0x20u
#define ADP_STOPPED_APPLICATION_EXIT 0x20026u

static uint32_t call(uint32_t op, const void *arg)
{
    register uint32_t r0 __asm("r0") = op;
    register const void *r1 __asm("r1") = arg;
    __asm volatile("bkpt 0xab" : "+r"(r0) : "r"(r1) : "memory");
    return r0;
}

int pil_semihost_cmdline(char *buf, size_t cap)
{
    struct {
        char *buf;
        uint32_t len;
    } block = {buf, (uint32_t)cap};
    if (cap == 0) return -1;
    buf[0] = '\0';
    return call(SYS_GET_CMDLINE, &block) == 0 ? 0 : -1;
}

void pil_semihost_write(const char *s) { call(SYS_WRITE0, s); }

uint32_t pil_semihost_clock_cs(void) { return call(SYS_CLOCK, 0); }

void pil_semihost_exit(int code)
{
    const uint32_t block[2] = {ADP_STOPPED_APPLICATION_EXIT, (uint32_t)code};
    call(SYS_EXIT_EXTENDED, block);
    for (;;) {
    }
}

void pil_line_str(pil_line_t *l, const char *s)
{
    while (*s && l->len + 1 < sizeof l->buf) l->buf[l->len++] = *s++;
    l->buf[l->len] = '\0';
}

void pil_line_u64(pil_line_t *l, uint64_t v)
{
    char tmp[21];
    int n = 0;
    do {
        tmp[n++] = (char)('0' + (int)(v % 10u));
        v /= 10u;
    } while (v && n < 20);
    char out[21];
    for (int i = 0; i < n; i++) out[i] = tmp[n - 1 - i];
    out[n] = '\0';
    pil_line_str(l, out);
}

void pil_line_u32(pil_line_t *l, uint32_t v) { pil_line_u64(l, v); }

static void hex_digits(pil_line_t *l, uint64_t v, int digits)
{
    char out[17];
    for (int i = 0; i < digits; i++) out[i] = "0123456789abcdef"[(v >> (4 * (digits - 1 - i))) & 0xFu];
    out[digits] = '\0';
    pil_line_str(l, out);
}

void pil_line_hex(pil_line_t *l, uint32_t v)
{
    pil_line_str(l, "0x");
    hex_digits(l, v, 8);
}

void pil_line_hex64(pil_line_t *l, uint64_t v) { hex_digits(l, v, 16); }

void pil_line_flush(pil_line_t *l)
{
    pil_line_str(l, "\n");
    pil_semihost_write(l->buf);
    l->len = 0;
    l->buf[0] = '\0';
}
