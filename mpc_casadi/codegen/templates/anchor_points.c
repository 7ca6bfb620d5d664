/* The anchor-point generator (thesis 4.2, Algorithm 2) in C; see anchor_points.h.
 *
 * Function by function the C form of mpc_casadi/anchor: effective.py (standing and slow
 * people passed as standing ones), collision.py (partitions, Eq. 4.19-4.23), anchor_point.py
 * (P_A and T_A, Eq. 4.24-4.25) and algorithm.py (the loop, merging, T_l). The arithmetic is
 * the Python's, operation by operation and in its order (NumPy's pairwise sums included),
 * so the answers are the Python's bit for bit (tests/test_anchor_c.py); compile with
 * -ffp-contract=off to keep it so.
 */
#include "anchor_points.h"
#include "mpc_shared.h" /* TINY, CONTACT_TOL, ...: written from the Python */
#include "anchor_offsets.h" /* where the ctypes structs expect each field */

#include <math.h>
#include <stdint.h>
#include <string.h>

#ifndef M_PI
#define M_PI 3.14159265358979323846
#endif

/* One obstacle as Chapter 4 uses it (collision.py: ObstacleFrame). */
typedef struct {
  double px, py, ex, ey, nx, ny, d_s, speed, speed_safe, off_lat, off_lon, corridor;
} frame_row;

typedef struct {
  int index;
  double x, y;
} ref_point;

typedef struct {
  frame_row *frame;
  double *obs; /* effective obstacles, n x 5 */
  int *origin;
  int *moving; /* legs of T_ref of non-zero length */
  int *done;
  ref_point *refs;
  int n_refs, max_refs, capacity;
} work_t;

static size_t align8(size_t n) { return (n + 7u) & ~(size_t)7u; }

static int max_refs(int n_obs) { return 4 * (n_obs + 2); }

void anchor_sizes(int *params, int *avoidance, int *output) {
  *params = (int)sizeof(anchor_params);
  *avoidance = (int)sizeof(anchor_avoidance);
  *output = (int)sizeof(anchor_output);
}

int anchor_offsets(long long *offsets, int capacity, const char **names) {
  for (int i = 0; i < ANCHOR_N_OFFSETS && i < capacity; i++) offsets[i] = ANCHOR_OFFSETS[i];
  *names = ANCHOR_OFFSET_NAMES;
  return ANCHOR_N_OFFSETS;
}

size_t anchor_work_bytes(int n_obs, int capacity) {
  if (n_obs < 0) n_obs = 0;
  return align8(sizeof(frame_row) * (size_t)n_obs) + align8(sizeof(double) * 5u * (size_t)n_obs)
         + 2 * align8(sizeof(int) * (size_t)capacity) + align8(sizeof(int) * (size_t)n_obs)
         + align8(sizeof(ref_point) * (size_t)max_refs(n_obs));
}

static void carve(work_t *w, void *mem, int n_obs, int capacity) {
  char *p = (char *)mem;
  w->frame = (frame_row *)p;
  p += align8(sizeof(frame_row) * (size_t)n_obs);
  w->obs = (double *)p;
  p += align8(sizeof(double) * 5u * (size_t)n_obs);
  w->origin = (int *)p;
  p += align8(sizeof(int) * (size_t)capacity);
  w->moving = (int *)p;
  p += align8(sizeof(int) * (size_t)capacity);
  w->done = (int *)p;
  p += align8(sizeof(int) * (size_t)n_obs);
  w->refs = (ref_point *)p;
  w->n_refs = 0;
  w->max_refs = max_refs(n_obs);
  w->capacity = capacity;
}

static int finite_row(const double *r, int n) {
  for (int i = 0; i < n; i++)
    if (!isfinite(r[i])) return 0;
  return 1;
}

static double side_of(double value, double fallback) { /* anchor_point.py: _side */
  if (fabs(value) > 1e-12) return value > 0 ? 1.0 : -1.0;
  return fallback >= -1e-12 ? 1.0 : -1.0;
}

