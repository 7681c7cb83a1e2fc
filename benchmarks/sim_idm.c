/*
 * sim_idm.c -- hand-written reference simulator for the Intelligent Driver Model (Treiber, Hennecke,
 * Helbing 2000) on a ring, beside ../shared/reference-c/sim_gov.c and in its style (a baseline for
 * benchmarks/bench_law.py, not part of the project):
 *
 *   x_n'' = a [1 - (v_n/v0)^4 - (s*(v_n, dv_n) / (h_n - l))^2],
 *   s*(v, dv) = s0 + v T - v dv / (2 sqrt(a b)),   h_n = x_{n+1} - x_n,   dv_n = v_{n+1} - v_n,
 *
 * periodic in n (N cars, ring length N h), classical RK4 with fixed dt (default 2^-4). The state is
 * written in the frame of the uniform motion, as the project's law stepper holds it: x_n = n h + u0 t
 * + xi_n and v_n = u0 + w_n (u0 = V_e(h)), so the headway of every car is h + xi_{n+1} - xi_n, car N-1
 * included; the same arithmetic per car as the project's loop, so the two are timed on the same work.
 *
 * Usage: ./sim_idm key=value ...   (N, h, a, b, v0, T, s0, l, dt, tmax, load=FILE, save=FILE)
 * load/save: int32 N, float64 t, xi[N], w[N] (sim_gov's checkpoint format); without load, the uniform
 * flow with a small deterministic perturbation.  Prints ns_per_carstep and the headway extremes.
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

static double now(void) {
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return ts.tv_sec + 1e-9 * ts.tv_nsec;
}

typedef struct {
    double a, inv_v0, T, s0, l, inv_root, h, u0;
} Law;

static inline double idm(const Law *p, double s, double dv, double v) {
    double star = p->s0 + v * p->T - v * dv * p->inv_root;
    double q = v * p->inv_v0, q2 = q * q;
    double r = star / (s - p->l);
    return p->a * (1.0 - q2 * q2 - r * r);
}

/* the equilibrium speed V_e(h): the root of F(h, 0, v) on [0, v0] by bisection */
static double equilibrium_speed(const Law *p, double h) {
    double lo = 0.0, hi = 1.0 / p->inv_v0;
    for (int it = 0; it < 200; it++) {
        double mid = 0.5 * (lo + hi);
        if (idm(p, h, 0.0, mid) > 0.0) lo = mid; else hi = mid;
    }
    return 0.5 * (lo + hi);
}

/* g_i = F at the stage positions y and velocities w (ghost cell y[N] = y[0], w[N] = w[0]) */
static inline void accelerations(int N, Law p, double *restrict y, double *restrict w, double *restrict g) {
    y[N] = y[0];
    w[N] = w[0];
    for (int i = 0; i < N; i++) {
        double s = p.h + (y[i + 1] - y[i]);
        double star = p.s0 + (p.u0 + w[i]) * p.T - (p.u0 + w[i]) * (w[i + 1] - w[i]) * p.inv_root;
        double q = (p.u0 + w[i]) * p.inv_v0, q2 = q * q;
        double r = star / (s - p.l);
        g[i] = p.a * (1.0 - q2 * q2 - r * r);
    }
}

/* one classical RK4 step, the evaluation fused with the stage updates as in sim_gov.c; returns the
 * smallest headway after the step (the collision check) and the extremes in *mx, *mn */
static void rk4_kernel(int N, Law p, double dt, double *restrict x, double *restrict v, double *restrict y,
                       double *restrict w, double *restrict g, double *restrict sx, double *restrict sv,
                       double *mx, double *mn) {
    const double h2 = 0.5 * dt, d6 = dt / 6.0;
    for (int i = 0; i < N; i++) { y[i] = x[i]; w[i] = v[i]; }
    accelerations(N, p, y, w, g); /* stage 1 */
    for (int i = 0; i < N; i++) {
        double k = g[i];
        sx[i] = v[i]; sv[i] = k;
        y[i] = x[i] + h2 * v[i]; w[i] = v[i] + h2 * k;
    }
    accelerations(N, p, y, w, g); /* stage 2 */
    for (int i = 0; i < N; i++) {
        double k = g[i];
        sx[i] += 2.0 * w[i]; sv[i] += 2.0 * k;
        y[i] = x[i] + h2 * w[i]; w[i] = v[i] + h2 * k;
    }
    accelerations(N, p, y, w, g); /* stage 3 */
    for (int i = 0; i < N; i++) {
        double k = g[i];
        sx[i] += 2.0 * w[i]; sv[i] += 2.0 * k;
        y[i] = x[i] + dt * w[i]; w[i] = v[i] + dt * k;
    }
    accelerations(N, p, y, w, g); /* stage 4 + update */
    for (int i = 0; i < N; i++) {
        x[i] += d6 * (sx[i] + w[i]);
        v[i] += d6 * (sv[i] + g[i]);
    }
    x[N] = x[0];
    double xmx = -1e300, xmn = 1e300;
#pragma omp simd reduction(max : xmx) reduction(min : xmn)
    for (int i = 0; i < N; i++) {
        double s = p.h + (x[i + 1] - x[i]);
        xmx = s > xmx ? s : xmx;
        xmn = s < xmn ? s : xmn;
    }
    *mx = xmx; *mn = xmn;
}

