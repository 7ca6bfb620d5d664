/* The anchor-point generator (thesis 4.2, Algorithm 2) in C (mpc_casadi): from the
 * reference T_ref, the tracked point P, the seen obstacles and the walls to T_new, the
 * trajectory the MPC tracks now, and the reference to carry to the next step.
 *
 * The C form of mpc_casadi/anchor/algorithm.py: modify_trajectory, step by step (the
 * readings of Eq. 4.24-4.27 are in docs/algorithm.md). Plain arrays, no allocation: the
 * caller gives the memory (anchor_work_bytes) and the output buffers.
 * Units: m, s, m/s. Points are (x, y) pairs, row after row.
 */
#ifndef ANCHOR_POINTS_H
#define ANCHOR_POINTS_H
#include <stddef.h>
#ifdef __cplusplus
extern "C" {
#endif

/* Corners of one avoidance trajectory T_A at most (P_ref, escape, P_A, corner, P_f). */
#define ANCHOR_MAX_CORNERS 5

/* Why the loop of Algorithm 2 ended (lines 6 and 11). */
enum { ANCHOR_NO_COLLISION = 0, ANCHOR_ALREADY_AVOIDED = 1, ANCHOR_MAP = 2, ANCHOR_LIMIT = 3 };
/* How P_A was found. */
enum { ANCHOR_TANGENT = 0, ANCHOR_ESCAPE = 1, ANCHOR_CORNER = 2 };
/* anchor_modify's errors (negative): an output buffer or the work memory is too small, or
 * a new piece would have ANCHOR_MAX_SAMPLES samples or more (an absurd obstacle). */
enum { ANCHOR_ERR_T_NEW = -1, ANCHOR_ERR_T_REF = -2, ANCHOR_ERR_WORK = -3, ANCHOR_ERR_SIZE = -4 };
#define ANCHOR_MAX_SAMPLES 100000000

typedef struct {
  double tau;             /* sampling time of the trajectories [s] */
  double speed;           /* reference speed at which new pieces are timed [m/s] */
  double robot_radius;    /* r_w [m] */
  double safety_distance; /* margin added to r_w + r_o to form d_s [m] */
  double point_offset;    /* epsilon, the tracked point ahead of the axle [m] */
  double margin_before;   /* passing less than this before E still collides [s] */
  double margin_after;    /* reaching less than this after E has left still collides [s] */
  double crossing_speed;  /* slower crossers are passed as standing people [m/s] */
  int max_avoidances;     /* obstacles avoided per step at most */
} anchor_params;

typedef struct {
  int obstacle;                /* row of the input obstacles */
  double reference_point[2];   /* P_ref, where T_A starts */
  double anchor_point[2];      /* P_A on the back line l_b */
  double start_point[2];       /* P_A,s */
  double finish_point[2];      /* P_A,f */
  double merging_point[2];     /* P_f */
  double corners[ANCHOR_MAX_CORNERS][2];
  int n_corners;
  int k_c, n_c;                /* first index and size of the partition avoided */
  double t_c, v_r;             /* Eq. 4.22 [s], Eq. 4.23 [m/s] */
  int kind;                    /* ANCHOR_TANGENT, _ESCAPE or _CORNER */
  int ref_index;               /* index of P_f in the input T_ref, -1 if on another T_A */
} anchor_avoidance;

typedef struct {
  double *t_new;               /* capacity t_new_capacity points */
  int t_new_capacity, t_new_len;
  double *t_ref;               /* the reference for the next step, before shifting */
  int t_ref_capacity, t_ref_len;
  anchor_avoidance *avoidances; /* room for max_avoidances */
  int n_avoidances;
  int has_merging_point;       /* T_ref was modified towards merging_point (P_f*) */
  double merging_point[2];
  int stop;                    /* ANCHOR_NO_COLLISION, ... */
  int rejected;                /* obstacle whose T_A hit the map, or -1 */
} anchor_output;

/* sizeof the three structs above (a binding checks its own against them). */
void anchor_sizes(int *params, int *avoidance, int *output);
/* Where each field of the three structs is, for bindings that check theirs field by
 * field: offsetof of each field the Python's ctypes structs name, each struct followed by
 * its sizeof (the generated anchor_offsets.h); *names gets their names, space-separated.
 * Writes at most capacity offsets; returns how many there are. */
int anchor_offsets(long long *offsets, int capacity, const char **names);

/* Bytes of work memory for n_obs obstacles and T_new of at most capacity points. */
size_t anchor_work_bytes(int n_obs, int capacity);

/* One step of Algorithm 2. t_ref: m points, finite, m >= 1; robot: P; obstacles: n_obs
 * rows [x, y, vx, vy, radius] (rows with a non-finite number are ignored); segments:
 * n_seg finite rows [x0, y0, x1, y1]. Returns 0, or an ANCHOR_ERR_ when a buffer is too
 * small (call again with larger ones; T_new's need is in out->t_new_len). */
int anchor_modify(const anchor_params *params, const double *t_ref, int m,
                  const double robot[2], const double *obstacles, int n_obs,
                  const double *segments, int n_seg, void *work, size_t work_bytes,
                  anchor_output *out);

#ifdef __cplusplus
}
#endif
#endif
