r"""The C text of the compiled Dormand–Prince 5(4) loop (see :mod:`rpgeom.compile.dopri`).

:data:`DOPRI_LOOP` is a C loop written around two CasADi-generated functions, the
right-hand side ``RHS(z, p) -> zdot`` and the monitors ``INV(z, p) -> (m_1, ..., m_k)``
(scalars). It is the method of Hairer, Nørsett & Wanner, *Solving ODEs I*, II.5 and the
code ``DOPRI5``:

* stages: the Dormand–Prince 5(4) tableau, first-same-as-last (6 evaluations a step);
* error: :math:`\mathrm{err} = \sqrt{\tfrac1n\sum_i (h\,\sum_j e_j k_{j,i} / s_i)^2}`,
  :math:`s_i = \mathrm{atol} + \mathrm{rtol}\max(|y_i|, |y_{1,i}|)`;
* step control: the PI controller of DOPRI5 (exponent :math:`0.2 - 0.75\beta`,
  :math:`\beta = 0.04`, safety 0.9, factors in [0.2, 10]);
* initial step: DOPRI5's ``HINIT`` (an explicit Euler step's second-derivative estimate);
* dense output: DOPRI5's order-4 continuous extension, so an output grid never shortens a
  step (the outputs between two step points are interpolated, the last one is the step);
* stiffness: Hairer's test :math:`h\lambda \approx h\,|k_7 - k_6| / |y_1 - y_6|`
  (:math:`y_6` the argument of :math:`k_6`), every 64 accepted steps and at every step
  once it has fired: 15 accepted steps with
  :math:`h\lambda > 3.25`, not interrupted by 6 without, mean the step size is bounded by
  stability (the problem is stiff); when the rest of the span would then take more than
  ``stiff horizon`` steps of that size, the loop stops there with ``DP_STIFF`` (near a
  stable equilibrium a non-stiff flow is stability-bounded too, but few steps remain).

The loop also stops at a step budget (``DP_BUDGET``: per output interval and in total), a
step size below the time's resolution (``DP_SMALL_STEP``), a non-finite state or a sample
of norm above ``max_norm`` (``DP_DIVERGED``) and a failing right-hand side
(``DP_RHS_FAILED``); what was computed up to there is kept.
"""

from __future__ import annotations

__all__ = ["DOPRI_LOOP", "STATUS_NAMES"]

#: The loop's return codes, by value.
STATUS_NAMES = ("ok", "budget", "stiff", "small_step", "diverged", "rhs_failed")

