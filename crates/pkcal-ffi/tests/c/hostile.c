/*
 * hostile: pkcal's C interface used as a careless or hostile integrator would use it,
 * compiled as C99 with -Wall -Wextra -pedantic -Werror, with hostile_texts.c (the loader's
 * half; check.h what they share). Run by tests/hostile_c.rs:
 *
 *   hostile KIND.toml POSE ...
 *
 * one machine file per registered kind, each followed by a pose in its workspace (the
 * values separated by commas). Checks, for every kind: NULL for every pointer, lengths 0,
 * 1, N-1, N+1 and huge, batch counts whose n * width overflows, aliasing buffers, NaN,
 * infinities, -0, subnormal and huge values, outputs untouched on failure, names, and two
 * threads on one handle (and one thread per handle) giving the single-thread results bit
 * for bit; and hostile machine texts (empty, not UTF-8, NUL bytes, BOM, CRLF, duplicated
 * keys, bad numbers, a 10 MB line) refused with the status, line and a NUL-terminated
 * message, truncated exactly at the record's capacity. Prints one line per failed check
 * and exits 1 if any failed; else prints the count of checks and exits 0.
 *
 * Misaligned double pointers are not tried here: forming one is undefined behaviour in C
 * (C11 6.3.2.3p7) before pkcal sees it (the Rust tests pass them: BAD_ARGUMENT).
 */
#include <float.h>
#include <limits.h>
#include <math.h>
#include <pthread.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "check.h"

int checks = 0, failures = 0;
const char *context = "";

typedef pkcal_status (*single_fn)(const pkcal_machine *, const double *, size_t, double *, size_t);
typedef pkcal_status (*batch_fn)(const pkcal_machine *, size_t, const double *, size_t, double *,
                                 size_t, size_t *);

/* One kinematics direction: its single and batch calls and whether its input is a pose. */
typedef struct {
    const char *name;
    single_fn one;
    batch_fn many;
    int from_pose;
} op;

static const op OPS[3] = {
    {"ideal_inverse", pkcal_ideal_inverse, pkcal_ideal_inverse_batch, 1},
    {"forward", pkcal_forward, pkcal_forward_batch, 0},
    {"inverse", pkcal_inverse, pkcal_inverse_batch, 1},
};

static size_t in_width(const subject *s, const op *o) { return o->from_pose ? s->n_pose : s->n_commands; }
static size_t out_width(const subject *s, const op *o) { return o->from_pose ? s->n_commands : s->n_pose; }
static const double *valid_input(const subject *s, const op *o) { return o->from_pose ? s->pose : s->command; }

static void fill(double *v, size_t n, double x) {
    for (size_t i = 0; i < n; i++) v[i] = x;
}

static int untouched(const double *v, size_t n) {
    for (size_t i = 0; i < n; i++)
        if (v[i] != SENTINEL) return 0;
    return 1;
}

static char *read_file(const char *path, size_t *len) {
    FILE *f = fopen(path, "rb");
    if (f == NULL) return NULL;
    if (fseek(f, 0, SEEK_END) != 0) { fclose(f); return NULL; }
    long size = ftell(f);
    rewind(f);
    char *buf = size >= 0 ? malloc((size_t)size + 1) : NULL;
    if (buf != NULL && fread(buf, 1, (size_t)size, f) != (size_t)size) { free(buf); buf = NULL; }
    fclose(f);
    if (buf != NULL) { buf[size] = '\0'; *len = (size_t)size; }
    return buf;
}

