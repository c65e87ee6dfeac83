/* kb_study_schema.h - internal to the study module: the layout of a study
 * file, described once and used by the loader, the checker, the validator
 * and both writers (kb_study.c). Not part of the public contract; other
 * modules include kb_study.h only.
 *
 * A study file is a YAML mapping whose keys mirror the kb_study struct.
 * kb__study_fields is THE key table: every scalar-like key by its dotted
 * path ("materials.friction") in the order the writers emit them, with its
 * type, place in kb_study, default, bounds, allowed names and doc. Mappings
 * ("design", "design.femur") are implied by the paths; each has a row in
 * kb__study_sections (its struct, and the comment above it in
 * `config --defaults`). The sequence "loads.cycles" is one entry of type
 * KB__CYCLES whose entries are mappings described by kb__cycle_fields
 * (paths relative to the entry; the first, "cycle", is required).
 *
 * Generated from these tables, nowhere else declared: the libcyaml schema
 * (kb__study_cyaml_schema), the defaults (kb__study_apply_defaults), the
 * loader's key checks and messages, kb_study_validate's ranges, both
 * writers (`config --defaults`, the resolved study), and the sweep's
 * numeric key paths (job/kb_sweep.c). */
#ifndef KB_STUDY_SCHEMA_H
#define KB_STUDY_SCHEMA_H

#include <stddef.h>

#include <cyaml/cyaml.h>

typedef enum kb__ftype {
    KB__DOUBLE,  /* double */
    KB__INT,     /* int */
    KB__BOOL,    /* int, 0 or 1; YAML true/false */
    KB__STRING,  /* char[size]; `names` (if any) lists the allowed values */
    KB__VEC3,    /* double[3]; YAML [x, y, z] */
    KB__ENUM,    /* an int-sized C enum; `names[i]` is the YAML name of value i */
    KB__CYCLES   /* kb_loads.cycles + n_cycles (only "loads.cycles") */
} kb__ftype;

typedef enum kb__bound { KB__NONE = 0, KB__INCL, KB__EXCL } kb__bound;

#define KB__KEY_PATH_MAX 160
#define KB__SECTION_CHILDREN_MAX 64

typedef struct kb__field {
    const char *path;          /* dotted key path */
    kb__ftype type;
    size_t offset, size;       /* of the member in kb_study (kb_cycle_spec for cycle fields) */
    double def;                /* default of numbers, booleans (0/1) and enums (the value) */
    const char *def_str;       /* default of strings (NULL = ""); vectors: every component at def */
    kb__bound lo_kind;         /* lower bound of numbers: none, >= lo, > lo */
    double lo;
    kb__bound hi_kind;         /* upper bound: none, <= hi, < hi */
    double hi;
    const char *const *names;  /* NULL-terminated: enum names / allowed strings */
    int nonempty;              /* strings: "" is not allowed; vectors: -1 = optional, all
                                  three NAN (the default) means "not given" */
    const char *doc;           /* meaning and unit, for comments and messages */
} kb__field;

extern const kb__field kb__study_fields[];
extern const size_t kb__study_field_count;
extern const kb__field kb__cycle_fields[];
extern const size_t kb__cycle_field_count;

/* A mapping of the study file: its path, the struct that holds its keys
 * (offset and size in kb_study), and the comment written above it by
 * kb_study_write_defaults (NULL: none). Terminated by a NULL path. */
typedef struct kb__section {
    const char *path;
    size_t offset, size;
    const char *doc;
} kb__section;
extern const kb__section kb__study_sections[];

/* The libcyaml schema of the whole file (top level: kb_study, by pointer),
 * generated from the tables on the first call (thread-safe) and kept for
 * the life of the process. NULL if the tables do not fit the generator's
 * fixed arrays or a key's section has no kb__study_sections row (a
 * programming error that test_study catches). */
const cyaml_schema_value_t *kb__study_cyaml_schema(void);

/* Sets every key of s to its table default (the loads.cycles entries get
 * their per-entry defaults; n_cycles and kinds are left alone). */
struct kb_study;
void kb__study_apply_defaults(struct kb_study *s);

#endif
