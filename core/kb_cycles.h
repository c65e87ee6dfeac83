/* kb_cycles.h - the activity cycles: ONE table, from which everything that
 * names or treats a cycle by kind is generated (the kb_cycle_kind enum,
 * kb_cycle_name / kb_cycle_from_name and the study schema's names in
 * solver/study, the patella-model choice in solver/model, the report's
 * cycle order and seed-paper references). Header-only, so that every room
 * (report/ included, which links no solver code) reads the same rows.
 *
 * Columns of KB_CYCLES(X) rows, X(ID, name, title, patella, pf_N, pf_deg):
 *   ID       enum suffix: KB_CYCLE_<ID>, numbered in table order from 0
 *   name     the study-file and directory name ("kneebend")
 *   title    words for reports and messages ("knee bend")
 *   patella  1: solved with the patella model (the squat-like cycles the
 *            seed paper's patellofemoral model is built for); 0: the
 *            no-patella model (tibiofemoral joint only)
 *   pf_N, pf_deg
 *            the seed paper's peak patellofemoral force for this cycle
 *            under its HIGH100 loads (N) and the flexion where it occurs
 *            (deg), which the report compares with; 0, 0: the paper gives
 *            none
 *
 * Adding a cycle: a row here, and its synthetic stand-in load (a recipe in
 * solver/loads/kb_loads_synth.c; test_loads fails for a cycle without
 * one). The order of the rows is the order of `kneebench run --cycle all`
 * and of the report; append new cycles at the end (the enum values are
 * stored in state files' provenance by name, not number, but keep them
 * stable anyway). */
#ifndef KB_CYCLES_H
#define KB_CYCLES_H

#include <string.h>

/* clang-format off */
#define KB_CYCLES(X)                                                       \
    X(KNEEBEND,   "kneebend",   "knee bend",   1, 2563, 91.4)              \
    X(SITDOWN,    "sitdown",    "sit down",    1, 2600, 84.2)              \
    X(STANDUP,    "standup",    "stand up",    1, 2872, 86.1)              \
    X(WALKING,    "walking",    "walking",     0, 0,    0)                 \
    X(STAIRSUP,   "stairsup",   "stairs up",   0, 0,    0)                 \
    X(STAIRSDOWN, "stairsdown", "stairs down", 0, 0,    0)
/* clang-format on */

#define KB__CYCLE_ENUM(id, name, title, patella, pf_N, pf_deg) KB_CYCLE_##id,
typedef enum kb_cycle_kind { KB_CYCLES(KB__CYCLE_ENUM) KB_CYCLE_COUNT } kb_cycle_kind;
#undef KB__CYCLE_ENUM

/* One row of the table. */
typedef struct kb_cycle_info {
    const char *name;
    const char *title;
    int has_patella;
    double paper_peak_pf_N;         /* 0: none */
    double paper_peak_pf_flexion_deg;
} kb_cycle_info;

#define KB__CYCLE_ROW(id, name, title, patella, pf_N, pf_deg) {name, title, patella, pf_N, pf_deg},
static const kb_cycle_info kb_cycle_table[KB_CYCLE_COUNT] = {KB_CYCLES(KB__CYCLE_ROW)};
#undef KB__CYCLE_ROW

/* The names, NULL-terminated (for name lists such as the study schema's). */
#define KB__CYCLE_NAME(id, name, title, patella, pf_N, pf_deg) name,
static const char *const kb_cycle_names[KB_CYCLE_COUNT + 1] = {KB_CYCLES(KB__CYCLE_NAME) NULL};
#undef KB__CYCLE_NAME

/* The row of kind, or NULL for a value outside the table. */
static inline const kb_cycle_info *kb_cycle_info_of(kb_cycle_kind kind)
{
    return (int)kind >= 0 && kind < KB_CYCLE_COUNT ? &kb_cycle_table[kind] : NULL;
}

/* The kind named name (exact match), or -1. */
static inline int kb_cycle_index(const char *name)
{
    for (int i = 0; name && i < KB_CYCLE_COUNT; i++)
        if (!strcmp(name, kb_cycle_table[i].name))
            return i;
    return -1;
}

#endif
