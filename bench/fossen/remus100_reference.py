#!/usr/bin/env python3
"""Reference runs of Fossen's Python Vehicle Simulator REMUS-100 for auvmc's 6-DOF plant.

Runs THEIR simulator (a checkout of github.com/cybergalactic/PythonVehicleSimulator at commit
c717e073d7a839dcb5956cf20c595132f1fa249a, its path the first argument) for open-loop cases and
writes decimated CSVs that `src/model/six_dof.rs` (the test
`matches_the_python_vehicle_simulator`) compares against. Nothing of their model is restated
here: every step is their `remus100.dynamics` followed by their `gnc.attitudeEuler`, in the order
of their `mainLoop.simulate` (which this script checks bit for bit on a short run before it
writes anything). Their loop is forward Euler, so every case runs at two step sizes (the files)
and at a third, finer one (printed only) to show that the difference of the two halves like a
first-order method's: that difference is the Euler floor the Rust test holds auvmc to.

Usage (bench/fossen/README.md):
    python3 bench/fossen/remus100_reference.py PATH_TO_CHECKOUT [--out tests/data/fossen]
"""

import argparse
import hashlib
import math
import os
import subprocess
import sys

COMMIT = "c717e073d7a839dcb5956cf20c595132f1fa249a"
# sha256 of the three files the runs depend on at COMMIT (checked when the checkout has no .git).
SHA256 = {
    "src/python_vehicle_simulator/vehicles/remus100.py":
        "6dbcf53cfb7e546d9e06d7956f8511572863bb07a18fa8fc744e5b708c62ab67",
    "src/python_vehicle_simulator/lib/gnc.py":
        "cbb43bde8fb183b260a567063bbe673c0d7f78bc8c05e06022c8951eff98d13f",
    "src/python_vehicle_simulator/lib/mainLoop.py":
        "8387a561d89e617b03174878b38d34386d46cc76ef61e5b1cdc1a59a2af5acc0",
}

D2R = math.pi / 180.0
# The two step sizes written to files [s] (the second half the first) and the finer one that
# only checks the first-order convergence.
STEPS = (0.01, 0.005)
STEP_CHECK = 0.0025
# Output decimation [s].
EVERY = 0.5

# The cases: name -> (duration [s], current speed [m/s], current direction [deg],
# command function of t giving (rudder [rad], stern plane [rad], propeller [rpm])).
# The Rust test restates these commands and checks them against the files' command columns.
CASES = {
    # A propeller step from rest to the anchor's maximum, 1525 rpm, fins at 0.
    "rpm_step": (60.0, 0.0, 0.0, lambda t: (0.0, 0.0, 1525.0)),
    # 1525 rpm from rest, then the rudder to +5 deg at t = 30 s (a steady turn).
    "rudder_step": (80.0, 0.0, 0.0,
                    lambda t: (5.0 * D2R if t >= 30.0 - 1e-9 else 0.0, 0.0, 1525.0)),
    # 1525 rpm from rest, then the stern plane to -5 deg at t = 20 s, the sign of the anchor's
    # own step mode: nose up, the vehicle climbs and leaves the water (it has no surface model).
    "stern_step": (60.0, 0.0, 0.0,
                   lambda t: (0.0, -5.0 * D2R if t >= 20.0 - 1e-9 else 0.0, 1525.0)),
    # Constant inputs from rest (-3 deg rudder, +4 deg stern plane, 1200 rpm) in a current of
    # 0.4 m/s towards 45 deg: the relative-velocity form and the current's yaw-only rotation.
    "constant_current": (60.0, 0.4, 45.0, lambda t: (-3.0 * D2R, 4.0 * D2R, 1200.0)),
}

COLUMNS = ["t", "x", "y", "z", "phi", "theta", "psi", "u", "v", "w", "p", "q", "r",
           "delta_r", "delta_s", "n", "delta_r_c", "delta_s_c", "n_c"]


def check_commit(root):
    """Exit unless `root` is the checkout of COMMIT (git) or holds its three files (sha256)."""
    try:
        head = subprocess.run(["git", "-C", root, "rev-parse", "HEAD"], capture_output=True,
                              text=True, check=True).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        head = None
    if head is not None and head != COMMIT:
        sys.exit(f"{root} is at {head}, not {COMMIT}: git -C {root} checkout {COMMIT}")
    for rel, want in SHA256.items():
        with open(os.path.join(root, rel), "rb") as f:
            got = hashlib.sha256(f.read()).hexdigest()
        if got != want:
            sys.exit(f"{rel} differs from commit {COMMIT} (sha256 {got})")
    return head or "(no .git; the three files match by sha256)"


