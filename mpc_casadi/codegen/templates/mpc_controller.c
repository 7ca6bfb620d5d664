/* The whole controller step in C (mpc_casadi): the C form of the Python
 * mpc_casadi.control.controller.Controller.step, line for line, for the hot-started DAQP
 * with linear velocity constraints, and of Controller.brake (mpc_controller_brake).
 * Each function names the Python one it mirrors; the arithmetic is done in the same
 * order, so the two agree to rounding (tests/test_c_step.py and test_c_step_ports.py
 * hold them to 1e-9).
 *
 *   turning on the spot (control/turning.py), predicted headings (base/model.py),
 *   half-planes (control/constraints.py: tangents or socially-compliant ones
 *   (perception/social.py), obstacles predicted or held, maximally-violated wall lines,
 *   margins that yield), the QP (mpc_step, hot_daqp.c), validation, recovery
 *   (control/recovery.py: escape motions, lines moved within reach, clearance),
 *   fallback, braking, the exact command limiter and the wheel speeds.
 */
#include <math.h>
#include <stdint.h>
#include <string.h>

#ifndef M_PI /* math.h leaves it out under -std=c11 (anchor_points.c does the same) */
#define M_PI 3.14159265358979323846
#endif

#include "mpc_controller.h"
#include "mpc_controller_layout.h"
#include "mpc_controller_offsets.h"
#include "mpc_shared.h" /* the numbers shared with the Python, written from it */
#include "mpc_step.h"

#define N MPC_CTRL_N
#define M MPC_CTRL_M
#define NC (MPC_MAX_OBSTACLES + MPC_MAX_WALLS)

/* the limiter's: wheels 4, reverse 1, acceleration 4, jerk 4, towards people */
#define MAX_ROWS (13 + MAX_APPROACH)

typedef struct { /* a solver's answer (StepResult) */
  double u[N][2], xi[N + 1][2], slack[M + 1];
  int success;
} result_t;

typedef struct { /* the half-planes of the slots (HalfPlanes) */
  double h[M + 1][N + 1][2], l[M + 1][N + 1], dl[M + 1][N + 1];
  long long source[M + 1];
  int relaxed[M + 1];
} planes_t;

static double clip(double x, double lo, double hi) { return x < lo ? lo : (x > hi ? hi : x); }
static double sign_of(double x) { return copysign(1.0, x); }

/* base/model.py: wheel_matrix_entries, point_to_unicycle, point_to_wheels */
static void wheel_matrix(double theta, const mpc_settings* s, double a[2][2]) {
  const double c = cos(theta), sn = sin(theta), k = s->wheel_distance / s->epsilon;
  const double scale = 2 * s->wheel_radius;
  a[0][0] = (2 * c - k * sn) / scale;
  a[0][1] = (2 * sn + k * c) / scale;
  a[1][0] = (2 * c + k * sn) / scale;
  a[1][1] = (2 * sn - k * c) / scale;
}

static double omega_of(const double* u, double theta, double epsilon) {
  const double c = cos(theta), sn = sin(theta);
  return (c * u[1] - sn * u[0]) / epsilon;
}

static void point_to_wheels(const double* u, double theta, const mpc_settings* s, double* w) {
  const double c = cos(theta), sn = sin(theta);
  const double v = c * u[0] + sn * u[1], omega = (c * u[1] - sn * u[0]) / s->epsilon;
  w[0] = (v + 0.5 * s->wheel_distance * omega) / s->wheel_radius;
  w[1] = (v - 0.5 * s->wheel_distance * omega) / s->wheel_radius;
}

/* base/model.py: predict_headings */
static void predict_headings(double theta0, const double u[N][2], const mpc_settings* s,
                             double* theta) {
  double th = theta0;
  for (int i = 0; i < N; i++) {
    theta[i] = th;
    th = th + s->tau * omega_of(u[i], th, s->epsilon);
  }
}

/* recovery.py: path_of, stop_inputs, brake_inputs */
static void path_of(const double* xi0, const double u[N][2], double tau, double xi[N + 1][2]) {
  double cs[2] = {0, 0};
  xi[0][0] = xi0[0];
  xi[0][1] = xi0[1];
  for (int i = 0; i < N; i++)
    for (int d = 0; d < 2; d++) {
      cs[d] = i ? cs[d] + u[i][d] : u[i][d];
      xi[i + 1][d] = xi0[d] + tau * cs[d];
    }
}

static void stop_inputs(const double* u_last, double du, double out[N][2]) {
  double u[2] = {u_last[0], u_last[1]};
  for (int i = 0; i < N; i++) {
    const double speed = hypot(u[0], u[1]);
    const double k = speed > 0 ? fmax(speed - du, 0.0) / speed : 0.0;
    for (int d = 0; d < 2; d++) out[i][d] = u[d] = u[d] * k;
  }
}

static void brake_inputs(const double* u_last, double du, double out[N][2]) {
  double u[2] = {u_last[0], u_last[1]};
  for (int i = 0; i < N; i++)
    for (int d = 0; d < 2; d++) out[i][d] = u[d] = u[d] - clip(u[d], -du, du);
}


/* recovery.py: speed_rows_hold (v_forward, v_backward both given or both NULL) */
static int speed_rows_hold(const double u[N][2], const double* theta, const mpc_settings* s,
                           double wheel_tol, double reverse_tol, const double* v_forward,
                           const double* v_backward) {
  for (int i = 0; i < N; i++) {
    double a[2][2];
    wheel_matrix(theta[i], s, a);
    for (int r = 0; r < 2; r++) {
      const double w = a[r][0] * u[i][0] + a[r][1] * u[i][1];
      if (!(w <= s->omega_max + wheel_tol) || !(w >= s->omega_min - wheel_tol)) return 0;
    }
    const double forward = cos(theta[i]) * u[i][0] + sin(theta[i]) * u[i][1];
    const double back = v_backward ? fmin(s->v_reverse, v_backward[i]) : s->v_reverse;
    if (!(forward >= -back - reverse_tol)) return 0;
    if (v_forward && !(forward <= v_forward[i] + reverse_tol)) return 0;
  }
  return 1;
}

/* base/geometry.py: point_segment_distance, segment_segment_distance, unit_or */
static double point_segment(const double* p, const double* a, const double* b) {
  const double px = p[0] - a[0], py = p[1] - a[1], bx = b[0] - a[0], by = b[1] - a[1];
  const double den = bx * bx + by * by;
  const double t = clip((px * bx + py * by) / (den > TINY ? den : TINY), 0.0, 1.0);
  return hypot(px - t * bx, py - t * by);
}

static double side(const double* o, const double* d, const double* q) {
  return d[0] * (q[1] - o[1]) - d[1] * (q[0] - o[0]);
}

