/* The block recursion of the condensed (S)NMPC: sensitivities of the samples and of the expected state
 * to the stacked controls, the gradient of the robustified constraint, the Gauss-Newton Jacobian and Hessian.
 * See condense.py for the layout of every array; the inner loops run over contiguous columns. */

#include <stdint.h>
#include <string.h>

#define NX 8
#define NU 2

/* out[r][0:c] = copy_r in[r][0:c] + sum_{lo_r <= a < hi_r} A[r, a] in[a][0:c] for an 8 x 8 column-major A whose
 * structure `rows` gives (copy, lo, hi) per row (``trajectory.chain_rows``); rows of in/out are `stride` apart. */
static void chain(const double *restrict A, const int *restrict rows, const double *restrict in, double *restrict out, int c, int stride) {
    for (int r = 0; r < NX; ++r) {
        double *restrict o = out + r * stride;
        const int copy = rows[3 * r], lo = rows[3 * r + 1], hi = rows[3 * r + 2];
        if (copy) memcpy(o, in + r * stride, sizeof(double) * c);
        else memset(o, 0, sizeof(double) * c);
        for (int a = lo; a < hi; ++a) {
            const double w = A[a * NX + r];
            const double *restrict x = in + a * stride;
            for (int col = 0; col < c; ++col) o[col] += w * x[col];
        }
    }
}

/* the new control's columns c, c+1 of out: an 8 x 2 column-major B */
static void place(const double *B, double *out, int c, int stride) {
    for (int r = 0; r < NX; ++r) {
        out[r * stride + c] = B[r];
        out[r * stride + c + 1] = B[NX + r];
    }
}

/* row[0:c] = sum_r w[r] M[r][0:c] */
static void weigh(const double *restrict w, const double *restrict M, double *restrict row, int c, int stride, int accumulate) {
    if (!accumulate) memset(row, 0, sizeof(double) * c);
    for (int r = 0; r < NX; ++r) {
        const double wr = w[r];
        if (wr == 0.0) continue;
        const double *restrict x = M + r * stride;
        for (int col = 0; col < c; ++col) row[col] += wr * x[col];
    }
}

void asnmpc_condense(int N, int ns, int nu, const double *As, const double *Bs, const double *Az, const double *Bz,
                     const double *a0, const double *W, const double *dhz, const double *vcoef, const double *sqrt_wy, const double *sqrt_mu,
                     const int *rows, const double *wu,
                     double *S, double *dZ, double *dg, double *J, double *H) {
    const int nv = NU * N, block = NX * nv;
    double *cur = S, *nxt = S + ns * block;
    for (int k = 0; k < N; ++k) {
        const int c = NU * k, j = k + 1;
        double *z_next = dZ + j * block;
        double *g_row = dg + k * nv;
        if (k < nu) {
            for (int i = 0; i < ns; ++i) {
                chain(As + (k * ns + i) * NX * NX, rows, cur + i * block, nxt + i * block, c, nv);
                place(Bs + (k * ns + i) * NX * NU, nxt + i * block, c, nv);
            }
            for (int r = 0; r < NX; ++r) {
                double *restrict o = z_next + r * nv;
                memset(o, 0, sizeof(double) * (c + NU));
                for (int i = 0; i < ns; ++i) {
                    const double w = a0[i], *restrict x = nxt + i * block + r * nv;
                    for (int col = 0; col < c + NU; ++col) o[col] += w * x[col];
                }
            }
            if (j < nu) {
                memset(g_row, 0, sizeof(double) * (c + NU));
                for (int i = 0; i < ns; ++i) weigh(W + (k * ns + i) * NX, nxt + i * block, g_row, c + NU, nv, 1);
            } else {
                weigh(dhz + k * NX, z_next, g_row, c + NU, nv, 0);
            }
            double *t = cur;
            cur = nxt;
            nxt = t;
        } else {
            chain(Az + k * NX * NX, rows, dZ + k * block, z_next, c, nv);
            place(Bz + k * NX * NU, z_next, c, nv);
            weigh(dhz + k * NX, z_next, g_row, c + NU, nv, 0);
        }
        /* Gauss-Newton rows of node j: x, y, psi and v = |(v_lon, v_lat)|, weighted, and the heading
         * curvature row sqrt(mu_j) d psi_j / dU (mu_0 weighs node 0, whose heading U does not move) */
        double *Jr = J + k * 5 * nv;
        for (int r = 0; r < 3; ++r) {
            const double w = sqrt_wy[k * 4 + r], *x = z_next + r * nv;
            for (int col = 0; col < c + NU; ++col) Jr[r * nv + col] = w * x[col];
        }
        const double w0 = sqrt_wy[k * 4 + 3] * vcoef[k * 2], w1 = sqrt_wy[k * 4 + 3] * vcoef[k * 2 + 1];
        const double *x3 = z_next + 3 * nv, *x4 = z_next + 4 * nv;
        for (int col = 0; col < c + NU; ++col) Jr[3 * nv + col] = w0 * x3[col] + w1 * x4[col];
        if (j < N) {
            const double m = sqrt_mu[j], *x2 = z_next + 2 * nv;
            double *Jm = J + (j - 1) * 5 * nv + 4 * nv;
            for (int col = 0; col < c + NU; ++col) Jm[col] = m * x2[col];
        }
    }
    /* The Gauss-Newton Hessian H = J'J + diag(wu): node k's five rows of J are zero past column 2k+2, so its
     * rank-5 update touches the leading block only; the lower triangle, five rows at a time, then mirrored. */
    memset(H, 0, sizeof(double) * nv * nv);
    for (int k = 0; k < N; ++k) {
        const int c = NU * k + NU;
        const double *r0 = J + k * 5 * nv, *r1 = r0 + nv, *r2 = r1 + nv, *r3 = r2 + nv, *r4 = r3 + nv;
        for (int a = 0; a < c; ++a) {
            const double w0 = r0[a], w1 = r1[a], w2 = r2[a], w3 = r3[a], w4 = r4[a];
            double *restrict h = H + a * nv;
            for (int b = 0; b <= a; ++b) h[b] += w0 * r0[b] + w1 * r1[b] + w2 * r2[b] + w3 * r3[b] + w4 * r4[b];
        }
    }
    for (int a = 0; a < nv; ++a) {
        H[a * nv + a] += wu[a];
        for (int b = 0; b < a; ++b) H[b * nv + a] = H[a * nv + b];
    }
}

