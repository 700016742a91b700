#!/usr/bin/env bash
# Set up wcrl on a fresh machine: a virtual environment in .venv with CPU PyTorch and wcrl
# installed editable with its test, camera and teleop extras. Idempotent: re-running only installs what is missing.
#   WCRL_PYTHON=python3.11 bash scripts/setup.sh
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${WCRL_PYTHON:-python3}
if [ ! -x .venv/bin/python ]; then
  "$PY" -m venv .venv
fi
# torch first, pinned: an unpinned requirement would pull a multi-GB CUDA build. 2.13.0 is the
# CPU build this project is tested with (other machines: add --index-url https://download.pytorch.org/whl/cpu).
.venv/bin/python -m pip install -q --disable-pip-version-check "torch==2.13.0"
.venv/bin/python -m pip install -q --disable-pip-version-check -e ".[test,camera,teleop]"
# the head-control face detector's MTCNN weights ship in facenet-pytorch; its code (and its torch<2.3
# pin) is not used, so it is installed without dependencies (wcrl/interfaces/camera.py)
.venv/bin/python -m pip install -q --disable-pip-version-check --no-deps "facenet-pytorch==2.6.0"
.venv/bin/python -c "import wcrl.envs, torchrl, pybullet; print('wcrl ready: torchrl', torchrl.__version__)"
# ROS 1 for the deployment node and its hardware-in-the-loop tests (issue 6): Debian's ros-core and
# rospy packages (as root with apt-get), made importable from the venv by a .pth that APPENDS
# /usr/lib/python3/dist-packages after the venv's own paths (venv packages win). Without root the
# ROS integration tests skip (tests/test_deploy.py).
ROS_PKGS="ros-core python3-rospy python3-std-msgs python3-sensor-msgs python3-nav-msgs python3-geometry-msgs"
if [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null 2>&1; then
  if ! command -v roscore >/dev/null 2>&1 || ! /usr/bin/python3 -c "import rospy, sensor_msgs.msg, nav_msgs.msg, geometry_msgs.msg" >/dev/null 2>&1; then
    export DEBIAN_FRONTEND=noninteractive
    apt-get install -y -qq --no-install-recommends $ROS_PKGS >/dev/null 2>&1 \
      || { apt-get update -qq >/dev/null 2>&1 && apt-get install -y -qq --no-install-recommends $ROS_PKGS >/dev/null; } \
      || echo "note: installing ROS ($ROS_PKGS) failed: the ROS deployment tests will be skipped"
  fi
elif ! command -v roscore >/dev/null 2>&1; then
  echo "note: not root (or no apt-get) and ROS is not installed: the ROS deployment tests will be skipped"
fi
# Xvfb, a virtual X server, for the screenshot of the real teleop window (tests/test_teleop_assist.py,
# scripts/teleop_screenshot.py -> docs/teleop_assist.png): as root with apt-get; without it that test skips.
if [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null 2>&1; then
  if ! command -v Xvfb >/dev/null 2>&1; then
    export DEBIAN_FRONTEND=noninteractive
    apt-get install -y -qq --no-install-recommends xvfb >/dev/null 2>&1 \
      || { apt-get update -qq >/dev/null 2>&1 && apt-get install -y -qq --no-install-recommends xvfb >/dev/null; } \
      || echo "note: installing Xvfb (xvfb) failed: the teleop screenshot test will be skipped"
  fi
elif ! command -v Xvfb >/dev/null 2>&1; then
  echo "note: not root (or no apt-get) and Xvfb is not installed: the teleop screenshot test will be skipped"
fi
if [ -d /usr/lib/python3/dist-packages/rospy ]; then
  SITE=$(.venv/bin/python -c "import sysconfig; print(sysconfig.get_paths()['purelib'])")
  echo "/usr/lib/python3/dist-packages" > "$SITE/zz_ros_dist_packages.pth"
  .venv/bin/python -c "import rospy, sensor_msgs.msg, nav_msgs.msg, geometry_msgs.msg; print('ROS 1 ready: rospy from', rospy.__file__)"
fi