static double segment_segment(const double* a0, const double* a1, const double* b0,
                              const double* b1) {
  const double da[2] = {a1[0] - a0[0], a1[1] - a0[1]}, db[2] = {b1[0] - b0[0], b1[1] - b0[1]};
  if (side(a0, da, b0) * side(a0, da, b1) < 0 && side(b0, db, a0) * side(b0, db, a1) < 0)
    return 0.0;
  return fmin(fmin(point_segment(a0, b0, b1), point_segment(a1, b0, b1)),
              fmin(point_segment(b0, a0, a1), point_segment(b1, a0, a1)));
}

static void unit_or(double x, double y, const double* fallback, double* out) {
  const double n = sqrt(x * x + y * y);
  if (n > 1e-9) { out[0] = x / n; out[1] = y / n; }
  else { out[0] = fallback[0]; out[1] = fallback[1]; }
}

/* base/geometry.py: wall_lines, one segment */
static double wall_line(const double* a, const double* b, const double* pos, double* h) {
  const double ab[2] = {b[0] - a[0], b[1] - a[1]}, x_axis[2] = {1.0, 0.0};
  const int outside = ((pos[0] - a[0]) * ab[0] + (pos[1] - a[1]) * ab[1] <= 0)
      || ((pos[0] - b[0]) * -ab[0] + (pos[1] - b[1]) * -ab[1] <= 0);
  const double normal[2] = {a[1] - b[1], b[0] - a[0]};
  double unit_normal[2];
  unit_or(normal[0], normal[1], x_axis, unit_normal);
  if (outside) {
    const double da = sqrt((pos[0] - a[0]) * (pos[0] - a[0]) + (pos[1] - a[1]) * (pos[1] - a[1]));
    const double db = sqrt((pos[0] - b[0]) * (pos[0] - b[0]) + (pos[1] - b[1]) * (pos[1] - b[1]));
    const double* closest = da <= db ? a : b;
    unit_or(closest[0] - pos[0], closest[1] - pos[1], unit_normal, h);
    return h[0] * closest[0] + h[1] * closest[1];
  }
  const double nn = sqrt(normal[0] * normal[0] + normal[1] * normal[1]);
  double l = (b[0] * a[1] - a[0] * b[1]) / (nn > 1e-300 ? nn : 1e-300);
  h[0] = unit_normal[0];
  h[1] = unit_normal[1];
  if (h[0] * pos[0] + h[1] * pos[1] > l) { h[0] = -h[0]; h[1] = -h[1]; l = -l; }
  return l;
}

/* constraints.py: yielded_margin */
static double yielded_margin(double gap, double margin) {
  const double clearance = fmin(YIELD_CLEARANCE, margin / 2);
  const double den = margin - clearance;
  const double ramp = clip((gap - clearance) / (den > 1e-12 ? den : 1e-12), 0.0, 1.0);
  return (gap < 0 || gap >= margin) ? margin : margin * ramp;
}

static void fill(double* v, int n, double x) {
  for (int i = 0; i < n; i++) v[i] = x;
}

static int finite_row(const double* v, int n) {
  for (int i = 0; i < n; i++)
    if (!isfinite(v[i])) return 0;
  return 1;
}

/* constraints.py: assemble's empty slots (h = 0, l = 1, dl = 0) */
static void inactive(planes_t* out) {
  for (int k = 0; k < M; k++) {
    out->source[k] = INT64_MIN;
    out->relaxed[k] = 0;
    for (int i = 0; i <= N; i++) {
      out->h[k][i][0] = out->h[k][i][1] = 0;
      out->l[k][i] = 1;
      out->dl[k][i] = 0;
    }
  }
}

/* constraints.py: assemble's ahead: how far each stage predicts the obstacles [s per
 * stage]; 0 holds them where measured */
static double obstacle_step(const mpc_settings* s) { return s->predict_obstacles ? s->tau : 0.0; }

/* social.py: contact_direction, the unit vector from the centre c to P1 (Algorithm 1,
 * line 1), with _first_hit: where P's velocity relative to the pedestrian's meets the
 * virtual box of the radius given, else the box's point nearest P */
static void contact_direction(const double* robot, const double* rv, const double* c,
                              const double* v, double radius, double* u) {
  const double rel[2] = {rv[0] - v[0], rv[1] - v[1]};
  const double speed = sqrt(rel[0] * rel[0] + rel[1] * rel[1]);
  const double den = speed > TINY ? speed : TINY;
  const double d[2] = {rel[0] / den, rel[1] / den};
  const double oc[2] = {robot[0] - c[0], robot[1] - c[1]};
  const double b = d[0] * oc[0] + d[1] * oc[1];
  const double cc = (oc[0] * oc[0] + oc[1] * oc[1]) - radius * radius;
  const double disc = b * b - cc;
  const double t = -b - sqrt(disc > 0.0 ? disc : 0.0);
  const int hit = disc >= 0 && cc > 0 && t >= 0 && speed > NO_RELATIVE_SPEED;
  double away[2] = {oc[0], oc[1]};
  if (hit) { away[0] = (robot[0] + t * d[0]) - c[0]; away[1] = (robot[1] + t * d[1]) - c[1]; }
  const double norm = sqrt(away[0] * away[0] + away[1] * away[1]);
  if (norm > DIRECTION_TOL) {
    const double n = norm > TINY ? norm : TINY;
    u[0] = away[0] / n;
    u[1] = away[1] / n;
  } else { u[0] = 1.0; u[1] = 0.0; }
}

/* social.py: sigma (Eq. 3.87) */
static double sigma(double d, double l_r) { return 0.5 * (d + 0.5 * l_r) / sqrt(log(10.0)); }

/* social.py: boundary_radius with _axes and PersonalSpace.sigmas (Eq. 3.85, 3.88) */
static double boundary_radius(const mpc_settings* s, double alpha, double speed) {
  const double ca = cos(alpha), sa = sin(alpha);
  const double sx = sigma(ca >= 0.0 ? s->social_d_right : s->social_d_left, s->social_l_r);
  const double sy = sa >= 0.0 ? sigma(s->social_d_h0 + s->social_d_h_per_speed * speed, s->social_l_r)
                              : sigma(s->social_d_r, s->social_l_r);
  const double k = ca * ca / (2 * (sx * sx)) + sa * sa / (2 * (sy * sy));
  return sqrt(-log(BOUNDARY_VALUE) / k);
}

/* social.py: social_half_planes with delta_l_sl and _theta_po, one stage: the tangent to
 * the virtual box (radius contact) at P1 (Eq. 3.89), its margin Delta l_sl (Algorithm 1) */
