"""The standalone C real-time driver and its input file.

The driver calls the generated step at a fixed rate over a recorded sequence of
parameter vectors (or a synthetic closed loop), timing each call, and reports per-step
solve times and deadline misses, with no Python involved.
"""

from __future__ import annotations

import re
from dataclasses import fields
from pathlib import Path

import numpy as np

from ..mpc import MpcSettings, MpcStructure, parameter_layout

#: Summary line printed by the driver; parsed by :func:`parse_summary`.
SUMMARY = re.compile(
    r"steps=(?P<steps>\d+) median_us=(?P<median_us>[\d.eE+-]+) p99_us=(?P<p99_us>[\d.eE+-]+) "
    r"max_us=(?P<max_us>[\d.eE+-]+) misses=(?P<misses>\d+) failures=(?P<failures>\d+)")


def write_inputs(path: Path, parameters: np.ndarray) -> None:
    """Write a (steps, n_p) array of parameter vectors in the driver's binary format."""
    parameters = np.ascontiguousarray(parameters, dtype="<f8")
    if parameters.ndim != 2:
        raise ValueError("parameters must be a (steps, n_p) array")
    with open(path, "wb") as f:
        np.array(parameters.shape, dtype="<i8").tofile(f)
        parameters.tofile(f)


def parse_summary(text: str) -> dict[str, float]:
    """The driver's summary line as numbers; raises ValueError when it is absent."""
    match = SUMMARY.search(text)
    if match is None:
        raise ValueError(f"no summary line in the driver's output: {text.strip()[-200:]!r}")
    return {k: float(v) for k, v in match.groupdict().items()}


def driver_source(structure: MpcStructure, n_p: int) -> str:
    layout = parameter_layout(structure)
    defines = "\n".join(f"#define OFF_{name.upper()} {off}" for name, (off, _) in layout.items())
    defaults = MpcSettings()
    settings = "\n".join(
        f"  p[OFF_{f.name.upper()}] = {float(getattr(defaults, f.name))!r};"
        for f in fields(MpcSettings))
    n, m = structure.horizon, structure.n_slots
    return _TEMPLATE.replace("@DEFINES@", defines).replace("@SETTINGS@", settings) \
        .replace("@N@", str(n)).replace("@M@", str(m)).replace("@NP@", str(n_p))


