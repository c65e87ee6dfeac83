/* kb_fuzz.h - what the fuzz targets share.
 *
 * Every target is a libFuzzer entry point, LLVMFuzzerTestOneInput, that
 * hands one input to one kneebench parser and releases everything it got.
 * Built with clang and -DKB_FUZZ=ON each target is a libFuzzer program; in
 * every other build the same source is linked with replay_main.c into a
 * program that runs the files (or directories of files) named on its
 * command line once each, which is how CTest replays the seed and crash
 * corpora under tests/fuzz/. A target never calls exit() or abort(): a
 * crash, a sanitizer report or a leak is the finding. */
#ifndef KB_FUZZ_H
#define KB_FUZZ_H

#include <stddef.h>
#include <stdint.h>

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);

/* Writes data to a file private to this process whose name ends in suffix
 * (".csv", ".xlsx", ...) and returns its path (static storage, rewritten on
 * every call), or NULL when the file cannot be written. The parsers take
 * paths, and some choose their format by the extension. */
const char *kb__fuzz_file(const uint8_t *data, size_t size, const char *suffix);

/* With the environment variable KB_FUZZ_VERBOSE set, prints what the
 * parser answered (status and message) to stderr; used to check that the
 * seeds reach the code they are meant to. */
struct kb_error;
void kb__fuzz_report(int status, const struct kb_error *err);

/* A private scratch directory (created on first use, same for the whole
 * process), or NULL. */
const char *kb__fuzz_dir(void);

#endif
