/* kb_test.h - typed assertions on top of cmocka that print both values.
 *
 * Include after <setjmp.h>, <stdarg.h>, <stddef.h>, <stdint.h> and <cmocka.h>
 * (this header does that). Every numerical assertion states its tolerance. */
#ifndef KB_TEST_H
#define KB_TEST_H

#include <math.h>
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <string.h>

#include <cmocka.h>

/* |a - b| <= tol, printing both values and the difference on failure. */
#define KB_ASSERT_NEAR(a, b, tol)                                                     \
    do {                                                                              \
        double kb__a = (double)(a), kb__b = (double)(b), kb__t = (double)(tol);       \
        if (!(fabs(kb__a - kb__b) <= kb__t)) {                                        \
            print_error("%s = %.9g, %s = %.9g, |diff| = %.3g > tol %.3g\n", #a, kb__a, \
                        #b, kb__b, fabs(kb__a - kb__b), kb__t);                       \
            _fail(__FILE__, __LINE__);                                                \
        }                                                                             \
    } while (0)

/* |a - b| <= rel * |b|. */
#define KB_ASSERT_REL(a, b, rel)                                                      \
    do {                                                                              \
        double kb__a = (double)(a), kb__b = (double)(b), kb__r = (double)(rel);       \
        if (!(fabs(kb__a - kb__b) <= kb__r * fabs(kb__b))) {                          \
            print_error("%s = %.9g, %s = %.9g, rel diff = %.3g > %.3g\n", #a, kb__a,  \
                        #b, kb__b, fabs(kb__a - kb__b) / fabs(kb__b), kb__r);         \
            _fail(__FILE__, __LINE__);                                                \
        }                                                                             \
    } while (0)

/* lo <= a <= hi. */
#define KB_ASSERT_RANGE(a, lo, hi)                                                    \
    do {                                                                              \
        double kb__a = (double)(a), kb__lo = (double)(lo), kb__hi = (double)(hi);     \
        if (!(kb__a >= kb__lo && kb__a <= kb__hi)) {                                  \
            print_error("%s = %.9g outside [%.9g, %.9g]\n", #a, kb__a, kb__lo, kb__hi); \
            _fail(__FILE__, __LINE__);                                                \
        }                                                                             \
    } while (0)

/* The string s contains the substring sub. */
#define KB_ASSERT_CONTAINS(s, sub)                                                    \
    do {                                                                              \
        const char *kb__s = (s), *kb__sub = (sub);                                    \
        if (!kb__s || !strstr(kb__s, kb__sub)) {                                      \
            print_error("\"%s\" does not contain \"%s\"\n", kb__s ? kb__s : "(null)", kb__sub); \
            _fail(__FILE__, __LINE__);                                                \
        }                                                                             \
    } while (0)

/* A call returned the expected status; prints the error message otherwise. */
#define KB_ASSERT_STATUS(call, expected, err)                                         \
    do {                                                                              \
        int kb__rc = (call);                                                          \
        if (kb__rc != (expected)) {                                                   \
            print_error("%s returned %d, expected %d; message: %s\n", #call, kb__rc,  \
                        (int)(expected), (err)->message);                             \
            _fail(__FILE__, __LINE__);                                                \
        }                                                                             \
    } while (0)

#define KB_ASSERT_OK(call, err) KB_ASSERT_STATUS(call, 0, err)

#endif