def load(root):
    sys.path.insert(0, os.path.join(root, "src"))
    import numpy as np  # noqa: F401  (their code needs it; fail early with a clear message)
    from python_vehicle_simulator.vehicles.remus100 import remus100
    from python_vehicle_simulator.lib.gnc import attitudeEuler
    from python_vehicle_simulator.lib.mainLoop import simulate
    return remus100, attitudeEuler, simulate


def vehicle_for(remus100, case):
    _, v_c, beta_c, command = CASES[case]
    # Their step-input mode, with the current; the step-input method replaced by the case's.
    veh = remus100("stepInput", 0, 0, 0, v_c, beta_c)
    veh.stepInput = command
    return veh


def run(mods, case, h):
    """The rows of `mainLoop.simulate` (t, eta, nu, u_actual, u_control) at every step, in O(N)."""
    import numpy as np
    remus100, attitude_euler, _ = mods
    duration = CASES[case][0]
    veh = vehicle_for(remus100, case)
    n_steps = int(round(duration / h))
    eta = np.zeros(6)
    nu = veh.nu
    u_actual = veh.u_actual
    rows = np.empty((n_steps + 1, len(COLUMNS)))
    for i in range(n_steps + 1):
        t = i * h
        u_control = veh.stepInput(t)
        rows[i, 0] = t
        rows[i, 1:7] = eta
        rows[i, 7:13] = nu
        rows[i, 13:16] = u_actual
        rows[i, 16:19] = u_control
        nu, u_actual = veh.dynamics(eta, nu, u_actual, u_control, h)
        eta = attitude_euler(eta, nu, h)
    return rows


def check_against_simulate(mods, case, h, seconds):
    """Our loop gives the bits of their `simulate` (whose table grows by vstack, O(N^2))."""
    import numpy as np
    remus100, _, simulate = mods
    n = int(round(seconds / h))
    _, sim = simulate(n, h, vehicle_for(remus100, case))
    ours = run_short(mods, case, h, n)
    # Their table: eta, nu, u_control, u_actual.
    theirs = np.hstack([sim[:, 0:12], sim[:, 15:18], sim[:, 12:15]])
    if not np.array_equal(ours[:, 1:], theirs):
        sys.exit(f"{case}: this script's loop differs from mainLoop.simulate")


def run_short(mods, case, h, n_steps):
    saved = CASES[case]
    CASES[case] = (n_steps * h, *saved[1:])
    try:
        return run(mods, case, h)
    finally:
        CASES[case] = saved


def decimate(rows, h):
    k = int(round(EVERY / h))
    return rows[::k]


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("checkout", help="path of a PythonVehicleSimulator checkout at " + COMMIT)
    ap.add_argument("--out", default="tests/data/fossen", help="output folder")
    args = ap.parse_args()
    head = check_commit(args.checkout)
    mods = load(args.checkout)
    import numpy as np
    os.makedirs(args.out, exist_ok=True)
    for case in CASES:
        check_against_simulate(mods, case, STEPS[0], 10.0)
    print(f"PythonVehicleSimulator {head}; every case's loop equals mainLoop.simulate for 10 s")
    names = COLUMNS[1:16]
    for case in CASES:
        runs = {h: run(mods, case, h) for h in (*STEPS, STEP_CHECK)}
        coarse, fine, finer = (decimate(runs[h], h) for h in (*STEPS, STEP_CHECK))
        floor = np.abs(coarse[:, 1:16] - fine[:, 1:16]).max(axis=0)
        half = np.abs(fine[:, 1:16] - finer[:, 1:16]).max(axis=0)
        print(f"\n{case}: max |x(h={STEPS[0]}) - x(h={STEPS[1]})| (the Euler floor) and its "
              f"ratio to max |x(h={STEPS[1]}) - x(h={STEP_CHECK})| (2 for first order):")
        for name, f, hf in zip(names, floor, half):
            ratio = f / hf if hf > 0 else float("nan")
            print(f"  {name:8s} {f:11.4e}  ratio {ratio:5.2f}")
        for h in STEPS:
            path = os.path.join(args.out, f"{case}_h{h:g}.csv")
            with open(path, "w") as f:
                f.write(f"# PythonVehicleSimulator {COMMIT} remus100, case {case}, forward "
                        f"Euler h = {h:g} s, every {EVERY:g} s; bench/fossen/README.md\n")
                f.write(",".join(COLUMNS) + "\n")
                for row in decimate(runs[h], h):
                    f.write(",".join(f"{x:.10g}" for x in row) + "\n")
            last = runs[h][-1]
            speed = math.sqrt(last[7] ** 2 + last[8] ** 2 + last[9] ** 2)
            print(f"  wrote {path}: at t = {last[0]:g} s speed {speed:.4f} m/s, "
                  f"roll {last[4] / D2R:.4f} deg")


if __name__ == "__main__":
    main()
