/* DAQP's iteration (v0.5.1) on an implicit M = A R^-1, and the refinement of its answer
 * (mpc_casadi, positions layout; the step itself is in hot_daqp.c). */
#include "hot_daqp.h"

/* A_k x, over the short row k of A. */
static c_float row_times(const Memory* m, int k, const c_float* x) {
  c_float sum = 0;
  for (int at = m->row_ptr[k]; at < m->row_ptr[k + 1]; at++)
    sum += m->a[m->row_el[at]] * x[m->row_col[at]];
  return sum;
}

/* DAQP's least-distance data without M, O(nnz(A)) (what normalize_M and update_d do
 * densely): the scaling s_k = 1 / ||A_k R^-1|| and d_k = s_k (b_k + A_k R^-1 v). */
void mpc_ldp_prepare_rows(Memory* m) {
  DAQPWorkspace* w = &m->work;
  c_float rv[MPC_NZ];
  memcpy(rv, w->v, sizeof(rv));
  rinv(m, rv);
  for (int k = 0; k < MPC_NC; k++) {
    c_float norm2 = 0, av = 0;
    for (int at = m->row_ptr[k]; at < m->row_ptr[k + 1]; at++) {
      const int j = m->row_col[at];
      const c_float a = m->a[m->row_el[at]];
      av += a * rv[j];
      for (int bt = m->row_ptr[k]; bt < m->row_ptr[k + 1]; bt++)
        norm2 += a * m->a[m->row_el[bt]] * m->hinv[j * MPC_NZ + m->row_col[bt]];
    }
    if (!(norm2 >= w->settings->zero_tol)) { /* an unused slot: ignored, as normalize_M does */
      w->sense[k] = IMMUTABLE;
      continue;
    }
    const c_float s = 1 / sqrt(norm2);
    w->scaling[k] = s;
    w->dupper[k] = (m->ub[k] + av) * s;
    w->dlower[k] = (m->lb[k] + av) * s;
  }
  w->reuse_ind = 0;
}

/* ---- M implicit ----
 * DAQP keeps the LDL' of M_W M_W' (packed L, D) for the working set W; its compute_CSP,
 * update_LDL_remove and compute_singular_direction use only those and are called as
 * they are. Its functions that read rows of M (update_LDL_add, compute_primal_and_fval,
 * add_infeasible, and those that call them: add_constraint, remove_constraint,
 * pivot_last, remove_blocking, activate_constraints) are redone here step for step,
 * with M_k = s_k A_k R^-1 kept implicit:
 *   M_k M_j' = s_k s_j A_k H^-1 A_j'   O(nnz(A_k) nnz(A_j)), H^-1 kept with R
 *   M_W' lam = R^-T A_W' (s lam)       O(nnz(A_W) + n)
 *   M_k u    = s_k A_k (R^-1 u)        O(nnz(A_k)), R^-1 u once per iteration
 * `work` is the name DAQP's macros expect. */

/* A_k H^-1 A_j'. */
static c_float row_dot(const Memory* m, int k, int j) {
  c_float sum = 0;
  for (int at = m->row_ptr[k]; at < m->row_ptr[k + 1]; at++) {
    const c_float a = m->a[m->row_el[at]];
    const c_float* hrow = m->hinv + m->row_col[at] * MPC_NZ;
    for (int bt = m->row_ptr[j]; bt < m->row_ptr[j + 1]; bt++)
      sum += a * m->a[m->row_el[bt]] * hrow[m->row_col[bt]];
  }
  return sum;
}

/* out = M_W' lam. */
static void mw_t(const Memory* m, const c_float* lam, c_float* out) {
  const DAQPWorkspace* work = &m->work;
  memset(out, 0, sizeof(c_float) * MPC_NZ);
  for (int i = 0; i < work->n_active; i++) {
    const int k = work->WS[i];
    const c_float c = work->scaling[k] * lam[i];
    for (int at = m->row_ptr[k]; at < m->row_ptr[k + 1]; at++)
      out[m->row_col[at]] += m->a[m->row_el[at]] * c;
  }
  rinv_t(m, out);
}

