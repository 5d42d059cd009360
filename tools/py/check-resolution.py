"""Which compile units of the builds that resolve features alone `cargo test --workspace` has not
already built: the wheel's, and the builds of sim-host with one robot alone.

maturin builds `py/` alone, so cargo resolves features for that package only; a dependency with
fewer features than the workspace gives it is a second build of it and of everything above it (in
the cold suite, every dependency of sim-host: 245 s). `py/Cargo.toml` turns the workspace's
features on, and this check says what is still built twice. The same for `check-builds/*`:
`cargo build -p sim-host-bus-build` (and `-ros2-`) builds sim-host with that feature alone
(tools/test.sh), on the workspace's builds of everything under it.

    python3 tools/py/check-resolution.py           # lists the units each build lacks
    python3 tools/py/check-resolution.py --check   # exits 1 when one is not in EXPECTED

The wheel's own sim-host is the library without its CLI and robots (no feature): this check
fails if it ever has one, since the wheel's build is where that configuration is compiled and
linted (tools/test.sh).

Cargo's unit graph (`-Z unstable-options --unit-graph`) is unstable: `RUSTC_BOOTSTRAP=1` unlocks it
on the stable toolchain. A unit is the same build when its package, target, mode, features, profile
settings and the units under it are.
"""

import hashlib
import json
import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
# Units only the wheel has: the Python module, sim-host without its CLI and robots (the wheel
# does not link clap, socketcan or DDS), and pyo3's family, which nothing else uses.
EXPECTED = {"turtlenav-py", "sim-host", "pyo3", "pyo3-ffi", "pyo3-macros", "pyo3-macros-backend",
            "pyo3-build-config", "numpy", "self_cell", "rustc-hash", "target-lexicon"}
# sim-host with one robot alone: only sim-host and the empty crate that asks for it.
ROBOT_BUILDS = {"sim-host-bus-build": {"sim-host", "sim-host-bus-build"},
                "sim-host-ros2-build": {"sim-host", "sim-host-ros2-build"}}


def unit_graph(*args):
    # RUSTC_BOOTSTRAP=1 lets the stable cargo print it, as tools/fuzz.sh unlocks cargo-fuzz's
    # flags: the unit graph is the same resolution the stable build makes.
    env = {**os.environ, "RUSTC_BOOTSTRAP": "1"}
    out = subprocess.run(["cargo", *args, "-Z", "unstable-options", "--unit-graph"], cwd=ROOT,
                         env=env, capture_output=True, text=True, check=True).stdout
    return json.loads(out)["units"]


def package(unit):
    name = unit["pkg_id"].split("#")[-1]
    if "@" in name:
        return name.split("@")[0]
    return unit["pkg_id"].rstrip("/").split("/")[-1].split("#")[0]


def hashes(units):
    """Each unit's identity, over its dependencies too."""
    memo = {}

    def ident(i):
        if i not in memo:
            u = units[i]
            # The profile's name is not part of a build's identity (cargo's `comparable`):
            # `cargo test` builds dependencies under `test`, which inherits `dev`.
            profile = {k: v for k, v in u["profile"].items() if k != "name"}
            key = json.dumps([u["pkg_id"], u["target"]["name"], u["target"]["kind"], u["mode"],
                              sorted(u["features"]), profile, u["platform"],
                              sorted(ident(d["index"]) for d in u["dependencies"])])
            memo[i] = hashlib.sha256(key.encode()).hexdigest()
        return memo[i]

    return [ident(i) for i in range(len(units))]


def alone(build, built, expected, name):
    """Prints the packages `build` compiles that the workspace's build lacks; the unexpected."""
    again = sorted({package(u) for u, h in zip(build, hashes(build)) if h not in built})
    unexpected = [p for p in again if p not in expected]
    for p in again:
        print(f"built for {name} only: {p}{'' if p in expected else '  (unexpected)'}")
    print(f"{len(build)} {name} units, {len(again)} packages built for it alone, "
          f"{len(unexpected)} unexpected")
    return unexpected


def main():
    workspace = unit_graph("test", "--workspace", "--no-run")
    built = set(hashes(workspace))
    wheel = unit_graph("build", "-p", "turtlenav-py", "--lib")
    unexpected = alone(wheel, built, EXPECTED, "the wheel")
    features = [u["features"] for u in wheel if package(u) == "sim-host"]
    print(f"the wheel's sim-host features: {features}")
    if features != [[]]:
        unexpected.append("sim-host with features in the wheel")
    for crate, expected in ROBOT_BUILDS.items():
        unexpected += alone(unit_graph("build", "-p", crate), built, expected, crate)
    return 1 if "--check" in sys.argv and unexpected else 0


if __name__ == "__main__":
    sys.exit(main())
