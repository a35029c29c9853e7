/* Test-vector harness: runs ecu_init then ecu_step once per cycle of the input file and
 * writes every cycle's tx frames (vector_format.h) through semihosting. */
#include <stddef.h>
#include <stdint.h>

#include "ecu.h"
#include "semihost.h"
#include "startup.h"
#include "target_step.h"
#include "vector_format.h"

#define IO_BUFFER_BYTES 4096u
#define STACK_PAINT_WORD 0xC5C5C5C5u

typedef struct {
    int32_t handle;
    uint8_t buf[IO_BUFFER_BYTES];
    uint32_t len_bytes;
    uint32_t pos_bytes;
} reader_t;

typedef struct {
    int32_t handle;
    uint8_t buf[IO_BUFFER_BYTES];
    uint32_t len_bytes;
    int failed;
} writer_t;

static reader_t g_in;
static writer_t g_out;
static ecu_state_t g_state;
static can_frame_t g_rx[TARGET_MAX_RX_FRAMES];
static can_frame_t g_tx[ECU_MAX_TX_FRAMES];

/* 0 and the next n bytes in dst, or -1 at the end of the file */
static int read_bytes(reader_t *r, uint8_t *dst, uint32_t n)
{
    uint32_t i;
    for (i = 0u; i < n; i++) {
        if (r->pos_bytes == r->len_bytes) {
            const uint32_t missing = sh_read(r->handle, r->buf, IO_BUFFER_BYTES);
            r->len_bytes = IO_BUFFER_BYTES - missing;
            r->pos_bytes = 0u;
            if (r->len_bytes == 0u) {
                return -1;
            }
        }
        dst[i] = r->buf[r->pos_bytes];
        r->pos_bytes++;
    }
    return 0;
}

static uint32_t le32(const uint8_t *b)
{
    return (uint32_t)b[0] | ((uint32_t)b[1] << 8) | ((uint32_t)b[2] << 16) |
           ((uint32_t)b[3] << 24);
}

static void put_le32(uint8_t *b, uint32_t v)
{
    b[0] = (uint8_t)(v & 0xFFu);
    b[1] = (uint8_t)((v >> 8) & 0xFFu);
    b[2] = (uint8_t)((v >> 16) & 0xFFu);
    b[3] = (uint8_t)((v >> 24) & 0xFFu);
}

static void flush(writer_t *w)
{
    if (w->len_bytes > 0u && sh_write(w->handle, w->buf, w->len_bytes) != 0u) {
        w->failed = 1;
    }
    w->len_bytes = 0u;
}

static void write_bytes(writer_t *w, const uint8_t *src, uint32_t n)
{
    uint32_t i;
    for (i = 0u; i < n; i++) {
        if (w->len_bytes == IO_BUFFER_BYTES) {
            flush(w);
        }
        w->buf[w->len_bytes] = src[i];
        w->len_bytes++;
    }
}

static void write_header(writer_t *w, const char *magic, uint32_t a, uint32_t b)
{
    uint8_t word[4];
    write_bytes(w, (const uint8_t *)magic, 4u);
    put_le32(word, a);
    write_bytes(w, word, 4u);
    put_le32(word, b);
    write_bytes(w, word, 4u);
}

/* 0 and the frame, or -1 for a short file or a frame outside classic 11-bit CAN */
static int read_frame(reader_t *r, can_frame_t *f)
{
    uint8_t raw[TARGET_FRAME_BYTES];
    uint32_t i;
    if (read_bytes(r, raw, TARGET_FRAME_BYTES) != 0) {
        return -1;
    }
    f->id = le32(raw);
    f->dlc = raw[4];
    for (i = 0u; i < 8u; i++) {
        f->data[i] = raw[5u + i];
    }
    return (f->id <= TARGET_MAX_CAN_ID && f->dlc <= TARGET_MAX_DLC) ? 0 : -1;
}

static void write_frame(writer_t *w, const can_frame_t *f)
{
    uint8_t raw[TARGET_FRAME_BYTES];
    uint32_t i;
    put_le32(raw, f->id);
    raw[4] = f->dlc;
    for (i = 0u; i < 8u; i++) {
        raw[5u + i] = f->data[i];
    }
    write_bytes(w, raw, TARGET_FRAME_BYTES);
}