/* NULL for each pointer argument of each call, one at a time; the output left untouched. */
static void null_pointers(const subject *s) {
    double out[MAX_DIM];
    size_t done = 77, n_commands = 0;
    for (int k = 0; k < 3; k++) {
        const op *o = &OPS[k];
        size_t a = in_width(s, o), b = out_width(s, o);
        const double *x = valid_input(s, o);
        fill(out, MAX_DIM, SENTINEL);
        CHECK_STATUS(o->one(NULL, x, a, out, b), PKCAL_STATUS_NULL_POINTER);
        CHECK_STATUS(o->one(s->m, NULL, a, out, b), PKCAL_STATUS_NULL_POINTER);
        CHECK_STATUS(o->one(s->m, x, a, NULL, b), PKCAL_STATUS_NULL_POINTER);
        CHECK_STATUS(o->one(s->m, NULL, 0, NULL, 0), PKCAL_STATUS_NULL_POINTER);
        CHECK_STATUS(o->many(NULL, 1, x, a, out, b, &done), PKCAL_STATUS_NULL_POINTER);
        CHECK(done == 0, "a NULL handle: no row done");
        CHECK_STATUS(o->many(s->m, 1, NULL, a, out, b, &done), PKCAL_STATUS_NULL_POINTER);
        CHECK_STATUS(o->many(s->m, 1, x, a, NULL, b, &done), PKCAL_STATUS_NULL_POINTER);
        CHECK_STATUS(o->many(s->m, 1, x, a, out, b, NULL), PKCAL_STATUS_OK);
        CHECK(!untouched(out, b), "done may be NULL: the row is written");
        fill(out, MAX_DIM, SENTINEL);
        CHECK_STATUS(o->many(s->m, 0, NULL, 0, out, 0, &done), PKCAL_STATUS_NULL_POINTER);
        CHECK(untouched(out, MAX_DIM), "NULL pointers leave the output untouched");
    }
    CHECK_STATUS(pkcal_check_pose(NULL, s->pose, s->n_pose), PKCAL_STATUS_NULL_POINTER);
    CHECK_STATUS(pkcal_check_pose(s->m, NULL, s->n_pose), PKCAL_STATUS_NULL_POINTER);
    CHECK_STATUS(pkcal_check_command(NULL, s->command, s->n_commands), PKCAL_STATUS_NULL_POINTER);
    CHECK_STATUS(pkcal_check_command(s->m, NULL, s->n_commands), PKCAL_STATUS_NULL_POINTER);
    CHECK_STATUS(pkcal_machine_dims(s->m, NULL, &n_commands), PKCAL_STATUS_NULL_POINTER);
    CHECK_STATUS(pkcal_machine_dims(s->m, &n_commands, NULL), PKCAL_STATUS_NULL_POINTER);
    CHECK(n_commands == 0, "a refused dims call writes nothing");
    CHECK(pkcal_machine_kind(NULL) == NULL, "no kind for NULL");
    CHECK(pkcal_machine_command_axis(NULL, 0) == NULL, "no command axis for NULL");
    CHECK(pkcal_machine_pose_axis(NULL, 0) == NULL, "no pose axis for NULL");
    pkcal_machine_free(NULL);
    pkcal_map_free(NULL);
}

/* Lengths 0, 1, N-1, N+1 and huge on single calls: BAD_LENGTH, the output untouched. */
static void single_lengths(const subject *s) {
    double out[MAX_DIM + 1], wide[MAX_DIM + 1];
    const size_t huge[] = {SIZE_MAX, SIZE_MAX / 2, SIZE_MAX / 8, SIZE_MAX / 16, SIZE_MAX / 16 - 1,
                           (size_t)1 << 40};
    for (int k = 0; k < 3; k++) {
        const op *o = &OPS[k];
        size_t a = in_width(s, o), b = out_width(s, o);
        memcpy(wide, valid_input(s, o), a * sizeof(double));
        wide[a] = 1.0;
        const size_t wrong_in[] = {0, 1, a - 1, a + 1}, wrong_out[] = {0, 1, b - 1, b + 1};
        for (size_t w = 0; w < 4; w++) {
            fill(out, MAX_DIM + 1, SENTINEL);
            if (wrong_in[w] != a) CHECK_STATUS(o->one(s->m, wide, wrong_in[w], out, b), PKCAL_STATUS_BAD_LENGTH);
            if (wrong_out[w] != b) CHECK_STATUS(o->one(s->m, wide, a, out, wrong_out[w]), PKCAL_STATUS_BAD_LENGTH);
            CHECK(untouched(out, MAX_DIM + 1), "a wrong length leaves the output untouched");
        }
        /* A huge length is a wrong length (not an overlap, not a crash): nothing is read. */
        for (size_t h = 0; h < sizeof huge / sizeof huge[0]; h++) {
            fill(out, MAX_DIM + 1, SENTINEL);
            CHECK_STATUS(o->one(s->m, wide, huge[h], out, b), PKCAL_STATUS_BAD_LENGTH);
            CHECK_STATUS(o->one(s->m, wide, a, out, huge[h]), PKCAL_STATUS_BAD_LENGTH);
            CHECK(untouched(out, MAX_DIM + 1), "a huge length leaves the output untouched");
        }
    }
    for (size_t h = 0; h < sizeof huge / sizeof huge[0]; h++) {
        CHECK_STATUS(pkcal_check_pose(s->m, s->pose, huge[h]), PKCAL_STATUS_BAD_LENGTH);
        CHECK_STATUS(pkcal_check_command(s->m, s->command, huge[h]), PKCAL_STATUS_BAD_LENGTH);
    }
    CHECK_STATUS(pkcal_check_pose(s->m, s->pose, 0), PKCAL_STATUS_BAD_LENGTH);
    CHECK_STATUS(pkcal_check_command(s->m, s->command, s->n_commands + 1), PKCAL_STATUS_BAD_LENGTH);
}

