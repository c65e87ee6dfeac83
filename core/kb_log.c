#define _POSIX_C_SOURCE 200809L
#include "kb_log.h"

#include <stdarg.h>
#include <stdio.h>
#include <string.h>
#include <time.h>
#include <unistd.h>

static kb_log_level g_level = KB_LOG_INFO;

void kb_log_set_level(kb_log_level level) { g_level = level; }
kb_log_level kb_log_get_level(void) { return g_level; }

void kb_log(kb_log_level level, const char *fmt, ...)
{
    if (level > g_level)
        return;
    static const char *const names[] = {"error: ", "warning: ", "", "debug: "};
    fprintf(stderr, "kneebench: %s", names[level]);
    va_list ap;
    va_start(ap, fmt);
    vfprintf(stderr, fmt, ap);
    va_end(ap);
    fputc('\n', stderr);
}

double kb_now(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

static void draw(kb_progress *p, const char *note, int final)
{
    double el = kb_now() - p->t_start;
    double frac = p->total ? (double)p->done / (double)p->total : 1.0;
    double eta = (frac > 0.0 && frac < 1.0) ? el * (1.0 - frac) / frac : 0.0;
    if (p->is_tty) {
        char bar[31];
        int filled = (int)(frac * 30.0 + 0.5);
        for (int i = 0; i < 30; i++)
            bar[i] = i < filled ? '#' : '.';
        bar[30] = '\0';
        fprintf(stderr, "\r  %-20s [%s] %3d%% %zu/%zu  %.1fs", p->label, bar,
                (int)(frac * 100.0), p->done, p->total, el);
        if (!final && eta > 0.0)
            fprintf(stderr, " eta %.1fs", eta);
        if (note)
            fprintf(stderr, "  %s", note);
        fputs("\033[K", stderr);
        if (final)
            fputc('\n', stderr);
    } else {
        fprintf(stderr, "  %s: %3d%% (%zu/%zu) %.1fs%s%s\n", p->label, (int)(frac * 100.0),
                p->done, p->total, el, note ? "  " : "", note ? note : "");
    }
    fflush(stderr);
}

void kb_progress_begin(kb_progress *p, const char *label, size_t total)
{
    memset(p, 0, sizeof *p);
    snprintf(p->label, sizeof p->label, "%s", label);
    p->total = total;
    p->t_start = kb_now();
    p->t_last_draw = 0.0;
    p->last_decile = -1;
    p->is_tty = isatty(STDERR_FILENO);
    p->enabled = g_level >= KB_LOG_INFO;
}

void kb_progress_update(kb_progress *p, size_t done, const char *note)
{
    p->done = done;
    if (!p->enabled)
        return;
    if (p->is_tty) {
        double t = kb_now();
        if (t - p->t_last_draw < 0.1)
            return;
        p->t_last_draw = t;
        draw(p, note, 0);
    } else {
        int decile = p->total ? (int)(10 * done / p->total) : 10;
        if (decile == p->last_decile || decile >= 10)
            return;
        p->last_decile = decile;
        if (decile > 0)
            draw(p, note, 0);
    }
}

void kb_progress_end(kb_progress *p)
{
    if (!p->enabled)
        return;
    draw(p, NULL, 1);
}