static double py_mod(double x, double w) { /* Python's float % */
  double m = fmod(x, w);
  if (m != 0.0) {
    if ((w < 0) != (m < 0)) m += w;
  } else {
    m = copysign(0.0, w);
  }
  return m;
}

/* effective.py ------------------------------------------------------------------- */

/* Unit direction of the reference at its leg start nearest (px, py); the fallback where
 * it does not move. moving[i]: leg i has a non-zero length. */
static void reference_direction(const double *t_ref, int m, const int *moving, double px,
                                double py, double fx, double fy, double *ax, double *ay) {
  int best = -1;
  double best_d2 = 0.0, best_d = 0.0;
  *ax = fx, *ay = fy;
  for (int i = 0; i + 1 < m; i++) {
    if (!moving[i]) continue;
    double dx = t_ref[2 * i] - px, dy = t_ref[2 * i + 1] - py;
    double d2 = dx * dx + dy * dy;
    /* argmin of the norms, first on ties: the root only where it may change the answer */
    if (best < 0 || (d2 < best_d2 && sqrt(d2) < best_d)) {
      best = i, best_d2 = d2, best_d = sqrt(d2);
    }
  }
  if (best < 0) return;
  double lx = t_ref[2 * best + 2] - t_ref[2 * best], ly = t_ref[2 * best + 3] - t_ref[2 * best + 1];
  double len = hypot(lx, ly);
  *ax = lx / len, *ay = ly / len;
}

/* effective_obstacles, then leave_to_mpc, into w->obs; non-finite rows stay NaN. */
static void effective_obstacles(const anchor_params *p, const double *t_ref, int m,
                                const double robot[2], const double *obstacles, int n,
                                double extra_radius, double *obs, int *moving) {
  const double *goal = t_ref + 2 * (m - 1);
  memcpy(obs, obstacles, sizeof(double) * 5u * (size_t)n);
  for (int i = 0; i + 1 < m; i++)
    moving[i] = hypot(t_ref[2 * i + 2] - t_ref[2 * i], t_ref[2 * i + 3] - t_ref[2 * i + 1]) > 1e-9;
  for (int j = 0; j < n; j++) {
    double *o = obs + 5 * j;
    if (!finite_row(o, 5)) continue;
    double tx = robot[0] - o[0], ty = robot[1] - o[1];
    double nrm = hypot(tx, ty), fx, fy;
    if (nrm <= 1e-9) {
      fx = 1.0, fy = 0.0;
    } else {
      fx = -tx / nrm, fy = -ty / nrm;
    }
    double ax, ay;
    reference_direction(t_ref, m, moving, o[0], o[1], fx, fy, &ax, &ay);
    double v_along = o[2] * ax + o[3] * ay;
    double cx = o[2] - v_along * ax, cy = o[3] - v_along * ay;
    double v_across = hypot(cx, cy);
    if (v_across < p->crossing_speed && v_along > -p->crossing_speed) {
      const double speed = hypot(o[2], o[3]);
      if (v_across > ACROSS_SPEED && v_across > fabs(v_along)) { /* slowly: passed behind */
        o[2] = STANDING_SPEED * (cx / v_across), o[3] = STANDING_SPEED * (cy / v_across);
      } else {
        /* walking along, within 15 degrees: faced along their own heading */
        if (speed > ACROSS_SPEED && v_across <= ALONG_SHARE * speed) {
          const double sign = v_along < 0 ? -1.0 : 1.0;
          ax = sign * o[2] / speed, ay = sign * o[3] / speed;
        }
        o[2] = -STANDING_SPEED * ax, o[3] = -STANDING_SPEED * ay;
      }
    }
    /* leave_to_mpc: a standing obstacle holding the goal in its disc is the MPC's */
    double speed = hypot(o[2], o[3]);
    int near = hypot(o[0] - goal[0], o[1] - goal[1]) < o[4] + extra_radius;
    if (speed <= 2 * STANDING_SPEED && near)
      for (int k = 0; k < 5; k++) o[k] = NAN;
  }
}

