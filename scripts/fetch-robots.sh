#!/usr/bin/env bash
# Re-fetches the published robots shipped under kinematics/example-robot-data/ from
# PyPI's example-robot-data wheel: the Franka Panda (panda_description, Apache-2.0) and
# the UR5 (ur_description, BSD), only their URDF, collision meshes, README and licence.
# Usage: scripts/fetch-robots.sh [VERSION] (default 6.0.0, the shipped one), or
# WHEEL=path/to/example_robot_data-*.whl scripts/fetch-robots.sh for a wheel at hand;
# then `git status kinematics/example-robot-data` shows what changed.
# It also re-fetches the KUKA LBR iiwa 14 R820 under kinematics/rtb-data/ from PyPI's
# rtb-data 2.0.0 wheel (MIT), which carries ROS-Industrial's kuka_lbr_iiwa_support
# (Apache-2.0): its URDF and collision meshes (RTB_WHEEL=path for a wheel at hand).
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

# The iiwa 14 R820: rtb-data keeps ROS-Industrial's package as kuka_lbr_iiwa; it is
# written back under its package name, kuka_lbr_iiwa_support, so that the URDF's own
# package://kuka_lbr_iiwa_support/... names resolve in its tree.
if [ -n "${RTB_WHEEL:-}" ]; then
    rtb="$RTB_WHEEL"
else
    python3 -m pip download --no-deps --only-binary=:all: -d "$tmp" "rtb-data==2.0.0"
    rtb=$(ls "$tmp"/rtb_data-*.whl)
fi
python3 - "$rtb" <<'PY'
import sys, zipfile, pathlib
src = "rtbdata/xacro/kuka_description/kuka_lbr_iiwa/"
dest = pathlib.Path("kinematics/rtb-data/kuka_lbr_iiwa_support")
keep = ["urdf/lbr_iiwa_14_r820.urdf", "meshes/lbr_iiwa_14_r820/collision/"]
with zipfile.ZipFile(sys.argv[1]) as z:
    for name in z.namelist():
        rel = name[len(src):] if name.startswith(src) else None
        if rel and any(rel == k or (k.endswith("/") and rel.startswith(k)) for k in keep):
            out = dest / rel
            out.parent.mkdir(parents=True, exist_ok=True)
            out.write_bytes(z.read(name))
PY
# The Apache-2.0 text of ROS-Industrial's package (rtb-data ships none): the same
# licence as panda_description's.
cp kinematics/example-robot-data/robots/panda_description/LICENSE \
    kinematics/rtb-data/kuka_lbr_iiwa_support/LICENSE
du -sh kinematics/rtb-data
