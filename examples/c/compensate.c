/*
 * compensate: the commands that put a machine on its targets, through a compensation map,
 * with pkcal's C interface (include/pkcal.h).
 *
 *   compensate MACHINE.toml MAP.json [refuse|clamp|extrapolate] < targets.csv > commands.csv
 *
 * MACHINE.toml is the machine file the map was built for (`pkcal calibrate --machine`),
 * MAP.json the map `pkcal calibrate` wrote. Targets are read from standard input, one per
 * line, the pose coordinates separated by commas (`x,y` for the scissor); a first line
 * that does not start with a number is a header and is skipped. The output has the pose
 * axes and then the command axes, as `pkcal compensate` writes them, every number with
 * 17 significant digits (enough to read back the exact double).
 *
 * Exit status: 0 on success; 1 when a file cannot be read or loaded or a target cannot be
 * compensated (the message names the line and the status); 2 on a usage error.
 *
 * Build (from the repository root, after `cargo build -p pkcal-ffi --release --features
 * v1-maps`; the feature loads the scissor's version-1 maps):
 *   gcc -Wall -Wextra -Werror -std=c11 -Iinclude examples/c/compensate.c \
 *       target/release/libpkcal_ffi.a -lpthread -ldl -lm -o compensate
 */
#include <ctype.h>
#include <errno.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "pkcal.h"

#define MAX_AXES 16
#define MAX_LINE 4096

/* The whole content of a file, NUL-terminated; NULL (and a message) on failure. */
static char *read_file(const char *path, size_t *len) {
    FILE *f = fopen(path, "rb");
    if (f == NULL) {
        fprintf(stderr, "compensate: cannot open %s: %s\n", path, strerror(errno));
        return NULL;
    }
    size_t cap = 1 << 16, used = 0;
    char *buf = malloc(cap);
    while (buf != NULL && !feof(f) && !ferror(f)) {
        if (used + 1 == cap) {
            char *bigger = realloc(buf, cap * 2);
            if (bigger == NULL) { free(buf); buf = NULL; break; }
            buf = bigger;
            cap *= 2;
        }
        used += fread(buf + used, 1, cap - used - 1, f);
    }
    int failed = ferror(f);
    fclose(f);
    if (buf == NULL || failed) {
        fprintf(stderr, "compensate: cannot read %s\n", path);
        free(buf);
        return NULL;
    }
    buf[used] = '\0';
    *len = used;
    return buf;
}

static int parse_policy(const char *name) {
    if (strcmp(name, "refuse") == 0) return PKCAL_OUTSIDE_REFUSE;
    if (strcmp(name, "clamp") == 0) return PKCAL_OUTSIDE_CLAMP;
    if (strcmp(name, "extrapolate") == 0) return PKCAL_OUTSIDE_EXTRAPOLATE;
    return -1;
}

/* Splits a CSV line into exactly `want` numbers; returns the count read, or -1 when a
 * field is not a number. */
static int parse_row(char *line, double *values, size_t want) {
    size_t count = 0;
    char *p = line;
    for (;;) {
        char *end = NULL;
        errno = 0;
        double v = strtod(p, &end);
        if (end == p || errno == ERANGE) return -1;
        while (*end == ' ' || *end == '\t') end++;
        if (count < want) values[count] = v;
        count++;
        if (*end == ',') { p = end + 1; continue; }
        if (*end == '\0' || *end == '\n' || *end == '\r') break;
        return -1;
    }
    return (int)count;
}

static int is_blank(const char *line) {
    while (*line != '\0' && isspace((unsigned char)*line)) line++;
    return *line == '\0';
}

static void print_header(const pkcal_machine *machine, size_t n_pose, size_t n_commands) {
    for (size_t i = 0; i < n_pose; i++) printf("%s,", pkcal_machine_pose_axis(machine, i));
    for (size_t i = 0; i < n_commands; i++)
        printf("%s%s", pkcal_machine_command_axis(machine, i), i + 1 < n_commands ? "," : "\n");
}

static void print_row(const double *target, size_t n_pose, const double *command, size_t n_commands) {
    for (size_t i = 0; i < n_pose; i++) printf("%.17g,", target[i]);
    for (size_t i = 0; i < n_commands; i++) printf("%.17g%s", command[i], i + 1 < n_commands ? "," : "\n");
}

/* Reads the targets from stdin and prints their commands; 0 on success. */
static int compensate_stdin(const pkcal_map *map, const pkcal_machine *machine, int policy) {
    size_t n_commands = 0, n_pose = 0;
    if (pkcal_machine_dims(machine, &n_commands, &n_pose) != PKCAL_STATUS_OK || n_pose > MAX_AXES ||
        n_commands > MAX_AXES) {
        fprintf(stderr, "compensate: unexpected machine dimensions\n");
        return 1;
    }
    print_header(machine, n_pose, n_commands);
    char line[MAX_LINE];
    double target[MAX_AXES], command[MAX_AXES];
    for (size_t number = 1; fgets(line, sizeof line, stdin) != NULL; number++) {
        if (is_blank(line)) continue;
        int count = parse_row(line, target, n_pose);
        if (count < 0 && number == 1) continue; /* a header */
        if (count != (int)n_pose) {
            fprintf(stderr, "compensate: stdin:%zu: expected %zu numbers separated by commas\n", number, n_pose);
            return 1;
        }
        pkcal_status s = pkcal_compensate(map, machine, target, n_pose, command, n_commands, policy);
        if (s != PKCAL_STATUS_OK) {
            fprintf(stderr, "compensate: stdin:%zu: %s (status %d)\n", number, pkcal_status_str(s), (int)s);
            return 1;
        }
        print_row(target, n_pose, command, n_commands);
    }
    return 0;
}

int main(int argc, char **argv) {
    if (argc < 3 || argc > 4) {
        fprintf(stderr, "usage: %s MACHINE.toml MAP.json [refuse|clamp|extrapolate] < targets.csv\n", argv[0]);
        return 2;
    }
    int policy = argc == 4 ? parse_policy(argv[3]) : PKCAL_OUTSIDE_REFUSE;
    if (policy < 0) {
        fprintf(stderr, "compensate: unknown policy %s (refuse, clamp or extrapolate)\n", argv[3]);
        return 2;
    }
    size_t machine_len = 0, map_len = 0;
    char *machine_text = read_file(argv[1], &machine_len);
    char *map_text = machine_text != NULL ? read_file(argv[2], &map_len) : NULL;
    pkcal_error err;
    pkcal_machine *machine = NULL;
    pkcal_map *map = NULL;
    int status = 1;
    if (map_text == NULL) goto done;
    machine = pkcal_machine_from_toml(machine_text, machine_len, &err);
    if (machine == NULL) {
        fprintf(stderr, "compensate: %s: %s\n", argv[1], err.message);
        goto done;
    }
    map = pkcal_map_from_json(map_text, map_len, machine, &err);
    if (map == NULL) {
        fprintf(stderr, "compensate: %s: %s\n", argv[2], err.message);
        goto done;
    }
    status = compensate_stdin(map, machine, policy);
done:
    pkcal_map_free(map);
    pkcal_machine_free(machine);
    free(map_text);
    free(machine_text);
    return status;
}