/* Batch counts: 0, n * width overflowing, n one more than fits, lengths larger than needed. */
static void batch_counts(const subject *s) {
    enum { ROWS = 4 };
    double in[ROWS * MAX_DIM], out[ROWS * MAX_DIM + 1];
    for (int k = 0; k < 3; k++) {
        const op *o = &OPS[k];
        size_t a = in_width(s, o), b = out_width(s, o), done = 99;
        for (size_t r = 0; r < ROWS; r++) memcpy(in + r * a, valid_input(s, o), a * sizeof(double));
        fill(out, ROWS * MAX_DIM + 1, SENTINEL);
        CHECK_STATUS(o->many(s->m, 0, in, 0, out, 0, &done), PKCAL_STATUS_OK);
        CHECK(done == 0 && untouched(out, ROWS * MAX_DIM + 1), "n = 0 does nothing");
        const size_t overflowing[] = {SIZE_MAX, SIZE_MAX / a + 1, SIZE_MAX / b + 1, ((size_t)1 << 62) + 1,
                                      SIZE_MAX / 2 + 1};
        for (size_t v = 0; v < sizeof overflowing / sizeof overflowing[0]; v++) {
            done = 99;
            CHECK_STATUS(o->many(s->m, overflowing[v], in, ROWS * a, out, ROWS * b, &done),
                         PKCAL_STATUS_BAD_LENGTH);
            CHECK(done == 0 && untouched(out, ROWS * MAX_DIM + 1), "an overflowing n is refused before any row");
        }
        CHECK_STATUS(o->many(s->m, ROWS + 1, in, ROWS * a, out, ROWS * b, &done), PKCAL_STATUS_BAD_LENGTH);
        CHECK_STATUS(o->many(s->m, ROWS, in, ROWS * a - 1, out, ROWS * b, &done), PKCAL_STATUS_BAD_LENGTH);
        CHECK_STATUS(o->many(s->m, ROWS, in, ROWS * a, out, ROWS * b - 1, &done), PKCAL_STATUS_BAD_LENGTH);
        CHECK(untouched(out, ROWS * MAX_DIM + 1), "refused batches write nothing");
        /* Longer buffers than needed: the first n rows, nothing after them. */
        CHECK_STATUS(o->many(s->m, ROWS - 1, in, ROWS * a, out, ROWS * b + 1, &done), PKCAL_STATUS_OK);
        CHECK(done == ROWS - 1 && untouched(out + (ROWS - 1) * b, b + 1), "only n rows are written");
        double one[MAX_DIM];
        CHECK_STATUS(o->one(s->m, in, a, one, b), PKCAL_STATUS_OK);
        CHECK(memcmp(one, out, b * sizeof(double)) == 0, "a batch row equals the single call");
        /* A failing row: the rows before it written, it and those after it untouched. */
        for (size_t bad = 0; bad < ROWS; bad++) {
            in[bad * a] = NAN;
            fill(out, ROWS * MAX_DIM + 1, SENTINEL);
            CHECK_STATUS(o->many(s->m, ROWS, in, ROWS * a, out, ROWS * b, &done), PKCAL_STATUS_NOT_FINITE);
            CHECK(done == bad, "done is the failing row");
            for (size_t r = 0; r < bad; r++)
                CHECK(memcmp(out + r * b, one, b * sizeof(double)) == 0, "the rows before it are written");
            CHECK(untouched(out + bad * b, (ROWS - bad) * b + 1), "the failing row and those after it are not");
            in[bad * a] = valid_input(s, o)[0];
        }
    }
}

