#!/usr/bin/env bash
# One realism factor at a time on the same samples (docs/findings.md): writes variants of
# studies/sea.toml (horizon and sample count from the arguments) and runs each on the CPU path.
#   bash bench/findings/sea-factors.sh OUT_DIR [SAMPLES] [HORIZON_S]
# Prints one line per (variant, controller): P(leave funnel) with its 95 % interval, the status
# counts and the mean saturation fractions, from each run's summary and samples.
set -euo pipefail
out=${1:?OUT_DIR}; n=${2:-200}; horizon=${3:-20.0}
bin=${AUVMC_BIN:-./target/release/auvmc}
mkdir -p "$out"
python3 - "$out" "$n" "$horizon" <<'PY'
import sys, re
out, n, horizon = sys.argv[1], sys.argv[2], sys.argv[3]
src = open("studies/sea.toml").read()
# Split into the common part and the loop-at-sea tables.
blocks = re.split(r"(?m)^(?=\[)", src)
common, sea = [], {}
for b in blocks:
    head = b.split("\n", 1)[0]
    m = re.match(r"\[(actuators|control|sensors|current)", head)
    if m:
        sea.setdefault(m.group(1), []).append(b)
    else:
        common.append(b)
common = "".join(common)
common = re.sub(r"(?m)^samples = .*$", f"samples = {n}", common)
common = re.sub(r"(?m)^horizon_s = .*$", f"horizon_s = {horizon}", common)
no_current = re.sub(r'(?m)^"current\..*\n', "", common)
act_limits = "".join(sea["actuators"])
act_static = re.sub(r"(?m)^lag_s = .*\n", "", act_limits)
ctl = lambda rate, delay: f"[control]\nrate_hz = {rate}\ndelay_samples = {delay}\n\n"
PRESETS = ["tblf", "log_blf", "ft_quadratic", "backstepping"]
def per_controller(text, line):
    for p in PRESETS:
        text = text.replace(f'preset = "{p}"\n', f'preset = "{p}"\n{line}\n')
    return text
kappa = lambda text, k: per_controller(text, f"gains = {{ kappa = {k} }}")
standoff = lambda text, d: per_controller(text, f"rho_standoff_m = {d}")
src_n = re.sub(r"(?m)^samples = .*$", f"samples = {n}", src)
src_n = re.sub(r"(?m)^horizon_s = .*$", f"horizon_s = {horizon}", src_n)
variants = {
    "ideal": no_current,
    "saturation": no_current + act_static,
    "sampled_20hz_delay1": no_current + ctl(20.0, 1),
    "sampled_20hz_delay0": no_current + ctl(20.0, 0),
    "actuators_100hz": no_current + ctl(100.0, 0) + act_limits,
    "sensors_100hz": no_current + ctl(100.0, 0) + "".join(sea["sensors"]).replace("rate_hz = 50.0", "rate_hz = 50.0"),
    "current": common + "".join(sea["current"]),
    "sampled_100hz": no_current + ctl(100.0, 0),
    "kappa0.05_ideal": kappa(no_current, 0.05),
    "kappa0.05_20hz_delay1": kappa(no_current + ctl(20.0, 1), 0.05),
    "kappa0.1_20hz_delay1": kappa(no_current + ctl(20.0, 1), 0.1),
    "depth_hold_10hz": no_current + ctl(100.0, 0) + "[sensors.depth]\nrate_hz = 10.0\n\n",
    "depth_noise_1cm_100hz": no_current + ctl(100.0, 0) + "[sensors.depth]\nrate_hz = 100.0\nsigma_m = 0.01\n\n",
    "velocity_hold_5hz": no_current + ctl(100.0, 0) + "[sensors.velocity]\nrate_hz = 5.0\n\n",
    "velocity_noise_100hz": no_current + ctl(100.0, 0) + "[sensors.velocity]\nrate_hz = 100.0\nsigma_mps = 0.01\n\n",
    "standoff2.5_ideal": standoff(no_current, 2.5),
    "standoff2.5_sea": standoff(src_n, 2.5),
    "sea": src_n,
}
for g in ["position", "depth", "pitch", "heading", "velocity", "rates"]:
    variants[f"sensor_{g}_100hz"] = no_current + ctl(100.0, 0) + "".join(b for b in sea["sensors"] if b.startswith(f"[sensors.{g}]"))
for k, v in variants.items():
    open(f"{out}/{k}.toml", "w").write(v)
open(f"{out}/variants.txt", "w").write(" ".join(variants))
PY
for v in $(cat "$out/variants.txt"); do
  rm -rf "$out/run-$v"
  "$bin" run "$out/$v.toml" --backend cpu --out "$out/run-$v" --quiet >/dev/null 2>&1 || true
  python3 - "$out/run-$v" "$v" <<'PY'
import sys, pyarrow.parquet as pq
d, v = sys.argv[1], sys.argv[2]
s = pq.read_table(f"{d}/summary.parquet").to_pylist()
t = pq.read_table(f"{d}/samples.parquet").to_pydict()
for r in s:
    c = r["controller"]
    rows = [i for i, x in enumerate(t["controller"]) if x == c]
    sat = [sum(t[f"sat_frac_tau_{a}"][i] for i in rows) / len(rows) for a in "uqr"]
    counts = {k[2:]: r[k] for k in ["n_ok", "n_bound_violated", "n_barrier_breached", "n_diverged", "n_infeasible_at_t0"] if r[k]}
    print(f"{v:26s} {c:13s} P(leave)={r['p_leave_funnel']:.3f} [{r['p_leave_funnel_lo']:.3f}, {r['p_leave_funnel_hi']:.3f}]  {counts}  sat u/q/r={sat[0]:.2f}/{sat[1]:.2f}/{sat[2]:.2f}")
PY
done
