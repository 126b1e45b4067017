#!/usr/bin/env python3
"""Independent high-precision golden reference generator.

Writes CSV reference tables into core/tests/golden/ for

  * W0       principal Lambert W,           columns x,w
  * omega    Wright omega, omega(s)=W0(e^s), columns s,w
  * inverse  inverse of the transmittance kernel in tau, columns y,gamma,tau
  * kernel   f(tau,g) = g e^-tau + (1-g) max(0, 1 - tau/2), columns tau,gamma,t

for f64 and f32 inputs (plus inverse_domain.csv with out-of-domain f64 inputs).

Inputs are exact binary floats of the target type, printed as the shortest
decimal string that round-trips in that type (checked exactly for every row).
References are the exact mathematical values for those inputs, evaluated with
mpmath at >= 130 significant digits (more where cancellation demands it),
verified by residuals / independent second methods, and printed with 40
significant digits (or the literal strings inf / nan).

Usage (from the repository root):   python3 tools/golden/gen_golden.py
Deterministic: every random sample uses a fixed seed.  Requires mpmath, numpy.
"""

import math
import os
import struct
import sys
import time
from fractions import Fraction
from multiprocessing import Pool

import mpmath
import numpy as np
from mpmath import mp, mpf

DPS = 130            # base working precision, decimal digits
OUT_DIGITS = 40      # significant digits written
ACC = 50             # verified relative accuracy (digits) demanded of every reference
INV_RES = mpf(10) ** -60   # inverse residual bound: |f(tau)-y| <= 1e-60 * y
NPROC = 2
CHUNK = 64

HERE = os.path.dirname(os.path.abspath(__file__))
REPO = os.path.abspath(os.path.join(HERE, "..", ".."))
OUT = os.path.join(REPO, "core", "tests", "golden")


class VerificationError(RuntimeError):
    pass


# ----------------------------------------------------------------------------
# Float types
# ----------------------------------------------------------------------------
class FT:
    def __init__(self, name, dtype, p):
        fi = np.finfo(dtype)
        self.name = name
        self.dtype = dtype
        self.p = p                                   # significand bits (53 / 24)
        self.max = float(fi.max)
        self.min_sub = float(fi.smallest_subnormal)
        self.min_normal = float(fi.smallest_normal)
        self.emin_sub = int(round(math.log2(self.min_sub)))    # -1074 / -149
        self.emin = int(round(math.log2(self.min_normal)))     # -1022 / -126
        self.log2max = math.log2(self.max)

    def r(self, v):
        """Round a Python float (f64) to this type (single rounding)."""
        return float(self.dtype(v))

    def up(self, v):
        with np.errstate(over="ignore"):
            return float(np.nextafter(self.dtype(v), self.dtype(np.inf)))

    def down(self, v):
        with np.errstate(over="ignore"):
            return float(np.nextafter(self.dtype(v), self.dtype(-np.inf)))

    def key(self, v):
        return struct.pack("<d", v) if self.name == "f64" else struct.pack("<f", v)

    def fmt(self, v):
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        if self.name == "f64":
            return repr(v)
        return str(np.float32(v))   # numpy: shortest digits that round-trip in f32

    def nearest(self, X):
        """Nearest value of this type to the mpf X (exact comparison)."""
        c = self.r(float(X))
        if math.isinf(c):
            return c
        best, bd = c, abs(mpf(c) - X)
        for cand in (self.up(c), self.down(c)):
            if math.isinf(cand):
                continue
            d = abs(mpf(cand) - X)
            if d < bd:
                best, bd = cand, d
        return best

    def lsb_even(self, v):
        if self.name == "f64":
            return struct.unpack("<Q", struct.pack("<d", v))[0] & 1 == 0
        return struct.unpack("<I", struct.pack("<f", v))[0] & 1 == 0

    def check_roundtrip(self, s, v):
        """Exactly verify that decimal string s parses (round-to-nearest-even in
        this type) to the identical bits of v."""
        if math.isnan(v):
            if s != "nan":
                raise VerificationError("nan formatting %r" % s)
            return
        if math.isinf(v):
            if float(s) != v:
                raise VerificationError("inf formatting %r" % s)
            return
        if s.startswith("-") != (math.copysign(1.0, v) < 0):
            raise VerificationError("sign lost in %r" % s)
        if self.name == "f64":
            # Python's float() is correctly rounded.
            if struct.pack("<d", float(s)) != struct.pack("<d", v):
                raise VerificationError("f64 round trip %r -> %r" % (s, v))
            return
        D, V = Fraction(s), Fraction(v)
        if D == V:
            return
        up, dn = self.up(v), self.down(v)
        U = Fraction(up) if not math.isinf(up) else V + (V - Fraction(dn))
        L = Fraction(dn) if not math.isinf(dn) else V - (Fraction(up) - V)
        if D > V:
            ok = (D - V < U - D) or (D - V == U - D and self.lsb_even(v))
        else:
            ok = (V - D < D - L) or (V - D == D - L and self.lsb_even(v))
        if not ok:
            raise VerificationError("f32 round trip %r does not parse to %r" % (s, v))


