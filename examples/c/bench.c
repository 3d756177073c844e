/*
 * bench: the cost of pkcal_compensate per target and of pkcal_forward_batch per pose,
 * called from C, on the workload of crates/pkcal-ffi/benches/ffi.rs (criterion), so that
 * the two can be compared:
 *
 *   bench NOMINAL.toml MAP.json REAL.toml
 *
 * MAP.json: a bicubic map fitted (as `pkcal calibrate` fits it) to a 21 x 21 grid over
 * [150, 550] x [200, 400] mm of the REAL machine's noise-free measurements, for
 * NOMINAL.toml; examples/c/bench.sh writes these files with the probe of
 * crates/pkcal-ffi/examples/probe.rs (the very machine and map of the Rust bench), builds
 * this program against the release library and runs it. Targets: 1000 points of a
 * Weyl sequence over [160, 540] x [210, 390] mm; the forward batch runs on the ideal
 * commands of 10 000 such targets. Each figure is the median (and the fastest) over 31
 * samples of the time per call (a sample repeats the whole set until it lasts at least
 * 20 ms), clock_gettime (CLOCK_MONOTONIC).
 */
#define _POSIX_C_SOURCE 199309L
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "pkcal.h"

enum { TARGETS = 1000, POSES = 10000, SAMPLES = 31 };

static volatile double sink;

static double now_ns(void) {
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return (double)t.tv_sec * 1e9 + (double)t.tv_nsec;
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

static pkcal_machine *load_machine(const char *path) {
    size_t len = 0;
    char *text = read_file(path, &len);
    if (text == NULL) { fprintf(stderr, "bench: cannot read %s\n", path); exit(1); }
    pkcal_error err;
    pkcal_machine *m = pkcal_machine_from_toml(text, len, &err);
    free(text);
    if (m == NULL) { fprintf(stderr, "bench: %s: %s\n", path, err.message); exit(1); }
    return m;
}

/* Target k of the Weyl sequence (the same formula as benches/ffi.rs). */
static void target(size_t k, double *p) {
    double t = (double)k;
    p[0] = 160.0 + 380.0 * (t * 0.6180339887498949 - floor(t * 0.6180339887498949));
    p[1] = 210.0 + 180.0 * (t * 0.4142135623730951 - floor(t * 0.4142135623730951));
}

static int compare(const void *a, const void *b) {
    double x = *(const double *)a, y = *(const double *)b;
    return (x > y) - (x < y);
}

typedef void (*workload)(void *context);

/* Time per item, ns, over SAMPLES samples, each repeating `run` (which does `items`)
 * until it lasts 20 ms: the median, and in *fastest the fastest sample (less disturbed by
 * other processes on a busy machine). */
static double median_ns(workload run, void *context, size_t items, double *fastest) {
    size_t reps = 1;
    for (;;) { /* calibrate the repetitions of one sample */
        double t0 = now_ns();
        for (size_t r = 0; r < reps; r++) run(context);
        if (now_ns() - t0 >= 20e6) break;
        reps *= 2;
    }
    double per_item[SAMPLES];
    for (int s = 0; s < SAMPLES; s++) {
        double t0 = now_ns();
        for (size_t r = 0; r < reps; r++) run(context);
        per_item[s] = (now_ns() - t0) / (double)(reps * items);
    }
    qsort(per_item, SAMPLES, sizeof per_item[0], compare);
    *fastest = per_item[0];
    return per_item[SAMPLES / 2];
}

struct compensation { const pkcal_map *map; const pkcal_machine *machine; double targets[2 * TARGETS]; };

static void run_compensate(void *context) {
    struct compensation *c = context;
    double q[2];
    for (size_t k = 0; k < TARGETS; k++) {
        pkcal_status s = pkcal_compensate(c->map, c->machine, c->targets + 2 * k, 2, q, 2, PKCAL_OUTSIDE_REFUSE);
        sink = q[0] + (double)s;
    }
}

struct forward { const pkcal_machine *machine; double *commands, *poses; };

static void run_forward(void *context) {
    struct forward *f = context;
    size_t done = 0;
    pkcal_status s = pkcal_forward_batch(f->machine, POSES, f->commands, 2 * POSES, f->poses, 2 * POSES, &done);
    sink = f->poses[0] + (double)s + (double)done;
}

int main(int argc, char **argv) {
    if (argc != 4) {
        fprintf(stderr, "usage: %s NOMINAL.toml MAP.json REAL.toml\n", argv[0]);
        return 2;
    }
    pkcal_machine *nominal = load_machine(argv[1]);
    pkcal_machine *real = load_machine(argv[3]);
    size_t len = 0;
    char *text = read_file(argv[2], &len);
    pkcal_error err;
    int readable = text != NULL;
    pkcal_map *map = readable ? pkcal_map_from_json(text, len, nominal, &err) : NULL;
    free(text);
    if (map == NULL) {
        fprintf(stderr, "bench: %s: %s\n", argv[2], readable ? err.message : "cannot be read");
        return 1;
    }

    static struct compensation c;
    c.map = map;
    c.machine = nominal;
    for (size_t k = 0; k < TARGETS; k++) target(k, c.targets + 2 * k);
    double q[2];
    for (size_t k = 0; k < TARGETS; k++) {
        if (pkcal_compensate(map, nominal, c.targets + 2 * k, 2, q, 2, 0) != PKCAL_STATUS_OK) {
            fprintf(stderr, "bench: target %zu is refused\n", k);
            return 1;
        }
    }
    struct forward f = {real, malloc(2 * POSES * sizeof(double)), malloc(2 * POSES * sizeof(double))};
    if (f.commands == NULL || f.poses == NULL) return 1;
    for (size_t k = 0; k < POSES; k++) {
        double p[2];
        target(k, p);
        if (pkcal_ideal_inverse(real, p, 2, f.commands + 2 * k, 2) != PKCAL_STATUS_OK) return 1;
    }
    double fastest = 0.0, median = median_ns(run_compensate, &c, TARGETS, &fastest);
    printf("compensate (per target, %d targets): median %.1f ns, fastest sample %.1f ns\n", TARGETS, median, fastest);
    median = median_ns(run_forward, &f, POSES, &fastest);
    printf("forward_batch (per pose, %d poses): median %.2f ns, fastest sample %.2f ns\n", POSES, median, fastest);
    free(f.commands);
    free(f.poses);
    pkcal_map_free(map);
    pkcal_machine_free(real);
    pkcal_machine_free(nominal);
    return 0;
}
