#!/usr/bin/env python3
"""Yardstick: a straightforward vectorised NumPy implementation of auvmc's closed loop.

The same model as auvmc's CPU path for the proposed controller (tan barrier, finite-time terms,
MLP compensation, nominal-model compensation, regularised e1 term), the paper's reference, funnels
and disturbance, fixed-step RK4 with the controller evaluated at every stage: one NumPy array
operation over all instances per formula. It exists only to measure what a careful NumPy user would
get, for the performance targets of `auvmc bench` (issue: CPU path >= 4x this).

Outcome metrics and breach handling are left out (they would only slow it down); instances are the
nominal vehicle with masses scaled by a uniform +-20 % so the arrays are not constant.

    python3 bench/numpy/auv_numpy.py --instances 10000 --steps 200      # throughput
    python3 bench/numpy/auv_numpy.py --check                              # nominal state at t = 5 s
"""
import argparse
import json
import time

import numpy as np

PI = np.pi
M = dict(m11=25.0, m22=17.5, m33=30.0, m55=22.5, m66=15.0, d11=30.0, d22=30.0, d33=30.0, d55=20.0, d66=20.0, rg=5.0)
K = np.array([0.1, 8.6, 2.8])
K1 = np.array([0.01, 0.01, 0.01])
KC = np.array([2.0, 5.0, 8.0])
KC1 = 0.1
KAPPA = 0.01
KAPPA1 = 0.01
KL, KL1, KH, KH1 = 0.01, 0.01, 0.01, 0.01
L = 0.1
B = 1.0
EPS = 1e-3
LEVELS = np.array([-2.0, -1.0, 0.0, 1.0, 2.0])
WIDTH = 2.0
B0 = np.array([15.0, PI / 6, PI / 2])
BINF = np.array([1.25, 0.05, 0.05])
RATE = np.array([0.3, 0.5, 0.5])


def reference(t):
    xd = 5 * np.sin(0.2 * t) + 5 * np.cos(0.1 * t)
    yd = 5 * np.sin(0.1 * t) + 5 * np.cos(0.2 * t)
    zd = -10 - 0.1 * t
    dx = np.cos(0.2 * t) - 0.5 * np.sin(0.1 * t)
    dy = 0.5 * np.cos(0.1 * t) - np.sin(0.2 * t)
    dz = -0.1
    return (xd, yd, zd), (dx, dy, dz)


def sinc(x):
    small = x * x < 1e-4
    return np.where(small, 1 - x * x / 6 + x ** 4 / 120, np.sin(x) / np.where(small, 1.0, x))


def tanc(x):
    small = x * x < 1e-4
    return np.where(small, 1 + x * x / 3 + 2 * x ** 4 / 15, np.tan(x) / np.where(small, 1.0, x))


def rbf_norm2(c, cd):
    k = -2.0 / WIDTH ** 2
    sc = np.exp(k * (c[..., None] - LEVELS) ** 2).sum(-1)
    sd = np.exp(k * (cd[..., None] - LEVELS) ** 2).sum(-1)
    return sc * sd


