#!/usr/bin/env python3
"""Probes of `beta_cf` and `reg_inc_beta` (src/stats/intervals.rs) behind the entries of
`src/stats/intervals.rs` in docs/testing.md ("Surviving mutants") and the unit test
`incomplete_beta_small_a_just_above_the_mean`. A replica in Python floats (the
same operations in the same order as the Rust code; `math.lgamma` stands in for `ln_beta`).

    python3 bench/mutants/beta_cf.py            # all three probes, ~1 min
    pip install mpmath                          # for the third (reference values)

1. `denominators`: the smallest |denominator| the modified Lentz steps meet, over random a, b
   and x below the switch x < (a + 1)/(a + b + 2), i.e. how close the guard `clamp` (1e-300)
   comes to firing (mutants 91:37, `<` to `<=` and `==`).
2. `iterations`: the iterations the fraction needs near the switch point at large a, b, against
   the budget 1000 + 10 sqrt(max(a, b)) and the mutant's 1010 + sqrt(max(a, b)) (87:30).
3. `switch`: I_x(a, b) in the strip a/(a + b + 2) <= x < (a + 1)/(a + b + 2), by the direct
   fraction and by the mirrored one 1 - I_{1-x}(b, a) (what mutant 136:15 uses there), against
   mpmath at 40 digits.
"""
import math
import random

TINY = 1e-300


def beta_cf(a, b, x, stat=None):
    """`beta_cf` of intervals.rs; returns (value, iterations). `stat` collects the smallest
    |denominator| of the first step, the even steps and the odd steps."""
    qab, qap, qam = a + b, a + 1.0, a - 1.0
    max_iter = 1000 + 10 * int(math.sqrt(max(a, b)))

    def clamp(v, k):
        if stat is not None:
            stat[k] = min(stat[k], abs(v))
        return TINY if abs(v) < TINY else v

    c = 1.0
    d = 1.0 / clamp(1.0 - qab * x / qap, 0)
    h = d
    for m in range(1, max_iter + 1):
        m2 = 2.0 * m
        aa = m * (b - m) * x / ((qam + m2) * (a + m2))
        d = 1.0 / clamp(1.0 + aa * d, 1)
        c = clamp(1.0 + aa / c, 1)
        h *= d * c
        aa = -(a + m) * (qab + m) * x / ((a + m2) * (qap + m2))
        d = 1.0 / clamp(1.0 + aa * d, 2)
        c = clamp(1.0 + aa / c, 2)
        delta = d * c
        h *= delta
        if abs(delta - 1.0) < 1e-16:
            return h, m
    return h, max_iter


def denominators(draws=200_000):
    rng = random.Random(1)
    stat = [math.inf] * 3
    for _ in range(draws):
        a, b = 10 ** rng.uniform(-3, 5), 10 ** rng.uniform(-3, 5)
        switch = (a + 1) / (a + b + 2)
        if rng.random() < 0.5:
            x = switch * (1 - 10 ** rng.uniform(-16, 0))
        else:
            x = switch * rng.random()
        if x > 0:
            beta_cf(a, b, x, stat)
    print(f"denominators: smallest |.| first {stat[0]:.3g}, even {stat[1]:.3g}, odd {stat[2]:.3g}")


def iterations():
    for a, b in [(1e4, 1e4), (1e6, 1e6), (1e7, 1e7), (1e7, 10.0), (10.0, 1e7)]:
        switch = (a + 1) / (a + b + 2)
        used = max(beta_cf(a, b, switch * f)[1] for f in [0.9, 0.99, 0.999, 1 - 1e-4, 1 - 1e-6, 1 - 1e-9, 1 - 1e-12])
        root = int(math.sqrt(max(a, b)))
        print(f"iterations: a {a:g} b {b:g}: used {used}, budget {1000 + 10 * root}, mutant's {1010 + root}")


def switch():
    try:
        import mpmath as mp
    except ImportError:
        print("switch: needs mpmath (pip install mpmath)")
        return
    mp.mp.dps = 40
    for a, b, x in [(1e-3, 100.0, 2e-5), (1e-3, 1e3, 2e-6), (1e-3, 1e4, 2e-7), (1e-2, 1e4, 2e-6)]:
        front = math.exp(a * math.log(x) + b * math.log1p(-x) - (math.lgamma(a) + math.lgamma(b) - math.lgamma(a + b)))
        direct = front * beta_cf(a, b, x)[0] / a
        mirrored = 1.0 - front * beta_cf(b, a, 1.0 - x)[0] / b
        want = float(mp.betainc(a, b, 0, x, regularized=True))
        print(f"switch: I_{x:g}({a:g}, {b:g}) = {want!r}: direct off by {abs(direct - want):.1e}, "
              f"mirrored by {abs(mirrored - want):.1e}")


if __name__ == "__main__":
    denominators()
    iterations()
    switch()