static void social_plane(const mpc_settings* s, const double* robot, const double* rv,
                         const double* c, const double* v, double ped_radius, double contact,
                         double* h, double* l, double* dl) {
  double u[2];
  contact_direction(robot, rv, c, v, contact, u);
  const double towards[2] = {robot[0] - c[0], robot[1] - c[1]};
  const double speed = sqrt(v[0] * v[0] + v[1] * v[1]);
  const double* facing = speed < STILL_SPEED ? towards : v; /* a still person faces P */
  const double theta_po = atan2(facing[1], facing[0]) - 0.5 * M_PI;
  const double rho = boundary_radius(s, atan2(u[1], u[0]) - theta_po, speed);
  *dl = rho - ped_radius > 0.0 ? rho - ped_radius : 0.0;
  h[0] = -u[0];
  h[1] = -u[1];
  *l = -(u[0] * c[0] + u[1] * c[1] + contact);
}

/* constraints.py: assemble; the candidates' clearances first, the slots' planes after */
static void assemble(const mpc_settings* s, const double pred[N + 1][2], const mpc_inputs* in,
                     int n_obs, int n_walls, const double ref[N + 1][2], int yield,
                     planes_t* out) {
  double key[NC];
  int src[NC], count = 0;
  const double* pos = pred[0];
  const double ahead = obstacle_step(s);
  for (int j = 0; j < n_obs; j++) {
    const double* o = in->obstacles[j];
    if (!finite_row(o, 5) || o[4] < 0) continue;
    const double contact = s->robot_radius + o[4] + s->epsilon;
    double best = INFINITY;
    for (int i = 0; i <= N; i++) {
      const double t = i * ahead, dx = pred[i][0] - (o[0] + t * o[2]);
      const double dy = pred[i][1] - (o[1] + t * o[3]);
      best = fmin(best, sqrt(dx * dx + dy * dy));
    }
    key[count] = best - contact;
    src[count++] = j;
  }
  for (int j = 0; j < n_walls; j++) {
    key[count] = point_segment(pos, in->walls[j], in->walls[j] + 2) - (s->robot_radius
                                                                       + s->epsilon);
    src[count++] = -1 - j;
  }
  for (int k = 1; k < count; k++) { /* stable, as Python's sort */
    const double kk = key[k];
    const int ks = src[k];
    int j = k;
    for (; j > 0 && key[j - 1] > kk; j--) { key[j] = key[j - 1]; src[j] = src[j - 1]; }
    key[j] = kk;
    src[j] = ks;
  }
  inactive(out);
  double legs[N + 2][2]; /* P, then the reference window */
  memcpy(legs[0], pos, sizeof(legs[0]));
  memcpy(legs[1], ref, sizeof(double) * 2 * (N + 1));
  double vel[N + 1][2]; /* constraints.py: _plan_velocity, for social half-planes */
  for (int i = 0; i < N; i++)
    for (int d = 0; d < 2; d++) vel[i][d] = (pred[i + 1][d] - pred[i][d]) / s->tau;
  memcpy(vel[N], vel[N - 1], sizeof(vel[N]));
  for (int k = 0; k < M && k < count; k++) {
    double dl[N + 1];
    fill(dl, N + 1, s->safety_distance);
    out->source[k] = src[k];
    if (src[k] >= 0) {
      const double* o = in->obstacles[src[k]];
      const double contact = s->robot_radius + o[4] + s->epsilon, x_axis[2] = {1.0, 0.0};
      for (int i = 0; i <= N; i++) {
        const double t = i * ahead, c[2] = {o[0] + t * o[2], o[1] + t * o[3]};
        if (s->social) {
          social_plane(s, pred[i], vel[i], c, o + 2, o[4], contact, out->h[k][i],
                       &out->l[k][i], &dl[i]);
          continue;
        }
        double m[2];
        unit_or(pred[i][0] - c[0], pred[i][1] - c[1], x_axis, m);
        const double ct = cos(s->pass_tilt), st = sin(s->pass_tilt);
        const double n[2] = {ct * m[0] - st * m[1], st * m[0] + ct * m[1]};
        out->h[k][i][0] = -n[0];
        out->h[k][i][1] = -n[1];
        out->l[k][i] = -(n[0] * c[0] + n[1] * c[1] + contact);
      }
      if (yield && hypot(o[2], o[3]) < YIELD_SPEED) {
        double gap = INFINITY, least = INFINITY, floor[N + 1];
        for (int i = 0; i <= N; i++) gap = fmin(gap, point_segment(o, legs[i], legs[i + 1]));
        /* a floor under a person's margin (constraints.py: person_clearance), unless the
           goal the window holds lies within it */
        for (int i = 0; i <= N; i++) least = fmin(least, floor[i] = fmin(s->person_clearance, dl[i]));
        const int held = ref[N][0] == ref[N - 1][0] && ref[N][1] == ref[N - 1][1];
        const int floored = !held || hypot(ref[N][0] - o[0], ref[N][1] - o[1]) - contact >= least;
        for (int i = 0; i <= N; i++) {
          const double yielded = yielded_margin(gap - contact, dl[i]);
          dl[i] = floored ? fmax(yielded, floor[i]) : yielded;
        }
      }
    } else {
      const double* w = in->walls[-1 - src[k]];
      const double contact = s->robot_radius + s->epsilon;
      double h[2];
      const double l = wall_line(w, w + 2, pos, h);
      for (int i = 0; i <= N; i++) {
        out->h[k][i][0] = h[0];
        out->h[k][i][1] = h[1];
        out->l[k][i] = l - contact;
      }
      if (yield) {
        double gap = INFINITY;
        for (int i = 0; i <= N; i++)
          gap = fmin(gap, segment_segment(legs[i], legs[i + 1], w, w + 2));
        for (int i = 0; i <= N; i++) dl[i] = yielded_margin(gap - contact, dl[i]);
      }
    }
    memcpy(out->dl[k], dl, sizeof(dl));
  }
}

/* constraints.py: within_reach; 1 when a line was moved */
static int within_reach(planes_t* p, const double path[N + 1][2]) {
  int any = 0;
  for (int k = 0; k < M; k++)
    for (int i = 1; i <= N; i++) {
      const double reach = p->h[k][i][0] * path[i][0] + p->h[k][i][1] * path[i][1] + REACH_TOL;
      if (reach > p->l[k][i]) { p->l[k][i] = reach; p->relaxed[k] = 1; any = 1; }
    }
  return any;
}

