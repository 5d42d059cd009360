"""How many of a controller's collisions came with the robot (nearly) stopped: reads a
`sim-host baseline --trajectory` CSV (schema: sim_host::trajectory::TrajectoryRow) and prints JSON
{"episodes", "collisions", "stopped"}: a collision counts as stopped when the robot moved less
than 0.03 m/s x 0.2 s in the period before the colliding step.

    sim-host baseline --scenarios dynamic-robotis --controllers dwb --episodes 100 --trajectory t.csv
    python3 stopped_collisions.py t.csv
"""
import collections
import csv
import json
import math
import sys

by = collections.defaultdict(list)
for row in csv.DictReader(open(sys.argv[1])):
    by[row["episode"]].append(row)
collisions = stopped = 0
for rows in by.values():
    if rows[-1]["terminated"] == "1" and len(rows) >= 3:
        collisions += 1
        a, b = rows[-3], rows[-2]
        speed = math.hypot(float(b["x"]) - float(a["x"]), float(b["y"]) - float(a["y"])) / 0.2
        stopped += speed < 0.03
print(json.dumps({"episodes": len(by), "collisions": collisions, "stopped": stopped}))
