/*
 * bad_input: bad input through pkcal's C interface gives the right status code and
 * message, never a crash. Run by crates/pkcal-ffi/tests/c_examples.rs:
 *
 *   bad_input MACHINE.toml MAP.json OTHER.toml
 *
 * MAP.json was built for MACHINE.toml; OTHER.toml is another machine. Prints one line per
 * failed check and exits 1 if any failed; else prints the count of checks and exits 0.
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "pkcal.h"

static int checks = 0, failures = 0;

#define CHECK(cond, what)                                                        \
    do {                                                                         \
        checks++;                                                                \
        if (!(cond)) {                                                           \
            failures++;                                                          \
            fprintf(stderr, "bad_input:%d: check failed: %s (%s)\n", __LINE__, what, #cond); \
        }                                                                        \
    } while (0)

#define CHECK_STATUS(call, want)                                                          \
    do {                                                                                  \
        pkcal_status got_ = (call);                                                       \
        checks++;                                                                         \
        if (got_ != (want)) {                                                             \
            failures++;                                                                   \
            fprintf(stderr, "bad_input:%d: %s gave %d (%s), want %d (%s)\n", __LINE__, #call, \
                    (int)got_, pkcal_status_str(got_), (int)(want), pkcal_status_str(want));  \
        }                                                                                 \
    } while (0)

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

static int contains(const char *text, const char *needle) { return strstr(text, needle) != NULL; }

/* Machine files: NULL text, a bad value with its line and column. */
static void machine_files(const char *machine_text) {
    pkcal_error err;
    CHECK(pkcal_machine_from_toml(NULL, 10, &err) == NULL, "NULL text gives no machine");
    CHECK(err.code == PKCAL_STATUS_NULL_POINTER, "NULL text is NULL_POINTER");
    CHECK(pkcal_machine_from_toml(NULL, 10, NULL) == NULL, "a NULL error record is allowed");
    /* link_length negative: the key, the value, the line. */
    const char *key = strstr(machine_text, "link_length = ");
    CHECK(key != NULL, "the machine file has link_length");
    if (key == NULL) return;
    size_t at = (size_t)(key - machine_text), len = strlen(machine_text);
    char *bad = malloc(len + 8);
    memcpy(bad, machine_text, at);
    strcpy(bad + at, "link_length = -1.0\n");
    const char *rest = strchr(key, '\n');
    strcat(bad, rest != NULL ? rest + 1 : "");
    size_t line = 1;
    for (size_t i = 0; i < at; i++) line += machine_text[i] == '\n';
    CHECK(pkcal_machine_from_toml(bad, strlen(bad), &err) == NULL, "a negative link gives no machine");
    CHECK(err.code == PKCAL_STATUS_PARSE, "a negative link is PARSE");
    CHECK(err.line == line && err.column == 15, "the error names the line and column of the value");
    CHECK(contains(err.message, "geometry.link_length") && contains(err.message, "-1"), err.message);
    free(bad);
}

/* Maps: truncated JSON, a map for another machine, a NULL machine. */
static void maps(const char *map_text, size_t map_len, const pkcal_machine *machine, const pkcal_machine *other) {
    pkcal_error err;
    CHECK(pkcal_map_from_json(map_text, map_len / 2, machine, &err) == NULL, "truncated JSON gives no map");
    CHECK(err.code == PKCAL_STATUS_PARSE, "truncated JSON is PARSE");
    /* The line of the end of the text (the JSON parser's column is 0 right after a newline). */
    size_t last_line = 1;
    for (size_t i = 0; i < map_len / 2; i++) last_line += map_text[i] == '\n';
    CHECK(err.line == last_line, "truncated JSON names the line where the text ends");
    CHECK(contains(err.message, "(map text)") && contains(err.message, "EOF"), err.message);
    CHECK(pkcal_map_from_json(map_text, map_len, other, &err) == NULL, "a map for another machine is refused");
    CHECK(err.code == PKCAL_STATUS_MAP_MISMATCH, "another machine is MAP_MISMATCH");
    CHECK(contains(err.message, "belongs to another machine"), err.message);
    CHECK(pkcal_map_from_json(map_text, map_len, NULL, &err) == NULL, "a NULL machine is refused");
    CHECK(err.code == PKCAL_STATUS_NULL_POINTER, "a NULL machine is NULL_POINTER");
    CHECK(pkcal_map_from_json(NULL, map_len, machine, &err) == NULL && err.code == PKCAL_STATUS_NULL_POINTER,
          "NULL map text is NULL_POINTER");
}

