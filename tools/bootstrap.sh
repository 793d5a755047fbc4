#!/usr/bin/env bash
# Bring the workspace to a built state, doing only what changed:
#   1. .venv (python3 -m venv) if missing;
#   2. pip install -r requirements.txt when requirements.txt (or the venv's
#      interpreter) changed since the last successful install;
#   3. colcon build when anything under src/ or config/ (or the pip set)
#      changed since the last successful build, or install/ is missing.
# Works on a machine without any ROS installed: ROS 2 Jazzy comes from pip.
# A second run with nothing changed only hashes a few files and exits.
#
# Environment: PYTHON (interpreter for a new venv, default python3),
#              IQV_BOOTSTRAP_FORCE=1 (reinstall and rebuild regardless).
set -euo pipefail

root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$root"

venv="$root/.venv"
req_stamp="$venv/.iqv-requirements.sha256"
build_stamp="$root/install/.iqv-build.sha256"
packages=(iqv_vessel_sim iqv_trajectory iqv_controller iqv_metrics)

log() { printf 'bootstrap: %s\n' "$*" >&2; }

# One bootstrap at a time per checkout (make demo and make test may overlap).
mkdir -p "$venv"
if command -v flock >/dev/null 2>&1; then
    exec 9>"$venv/.iqv-bootstrap.lock"
    flock 9
fi

# --- 1. the virtual environment --------------------------------------------
if [[ ! -x "$venv/bin/python" ]]; then
    python="${PYTHON:-python3}"
    log "creating .venv with $(command -v "$python")"
    "$python" -m venv "$venv"
fi
# colcon must never take the ROS wheels' files in .venv for workspace packages.
[[ -f "$venv/COLCON_IGNORE" ]] || touch "$venv/COLCON_IGNORE"

# --- 2. the pip set ----------------------------------------------------------
# pyvenv.cfg names the interpreter the venv was made from: a new Python means
# a new install even if requirements.txt is unchanged.
req_hash="$(cat requirements.txt "$venv/pyvenv.cfg" | sha256sum | cut -d' ' -f1)"
if [[ "${IQV_BOOTSTRAP_FORCE:-0}" == 1 || ! -f "$req_stamp" || "$(cat "$req_stamp")" != "$req_hash" ]]; then
    log "installing requirements.txt into .venv"
    rm -f "$req_stamp"
    "$venv/bin/python" -m pip install --progress-bar off -r requirements.txt
    printf '%s\n' "$req_hash" >"$req_stamp"
fi

# --- 3. the colcon build -----------------------------------------------------
# Key: the pip set plus the path and content of every file under src/ and
# config/ (caches excluded), so edits, additions, deletions and renames count
# and a mere touch does not.
tree_hash() {
    {
        printf '%s\n' "$req_hash"
        find src config colcon.meta \
            \( -name __pycache__ -o -name '*.egg-info' -o -name .pytest_cache \) -prune \
            -o -type f ! -name '*.pyc' -print0 \
            | LC_ALL=C sort -z | xargs -0 sha256sum
    } | sha256sum | cut -d' ' -f1
}
build_hash="$(tree_hash)"

installed=1
[[ -f install/setup.bash ]] || installed=0
for pkg in "${packages[@]}"; do
    [[ -d "install/$pkg" ]] || installed=0
done

if [[ "${IQV_BOOTSTRAP_FORCE:-0}" == 1 || "$installed" == 0 || ! -f "$build_stamp" \
      || "$(cat "$build_stamp")" != "$build_hash" ]]; then
    log "colcon build"
    rm -f "$build_stamp"
    # Run colcon with the venv's interpreter so the installed executables'
    # shebangs point at .venv/bin/python. --base-paths keeps colcon out of
    # .venv (whose site-packages hold package.xml files of the ROS wheels).
    (
        # shellcheck disable=SC1091
        source "$venv/bin/activate"
        colcon --log-base log build \
            --base-paths src \
            --build-base build \
            --install-base install \
            --event-handlers status-
    )
    printf '%s\n' "$build_hash" >"$build_stamp"
fi