/* update_LDL_add: the new row of L and D for row `add` joining W. */
static void ldl_add(Memory* m, int add) {
  DAQPWorkspace* work = &m->work;
  work->sing_ind = EMPTY_IND;
  const int na = work->n_active, start = ARSUM(na);
  const c_float sk = work->scaling[add];
  work->D[na] = sk * sk * row_dot(m, add, add);
  if (na == 0) return;
  for (int i = 0; i < na; i++)
    work->L[start + i] = sk * work->scaling[work->WS[i]] * row_dot(m, add, work->WS[i]);
  for (int i = 0, disp = 0; i < na; i++, disp++) { /* l <- L \ l (L's diagonal is 1) */
    c_float sum = work->L[start + i];
    for (int j = 0; j < i; j++) sum -= work->L[disp++] * work->L[start + j];
    work->L[start + i] = sum;
  }
  c_float d = work->D[na];
  for (int i = 0; i < na; i++) { /* l <- D^-1 l, d -= l'Dl */
    const c_float t = work->L[start + i];
    work->L[start + i] /= work->D[i];
    d -= t * work->L[start + i];
  }
  work->D[na] = d;
  if (d < work->settings->zero_tol || na >= work->n) {
    work->sing_ind = na;
    work->D[na] = 0;
  }
}

static void ws_remove(Memory* m, int rm);
static void ws_add(Memory* m, int add, c_float lam);

/* pivot_last: a small pivot just before the last one swaps places with it. */
static void pivot(Memory* m) {
  DAQPWorkspace* work = &m->work;
  const int rm = work->n_active - 2;
  if (work->n_active > 1 && work->D[rm] < work->settings->pivot_tol &&
      work->D[rm] < work->D[work->n_active - 1]) {
    const int old = work->WS[rm];
    const c_float lam_old = work->lam[rm];
    ws_remove(m, rm);
    if (work->sing_ind != EMPTY_IND) return;
    ws_add(m, old, lam_old);
  }
}

/* add_constraint. */
static void ws_add(Memory* m, int add, c_float lam) {
  DAQPWorkspace* work = &m->work;
  SET_ACTIVE(add);
  ldl_add(m, add);
  work->WS[work->n_active] = add;
  work->lam[work->n_active] = lam;
  work->n_active++;
  pivot(m);
}

/* remove_constraint. */
static void ws_remove(Memory* m, int rm) {
  DAQPWorkspace* work = &m->work;
  SET_INACTIVE(work->WS[rm]);
  update_LDL_remove(work, rm);
  work->n_active--;
  for (int i = rm; i < work->n_active; i++) {
    work->WS[i] = work->WS[i + 1];
    work->lam[i] = work->lam[i + 1];
  }
  if (rm < work->reuse_ind) work->reuse_ind = rm;
  if (work->n_active > 0 && work->D[work->n_active - 1] < work->settings->zero_tol) {
    work->sing_ind = work->n_active - 1; /* the removal made it singular (numerics) */
    work->D[work->n_active - 1] = 0;
  } else {
    pivot(m);
  }
}

/* remove_blocking (of DAQP built without soft weights). */
static int remove_blocking_row(Memory* m) {
  DAQPWorkspace* work = &m->work;
  const c_float dual_tol = work->settings->dual_tol;
  int rm = EMPTY_IND;
  c_float alpha = DAQP_INF;
  for (int i = 0; i < work->n_active; i++) {
    if (IS_IMMUTABLE(work->WS[i])) continue;
    if (IS_LOWER(work->WS[i])) {
      if (work->lam_star[i] < dual_tol) continue; /* lam <= 0 for lower: dual feasible */
    } else if (work->lam_star[i] > -dual_tol) {
      continue; /* lam >= 0 for upper */
    }
    const c_float cand = work->sing_ind == EMPTY_IND
        ? -work->lam[i] / (work->lam_star[i] - work->lam[i])
        : -work->lam[i] / work->lam_star[i];
    if (cand < alpha) alpha = cand, rm = i;
  }
  if (rm == EMPTY_IND) return 0; /* dual feasible, or primal infeasible */
  for (int i = 0; i < work->n_active; i++)
    work->lam[i] += alpha * (work->sing_ind == EMPTY_IND ? work->lam_star[i] - work->lam[i]
                                                         : work->lam_star[i]);
  work->sing_ind = EMPTY_IND;
  ws_remove(m, rm);
  return 1;
}

/* activate_constraints: the hot start's guessed rows (sense ACTIVE) form W. */
int mpc_ldp_activate(Memory* m) {
  DAQPWorkspace* work = &m->work;
  for (int i = 0; i < MPC_NC; i++) {
    if (!IS_ACTIVE(i)) continue;
    ws_add(m, i, IS_LOWER(i) ? -1.0 : 1.0);
    if (work->sing_ind != EMPTY_IND) {
      for (; i < MPC_NC; i++) SET_INACTIVE(i);
      return EXIT_OVERDETERMINED_INITIAL;
    }
  }
  return 1;
}

