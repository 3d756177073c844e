/*
 * hostile_texts: the loader half of the hostile C test (see hostile.c): machine texts that
 * are empty, not UTF-8, hold NUL bytes, a BOM, CRLF line ends, tabs, keys or sections twice,
 * bad numbers, a million lines or a 10 MB line, and the error record cut exactly at its
 * capacity.
 */
#include <math.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#include "check.h"

static int contains(const char *text, const char *needle) { return strstr(text, needle) != NULL; }

/* The length of a string of at most `cap` bytes (cap when no NUL is among them). */
static size_t bounded_len(const char *s, size_t cap) {
    size_t n = 0;
    while (n < cap && s[n] != '\0') n++;
    return n;
}

/* The message is NUL-terminated inside the record and valid UTF-8 up to its end. */
static int well_formed(const pkcal_error *err) {
    size_t len = bounded_len(err->message, PKCAL_ERROR_MESSAGE_CAPACITY);
    if (len >= PKCAL_ERROR_MESSAGE_CAPACITY) return 0;
    for (size_t i = 0; i < len;) {
        unsigned char c = (unsigned char)err->message[i];
        size_t n = c < 0x80 ? 1 : (c >> 5) == 6 ? 2 : (c >> 4) == 14 ? 3 : (c >> 3) == 30 ? 4 : 0;
        if (n == 0 || i + n > len) return 0;
        for (size_t j = 1; j < n; j++)
            if (((unsigned char)err->message[i + j] >> 6) != 2) return 0;
        i += n;
    }
    return 1;
}

/* Loads `len` bytes copied into a buffer of exactly that size (no NUL after them). */
static pkcal_machine *load_exact(const char *text, size_t len, pkcal_error *err) {
    char *copy = malloc(len > 0 ? len : 1);
    memcpy(copy, text, len);
    pkcal_machine *m = pkcal_machine_from_toml(copy, len, err);
    free(copy);
    return m;
}

/* A refused machine text: the status, the line (0 = not checked), and a well-formed message
 * naming the text (and `needle` when not NULL). */
static void refused(const char *what, const char *text, size_t len, pkcal_status code, size_t line,
                    const char *needle) {
    pkcal_error err;
    memset(&err, 0x5a, sizeof err);
    context = what;
    pkcal_machine *m = load_exact(text, len, &err);
    CHECK(m == NULL, "refused");
    pkcal_machine_free(m);
    CHECK(err.code == code, err.message);
    if (line != 0) CHECK(err.line == line, err.message);
    CHECK(well_formed(&err), "a NUL-terminated UTF-8 message");
    CHECK(contains(err.message, "(machine text)"), err.message);
    if (needle != NULL) CHECK(contains(err.message, needle), err.message);
    CHECK(load_exact(text, len, NULL) == NULL, "refused with a NULL record too");
}

/* The text with `line` (1-based) replaced by `replacement` (a whole line, its newline included). */
static char *with_line(const char *text, size_t line, const char *replacement) {
    const char *start = text;
    for (size_t l = 1; l < line && start != NULL; l++) {
        start = strchr(start, '\n');
        if (start != NULL) start++;
    }
    if (start == NULL) return NULL;
    const char *end = strchr(start, '\n');
    end = end != NULL ? end + 1 : start + strlen(start);
    size_t head = (size_t)(start - text), tail = strlen(end);
    char *out = malloc(head + strlen(replacement) + tail + 1);
    memcpy(out, text, head);
    strcpy(out + head, replacement);
    strcat(out, end);
    return out;
}

/* The text with `extra` (whole lines) inserted before line `line` (1-based). */
static char *inserted(const char *text, size_t line, const char *extra) {
    const char *start = text;
    for (size_t l = 1; l < line && start != NULL; l++) {
        start = strchr(start, '\n');
        if (start != NULL) start++;
    }
    if (start == NULL) start = text + strlen(text);
    size_t head = (size_t)(start - text);
    char *out = malloc(strlen(text) + strlen(extra) + 1);
    memcpy(out, text, head);
    strcpy(out + head, extra);
    strcat(out, start);
    return out;
}

/* The 1-based line of the first line that starts with `prefix`, 0 if none. */
static size_t line_of(const char *text, const char *prefix) {
    size_t line = 1, n = strlen(prefix);
    for (const char *p = text; p != NULL && *p != '\0'; line++) {
        if (strncmp(p, prefix, n) == 0) return line;
        p = strchr(p, '\n');
        if (p != NULL) p++;
    }
    return 0;
}