static void *xalloc(size_t n) {
    void *q = aligned_alloc(64, ((n * sizeof(double) + 63) / 64) * 64);
    if (!q) { perror("alloc"); exit(1); }
    memset(q, 0, n * sizeof(double));
    return q;
}

int main(int argc, char **argv) {
    double a = 0.73, b = 1.67, v0 = 33.3, T = 1.6, s0 = 2.0, l = 5.0, h = 25.0, dt = 0.0625, tmax = 100.0;
    int N = 256;
    const char *load = NULL, *save = NULL;
    for (int i = 1; i < argc; i++) {
        char *eq = strchr(argv[i], '=');
        if (!eq) { fprintf(stderr, "bad arg %s\n", argv[i]); return 1; }
        *eq = 0; const char *k = argv[i], *val = eq + 1;
        if (!strcmp(k, "a")) a = atof(val);
        else if (!strcmp(k, "b")) b = atof(val);
        else if (!strcmp(k, "v0")) v0 = atof(val);
        else if (!strcmp(k, "T")) T = atof(val);
        else if (!strcmp(k, "s0")) s0 = atof(val);
        else if (!strcmp(k, "l")) l = atof(val);
        else if (!strcmp(k, "h")) h = atof(val);
        else if (!strcmp(k, "N")) N = atoi(val);
        else if (!strcmp(k, "dt")) dt = atof(val);
        else if (!strcmp(k, "tmax")) tmax = atof(val);
        else if (!strcmp(k, "load")) load = val;
        else if (!strcmp(k, "save")) save = val;
        else { fprintf(stderr, "unknown key %s\n", k); return 1; }
    }
    Law p = {a, 1.0 / v0, T, s0, l, 1.0 / (2.0 * sqrt(a * b)), h, 0.0};
    p.u0 = equilibrium_speed(&p, h);
    double *x = xalloc(N + 1), *v = xalloc(N + 1), *y = xalloc(N + 1), *w = xalloc(N + 1);
    double *g = xalloc(N), *sx = xalloc(N), *sv = xalloc(N);
    double t = 0.0;
    if (load) {
        FILE *fp = fopen(load, "rb");
        int Nl;
        if (!fp || fread(&Nl, sizeof(int), 1, fp) != 1 || Nl != N || fread(&t, sizeof(double), 1, fp) != 1 ||
            fread(x, sizeof(double), N, fp) != (size_t)N || fread(v, sizeof(double), N, fp) != (size_t)N) {
            fprintf(stderr, "load failed\n"); return 1;
        }
        fclose(fp);
    } else {
        for (int i = 0; i < N; i++) x[i] = 1e-3 * h * sin(2.0 * M_PI * 7.0 * i / N);
    }
    printf("# IDM a=%g b=%g v0=%g T=%g s0=%g l=%g  N=%d h=%.15g u0=V_e(h)=%.15g dt=%g tmax=%g\n",
           a, b, v0, T, s0, l, N, h, p.u0, dt, tmax);
    long long nsteps = llround(tmax / dt);
    double mx = NAN, mn = NAN, lowest = 1e300;
    double t0 = now();
    for (long long s = 0; s < nsteps; s++) {
        rk4_kernel(N, p, dt, x, v, y, w, g, sx, sv, &mx, &mn);
        lowest = mn < lowest ? mn : lowest;
        if (!(mn > l)) { fprintf(stderr, "collision at t = %g\n", (s + 1) * dt); return 2; }
    }
    double wall = now() - t0;
    t += nsteps * dt;
    printf("RESULT N=%d t=%.10g h_max=%.15g h_min=%.15g lowest=%.15g wall=%.4f ns_per_carstep=%.4f\n",
           N, t, mx, mn, lowest, wall, wall / ((double)nsteps * N) * 1e9);
    if (save) {
        FILE *fp = fopen(save, "wb");
        fwrite(&N, sizeof(int), 1, fp); fwrite(&t, sizeof(double), 1, fp);
        fwrite(x, sizeof(double), N, fp); fwrite(v, sizeof(double), N, fp);
        fclose(fp);
    }
    return 0;
}
