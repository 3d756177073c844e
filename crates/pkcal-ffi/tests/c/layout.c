/*
 * layout: what a C (or C++) compiler makes of include/pkcal.h: the sizes, alignments and
 * field offsets of its types and the values of its constants, one "name value" per line.
 * Compared with the Rust definitions by tests/hostile_c.rs, as C99 and as C++11.
 */
#include <stddef.h>
#include <stdio.h>

#include "pkcal.h"

#define SHOW(name, value) printf("%s %lu\n", name, (unsigned long)(value))

int main(void) {
    SHOW("sizeof(pkcal_error)", sizeof(pkcal_error));
    SHOW("offsetof(pkcal_error, code)", offsetof(pkcal_error, code));
    SHOW("offsetof(pkcal_error, line)", offsetof(pkcal_error, line));
    SHOW("offsetof(pkcal_error, column)", offsetof(pkcal_error, column));
    SHOW("offsetof(pkcal_error, message)", offsetof(pkcal_error, message));
    SHOW("sizeof(pkcal_status)", sizeof(pkcal_status));
    SHOW("sizeof(pkcal_outside)", sizeof(pkcal_outside));
    SHOW("PKCAL_ERROR_MESSAGE_CAPACITY", PKCAL_ERROR_MESSAGE_CAPACITY);
    SHOW("PKCAL_STATUS_UNSUPPORTED", PKCAL_STATUS_UNSUPPORTED);
    SHOW("PKCAL_OUTSIDE_EXTRAPOLATE", PKCAL_OUTSIDE_EXTRAPOLATE);
    return 0;
}