/* Every hostile variant of a valid machine text. */
void hostile_texts(const char *text, size_t len) {
    pkcal_error err;
    context = "loader";
    CHECK(pkcal_machine_from_toml(NULL, 0, &err) == NULL && err.code == PKCAL_STATUS_NULL_POINTER, "NULL, 0");
    CHECK(pkcal_machine_from_toml(NULL, SIZE_MAX, &err) == NULL && err.code == PKCAL_STATUS_NULL_POINTER,
          "NULL, SIZE_MAX");
    CHECK(pkcal_machine_from_toml(text, SIZE_MAX, &err) == NULL && err.code == PKCAL_STATUS_BAD_LENGTH,
          "SIZE_MAX: refused before reading");
    CHECK(well_formed(&err) && contains(err.message, "(machine text)"), err.message);
    refused("empty", "", 0, PKCAL_STATUS_PARSE, 0, NULL);
    refused("one space", " ", 1, PKCAL_STATUS_PARSE, 0, NULL);
    const char not_utf8[] = "kind = \"scissor-2015\"\n\xff\xfe = 1\n";
    refused("not UTF-8", not_utf8, sizeof not_utf8 - 1, PKCAL_STATUS_BAD_ARGUMENT, 2, ":2:1: not UTF-8 text (byte 22");
    /* A NUL byte inside: the text is `len` bytes, not a C string. */
    char *nul = malloc(len + 1);
    memcpy(nul, text, len);
    size_t cut = len / 2;
    while (cut > 0 && text[cut - 1] != '\n') cut--;
    nul[cut] = '\0';
    size_t nul_line = 1;
    for (size_t i = 0; i < cut; i++) nul_line += text[i] == '\n';
    refused("a NUL byte", nul, len, PKCAL_STATUS_PARSE, nul_line, NULL);
    free(nul);
    /* Duplicated key, bad numbers: each names its line and key. */
    /* (0x10 is TOML for 16: a valid number, refused or not by the machine's own rules.) */
    const char *numbers[] = {"nan", "inf", "-inf", "1,5", "1e999", "\"12\"", "", "1.5.2", "--1"};
    for (size_t v = 0; v < sizeof numbers / sizeof numbers[0]; v++) {
        char line[256];
        size_t value_line = line_of(text, "link_length = ");
        if (value_line == 0) value_line = line_of(text, "arm_length = ");
        if (value_line == 0) value_line = line_of(text, "base_radius = ");
        if (value_line == 0) continue;
        const char *at = text;
        for (size_t l = 1; l < value_line; l++) at = strchr(at, '\n') + 1;
        size_t klen = (size_t)(strchr(at, '=') - at);
        snprintf(line, sizeof line, "%.*s= %s\n", (int)klen, at, numbers[v]);
        char *bad = with_line(text, value_line, line);
        char what[64], key[64];
        snprintf(what, sizeof what, "value '%s'", numbers[v]);
        snprintf(key, sizeof key, "%.*s", (int)(klen - 1), at);
        refused(what, bad, strlen(bad), PKCAL_STATUS_PARSE, value_line, key);
        free(bad);
    }
    /* The same key twice. */
    size_t dup_line = line_of(text, "kind");
    char *dup = with_line(text, dup_line, "kind = \"scissor-2015\"\nkind = \"scissor-2015\"\n");
    refused("duplicated kind", dup, strlen(dup), PKCAL_STATUS_PARSE, dup_line + 1, "kind");
    free(dup);
    /* The same section twice (at the end of the text). */
    size_t section_line = line_of(text, "[geometry]"), last_line = 1;
    for (size_t i = 0; i + 1 < len; i++) last_line += text[i] == '\n';
    CHECK(section_line > 0, "the machine text has a [geometry] section");
    char *twice = inserted(text, last_line + 1, "[geometry]\n");
    /* (The message, "duplicate key", does not name the section yet: reported for pkcal-io.) */
    refused("duplicated section", twice, strlen(twice), PKCAL_STATUS_PARSE, last_line + 1, "duplicate");
    free(twice);
    char *unknown = with_line(text, dup_line, "kind = \"hexapod-9000\"\n");
    refused("unknown kind", unknown, strlen(unknown), PKCAL_STATUS_PARSE, dup_line, "hexapod-9000");
    free(unknown);
    /* A million comment lines, then the text with a bad value: refused at its line. */
    size_t million = 1000000, bad_at = line_of(text, "kind");
    char *tall = malloc(2 * million + len + 1);
    for (size_t i = 0; i < million; i++) memcpy(tall + 2 * i, "#\n", 2);
    char *bad_kind = with_line(text, bad_at, "kind = 7\n");
    memcpy(tall + 2 * million, bad_kind, strlen(bad_kind) + 1);
    refused("a million lines", tall, strlen(tall), PKCAL_STATUS_PARSE, million + bad_at, "kind");
    free(bad_kind);
    free(tall);
    /* 10 MB on one line (a comment), then the file: loads or is refused, never a crash. */
    size_t big = 10u << 20;
    char *long_line = malloc(big + len + 2);
    long_line[0] = '#';
    memset(long_line + 1, 'x', big - 1);
    long_line[big] = '\n';
    memcpy(long_line + big + 1, text, len);
    pkcal_machine *m = load_exact(long_line, big + 1 + len, &err);
    CHECK(m != NULL || (err.code == PKCAL_STATUS_PARSE && well_formed(&err)), "a 10 MB line");
    pkcal_machine_free(m);
    free(long_line);
}

