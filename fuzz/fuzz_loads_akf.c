/* fuzz_loads_akf.c - the OrthoLoad AKF reader (kb_load_cycle_read on an
 * .akf file with a fixed, valid flexion CSV): any input gives a cycle or a
 * KB_EINPUT message, never a crash, and nothing leaks. */
#include <stdio.h>
#include <string.h>

#include "kb_fuzz.h"
#include "kb_loads.h"

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    static char flexion[600];
    if (!flexion[0]) {
        const char *dir = kb__fuzz_dir();
        if (!dir)
            return 0;
        snprintf(flexion, sizeof flexion, "%s/flexion.csv", dir);
        FILE *f = fopen(flexion, "w");
        if (!f)
            return 0;
        fputs("cycle_pct,flexion_deg\n0,0\n50,90\n100,0\n", f);
        fclose(f);
    }
    const char *path = kb__fuzz_file(data, size, ".akf");
    if (!path)
        return 0;
    kb_error err = {0};
    kb_load_cycle c;
    kb_load_options opt = {.flexion_path = flexion};
    int rc = kb_load_cycle_read(path, &opt, &c, &err);
    kb__fuzz_report(rc, &err);
    if (rc == KB_OK)
        kb_load_cycle_free(&c);
    return 0;
}