/* collision.py --------------------------------------------------------------------- */

static void frame_of(const double *obs, int n, double extra_radius, frame_row *f) {
  for (int j = 0; j < n; j++) {
    const double *o = obs + 5 * j;
    frame_row *r = f + j;
    int finite = finite_row(o, 5);
    double x = finite ? o[0] : 0.0, y = finite ? o[1] : 0.0;
    double vx = finite ? o[2] : 0.0, vy = finite ? o[3] : 0.0, rad = finite ? o[4] : 0.0;
    double speed = hypot(vx, vy);
    r->px = x, r->py = y;
    if (speed <= TINY) {
      r->ex = 1.0, r->ey = 0.0;
    } else {
      r->ex = vx / speed, r->ey = vy / speed;
    }
    r->nx = -r->ey, r->ny = r->ex;
    r->d_s = (rad > 0.0 ? rad : 0.0) + extra_radius;
    r->speed = speed;
    r->speed_safe = speed > TINY ? speed : TINY;
    r->off_lat = r->nx * x + r->ny * y;
    r->off_lon = r->ex * x + r->ey * y;
    r->corridor = finite ? r->d_s - CONTACT_TOL : -1.0;
  }
}

typedef struct {
  int obstacle, k_c, n_c;
  double t_c;
} partition;

/* The partition to avoid first (collision.py: partitions, first_collision): per obstacle
 * the suitable one with the smallest t_c; among obstacles the smallest (k_c, t_c). */
static int first_collision(const anchor_params *p, const double *traj, int k,
                           const frame_row *f, int n, partition *out) {
  int found = 0;
  for (int j = 0; j < n; j++) {
    const frame_row *r = f + j;
    if (r->corridor < 0.0) continue;
    partition best = {-1, 0, 0, 0.0}, run = {j, 0, 0, 0.0};
    int in_run = 0, suitable = 0;
    for (int i = 0; i <= k; i++) {
      int inside = 0;
      double lat = 0.0, lon = 0.0;
      if (i < k) {
        double x = traj[2 * i], y = traj[2 * i + 1];
        lat = (x * r->nx + y * r->ny) - r->off_lat;
        lon = (x * r->ex + y * r->ey) - r->off_lon;
        inside = fabs(lat) < r->corridor && lon >= -r->d_s;
      }
      if (inside) {
        if (!in_run) {
          in_run = 1, suitable = 0;
          run.k_c = i, run.n_c = 0, run.t_c = (lon + r->d_s) / r->speed_safe;
        }
        run.n_c++;
        double half = sqrt(fmax(r->d_s * r->d_s - lat * lat, 0.0));
        double ahead = lon - r->speed_safe * (p->tau * (double)i);
        if (ahead < half + r->speed_safe * p->margin_before
            && ahead > -half - r->speed_safe * p->margin_after + CONTACT_TOL)
          suitable = 1;
      } else if (in_run) {
        in_run = 0;
        if (suitable && (best.obstacle < 0 || run.t_c < best.t_c)) best = run;
      }
    }
    if (best.obstacle < 0) continue;
    if (!found || best.k_c < out->k_c || (best.k_c == out->k_c && best.t_c < out->t_c)) {
      *out = best;
      found = 1;
    }
  }
  return found;
}

static double step_length(const double *traj, int i) {
  return hypot(traj[2 * i + 2] - traj[2 * i], traj[2 * i + 3] - traj[2 * i + 1]);
}