F64 = FT("f64", np.float64, 53)
F32 = FT("f32", np.float32, 24)


def fmt_ref(v):
    """Reference value -> string with OUT_DIGITS significant digits."""
    if isinstance(v, str):
        return v
    return mp.nstr(v, OUT_DIGITS)


# ----------------------------------------------------------------------------
# High-precision mathematics (run inside worker processes)
# ----------------------------------------------------------------------------
def omega_hp(S, dps):
    """Wright omega: the w > 0 with w + ln w = S, by safeguarded Newton."""
    with mp.workdps(dps + 10):
        S = mpf(S)
        if S < -2:
            w = mp.exp(S)
        elif S > 2:
            w = S - mp.log(S)
        else:
            w = mp.lambertw(mp.exp(S)).real
        tol = mpf(10) ** (-(dps + 3))
        for _ in range(400):
            h = w + mp.log(w) - S
            wn = w - h / (1 + 1 / w)
            if wn <= 0:
                wn = w / 2
            if abs(wn - w) <= tol * wn:
                w = wn
                break
            w = wn
        else:
            raise VerificationError("omega Newton did not converge for s=%s" % S)
        return +w


def _rel_close(a, b, digits):
    return abs(a - b) <= abs(b) * mpf(10) ** (-digits)


def w0_value(x):
    X = mpf(x)
    if X == 0:
        return mpf(0)
    with mp.workdps(DPS):
        w = mp.lambertw(X)
        if isinstance(w, mpmath.mpc):
            if abs(w.imag) > mpf(10) ** (-DPS + 5) * (1 + abs(w.real)):
                raise VerificationError("complex W0 for x=%r" % x)
            w = w.real
    with mp.workdps(DPS + 30):
        # branch check: W0 >= -1 (distinguishes W0 from W_{-1} near -1/e)
        if not (w > -1):
            raise VerificationError("W0 branch check failed x=%r" % x)
        if X < 0 and not (w < 0):
            raise VerificationError("W0 sign check failed x=%r" % x)
        ew = mp.exp(w)
        res = w * ew - X
        if abs(res) > abs(X) * mpf(10) ** (-(DPS - 15)):
            raise VerificationError("W0 residual x=%r" % x)
        err = abs(res / (ew * (1 + w)))          # first-order error in w
        if err > abs(w) * mpf(10) ** (-ACC):
            raise VerificationError("W0 error estimate x=%r" % x)
        if X > 0:
            # independent route: W0(x) = omega(ln x)
            w2 = omega_hp(mp.log(X), DPS)
            if not _rel_close(w2, w, ACC):
                raise VerificationError("W0 vs omega(ln x) x=%r" % x)
    return w


def omega_value(s):
    S = mpf(s)
    w = omega_hp(S, DPS)
    with mp.workdps(DPS + 30):
        res = w + mp.log(w) - S
        if abs(res) > max(1, abs(S)) * mpf(10) ** (-(DPS - 15)):
            raise VerificationError("omega residual s=%r" % s)
        err = abs(res) / (1 + 1 / w)
        if err > w * mpf(10) ** (-ACC):
            raise VerificationError("omega error estimate s=%r" % s)
    if abs(S) <= 1000:
        # independent route through mpmath's Lambert W
        with mp.workdps(DPS):
            w2 = mp.lambertw(mp.exp(S)).real
        if not _rel_close(w2, w, ACC):
            raise VerificationError("omega vs lambertw(exp(s)) s=%r" % s)
    return w


