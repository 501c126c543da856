/* The moving-average estimate (``estimator.MovingAverage``) of one measurement z (nx states).
 *
 * ``buf`` (depth x nx, row-major, newest first) moves down a row and takes z on top; state i then averages the
 * offsets of its first used[i] rows from z (the heading's wrapped to [-pi, pi) as numpy's remainder wraps it)
 * and adds z: est_i = z_i + (sum of the offsets) / used_i. The same operations in the same order as the numpy
 * fallback (rows summed top down, the unused rows as +0.0), compiled without contraction into FMAs, so the
 * estimate is the fallback's bit for bit. */

#include <math.h>
#include <string.h>

static double wrap(double a) {
    const double pi = 3.141592653589793, two_pi = 6.283185307179586;
    double x = a + pi, mod = fmod(x, two_pi);
    if (mod != 0.0) {
        if (mod < 0.0) mod += two_pi;
    } else {
        mod = 0.0; /* numpy's remainder: a zero takes the sign of the divisor */
    }
    return mod - pi;
}

void asnmpc_moving_average(double *buf, int depth, int nx, const int *used, int psi, const double *z, double *est) {
    memmove(buf + nx, buf, sizeof(double) * (size_t)((depth - 1) * nx));
    memcpy(buf, z, sizeof(double) * (size_t)nx);
    for (int i = 0; i < nx; ++i) {
        double sum = 0.0;
        for (int r = 0; r < depth; ++r) {
            double rel = buf[r * nx + i] - z[i];
            if (i == psi) rel = wrap(rel);
            double term = r < used[i] ? rel : 0.0;
            sum = r ? sum + term : term;
        }
        est[i] = z[i] + sum / (double)used[i];
    }
}