/* NumPy's pairwise summation (what .sum() does) of n step lengths from step i. */
static double pairwise_steps(const double *traj, int i, int n) {
  if (n < 8) {
    double res = 0.0;
    for (int k = 0; k < n; k++) res += step_length(traj, i + k);
    return res;
  }
  if (n <= 128) {
    double r[8];
    int k;
    for (int j = 0; j < 8; j++) r[j] = step_length(traj, i + j);
    for (k = 8; k < n - (n % 8); k += 8)
      for (int j = 0; j < 8; j++) r[j] += step_length(traj, i + k + j);
    double res = ((r[0] + r[1]) + (r[2] + r[3])) + ((r[4] + r[5]) + (r[6] + r[7]));
    for (; k < n; k++) res += step_length(traj, i + k);
    return res;
  }
  int n2 = n / 2;
  n2 -= n2 % 8;
  return pairwise_steps(traj, i, n2) + pairwise_steps(traj, i + n2, n - n2);
}

/* s_c: length of the trajectory from its start to sample k (collision.py: path_length). */
static double path_length(const double *traj, int k) { return 0.0 + pairwise_steps(traj, 0, k); }

/* anchor_point.py ------------------------------------------------------------------ */

static void to_local(const frame_row *r, double px, double py, double *lon, double *lat) {
  double dx = px - r->px, dy = py - r->py;
  *lon = dx * r->ex + dy * r->ey;
  *lat = dx * r->nx + dy * r->ny;
}

static void to_world(const frame_row *r, double x, double y, double out[2]) {
  out[0] = r->px + x * r->ex + y * r->nx;
  out[1] = r->py + x * r->ey + y * r->ny;
}

/* P_A from p_ref (get_anchor_point); returns the kind; escape set for ANCHOR_ESCAPE. */
static int anchor_point(const double p_ref[2], const frame_row *r, double exit_lat,
                        double p_a[2], double *sigma, double escape[2]) {
  double d_s = r->d_s, a, b;
  to_local(r, p_ref[0], p_ref[1], &a, &b);
  double rr = sqrt(a * a + b * b);
  if (fabs(b) < d_s && a >= 0.0) {
    *sigma = side_of(b, exit_lat);
    to_world(r, -d_s, *sigma * d_s, p_a);
    to_world(r, a, *sigma * d_s, escape);
    return ANCHOR_ESCAPE;
  }
  if (rr < d_s || rr == 0.0) {
    *sigma = side_of(b, exit_lat);
    to_world(r, -d_s, *sigma * d_s, p_a);
    return ANCHOR_CORNER;
  }
  double phi = atan2(b, a), alpha = acos(fmin(d_s / rr, 1.0));
  double th1 = phi + alpha, th2 = phi - alpha;
  double c1 = cos(th1), c2 = cos(th2), theta;
  if (fabs(c1 - c2) > 1e-12)
    theta = c1 < c2 ? th1 : th2;
  else
    theta = side_of(sin(th1), 0.0) == side_of(exit_lat, 1.0) ? th1 : th2;
  theta = py_mod(theta, 2.0 * M_PI);
  if (1.0 - cos(theta) <= PARALLEL_TOL) {
    *sigma = side_of(b, exit_lat);
    to_world(r, -d_s, *sigma * d_s, p_a);
    return ANCHOR_CORNER;
  }
  double y_a = fabs(sin(theta)) > 1e-15 ? d_s / tan(0.5 * theta) : b;
  to_world(r, -d_s, y_a, p_a);
  *sigma = side_of(y_a, side_of(b, exit_lat));
  return ANCHOR_TANGENT;
}

static void put(double c[][2], int *n, const double p[2]) {
  c[*n][0] = p[0], c[*n][1] = p[1];
  (*n)++;
}

