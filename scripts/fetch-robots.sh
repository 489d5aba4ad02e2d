#!/usr/bin/env bash
# Re-fetches the published robots shipped under kinematics/example-robot-data/ from
# PyPI's example-robot-data wheel: the Franka Panda (panda_description, Apache-2.0) and
# the UR5 (ur_description, BSD), only their URDF, collision meshes, README and licence.
# Usage: scripts/fetch-robots.sh [VERSION] (default 6.0.0, the shipped one), or
# WHEEL=path/to/example_robot_data-*.whl scripts/fetch-robots.sh for a wheel at hand;
# then `git status kinematics/example-robot-data` shows what changed.
set -euo pipefail
cd "$(dirname "$0")/.."
version="${1:-6.0.0}"
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
if [ -n "${WHEEL:-}" ]; then
    wheel="$WHEEL"
else
    python3 -m pip download --no-deps --only-binary=:all: -d "$tmp" "example-robot-data==$version"
    wheel=$(ls "$tmp"/example_robot_data-*.whl)
fi
src=cmeel.prefix/share/example-robot-data/robots
python3 - "$wheel" "$src" <<'PY'
import sys, zipfile, pathlib
wheel, src = sys.argv[1], sys.argv[2]
dest = pathlib.Path("kinematics/example-robot-data/robots")
keep = [
    "panda_description/urdf/panda.urdf",
    "panda_description/meshes/collision/",
    "panda_description/LICENSE",
    "panda_description/README.md",
    "ur_description/urdf/ur5_robot.urdf",
    "ur_description/meshes/ur5/collision/",
    "ur_description/README.md",
]
with zipfile.ZipFile(wheel) as z:
    for name in z.namelist():
        rel = name[len(src) + 1:] if name.startswith(src + "/") else None
        if rel and any(rel == k or (k.endswith("/") and rel.startswith(k)) for k in keep):
            out = dest / rel
            out.parent.mkdir(parents=True, exist_ok=True)
            out.write_bytes(z.read(name))
    lic = [n for n in z.namelist() if n.endswith(".dist-info/licenses/LICENSE")]
    (dest.parent / "LICENSE").write_bytes(z.read(lic[0]))
PY
du -sh kinematics/example-robot-data
