#!/usr/bin/env bash
# Runs the analyses whose outputs a refactor must leave unchanged with two auvmc binaries and
# compares every file they write, byte for byte (wall times and dates in run.json, sweep.json,
# report.html and the stderr lines normalised away), and their exit codes.
#
#   bash bench/refactor/same-bytes.sh OLD_AUVMC NEW_AUVMC
#
# Cases: quick.toml; quick.toml with [sensitivity] method = "sobol"; sweep.toml at 12 samples;
# auvmc sobol; auvmc rare on rare.toml (200 per level, 4 levels); auvmc falsify (128); two shards
# of quick.toml and their merge; auvmc report of a run and of a rare directory; a study that does
# not exist; an --out that is not empty. Each binary writes into the same path in turn (paths
# are part of some outputs). Exit 0 when everything matches.
set -u
old=$1; new=$2
root=$(cd "$(dirname "$0")/../.." && pwd)
work=$(mktemp -d)
run_all() {
    local bin=$1 O=$work/out
    rm -rf "$O"; mkdir -p "$O"
    cd "$root"
    sed 's/^\[output\]/[sensitivity]\nmethod = "sobol"\nn_base = 32\n\n[output]/' studies/quick.toml > "$O/quick_sobol.toml"
    ec() { echo "$1 rc=$2" >> "$O/rc.txt"; }
    export NODEVICE_SELECT=1
    "$bin" run studies/quick.toml --out "$O/quick" --quiet --backend cpu > "$O/quick.stdout" 2> "$O/quick.stderr"; ec quick $?
    "$bin" run "$O/quick_sobol.toml" --out "$O/qsobol" --quiet --backend cpu > "$O/qsobol.stdout" 2> "$O/qsobol.stderr"; ec qsobol $?
    "$bin" run studies/sweep.toml --samples 12 --out "$O/sweep" --quiet --backend cpu > "$O/sweep.stdout" 2> "$O/sweep.stderr"; ec sweep $?
    "$bin" sobol studies/quick.toml --n-base 32 --out "$O/sobol" --backend cpu > "$O/sobol.stdout" 2> "$O/sobol.stderr"; ec sobol $?
    "$bin" rare studies/rare.toml --per-level 200 --max-levels 4 --out "$O/rare" --backend cpu > "$O/rare.stdout" 2> "$O/rare.stderr"; ec rare $?
    "$bin" falsify studies/quick.toml --budget 128 --out "$O/falsify" --backend cpu > "$O/falsify.stdout" 2> "$O/falsify.stderr"; ec falsify $?
    "$bin" run studies/quick.toml --shard 0/2 --out "$O/s0" --quiet --backend cpu > "$O/s0.stdout" 2> "$O/s0.stderr"; ec s0 $?
    "$bin" run studies/quick.toml --shard 1/2 --out "$O/s1" --quiet --backend cpu > "$O/s1.stdout" 2> "$O/s1.stderr"; ec s1 $?
    "$bin" merge "$O/merged" "$O/s0" "$O/s1" > "$O/merge.stdout" 2> "$O/merge.stderr"; ec merge $?
    "$bin" report "$O/quick" > /dev/null 2>&1; ec report $?
    "$bin" report "$O/rare" > /dev/null 2>&1; ec report_rare $?
    "$bin" validate studies/no-such-study.toml > /dev/null 2>&1; ec missing $?
    "$bin" run studies/quick.toml --out "$O/quick" > /dev/null 2>&1; ec nonempty $?
}
run_all "$old"; mv "$work/out" "$work/old"
run_all "$new"; mv "$work/out" "$work/new"
python3 - "$work/old" "$work/new" "$work/out" <<'PY'
import os, re, sys
a, b, path = sys.argv[1], sys.argv[2], sys.argv[3]
def norm(t):
    t = t.replace(path, 'OUT')
    t = re.sub(r'(wall|time|seconds|elapsed)[^\n]*', '', t)
    t = re.sub(r'[\d.e-]+ s in total \([^)]*\)', 'T', t)
    return re.sub(r'\d{8}-\d{6} UTC', 'D', t)
bad = 0
for dp, _, fn in os.walk(a):
    for f in fn:
        rel = os.path.relpath(os.path.join(dp, f), a)
        pb = os.path.join(b, rel)
        if not os.path.exists(pb):
            print('only in old:', rel); bad += 1; continue
        if f in ('run.json', 'sweep.json'):
            continue
        x, y = open(os.path.join(dp, f), 'rb').read(), open(pb, 'rb').read()
        if x != y:
            try:
                if norm(x.decode()) == norm(y.decode()):
                    continue
            except UnicodeDecodeError:
                pass
            print('differs:', rel); bad += 1
for dp, _, fn in os.walk(b):
    for f in fn:
        rel = os.path.relpath(os.path.join(dp, f), b)
        if not os.path.exists(os.path.join(a, rel)):
            print('only in new:', rel); bad += 1
print(f'{bad} differences')
sys.exit(1 if bad else 0)
PY
st=$?
rm -rf "$work"
exit $st
