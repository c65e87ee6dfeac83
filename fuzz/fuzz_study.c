/* fuzz_study.c - the study YAML reader (kb_study_load): any input gives a
 * validated study or a KB_EINPUT message naming file, line and key. */
#include "kb_fuzz.h"
#include "kb_study.h"

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    const char *path = kb__fuzz_file(data, size, ".yaml");
    if (!path)
        return 0;
    kb_error err = {0};
    static kb_study s; /* large: not on the stack */
    kb__fuzz_report(kb_study_load(path, &s, &err), &err);
    return 0;
}