# --- 4. the real ROS 2 command line and launch (the launch tier) -------------
# ros2cli, launch, launch_ros and launch_testing, with composition_interfaces
# (which launch_ros.actions imports) and tf2_msgs (the simulator's /tf) built
# by colcon from the pip wheels. A stock ROS 2 install has them all: a `ros2`
# on PATH is used as it is. Otherwise they come from ../shared/ros2-tools
# (IQV_ROS2_TOOLS to point elsewhere), installed into .venv/ros2-tools, which
# tools/ros-env puts on the paths. Only the build is kept there; the sources
# are copied in, never into the repository.
ros2_tools_src="${IQV_ROS2_TOOLS:-$root/../shared/ros2-tools}"
ros2_tools="$venv/ros2-tools"
ros2_tools_stamp="$ros2_tools/.iqv-ros2-tools.sha256"
if command -v ros2 >/dev/null 2>&1 && [[ "$(command -v ros2)" != "$ros2_tools"/* ]]; then
    log "ros2 found at $(command -v ros2): the launch tier uses that ROS installation"
elif [[ ! -d "$ros2_tools_src/wheels" ]]; then
    log "no ros2 on PATH and no $ros2_tools_src: ros2 launch/run and launch_testing are not installed; the launch tier (tests/nodes/test_launch_tools.py) skips, and fails under CI"
else
    tools_hash="$(
        {
            printf '%s\n' "$req_hash" "ros2-tools recipe 1"
            (cd "$ros2_tools_src" && find . -type f -print0 | LC_ALL=C sort -z | xargs -0 sha256sum)
        } | sha256sum | cut -d' ' -f1
    )"
    if [[ "${IQV_BOOTSTRAP_FORCE:-0}" == 1 || ! -f "$ros2_tools_stamp" || "$(cat "$ros2_tools_stamp")" != "$tools_hash" ]]; then
        log "installing ros2 command line and launch from $ros2_tools_src into .venv/ros2-tools"
        rm -rf "$ros2_tools"
        mkdir -p "$ros2_tools/src"
        # the cmake and rosidl generator wheels an interface package build needs (pins from that folder)
        grep -E '^ros-jazzy-' "$ros2_tools_src/requirements-rosidl.txt" | sed 's/[[:space:]]*#.*//' >"$ros2_tools/requirements-rosidl.txt"
        "$venv/bin/python" -m pip install --progress-bar off -r "$ros2_tools/requirements-rosidl.txt"
        "$venv/bin/python" -m pip install --progress-bar off --no-index --no-deps --target "$ros2_tools/site" \
            "$ros2_tools_src"/wheels/*.whl
        # launch_testing's pytest plugin would break every pytest >= 9 run once importable
        "$venv/bin/python" "$ros2_tools_src/patch_launch_testing_pytest9.py" "$ros2_tools/site" >&2
        for pkg in composition_interfaces tf2_msgs; do
            cp -R "$ros2_tools_src/$pkg" "$ros2_tools/src/$pkg"
        done
        chmod -R u+w "$ros2_tools/src"
        # tf2_msgs installs the ros1_bridge mapping rule, which that copy leaves out (unused here)
        [[ -f "$ros2_tools/src/tf2_msgs/tfmessage_bridge_mapping_rule.yaml" ]] \
            || : >"$ros2_tools/src/tf2_msgs/tfmessage_bridge_mapping_rule.yaml"
        touch "$ros2_tools/COLCON_IGNORE"
        log "colcon build composition_interfaces tf2_msgs (about a minute, once)"
        (
            # shellcheck disable=SC1091
            source "$venv/bin/activate"
            export AMENT_PREFIX_PATH="$VIRTUAL_ENV"
            cd "$ros2_tools"
            colcon --log-base log build \
                --base-paths src \
                --build-base build \
                --install-base install \
                --event-handlers status- console_cohesion- \
                --cmake-args "-DCMAKE_PROJECT_INCLUDE=$ros2_tools_src/pip_wheel_fix.cmake" -DBUILD_TESTING=OFF
        )
        printf '%s\n' "$tools_hash" >"$ros2_tools_stamp"
    fi
fi
