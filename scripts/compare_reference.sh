#!/usr/bin/env bash
# navfield against the independent Python reference (scripts/reference.py), measured in one
# run, printed as one markdown table: figure, navfield, reference, ratio (reference / navfield),
# with the date, the machine load (`uptime` before and after) and the commit.
#
# navfield's figures: the criterion benches case2/v_gradient, case2/v_hessian,
# case1/simulate_adaptive and case2/sweep_200 (medians), and the Case 2 loop as the median
# wall_ms of `navfield simulate` (there is no criterion id for it). The reference's:
# `reference.py bench` (the same figures; its 200 Case 2 starts are its own draws from the same
# distribution, over 2 processes, as navfield's sweep runs on every core).
#
# Usage:  scripts/compare_reference.sh          (several minutes; the venv needs scipy)
set -euo pipefail
export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
cd "$(dirname "$0")/.."

PYTHON=.venv-ros/bin/python
LOOP_RUNS=9
work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT

date_utc="$(date -u '+%Y-%m-%d %H:%M UTC')"
commit="$(git rev-parse --short HEAD)"
dirty="$(git status --porcelain --untracked-files=no | wc -l)"
load_before="$(uptime)"
marker="$work/started"
touch "$marker"

echo "compare_reference.sh: cargo bench (log: cargo's output on stderr)" >&2
cargo bench --locked --bench core -- \
  "case2/v_gradient|case2/v_hessian|case1/simulate_adaptive|case2/sweep_200" >&2

for _ in $(seq "$LOOP_RUNS"); do
  target/release/navfield simulate --world config/worlds/case2.yaml 2>/dev/null | tail -n 1
done >"$work/case2_loops.jsonl"

echo "compare_reference.sh: reference.py bench" >&2
"$PYTHON" scripts/reference.py bench >"$work/reference.json"
load_after="$(uptime)"

"$PYTHON" - "$work" "$marker" "$date_utc" "$commit" "$dirty" "$load_before" "$load_after" <<'EOF'
import json, os, statistics, sys
from pathlib import Path

work, marker, date_utc, commit, dirty, load_before, load_after = sys.argv[1:]
started = os.path.getmtime(marker)


def criterion_ms(group, bench):
    """The median of a criterion bench measured in this run, ms."""
    path = Path("target/criterion") / group / bench / "new" / "estimates.json"
    if os.path.getmtime(path) < started:
        sys.exit(f"compare_reference.sh: {group}/{bench} was not measured in this run")
    return json.loads(path.read_text())["median"]["point_estimate"] / 1e6


loops = [json.loads(l) for l in Path(work, "case2_loops.jsonl").read_text().splitlines()]
ref = json.loads(Path(work, "reference.json").read_text())
rows = [
    ("V + gradient, Case 2, per evaluation", "µs", criterion_ms("case2", "v_gradient") * 1e3, ref["v_gradient_us"]),
    ("Hessian, Case 2, per evaluation", "µs", criterion_ms("case2", "v_hessian") * 1e3, ref["v_hessian_us"]),
    ("Case 1 loop (start of Sect. 3.4)", "ms", criterion_ms("case1", "simulate_adaptive"), ref["case1_loop_ms"]),
    ("Case 2 loop (start of Sect. 3.4)", "ms", statistics.median(r["wall_ms"] for r in loops), ref["case2_loop_ms"]),
    ("200-start Case 2 sweep", "s", criterion_ms("case2", "sweep_200") / 1e3, ref["case2_sweep_ms"] / 1e3),
]
print(f"Measured {date_utc}, commit {commit}"
      + (f" ({dirty} tracked files modified)" if dirty != "0" else "") + ".")
print(f"Load before: `{load_before.strip()}`; after: `{load_after.strip()}`.")
print()
print("| figure | navfield | reference | ratio (reference / navfield) |")
print("|---|---:|---:|---:|")
for name, unit, nav, py in rows:
    print(f"| {name} | {nav:.4g} {unit} | {py:.4g} {unit} | {py / nav:.3g} |")
c1, c2, sw = ref["case1_loop"], ref["case2_loop"], ref["case2_sweep"]
print()
print(f"Reference runs: Case 1 reached at {c1['time_to_goal_s']:.2f} s, escape "
      f"{[[round(t, 2) for t in i] for i in c1['escape_intervals']]} s; Case 2 at "
      f"{c2['time_to_goal_s']:.2f} s; sweep {sw['reached']}/{sw['runs']} reached, median "
      f"{sw['median_time_to_goal_s']:.1f} s.")
EOF
