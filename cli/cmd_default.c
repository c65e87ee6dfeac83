/* cmd_default.c - `kneebench` with no command: the default job. */
#include <stdio.h>

#include "kb_cli.h"
#include "kb_log.h"

int kb_cmd_default(int argc, char **argv, kb_error *err)
{
    (void)argc;
    (void)argv;
    (void)err;
    kb_log_info("the default job is not wired yet; run 'kneebench --help'");
    return KB_OK;
}
