/* kb_study_defaults.c - the built-in default study: every key at the
 * default of its row in the key table (kb_study_schema.c), and the default
 * load cycles (docs/study.md lists the values with their sources). */
#include <string.h>

#include "kb_study.h"
#include "kb_study_schema.h"

void kb_study_defaults(kb_study *s)
{
    memset(s, 0, sizeof *s);
    kb__study_apply_defaults(s);
    /* the default cycles: knee bend, sit down, stand up */
    kb_loads *l = &s->loads;
    l->n_cycles = 3;
    l->cycles[0].kind = KB_CYCLE_KNEEBEND;
    l->cycles[1].kind = KB_CYCLE_SITDOWN;
    l->cycles[2].kind = KB_CYCLE_STANDUP;
}
