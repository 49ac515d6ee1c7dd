/* The reduced Gauss-Newton frame of artic_sim/fit/gauss_newton.py in C: the same steps in the
   same order (gauss_newton.py is its reference; tests/fit/test_fit_compiled_paths.py compares them).
   Compiled once per machine with box_qp.c in front of it (artic_sim/fit/native.py), so one
   library serves every model: the model enters through two CasADi-generated functions passed
   as pointers, the balance (q, a, q1, q0, dyn) -> f (n), f_q (n x n), f_a (n x nu) and the
   geometry (q) -> coil (nc), d coil/dq (nc x n), gaps (np), d gap/dq (np x n); matrices
   column-major. The box QP is artic_box_qp (box_qp.c, in the same library). */
#include <math.h>
#include <string.h>
typedef int (*artic_casadi_fn)(const double **arg, double **res, long long int *iw, double *w, int mem);
int artic_box_qp(int n, const double *h, const double *g, const double *lo, const double *hi,
                 double *x, double *work, int *iwork, int max_iter);

typedef struct {
    artic_casadi_fn balance, geometry;
    long long int *biw, *giw;
    double *bw, *gw;
    int n, nu, nc, np;
    const double *q1, *q0, *dyn;
} artic_model;

typedef struct { double *q, *f, *fq, *fa, *sens, *coil, *jc, *gap, *jg; } artic_point;

static int lu_factor(int n, double *lu, int *piv) {
    int i, j, k;
    for (k = 0; k < n; ++k) {
        int p = k;
        double best = fabs(lu[k + k * n]);
        for (i = k + 1; i < n; ++i) { double v = fabs(lu[i + k * n]); if (v > best) { best = v; p = i; } }
        if (!(best > 0.0)) return -3;
        piv[k] = p;
        if (p != k)
            for (j = 0; j < n; ++j) { double t = lu[k + j * n]; lu[k + j * n] = lu[p + j * n]; lu[p + j * n] = t; }
        for (i = k + 1; i < n; ++i) {
            double l = lu[i + k * n] / lu[k + k * n];
            lu[i + k * n] = l;
            for (j = k + 1; j < n; ++j) lu[i + j * n] -= l * lu[k + j * n];
        }
    }
    return 0;
}

static void lu_solve(int n, const double *lu, const int *piv, double *x) {
    int i, j, k;
    for (k = 0; k < n; ++k) { int p = piv[k]; if (p != k) { double t = x[k]; x[k] = x[p]; x[p] = t; } }
    for (i = 0; i < n; ++i) { double s = x[i]; for (j = 0; j < i; ++j) s -= lu[i + j * n] * x[j]; x[i] = s; }
    for (i = n - 1; i >= 0; --i) {
        double s = x[i];
        for (j = i + 1; j < n; ++j) s -= lu[i + j * n] * x[j];
        x[i] = s / lu[i + i * n];
    }
}

/* Newton on the balance from q_init at activations a, then sens = -f_q^-1 f_a and the geometry.
   0: converged; 1: not converged in max_iter; -1: a function failed; -2: NaN; -3: singular. */
static int equilibrium(const artic_model *m, const double *a, const double *q_init, double tol,
                       double tol_final, int max_iter, artic_point *p, double *lu, int *piv, int *n_eval) {
    int n = m->n, i, j, it, rc = 1;
    const double *arg[5];
    double *res[4];
    double *dx = lu + n * n;
    for (i = 0; i < n; ++i) p->q[i] = q_init[i];
    arg[0] = p->q; arg[1] = a; arg[2] = m->q1; arg[3] = m->q0; arg[4] = m->dyn;
    res[0] = p->f; res[1] = p->fq; res[2] = p->fa;
    for (it = 0;; ++it) {
        double fmax = 0.0;
        if (m->balance(arg, res, m->biw, m->bw, 0)) return -1;
        ++*n_eval;
        for (i = 0; i < n; ++i) { double v = fabs(p->f[i]); if (v != v) return -2; if (v > fmax) fmax = v; }
        if (fmax < tol) { rc = 0; break; }
        if (it >= max_iter) { rc = fmax < tol_final ? 0 : 1; break; }
        memcpy(lu, p->fq, sizeof(double) * n * n);
        if (lu_factor(n, lu, piv)) return -3;
        memcpy(dx, p->f, sizeof(double) * n);
        lu_solve(n, lu, piv, dx);
        for (i = 0; i < n; ++i) { p->q[i] -= dx[i]; if (!isfinite(p->q[i])) return -2; }
    }
    arg[0] = p->q;
    res[0] = p->coil; res[1] = p->jc; res[2] = p->gap; res[3] = p->jg;
    if (m->geometry(arg, res, m->giw, m->gw, 0)) return -1;
    memcpy(lu, p->fq, sizeof(double) * n * n);
    if (lu_factor(n, lu, piv)) return -3;
    for (j = 0; j < m->nu; ++j) {
        for (i = 0; i < n; ++i) p->sens[i + j * n] = -p->fa[i + j * n];
        lu_solve(n, lu, piv, p->sens + j * n);
    }
    return rc;
}