/* compute_primal_and_fval: u = -M_W' lam*, fval = ||u||^2. */
static void primal(Memory* m) {
  DAQPWorkspace* work = &m->work;
  mw_t(m, work->lam_star, work->u);
  c_float fval = 0;
  for (int j = 0; j < MPC_NZ; j++) {
    work->u[j] = -work->u[j];
    fval += work->u[j] * work->u[j];
  }
  work->soft_slack = 0;
  work->fval = fval;
}

/* DAQP's add_infeasible on the sparse rows: the most violated row joins the working set. */
static int add_violated(Memory* m) {
  DAQPWorkspace* work = &m->work; /* the name DAQP's macros expect */
  c_float ru[MPC_NZ];
  memcpy(ru, work->u, sizeof(ru));
  rinv(m, ru);
  const c_float ep = -work->settings->primal_tol;
  c_float min_val = ep;
  int add = EMPTY_IND, upper = 0;
  for (int k = 0; k < MPC_NC; k++) {
    if (work->sense[k] & (ACTIVE | IMMUTABLE)) continue;
    const c_float mu = work->scaling[k] * row_times(m, k, ru);
    c_float cand = work->dupper[k] - mu;
    if (cand < min_val && cand < ep * work->scaling[k]) {
      add = k, upper = 1, min_val = cand;
    } else {
      cand = mu - work->dlower[k];
      if (cand < min_val && cand < ep * work->scaling[k]) add = k, upper = 0, min_val = cand;
    }
  }
  if (add == EMPTY_IND) return 0;
  if (upper) SET_UPPER(add); else SET_LOWER(add);
  c_float* swap = work->lam;
  work->lam = work->lam_star;
  work->lam_star = swap;
  ws_add(m, add, upper ? 1 : -1);
  return 1;
}

/* DAQP's daqp_ldp (v0.5.1) without its soft-constraint and branch-and-bound parts, on
 * the implicit M. */
int mpc_ldp_solve(Memory* m) {
  DAQPWorkspace* work = &m->work;
  int exitflag = EXIT_ITERLIMIT, iter, tried_repair = 0, cycle_counter = 0;
  c_float best_fval = -1;
  for (iter = 1; iter < work->settings->iter_limit; ++iter) {
    if (work->sing_ind == EMPTY_IND) {
      compute_CSP(work);
      if (remove_blocking_row(m)) continue;
      primal(m);
      if (!add_violated(m)) {
        exitflag = EXIT_OPTIMAL;
        break;
      }
      if (work->fval - best_fval >= work->settings->progress_tol) {
        best_fval = work->fval;
        cycle_counter = 0;
      } else if (cycle_counter++ > work->settings->cycle_tol) {
        if (tried_repair) {
          exitflag = EXIT_CYCLE;
          break;
        }
        tried_repair = 1; /* reorder and refactorize, as DAQP does */
        reset_daqp_workspace(work);
        mpc_ldp_activate(m);
        cycle_counter = 0;
        best_fval = -1;
      }
    } else {
      compute_singular_direction(work);
      if (!remove_blocking_row(m)) {
        exitflag = EXIT_INFEASIBLE;
        break;
      }
    }
  }
  work->iterations = iter;
  return exitflag;
}

/* KKT residuals of (x, lam) on the working set W, from the unscaled QP data:
 * g = R^-T (H x + f + A_W' lam) and r_i = s_k (b_k - A_k x) for k = W_i, both in DAQP's
 * least-distance units. Returns the largest of them; *primal, the largest |r_i|. */
static c_float residual(const Memory* m, c_float* g, c_float* r, c_float* primal) {
  const DAQPWorkspace* w = &m->work;
  const casadi_int* sp = mpc_qp_data_sparsity_out(0);
  const casadi_int *colind = sp + 2, *row = sp + 3 + MPC_NZ;
  memcpy(g, m->f, sizeof(c_float) * MPC_NZ);
  for (int j = 0; j < MPC_NZ; j++)
    for (casadi_int el = colind[j]; el < colind[j + 1]; el++) g[row[el]] += m->h[el] * w->x[j];
  c_float worst = 0;
  for (int i = 0; i < w->n_active; i++) {
    const int k = w->WS[i];
    c_float ax = 0;
    for (int at = m->row_ptr[k]; at < m->row_ptr[k + 1]; at++) {
      const c_float a = m->a[m->row_el[at]];
      g[m->row_col[at]] += a * w->lam_star[i];
      ax += a * w->x[m->row_col[at]];
    }
    r[i] = w->scaling[k] * ((w->sense[k] & LOWER ? m->lb[k] : m->ub[k]) - ax);
    if (!(fabs(r[i]) <= worst)) worst = fabs(r[i]); /* NaN propagates as the worst */
  }
  *primal = worst;
  rinv_t(m, g);
  for (int j = 0; j < MPC_NZ; j++)
    if (!(fabs(g[j]) <= worst)) worst = fabs(g[j]);
  return worst;
}