/* recovery.py: clearance */
static double clearance(const double path[N + 1][2], const mpc_inputs* in, int n_obs,
                        int n_walls, const mpc_settings* s) {
  double worst = INFINITY, d_min = INFINITY;
  int any = 0;
  for (int j = 0; j < n_obs; j++) {
    const double* o = in->obstacles[j];
    if (!finite_row(o, 5)) continue;
    any = 1;
    for (int i = 0; i <= N; i++) {
      const double t = s->tau * i, dx = path[i][0] - (o[0] + t * o[2]);
      const double dy = path[i][1] - (o[1] + t * o[3]);
      d_min = fmin(d_min, sqrt(dx * dx + dy * dy) - o[4]);
    }
  }
  if (any) worst = d_min - s->robot_radius - s->epsilon;
  for (int j = 0; j < n_walls; j++) {
    double d = INFINITY;
    for (int i = 0; i <= N; i++) d = fmin(d, point_segment(path[i], in->walls[j], in->walls[j] + 2));
    worst = fmin(worst, d - s->robot_radius - s->epsilon);
  }
  return worst;
}

/* recovery.py: escape_candidates, one of them: turn and speed shares */
static void escape_candidate(const double* u_last, double theta0, double turn, double share,
                             const mpc_settings* s, double u[N][2], double heads[N]) {
  const double w_top = 2 * s->wheel_radius * s->omega_max / s->wheel_distance;
  const double c = cos(theta0), sn = sin(theta0);
  double body[2] = {c * u_last[0] + sn * u_last[1], c * u_last[1] - sn * u_last[0]};
  const double step = RAMP_SHARE * s->du_max;
  const double omega = turn * w_top;
  const double v_top = s->wheel_radius * s->omega_max - 0.5 * s->wheel_distance * fabs(omega);
  const double target[2] = {share * (share > 0 ? v_top : s->v_reverse), s->epsilon * omega};
  double th = theta0;
  for (int i = 0; i < N; i++) {
    const double gap[2] = {target[0] - body[0], target[1] - body[1]};
    const double norm = hypot(gap[0], gap[1]);
    if (norm <= step) { body[0] = target[0]; body[1] = target[1]; }
    else { body[0] = body[0] + gap[0] * (step / norm); body[1] = body[1] + gap[1] * (step / norm); }
    heads[i] = th;
    u[i][0] = cos(th) * body[0] - sin(th) * body[1];
    u[i][1] = sin(th) * body[0] + cos(th) * body[1];
    th = th + s->tau * body[1] / s->epsilon;
  }
}

/* recovery.py: ramps_hold (u_last2 NULL: no jerk limit) */
static int ramps_hold(const double u[N][2], const double* u_last, const double* u_last2,
                      const mpc_settings* s) {
  double prev[2] = {u_last[0], u_last[1]};
  double last_du[2] = {u_last2 ? u_last[0] - u_last2[0] : 0.0, u_last2 ? u_last[1] - u_last2[1] : 0.0};
  for (int i = 0; i < N; i++) {
    const double du[2] = {u[i][0] - prev[0], u[i][1] - prev[1]};
    if (hypot(du[0], du[1]) > s->du_max + 1e-9) return 0;
    if (u_last2 && hypot(du[0] - last_du[0], du[1] - last_du[1]) > s->ddu_max + 1e-9) return 0;
    prev[0] = u[i][0]; prev[1] = u[i][1];
    last_du[0] = du[0]; last_du[1] = du[1];
  }
  return 1;
}

/* recovery.py: closes_in */
static int closes_in(const double path[N + 1][2], const double heads[N], const double u[N][2],
                     const mpc_inputs* in, int n_obs, const mpc_settings* s) {
  for (int i = 0; i < CLOSING_STEPS && i < N; i++) {
    const double e[2] = {cos(heads[i]), sin(heads[i])};
    const double ax = path[i][0] - s->epsilon * e[0], ay = path[i][1] - s->epsilon * e[1];
    const double along = e[0] * u[i][0] + e[1] * u[i][1];
    const double vel[2] = {e[0] * along, e[1] * along};
    double towards_max = -INFINITY, nearest = INFINITY, away = 0;
    int any = 0;
    for (int j = 0; j < n_obs; j++) {
      const double* o = in->obstacles[j];
      if (!finite_row(o, 5)) continue;
      const double lx = o[0] + s->tau * i * o[2] - ax, ly = o[1] + s->tau * i * o[3] - ay;
      const double dist = hypot(lx, ly), gap = dist - o[4] - s->robot_radius;
      if (!(gap < NEAR && dist > NO_DIRECTION)) continue;
      const double towards = (lx * vel[0] + ly * vel[1]) / dist;
      towards_max = any ? fmax(towards_max, towards) : towards;
      if (!any || gap < nearest) { nearest = gap; away = -towards; }
      any = 1;
    }
    if (any && towards_max > fmax(CREEP_SPEED, away)) return 1;
  }
  return 0;
}

/* recovery.py: escape_inputs */
static void escape_inputs(const mpc_inputs* in, int n_obs, int n_walls, const double* u_last,
                          const double* u_last2, const double* theta, const mpc_settings* s,
                          double best[N][2]) {
  double u[N][2], heads[N], path[N + 1][2];
  stop_inputs(u_last, s->du_max, best);
  path_of(in->xi0, best, s->tau, path);
  double best_score = clearance(path, in, n_obs, n_walls, s) + PREFER_BRAKING;
  if (!isfinite(best_score)) return;
  for (int t = 0; t < N_TURN_SHARES; t++)
    for (int k = 0; k < N_SPEED_SHARES; k++) {
      escape_candidate(u_last, theta[0], TURN_SHARES[t], SPEED_SHARES[k], s, u, heads);
      if (!speed_rows_hold(u, heads, s, 1e-9, 1e-9, NULL, NULL)
          || !ramps_hold(u, u_last, s->jerk_limit ? u_last2 : NULL, s))
        continue;
      path_of(in->xi0, u, s->tau, path);
      if (closes_in(path, heads, u, in, n_obs, s)) continue;
      const double score = clearance(path, in, n_obs, n_walls, s);
      if (score > best_score + SCORE_TIE) { memcpy(best, u, sizeof(u)); best_score = score; }
    }
}

/* proximity.py: ProximitySpeed.speed, with v_top the axle's top speed on the wheels */
static double proximity_speed(const mpc_settings* s, double gap) {
  const double v_top = s->wheel_radius * s->omega_max;
  const double share = clip(gap / s->proximity_zone, 0.0, 1.0);
  return s->proximity_min_speed + (v_top - s->proximity_min_speed) * share;
}

static int is_person(const double* o) { return finite_row(o, 5) && o[4] >= 0; }

/* proximity.py: axle_positions, stage_limits, braking_floor
 * (controller.py: Controller._speed_limits): bounds on the axle's speed ahead and back */