/* Aliasing: in place, overlapping by one value, adjacent (allowed). */
static void aliasing(const subject *s) {
    double buf[4 * MAX_DIM];
    for (int k = 0; k < 3; k++) {
        const op *o = &OPS[k];
        size_t a = in_width(s, o), b = out_width(s, o), done = 99;
        memcpy(buf, valid_input(s, o), a * sizeof(double));
        CHECK_STATUS(o->one(s->m, buf, a, buf, b), PKCAL_STATUS_BAD_ARGUMENT);
        CHECK_STATUS(o->one(s->m, buf, a, buf + a - 1, b), PKCAL_STATUS_BAD_ARGUMENT);
        CHECK(memcmp(buf, valid_input(s, o), a * sizeof(double)) == 0, "a refused alias writes nothing");
        CHECK_STATUS(o->many(s->m, 1, buf, a, buf, b, &done), PKCAL_STATUS_BAD_ARGUMENT);
        CHECK(done == 0, "an aliasing batch does no row");
        CHECK_STATUS(o->one(s->m, buf, a, buf + a, b), PKCAL_STATUS_OK);
        memcpy(buf + b, valid_input(s, o), a * sizeof(double));
        CHECK_STATUS(o->many(s->m, 1, buf + b, a, buf, b, &done), PKCAL_STATUS_OK);
        /* Overlap is judged on the values used: longer buffers may overlap past them. */
        memcpy(buf, valid_input(s, o), a * sizeof(double));
        CHECK_STATUS(o->many(s->m, 1, buf, 4 * MAX_DIM, buf + a, b, &done), PKCAL_STATUS_OK);
        CHECK_STATUS(o->many(s->m, 2, buf, 4 * MAX_DIM, buf + a, 2 * b, &done), PKCAL_STATUS_BAD_ARGUMENT);
    }
    CHECK(1, "aliasing done");
}

/* NaN and infinities at every position: NOT_FINITE; -0, subnormal and huge values: a status,
 * never a panic, and a finite output when OK. */
