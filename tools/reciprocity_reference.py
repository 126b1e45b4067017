#!/usr/bin/env python3
"""Golden values of the two-voxel reciprocity test (the seed's Fig. 1), independent of the Rust code.

Two adjacent voxels of unit length, voxel i with extinction s_i and mode g_i. The telescoping
model steps T' = f(f^-1(T, g_i) + s_i, g_i) from T = 1:
    T(a->b): voxel 0, then voxel 1;    T(b->a): voxel 1, then voxel 0.
Kernel f(tau, g) = g e^-tau + (1-g) max(0, 1 - tau/2). The inverse is the closed form with the
principal Lambert W (mpmath.lambertw), not the Rust code's rational guess and refinement:
    g = 1: -ln y;   g = 0: 2 (1 - y);   y <= g e^-2 (tail): ln(g / y);
    otherwise A = 2 (1-g-y)/(1-g), B = 2g/(1-g), tau = A + W0(B e^-A).
Every inverse is checked by its residual |f(tau) - y|, and every golden value by a second
evaluation with findroot in place of the closed form.

Inputs are the exact binary f64 values of the printed decimals (gamma = 0.1 is the double
nearest 0.1, as in the Rust test). Output: Rust tuple literals (g0, g1, s0, s1, T(a->b), T(b->a)),
the references rounded to the nearest f64 and written as the shortest decimal that round-trips,
to paste into measure/src/reciprocity.rs.

Usage (from the repository root): python3 tools/reciprocity_reference.py   (mpmath; deterministic)
"""

import mpmath
from mpmath import mp, mpf

mp.dps = 60


def f(tau, g):
    return g * mpmath.exp(-tau) + (1 - g) * max(mpf(0), 1 - tau / 2)


def f_inv_closed(y, g):
    if y == 0:
        return mpf(2) if g == 0 else mpmath.inf
    if g == 1:
        return -mpmath.log(y)
    if g == 0:
        return 2 * (1 - y)
    if y <= g * mpmath.exp(-2):
        return mpmath.log(g / y)
    a = 2 * (1 - g - y) / (1 - g)
    b = 2 * g / (1 - g)
    return a + mpmath.lambertw(b * mpmath.exp(-a)).real


def f_inv_root(y, g):
    """The same inverse by bisection on the monotone kernel (no closed form)."""
    if y == 0:
        return mpf(2) if g == 0 else mpmath.inf
    lo, hi = mpf(0), mpf(1)
    while f(hi, g) > y:
        hi *= 2
    for _ in range(400):
        mid = (lo + hi) / 2
        if f(mid, g) > y:
            lo = mid
        else:
            hi = mid
    return (lo + hi) / 2


def step(t, s, g, inv):
    if t == 0:
        return mpf(0)
    tau = inv(t, g)
    if t > 0 and tau != mpmath.inf:
        assert abs(f(tau, g) - t) <= mpf(10) ** -50 * t, (t, g)
    return f(tau + s, g)


def both_ways(s0, s1, g0, g1, inv):
    ab = step(step(mpf(1), s0, g0, inv), s1, g1, inv)
    ba = step(step(mpf(1), s1, g1, inv), s0, g0, inv)
    return ab, ba


POINTS = [
    (0.5, 0.5),
    (1.0, 2.0),
    (2.0, 1.0),
    (0.25, 3.0),
    (3.0, 0.25),
    (1.0, 4.0),    # T after voxel 1 (0.5 e^-4 + ...) on the tail branch of gamma_0 = 0.1
    (4.0, 4.0),
    (1.5, 0.75),
    (4.0, 1.0),
    (0.05, 0.05),
]

PAIRS = [(0.1, 0.5), (0.0, 1.0)]


def main():
    print("    // (gamma_0, gamma_1, sigma_0, sigma_1, T(a->b), T(b->a))")
    for g0f, g1f in PAIRS:
        g0, g1 = mpf(g0f), mpf(g1f)
        best = (mpf(0), None)
        for s0f, s1f in POINTS:
            s0, s1 = mpf(s0f), mpf(s1f)
            ab, ba = both_ways(s0, s1, g0, g1, f_inv_closed)
            ab2, ba2 = both_ways(s0, s1, g0, g1, f_inv_root)
            assert abs(ab - ab2) < mpf(10) ** -40 and abs(ba - ba2) < mpf(10) ** -40
            print(f"    ({g0f!r}, {g1f!r}, {s0f!r}, {s1f!r}, {float(ab)!r}, {float(ba)!r}),")
            if abs(ab - ba) > best[0]:
                best = (abs(ab - ba), (s0f, s1f))
        print(f"    // ({g0f}, {g1f}): largest |dT| of these points {mpmath.nstr(best[0], 6)} at {best[1]}")


if __name__ == "__main__":
    main()