static void speed_limits(const mpc_settings* s, const double xi[N + 1][2], const double* theta,
                         const mpc_inputs* in, int n_obs, const double* u_last,
                         const double* u_last2, double* ahead, double* back) {
  fill(ahead, N, NO_SPEED_LIMIT);
  fill(back, N, NO_SPEED_LIMIT);
  if (!s->proximity) return;
  double axle[N + 1][2];
  for (int i = 0; i <= N; i++) {
    const double th = theta[i < N ? i : N - 1];
    axle[i][0] = xi[i][0] - s->epsilon * cos(th);
    axle[i][1] = xi[i][1] - s->epsilon * sin(th);
  }
  for (int j = 0; j < n_obs; j++) {
    const double* o = in->obstacles[j];
    if (!is_person(o)) continue;
    double dist[N + 1], lx[N + 1], ly[N + 1];
    for (int i = 0; i <= N; i++) {
      const double t = obstacle_step(s) * i;
      lx[i] = o[0] + t * o[2] - axle[i][0];
      ly[i] = o[1] + t * o[3] - axle[i][1];
      dist[i] = sqrt(lx[i] * lx[i] + ly[i] * ly[i]);
    }
    for (int i = 0; i < N; i++) {
      const double v = proximity_speed(s, fmin(dist[i], dist[i + 1]) - o[4] - s->robot_radius);
      const double c = (lx[i] * cos(theta[i]) + ly[i] * sin(theta[i])) / (dist[i] > 0 ? dist[i] : 1.0);
      if (c > MIN_ROW) ahead[i] = fmin(ahead[i], v / c);
      if (c < -MIN_ROW) back[i] = fmin(back[i], v / -c);
    }
  }
  /* never below what braking reaches: the rows alone never make the QP infeasible */
  double speed = hypot(u_last[0], u_last[1]);
  double rate = speed - hypot(u_last2[0], u_last2[1]);
  for (int i = 0; i < N; i++) {
    rate = s->jerk_limit ? fmax(rate - BRAKE_SHARE * s->ddu_max, -BRAKE_SHARE * s->du_max)
                         : -BRAKE_SHARE * s->du_max;
    speed = fmax(speed + rate, 0.0);
    ahead[i] = fmax(ahead[i], speed);
    back[i] = fmax(back[i], speed);
  }
}

/* proximity.py: approach_rows, the nearest MAX_APPROACH in order of their gap */
static int approach_rows(const mpc_settings* s, const mpc_inputs* in, int n_obs,
                         const double* u_last, double rows[][2], double* rhs) {
  if (!s->proximity) return 0;
  const double e[2] = {cos(in->pose[2]), sin(in->pose[2])};
  double gap[MPC_MAX_OBSTACLES], along[MPC_MAX_OBSTACLES];
  int keep[MPC_MAX_OBSTACLES], n = 0;
  double limit_of[MPC_MAX_OBSTACLES];
  const double step = obstacle_step(s);
  const double along_last = e[0] * u_last[0] + e[1] * u_last[1];
  const double drift[2] = {s->tau * e[0] * along_last, s->tau * e[1] * along_last};
  for (int j = 0; j < n_obs; j++) {
    const double* o = in->obstacles[j];
    keep[j] = 0;
    if (!is_person(o)) continue;
    limit_of[j] = INFINITY;
    gap[j] = INFINITY;
    for (int k = 0; k <= LOOKAHEAD; k++) {
      const double tx = o[0] + k * step * o[2], ty = o[1] + k * step * o[3];
      const double dx = tx - in->pose[0], dy = ty - in->pose[1];
      const double mx = tx - (in->pose[0] + k * drift[0]), my = ty - (in->pose[1] + k * drift[1]);
      double g = fmin(sqrt(dx * dx + dy * dy), sqrt(mx * mx + my * my)) - o[4];
      g = g - s->robot_radius;
      const double slack = (k > 1 ? k - 1 : 0) * BRAKE_SHARE * s->du_max;
      limit_of[j] = fmin(limit_of[j], proximity_speed(s, g) + slack);
      gap[j] = fmin(gap[j], g);
    }
    const double lx = o[0] + step * o[2] - in->pose[0], ly = o[1] + step * o[3] - in->pose[1];
    const double norm = sqrt(lx * lx + ly * ly);
    along[j] = (lx * e[0] + ly * e[1]) / (norm > 0 ? norm : 1.0);
    keep[j] = gap[j] < s->proximity_zone && fabs(along[j]) > MIN_ROW && norm > 0;
  }
  while (n < MAX_APPROACH) {
    int best = -1;
    for (int j = 0; j < n_obs; j++)
      if (keep[j] && (best < 0 || gap[j] < gap[best])) best = j;
    if (best < 0) break;
    keep[best] = 0;
    rows[n][0] = along[best] * e[0];
    rows[n][1] = along[best] * e[1];
    rhs[n++] = limit_of[best];
  }
  return n;
}

/* polygon.py: _normalised; unit rows, rhs scaled alike, and the bounds with their
 * tolerance, written to rows, rhs and bound (in_rows and in_rhs are only read) */
static void normalised(int n, double in_rows[][2], const double* in_rhs,
                       double rows[][2], double* rhs, double* bound) {
  const double tol = 1e-12;
  for (int i = 0; i < n; i++) {
    const double scale = sqrt(in_rows[i][0] * in_rows[i][0] + in_rows[i][1] * in_rows[i][1]);
    rows[i][0] = in_rows[i][0] / scale;
    rows[i][1] = in_rows[i][1] / scale;
    rhs[i] = in_rhs[i] / scale;
    bound[i] = rhs[i] + tol * (1 + fabs(rhs[i]));
  }
}

/* polygon.py: project_onto_polygon; 0 when the polygon is empty */
static int project(const double* point, int n, double in_rows[][2],
                   const double* in_rhs, double* out) {
  double rows[MAX_ROWS][2], rhs[MAX_ROWS], bound[MAX_ROWS];
  double cand[MAX_ROWS + MAX_ROWS * (MAX_ROWS - 1) / 2][2];
  int inside = 1, count = 0;
  normalised(n, in_rows, in_rhs, rows, rhs, bound);
  for (int i = 0; i < n; i++)
    if (!(rows[i][0] * point[0] + rows[i][1] * point[1] <= bound[i])) inside = 0;
  if (inside) { out[0] = point[0]; out[1] = point[1]; return 1; }
  for (int i = 0; i < n; i++, count++) {
    const double excess = rows[i][0] * point[0] + rows[i][1] * point[1] - rhs[i];
    cand[count][0] = point[0] - excess * rows[i][0];
    cand[count][1] = point[1] - excess * rows[i][1];
  }
  for (int i = 0; i < n; i++)
    for (int j = i + 1; j < n; j++) {
      const double a = rows[i][0], b = rows[i][1], c = rows[j][0], d = rows[j][1];
      const double det = a * d - b * c;
      if (!(fabs(det) > 1e-12)) continue;
      cand[count][0] = (rhs[i] * d - b * rhs[j]) / det;
      cand[count++][1] = (a * rhs[j] - rhs[i] * c) / det;
    }
  double best = INFINITY;
  int found = 0;
  for (int k = 0; k < count; k++) {
    int ok = 1;
    for (int i = 0; i < n && ok; i++)
      ok = cand[k][0] * rows[i][0] + cand[k][1] * rows[i][1] <= bound[i];
    if (!ok) continue;
    const double dx = cand[k][0] - point[0], dy = cand[k][1] - point[1], d2 = dx * dx + dy * dy;
    if (!found || d2 < best) { best = d2; out[0] = cand[k][0]; out[1] = cand[k][1]; found = 1; }
  }
  return found;
}

