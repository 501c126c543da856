/* The verdict on the plan that the line search accepted (``verdict.Verdict``): one pass over its buffers.
 *
 * Z (N+1 x 8) the expected states, g (N) the robustified constraint, Xs ((N+1) x n_s x 8, row-major) the samples.
 * Returns a bit mask: 1 the merit or Z is not finite (nothing else is computed then); 2 a sample of nodes
 * 0..n_u left the physical range (v_lon below v_lon_min, or |v_lat| above tan_max v_lon; a NaN fails both);
 * 4 the largest slack from node ``first_far`` on exceeds ``far_tol``. Writes slack = max(g - 1, 0). NaN goes
 * where numpy's maximum and max take it: into the slack and into the largest slack, which then exceeds no
 * tolerance. */

#include <math.h>

static double nan_max(const double *a, int n) {
    double m = a[0];
    for (int j = 1; j < n && !isnan(m); ++j)
        if (a[j] > m || isnan(a[j])) m = a[j];
    return m;
}

int asnmpc_verdict(int N, int n_s, int n_u, int first_far, double far_tol, double v_lon_min, double tan_max, double merit,
                   const double *Z, const double *g, const double *Xs, double *slack) {
    if (!isfinite(merit)) return 1;
    for (int j = 0; j < (N + 1) * 8; ++j)
        if (!isfinite(Z[j])) return 1;
    int flags = 0;
    for (int j = 0; j < N; ++j) {
        double t = g[j] - 1.0;
        slack[j] = (t >= 0.0 || isnan(t)) ? t : 0.0;
    }
    if (n_u > 0) {
        for (int j = 0; j < (n_u + 1) * n_s; ++j) {
            double v_lon = Xs[8 * j + 3], v_lat = Xs[8 * j + 4];
            if (!(v_lon >= v_lon_min) || !(fabs(v_lat) <= tan_max * v_lon)) {
                flags |= 2;
                break;
            }
        }
    }
    if (first_far - 1 < N && nan_max(slack + first_far - 1, N - first_far + 1) > far_tol) flags |= 4;
    return flags;
}
