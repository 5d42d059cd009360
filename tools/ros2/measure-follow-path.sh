#!/usr/bin/env bash
# What following Nav2's path buys: the same model driving the simulated robot over DDS (lock-step,
# on the same episodes) toward each goal on /goal_pose, and along the path that
# `sim-host ros2-robot --follow-path` plans on the map and sends to the node's FollowPath action
# (Jazzy's layout, re-planned at 1 Hz, the node's goal tolerance 0.15 m, under the scenario's
# goal radius of 0.2 m). Writes OUT/{goal,path}/ (report.json: the robot's figures; trajectory.csv;
# node.log, robot.log; path/tree.json: the behaviour tree's counts), OUT/summary.json and
# OUT/summary.md (made from the JSON files), and OUT/path.png (the first episode along the path).
#   tools/ros2/measure-follow-path.sh [--model M] [--scenario S] [--scan PRESET] [--episodes N]
#                                     [--seed S] [--max-steps N] [--lookahead M] [--path-only]
#                                     [--out DIR]
# Default: models/turtlenav-general.postcard, rooms, lds02, 20 episodes, seed 1, 500 steps (the
# paper's episode length: about 2 goals of the rooms world, whose paths average 8.3 m), the node's
# look-ahead, both modes, docs/results/follow-path. --path-only runs the path mode alone (a
# look-ahead sweep) and writes no summary. Release builds; about 1 min per 20 episodes of both
# modes on 2 cores.
set -euo pipefail
# shellcheck source=../lib.sh
. "$(dirname "${BASH_SOURCE[0]}")/../lib.sh"
cd "$TURTLENAV_ROOT"
log_tag=follow-path

model=models/turtlenav-general.postcard scenario=rooms scan=lds02 episodes=20 seed=1
out=docs/results/follow-path node_args=() robot_args=() modes=(goal path)
while (($#)); do
  case $1 in
  --model) model=$2 && shift 2 ;;
  --scenario) scenario=$2 && shift 2 ;;
  --scan) scan=$2 && shift 2 ;;
  --episodes) episodes=$2 && shift 2 ;;
  --seed) seed=$2 && shift 2 ;;
  --lookahead) node_args=(--lookahead "$2") && shift 2 ;;
  --path-only) modes=(path) && shift ;;
  --out) out=$2 && shift 2 ;;
  --max-steps) robot_args+=(--max-steps "$2") && shift 2 ;;
  -h | --help) sed -n '2,16p' "$0" && exit 0 ;;
  *) die "unknown argument $1 (see --help)" ;;
  esac
done
cargo build --quiet --release -p turtlenav-ros2 -p sim-host
export ROS_DOMAIN_ID=${ROS_DOMAIN_ID:-43}

# Runs one mode (goal or path) into $out/MODE.
run_mode() {
  local mode=$1 dir=$out/$1 mode_args=()
  mkdir -p "$dir"
  [[ $mode == path ]] &&
    mode_args=(--follow-path --nav2-distro jazzy --tree-report "$dir/tree.json")
  target/release/turtlenav-ros2 --model "$model" --localhost-only --twist-stamped \
    --nav2-distro jazzy --goal-tolerance 0.15 "${node_args[@]}" >"$dir/node.log" 2>&1 &
  local node_pid=$!
  at_exit stop_process "$node_pid" INT 5
  target/release/sim-host ros2-robot --scenario "$scenario" --scan "$scan" --episodes "$episodes" \
    --seed "$seed" --clock lock-step --localhost-only --twist-stamped "${mode_args[@]}" \
    "${robot_args[@]}" \
    --trajectory "$dir/trajectory.csv" --report "$dir/report.json" >"$dir/robot.log"
  stop_process "$node_pid" INT 5 || die "the node failed (see $dir/node.log)"
  log "$mode: $(grep -E '^robot/ros2: episodes' "$dir/robot.log")"
}
for mode in "${modes[@]}"; do run_mode "$mode"; done
((${#modes[@]} == 2)) || exit 0

python3 - "$out" "$model" "$scenario" "$scan" "$episodes" "$seed" "${robot_args[*]}" <<'PY'
import json, pathlib, sys
out, model, scenario, scan, episodes, seed, extra = sys.argv[1:]
out = pathlib.Path(out)
modes = {m: json.loads((out / m / "report.json").read_text()) for m in ("goal", "path")}
tree = json.loads((out / "path" / "tree.json").read_text())
summary = {"model": model, "scenario": scenario, "scan": scan, "episodes": int(episodes),
           "seed": int(seed), "robot_args": extra, "goal": modes["goal"], "path": modes["path"],
           "tree": tree}
(out / "summary.json").write_text(json.dumps(summary, indent=1) + "\n")
rows = ["| goals given | collision-free % | goals / episode | steps / goal | missed commands |",
        "|---|---|---|---|---|"]
for name, m in (("on /goal_pose", modes["goal"]), ("as a FollowPath path", modes["path"])):
    rows.append(f"| {name} | {100 * m['success_rate']:.0f} | {m['goals_per_episode']:.2f} | "
                f"{m['steps_per_goal']:.1f} | {m['missed_commands']} |")
(out / "summary.md").write_text(
    f"`{model}` in `{scenario}`, `--scan {scan}{' ' + extra if extra else ''}`, {episodes} episodes of seed {seed}, lock-step "
    f"over DDS (`tools/ros2/measure-follow-path.sh`; from summary.json):\n\n"
    + "\n".join(rows) + "\n\n"
    + f"Behaviour tree: {tree['goals_sent']} paths sent, {tree['accepted']} accepted, "
    f"{tree['plans_failed']} plans failed, acceptance median {tree['accept_median_us']} us, "
    f"largest {tree['accept_max_us']} us.\n")
PY
target/release/sim-host render --scenario "$scenario" --trajectory <(awk -F, 'NR == 1 || $1 == 0' \
  "$out/path/trajectory.csv") --output "$out/path.png" --size 900 >/dev/null
log "figures: $out/summary.md, $out/summary.json; picture: $out/path.png"