/* Fill the free stack below this function's frame with STACK_PAINT_WORD. */
static void paint_stack(void)
{
    uint32_t sp;
    volatile uint32_t *const limit = _stack_limit;
    uintptr_t i;
    uintptr_t words;
    __asm__ volatile("mov %0, sp" : "=r"(sp));
    words = TARGET_WORDS_BETWEEN(limit, sp);
    for (i = 0u; i < words; i++) {
        limit[i] = STACK_PAINT_WORD;
    }
}

/* Lowest stack address written since paint_stack. */
static uint32_t lowest_stack_written(void)
{
    const volatile uint32_t *const limit = _stack_limit;
    uintptr_t i = 0u;
    while (limit[i] == STACK_PAINT_WORD) {
        i++;
    }
    return (uint32_t)((uintptr_t)_stack_limit + i * sizeof(uint32_t));
}

static uint32_t run(uint32_t n_cycles)
{
    uint32_t k;
    for (k = 0u; k < n_cycles; k++) {
        uint8_t n_rx = 0u;
        uint8_t n_tx_byte;
        size_t n_tx = 0u;
        uint32_t i;
        if (read_bytes(&g_in, &n_rx, 1u) != 0 || n_rx > TARGET_MAX_RX_FRAMES) {
            return TARGET_EXIT_BAD_VECTORS;
        }
        for (i = 0u; i < n_rx; i++) {
            if (read_frame(&g_in, &g_rx[i]) != 0) {
                return TARGET_EXIT_BAD_VECTORS;
            }
        }
        target_ecu_step(&g_state, g_rx, n_rx, g_tx, &n_tx);
        if (n_tx > ECU_MAX_TX_FRAMES) {
            return TARGET_EXIT_TOO_MANY_TX;
        }
        n_tx_byte = (uint8_t)n_tx;
        write_bytes(&g_out, &n_tx_byte, 1u);
        for (i = 0u; i < (uint32_t)n_tx; i++) {
            write_frame(&g_out, &g_tx[i]);
        }
    }
    return TARGET_EXIT_OK;
}

int main(void)
{
    uint8_t header[12];
    uint32_t n_cycles;
    uint32_t code;
    uint8_t extra;

    g_in.handle = sh_open(TARGET_VECTORS_IN, SH_MODE_READ_BINARY);
    if (g_in.handle < 0) {
        return (int)TARGET_EXIT_NO_INPUT;
    }
    if (read_bytes(&g_in, header, 12u) != 0 || header[0] != 'E' || header[1] != 'M' ||
        header[2] != 'B' || header[3] != 'V' || le32(&header[4]) != TARGET_VECTOR_VERSION) {
        return (int)TARGET_EXIT_BAD_VECTORS;
    }
    n_cycles = le32(&header[8]);
    g_out.handle = sh_open(TARGET_VECTORS_OUT, SH_MODE_WRITE_BINARY);
    if (g_out.handle < 0) {
        return (int)TARGET_EXIT_NO_OUTPUT;
    }
    write_header(&g_out, "EMBO", TARGET_VECTOR_VERSION, n_cycles);
    if (ecu_init(&g_state, &ECU_DEFAULT_PARAMS) != 0) {
        return (int)TARGET_EXIT_INIT_FAILED;
    }
    paint_stack();
    code = run(n_cycles);
    if (code == TARGET_EXIT_OK && read_bytes(&g_in, &extra, 1u) == 0) {
        code = TARGET_EXIT_BAD_VECTORS; /* more data than n_cycles announced */
    }
    if (code == TARGET_EXIT_OK) {
        const uint32_t peak_bytes =
            target_step_calls > 0u ? target_step_sp_at_call - lowest_stack_written() : 0u;
        write_header(&g_out, "STCK", peak_bytes, target_step_calls);
    }
    flush(&g_out);
    (void)sh_close(g_out.handle);
    (void)sh_close(g_in.handle);
    if (code == TARGET_EXIT_OK && g_out.failed) {
        code = TARGET_EXIT_WRITE_FAILED;
    }
    return (int)code;
}