/* polygon.py: polygon_minima, for one direction; 0 when the polygon is empty */
static int polygon_min(const double* dir, int n, double in_rows[][2],
                       const double* in_rhs, double* out) {
  double rows[MAX_ROWS][2], rhs[MAX_ROWS], bound[MAX_ROWS];
  int found = 0;
  normalised(n, in_rows, in_rhs, rows, rhs, bound);
  for (int i = 0; i < n; i++)
    for (int j = i + 1; j < n; j++) {
      const double a = rows[i][0], b = rows[i][1], c = rows[j][0], d = rows[j][1];
      const double det = a * d - b * c;
      if (!(fabs(det) > 1e-12)) continue;
      const double v[2] = {(rhs[i] * d - b * rhs[j]) / det, (a * rhs[j] - rhs[i] * c) / det};
      int ok = 1;
      for (int r = 0; r < n && ok; r++) ok = v[0] * rows[r][0] + v[1] * rows[r][1] <= bound[r];
      if (!ok) continue;
      const double value = dir[0] * v[0] + dir[1] * v[1];
      if (!found || value < *out) { *out = value; found = 1; }
    }
  return found;
}

/* controller.py: Controller._limit; returns whether no command met every limit.
 * n_near rows near/allowed: the proximity law's (approach_rows). */
static int limit(const double* u_in, const double* u_last, const double* u_last2, double theta,
                 const mpc_settings* s, int n_near, const double near[][2],
                 const double* allowed, double* out) {
  double u[2], a[2][2], rows[MAX_ROWS][2], rhs[MAX_ROWS];
  for (int d = 0; d < 2; d++) u[d] = isfinite(u_in[d]) ? u_in[d] : u_last[d];
  wheel_matrix(theta, s, a);
  const double back[2] = {-cos(theta), -sin(theta)};
  int n = 0;
  for (int r = 0; r < 2; r++, n++) { rows[n][0] = a[r][0]; rows[n][1] = a[r][1]; rhs[n] = s->omega_max; }
  for (int r = 0; r < 2; r++, n++) { rows[n][0] = -a[r][0]; rows[n][1] = -a[r][1]; rhs[n] = -s->omega_min; }
  rows[n][0] = back[0]; rows[n][1] = back[1]; rhs[n++] = s->v_reverse;
  const int boxes = n; /* the acceleration and jerk rows follow */
  if (s->acceleration_limit) {
    for (int d = 0; d < 2; d++, n++) { rows[n][0] = d == 0; rows[n][1] = d == 1; rhs[n] = u_last[d] + s->du_max; }
    for (int d = 0; d < 2; d++, n++) { rows[n][0] = -(d == 0); rows[n][1] = -(d == 1); rhs[n] = s->du_max - u_last[d]; }
  }
  if (s->jerk_limit) { /* in the robot's frame, as the QP's rows */
    const double c = cos(theta), sn = sin(theta), frame[2][2] = {{c, sn}, {-sn, c}};
    double last[2];
    for (int d = 0; d < 2; d++) last[d] = 2 * u_last[d] - u_last2[d];
    for (int r = 0; r < 2; r++, n++) {
      const double trend = frame[r][0] * last[0] + frame[r][1] * last[1];
      rows[n][0] = frame[r][0]; rows[n][1] = frame[r][1]; rhs[n] = trend + s->ddu_max;
    }
    for (int r = 0; r < 2; r++, n++) {
      const double trend = frame[r][0] * last[0] + frame[r][1] * last[1];
      rows[n][0] = -frame[r][0]; rows[n][1] = -frame[r][1]; rhs[n] = s->ddu_max - trend;
    }
  }
  if (n_near > 0) {
    double all_rows[MAX_ROWS][2], all_rhs[MAX_ROWS];
    memcpy(all_rows, rows, sizeof(double) * 2 * n);
    memcpy(all_rhs, rhs, sizeof(double) * n);
    for (int k = 0; k < n_near; k++) {
      double bound = allowed[k], reach;
      /* the least speed towards the person that the boxes allow */
      if (n > boxes && polygon_min(near[k], n - boxes, rows + boxes, rhs + boxes, &reach))
        bound = fmax(bound, reach + CHECK_TOL);
      all_rows[n + k][0] = near[k][0];
      all_rows[n + k][1] = near[k][1];
      all_rhs[n + k] = bound;
    }
    if (project(u, n + n_near, all_rows, all_rhs, out)) return 0;
  }
  if (project(u, n, rows, rhs, out)) return 0;
  /* the jerk rows (the last four) give way before the acceleration's: comfort, then
   * the motors' limit */
  if (s->jerk_limit && project(u, n - 4, rows, rhs, out)) return 0;
  const double excess = back[0] * u[0] + back[1] * u[1] - s->v_reverse;
  if (excess > 0) { u[0] = u[0] - excess * back[0]; u[1] = u[1] - excess * back[1]; }
  const double worst = fmax(fabs(a[0][0] * u[0] + a[0][1] * u[1]),
                            fabs(a[1][0] * u[0] + a[1][1] * u[1]));
  const double bound = fmin(s->omega_max, -s->omega_min);
  for (int d = 0; d < 2; d++) out[d] = worst > bound ? u[d] * (bound / worst) : u[d];
  return 1;
}

/* The QP through the library's hot-started mpc_step (CompiledMpc.solve, and the injected
 * faults of sim/faults.py's FaultyBackend). */
