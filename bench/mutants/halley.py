#!/usr/bin/env python3
"""How much of a starting error one Halley step on Phi(x) - p removes: the step of
`normal_quantile` (src/study/dist.rs) from a start x0 = x (1 + d), with Python's `math.erfc`
for the CDF and `statistics.NormalDist` for the true quantile x. Behind the `normal_quantile` and
`acklam_lower` entries of docs/testing.md ("Surviving mutants").

    python3 bench/mutants/halley.py
"""
import math
from statistics import NormalDist


def halley(x, p):
    e = 0.5 * math.erfc(-x / math.sqrt(2.0)) - p
    u = e * math.sqrt(2.0 * math.pi) * math.exp(0.5 * x * x)
    return x - u / (1.0 + 0.5 * x * u)


for p in [1e-10, 1e-3, 0.02425, 0.2, 0.45]:
    x = NormalDist().inv_cdf(p)
    left = [abs((halley(x * (1 + d), p) - x) / x) for d in (1e-3, 1e-4, 1e-5, 1e-6)]
    print(f"p {p:g}: start off by 1e-3, 1e-4, 1e-5, 1e-6 -> " + ", ".join(f"{v:.1e}" for v in left))