/* Iterative refinement of DAQP's answer on the KKT system of its working set W.
 * With s_p = 1e9 the slack columns of M are ~1e-5 of the others, and DAQP's answer can
 * be ~1e-6 off u(k) when a slack is active: the least-distance form is ill-conditioned
 * where the QP is only badly scaled. A Newton step on the QP's own residuals, solved
 * with DAQP's factors (R and the LDL' of M_W M_W'), recovers the digits:
 *   S dmu = -M_W g - r,  dx = -R^-1 (g + M_W' dmu),  dlam_k = s_k dmu_k.
 * A step that raises the residual tenfold is undone (smaller rises, up to 2x seen, are the
 * rounding floor of the ~1e9 multipliers, not divergence). */
static c_float refine(Memory* m) {
  DAQPWorkspace* w = &m->work;
  const int na = w->n_active;
  c_float g[MPC_NZ], r[MPC_NC + 1], mu[MPC_NC + 1];
  c_float kept_x[MPC_NZ], kept_lam[MPC_NC + 1], lowest = INFINITY, primal, kept_primal = 0;
  for (int step = 0;; step++) {
    const c_float now = residual(m, g, r, &primal);
    if (!(now < 10 * lowest)) { /* diverging (or not finite): back to the last step */
      memcpy(w->x, kept_x, sizeof(kept_x));
      memcpy(w->lam_star, kept_lam, sizeof(c_float) * na);
      return kept_primal;
    }
    if (now < lowest) lowest = now; /* near the rounding floor the residual jitters */
    memcpy(kept_x, w->x, sizeof(kept_x));
    memcpy(kept_lam, w->lam_star, sizeof(c_float) * na);
    kept_primal = primal;
    if (step == MPC_REFINE_STEPS || now == 0) return primal;
    c_float rg[MPC_NZ]; /* M_k g = s_k A_k (R^-1 g) */
    memcpy(rg, g, sizeof(rg));
    rinv(m, rg);
    for (int i = 0; i < na; i++) { /* forward: L y = -M_W g - r, then y / D */
      const int k = w->WS[i];
      c_float sum = -r[i] - w->scaling[k] * row_times(m, k, rg);
      const c_float* li = w->L + ARSUM(i);
      for (int j = 0; j < i; j++) sum -= li[j] * mu[j];
      mu[i] = sum;
    }
    for (int i = 0; i < na; i++) mu[i] /= w->D[i];
    for (int i = na - 1; i >= 0; i--) /* backward: L' mu = y */
      for (int j = i + 1; j < na; j++) mu[i] -= w->L[ARSUM(j) + i] * mu[j];
    c_float mtmu[MPC_NZ];
    mw_t(m, mu, mtmu);
    for (int j = 0; j < MPC_NZ; j++) g[j] += mtmu[j];
    for (int i = 0; i < na; i++) w->lam_star[i] += w->scaling[w->WS[i]] * mu[i];
    rinv(m, g);
    for (int j = 0; j < MPC_NZ; j++) w->x[j] -= g[j];
  }
}

c_float mpc_ldp_finish(Memory* m) {
  DAQPWorkspace* w = &m->work;
  for (int i = 0; i < MPC_NZ; i++) w->x[i] = w->u[i] - w->v[i]; /* ldp2qp_solution, O(n) */
  rinv(m, w->x);
  for (int i = 0; i < w->n_active; i++) w->lam_star[i] *= w->scaling[w->WS[i]];
  return refine(m);
}

/* Rows the refined x misses by more than MPC_RECHECK_TOL (in DAQP's unit-row units) are
 * marked active, to join the working set. */
int mpc_ldp_add_missed(Memory* m) {
  DAQPWorkspace* work = &m->work;
  int added = 0;
  for (int k = 0; k < MPC_NC; k++) {
    if (work->sense[k] & (ACTIVE | IMMUTABLE)) continue;
    const c_float ax = row_times(m, k, work->x);
    if ((ax - m->ub[k]) * work->scaling[k] > MPC_RECHECK_TOL) {
      work->sense[k] = ACTIVE;
      added++;
    } else if ((m->lb[k] - ax) * work->scaling[k] > MPC_RECHECK_TOL) {
      work->sense[k] = ACTIVE | LOWER;
      added++;
    }
  }
  return added;
}