def kernel_hp(Tau, G, dps):
    with mp.workdps(dps):
        return G * mp.exp(-Tau) + (1 - G) * max(mpf(0), 1 - Tau / 2)


def kernel_value(tau, g):
    if math.isinf(tau):
        return mpf(0)
    Tau, G = mpf(tau), mpf(g)
    t1 = kernel_hp(Tau, G, DPS)
    t2 = kernel_hp(Tau, G, DPS + 40)
    if t1 == 0 and t2 == 0:
        return t2
    with mp.workdps(DPS + 40):
        if not _rel_close(t1, t2, ACC):
            raise VerificationError("kernel precision check tau=%r g=%r" % (tau, g))
    return t2


def _newton_linear(Y, G, dps):
    """Root in [0,2] of F(t) = G e^-t + (1-G)(1-t/2) - Y (convex, decreasing):
    Newton from t=0 converges monotonically from the left."""
    with mp.workdps(dps + 10):
        omg = 1 - G
        t = mpf(0)
        tol = mpf(10) ** (-dps)
        for _ in range(300):
            e = G * mp.exp(-t)
            F = e + omg * (1 - t / 2) - Y
            dF = -(e + omg / 2)
            tn = t - F / dF
            if abs(tn - t) <= tol * abs(tn):
                return +tn
            t = tn
    return None


def _bisect_linear(Y, G, dps):
    with mp.workdps(dps + 10):
        lo, hi = mpf(0), mpf(2)
        omg = 1 - G
        for _ in range(int(dps * 3.33) + 40):
            mid = (lo + hi) / 2
            F = G * mp.exp(-mid) + omg * (1 - mid / 2) - Y
            if F > 0:
                lo = mid
            else:
                hi = mid
        return (lo + hi) / 2


def _closed_form_linear(Y, G, dps, tau_est):
    """tau = A + W0(B e^-A) = A + omega(ln B - A), extra digits for cancellation."""
    if G == 1:
        with mp.workdps(dps):
            return -mp.log(Y)
    if G == 0:
        with mp.workdps(dps):
            return 2 * (1 - Y)
    omg = mp.fsub(1, G, exact=True)
    num = mp.fsub(omg, Y, exact=True)       # 1 - g - y exactly
    with mp.workdps(30):
        A = 2 * num / omg
        s = mp.log(2 * G / omg) - A
        big = max(mpf(1), abs(A), abs(s))
        extra = int(mp.ceil(mp.log10(big / tau_est))) if tau_est > 0 else 0
    d2 = dps + 10 + max(0, extra)
    with mp.workdps(d2):
        A = 2 * num / omg
        s = mp.log(2 * G / omg) - A
        w = omega_hp(s, d2)
        return A + w


def inverse_value(y, g):
    Y, G = mpf(y), mpf(g)
    if Y == 1:
        return mpf(0)
    if Y == 0:
        return mpf(2) if G == 0 else "inf"
    with mp.workdps(DPS + 20):
        logreg = G > 0 and Y <= G * mp.exp(-2)
    if logreg:
        dps = DPS
        with mp.workdps(dps):
            tau = mp.log(G) - mp.log(Y)
    else:
        # resolving f(tau) to 1e-60*y near tau ~ 2 needs ~ -log10(y) extra digits
        dps = DPS + max(0, int(math.ceil(-math.log10(y))))
        tau = _newton_linear(Y, G, dps)
        if tau is None:
            tau = _bisect_linear(Y, G, dps)
        tau_cf = _closed_form_linear(Y, G, dps, tau)
        with mp.workdps(dps):
            if not _rel_close(tau_cf, tau, ACC):
                raise VerificationError("inverse closed form vs Newton y=%r g=%r" % (y, g))
    # residual verification with the full kernel (including the max())
    with mp.workdps(dps + 20):
        e = G * mp.exp(-tau)
        f = e + (1 - G) * max(mpf(0), 1 - tau / 2)
        res = abs(f - Y)
        if res > INV_RES * Y:
            # one refinement attempt at doubled precision
            if logreg:
                raise VerificationError("inverse residual (log) y=%r g=%r" % (y, g))
            tau = _bisect_linear(Y, G, 2 * dps)
            e = G * mp.exp(-tau)
            f = e + (1 - G) * max(mpf(0), 1 - tau / 2)
            res = abs(f - Y)
            if res > INV_RES * Y:
                raise VerificationError("inverse residual y=%r g=%r" % (y, g))
        fp = e + ((1 - G) / 2 if tau < 2 else 0)
        if fp > 0 and res / fp > tau * mpf(10) ** (-ACC):
            raise VerificationError("inverse error estimate y=%r g=%r" % (y, g))
    return tau


