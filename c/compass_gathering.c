/* Compass gathering as a decision service, in C with libc only: the rule of
 * crates/algorithms/src/compass_gathering.rs (walk to the smallest robot, smallest x then y,
 * vertically first). It speaks only the decision-service protocol of docs/wire-abi.md: started
 * with --decide (and --setup FILE, ignored: the rule has no parameters), it reads batches of
 * Looks on standard input and writes their decisions on standard output until the input ends.
 * Build: cc -O2 -o compass_gathering c/compass_gathering.c */

#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

enum { HEADER = 16, LOOK = 28, CELL = 16, DECISION = 4 };
enum { STAY = 0, UP = 1, DOWN = 2, LEFT = 3 };
enum { VERTICAL = 0, HORIZONTAL = 1, ARRIVED = 2 };

static uint32_t u32_at(const unsigned char *b) {
    return (uint32_t)b[0] | (uint32_t)b[1] << 8 | (uint32_t)b[2] << 16 | (uint32_t)b[3] << 24;
}

static void put_u32(unsigned char *b, uint32_t v) {
    for (int i = 0; i < 4; i++) b[i] = (unsigned char)(v >> (8 * i));
}

/* 1 with n bytes read, 0 at the end of the input before any byte; exits inside a batch. */
static int read_exact(unsigned char *buf, size_t n) {
    size_t got = fread(buf, 1, n, stdin);
    if (got == 0 && n > 0 && feof(stdin)) return 0;
    if (got != n) {
        fprintf(stderr, "compass_gathering: the input ended inside a batch\n");
        exit(1);
    }
    return 1;
}

/* The decision for one Look: cells are sorted by (x, y), so the first is the smallest. */
static void decide(const unsigned char *first_cell, unsigned char *out) {
    int32_t x = (int32_t)u32_at(first_cell), y = (int32_t)u32_at(first_cell + 4);
    unsigned char move = STAY, label = ARRIVED;
    if (x == 0 && y == 0) {
        move = STAY, label = ARRIVED;
    } else if (y < 0) {
        move = DOWN, label = VERTICAL;
    } else if (y > 0) {
        move = UP, label = VERTICAL;
    } else {
        move = LEFT, label = HORIZONTAL;
    }
    out[0] = move, out[1] = label, out[2] = 0xff, out[3] = 0;
}

int main(int argc, char **argv) {
    int serving = 0;
    for (int i = 1; i < argc; i++) serving |= strcmp(argv[i], "--decide") == 0;
    if (!serving) {
        fprintf(stderr, "compass_gathering: only --decide (a decision service) is served\n");
        return 2;
    }
    unsigned char head[HEADER];
    while (read_exact(head, HEADER)) {
        uint32_t count = u32_at(head + 8), size = u32_at(head + 12);
        if (memcmp(head, "RLK1", 4) != 0 || head[4] != 1 || head[5] != 0 || size > (16u << 20)) {
            fprintf(stderr, "compass_gathering: not a batch of Looks of version 1\n");
            return 1;
        }
        unsigned char *body = malloc(size ? size : 1);
        unsigned char *answer = malloc(HEADER + (size_t)count * DECISION);
        if (!body || !answer) return 1;
        if (size && !read_exact(body, size)) return 1;
        size_t at = 0;
        for (uint32_t k = 0; k < count; k++) {
            if (at + LOOK > size) return 1;
            uint32_t cells = (uint32_t)body[at + 6] | (uint32_t)body[at + 7] << 8;
            if (cells == 0 || at + LOOK + (size_t)cells * CELL > size) return 1;
            decide(body + at + LOOK, answer + HEADER + (size_t)k * DECISION);
            at += LOOK + (size_t)cells * CELL;
        }
        memcpy(answer, "RDC1", 4);
        answer[4] = 1, answer[5] = 0, answer[6] = 0, answer[7] = 0;
        put_u32(answer + 8, count);
        put_u32(answer + 12, count * DECISION);
        fwrite(answer, 1, HEADER + (size_t)count * DECISION, stdout);
        fflush(stdout);
        free(body);
        free(answer);
    }
    return 0;
}
