/* kb_study_defaults.c - the built-in default study (docs/study.md lists the
 * same values with their sources and reasons). */
#include <math.h>
#include <string.h>

#include "kb_study.h"

void kb_study_defaults(kb_study *s)
{
    memset(s, 0, sizeof *s);
    strcpy(s->name, "default");

    kb_design *d = &s->design;
    strcpy(d->name, "generic-uc-size4");
    kb_parametric_design *p = &d->parametric;
    p->distal_radius_mm = 35.0;
    p->posterior_radius_mm = 21.0;
    p->distal_arc_deg = 35.0;
    p->posterior_arc_end_deg = 150.0;
    p->anterior_arc_deg = 90.0;
    p->flange_length_mm = 25.0;
    p->flange_angle_deg = 0.0;
    p->coronal_radius_mm = 25.0;
    p->condyle_spacing_mm = 44.0;
    p->condyle_width_mm = 20.0;
    p->sulcus_angle_deg = 145.0;
    p->groove_depth_mm = 5.0;
    p->femur_thickness_mm = 8.0;
    p->sagittal_conformity = 0.92;
    p->coronal_conformity = 0.95;
    p->insert_min_thickness_mm = 9.0;
    p->insert_width_mm = 72.0;
    p->insert_depth_mm = 48.0;
    p->anterior_lip_mm = 3.0;
    p->patella_diameter_mm = 32.0;
    p->patella_dome_radius_mm = 22.0;
    p->patella_thickness_mm = 9.0;
    p->articular_density_per_mm2 = 3.0;
    strcpy(d->femur.units, "mm");
    strcpy(d->insert.units, "mm");
    strcpy(d->patella.units, "mm");
    /* landmarks: not given (NAN), i.e. found by the geometry's rules */
    double *lm = (double *)&d->landmarks;
    for (size_t i = 0; i < sizeof d->landmarks / sizeof(double); i++)
        lm[i] = NAN;

    kb_materials *m = &s->materials;
    m->pe_youngs_modulus_MPa = 600.0;
    m->pe_poisson_ratio = 0.46;
    m->pe_yield_stress_MPa = 25.0;
    m->pe_tangent_modulus_MPa = 50.0;
    m->contact_law = KB_CONTACT_LINEAR;
    m->friction = 0.05;

    kb_soft_tissue *t = &s->soft_tissue;
    t->patellar_tendon_stiffness_N_per_mm = 500.0;
    t->patella_height_offset_mm = 0.0;
    t->collateral_stiffness_N_per_mm = 60.0;
    t->collateral_medial_share = 0.55;
    t->quadriceps_q_angle_deg = 6.0;
    t->quadriceps_preload_N = 20.0;
    t->quadriceps_tendon_thickness_mm = 8.0;

    kb_loads *l = &s->loads;
    l->n_cycles = 3;
    l->cycles[0].kind = KB_CYCLE_KNEEBEND;
    l->cycles[1].kind = KB_CYCLE_SITDOWN;
    l->cycles[2].kind = KB_CYCLE_STANDUP;
    for (int i = 0; i < KB_MAX_CYCLES; i++)
        strcpy(l->cycles[i].sheet, "Dat_HIGH100");
    l->ground_reaction_N = 490.5;
    l->steps = 600;

    kb_solver_settings *v = &s->solver;
    v->mode = KB_MODE_RIGID;
    v->load_split = KB_SPLIT_COUPLED;
    v->max_iterations = 50;
    v->force_tolerance_N = 0.1;
    v->friction_slip_mm = 0.01;
    v->max_bisections = 6;
    v->fe_contact_element_mm = 1.0;
    v->fe_coarse_element_mm = 3.0;

    kb_outputs *o = &s->outputs;
    o->render = 1;
    o->video_width = 1280;
    o->video_height = 720;
    o->video_fps = 30;
    o->pressure_scale_MPa = 0.0;
    o->xdmf_every_steps = 4;
}