static void solve(int mem, const mpc_settings* s, const mpc_inputs* in, const double ref[N + 1][2],
                  const double* theta, const double* u_last, const double* u_last2,
                  const double* v_forward, const double* v_backward, const planes_t* pl,
                  result_t* r) {
  double p[MPC_CTRL_NP];
  memcpy(p, s, sizeof(double) * MPC_CTRL_NSET); /* the settings come first, in order */
  memcpy(p + OFF_XI0, in->xi0, sizeof(double) * 2);
  memcpy(p + OFF_REF, ref, sizeof(double) * 2 * (N + 1));
  memcpy(p + OFF_THETA, theta, sizeof(double) * N);
  memcpy(p + OFF_U_LAST, u_last, sizeof(double) * 2);
  memcpy(p + OFF_U_LAST2, u_last2, sizeof(double) * 2);
  memcpy(p + OFF_V_FORWARD, v_forward, sizeof(double) * N);
  memcpy(p + OFF_V_BACKWARD, v_backward, sizeof(double) * N);
  memcpy(p + OFF_H, pl->h, sizeof(double) * 2 * M * (N + 1));
  memcpy(p + OFF_L, pl->l, sizeof(double) * M * (N + 1));
  memcpy(p + OFF_DL, pl->dl, sizeof(double) * M * (N + 1));
  r->success = 0;
  if (in->qp_fault == MPC_QP_FAILS || in->qp_fault == MPC_QP_RAISES) {
    fill((double*)r->u, 2 * N, NAN);
    fill((double*)r->xi, 2 * (N + 1), NAN);
    fill(r->slack, M, NAN);
    return;
  }
  const double* arg[1] = {p};
  double* res[3] = {(double*)r->u, (double*)r->xi, r->slack};
  casadi_int iw[1];
  double w[1];
  const int flag = mpc_step(arg, res, iw, w, mem);
  r->success = flag == 0 && finite_row((const double*)r->u, 2 * N) && finite_row((const double*)r->xi, 2 * (N + 1));
  if (in->qp_fault == MPC_QP_GARBAGE) {
    double* u = (double*)r->u;
    for (int i = 0; i < 2 * N; i++) u[i] = i % 2 ? NAN : 1e30;
    fill((double*)r->xi, 2 * (N + 1), NAN);
    fill(r->slack, M, -1e30);
    r->success = 1;
  }
}

/* controller.py: Controller._valid (linear velocity rows) */
static int accepted(const result_t* r, const double* theta, const double* u_last,
                    const double* u_last2, const double* v_forward, const double* v_backward,
                    const mpc_settings* s) {
  if (!r->success || !finite_row((const double*)r->u, 2 * N) || !finite_row((const double*)r->xi, 2 * (N + 1))
      || !finite_row(r->slack, M))
    return 0;
  if (!speed_rows_hold(r->u, theta, s, CHECK_TOL * fmax(1.0, s->omega_max), CHECK_TOL, v_forward, v_backward))
    return 0;
#if MPC_CTRL_ACCELERATION
  for (int i = 0; i < N; i++)
    for (int d = 0; d < 2; d++)
      if (!(fabs(r->u[i][d] - (i ? r->u[i - 1][d] : u_last[d])) <= s->du_max + CHECK_TOL))
        return 0;
#else
  (void)u_last;
#endif
#if MPC_CTRL_JERK
  for (int i = 0; i < N; i++) { /* along and across the stage's heading */
    double ddu[2];
    for (int d = 0; d < 2; d++) {
      const double prev = i ? r->u[i - 1][d] : u_last[d];
      const double before = i > 1 ? r->u[i - 2][d] : (i ? u_last[d] : u_last2[d]);
      ddu[d] = r->u[i][d] - 2 * prev + before;
    }
    const double c = cos(theta[i]), sn = sin(theta[i]);
    const double along = c * ddu[0] + sn * ddu[1], across = c * ddu[1] - sn * ddu[0];
    if (!(fabs(along) <= s->ddu_max + CHECK_TOL && fabs(across) <= s->ddu_max + CHECK_TOL))
      return 0;
  }
#else
  (void)u_last2;
#endif
  for (int k = 0; k < M; k++)
    if (!(r->slack[k] >= -CHECK_TOL && r->slack[k] <= 1 + CHECK_TOL)) return 0;
  return 1;
}

/* turning.py: heading_error; 0 when no reference point is far enough */
static int heading_error(const double* pose, const double ref[N + 1][2], const mpc_settings* s,
                         double* error) {
  for (int i = 0; i <= N; i++) {
    const double x = ref[i][0] - pose[0], y = ref[i][1] - pose[1];
    if (hypot(x, y) >= s->turn_lookahead) {
      *error = remainder(atan2(y, x) - pose[2], 2.0 * M_PI);
      return 1;
    }
  }
  return 0;
}

static void turn_window(const double* pose, double error, const mpc_settings* s,
                        double out[N + 1][2]) {
  for (int i = 0; i <= N; i++) {
    const double phi = pose[2] + sign_of(error) * fmin(i * s->tau * s->turn_rate, fabs(error));
    out[i][0] = pose[0] + s->epsilon * cos(phi);
    out[i][1] = pose[1] + s->epsilon * sin(phi);
  }
}

static void finish(const mpc_settings* s, const mpc_inputs* in, int n_obs, const mpc_state* st,
                   const double* u, mpc_outputs* out, mpc_state* next) {
  double cmd[2], near[MAX_APPROACH][2], allowed[MAX_APPROACH];
  const int n_near = approach_rows(s, in, n_obs, st->u_last, near, allowed);
  out->limit_conflict = limit(u, st->u_last, st->u_last2, in->pose[2], s, n_near, near,
                              allowed, cmd);
  memcpy(out->u, cmd, sizeof(cmd));
  memcpy(next->u_last2, st->u_last, sizeof(cmd));
  memcpy(next->u_last, cmd, sizeof(cmd));
  point_to_wheels(cmd, in->pose[2], s, out->wheels);
}

static void copy_planes(const planes_t* p, mpc_outputs* out) {
  memcpy(out->h, p->h, sizeof(p->h));
  memcpy(out->l, p->l, sizeof(p->l));
  memcpy(out->dl, p->dl, sizeof(p->dl));
  memcpy(out->source, p->source, sizeof(p->source));
  memcpy(out->relaxed, p->relaxed, sizeof(p->relaxed));
}

static void copy_result(const result_t* r, mpc_outputs* out) {
  memcpy(out->plan_u, r->u, sizeof(r->u));
  memcpy(out->plan_xi, r->xi, sizeof(r->xi));
  memcpy(out->slack, r->slack, sizeof(r->slack));
  out->solved = r->success;
}

/* controller.py: Controller.brake (the sensor reports nothing, a watchdog): braking within
 * the limits, no QP, every slot inactive */
int mpc_controller_brake_state(const mpc_settings* s, const mpc_state* state,
                               const double pose[3], const double xi0[2], int outcome,
                               mpc_outputs* out, mpc_state* next) {
  if (!s || !state || !pose || !xi0 || !out || !next) return 1;
  const mpc_state st = *state; /* next may be state */
  planes_t pl;
  result_t r;
  double near[1][2], allowed[1];
  brake_inputs(st.u_last, s->du_max, next->plan);
  out->limit_conflict = limit(next->plan[0], st.u_last, st.u_last2, pose[2], s, 0, near,
                              allowed, out->u);
  memcpy(next->u_last2, st.u_last, sizeof(st.u_last));
  memcpy(next->u_last, out->u, sizeof(out->u));
  point_to_wheels(out->u, pose[2], s, out->wheels);
  path_of(xi0, next->plan, s->tau, out->predicted);
  inactive(&pl);
  fill((double*)r.u, 2 * N, NAN);
  fill((double*)r.xi, 2 * (N + 1), NAN);
  fill(r.slack, M, NAN);
  r.slack[M] = NAN;
  r.success = 0;
  copy_planes(&pl, out);
  copy_result(&r, out);
  out->outcome = outcome;
  out->turning = 0;
  next->failures = st.failures;
  next->turning = 0;
  next->turn_blocked = st.turn_blocked;
  return 0;
}

