/* Shared by hot_daqp.c (the step) and hot_ldp.c (DAQP's iteration on an implicit M).
 * mpc_casadi, positions layout; see hot_daqp.c. */
#ifndef MPC_HOT_DAQP_H
#define MPC_HOT_DAQP_H
#include <math.h>
#include <string.h>

#include <daqp/api.h>
#include <daqp/daqp.h>
#include <daqp/utils.h>

#include "mpc_qp.h"
#include "mpc_step_dims.h"

/* One memory slot: a DAQP workspace kept between calls, and what the step derives once. */
typedef struct {
  DAQPWorkspace work;
  DAQPProblem qp;
  casadi_real h[MPC_NNZ_H], f[MPC_NZ], a[MPC_NNZ_A], lb[MPC_NC], ub[MPC_NC];
  casadi_real hd[MPC_NZ * MPC_NZ]; /* dense H, what DAQP factorizes */
  casadi_real key[MPC_NSET];       /* the settings R^-1 was formed for */
  int row_start[MPC_NZ], row_end[MPC_NZ]; /* packed rows of R^-1: offset, last nonzero */
  casadi_real r_diag[MPC_NZ], r_super[MPC_NZ]; /* R itself: H is tridiagonal, R bidiagonal */
  int row_ptr[MPC_NC + 1], row_col[MPC_NNZ_A], row_el[MPC_NNZ_A]; /* A by rows */
  casadi_real hinv[MPC_NZ * MPC_NZ]; /* H^-1 = R^-1 R^-T: M_k M_j' = s_k s_j A_k H^-1 A_j' */
  int ready;
  int iterations, cold_starts, hot_flag; /* of the last call */
  casadi_int iw[MPC_SZ_IW + 1];
  casadi_real w[MPC_SZ_W + 1];
} Memory;

/* x <- R^-T x: forward substitution with the bidiagonal R' (O(n)). */
static inline void rinv_t(const Memory* m, c_float* x) {
  x[0] /= m->r_diag[0];
  for (int i = 1; i < MPC_NZ; i++) x[i] = (x[i] - m->r_super[i - 1] * x[i - 1]) / m->r_diag[i];
}

/* x <- R^-1 x: back substitution with the bidiagonal R (O(n)). */
static inline void rinv(const Memory* m, c_float* x) {
  x[MPC_NZ - 1] /= m->r_diag[MPC_NZ - 1];
  for (int i = MPC_NZ - 2; i >= 0; i--) x[i] = (x[i] - m->r_super[i] * x[i + 1]) / m->r_diag[i];
}

/* hot_ldp.c, in the order of a step: */
void mpc_ldp_prepare_rows(Memory* m); /* row scalings and d of the new QP data */
int mpc_ldp_activate(Memory* m);      /* the guessed working set (sense ACTIVE); < 0: singular */
int mpc_ldp_solve(Memory* m);         /* DAQP's iteration; its exit flag */
c_float mpc_ldp_finish(Memory* m);    /* x, lam of the QP, refined; the rows of W it misses by */
int mpc_ldp_add_missed(Memory* m);    /* rows x misses join the working set; how many */
#endif
