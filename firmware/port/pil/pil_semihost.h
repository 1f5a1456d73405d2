/* ARM semihosting (BKPT 0xAB) for the emulator-only image: its command line, a console, the host clock, exit codes. */
#ifndef PIL_SEMIHOST_H
#define PIL_SEMIHOST_H

#include <stddef.h>
#include <stdint.h>

/* Exit codes of the image (qemu-system-arm exits with them; bench/transport/qemu.py names them). */
#define PIL_EXIT_OK 0
#define PIL_EXIT_USAGE 2    /* bad command line or unknown material: one line on the console says which */
#define PIL_EXIT_FAULT 70   /* a CPU fault: the console has the fault registers */

/* The command line QEMU was given (-semihosting-config arg=...), into buf; 0 on success. */
int pil_semihost_cmdline(char *buf, size_t cap);
/* Writes a NUL-terminated string to the console (QEMU's stderr). */
void pil_semihost_write(const char *s);
/* Host time since the emulator started, in centiseconds (a wall clock for the grace wait and free-run pacing). */
uint32_t pil_semihost_clock_cs(void);
/* Ends the emulator with this exit code. */
void pil_semihost_exit(int code) __attribute__((noreturn));

/* Console formatting without printf (newlib nano has no float printf): a line assembled piece by piece. */
typedef struct {
    char buf[512];
    size_t len;
} pil_line_t;

void pil_line_str(pil_line_t *l, const char *s);
void pil_line_u32(pil_line_t *l, uint32_t v);
void pil_line_u64(pil_line_t *l, uint64_t v);
void pil_line_hex(pil_line_t *l, uint32_t v);   /* 0x%08x */
void pil_line_hex64(pil_line_t *l, uint64_t v); /* 16 hex digits: the exact bits of a double */
/* Writes the line with a newline and empties it. */
void pil_line_flush(pil_line_t *l);

#endif /* PIL_SEMIHOST_H */