static void special_values(const subject *s) {
    const double bad[] = {NAN, INFINITY, -INFINITY};
    double x[MAX_DIM], out[MAX_DIM];
    size_t done = 99;
    for (int k = 0; k < 3; k++) {
        const op *o = &OPS[k];
        size_t a = in_width(s, o), b = out_width(s, o);
        for (size_t i = 0; i < a; i++) {
            for (size_t v = 0; v < 3; v++) {
                memcpy(x, valid_input(s, o), a * sizeof(double));
                x[i] = bad[v];
                fill(out, MAX_DIM, SENTINEL);
                CHECK_STATUS(o->one(s->m, x, a, out, b), PKCAL_STATUS_NOT_FINITE);
                CHECK_STATUS(o->many(s->m, 1, x, a, out, b, &done), PKCAL_STATUS_NOT_FINITE);
                CHECK(done == 0 && untouched(out, MAX_DIM), "a non-finite input writes nothing");
            }
            const double odd[] = {-0.0, 0.0, DBL_MIN / 4.0, -DBL_MIN / 4.0, 4.9e-324, 1e308, -1e308,
                                  DBL_MAX, -DBL_MAX, 1e-320};
            for (size_t v = 0; v < sizeof odd / sizeof odd[0]; v++) {
                memcpy(x, valid_input(s, o), a * sizeof(double));
                x[i] = odd[v];
                fill(out, MAX_DIM, SENTINEL);
                pkcal_status st = o->one(s->m, x, a, out, b);
                CHECK(st != PKCAL_STATUS_PANIC && st != PKCAL_STATUS_NULL_POINTER &&
                          st != PKCAL_STATUS_BAD_LENGTH && st != PKCAL_STATUS_BAD_ARGUMENT,
                      "an odd value gives a kinematics status");
                int finite = 1;
                for (size_t j = 0; j < b; j++) finite &= isfinite(out[j]) != 0;
                CHECK(st == PKCAL_STATUS_OK ? finite : untouched(out, MAX_DIM),
                      "OK outputs are finite, refusals write nothing");
                pkcal_status st_batch = o->many(s->m, 1, x, a, out, b, &done);
                CHECK(st_batch == st, "the batch gives the single call's status");
            }
        }
    }
    for (size_t i = 0; i < s->n_pose; i++) {
        memcpy(x, s->pose, s->n_pose * sizeof(double));
        x[i] = NAN;
        CHECK_STATUS(pkcal_check_pose(s->m, x, s->n_pose), PKCAL_STATUS_NOT_FINITE);
        x[i] = 1e308;
        CHECK_STATUS(pkcal_check_pose(s->m, x, s->n_pose), PKCAL_STATUS_OUTSIDE_WORKSPACE);
    }
    for (size_t i = 0; i < s->n_commands; i++) {
        memcpy(x, s->command, s->n_commands * sizeof(double));
        x[i] = -INFINITY;
        CHECK_STATUS(pkcal_check_command(s->m, x, s->n_commands), PKCAL_STATUS_NOT_FINITE);
        x[i] = -1e308;
        CHECK_STATUS(pkcal_check_command(s->m, x, s->n_commands), PKCAL_STATUS_OUTSIDE_WORKSPACE);
    }
}

static void names(const subject *s) {
    const char *kind = pkcal_machine_kind(s->m);
    CHECK(kind != NULL && strlen(kind) > 0, "a kind name");
    for (size_t i = 0; i < s->n_commands; i++) {
        const char *n = pkcal_machine_command_axis(s->m, i);
        CHECK(n != NULL && strlen(n) > 0, "a command axis name");
    }
    for (size_t i = 0; i < s->n_pose; i++) {
        const char *n = pkcal_machine_pose_axis(s->m, i);
        CHECK(n != NULL && strlen(n) > 0, "a pose axis name");
    }
    CHECK(pkcal_machine_command_axis(s->m, s->n_commands) == NULL, "no command axis N");
    CHECK(pkcal_machine_pose_axis(s->m, s->n_pose) == NULL, "no pose axis M");
    CHECK(pkcal_machine_command_axis(s->m, SIZE_MAX) == NULL, "no command axis SIZE_MAX");
    CHECK(pkcal_machine_pose_axis(s->m, SIZE_MAX) == NULL, "no pose axis SIZE_MAX");
}

/* Threads: every thread runs the inverse and the forward batch of the same rows. */
enum { THREAD_ROWS = 400, THREADS = 4 };

typedef struct {
    const subject *s;
    double poses[THREAD_ROWS * MAX_DIM], commands[THREAD_ROWS * MAX_DIM], back[THREAD_ROWS * MAX_DIM];
    pkcal_status inverse, forward;
    size_t done_inverse, done_forward;
} work;

static void *run_work(void *arg) {
    work *w = arg;
    const subject *s = w->s;
    for (int round = 0; round < 5; round++) {
        w->inverse = pkcal_inverse_batch(s->m, THREAD_ROWS, w->poses, THREAD_ROWS * s->n_pose, w->commands,
                                         THREAD_ROWS * s->n_commands, &w->done_inverse);
        w->forward = pkcal_forward_batch(s->m, w->done_inverse, w->commands, THREAD_ROWS * s->n_commands,
                                         w->back, THREAD_ROWS * s->n_pose, &w->done_forward);
    }
    return NULL;
}

