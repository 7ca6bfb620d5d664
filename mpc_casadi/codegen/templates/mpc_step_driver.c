/* Replay driver for the whole controller step (mpc_casadi): recorded raw inputs (pose, P,
 * reference window, obstacles, walls) through mpc_controller_step, each call timed. No
 * Python needed.
 * Usage: mpc_step_driver --raw FILE [--repeat R] [--outputs FILE]
 * FILE: int64 count, sizeof(mpc_settings), sizeof(mpc_inputs); the settings; count inputs
 * (the structs as this machine lays them out: bench/step.py writes them). Each repetition
 * starts a fresh controller, so every repetition commands the same. */
#define _POSIX_C_SOURCE 200809L
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include "mpc_controller.h"

static double now_us(void) {
  struct timespec t;
  clock_gettime(CLOCK_MONOTONIC, &t);
  return t.tv_sec * 1e6 + t.tv_nsec * 1e-3;
}

static int cmp(const void* a, const void* b) {
  double x = *(const double*)a, y = *(const double*)b;
  return (x > y) - (x < y);
}

int main(int argc, char** argv) {
  const char *raw = NULL, *outputs_path = NULL;
  long repeat = 1;
  for (int a = 1; a < argc; ++a) {
    if (!strcmp(argv[a], "--raw") && a + 1 < argc) raw = argv[++a];
    else if (!strcmp(argv[a], "--repeat") && a + 1 < argc) repeat = atol(argv[++a]);
    else if (!strcmp(argv[a], "--outputs") && a + 1 < argc) outputs_path = argv[++a];
    else raw = NULL, a = argc;
  }
  if (!raw || repeat < 1) {
    fprintf(stderr, "usage: %s --raw FILE [--repeat R] [--outputs FILE]\n", argv[0]);
    return 2;
  }
  int64_t head[3];
  FILE* f = fopen(raw, "rb");
  if (!f || fread(head, sizeof(int64_t), 3, f) != 3) {
    fprintf(stderr, "%s: cannot read the raw inputs file\n", raw);
    return 2;
  }
  if (head[0] < 1 || head[1] != (int64_t)sizeof(mpc_settings) ||
      head[2] != (int64_t)sizeof(mpc_inputs)) {
    fprintf(stderr, "%s: expected structs of %d and %d bytes (this structure), got %lld and %lld\n",
            raw, (int)sizeof(mpc_settings), (int)sizeof(mpc_inputs), (long long)head[1],
            (long long)head[2]);
    return 2;
  }
  const long count = (long)head[0], steps = count * repeat;
  static mpc_settings s;
  mpc_inputs* in = malloc(sizeof(mpc_inputs) * count);
  if (!in || fread(&s, sizeof s, 1, f) != 1 ||
      fread(in, sizeof(mpc_inputs), count, f) != (size_t)count) {
    fprintf(stderr, "%s: file is truncated\n", raw);
    return 2;
  }
  fclose(f);
  double* times = malloc(sizeof(double) * steps);
  double* u = malloc(sizeof(double) * 2 * count);
  int* outcome = malloc(sizeof(int) * count);
  static mpc_outputs out;
  long failures = 0;
  for (long r = 0; r < repeat; ++r) {
    mpc_controller c;
    if (mpc_controller_open(&c)) { fprintf(stderr, "no free QP memory\n"); return 1; }
    for (long k = 0; k < count; ++k) {
      const double t0 = now_us();
      const int bad = mpc_controller_step(&c, &s, &in[k], &out);
      times[r * count + k] = now_us() - t0;
      if (bad) { fprintf(stderr, "step %ld: bad arguments\n", k); return 1; }
      if (r == 0) {
        u[2 * k] = out.u[0]; u[2 * k + 1] = out.u[1]; outcome[k] = out.outcome;
        failures += out.outcome != MPC_SOLVED;
      }
    }
    mpc_controller_close(&c);
  }
  if (outputs_path) {
    FILE* g = fopen(outputs_path, "w");
    if (!g) { fprintf(stderr, "%s: cannot write\n", outputs_path); return 2; }
    for (long k = 0; k < count; ++k) fprintf(g, "%.17g %.17g %d\n", u[2 * k], u[2 * k + 1], outcome[k]);
    fclose(g);
  }
  qsort(times, steps, sizeof(double), cmp);
  const long i99 = (long)(0.99 * (steps - 1) + 0.5);
  /* the summary line of mpc_driver (codegen/driver.py parses both); failures: steps of the
   * first repetition that were not solved (recoveries, fallbacks, brakes) */
  printf("steps=%ld median_us=%.3f p99_us=%.3f max_us=%.3f misses=0 failures=%ld\n", steps,
         steps % 2 ? times[steps / 2] : 0.5 * (times[steps / 2 - 1] + times[steps / 2]),
         times[i99], times[steps - 1], failures);
  return 0;
}
