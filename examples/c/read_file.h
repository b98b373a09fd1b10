/* A whole file as a NUL-terminated string, for the examples' scenario files: malloc'd (the
 * caller frees it), or NULL if it cannot be opened or read. Off the real-time path. */
#ifndef PUMA_EXAMPLES_READ_FILE_H
#define PUMA_EXAMPLES_READ_FILE_H

#include <stdio.h>
#include <stdlib.h>

static inline char *read_file(const char *path) {
    FILE *f = fopen(path, "rb");
    if (!f) return NULL;
    fseek(f, 0, SEEK_END);
    long n = ftell(f);
    fseek(f, 0, SEEK_SET);
    char *text = n >= 0 ? malloc((size_t)n + 1) : NULL;
    if (text && fread(text, 1, (size_t)n, f) == (size_t)n) {
        text[n] = 0;
    } else {
        free(text);
        text = NULL;
    }
    fclose(f);
    return text;
}

#endif