/* Variants that must load, and give bit-identical kinematics: CRLF, tabs, a UTF-8 BOM. */
void equivalent_texts(const subject *s, const char *text, size_t len) {
    char *crlf = malloc(2 * len + 1), *tabs = malloc(len + 1);
    size_t c = 0;
    for (size_t i = 0; i < len; i++) {
        if (text[i] == '\n') crlf[c++] = '\r';
        crlf[c++] = text[i];
        tabs[i] = text[i] == ' ' ? '\t' : text[i];
    }
    char *bom = malloc(len + 3);
    memcpy(bom, "\xef\xbb\xbf", 3);
    memcpy(bom + 3, text, len);
    const char *names_[3] = {"CRLF", "tabs", "BOM"};
    const char *texts[3] = {crlf, tabs, bom};
    size_t lens[3] = {c, len, len + 3};
    for (int v = 0; v < 3; v++) {
        pkcal_error err;
        context = names_[v];
        pkcal_machine *m = load_exact(texts[v], lens[v], &err);
        if (v == 1 && m == NULL) {
            /* Tabs inside quoted strings change them: only the refusal's form is checked. */
            CHECK(err.code == PKCAL_STATUS_PARSE && well_formed(&err) && err.line > 0, err.message);
            continue;
        }
        CHECK(m != NULL, err.message);
        if (m == NULL) continue;
        double q[MAX_DIM], want[MAX_DIM];
        CHECK_STATUS(pkcal_inverse(m, s->pose, s->n_pose, q, s->n_commands), PKCAL_STATUS_OK);
        CHECK_STATUS(pkcal_inverse(s->m, s->pose, s->n_pose, want, s->n_commands), PKCAL_STATUS_OK);
        CHECK(memcmp(q, want, s->n_commands * sizeof(double)) == 0, "the same machine");
        pkcal_machine_free(m);
    }
    free(crlf);
    free(tabs);
    free(bom);
}

/* The record's message is cut exactly at its capacity: a message of L bytes is kept whole
 * when L < capacity, else its first capacity - 1 bytes (ASCII), always NUL-terminated. An
 * unknown key of k letters makes a message whose length grows by one per letter. */
void truncation(const char *text) {
    context = "truncation";
    size_t kind_line = line_of(text, "kind");
    size_t lengths[2] = {0, 0};
    pkcal_error err;
    char line[2048];
    for (size_t k = 1; k <= 2; k++) {
        snprintf(line, sizeof line, "%.*s = 1\n", (int)k, "zz");
        char *bad = inserted(text, kind_line + 1, line);
        CHECK(load_exact(bad, strlen(bad), &err) == NULL, "an unknown key is refused");
        lengths[k - 1] = strlen(err.message);
        free(bad);
    }
    size_t step = lengths[1] - lengths[0], base = lengths[0] - step;
    CHECK(step >= 1 && step <= 3, "the message grows with the key");
    if (step < 1 || step > 3) return;
    size_t cap = PKCAL_ERROR_MESSAGE_CAPACITY, seen = 0;
    for (size_t k = 1; base + step * k <= cap + 8; k++) {
        if (base + step * k + 8 < cap) continue;
        char key[1024];
        memset(key, 'z', k);
        key[k] = '\0';
        snprintf(line, sizeof line, "%s = 1\n", key);
        char *bad = inserted(text, kind_line + 1, line);
        memset(&err, 0x7f, sizeof err);
        CHECK(load_exact(bad, strlen(bad), &err) == NULL, "a long unknown key is refused");
        size_t want = base + step * k;
        size_t got = bounded_len(err.message, cap);
        CHECK(got == (want < cap ? want : cap - 1), "cut at capacity - 1, not before");
        CHECK(got < cap && err.message[got] == '\0', "NUL-terminated inside the record");
        seen++;
        free(bad);
    }
    CHECK(seen >= 8, "lengths around the capacity tried");
    /* Multi-byte characters: cut on a character boundary. */
    char *quoted = malloc(4096);
    strcpy(quoted, "\"");
    for (int i = 0; i < 600; i++) strcat(quoted, "\xc3\xa9");
    strcat(quoted, "\" = 1\n");
    char *bad = inserted(text, kind_line + 1, quoted);
    CHECK(load_exact(bad, strlen(bad), &err) == NULL, "a long UTF-8 key is refused");
    CHECK(well_formed(&err) && strlen(err.message) >= cap - 2, "cut on a character boundary near capacity");
    free(bad);
    free(quoted);
}

