#include "kb_error.h"

#include <stdio.h>
#include <string.h>

int kb_error_vset(kb_error *err, int status, const char *src_file, int src_line,
                  const char *fmt, va_list ap)
{
    if (!err)
        return status;
    char buf[KB_ERROR_MSG_MAX];
    vsnprintf(buf, sizeof buf, fmt, ap);
    if (err->status != KB_OK && err->message[0]) {
        /* Keep the inner (first) cause and add the outer context in front. */
        char joined[2 * KB_ERROR_MSG_MAX + 2];
        size_t n = strlen(buf);
        memcpy(joined, buf, n);
        joined[n++] = ':';
        joined[n++] = ' ';
        strcpy(joined + n, err->message);
        joined[KB_ERROR_MSG_MAX - 1] = '\0';
        memcpy(err->message, joined, KB_ERROR_MSG_MAX);
        return err->status;
    }
    err->status = status;
    memcpy(err->message, buf, sizeof buf);
    err->src_file = src_file;
    err->src_line = src_line;
    return status;
}

int kb_error_set(kb_error *err, int status, const char *src_file, int src_line,
                 const char *fmt, ...)
{
    va_list ap;
    va_start(ap, fmt);
    int rc = kb_error_vset(err, status, src_file, src_line, fmt, ap);
    va_end(ap);
    return rc;
}

void kb_error_clear(kb_error *err)
{
    if (!err)
        return;
    err->status = KB_OK;
    err->message[0] = '\0';
    err->src_file = NULL;
    err->src_line = 0;
}

const char *kb_status_name(int status)
{
    switch (status) {
    case KB_OK: return "ok";
    case KB_EFAIL: return "failure";
    case KB_EINPUT: return "bad input";
    case KB_ENOCONV: return "not converged";
    default: return "unknown status";
    }
}
