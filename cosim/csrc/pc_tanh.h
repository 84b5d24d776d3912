/* tanh for the compiled testbed (cosim/plant.py puts it in place of libm's tanh in the generated
 * RK4 step, pc_plant.c): the friction's tanh(v / v_eps) near rest, where the arm spends most of a
 * pulse run, is glibc's slow expm1 path; this one costs about half.
 *
 *   |x| < 2^-27:      x (the end stop's tanh(|pen| / 1e-4) is tanh(0) away from the stops);
 *   |x| < 0.3:        x + x z P(z), z = x^2, P the Taylor series of (tanh(x) / x - 1) / z to z^10
 *                     (coefficients 2^2n (2^2n - 1) B_2n / (2n)!, Bernoulli numbers B), evaluated
 *                     by Estrin's scheme; the first omitted term is below 1e-17 relative;
 *   0.3 <= |x| < 22:  (e - 1) / (e + 1), e = exp(2 |x|);
 *   |x| >= 22:        1 (as glibc: tanh rounds to 1 there); NaN stays NaN;
 * the sign of x put back with copysign (so tanh(-0) = -0). Error against the long double tanhl:
 * at most 2.3 ulp, glibc's own tanh 2.1 ulp (tests/test_testbed_fast_forms.py checks <= 3 ulp).
 */
#ifndef PC_TANH_H
#define PC_TANH_H
#include <math.h>

static double pc_tanh(double x)
{
    double a = fabs(x), r;
    if (a < 7.450580596923828125e-09) {   /* 2^-27: x^3 / 3 is below half an ulp of x */
        return x;
    }
    if (a < 0.3) {
        double z = a * a;
        double z2 = z * z, z4 = z2 * z2, z8 = z4 * z4;
        double p = (-3.33333333333333315e-01 + z * 1.33333333333333331e-01)
                   + z2 * (-5.39682539682539708e-02 + z * 2.18694885361552030e-02)
                   + z4 * ((-8.86323552990219733e-03 + z * 3.59212803657248114e-03)
                           + z2 * (-1.45583438705131833e-03 + z * 5.90027440945585947e-04))
                   + z8 * ((-2.39129114243552478e-04 + z * 9.69153795692945095e-05)
                           + z2 * -3.92783238833168327e-05);
        r = a + a * (z * p);
    } else if (a < 22.0) {
        double e = exp(2.0 * a);
        r = (e - 1.0) / (e + 1.0);
    } else {
        r = a == a ? 1.0 : a;
    }
    return copysign(r, x);
}

#endif