int mpc_controller_step_state(int mem, const mpc_settings* s, const mpc_state* st,
                              const mpc_inputs* in, mpc_outputs* out, mpc_state* next) {
  if (!s || !st || !in || !out || !next || in == (const mpc_inputs*)out) return 1;
  mpc_state prev = *st; /* next may be st */
  st = &prev;
  if (in->blind) return mpc_controller_brake_state(s, st, in->pose, in->xi0, MPC_BLIND, out, next);
  const int n_obs = !s->position_constraints ? 0
      : (in->n_obstacles < MPC_MAX_OBSTACLES ? (in->n_obstacles > 0 ? in->n_obstacles : 0)
                                             : MPC_MAX_OBSTACLES);
  const int n_walls = !s->position_constraints ? 0
      : (in->n_walls < MPC_MAX_WALLS ? (in->n_walls > 0 ? in->n_walls : 0) : MPC_MAX_WALLS);
  double error = 0, turn_ref[N + 1][2], shifted[N][2], theta[N];
  int turn_wanted = 0, blocked = st->turn_blocked, turning = 0, ok = 0;
  if (s->turn) {
    const int has = heading_error(in->pose, in->ref, s, &error);
    blocked = blocked && has && fabs(error) > s->turn_start;
    if (!blocked && has && fabs(error) > (st->turning ? s->turn_stop : s->turn_start)) {
      turn_window(in->pose, error, s, turn_ref);
      turn_wanted = 1;
    }
  }
  memcpy(shifted, st->plan[1], sizeof(double) * 2 * (N - 1));
  memcpy(shifted[N - 1], st->plan[N - 1], sizeof(double) * 2);
  predict_headings(in->pose[2], shifted, s, theta);
  path_of(in->xi0, shifted, s->tau, out->predicted);
  planes_t pl;
  assemble(s, out->predicted, in, n_obs, n_walls, in->ref, s->margins_yield, &pl);
  double v_forward[N], v_backward[N];
  speed_limits(s, out->predicted, theta, in, n_obs, st->u_last, st->u_last2, v_forward,
               v_backward);
  result_t r;
  int outcome = MPC_SOLVED;
  if (turn_wanted) {
    solve(mem, s, in, turn_ref, theta, st->u_last, st->u_last2, v_forward, v_backward, &pl, &r);
    turning = accepted(&r, theta, st->u_last, st->u_last2, v_forward, v_backward, s);
    for (int k = 0; k < M && turning; k++) turning = !(r.slack[k] > SLACK_ACTIVE);
    turning = turning && omega_of(r.u[0], in->pose[2], s->epsilon) * sign_of(error)
                             >= TURN_PROGRESS * s->turn_rate;
    blocked = !turning;
  }
  ok = turning;
  if (!turning) {
    solve(mem, s, in, in->ref, theta, st->u_last, st->u_last2, v_forward, v_backward, &pl, &r);
    ok = accepted(&r, theta, st->u_last, st->u_last2, v_forward, v_backward, s);
  }
  if (!ok) {
    double escape[N][2], escape_path[N + 1][2];
    escape_inputs(in, n_obs, n_walls, st->u_last, st->u_last2, theta, s, escape);
    path_of(in->xi0, escape, s->tau, escape_path);
    if (within_reach(&pl, escape_path)) {
      solve(mem, s, in, in->ref, theta, st->u_last, st->u_last2, v_forward, v_backward, &pl, &r);
      outcome = MPC_RECOVERY;
      ok = accepted(&r, theta, st->u_last, st->u_last2, v_forward, v_backward, s);
    }
    if (ok && clearance(r.xi, in, n_obs, n_walls, s)
                  < clearance(escape_path, in, n_obs, n_walls, s) - ESCAPE_TOL) {
      memcpy(r.u, escape, sizeof(escape));
      memcpy(r.xi, escape_path, sizeof(escape_path));
    }
  }
  const double* u;
  if (ok) {
    memcpy(next->plan, r.u, sizeof(r.u));
    next->failures = 0;
  } else if (st->failures < s->fallback_steps) {
    memcpy(next->plan, shifted, sizeof(shifted));
    outcome = MPC_FALLBACK;
    next->failures = st->failures + 1;
  } else {
    brake_inputs(st->u_last, s->du_max, next->plan);
    outcome = MPC_BRAKE;
    next->failures = st->failures + 1;
  }
  u = next->plan[0];
  finish(s, in, n_obs, st, u, out, next);
  copy_planes(&pl, out);
  copy_result(&r, out);
  out->outcome = outcome;
  out->turning = turning;
  next->turning = turning;
  next->turn_blocked = blocked;
  return 0;
}

int mpc_controller_open(mpc_controller* c) {
  memset(c, 0, sizeof(*c));
  c->mem = mpc_step_checkout();
  return c->mem < 0;
}

int mpc_controller_step(mpc_controller* c, const mpc_settings* s, const mpc_inputs* in,
                        mpc_outputs* out) {
  return mpc_controller_step_state(c->mem, s, &c->state, in, out, &c->state);
}

int mpc_controller_brake(mpc_controller* c, const mpc_settings* s, const double pose[3],
                         const double xi0[2], mpc_outputs* out) {
  return mpc_controller_brake_state(s, &c->state, pose, xi0, MPC_HOLD, out, &c->state);
}

void mpc_controller_close(mpc_controller* c) {
  mpc_step_release(c->mem);
  c->mem = -1;
}

int mpc_controller_sizes(int* settings, int* inputs, int* state, int* outputs) {
  *settings = (int)sizeof(mpc_settings);
  *inputs = (int)sizeof(mpc_inputs);
  *state = (int)sizeof(mpc_state);
  *outputs = (int)sizeof(mpc_outputs);
  return 0;
}

int mpc_controller_offsets(long long* offsets, int capacity, const char** names) {
  for (int i = 0; i < MPC_CTRL_N_OFFSETS && i < capacity; i++) offsets[i] = MPC_CTRL_OFFSETS[i];
  *names = MPC_CTRL_OFFSET_NAMES;
  return MPC_CTRL_N_OFFSETS;
}
