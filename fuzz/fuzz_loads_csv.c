/* fuzz_loads_csv.c - the kneebench load CSV reader (kb_load_cycle_read on a
 * .csv file): any input gives a cycle or a KB_EINPUT message, never a
 * crash, and nothing leaks. */
#include "kb_fuzz.h"
#include "kb_loads.h"

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    const char *path = kb__fuzz_file(data, size, ".csv");
    if (!path)
        return 0;
    kb_error err = {0};
    kb_load_cycle c;
    int rc = kb_load_cycle_read(path, NULL, &c, &err);
    kb__fuzz_report(rc, &err);
    if (rc == KB_OK)
        kb_load_cycle_free(&c);
    return 0;
}