/* Corners of T_A and (P_A,s, P_A,f) (get_avoidance_trajectory). */
static void avoidance_corners(anchor_avoidance *av, const frame_row *r, double sigma,
                              int kind, const double escape[2], const double exit_point[2],
                              const double p_f[2]) {
  double d_s = r->d_s, exit_lon, exit_lat, lat_a, unused;
  to_world(r, -d_s, sigma * d_s, av->start_point);
  to_world(r, -d_s, -sigma * d_s, av->finish_point);
  to_local(r, exit_point[0], exit_point[1], &exit_lon, &exit_lat);
  to_local(r, av->anchor_point[0], av->anchor_point[1], &unused, &lat_a);
  av->n_corners = 0;
  put(av->corners, &av->n_corners, av->reference_point);
  if (kind == ANCHOR_ESCAPE) put(av->corners, &av->n_corners, escape);
  put(av->corners, &av->n_corners, av->anchor_point);
  if (fabs(exit_lat) <= d_s && exit_lon < -d_s) { /* leaves behind l_b */
  } else if (side_of(exit_lat, sigma) == sigma) { /* leaves on the anchor's side */
    if (!(fabs(lat_a) >= d_s)) put(av->corners, &av->n_corners, av->start_point);
  } else {
    put(av->corners, &av->n_corners, av->finish_point);
  }
  put(av->corners, &av->n_corners, p_f);
}

/* algorithm.py --------------------------------------------------------------------- */

static double point_segment_distance(const double p[2], const double a[2], const double b[2]) {
  double px = p[0] - a[0], py = p[1] - a[1], bx = b[0] - a[0], by = b[1] - a[1];
  double t = (px * bx + py * by) / fmax(bx * bx + by * by, TINY);
  t = t < 0.0 ? 0.0 : (t > 1.0 ? 1.0 : t);
  return hypot(px - t * bx, py - t * by);
}

static double side(const double o[2], const double d[2], const double q[2]) {
  return d[0] * (q[1] - o[1]) - d[1] * (q[0] - o[0]);
}

static double segment_distance(const double a0[2], const double a1[2], const double b0[2],
                               const double b1[2]) {
  double da[2] = {a1[0] - a0[0], a1[1] - a0[1]}, db[2] = {b1[0] - b0[0], b1[1] - b0[1]};
  if (side(a0, da, b0) * side(a0, da, b1) < 0 && side(b0, db, a0) * side(b0, db, a1) < 0)
    return 0.0;
  return fmin(fmin(point_segment_distance(a0, b0, b1), point_segment_distance(a1, b0, b1)),
              fmin(point_segment_distance(b0, a0, a1), point_segment_distance(b1, a0, a1)));
}

/* No leg of the polyline comes closer than r_w to a wall (is_free_map). */
static int is_free_map(const double c[][2], int n_c, const double *seg, int n_seg, double r_w) {
  if (n_seg == 0 || n_c < 2) return 1;
  double lo[2] = {c[0][0], c[0][1]}, hi[2] = {c[0][0], c[0][1]};
  for (int i = 1; i < n_c; i++)
    for (int d = 0; d < 2; d++) lo[d] = fmin(lo[d], c[i][d]), hi[d] = fmax(hi[d], c[i][d]);
  for (int d = 0; d < 2; d++) lo[d] -= r_w, hi[d] += r_w;
  for (int s = 0; s < n_seg; s++) {
    const double *w = seg + 4 * s;
    int near = 1;
    for (int d = 0; d < 2; d++)
      near &= fmax(w[d], w[2 + d]) >= lo[d] && fmin(w[d], w[2 + d]) <= hi[d];
    if (!near) continue;
    for (int i = 0; i + 1 < n_c; i++)
      if (!(segment_distance(c[i], c[i + 1], w, w + 2) >= r_w)) return 0;
  }
  return 1;
}

/* Samples every `spacing` along T_A from its first corner, end excluded
 * (base/geometry.py: polyline_samples); at_anchor: the first at or after corner 1. */