def _worker_init():
    mp.dps = DPS


def _job(task):
    kind, args = task
    if kind == "w0":
        v = w0_value(*args)
    elif kind == "omega":
        v = omega_value(*args)
    elif kind == "inverse":
        v = inverse_value(*args)
    elif kind == "kernel":
        v = kernel_value(*args)
    else:
        raise ValueError(kind)
    return fmt_ref(v)


# ----------------------------------------------------------------------------
# Input sets
# ----------------------------------------------------------------------------
def _finite(vs):
    return [v for v in vs if not (math.isnan(v) or math.isinf(v))]


def neg_inv_e(T):
    with mp.workdps(DPS):
        m = -1 / mp.e
        x0 = T.nearest(m)
        return x0, bool(mpf(x0) < m), m


def w0_inputs(T, seed):
    rng = np.random.default_rng(seed)
    big = T.name == "f64"
    xs = []
    specials = {}                                    # key -> fixed reference string
    xs += [0.0, -0.0]
    specials[T.key(-0.0)] = "-0.0"
    ms = T.min_sub
    xs += [ms, -ms, 2 * ms, -2 * ms, 3 * ms, -3 * ms, T.min_normal, -T.min_normal,
           T.down(T.min_normal), -T.down(T.min_normal)]
    # log-spaced subnormals, both signs
    for e in np.linspace(T.emin_sub, T.emin, 300 if big else 200):
        v = T.r(2.0 ** e)
        xs += [v, -v]
    # tiny |x|, both signs
    lo = -300 if big else -38
    for e in np.linspace(lo, -5, 1500 if big else 700):
        v = T.r(10.0 ** e)
        xs += [v, -v]
    # branch point
    x0, below, m = neg_inv_e(T)
    if below:
        specials[T.key(x0)] = "-1.0"                 # project convention
        specials[T.key(T.down(x0))] = "nan"          # below the domain
        xs += [x0, T.down(x0)]
        start = x0
    else:
        xs += [x0]
        specials[T.key(T.down(x0))] = "nan"
        xs += [T.down(x0)]
        start = x0
    v = start
    for _ in range(200):
        v = T.up(v)
        xs.append(v)
    with mp.workdps(DPS):
        for k in range(1, T.p):
            for i in range(8):
                c = T.nearest(m + mpf(2) ** -k * (1 + mpf(i) / 8))
                if mpf(c) > m:
                    xs.append(c)
    # uniform on [-1/e, 0)
    u = rng.uniform(float(m), 0.0, 3000 if big else 2000)
    with mp.workdps(DPS):
        xs += [c for c in (T.r(x) for x in u) if mpf(c) > m and c < 0]
    # log-uniform on (0, max]
    e = rng.uniform(T.emin_sub, T.log2max, 5000 if big else 3000)
    xs += _finite([T.r(2.0 ** x) for x in e])
    # largest finite floats
    v = T.max
    for _ in range(20):
        xs.append(v)
        v = T.down(v)
    xs += ([1e300, 1e305, 1e307, 1.7e308] if big else [1e30, 1e35, 1e38, 3.4e38])
    # a few landmarks
    with mp.workdps(DPS):
        xs += [1.0, 2.0, 10.0, 100.0, -0.25, -0.3, -0.1, 0.5, T.nearest(mp.e), -T.nearest(mp.exp(-2))]
    xs = [T.r(x) for x in xs]
    return xs, specials