static void init_work(work *w, const subject *s) {
    memset(w, 0, sizeof *w);
    w->s = s;
    for (size_t r = 0; r < THREAD_ROWS; r++)
        for (size_t i = 0; i < s->n_pose; i++)
            w->poses[r * s->n_pose + i] = s->pose[i] + 1e-4 * ((double)((r * 7 + i * 3) % 11) - 5.0);
}

static int same_work(const work *a, const work *b) {
    const subject *s = a->s;
    return a->inverse == b->inverse && a->forward == b->forward && a->done_inverse == b->done_inverse &&
           a->done_forward == b->done_forward &&
           memcmp(a->commands, b->commands, THREAD_ROWS * s->n_commands * sizeof(double)) == 0 &&
           memcmp(a->back, b->back, THREAD_ROWS * s->n_pose * sizeof(double)) == 0;
}

/* Several threads on one handle, then one thread per handle (all kinds at once). */
static void threads(const subject *subjects, size_t count) {
    static work want[8], got[8 * THREADS];
    pthread_t ids[8 * THREADS];
    for (size_t k = 0; k < count; k++) {
        init_work(&want[k], &subjects[k]);
        run_work(&want[k]);
        CHECK(want[k].inverse == PKCAL_STATUS_OK && want[k].done_inverse == THREAD_ROWS, "the rows solve");
        for (int t = 0; t < THREADS; t++) init_work(&got[k * THREADS + t], &subjects[k]);
    }
    for (size_t j = 0; j < count * THREADS; j++)
        CHECK(pthread_create(&ids[j], NULL, run_work, &got[j]) == 0, "a thread starts");
    for (size_t j = 0; j < count * THREADS; j++) {
        pthread_join(ids[j], NULL);
        CHECK(same_work(&got[j], &want[j / THREADS]), "a thread's results are the single thread's");
    }
}

static int parse_pose(const char *arg, double *pose, size_t n) {
    char *end = NULL;
    for (size_t i = 0; i < n; i++) {
        pose[i] = strtod(arg, &end);
        if (end == arg) return 0;
        arg = *end == ',' ? end + 1 : end;
    }
    return *end == '\0';
}

int main(int argc, char **argv) {
    if (argc < 3 || argc % 2 == 0 || argc > 17) {
        fprintf(stderr, "usage: %s KIND.toml POSE [KIND.toml POSE ...]\n", argv[0]);
        return 2;
    }
    subject subjects[8];
    char *texts[8];
    size_t lens[8], count = (size_t)(argc - 1) / 2;
    for (size_t k = 0; k < count; k++) {
        subject *s = &subjects[k];
        pkcal_error err;
        texts[k] = read_file(argv[1 + 2 * k], &lens[k]);
        s->m = texts[k] != NULL ? pkcal_machine_from_toml(texts[k], lens[k], &err) : NULL;
        if (s->m == NULL || pkcal_machine_dims(s->m, &s->n_commands, &s->n_pose) != PKCAL_STATUS_OK ||
            s->n_commands > MAX_DIM || s->n_pose > MAX_DIM || !parse_pose(argv[2 + 2 * k], s->pose, s->n_pose)) {
            fprintf(stderr, "hostile: %s does not load or its pose is wrong\n", argv[1 + 2 * k]);
            return 2;
        }
        context = pkcal_machine_kind(s->m);
        CHECK_STATUS(pkcal_check_pose(s->m, s->pose, s->n_pose), PKCAL_STATUS_OK);
        CHECK_STATUS(pkcal_inverse(s->m, s->pose, s->n_pose, s->command, s->n_commands), PKCAL_STATUS_OK);
        null_pointers(s);
        single_lengths(s);
        batch_counts(s);
        aliasing(s);
        special_values(s);
        names(s);
    }
    context = "threads";
    threads(subjects, count);
    for (size_t k = 0; k < count; k++) {
        hostile_texts(texts[k], lens[k]);
        equivalent_texts(&subjects[k], texts[k], lens[k]);
        truncation(texts[k]);
        pkcal_machine_free(subjects[k].m);
        free(texts[k]);
    }
    if (failures > 0) {
        fprintf(stderr, "hostile: %d of %d checks failed\n", failures, checks);
        return 1;
    }
    printf("hostile: %d checks passed\n", checks);
    return 0;
}
