/* kb_vec.h - small inline 3-vector and 3x3 (row-major) helpers for the model.
 * Internal to solver/ (kb__ prefix). */
#ifndef KB_VEC_H
#define KB_VEC_H

#include <math.h>
#include <string.h>

#ifndef M_PI
#define M_PI 3.14159265358979323846
#endif

static inline void kb__v_set(double o[3], double x, double y, double z) { o[0] = x; o[1] = y; o[2] = z; }
static inline void kb__v_copy(double o[3], const double a[3]) { memcpy(o, a, 3 * sizeof(double)); }
static inline void kb__v_add(double o[3], const double a[3], const double b[3]) { for (int i = 0; i < 3; i++) o[i] = a[i] + b[i]; }
static inline void kb__v_sub(double o[3], const double a[3], const double b[3]) { for (int i = 0; i < 3; i++) o[i] = a[i] - b[i]; }
static inline void kb__v_scale(double o[3], const double a[3], double s) { for (int i = 0; i < 3; i++) o[i] = a[i] * s; }
static inline void kb__v_axpy(double o[3], double s, const double a[3]) { for (int i = 0; i < 3; i++) o[i] += s * a[i]; }
static inline double kb__v_dot(const double a[3], const double b[3]) { return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]; }
static inline double kb__v_norm(const double a[3]) { return sqrt(kb__v_dot(a, a)); }
static inline void kb__v_cross(double o[3], const double a[3], const double b[3])
{
    double x = a[1] * b[2] - a[2] * b[1], y = a[2] * b[0] - a[0] * b[2], z = a[0] * b[1] - a[1] * b[0];
    o[0] = x; o[1] = y; o[2] = z;
}
/* o = M a */
static inline void kb__m_mul_v(double o[3], const double M[9], const double a[3])
{
    double x = M[0] * a[0] + M[1] * a[1] + M[2] * a[2];
    double y = M[3] * a[0] + M[4] * a[1] + M[5] * a[2];
    double z = M[6] * a[0] + M[7] * a[1] + M[8] * a[2];
    o[0] = x; o[1] = y; o[2] = z;
}
/* o = M^T a */
static inline void kb__mt_mul_v(double o[3], const double M[9], const double a[3])
{
    double x = M[0] * a[0] + M[3] * a[1] + M[6] * a[2];
    double y = M[1] * a[0] + M[4] * a[1] + M[7] * a[2];
    double z = M[2] * a[0] + M[5] * a[1] + M[8] * a[2];
    o[0] = x; o[1] = y; o[2] = z;
}
/* O = A B */
static inline void kb__m_mul(double O[9], const double A[9], const double B[9])
{
    double T[9];
    for (int i = 0; i < 3; i++)
        for (int j = 0; j < 3; j++)
            T[3 * i + j] = A[3 * i] * B[j] + A[3 * i + 1] * B[3 + j] + A[3 * i + 2] * B[6 + j];
    memcpy(O, T, sizeof T);
}
/* O = A^T B */
static inline void kb__mt_mul(double O[9], const double A[9], const double B[9])
{
    double T[9];
    for (int i = 0; i < 3; i++)
        for (int j = 0; j < 3; j++)
            T[3 * i + j] = A[i] * B[j] + A[3 + i] * B[3 + j] + A[6 + i] * B[6 + j];
    memcpy(O, T, sizeof T);
}
static inline void kb__m_identity(double M[9]) { memset(M, 0, 9 * sizeof(double)); M[0] = M[4] = M[8] = 1.0; }
static inline void kb__rot_x(double M[9], double a) { double c = cos(a), s = sin(a); double R[9] = {1, 0, 0, 0, c, -s, 0, s, c}; memcpy(M, R, sizeof R); }
static inline void kb__rot_y(double M[9], double a) { double c = cos(a), s = sin(a); double R[9] = {c, 0, s, 0, 1, 0, -s, 0, c}; memcpy(M, R, sizeof R); }
static inline void kb__rot_z(double M[9], double a) { double c = cos(a), s = sin(a); double R[9] = {c, -s, 0, s, c, 0, 0, 0, 1}; memcpy(M, R, sizeof R); }
/* Rotation matrix exp([w]x) (Rodrigues). */
static inline void kb__rot_exp(double M[9], const double w[3])
{
    double th = kb__v_norm(w);
    double a, b;
    if (th < 1e-8) { a = 1.0 - th * th / 6.0; b = 0.5 - th * th / 24.0; }
    else { a = sin(th) / th; b = (1.0 - cos(th)) / (th * th); }
    double x = w[0], y = w[1], z = w[2];
    M[0] = 1 - b * (y * y + z * z); M[1] = -a * z + b * x * y;      M[2] = a * y + b * x * z;
    M[3] = a * z + b * x * y;      M[4] = 1 - b * (x * x + z * z);   M[5] = -a * x + b * y * z;
    M[6] = -a * y + b * x * z;     M[7] = a * x + b * y * z;         M[8] = 1 - b * (x * x + y * y);
}
/* Cross-product matrix: [a]x b = a x b. */
static inline void kb__skew(double M[9], const double a[3])
{
    M[0] = 0; M[1] = -a[2]; M[2] = a[1];
    M[3] = a[2]; M[4] = 0; M[5] = -a[0];
    M[6] = -a[1]; M[7] = a[0]; M[8] = 0;
}
#endif
