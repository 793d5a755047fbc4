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