/* Targets: NULL, NaN, wrong lengths, another machine, an unknown policy, n too large. */
static void targets(const pkcal_map *map, const pkcal_machine *machine, const pkcal_machine *other) {
    double target[2] = {350.0, 300.0}, command[2] = {-1.0, -1.0};
    CHECK_STATUS(pkcal_compensate(map, machine, target, 2, command, 2, PKCAL_OUTSIDE_REFUSE), PKCAL_STATUS_OK);
    CHECK(command[0] > 0.0 && command[1] > command[0], "a valid target gives a command");
    CHECK_STATUS(pkcal_compensate(map, machine, NULL, 2, command, 2, 0), PKCAL_STATUS_NULL_POINTER);
    CHECK_STATUS(pkcal_compensate(map, machine, target, 2, NULL, 2, 0), PKCAL_STATUS_NULL_POINTER);
    CHECK_STATUS(pkcal_compensate(NULL, machine, target, 2, command, 2, 0), PKCAL_STATUS_NULL_POINTER);
    CHECK_STATUS(pkcal_compensate(map, NULL, target, 2, command, 2, 0), PKCAL_STATUS_NULL_POINTER);
    double nan_target[2] = {NAN, 300.0}, inf_target[2] = {350.0, INFINITY};
    double before[2] = {command[0], command[1]};
    CHECK_STATUS(pkcal_compensate(map, machine, nan_target, 2, command, 2, 0), PKCAL_STATUS_NOT_FINITE);
    CHECK_STATUS(pkcal_compensate(map, machine, inf_target, 2, command, 2, 0), PKCAL_STATUS_NOT_FINITE);
    CHECK(command[0] == before[0] && command[1] == before[1], "a refused target leaves the command untouched");
    CHECK_STATUS(pkcal_compensate(map, machine, target, 1, command, 2, 0), PKCAL_STATUS_BAD_LENGTH);
    double wide[3];
    CHECK_STATUS(pkcal_compensate(map, machine, target, 2, wide, 3, 0), PKCAL_STATUS_BAD_LENGTH);
    CHECK_STATUS(pkcal_compensate(map, other, target, 2, command, 2, 0), PKCAL_STATUS_MAP_MISMATCH);
    CHECK_STATUS(pkcal_compensate(map, machine, target, 2, command, 2, 7), PKCAL_STATUS_BAD_ARGUMENT);
    double far[2] = {700.0, 300.0};
    CHECK_STATUS(pkcal_compensate(map, machine, far, 2, command, 2, 0), PKCAL_STATUS_OUTSIDE_WORKSPACE);
    /* In place (target and command the same buffer) is refused, not undefined. */
    CHECK_STATUS(pkcal_compensate(map, machine, target, 2, target, 2, 0), PKCAL_STATUS_BAD_ARGUMENT);

    /* Batches: n larger than the buffers the caller says it has. */
    enum { N = 8 };
    double many[2 * N], out[2 * N];
    for (int k = 0; k < N; k++) { many[2 * k] = 300.0 + 10.0 * k; many[2 * k + 1] = 300.0; }
    size_t done = 99;
    CHECK_STATUS(pkcal_compensate_batch(map, machine, N, many, 2 * N, out, 2 * N, 0, &done), PKCAL_STATUS_OK);
    CHECK(done == N, "a batch reports all rows done");
    CHECK_STATUS(pkcal_compensate_batch(map, machine, N + 1, many, 2 * N, out, 2 * N, 0, &done),
                 PKCAL_STATUS_BAD_LENGTH);
    CHECK(done == 0, "n too large is refused before any row");
    CHECK_STATUS(pkcal_forward_batch(machine, N, many, 2 * N - 1, out, 2 * N, &done), PKCAL_STATUS_BAD_LENGTH);
    CHECK_STATUS(pkcal_ideal_inverse_batch(machine, N, many, 2 * N, out, 2 * N - 1, &done), PKCAL_STATUS_BAD_LENGTH);
    many[2 * 5] = NAN;
    CHECK_STATUS(pkcal_compensate_batch(map, machine, N, many, 2 * N, out, 2 * N, 0, &done), PKCAL_STATUS_NOT_FINITE);
    CHECK(done == 5, "a batch names the failing row");
}