_TEMPLATE = r"""/* Real-time driver for the generated MPC step (mpc_casadi). No Python needed.
 * Usage: mpc_driver [--inputs FILE] [--steps K] [--rate HZ] [--times FILE] [--outputs FILE]
 */
#define _POSIX_C_SOURCE 200809L
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include "mpc_step.h"

#define N @N@
#define M @M@
#define NP @NP@
@DEFINES@

static double now_us(void) {
  struct timespec t;
  clock_gettime(CLOCK_MONOTONIC, &t);
  return t.tv_sec * 1e6 + t.tv_nsec * 1e-3;
}

static int cmp(const void* a, const void* b) {
  double x = *(const double*)a, y = *(const double*)b;
  return (x > y) - (x < y);
}

/* Synthetic closed loop: a straight reference along x at 0.36 m/s between walls. */
static void synthetic(double* p, int k, const double* u0) {
  static double xi[2] = {0.0, 0.0}, u_last[2] = {0.0, 0.0};
  int i, j;
@SETTINGS@
  if (k > 0) {
    xi[0] += p[OFF_TAU] * u0[0]; xi[1] += p[OFF_TAU] * u0[1];
    u_last[0] = u0[0]; u_last[1] = u0[1];
  }
  p[OFF_XI0] = xi[0]; p[OFF_XI0 + 1] = xi[1];
  p[OFF_U_LAST] = u_last[0]; p[OFF_U_LAST + 1] = u_last[1];
  for (i = 0; i <= N; ++i) {
    p[OFF_REF + 2 * i] = 0.36 * p[OFF_TAU] * (k + i);
    p[OFF_REF + 2 * i + 1] = 0.3;
  }
  for (i = 0; i < N; ++i) p[OFF_THETA + i] = 0.0;
  for (j = 0; j < M; ++j) {
    double side = (j % 2 == 0) ? 1.0 : -1.0; /* walls at y = 0.6 + j/2 and y = -0.6 - j/2 */
    for (i = 0; i <= N; ++i) {
      p[OFF_H + 2 * (j * (N + 1) + i)] = 0.0;
      p[OFF_H + 2 * (j * (N + 1) + i) + 1] = side;
      p[OFF_L + j * (N + 1) + i] = 0.6 + 0.5 * (j / 2);
      p[OFF_DL + j * (N + 1) + i] = 0.3;
    }
  }
}

int main(int argc, char** argv) {
  const char *inputs = NULL, *times_path = NULL, *outputs_path = NULL;
  long steps = -1, count = 0, length = NP, k;
  double rate = 1000.0;
  int a;
  for (a = 1; a < argc; ++a) {
    if (!strcmp(argv[a], "--inputs") && a + 1 < argc) inputs = argv[++a];
    else if (!strcmp(argv[a], "--steps") && a + 1 < argc) steps = atol(argv[++a]);
    else if (!strcmp(argv[a], "--rate") && a + 1 < argc) rate = atof(argv[++a]);
    else if (!strcmp(argv[a], "--times") && a + 1 < argc) times_path = argv[++a];
    else if (!strcmp(argv[a], "--outputs") && a + 1 < argc) outputs_path = argv[++a];
    else {
      fprintf(stderr, "usage: %s [--inputs FILE] [--steps K] [--rate HZ] [--times FILE]"
              " [--outputs FILE]\n", argv[0]);
      return 2;
    }
  }
  double* data = NULL;
  if (inputs) {
    int64_t head[2];
    FILE* f = fopen(inputs, "rb");
    if (!f || fread(head, sizeof(int64_t), 2, f) != 2) {
      fprintf(stderr, "%s: cannot read the inputs file\n", inputs);
      return 2;
    }
    count = (long)head[0]; length = (long)head[1];
    if (length != NP || count < 1) {
      fprintf(stderr, "%s: expected parameter vectors of length %d, got %ld\n", inputs, NP,
              length);
      return 2;
    }
    data = malloc(sizeof(double) * count * length);
    if (fread(data, sizeof(double), count * length, f) != (size_t)(count * length)) {
      fprintf(stderr, "%s: file is truncated\n", inputs);
      return 2;
    }
    fclose(f);
    if (steps < 0) steps = count;
  } else if (steps < 0) {
    steps = 1000;
  }

  casadi_int sz_arg, sz_res, sz_iw, sz_w;
  mpc_step_work(&sz_arg, &sz_res, &sz_iw, &sz_w);
  const casadi_real** arg = malloc(sizeof(casadi_real*) * sz_arg);
  casadi_real** res = malloc(sizeof(casadi_real*) * sz_res);
  casadi_int* iw = malloc(sizeof(casadi_int) * (sz_iw + 1));
  casadi_real* w = malloc(sizeof(casadi_real) * (sz_w + 1));
  double p[NP], U[2 * N], X[2 * (N + 1)], S[M + 1];
  double* times = malloc(sizeof(double) * steps);
  double* first = malloc(sizeof(double) * 2 * steps); /* u(k) of each step */
  int* flags = malloc(sizeof(int) * steps);
  res[0] = U; res[1] = X; res[2] = S;
  int mem = mpc_step_checkout();
  long misses = 0, failures = 0;
  double period = rate > 0 ? 1e9 / rate : 0.0;
  struct timespec next;
  clock_gettime(CLOCK_MONOTONIC, &next);
  memset(U, 0, sizeof(U));
  for (k = 0; k < steps; ++k) {
    if (data) memcpy(p, data + (k % count) * length, sizeof(double) * NP);
    else synthetic(p, (int)k, U);
    arg[0] = p;
    double t0 = now_us();
    int flag = mpc_step(arg, res, iw, w, mem);
    double t1 = now_us();
    times[k] = t1 - t0;
    if (flag) failures++;
    flags[k] = flag;
    first[2 * k] = U[0];
    first[2 * k + 1] = U[1];
    if (period > 0) {
      next.tv_nsec += (long)period;
      while (next.tv_nsec >= 1000000000L) { next.tv_nsec -= 1000000000L; next.tv_sec++; }
      double deadline = next.tv_sec * 1e6 + next.tv_nsec * 1e-3;
      if (t1 > deadline) misses++;
      clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &next, NULL);
    }
  }
  mpc_step_release(mem);
  if (times_path) {
    FILE* f = fopen(times_path, "w");
    if (!f) { fprintf(stderr, "%s: cannot write\n", times_path); return 2; }
    fprintf(f, "solve_us\n");
    for (k = 0; k < steps; ++k) fprintf(f, "%.3f\n", times[k]);
    fclose(f);
  }
  if (outputs_path) {
    FILE* f = fopen(outputs_path, "w");
    if (!f) { fprintf(stderr, "%s: cannot write\n", outputs_path); return 2; }
    for (k = 0; k < steps; ++k)
      fprintf(f, "%.17g %.17g %d\n", first[2 * k], first[2 * k + 1], flags[k]);
    fclose(f);
  }
  qsort(times, steps, sizeof(double), cmp);
  long i99 = (long)(0.99 * (steps - 1) + 0.5);
  printf("steps=%ld median_us=%.3f p99_us=%.3f max_us=%.3f misses=%ld failures=%ld\n", steps,
         steps % 2 ? times[steps / 2] : 0.5 * (times[steps / 2 - 1] + times[steps / 2]),
         times[i99], times[steps - 1], misses, failures);
  return 0;
}
"""
