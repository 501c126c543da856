/* The projector's search (``projection.Projector``): the race-line segment nearest to (px, py) among the segments
 * lo .. hi - 1 (indices taken modulo n, so a search window may run over the start line).
 *
 * ``line`` holds five arrays of n doubles one after the other: the points' x and y (m), the segments' direction
 * tx, ty (m, to the next point) and their squared lengths (m^2). Segment i's foot parameter is clamped to
 * [0, 1]. The same operations in the same order as the numpy fallback, compiled without contraction into FMAs,
 * so the results are the fallback's bit for bit, NaN included (a NaN distance is the minimum, as in
 * numpy's argmin). Writes out = [lambda, e_x, e_y, cross] of the nearest segment and returns its index. */

#include <math.h>

int asnmpc_project(const double *line, int n, int lo, int hi, double px, double py, double *out) {
    const double *x = line, *y = line + n, *tx = line + 2 * n, *ty = line + 3 * n, *ds2 = line + 4 * n;
    int best = -1;
    double best_d2 = 0.0, best_lam = 0.0, best_ex = 0.0, best_ey = 0.0, best_dx = 0.0, best_dy = 0.0;
    for (int j = lo; j < hi; ++j) {
        int i = ((j % n) + n) % n;
        double dxp = px - x[i], dyp = py - y[i];
        double lam = (dxp * tx[i] + dyp * ty[i]) / ds2[i];
        lam = (lam >= 0.0 || isnan(lam)) ? lam : 0.0; /* numpy's maximum(lam, 0) */
        lam = (lam <= 1.0 || isnan(lam)) ? lam : 1.0; /* numpy's minimum(lam, 1) */
        double ex = dxp - lam * tx[i], ey = dyp - lam * ty[i];
        double d2 = ex * ex + ey * ey;
        if (best < 0 || d2 < best_d2 || (isnan(d2) && !isnan(best_d2))) {
            best = i;
            best_d2 = d2;
            best_lam = lam;
            best_ex = ex;
            best_ey = ey;
            best_dx = dxp;
            best_dy = dyp;
        }
        if (isnan(best_d2)) break; /* argmin stops at the first NaN */
    }
    out[0] = best_lam;
    out[1] = best_ex;
    out[2] = best_ey;
    out[3] = tx[best] * best_dy - ty[best] * best_dx;
    return best;
}