/* exported: the equilibrium alone (for equilibrium_posture) */
int artic_equilibrium(void *balance, void *geometry, long long int *biw, double *bw, long long int *giw,
                      double *gw, int n, int nu, int nc, int np, const double *q_init, const double *a,
                      const double *q1, const double *q0, const double *dyn, double tol, double tol_final,
                      int max_iter, double *q, double *f, double *fq, double *fa, double *sens, double *coil,
                      double *jc, double *gap, double *jg, double *lu, int *piv, int *n_eval) {
    artic_model m = {(artic_casadi_fn)balance, (artic_casadi_fn)geometry, biw, giw, bw, gw, n, nu, nc, np, q1, q0, dyn};
    artic_point p = {q, f, fq, fa, sens, coil, jc, gap, jg};
    *n_eval = 0;
    return equilibrium(&m, a, q_init, tol, tol_final, max_iter, &p, lu, piv, n_eval);
}

typedef struct {
    const double *target, *w, *a_prev, *q_lo, *q_hi, *q_scale;
    const double *w_effort, *w_smooth;  /* per muscle (nu) */
    double w_limit, w_contact;
} artic_cost;

/* cost, weighted residual res (nc) and joint-range violation viol (n) at (q, a) */
static double cost_terms(const artic_model *m, const artic_cost *c, const artic_point *p, const double *a,
                         double *res, double *viol) {
    int i;
    double cost = 0.0, reg = 0.0, lim = 0.0, con = 0.0;
    for (i = 0; i < m->nc; ++i) { res[i] = (p->coil[i] - c->target[i]) * c->w[i]; cost += res[i] * res[i]; }
    for (i = 0; i < m->n; ++i) {
        double q = p->q[i], qc = fmin(fmax(q, c->q_lo[i]), c->q_hi[i]);
        viol[i] = (q - qc) / c->q_scale[i];
        lim += viol[i] * viol[i];
    }
    for (i = 0; i < m->nu; ++i) { double d = a[i] - c->a_prev[i]; reg += c->w_effort[i] * a[i] * a[i] + c->w_smooth[i] * d * d; }
    for (i = 0; i < m->np; ++i) { double g = fmin(p->gap[i], 0.0); con += g * g; }
    return cost + reg + c->w_limit * lim + c->w_contact * con;
}

/* One frame of reduced Gauss-Newton (gauss_newton.gauss_newton_frame). Returns 0 on success (a, q, coil filled,
   *iters), 1: no equilibrium at the start, 2: line search failed, 3: not converged,
   4: posture outside the joint ranges, 5: box QP failed (the caller re-solves with the reference).
   w_effort, w_smooth: per-muscle weights (nu each; w_smooth zeros on a first frame).
   work: at least 2 * (n + n + n*n + n*nu + n*nu + nc + nc*n + np + np*n) + nc*nu + np*nu
   + 6*nu*nu + 10*nu + 3*nc + 2*n + n*n + n doubles, iwork: n + 2*nu ints. */