static int sample_count(const double c[][2], int n_c, double spacing, double *arc, double *seg) {
  double total = 0.0;
  arc[0] = 0.0;
  for (int i = 0; i + 1 < n_c; i++) {
    double dx = c[i + 1][0] - c[i][0], dy = c[i + 1][1] - c[i][1];
    double len = sqrt(dx * dx + dy * dy);
    total += len;
    arc[i + 1] = total;
    seg[i] = fmax(len, TINY);
  }
  if (n_c < 2 || total <= TINY) return 0;
  double count = ceil((total - 1e-9) / spacing);
  if (!(count < ANCHOR_MAX_SAMPLES)) return ANCHOR_MAX_SAMPLES; /* no int overflow */
  return count > 0 ? (int)count : 0;
}

static void write_samples(const double c[][2], int n_c, double spacing, const double *arc,
                          const double *seg, int count, double *out) {
  int leg = 0;
  for (int i = 0; i < count; i++) {
    double s = (double)i * spacing;
    while (leg + 1 < n_c && arc[leg + 1] <= s) leg++; /* searchsorted right, minus 1 */
    int l = leg < n_c - 2 ? leg : n_c - 2;
    double frac = (s - arc[l]) / seg[l];
    out[2 * i] = (c[l + 1][0] - c[l][0]) * frac + c[l][0];
    out[2 * i + 1] = (c[l + 1][1] - c[l][1]) * frac + c[l][1];
  }
}

/* k_f (Eq. 4.26-4.27): first index after the partition at least r_w from its end. */
static int merging_index(const double *traj, int k, int k_c, int n_c, double r_w) {
  int k_end = k_c + n_c;
  if (k_end >= k) return k - 1;
  double r2 = r_w * r_w, x0 = traj[2 * k_end], y0 = traj[2 * k_end + 1];
  for (int i = k_end + 1; i < k; i++) {
    double dx = traj[2 * i] - x0, dy = traj[2 * i + 1] - y0;
    if (dx * dx + dy * dy >= r2) return i;
  }
  return k - 1;
}

/* The last reference point at or before k_c (get_closest_ref_point). */
static const ref_point *closest_ref_point(const work_t *w, int k_c) {
  const ref_point *best = NULL;
  for (int i = 0; i < w->n_refs; i++)
    if (w->refs[i].index <= k_c && (best == NULL || w->refs[i].index > best->index))
      best = w->refs + i;
  return best != NULL ? best : w->refs;
}

static void sort_refs(work_t *w) { /* stable insertion sort by index */
  for (int i = 1; i < w->n_refs; i++) {
    ref_point v = w->refs[i];
    int j = i - 1;
    while (j >= 0 && w->refs[j].index > v.index) {
      w->refs[j + 1] = w->refs[j];
      j--;
    }
    w->refs[j + 1] = v;
  }
}