def omega_inputs(T, seed):
    rng = np.random.default_rng(seed)
    big = T.name == "f64"
    smin = -800.0 if big else -110.0
    ss = [0.0, 1.0, -1.0, 2.0, -2.0, T.min_sub, -T.min_sub, T.min_normal, -T.min_normal]
    for e in np.linspace(T.emin_sub, T.emin, 20):
        v = T.r(2.0 ** e)
        ss += [v, -v]
    # dense near 0
    ss += [T.r(x) for x in rng.uniform(-20, 20, 3000 if big else 2000)]
    # log-spaced positive up to max, negative down to smin
    ss += _finite([T.r(2.0 ** x) for x in rng.uniform(T.emin_sub, T.log2max, 2500 if big else 1500)])
    ss += [T.r(-(2.0 ** x)) for x in rng.uniform(T.emin_sub, math.log2(-smin), 2000 if big else 1200)]
    # underflow region: result subnormal / zero in the target type
    if big:
        ss += [T.r(x) for x in rng.uniform(-800, -700, 1000)]
        ss += [T.r(x) for x in rng.uniform(-750, -740, 300)]
        ss += [float(k) for k in range(-800, 801, 10)]
    else:
        ss += [T.r(x) for x in rng.uniform(-110, -80, 800)]
        ss += [T.r(x) for x in rng.uniform(-105, -100, 200)]
        ss += [float(k) for k in range(-110, 111, 2)]
    ss.append(smin)
    # top of the float range
    v = T.max
    for _ in range(10):
        ss.append(v)
        v = T.down(v)
    if big:
        ss += [1e10, 1e20, 1e50, 1e100, 1e200, 1e300, 1e305, 1e307, 1.7e308]
    else:
        ss += [1e10, 1e20, 1e30, 1e33, 1e35, 1e37, 1e38, 3e38, 3.4e38]
    ss = [T.r(x) for x in ss if x >= smin]
    return ss