int artic_gn_frame(void *balance, void *geometry, long long int *biw, double *bw, long long int *giw, double *gw,
                   int n, int nu, int nc, int np, const double *q1, const double *q0, const double *dyn,
                   const double *target, const double *w, const double *a_prev, const double *q_lo,
                   const double *q_hi, const double *q_scale, const double *act_lo, const double *act_hi,
                   const double *w_effort, const double *w_smooth, double w_limit, double w_contact,
                   const double *q_start, const double *a_start, int max_iter, int budget, double step_tol,
                   double cost_rtol, double limit_tol, double contact_tol, double eq_tol,
                   double *a_out, double *q_out, double *coil_out, int *iters_out, int *n_eval,
                   double *work, int *iwork) {
    artic_model m = {(artic_casadi_fn)balance, (artic_casadi_fn)geometry, biw, giw, bw, gw, n, nu, nc, np, q1, q0, dyn};
    artic_cost c = {target, w, a_prev, q_lo, q_hi, q_scale, w_effort, w_smooth, w_limit, w_contact};
    artic_point pts[2], *cur, *trial, *tmp;
    double *wp = work;
    int k, i, j, r, iters = 0, converged = 0, rc;
    int *piv = iwork, *qp_iw = iwork + n;
    for (k = 0; k < 2; ++k) {
        pts[k].q = wp; wp += n; pts[k].f = wp; wp += n; pts[k].fq = wp; wp += n * n;
        pts[k].fa = wp; wp += n * nu; pts[k].sens = wp; wp += n * nu; pts[k].coil = wp; wp += nc;
        pts[k].jc = wp; wp += nc * n; pts[k].gap = wp; wp += np; pts[k].jg = wp; wp += np * n;
    }
    double *jac = wp; wp += nc * nu;
    double *gap_rows = wp; wp += np * nu;
    double *h = wp; wp += nu * nu;
    double *h2 = wp; wp += nu * nu;
    double *qp_w = wp; wp += nu * nu + 3 * nu + 1;
    double *g = wp; wp += nu;
    double *g2 = wp; wp += nu;
    double *lower = wp; wp += nu;
    double *upper = wp; wp += nu;
    double *step = wp; wp += nu;
    double *step2 = wp; wp += nu;
    double *a = wp; wp += nu;
    double *a_new = wp; wp += nu;
    double *res = wp; wp += nc;
    double *res_new = wp; wp += nc;
    double *viol = wp; wp += n;
    double *viol_new = wp; wp += n;
    double *qpred = wp; wp += n;
    double *lu = wp; wp += n * n + n;
    double cost, cost_new = 0.0;
    cur = &pts[0]; trial = &pts[1];
    *n_eval = 0;
    for (i = 0; i < nu; ++i) a[i] = a_start[i];
    rc = equilibrium(&m, a, q_start, eq_tol, 1e-8, 20, cur, lu, piv, n_eval);
    if (rc != 0) return 1;
    cost = cost_terms(&m, &c, cur, a, res, viol);
    for (iters = 1; iters <= max_iter; ++iters) {
        double slope, alpha, decrease, moved, smax;
        int any_inside = 0, have_gap_rows = 0;
        /* jac = diag(w) jc sens (nc x nu) */
        for (j = 0; j < nu; ++j)
            for (r = 0; r < nc; ++r) {
                double s = 0.0;
                for (i = 0; i < n; ++i) s += cur->jc[r + i * nc] * cur->sens[i + j * n];
                jac[r + j * nc] = w[r] * s;
            }
        for (j = 0; j < nu; ++j) {
            for (k = 0; k <= j; ++k) {
                double s = 0.0;
                for (r = 0; r < nc; ++r) s += jac[r + j * nc] * jac[r + k * nc];
                h[j + k * nu] = s; h[k + j * nu] = s;
            }
            h[j + j * nu] += w_effort[j] + w_smooth[j];
            {
                double s = 0.0;
                for (r = 0; r < nc; ++r) s += jac[r + j * nc] * res[r];
                g[j] = -s - w_effort[j] * a[j] - w_smooth[j] * (a[j] - a_prev[j]);
            }
        }
        for (i = 0; i < n; ++i) {  /* joint-range penalty rows where outside */
            if (viol[i] != 0.0) {
                double inv = 1.0 / q_scale[i];
                for (j = 0; j < nu; ++j) {
                    double rj = cur->sens[i + j * n] * inv;
                    for (k = 0; k < nu; ++k) h[j + k * nu] += w_limit * rj * cur->sens[i + k * n] * inv;
                    g[j] -= w_limit * rj * viol[i];
                }
            }
        }
        for (i = 0; i < np; ++i) if (cur->gap[i] < 0.0) { any_inside = 1; break; }
        if (any_inside || (w_contact != 0.0 && np > 0)) {
            for (j = 0; j < nu; ++j)
                for (r = 0; r < np; ++r) {
                    double s = 0.0;
                    for (i = 0; i < n; ++i) s += cur->jg[r + i * np] * cur->sens[i + j * n];
                    gap_rows[r + j * np] = s;
                }
            have_gap_rows = 1;
        }
        if (any_inside)
            for (r = 0; r < np; ++r)
                if (cur->gap[r] < 0.0)
                    for (j = 0; j < nu; ++j) {
                        double rj = gap_rows[r + j * np];
                        for (k = 0; k < nu; ++k) h[j + k * nu] += w_contact * rj * gap_rows[r + k * np];
                        g[j] -= w_contact * rj * cur->gap[r];
                    }
        for (j = 0; j < nu; ++j) { lower[j] = act_lo[j] - a[j]; upper[j] = act_hi[j] - a[j]; }
        if (artic_box_qp(nu, h, g, lower, upper, step, qp_w, qp_iw, 100 + 4 * nu)) return 5;
        slope = 0.0;
        for (j = 0; j < nu; ++j) slope += g[j] * step[j];
        slope *= -2.0;
        if (w_contact != 0.0 && np > 0 && have_gap_rows) {
            int any_entering = 0;
            memcpy(h2, h, sizeof(double) * nu * nu);
            memcpy(g2, g, sizeof(double) * nu);
            for (r = 0; r < np; ++r) {
                double pred = cur->gap[r];
                if (cur->gap[r] < 0.0) continue;
                for (j = 0; j < nu; ++j) pred += gap_rows[r + j * np] * step[j];
                if (pred < 0.0) {
                    any_entering = 1;
                    for (j = 0; j < nu; ++j) {
                        double rj = gap_rows[r + j * np];
                        for (k = 0; k < nu; ++k) h2[j + k * nu] += w_contact * rj * gap_rows[r + k * np];
                        g2[j] -= w_contact * rj * cur->gap[r];
                    }
                }
            }
            if (any_entering) {
                double slope2 = 0.0;
                if (artic_box_qp(nu, h2, g2, lower, upper, step2, qp_w, qp_iw, 100 + 4 * nu)) return 5;
                for (j = 0; j < nu; ++j) slope2 += g[j] * step2[j];
                slope2 *= -2.0;
                if (slope2 < 0.0) { memcpy(step, step2, sizeof(double) * nu); slope = slope2; }
            }
        }
        smax = 0.0;
        for (j = 0; j < nu; ++j) smax = fmax(smax, fabs(step[j]));
        if (smax < step_tol || slope > -1e-12 * (1.0 + cost)) { converged = 1; break; }
        alpha = 1.0;
        for (;;) {
            double shrink = 0.5;
            for (j = 0; j < nu; ++j) a_new[j] = fmin(fmax(a[j] + alpha * step[j], act_lo[j]), act_hi[j]);
            for (i = 0; i < n; ++i) {
                double s = cur->q[i];
                for (j = 0; j < nu; ++j) s += cur->sens[i + j * n] * (a_new[j] - a[j]);
                qpred[i] = s;
            }
            rc = equilibrium(&m, a_new, qpred, eq_tol, 1e-8, 20, trial, lu, piv, n_eval);
            if (rc == 0) {
                cost_new = cost_terms(&m, &c, trial, a_new, res_new, viol_new);
                if (cost_new <= cost + 1e-4 * alpha * slope) break;
                {
                    double curvature = cost_new - cost - alpha * slope;
                    if (curvature > 0.0) shrink = fmin(0.5, fmax(0.1, -0.5 * slope * alpha / curvature));
                }
            }
            alpha *= shrink;
            if (alpha < 1e-4) break;
        }
        if (alpha < 1e-4) {
            if (-slope <= 1e-7 * (1.0 + cost)) { converged = 1; break; }
            *iters_out = iters;
            return 2;
        }
        decrease = cost - cost_new;
        moved = 0.0;
        for (j = 0; j < nu; ++j) { moved = fmax(moved, fabs(a_new[j] - a[j])); a[j] = a_new[j]; }
        tmp = cur; cur = trial; trial = tmp;
        memcpy(res, res_new, sizeof(double) * nc);
        memcpy(viol, viol_new, sizeof(double) * n);
        cost = cost_new;
        if (alpha == 1.0 && (moved < step_tol || decrease <= 1e-12 * fmax(1.0, cost))) { converged = 1; break; }
        if (decrease <= cost_rtol * (1.0 + cost)) { converged = 1; break; }
        if (budget > 0 && iters >= budget) {
            double vmax = 0.0, gmin = INFINITY;
            for (i = 0; i < n; ++i) vmax = fmax(vmax, fabs(viol[i]));
            for (r = 0; r < np; ++r) gmin = fmin(gmin, cur->gap[r]);
            if (vmax <= limit_tol && (np == 0 || gmin >= -contact_tol)) { converged = 1; break; }
        }
    }
    *iters_out = iters > max_iter ? max_iter : iters;
    if (!converged) return 3;
    {
        double vmax = 0.0;
        for (i = 0; i < n; ++i) vmax = fmax(vmax, fabs(viol[i]));
        if (vmax > limit_tol) return 4;
    }
    for (i = 0; i < n; ++i) q_out[i] = fmin(fmax(cur->q[i], q_lo[i]), q_hi[i]);
    for (j = 0; j < nu; ++j) a_out[j] = a[j];
    for (r = 0; r < nc; ++r) coil_out[r] = cur->coil[r];
    return 0;
}