DOPRI_LOOP = r"""
#include <math.h>
#include <stdlib.h>
#include <string.h>

enum { DP_OK = 0, DP_BUDGET = 1, DP_STIFF = 2, DP_SMALL_STEP = 3, DP_DIVERGED = 4,
       DP_RHS_FAILED = 5 };

/* The step controller needs its factor to a few digits, not to an ulp: log2 and exp2 to
   about 0.5 % from the exponent bits and a quadratic in the mantissa (glibc's log and exp
   would sit on the chain from one step to the next). */
static double dp_log2(double x) {
  union { double d; unsigned long long u; } v = { x };
  double e = (double)((long long)((v.u >> 52) & 0x7ff) - 1023), mant;
  v.u = (v.u & 0x000fffffffffffffULL) | 0x3ff0000000000000ULL;
  mant = v.d;
  return e + (-0.34484843 * mant + 2.02466578) * mant - 1.67487759;
}

static double dp_exp2(double y) {
  union { double d; unsigned long long u; } v;
  double fl = floor(y), f = y - fl;
  v.d = 1.0 + f * (0.6565 + 0.344 * f);
  v.u += (unsigned long long)((long long)fl) << 52;
  return v.d;
}

typedef struct {
  const casadi_real* arg[@ARGS@];
  casadi_real* res[@RESS@];
  casadi_int iw[@IW@];
  casadi_real* w;
} dp_work;

static int dp_f(dp_work* d, const double* z, const double* p, double* out) {
  d->arg[0] = z; d->arg[1] = p; d->res[0] = out;
  return @RHS@(d->arg, d->res, d->iw, d->w, 0);
}

static int dp_inv(dp_work* d, const double* z, const double* p, double* inv, long col,
                  long stride) {
  double m[@NINV@ + 1];
  int k, r;
  d->arg[0] = z; d->arg[1] = p;
  for (k = 0; k < @NINV@; ++k) d->res[k] = m + k;
  r = @INV@(d->arg, d->res, d->iw, d->w, 0);
  for (k = 0; k < @NINV@; ++k) inv[k * stride + col] = m[k];
  return r;
}

/* opts: rtol, atol, h0 (<= 0: HINIT), max_steps per output interval, max steps in total,
   stiffness test (0/1), max_norm, hmax (<= 0: the span), stiff horizon (in steps).
   info: [0] samples written after t0, [1] t reached, [2] nfev, [3] accepted, [4] rejected,
   [5] h lambda at the stiffness stop, [6 .. 6+n) the state at t reached. */
CASADI_SYMBOL_EXPORT int @NAME@(const double* z0, const double* p, const double* grid,
                                long m, const double* opts, double* out, double* inv,
                                double* info) {
  enum { n = @N@ };
  const double rtol = opts[0], atol = opts[1];
  const long max_interval = (long)opts[3], max_total = (long)opts[4];
  const int stiff_test = opts[5] != 0.0;
  const double max_norm2 = opts[6] * opts[6], stiff_horizon = opts[8];
  const double a21 = 1.0 / 5, a31 = 3.0 / 40, a32 = 9.0 / 40, a41 = 44.0 / 45,
    a42 = -56.0 / 15, a43 = 32.0 / 9, a51 = 19372.0 / 6561, a52 = -25360.0 / 2187,
    a53 = 64448.0 / 6561, a54 = -212.0 / 729, a61 = 9017.0 / 3168, a62 = -355.0 / 33,
    a63 = 46732.0 / 5247, a64 = 49.0 / 176, a65 = -5103.0 / 18656, a71 = 35.0 / 384,
    a73 = 500.0 / 1113, a74 = 125.0 / 192, a75 = -2187.0 / 6784, a76 = 11.0 / 84,
    e1 = 71.0 / 57600, e3 = -71.0 / 16695, e4 = 71.0 / 1920, e5 = -17253.0 / 339200,
    e6 = 22.0 / 525, e7 = -1.0 / 40,
    d1 = -12715105075.0 / 11282082432.0, d3 = 87487479700.0 / 32700410799.0,
    d4 = -10690763975.0 / 1880347072.0, d5 = 701980252875.0 / 199316789632.0,
    d6 = -1453857185.0 / 822651844.0, d7 = 69997945.0 / 29380423.0;
  const double beta = 0.04, expo1 = 0.2 - 0.75 * beta, safe = 0.9;
  double y[n], y1[n], ys[n], k1[n], k2[n], k3[n], k4[n], k5[n], k6[n], k7[n];
  double r2[n], r3[n], r4[n], r5[n];
  double t = grid[0], tend = grid[m], h, hmax, lfacold = -13.287712379549449, hlamb = 0.0;
  long j = 1, nfev = 0, nacc = 0, nrej = 0, nstep = 0, since_out = 0;
  int reject = 0, iasti = 0, nonsti = 0, status = DP_OK, last, i;
  dp_work d;
  d.w = (casadi_real*)malloc(sizeof(casadi_real) * (@W@ + 1));
  if (!d.w) return DP_RHS_FAILED;
  memcpy(y, z0, sizeof y);
  hmax = opts[7] > 0 ? opts[7] : tend - t;
  if (dp_f(&d, y, p, k1) || dp_inv(&d, y, p, inv, 0, m + 1)) { status = DP_RHS_FAILED; goto done; }
  nfev = 1;
  h = opts[2];
  if (!(h > 0)) {  /* HINIT (Hairer & Wanner's dopri5.f), order 5 */
    double dnf = 0, dny = 0, der2 = 0, der12, h1;
    for (i = 0; i < n; ++i) {
      double sk = atol + rtol * fabs(y[i]);
      dnf += (k1[i] / sk) * (k1[i] / sk); dny += (y[i] / sk) * (y[i] / sk);
    }
    h = (dnf <= 1e-10 || dny <= 1e-10) ? 1e-6 : sqrt(dny / dnf) * 0.01;
    if (h > hmax) h = hmax;
    for (i = 0; i < n; ++i) y1[i] = y[i] + h * k1[i];
    if (dp_f(&d, y1, p, k2)) { status = DP_RHS_FAILED; goto done; }
    nfev++;
    for (i = 0; i < n; ++i) {
      double sk = atol + rtol * fabs(y[i]), q = (k2[i] - k1[i]) / sk;
      der2 += q * q;
    }
    der2 = sqrt(der2) / h;
    der12 = fmax(fabs(der2), sqrt(dnf));
    h1 = der12 <= 1e-15 ? fmax(1e-6, h * 1e-3) : pow(0.01 / der12, 0.2);
    h = fmin(fmin(100 * h, h1), hmax);
  }
  while (j <= m) {
    double err = 0, lerr, fac, hnew, tnew;
    if (nstep >= max_total || since_out >= max_interval) { status = DP_BUDGET; break; }
    if (0.1 * h <= fabs(t) * 2.220446049250313e-16 || h < 1e-300) { status = DP_SMALL_STEP; break; }
    last = t + 1.01 * h >= tend;
    if (last) h = tend - t;
    tnew = last ? tend : t + h;  /* the last step ends on tend exactly */
    nstep++; since_out++;
    /* each stage argument is (the part known a stage earlier) + (h a_{s,s-1}) k_{s-1}: the
       chain from one evaluation to the next is one multiply-add */
    for (i = 0; i < n; ++i) ys[i] = y[i] + (h * a21) * k1[i];
    if (dp_f(&d, ys, p, k2)) { status = DP_RHS_FAILED; break; }
    for (i = 0; i < n; ++i) ys[i] = (y[i] + h * (a31 * k1[i])) + (h * a32) * k2[i];
    if (dp_f(&d, ys, p, k3)) { status = DP_RHS_FAILED; break; }
    for (i = 0; i < n; ++i)
      ys[i] = (y[i] + h * (a41 * k1[i] + a42 * k2[i])) + (h * a43) * k3[i];
    if (dp_f(&d, ys, p, k4)) { status = DP_RHS_FAILED; break; }
    for (i = 0; i < n; ++i)
      ys[i] = (y[i] + h * (a51 * k1[i] + a52 * k2[i] + a53 * k3[i])) + (h * a54) * k4[i];
    if (dp_f(&d, ys, p, k5)) { status = DP_RHS_FAILED; break; }
    for (i = 0; i < n; ++i)
      ys[i] = (y[i] + h * (a61 * k1[i] + a62 * k2[i] + a63 * k3[i] + a64 * k4[i]))
              + (h * a65) * k5[i];
    if (dp_f(&d, ys, p, k6)) { status = DP_RHS_FAILED; break; }
    for (i = 0; i < n; ++i)
      y1[i] = (y[i] + h * (a71 * k1[i] + a73 * k3[i] + a74 * k4[i] + a75 * k5[i]))
              + (h * a76) * k6[i];
    if (dp_f(&d, y1, p, k7)) { status = DP_RHS_FAILED; break; }
    nfev += 6;
    for (i = 0; i < n; ++i) {
      double sk = atol + rtol * fmax(fabs(y[i]), fabs(y1[i]));
      double q = h * (e1 * k1[i] + e3 * k3[i] + e4 * k4[i] + e5 * k5[i] + e6 * k6[i]
                      + e7 * k7[i]) / sk;
      err += q * q;
    }
    err = sqrt(err / n);
    if (!(err <= 1e300)) {  /* a non-finite stage: retry with a much shorter step */
      h *= 0.1; reject = 1; nrej++; continue;
    }
    /* err^expo1 / facold^beta as one exp2 of log2s, clamped to the factors' range */
    lerr = dp_log2(fmax(err, 1e-300));
    if (err > 1.0) {
      hnew = h / fmin(5.0, dp_exp2(fmin(expo1 * lerr, 3.0)) / safe);
      reject = 1; if (nacc >= 1) nrej++;
      h = hnew; continue;
    }
    fac = fmax(0.1, fmin(5.0, dp_exp2(fmax(expo1 * lerr - beta * lfacold, -4.0)) / safe));
    hnew = h / fac;
    lfacold = fmax(lerr, -13.287712379549449);  /* log2(max(err, 1e-4)) */
    nacc++;
    /* the test every 64 accepted steps, and at every step once it has fired (as DOPRI5
       with NSTIFF = 64): it costs about a tenth of a step */
    if (stiff_test && (iasti > 0 || nacc % 64 == 1)) {
      double num = 0, den = 0;
      for (i = 0; i < n; ++i) {
        num += (k7[i] - k6[i]) * (k7[i] - k6[i]); den += (y1[i] - ys[i]) * (y1[i] - ys[i]);
      }
      if (den > 0) hlamb = h * sqrt(num / den);
      if (den > 0 && hlamb > 3.25) {
        nonsti = 0;
        /* stiff, and worth leaving: the rest at this step size would take many steps */
        if (++iasti >= 15 && tend - tnew > stiff_horizon * h) status = DP_STIFF;
      } else if (++nonsti == 6) iasti = 0;
    }
    if (j <= m && grid[j] <= tnew) {  /* dense output over [t, t + h] */
      for (i = 0; i < n; ++i) {
        double ydiff = y1[i] - y[i], bspl = h * k1[i] - ydiff;
        r2[i] = ydiff; r3[i] = bspl; r4[i] = ydiff - h * k7[i] - bspl;
        r5[i] = h * (d1 * k1[i] + d3 * k3[i] + d4 * k4[i] + d5 * k5[i] + d6 * k6[i]
                     + d7 * k7[i]);
      }
      while (j <= m && grid[j] <= tnew) {
        double th = (grid[j] - t) / h, th1 = 1.0 - th, nrm = 0, *row = out + (j - 1) * n;
        if (j == m) memcpy(row, y1, sizeof y1);
        else for (i = 0; i < n; ++i)
          row[i] = y[i] + th * (r2[i] + th1 * (r3[i] + th * (r4[i] + th1 * r5[i])));
        for (i = 0; i < n; ++i) nrm += row[i] * row[i];
        if (dp_inv(&d, row, p, inv, j, m + 1)) { status = DP_RHS_FAILED; break; }
        j++; since_out = 0;
        if (!(nrm <= max_norm2)) { status = DP_DIVERGED; break; }
      }
    }
    memcpy(y, y1, sizeof y1); memcpy(k1, k7, sizeof k7); t = tnew;
    if (status != DP_OK) break;
    if (hnew > hmax) hnew = hmax;
    if (reject) { hnew = fmin(hnew, h); reject = 0; }
    h = hnew;
  }
done:
  free(d.w);
  info[0] = (double)(j - 1); info[1] = t; info[2] = (double)nfev; info[3] = (double)nacc;
  info[4] = (double)nrej; info[5] = hlamb;
  memcpy(info + 6, y, sizeof y);
  return status;
}
"""