/* 1 when none of x[0:n] is infinite or NaN (all exponent bits set), read from the bits: no floating-point
 * flag (-ffinite-math-only, -ffast-math) can fold it away */
static int all_finite(const double *x, int n) {
    uint64_t bad = 0;
    for (int i = 0; i < n; ++i) {
        uint64_t b;
        memcpy(&b, x + i, sizeof b);
        bad |= (~b & 0x7ff0000000000000ULL) == 0;
    }
    return bad == 0;
}

/* The data of the QP without slacks at the plan U (2N): the gradient f = J' res + wu .* U, the constraint rows
 * A = [dg; d delta_f / dU of nodes 1..N] and the bounds [u_lb - U, u_ub - U | -big, 1 - g | -dmax - delta_j,
 * dmax - delta_j] (the layout of ``qp.SoftQp``). Z is (N+1, 8) row-major. Returns 1 when H, f, A and the bounds
 * are finite, else 0. */
int asnmpc_qp_data(int N, const double *J, const double *res, const double *wu, const double *U, const double *u_lb,
                   const double *u_ub, const double *g, const double *Z, double dmax, double big, const double *H,
                   const double *dZ, const double *dg, double *f, double *A, double *bu, double *bl) {
    const int nv = NU * N, m = 5 * N;
    for (int a = 0; a < nv; ++a) f[a] = wu[a] * U[a];
    for (int r = 0; r < m; ++r) {  /* row r of node r / 5: zero past its 2 (r / 5) + 2 controls */
        const double w = res[r], *restrict x = J + r * nv;
        const int c = NU * (r / 5) + NU;
        if (w == 0.0) continue;
        for (int a = 0; a < c; ++a) f[a] += w * x[a];
    }
    memcpy(A, dg, sizeof(double) * N * nv);
    for (int j = 1; j <= N; ++j) memcpy(A + (N + j - 1) * nv, dZ + (j * NX + 6) * nv, sizeof(double) * nv);
    for (int a = 0; a < nv; ++a) {
        bu[a] = u_ub[a] - U[a];
        bl[a] = u_lb[a] - U[a];
    }
    for (int j = 0; j < N; ++j) {
        const double delta = Z[(j + 1) * NX + 6];
        bu[nv + j] = 1.0 - g[j];
        bl[nv + j] = -big;
        bu[nv + N + j] = dmax - delta;
        bl[nv + N + j] = -dmax - delta;
    }
    return all_finite(H, nv * nv) & all_finite(A, 2 * N * nv) & all_finite(f, nv) & all_finite(bu, nv + 2 * N) & all_finite(bl, nv + 2 * N);
}