static void kinematics(const pkcal_machine *machine) {
    size_t n_commands = 0, n_pose = 0;
    CHECK_STATUS(pkcal_machine_dims(machine, &n_commands, &n_pose), PKCAL_STATUS_OK);
    CHECK(n_commands == 2 && n_pose == 2, "the scissor is 2 x 2");
    CHECK_STATUS(pkcal_machine_dims(NULL, &n_commands, &n_pose), PKCAL_STATUS_NULL_POINTER);
    CHECK(strcmp(pkcal_machine_kind(machine), "scissor-2015") == 0, "the kind's name");
    CHECK(pkcal_machine_kind(NULL) == NULL, "no kind for NULL");
    double pose[2] = {350.0, 300.0}, command[2], back[2];
    CHECK_STATUS(pkcal_inverse(machine, pose, 2, command, 2), PKCAL_STATUS_OK);
    CHECK_STATUS(pkcal_forward(machine, command, 2, back, 2), PKCAL_STATUS_OK);
    CHECK(fabs(back[0] - pose[0]) < 1e-9 && fabs(back[1] - pose[1]) < 1e-9, "forward(inverse(p)) = p");
    double unreachable[2] = {700.0, 300.0};
    CHECK_STATUS(pkcal_ideal_inverse(machine, unreachable, 2, command, 2), PKCAL_STATUS_DOMAIN);
    double apart[2] = {0.0, 600.0};
    CHECK_STATUS(pkcal_forward(machine, apart, 2, back, 2), PKCAL_STATUS_CANNOT_ASSEMBLE);
    CHECK(strcmp(pkcal_status_str(PKCAL_STATUS_OK), "ok") == 0, "status_str(OK)");
    CHECK(strcmp(pkcal_status_str(-5), "unknown status code") == 0, "status_str of an unknown code");
    for (int code = 0; code <= PKCAL_STATUS_UNSUPPORTED; code++)
        CHECK(strlen(pkcal_status_str(code)) > 0, "every status has a description");
}

int main(int argc, char **argv) {
    if (argc != 4) {
        fprintf(stderr, "usage: %s MACHINE.toml MAP.json OTHER.toml\n", argv[0]);
        return 2;
    }
    size_t machine_len = 0, map_len = 0, other_len = 0;
    char *machine_text = read_file(argv[1], &machine_len);
    char *map_text = read_file(argv[2], &map_len);
    char *other_text = read_file(argv[3], &other_len);
    if (machine_text == NULL || map_text == NULL || other_text == NULL) {
        fprintf(stderr, "bad_input: cannot read the input files\n");
        return 2;
    }
    pkcal_error err;
    pkcal_machine *machine = pkcal_machine_from_toml(machine_text, machine_len, &err);
    pkcal_machine *other = pkcal_machine_from_toml(other_text, other_len, &err);
    pkcal_map *map = machine != NULL ? pkcal_map_from_json(map_text, map_len, machine, &err) : NULL;
    if (machine == NULL || other == NULL || map == NULL) {
        fprintf(stderr, "bad_input: the valid inputs do not load: %s\n", err.message);
        return 2;
    }
    machine_files(machine_text);
    maps(map_text, map_len, machine, other);
    targets(map, machine, other);
    kinematics(machine);
    pkcal_map_free(map);
    pkcal_machine_free(other);
    pkcal_machine_free(machine);
    free(machine_text);
    free(map_text);
    free(other_text);
    if (failures > 0) {
        fprintf(stderr, "bad_input: %d of %d checks failed\n", failures, checks);
        return 1;
    }
    printf("bad_input: %d checks passed\n", checks);
    return 0;
}
