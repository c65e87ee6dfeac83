/* kb_error.h - status codes and the error context shared by every stage.
 *
 * Every fallible kneebench function returns an int status (KB_OK on success)
 * and, on failure, fills a caller-owned kb_error with a human message that
 * names the input file, line or key, the offending value and what was
 * expected, plus the source location that raised it (for --verbose).
 *
 * Status values double as the program's exit codes:
 *   0 KB_OK        success
 *   1 KB_EFAIL     failure (I/O, out of memory, internal error)
 *   2 KB_EINPUT    bad input or usage (study file, load file, mesh, options)
 *   3 KB_ENOCONV   the solver did not converge
 * Only cli/main.c turns a status into an exit code; no stage calls exit().
 *
 * Typical use inside a stage:
 *
 *   int kb_thing_load(const char *path, kb_thing *out, kb_error *err) {
 *       FILE *f = fopen(path, "r");
 *       KB_CHECK(err, f != NULL, KB_EINPUT, "%s: cannot open: %s", path, strerror(errno));
 *       KB_CALL(parse(f, out, err));
 *       ...
 *   }
 */
#ifndef KB_ERROR_H
#define KB_ERROR_H

#include <stdarg.h>

enum kb_status {
    KB_OK = 0,
    KB_EFAIL = 1,
    KB_EINPUT = 2,
    KB_ENOCONV = 3
};

#define KB_ERROR_MSG_MAX 1024

/* Plain data the caller owns (usually on the stack, zero-initialised).
 * status: the status of the first recorded error (KB_OK when none).
 * message: what went wrong, for the user.
 * src_file/src_line: where in kneebench's source it was raised. */
typedef struct kb_error {
    int status;
    char message[KB_ERROR_MSG_MAX];
    const char *src_file;
    int src_line;
} kb_error;

/* Records an error in err (if err is not NULL) and returns status, so a
 * caller can write `return kb_error_set(...)`. If err already holds an error
 * the new message is prepended as context: "outer: inner". */
int kb_error_set(kb_error *err, int status, const char *src_file, int src_line,
                 const char *fmt, ...) __attribute__((format(printf, 5, 6)));

/* Same as kb_error_set with a va_list. */
int kb_error_vset(kb_error *err, int status, const char *src_file, int src_line,
                  const char *fmt, va_list ap);

/* Resets err to "no error". Accepts NULL. */
void kb_error_clear(kb_error *err);

/* Returns a short constant name for a status ("ok", "failure", "bad input",
 * "not converged"); never NULL. */
const char *kb_status_name(int status);

/* Fails the current function with status and a formatted message unless cond
 * holds. Use in functions that return int status and have `kb_error *err`. */
#define KB_CHECK(err, cond, status, ...)                                        \
    do {                                                                        \
        if (!(cond))                                                            \
            return kb_error_set((err), (status), __FILE__, __LINE__, __VA_ARGS__); \
    } while (0)

/* Unconditional failure. */
#define KB_FAIL(err, status, ...) \
    return kb_error_set((err), (status), __FILE__, __LINE__, __VA_ARGS__)

/* Propagates a non-zero status returned by expr (the callee has filled err). */
#define KB_CALL(expr)                  \
    do {                               \
        int kb__status_ = (expr);      \
        if (kb__status_ != KB_OK)      \
            return kb__status_;        \
    } while (0)

/* Like KB_CALL but jumps to a cleanup label after storing the status in rc. */
#define KB_CALL_GOTO(rc, label, expr)  \
    do {                               \
        (rc) = (expr);                 \
        if ((rc) != KB_OK)             \
            goto label;                \
    } while (0)

#endif