def rhs(t, X, P):
    x, y, z, th, ps, u, v, w, q, r = X[:10]
    ac, lam, hh = X[10:13], X[13:16], X[16:19]
    (xd, yd, zd), (xdd, ydd, zdd) = reference(t)
    sth, cth, sps, cps = np.sin(th), np.cos(th), np.sin(ps), np.cos(ps)
    dx, dy, dz = x - xd, y - yd, z - zd
    xe = dx * cth * cps + dy * cth * sps - dz * sth
    ye = -dx * sps + dy * cps
    ze = dx * sth * cps + dy * sth * sps + dz * cth
    rho = np.sqrt(xe * xe + ye * ye + ze * ze)
    the = np.arctan2(ze, np.sqrt(xe * xe + ye * ye))
    pse = np.arctan2(ye, xe)
    tth = sth / cth
    tx = -xdd * cth * cps - ydd * cth * sps + zdd * sth
    ty = xdd * sps - ydd * cps
    tz = -xdd * sth * cps - ydd * sth * sps - zdd * cth
    ste, cte, spe, cpe = np.sin(the), np.cos(the), np.sin(pse), np.cos(pse)
    g = np.stack([cte * cpe, cpe, -(1 + tth * np.tan(the) * cpe)])
    R = np.stack([
        v * cte * spe + w * ste + cte * cpe * tx + cte * spe * ty + ste * tz,
        r * tth * spe + (cte * (w + tz) - ste * cpe * (u + tx) - ste * spe * (v + ty)) / rho,
        q * np.tan(the) * spe + ((v + ty) * cpe - (u + tx) * spe) / (rho * cte),
    ])
    zz = np.stack([rho, the, pse])
    e_t = np.exp(-RATE * t)
    beta = ((B0 - BINF) * e_t + BINF)[:, None]
    bdot = (-RATE * (B0 - BINF) * e_t)[:, None]
    ratio = zz / beta
    a = PI / 2 * ratio * ratio
    sa, ca = np.sin(a), np.cos(a)
    s2 = sinc(2 * a)
    vz = zz / (ca * ca)
    p = zz / 2 * s2
    qq = 0.5 ** 0.75 * np.sign(zz) * np.sqrt(np.abs(zz)) * tanc(a) ** 0.75 * ca * ca
    sb = ratio * (s2 - 1)
    alpha = (-K[:, None] * p - K1[:, None] * qq - sb * bdot - R) / g
    gamma = vz * g
    am = alpha - KAPPA * gamma
    acd = (am - ac) / KAPPA
    c = np.stack([u, q, r])
    e = c - ac
    e1 = ac - alpha
    f = np.stack([
        M["m22"] / M["m11"] * v * r - M["m33"] / M["m11"] * w * q - M["d11"] / M["m11"] * u,
        (M["m33"] - M["m11"]) / M["m55"] * u * w - M["d55"] / M["m55"] * q - M["rg"] / M["m55"] * sth,
        (M["m11"] - M["m22"]) / M["m66"] * u * v - M["d66"] / M["m66"] * r,
    ])
    mn = np.array([M["m11"], M["m55"], M["m66"]])[:, None]
    d_mlp = rbf_norm2(c, acd) / (2 * B)
    tanh_e = np.tanh(e / L)
    e132 = np.abs(e1) ** 1.5
    uu = (-KC[:, None] * e - KC1 * np.sign(e) * np.sqrt(np.abs(e)) - KAPPA1 * e132 * e / (e * e + EPS * EPS)
          + acd - gamma - f - lam * d_mlp * e - tanh_e * hh)
    tau = mn * uu
    lamd = d_mlp * e * e - KL * lam - KL1 * np.sign(lam) * np.sqrt(np.abs(lam))
    hd = e * tanh_e - KH * hh - KH1 * np.sign(hh) * np.sqrt(np.abs(hh))
    d = 0.5 * np.sin(t) + 0.5 * np.sin(t / 10)
    m11, m22, m33, m55, m66 = P["m11"], P["m22"], P["m33"], P["m55"], P["m66"]
    out = np.empty_like(X)
    out[0] = u * cps * cth - v * sps + w * sth * cps
    out[1] = u * sps * cth + v * cps + w * sth * sps
    out[2] = -u * sth + w * cth
    out[3] = q
    out[4] = r / cth
    out[5] = m22 / m11 * v * r - m33 / m11 * w * q - P["d11"] / m11 * u + tau[0] / m11 + d
    out[6] = -m11 / m22 * u * r - P["d22"] / m22 * v + d
    out[7] = m11 / m33 * u * q - P["d33"] / m33 * w + d
    out[8] = (m33 - m11) / m55 * u * w - P["d55"] / m55 * q - P["rg"] / m55 * sth + tau[1] / m55 + d
    out[9] = (m11 - m22) / m66 * u * v - P["d66"] / m66 * r + tau[2] / m66 + d
    out[10:13] = acd
    out[13:16] = lamd
    out[16:19] = hd
    return out, am


def initial(n, P):
    X = np.zeros((19, n))
    X[0], X[1], X[2], X[3], X[4] = 15.0, 10.0, -5.0, -PI / 10, -PI / 7
    _, am = rhs(0.0, X, P)  # with alpha_c = 0 the filter input alpha_m does not depend on alpha_c
    X[10:13] = am
    return X


def run(n, steps, dt=0.01, seed=1):
    rng = np.random.default_rng(seed)
    P = {k: v * (1 + 0.2 * (2 * rng.random(n) - 1)) if k.startswith("m") else np.full(n, v) for k, v in M.items()}
    if n == 1:
        P = {k: np.full(1, v) for k, v in M.items()}
    X = initial(n, P)
    t0 = time.perf_counter()
    for k in range(steps):
        t = k * dt
        k1, _ = rhs(t, X, P)
        k2, _ = rhs(t + dt / 2, X + dt / 2 * k1, P)
        k3, _ = rhs(t + dt / 2, X + dt / 2 * k2, P)
        k4, _ = rhs(t + dt, X + dt * k3, P)
        X = X + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    wall = time.perf_counter() - t0
    return X, wall


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--instances", type=int, default=10000)
    ap.add_argument("--steps", type=int, default=200)
    ap.add_argument("--check", action="store_true")
    a = ap.parse_args()
    if a.check:
        X, _ = run(1, 500)
        print(json.dumps({"t": 5.0, "state": X[:, 0].tolist()}))
        return
    with np.errstate(all="ignore"):
        _, wall = run(a.instances, a.steps)
    rate = a.instances * a.steps / wall
    print(json.dumps({"implementation": "numpy", "numpy": np.__version__, "instances": a.instances, "steps": a.steps,
                      "wall_s": wall, "sample_steps_per_s": rate}))


if __name__ == "__main__":
    main()
