/* fuzz_loads_etibia.c - the Grand Challenge eTibia reader (kb_etibia_read)
 * and what is built from a trial (repetitions of the knee bend, sit down and
 * stand up, each as a load cycle): any input gives cycles or a KB_EINPUT
 * message, never a crash, and nothing leaks. */
#include "kb_fuzz.h"
#include "kb_loads.h"

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    const char *path = kb__fuzz_file(data, size, ".csv");
    if (!path)
        return 0;
    kb_error err = {0};
    kb_etibia_trial t;
    int rc = kb_etibia_read(path, 0, 0, &t, &err);
    kb__fuzz_report(rc, &err);
    if (rc != KB_OK)
        return 0;
    static const kb_cycle_kind kinds[3] = {KB_CYCLE_KNEEBEND, KB_CYCLE_SITDOWN, KB_CYCLE_STANDUP};
    for (int k = 0; k < 3; k++) {
        kb_etibia_rep reps[KB_ETIBIA_MAX_REPS];
        int n = 0;
        kb_error e2 = {0};
        if (kb_etibia_repetitions(&t, kinds[k], reps, KB_ETIBIA_MAX_REPS, &n, &e2) != KB_OK)
            continue;
        for (int r = 0; r < n && r < 4; r++) {
            kb_load_cycle c;
            if (kb_etibia_cycle(&t, &reps[r], kinds[k], r + 1, n, &c, &e2) == KB_OK)
                kb_load_cycle_free(&c);
        }
    }
    kb_etibia_free(&t);
    return 0;
}
