/* kb_report_util.c - byte buffer, HTML escaping, nice axis ticks, number
 * formatting. */
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <string.h>

#include "kb_report_internal.h"
#include "kb_util.h"

/* ------------------------------------------------------------ buffer */

static int buf_reserve(kb__buf *b, size_t extra)
{
    if (b->failed)
        return 0;
    if (b->len + extra + 1 <= b->cap)
        return 1;
    size_t cap = b->cap ? b->cap : 256;
    while (cap < b->len + extra + 1)
        cap *= 2;
    char *p = kb_realloc(b->data, cap);
    if (!p) {
        b->failed = 1;
        return 0;
    }
    b->data = p;
    b->cap = cap;
    return 1;
}

void kb__buf_append(kb__buf *b, const char *s, size_t n)
{
    if (!buf_reserve(b, n))
        return;
    memcpy(b->data + b->len, s, n);
    b->len += n;
    b->data[b->len] = '\0';
}

void kb__buf_puts(kb__buf *b, const char *s) { kb__buf_append(b, s, strlen(s)); }

void kb__buf_printf(kb__buf *b, const char *fmt, ...)
{
    va_list ap;
    va_start(ap, fmt);
    int n = vsnprintf(NULL, 0, fmt, ap);
    va_end(ap);
    if (n < 0 || !buf_reserve(b, (size_t)n))
        return;
    va_start(ap, fmt);
    vsnprintf(b->data + b->len, (size_t)n + 1, fmt, ap);
    va_end(ap);
    b->len += (size_t)n;
}

void kb__buf_free(kb__buf *b)
{
    kb_free(b->data);
    memset(b, 0, sizeof *b);
}

void kb__html_escape(kb__buf *b, const char *s)
{
    const char *run = s;
    for (; *s; s++) {
        const char *rep = NULL;
        switch (*s) {
        case '&': rep = "&amp;"; break;
        case '<': rep = "&lt;"; break;
        case '>': rep = "&gt;"; break;
        case '"': rep = "&quot;"; break;
        case '\'': rep = "&#39;"; break;
        default: break;
        }
        if (rep) {
            kb__buf_append(b, run, (size_t)(s - run));
            kb__buf_puts(b, rep);
            run = s + 1;
        }
    }
    kb__buf_append(b, run, (size_t)(s - run));
}

/* ------------------------------------------------------------ ticks */

/* The nice number (1, 2, 5 x 10^k) closest to x (round = 1) or not below x. */
static double nice_number(double x, int round)
{
    double e = floor(log10(x));
    double f = x / pow(10.0, e);
    double nf;
    if (round)
        nf = f < 1.5 ? 1 : f < 3 ? 2 : f < 7 ? 5 : 10;
    else
        nf = f <= 1 ? 1 : f <= 2 ? 2 : f <= 5 ? 5 : 10;
    return nf * pow(10.0, e);
}

void kb__nice_ticks(double lo, double hi, int target, kb__ticks *t)
{
    memset(t, 0, sizeof *t);
    if (!isfinite(lo) || !isfinite(hi)) {
        lo = 0.0;
        hi = 1.0;
    }
    if (lo > hi) {
        double s = lo;
        lo = hi;
        hi = s;
    }
    if (target < 2)
        target = 2;
    if (target > 10)
        target = 10;
    if (hi - lo < 1e-12 * fmax(1.0, fabs(lo))) {
        /* a constant: a unit-sized interval of the value's magnitude around it */
        double m = fabs(lo) > 0 ? nice_number(fabs(lo), 0) / 10.0 : 1.0;
        lo -= m;
        hi += m;
    }
    double step = nice_number((hi - lo) / target, 1);
    double first = floor(lo / step + 1e-9) * step;
    double last = ceil(hi / step - 1e-9) * step;
    int n = (int)floor((last - first) / step + 0.5) + 1;
    while (n > KB__TICKS_MAX) { /* cannot happen for target <= 10, kept as a guard */
        step = nice_number(step * 2.0, 0);
        first = floor(lo / step + 1e-9) * step;
        last = ceil(hi / step - 1e-9) * step;
        n = (int)floor((last - first) / step + 0.5) + 1;
    }
    t->step = step;
    t->lo = first;
    t->hi = last;
    t->n = n;
    for (int i = 0; i < n; i++) {
        double v = first + i * step;
        if (fabs(v) < 1e-9 * step)
            v = 0.0;
        t->v[i] = v;
    }
    int d = (int)ceil(-log10(step) - 1e-9);
    t->decimals = d > 0 ? d : 0;
}

void kb__log_ticks(double lo, double hi, kb__ticks *t)
{
    memset(t, 0, sizeof *t);
    t->log = 1;
    if (!(lo > 0) || !(hi > 0) || !isfinite(lo) || !isfinite(hi)) {
        lo = 1e-3;
        hi = 1.0;
    }
    if (lo > hi) {
        double s = lo;
        lo = hi;
        hi = s;
    }
    int e0 = (int)floor(log10(lo) + 1e-9), e1 = (int)ceil(log10(hi) - 1e-9);
    if (e1 <= e0)
        e1 = e0 + 1;
    int every = 1;
    while ((e1 - e0) / every + 1 > 10)
        every++;
    e0 = (int)floor((double)e0 / every) * every;
    e1 = (int)ceil((double)e1 / every) * every;
    t->lo = pow(10.0, e0);
    t->hi = pow(10.0, e1);
    t->step = pow(10.0, every);
    for (int e = e0; e <= e1 && t->n < KB__TICKS_MAX; e += every)
        t->v[t->n++] = pow(10.0, e);
    t->decimals = 0;
}

void kb__format_tick(const kb__ticks *t, double v, char *buf, size_t size)
{
    if (t->log) {
        int e = (int)floor(log10(v) + 0.5);
        if (e >= 0 && e <= 4)
            snprintf(buf, size, "%.0f", pow(10.0, e));
        else if (e < 0 && e >= -3)
            snprintf(buf, size, "%.*f", -e, pow(10.0, e));
        else
            snprintf(buf, size, "1e%d", e);
        return;
    }
    if (fabs(v) < 1e-9 * t->step)
        v = 0.0;
    snprintf(buf, size, "%.*f", t->decimals, v);
    if (!strcmp(buf, "-0"))
        snprintf(buf, size, "0");
}

/* ------------------------------------------------------------ numbers */

void kb__fmt(char *buf, size_t size, double v, int decimals, const char *unit)
{
    if (!isfinite(v)) {
        snprintf(buf, size, "n/a");
        return;
    }
    if (fabs(v) < 0.5 * pow(10.0, -decimals))
        v = 0.0; /* no "-0" */
    if (unit && unit[0])
        snprintf(buf, size, "%.*f %s", decimals, v, unit);
    else
        snprintf(buf, size, "%.*f", decimals, v);
}
