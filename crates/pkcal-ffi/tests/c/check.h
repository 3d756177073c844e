/*
 * check.h: what the two halves of the hostile C test share (tests/c/hostile.c, the calls;
 * tests/c/hostile_texts.c, the loader): the check counters and macros, the machine under
 * test, and the loader checks that hostile.c runs.
 */
#ifndef PKCAL_TEST_CHECK_H
#define PKCAL_TEST_CHECK_H

#include <stdio.h>

#include "pkcal.h"

/* Checks done and failed, and what is being checked (defined in hostile.c). */
extern int checks, failures;
extern const char *context;


#define CHECK(cond, what)                                                                  \
    do {                                                                                   \
        checks++;                                                                          \
        if (!(cond)) {                                                                     \
            failures++;                                                                    \
            fprintf(stderr, "hostile:%d: [%s] check failed: %s (%s)\n", __LINE__, context, \
                    what, #cond);                                                          \
        }                                                                                  \
    } while (0)

#define CHECK_STATUS(call, want)                                                               \
    do {                                                                                       \
        pkcal_status got_ = (call);                                                            \
        checks++;                                                                              \
        if (got_ != (want)) {                                                                  \
            failures++;                                                                        \
            fprintf(stderr, "hostile:%d: [%s] %s gave %d (%s), want %d (%s)\n", __LINE__,     \
                    context, #call, (int)got_, pkcal_status_str((int)got_), (int)(want),       \
                    pkcal_status_str((int)(want)));                                            \
        }                                                                                      \
    } while (0)

#define MAX_DIM 6
#define SENTINEL (-12345.0)

/* A machine under test: the handle, its dimensions, a valid pose and its command. */
typedef struct {
    pkcal_machine *m;
    size_t n_commands, n_pose;
    double pose[MAX_DIM], command[MAX_DIM];
} subject;

/* The loader checks (hostile_texts.c) on the text of a machine file and its subject. */
void hostile_texts(const char *text, size_t len);
void equivalent_texts(const subject *s, const char *text, size_t len);
void truncation(const char *text);

#endif /* PKCAL_TEST_CHECK_H */
