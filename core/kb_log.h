/* kb_log.h - leveled messages on stderr and a TTY-aware progress bar.
 *
 * The log level is process-wide configuration set once by main from
 * --quiet/--verbose (it is not an error flag). Results go to stdout or files;
 * everything here goes to stderr so that stdout stays machine-readable.
 */
#ifndef KB_LOG_H
#define KB_LOG_H

#include <stddef.h>

typedef enum kb_log_level {
    KB_LOG_ERROR = 0, /* always shown */
    KB_LOG_WARN = 1,  /* shown unless --quiet */
    KB_LOG_INFO = 2,  /* default level */
    KB_LOG_DEBUG = 3  /* --verbose */
} kb_log_level;

/* Sets the highest level that is printed (default KB_LOG_INFO). */
void kb_log_set_level(kb_log_level level);

/* Returns the current level. */
kb_log_level kb_log_get_level(void);

/* Prints "kneebench: <level>: message\n" to stderr when level is enabled.
 * INFO messages are printed without the level word. */
void kb_log(kb_log_level level, const char *fmt, ...) __attribute__((format(printf, 2, 3)));

#define kb_log_error(...) kb_log(KB_LOG_ERROR, __VA_ARGS__)
#define kb_log_warn(...) kb_log(KB_LOG_WARN, __VA_ARGS__)
#define kb_log_info(...) kb_log(KB_LOG_INFO, __VA_ARGS__)
#define kb_log_debug(...) kb_log(KB_LOG_DEBUG, __VA_ARGS__)

/* A progress bar for long work (solver steps, frames, sweep members).
 * On a terminal it redraws one line in place at most ~10 times per second;
 * when stderr is not a terminal it prints a plain line at every 10 %;
 * with --quiet it prints nothing. Plain data: fill it with kb_progress_begin. */
typedef struct kb_progress {
    char label[64];
    size_t total;
    size_t done;
    double t_start;     /* seconds, monotonic */
    double t_last_draw; /* seconds, monotonic */
    int last_decile;
    int is_tty;
    int enabled;
} kb_progress;

/* Starts a bar for `total` units of work described by label ("kneebend steps"). */
void kb_progress_begin(kb_progress *p, const char *label, size_t total);

/* Records that `done` units (cumulative) are finished and redraws if due.
 * `note` (may be NULL) is a short text shown after the bar, e.g. "12.3 deg". */
void kb_progress_update(kb_progress *p, size_t done, const char *note);

/* Finishes the bar (prints the final state and a newline on a terminal). */
void kb_progress_end(kb_progress *p);

/* Monotonic wall clock in seconds. */
double kb_now(void);

#endif
