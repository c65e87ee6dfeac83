/* bench_solver.c - solver performance: one 600-step synthetic knee-bend
 * cycle at the default mesh density on one core. Prints wall time, steps/s,
 * Newton iterations per step, contact elements and peak memory. */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/resource.h>

#include "kb_geometry.h"
#include "kb_log.h"
#include "kb_run.h"
#include "kb_study.h"

int main(int argc, char **argv)
{
    int repeats = argc > 1 ? atoi(argv[1]) : 3;
    if (repeats < 1)
        repeats = 1;
    kb_log_set_level(KB_LOG_ERROR);
    kb_study study;
    kb_study_defaults(&study);
    kb_error err = {0};
    double t0 = kb_now();
    kb_implant *imp = NULL;
    if (kb_implant_create(&study, &imp, &err) != KB_OK) {
        fprintf(stderr, "bench_solver: %s\n", err.message);
        return 1;
    }
    double t_build = kb_now() - t0;
    printf("kneebench solver benchmark (rigid mode, synthetic knee bend, %d steps, 1 thread)\n",
           study.loads.steps);
    printf("  implant build (meshes + distance field): %.3f s\n", t_build);
    printf("  insert contact triangles: %zu, patella contact triangles: %zu\n",
           imp->insert_surface.n, imp->patella_surface.n);
    double best = 1e30;
    kb_cycle_summary s = {0};
    for (int r = 0; r < repeats; r++) {
        kb_cycle_spec spec;
        memset(&spec, 0, sizeof spec);
        spec.kind = KB_CYCLE_KNEEBEND;
        kb_run_options opt = {.write_state = 0, .quiet_progress = 1};
        if (kb_run_cycle(&study, imp, &spec, &opt, &s, &err) != KB_OK) {
            fprintf(stderr, "bench_solver: %s\n", err.message);
            return 1;
        }
        printf("  run %d: %.3f s wall, %d/%d steps converged, %.2f Newton iterations/step\n", r + 1,
               s.wall_s, s.converged, s.steps, s.mean_iterations);
        if (s.wall_s < best)
            best = s.wall_s;
    }
    struct rusage ru;
    getrusage(RUSAGE_SELF, &ru);
    printf("  best cycle: %.3f s (target <= 1 s), %.0f steps/s\n", best, s.steps / best);
    const kb_model_counters *c = &s.counters;
    printf("  where the time goes (last run): solve %.3f s = residual/Jacobian evaluations %.3f s "
           "(%ld, %ld with Jacobian; of the %zu PE triangles %.0f evaluated exactly each time, the "
           "rest skipped by the lazy bound; %ld curvature widenings; %.0f triangle clusters "
           "skipped whole each time) + Newton bookkeeping and outputs %.3f s\n",
           s.solve_s, c->eval_s, c->evaluations, c->jacobians,
           imp->insert_surface.n + imp->patella_surface.n,
           c->evaluations ? (double)c->contact_evaluations / (double)c->evaluations : 0.0,
           c->curvature_widenings,
           c->evaluations ? (double)c->clusters_skipped / (double)c->evaluations : 0.0,
           s.solve_s - c->eval_s);
    printf("  peak resident memory: %.1f MB (target <= 300 MB)\n", ru.ru_maxrss / 1024.0);
    kb_implant_destroy(&imp);
    return 0;
}