/* Replace T_new[i_ref:k_f] by T_A sampled (merge_avoidance_trajectory). */
static int merge_avoidance(work_t *w, anchor_output *out, int i_ref, const anchor_avoidance *av,
                           int k_f, double spacing) {
  double arc[ANCHOR_MAX_CORNERS], seg[ANCHOR_MAX_CORNERS];
  int k = out->t_new_len;
  int count = sample_count(av->corners, av->n_corners, spacing, arc, seg);
  if (count >= ANCHOR_MAX_SAMPLES) return ANCHOR_ERR_SIZE;
  int new_k = i_ref + count + (k - k_f);
  if (new_k > out->t_new_capacity || new_k > w->capacity) {
    out->t_new_len = new_k;
    return ANCHOR_ERR_T_NEW;
  }
  double *traj = out->t_new;
  memmove(traj + 2 * (i_ref + count), traj + 2 * k_f, sizeof(double) * 2u * (size_t)(k - k_f));
  memmove(w->origin + i_ref + count, w->origin + k_f, sizeof(int) * (size_t)(k - k_f));
  write_samples(av->corners, av->n_corners, spacing, arc, seg, count, traj + 2 * i_ref);
  for (int i = i_ref; i < i_ref + count; i++) w->origin[i] = -1;
  out->t_new_len = new_k;
  /* reference points: those up to i_ref, then those from k_f on, shifted (both, for one
   * at i_ref == k_f), then the anchor and merging points */
  int shift = i_ref + count - k_f, kept = 0, n_old = w->n_refs;
  ref_point old[w->max_refs > 0 ? w->max_refs : 1];
  memcpy(old, w->refs, sizeof(ref_point) * (size_t)n_old);
  for (int i = 0; i < n_old; i++)
    if (old[i].index <= i_ref) w->refs[kept++] = old[i];
  for (int i = 0; i < n_old; i++)
    if (old[i].index >= k_f) {
      if (kept >= w->max_refs) return ANCHOR_ERR_WORK;
      w->refs[kept] = old[i];
      w->refs[kept++].index += shift;
    }
  if (kept + 2 > w->max_refs) return ANCHOR_ERR_WORK;
  /* at_corner[1]: samples before corner 1's arc length */
  int at1 = 0;
  while (at1 < count && (double)at1 * spacing < arc[1] - 1e-9) at1++;
  int last = count > 1 ? count - 1 : 0;
  int i_anchor = i_ref + (at1 < last ? at1 : last);
  int i_merge = i_ref + count;
  w->refs[kept++] = (ref_point){i_anchor, traj[2 * i_anchor], traj[2 * i_anchor + 1]};
  w->refs[kept++] = (ref_point){i_merge, traj[2 * i_merge], traj[2 * i_merge + 1]};
  w->n_refs = kept;
  sort_refs(w);
  return 0;
}

