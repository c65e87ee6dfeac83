/* kb_study_schema.h - internal to the study module: the layout of a study
 * file, described once and used by the loader, the checker, the validator
 * and both writers (kb_study.c). Not part of the public contract; other
 * modules include kb_study.h only.
 *
 * A study file is a YAML mapping whose keys mirror the kb_study struct.
 * kb__study_fields lists every scalar-like key by its dotted path
 * ("materials.friction") in the order the writers emit them; mappings
 * ("design", "design.femur") are implied by the paths. The sequence
 * "loads.cycles" is one entry of type KB__CYCLES whose entries are
 * mappings described by kb__cycle_fields (paths relative to the entry). */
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

typedef struct kb__field {
    const char *path;          /* dotted key path */
    kb__ftype type;
    size_t offset, size;       /* of the member in kb_study (kb_cycle_spec for cycle fields) */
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

/* Comment lines written above a mapping by kb_study_write_defaults. */
typedef struct kb__section_doc {
    const char *path;
    const char *doc;
} kb__section_doc;
extern const kb__section_doc kb__study_sections[];

/* The libcyaml schema of the whole file (top level: kb_study, by pointer). */
extern const cyaml_schema_value_t kb__study_cyaml_schema;

#endif