def kernel_inputs(T, seed):
    rng = np.random.default_rng(seed)
    big = T.name == "f64"
    tmax = 800.0 if big else 110.0
    taus = [0.0, T.min_sub, 2 * T.min_sub, T.min_normal]
    taus += [T.r(2.0 ** e) for e in np.linspace(T.emin_sub, T.emin, 10)]
    taus += [T.r(10.0 ** e) for e in np.linspace(-40, math.log10(tmax), 250 if big else 180)]
    v_up = v_dn = 2.0
    for _ in range(10):
        v_up, v_dn = T.up(v_up), T.down(v_dn)
        taus += [v_up, v_dn]
    for k in range(1, T.p):
        taus += [T.r(2.0 + 2.0 ** -k), T.r(2.0 - 2.0 ** -k)]
    taus += [2.0, 1.0, 3.0, 4.0, 5.0, 10.0, 20.0, 50.0, 100.0, tmax]
    taus += ([700.0, 709.0, 745.0, 746.0, 750.0] if big else [87.0, 88.0, 103.0, 104.0, 105.0])
    taus.append(math.inf)
    gam = [0.0, 1.0, T.min_sub, T.min_normal, 0.5, 0.25, 0.75, 1e-3, T.down(1.0)]
    for k in ([1, 2, 10, 24, 52] if big else [1, 2, 10, 23]):
        gam.append(T.r(1.0 - 2.0 ** -k))
    for k in ([10, 24, 52, 100, 1000] if big else [10, 23, 60, 120]):
        gam.append(T.r(2.0 ** -k))
    gam += [T.r(x) for x in rng.uniform(0, 1, 8)]
    pairs = [(t, g) for t in taus for g in gam]
    n = 2500 if big else 1500
    rt = rng.uniform(math.log10(1e-40), math.log10(tmax), n)
    rg = rng.uniform(0, 1, n)
    pairs += [(T.r(10.0 ** a), T.r(b)) for a, b in zip(rt, rg)]
    # uniform tau in [0, 3] around the kink
    rt = rng.uniform(0, 3, n // 2)
    rg = rng.uniform(0, 1, n // 2)
    pairs += [(T.r(a), T.r(b)) for a, b in zip(rt, rg)]
    return [(T.r(t), T.r(g)) for t, g in pairs]


def inverse_inputs(T, seed):
    rng = np.random.default_rng(seed)
    big = T.name == "f64"
    P = T.p
    one_dn = T.down(1.0)
    pairs = []
    e2 = mp.exp(-2)

    def kink_ys(g, js=None, m_range=(-1, 1), ulps=2):
        G = mpf(g)
        c = T.nearest(G * e2)
        out = []
        if c > 0:
            out.append(c)
            a = b = c
            for _ in range(ulps):
                a, b = T.up(a), T.down(b)
                out += [a, b]
        for j in (js or []):
            for mm in m_range:
                if mm == 0:
                    continue
                out.append(T.nearest(G * e2 * (1 + mm * mpf(2) ** -j)))
        return out

    with mp.workdps(DPS):
        # 1. random dense sweep
        n = 6000 if big else 4000
        ly = rng.uniform(T.emin_sub, 0, n)
        gg = rng.uniform(0, 1, n)
        pairs += [(T.r(2.0 ** a), T.r(b)) for a, b in zip(ly, gg)]

        # generic y list
        if big:
            ygen = [0.0, T.min_sub, 3 * T.min_sub, 1e-310, T.min_normal, 1e-300, 1e-200, 1e-100,
                    1e-30, 1e-10]
        else:
            ygen = [0.0, T.min_sub, 3 * T.min_sub, 1e-40, T.min_normal, 1e-30, 1e-20, 1e-10]
        ygen += [1e-5, 1e-3, 0.01, 0.05, 0.1, 0.125, 0.13, 0.135, 0.14, 0.2, 0.3, 0.5, 0.7,
                 0.9, 0.99, 1 - 2.0 ** -10, 1 - 2.0 ** -20, one_dn, 1.0]
        if big:
            ygen += [1 - 2.0 ** -30, 1 - 2.0 ** -45]
        ygen = [T.r(v) for v in ygen]
        js_all = [j for j in (1, 2, 3, 4, 6, 8, 10, 12, 16, 20, 23, 24, 28, 32, 36, 40, 44, 48, 50, 52, 53)
                  if j <= P]

        # 2. gamma near 1
        gnear1 = [T.r(1 - 2.0 ** -k) for k in range(1, P)] + [one_dn]
        for g in gnear1:
            for y in ygen + kink_ys(g, js=[1, 3, 6, 10, 16, 20, 30, 40, 50][: (9 if big else 6)]):
                pairs.append((y, g))

        # 3. gamma near 0 (incl. subnormal gamma) and gamma = 0
        ks = set(range(1, 64)) | set(range(64, -T.emin_sub + 1, 10 if big else 4))
        ks |= {-T.emin - 1, -T.emin, -T.emin + 1, -T.emin + 2}
        ks |= set(range(-T.emin_sub - 4, -T.emin_sub + 1))
        gnear0 = [0.0] + [T.r(2.0 ** -k) for k in sorted(ks)]
        gnear0 += [3 * T.min_sub, 7 * T.min_sub, T.down(T.min_normal)]
        y0 = [T.min_sub, 2 * T.min_sub, T.min_normal, 0.0, 1.0, one_dn, T.r(1e-20), 1e-5, 0.01,
              0.1, 0.5, 0.9]
        y0 += [1e-300, 1e-200] if big else [1e-38, 1e-30]
        y0 = [T.r(v) for v in y0]
        for g in gnear0:
            for y in y0 + kink_ys(g, js=[1, 10], ulps=1):
                pairs.append((y, g))

        # 4. y near 1
        ys1 = []
        v = 1.0
        for _ in range(50):
            v = T.down(v)
            ys1.append(v)
        ys1 += [T.r(1 - 2.0 ** -j) for j in range(1, P + 1)]
        gs1 = [0.0, 1.0, 0.5, T.r(2.0 ** -10), T.r(1 - 2.0 ** -10), one_dn, T.min_sub, 0.3, 0.9,
               T.r(0.999), 1e-3]
        gs1 += [T.r(x) for x in rng.uniform(0, 1, 5)]
        gs1 = [T.r(g) for g in gs1]
        for g in gs1:
            for y in ys1:
                pairs.append((y, g))

        # 5. the kink y ~ g e^-2, both regimes
        gk = [T.r(x) for x in rng.uniform(0, 1, 24)]
        gk += [1.0, 0.5, 0.25, T.r(0.1), T.r(0.9), T.r(1 - 2.0 ** -20), one_dn, T.r(2.0 ** -20),
               T.r(2.0 ** -100 if big else 2.0 ** -60)]
        for g in gk:
            pairs += [(y, g) for y in kink_ys(g, js=js_all, m_range=range(-4, 5), ulps=4)]

        # 6. subnormal y: random gamma (log regime) and gamma ~ y (linear regime)
        n = 400 if big else 300
        ly = rng.uniform(T.emin_sub, T.emin, n)
        gg = rng.uniform(0, 1, n)
        pairs += [(T.r(2.0 ** a), T.r(b)) for a, b in zip(ly, gg)]
        fac = rng.uniform(0.5, 20, n)
        for a, b in zip(ly, fac):
            y = T.r(2.0 ** a)
            pairs.append((y, T.r(y * b)))

        # 7. y = 0 and y = 1 with many gamma
        gmany = [0.0, 1.0, T.min_sub, T.min_normal, one_dn] + [T.r(x) for x in rng.uniform(0, 1, 45)]
        for g in gmany:
            pairs += [(0.0, g), (1.0, g)]

        # 8. gamma = 0 and gamma = 1 exactly with many y
        ymany = [T.r(2.0 ** a) for a in rng.uniform(T.emin_sub, 0, 300)]
        ymany += [T.r(x) for x in rng.uniform(0, 1, 100)] + ygen + [T.nearest(mp.exp(-1)), T.nearest(e2)]
        for y in ymany:
            pairs += [(y, 0.0), (y, 1.0)]

    pairs = [(T.r(y), T.r(g)) for y, g in pairs]
    return [(y, g) for y, g in pairs if 0.0 <= y <= 1.0 and 0.0 <= g <= 1.0]


def domain_inputs():
    T = F64
    nan, inf = math.nan, math.inf
    ybad = [T.up(1.0), 1.5, 2.0, 1e300, inf, -T.min_sub, -1e-300, -0.5, -1.0, -inf, nan]
    gbad = [-T.min_sub, -1e-300, -0.5, -1.0, -inf, T.up(1.0), 2.0, inf, nan]
    ok = [0.0, 0.5, 1.0, T.min_sub]
    pairs = [(y, g) for y in ybad for g in ok]
    pairs += [(y, g) for y in ok for g in gbad]
    pairs += [(y, g) for y in ybad for g in gbad]
    return pairs


# ----------------------------------------------------------------------------
# Driver
# ----------------------------------------------------------------------------
def dedupe(items, keyf):
    seen, out = set(), []
    for it in items:
        k = keyf(it)
        if k not in seen:
            seen.add(k)
            out.append(it)
    return out


def write_csv(path, comment, header, rows):
    with open(path, "w", newline="\n") as fh:
        fh.write("# " + comment + "\n")
        fh.write(header + "\n")
        for r in rows:
            fh.write(",".join(r) + "\n")


def common_note(T):
    return ("inputs are exact %s values written as shortest round-trip decimals; "
            "reference = exact value for those inputs, mpmath %s at >=%d digits, "
            "printed to %d significant digits; generated by tools/golden/gen_golden.py"
            % (T.name, mpmath.__version__, DPS, OUT_DIGITS))


def run(pool, tasks):
    return pool.map(_job, tasks, chunksize=CHUNK)


def main():
    t_start = time.time()
    mp.dps = DPS
    os.makedirs(OUT, exist_ok=True)
    summary = []

    with Pool(NPROC, initializer=_worker_init) as pool:
        for T, seed in ((F64, 1001), (F32, 2001)):
            # ---------------- W0 ----------------
            t0 = time.time()
            xs, specials = w0_inputs(T, seed)
            xs = dedupe(xs, T.key)
            xs.sort(key=lambda v: (v, math.copysign(1.0, v)))
            todo = [x for x in xs if T.key(x) not in specials]
            res = dict(zip((T.key(x) for x in todo), run(pool, [("w0", (x,)) for x in todo])))
            res.update(specials)
            rows = []
            for x in xs:
                s = T.fmt(x)
                T.check_roundtrip(s, x)
                rows.append((s, res[T.key(x)]))
            x0, below, _ = neg_inv_e(T)
            name = "w0_%s.csv" % T.name
            write_csv(os.path.join(OUT, name),
                      "Principal Lambert W0(x) reference; verified by residual |w e^w - x|, "
                      "branch check w>=-1 and (x>0) omega(ln x); convention: x=%s (nearest %s to -1/e, "
                      "just below it) -> -1, x=%s (next below) -> nan, -0.0 -> -0.0; %s"
                      % (T.fmt(x0), T.name, T.fmt(T.down(x0)), common_note(T)),
                      "x,w", rows)
            summary.append((name, len(rows), time.time() - t0))

            # ---------------- omega ----------------
            t0 = time.time()
            ss = dedupe(omega_inputs(T, seed + 1), T.key)
            ss.sort()
            out = run(pool, [("omega", (s,)) for s in ss])
            rows = []
            for s_, w in zip(ss, out):
                s = T.fmt(s_)
                T.check_roundtrip(s, s_)
                rows.append((s, w))
            name = "omega_%s.csv" % T.name
            write_csv(os.path.join(OUT, name),
                      "Wright omega(s) = W0(exp(s)) (solution of w + ln w = s) reference; Newton at high "
                      "precision, verified by residual w + ln w - s and (|s|<=1000) mpmath lambertw(exp(s)); "
                      "values below the %s range are still written exactly; %s" % (T.name, common_note(T)),
                      "s,w", rows)
            summary.append((name, len(rows), time.time() - t0))

            # ---------------- inverse ----------------
            t0 = time.time()
            pairs = dedupe(inverse_inputs(T, seed + 2), lambda p: (T.key(p[0]), T.key(p[1])))
            out = run(pool, [("inverse", p) for p in pairs])
            rows = []
            for (y, g), tau in zip(pairs, out):
                sy, sg = T.fmt(y), T.fmt(g)
                T.check_roundtrip(sy, y)
                T.check_roundtrip(sg, g)
                rows.append((sy, sg, tau))
            name = "inverse_%s.csv" % T.name
            write_csv(os.path.join(OUT, name),
                      "Inverse in tau of f(tau,g)=g e^-tau+(1-g)max(0,1-tau/2): tau with f(tau,gamma)=y; "
                      "y<=g e^-2: ln(g/y); else Newton, cross-checked against A+W0(B e^-A) and verified "
                      "|f(tau)-y|<=1e-60*y; y=0 -> 2 (g=0) or inf, y=1 -> 0; %s" % common_note(T),
                      "y,gamma,tau", rows)
            summary.append((name, len(rows), time.time() - t0))

            # ---------------- kernel ----------------
            t0 = time.time()
            pairs = dedupe(kernel_inputs(T, seed + 3), lambda p: (T.key(p[0]), T.key(p[1])))
            out = run(pool, [("kernel", p) for p in pairs])
            rows = []
            for (tau, g), t in zip(pairs, out):
                st, sg = T.fmt(tau), T.fmt(g)
                T.check_roundtrip(st, tau)
                T.check_roundtrip(sg, g)
                rows.append((st, sg, t))
            name = "kernel_%s.csv" % T.name
            write_csv(os.path.join(OUT, name),
                      "Kernel t=f(tau,gamma)=gamma e^-tau+(1-gamma)max(0,1-tau/2) reference (tau=inf -> 0; "
                      "values below the %s range written exactly); checked at two precisions; %s"
                      % (T.name, common_note(T)),
                      "tau,gamma,t", rows)
            summary.append((name, len(rows), time.time() - t0))

    # ---------------- inverse domain ----------------
    rows = []
    for y, g in dedupe(domain_inputs(), lambda p: (F64.key(p[0]), F64.key(p[1]))):
        sy, sg = F64.fmt(y), F64.fmt(g)
        F64.check_roundtrip(sy, y)
        F64.check_roundtrip(sg, g)
        rows.append((sy, sg, "nan"))
    write_csv(os.path.join(OUT, "inverse_domain.csv"),
              "Inverse kernel out-of-domain inputs (y outside [0,1] or nan/inf, gamma outside [0,1] or nan); "
              "expected tau = nan for every row; f64 inputs; generated by tools/golden/gen_golden.py",
              "y,gamma,tau", rows)
    summary.append(("inverse_domain.csv", len(rows), 0.0))

    total = 0
    for name, n, dt in summary:
        sz = os.path.getsize(os.path.join(OUT, name))
        total += sz
        print("%-20s %6d rows %9d bytes %7.1f s" % (name, n, sz, dt))
    print("total %d bytes, %.1f s" % (total, time.time() - t_start))


if __name__ == "__main__":
    sys.exit(main())