int anchor_modify(const anchor_params *p, const double *t_ref, int m, const double robot[2],
                  const double *obstacles, int n_obs, const double *segments, int n_seg,
                  void *work, size_t work_bytes, anchor_output *out) {
  if (m > out->t_new_capacity) {
    out->t_new_len = m;
    return ANCHOR_ERR_T_NEW;
  }
  if (work_bytes < anchor_work_bytes(n_obs, out->t_new_capacity)) return ANCHOR_ERR_WORK;
  work_t w;
  carve(&w, work, n_obs, out->t_new_capacity);
  const double extra_radius = p->robot_radius + p->safety_distance + p->point_offset;
  const double spacing = p->speed * p->tau;
  effective_obstacles(p, t_ref, m, robot, obstacles, n_obs, extra_radius, w.obs, w.moving);
  frame_of(w.obs, n_obs, extra_radius, w.frame);

  memcpy(out->t_new, t_ref, sizeof(double) * 2u * (size_t)m);
  out->t_new_len = m;
  for (int i = 0; i < m; i++) w.origin[i] = i;
  w.refs[0] = (ref_point){0, robot[0], robot[1]};
  w.n_refs = 1;
  memset(w.done, 0, sizeof(int) * (size_t)n_obs);
  int n_done = 0;
  out->n_avoidances = 0;
  out->stop = ANCHOR_NO_COLLISION;
  out->rejected = -1;
  out->has_merging_point = 0;
  out->merging_point[0] = out->merging_point[1] = NAN;

  for (int pass = 0; pass < n_obs + 1; pass++) { /* each pass avoids one more or stops */
    partition part = {0, 0, 0, 0.0};
    const double *traj = out->t_new;
    int k = out->t_new_len;
    if (!first_collision(p, traj, k, w.frame, n_obs, &part)) {
      out->stop = ANCHOR_NO_COLLISION;
      break;
    }
    if (n_done >= p->max_avoidances) {
      out->stop = ANCHOR_LIMIT;
      break;
    }
    int j = part.obstacle;
    if (w.done[j]) {
      out->stop = ANCHOR_ALREADY_AVOIDED;
      break;
    }
    const frame_row *r = w.frame + j;
    const ref_point *rp = closest_ref_point(&w, part.k_c);
    int i_ref = rp->index;
    anchor_avoidance *av = out->avoidances + out->n_avoidances;
    av->reference_point[0] = rp->x, av->reference_point[1] = rp->y;
    int k_end = part.k_c + part.n_c < k - 1 ? part.k_c + part.n_c : k - 1;
    double exit_point[2] = {traj[2 * k_end], traj[2 * k_end + 1]}, unused, exit_lat;
    to_local(r, exit_point[0], exit_point[1], &unused, &exit_lat);
    double sigma, escape[2] = {0.0, 0.0};
    int kind = anchor_point(av->reference_point, r, exit_lat, av->anchor_point, &sigma, escape);
    int k_f = merging_index(traj, k, part.k_c, part.n_c, p->robot_radius);
    if (k_f < i_ref) k_f = i_ref;
    double p_f[2] = {traj[2 * k_f], traj[2 * k_f + 1]};
    avoidance_corners(av, r, sigma, kind, escape, exit_point, p_f);
    w.done[j] = 1;
    n_done++;
    if (!is_free_map(av->corners, av->n_corners, segments, n_seg, p->robot_radius)) {
      out->rejected = j;
      out->stop = ANCHOR_MAP;
      break;
    }
    int origin = w.origin[k_f];
    av->obstacle = j, av->k_c = part.k_c, av->n_c = part.n_c, av->t_c = part.t_c;
    av->v_r = path_length(traj, part.k_c) / fmax(part.t_c, TINY);
    av->kind = kind;
    av->merging_point[0] = p_f[0], av->merging_point[1] = p_f[1];
    av->ref_index = origin;
    int err = merge_avoidance(&w, out, i_ref, av, k_f, spacing);
    if (err) return err;
    out->n_avoidances++;
  }

  /* T_ref: straight from the robot to the nearest merging point on it (lines 20-22) */
  const anchor_avoidance *chosen = NULL;
  double best = 0.0;
  for (int i = 0; i < out->n_avoidances; i++) {
    const anchor_avoidance *a = out->avoidances + i;
    if (a->ref_index < 0) continue;
    double dx = a->merging_point[0] - robot[0], dy = a->merging_point[1] - robot[1];
    double d = sqrt(dx * dx + dy * dy);
    if (chosen == NULL || d < best) chosen = a, best = d;
  }
  int merged = 0;
  if (chosen != NULL) {
    double line[2][2] = {{robot[0], robot[1]}, {chosen->merging_point[0], chosen->merging_point[1]}};
    if (is_free_map(line, 2, segments, n_seg, p->robot_radius)) {
      double lx = line[1][0] - robot[0], ly = line[1][1] - robot[1];
      double length = hypot(lx, ly), c = ceil((length - 1e-9) / spacing);
      if (!(c < ANCHOR_MAX_SAMPLES)) return ANCHOR_ERR_SIZE;
      int n_l = c > 0 ? (int)c : 0, tail = m - chosen->ref_index;
      if (n_l + tail > out->t_ref_capacity) {
        out->t_ref_len = n_l + tail;
        return ANCHOR_ERR_T_REF;
      }
      double scale = fmax(length, 1e-300);
      for (int i = 0; i < n_l; i++) {
        double s = ((double)i * spacing) / scale;
        out->t_ref[2 * i] = robot[0] + s * lx;
        out->t_ref[2 * i + 1] = robot[1] + s * ly;
      }
      memcpy(out->t_ref + 2 * n_l, t_ref + 2 * chosen->ref_index, sizeof(double) * 2u * (size_t)tail);
      out->t_ref_len = n_l + tail;
      out->has_merging_point = 1;
      out->merging_point[0] = line[1][0], out->merging_point[1] = line[1][1];
      merged = 1;
    }
  }
  if (!merged) {
    if (m > out->t_ref_capacity) {
      out->t_ref_len = m;
      return ANCHOR_ERR_T_REF;
    }
    memcpy(out->t_ref, t_ref, sizeof(double) * 2u * (size_t)m);
    out->t_ref_len = m;
  }
  return 0;
}
