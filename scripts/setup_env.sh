# shellcheck shell=bash
# Prepare the tumble_ros development environment and enter it.
#
#   source scripts/setup_env.sh   # prepare, then keep the environment in this shell
#   bash scripts/setup_env.sh     # only prepare (venv, requirements, colcon build)
#
# What it does, from the repository root:
#   1. checks for Python 3.11 and the GNU OpenMP runtime (libgomp; installed with
#      apt-get when missing and running as root);
#   2. creates .venv if missing and installs requirements.txt into it, again only when
#      requirements.txt (or the pip pin below) changed since the last install;
#   3. builds the package with colcon (no ROS from apt needed: the ROS 2 Jazzy wheels
#      in the venv are the underlay) into build/ and install/, logging to
#      .cache/colcon-build.log;
#   4. sources install/setup.bash, puts install/tumble_ros/lib/tumble_ros (the console
#      scripts `predictor` and `tumble-forecast`) on PATH and sets NUMBA_CACHE_DIR,
#      NUMBA_THREADING_LAYER and MYPY_CACHE_DIR.
#
# Environment:
#   TUMBLE_PYTHON  the interpreter for a new venv (default: python3.11, else python3 if it
#                  is 3.11).
#   TUMBLE_DEPS    which dependency set: `pinned` (default: requirements.txt in .venv, built
#                  into build/ and install/) or `oldest` (the oldest supported versions,
#                  requirements-oldest.txt in .venv-oldest, built into .cache/oldest/build
#                  and .cache/oldest/install, so the two never share an install whose
#                  console scripts name the other venv's interpreter). Use a new shell to
#                  switch: the environment of one set stays on PATH once sourced.

# pip itself is pinned here (it cannot sensibly upgrade itself from requirements.txt).
_TUMBLE_PIP_VERSION="26.3"

_tumble_log() { printf '[setup_env] %s\n' "$*" >&2; }

_tumble_prepend() {
    # _tumble_prepend VAR DIR: put DIR first in the :-separated VAR, once.
    local current="${!1:-}"
    case ":$current:" in
        *":$2:"*) ;;
        *) export "$1=$2${current:+:$current}" ;;
    esac
}

_tumble_find_python() {
    local candidate
    for candidate in ${TUMBLE_PYTHON:-} python3.11 python3; do
        if command -v "$candidate" >/dev/null 2>&1 &&
            "$candidate" -c 'import sys; sys.exit(sys.version_info[:2] != (3, 11))' 2>/dev/null; then
            command -v "$candidate"
            return 0
        fi
    done
    _tumble_log "Python 3.11 not found (the ros-jazzy wheels are built for CPython 3.11);" \
        "set TUMBLE_PYTHON to a python3.11 interpreter"
    return 1
}

_tumble_apt_install() {
    # Installs Debian packages when we are root and apt-get exists; otherwise says what to do.
    if [ "$(id -u)" -eq 0 ] && command -v apt-get >/dev/null 2>&1; then
        _tumble_log "installing $* with apt-get"
        # one apt-get at a time: the two venvs may be prepared at once (.ci/run), and apt
        # refuses a second process while the first holds its lock
        (
            flock 8 || exit 1
            DEBIAN_FRONTEND=noninteractive apt-get update -qq >/dev/null &&
                DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends "$@" >/dev/null
        ) 8>"${TMPDIR:-/tmp}/tumble_ros_apt.lock"
    else
        _tumble_log "missing system package(s): $* (run: sudo apt-get install $*)"
        return 1
    fi
}

_tumble_ensure_libgomp() {
    # numba's "omp" threading layer (thread-safe, unlike "workqueue") loads libgomp.so.1.
    if "$1" -c 'import ctypes; ctypes.CDLL("libgomp.so.1")' 2>/dev/null; then
        return 0
    fi
    _tumble_apt_install libgomp1
}

_tumble_select() {
    # _tumble_select REPO: sets the venv, requirements file and colcon bases of TUMBLE_DEPS.
    case "${TUMBLE_DEPS:-pinned}" in
        pinned)
            _tumble_venv="$1/.venv"
            _tumble_requirements="$1/requirements.txt"
            _tumble_base="$1"
            _tumble_build_log="$1/.cache/colcon-build.log"
            _tumble_numba_cache="$1/.cache/numba"
            _tumble_mypy_cache="$1/.mypy_cache"
            ;;
        oldest)
            _tumble_venv="$1/.venv-oldest"
            _tumble_requirements="$1/requirements-oldest.txt"
            _tumble_base="$1/.cache/oldest"
            _tumble_build_log="$1/.cache/oldest/colcon-build.log"
            # numba's cache is per version: two versions sharing one would overwrite it.
            _tumble_numba_cache="$1/.cache/oldest/numba"
            _tumble_mypy_cache="$1/.cache/oldest/mypy"
            ;;
        *)
            _tumble_log "TUMBLE_DEPS=${TUMBLE_DEPS}: expected pinned or oldest"
            return 1
            ;;
    esac
}

_tumble_prepare() {
    # Runs in a subshell under a lock (see _tumble_setup_env). Every step checks its own
    # status: set -e is not in force when the caller sources this file from `if` or `||`.
    set -o pipefail
    local repo="$1" venv="$_tumble_venv" requirements="$_tumble_requirements" python stamp wanted
    local name="${requirements##*/}"

    python="$(_tumble_find_python)" || return 1
    _tumble_ensure_libgomp "$python" || return 1

    if [ ! -x "$venv/bin/python" ]; then
        _tumble_log "creating $venv with $python"
        if ! "$python" -m venv "$venv" 2>/dev/null; then
            # Debian's python3 without python3-venv (no ensurepip) leaves a broken venv.
            rm -rf "$venv"
            _tumble_apt_install python3-venv || return 1
            "$python" -m venv "$venv" || return 1
        fi
    fi
    if ! "$venv/bin/python" -c 'import sys; sys.exit(sys.version_info[:2] != (3, 11))'; then
        _tumble_log "$venv is not a Python 3.11 venv: remove it and run again"
        return 1
    fi

    stamp="$venv/.tumble_requirements.sha256"
    wanted="$({
        cat "$requirements"
        echo "pip==$_TUMBLE_PIP_VERSION"
        "$venv/bin/python" -c 'import sys; print(sys.version)'
    } | sha256sum | cut -d' ' -f1)" || return 1
    if [ ! -f "$stamp" ] || [ "$(cat "$stamp")" != "$wanted" ]; then
        _tumble_log "installing $name into ${venv##*/} (this takes a few minutes the first time)"
        export PIP_DISABLE_PIP_VERSION_CHECK=1 PIP_NO_INPUT=1 PIP_PROGRESS_BAR=off
        "$venv/bin/python" -m pip install --quiet "pip==$_TUMBLE_PIP_VERSION" || return 1
        "$venv/bin/python" -m pip install --quiet -r "$requirements" || return 1
        echo "$wanted" >"$stamp" || return 1
    fi

    # colcon finds the pip-installed ROS packages through the venv's ament index.
    export VIRTUAL_ENV="$venv"
    _tumble_prepend PATH "$venv/bin"
    _tumble_prepend AMENT_PREFIX_PATH "$venv"
    cd "$repo" || return 1
    mkdir -p "$_tumble_base" || return 1
    # A private COLCON_HOME: a developer's ~/.colcon/defaults.yaml (symlink-install, say)
    # must not change what this build does. Not --symlink-install: ament_python
    # symlink installs break on data files and console scripts.
    if ! COLCON_HOME="$repo/.cache/colcon" colcon --log-base "$_tumble_base/log" build \
        --base-paths . --build-base "$_tumble_base/build" --install-base "$_tumble_base/install" \
        --event-handlers console_direct+ desktop_notification- terminal_title- status- \
        >"$_tumble_build_log" 2>&1; then
        _tumble_log "colcon build failed; the end of ${_tumble_build_log#"$repo"/}:"
        tail -n 40 "$_tumble_build_log" >&2
        return 1
    fi
}

_tumble_setup_env() {
    local repo
    repo="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)" || return 1
    mkdir -p "$repo/.cache" || return 1
    _tumble_select "$repo" || return 1

    # One preparation at a time per venv of a work tree (two shells running the tests at once
    # would otherwise install into the same venv and build into the same build/ and install/);
    # the two venvs have their own of each, and may be prepared at once (.ci/run does).
    (
        flock 9 || exit 1
        _tumble_prepare "$repo"
    ) 9>"$repo/.cache/setup_env.${TUMBLE_DEPS:-pinned}.lock" || return 1

    export VIRTUAL_ENV="$_tumble_venv"
    _tumble_prepend PATH "$VIRTUAL_ENV/bin"
    _tumble_prepend AMENT_PREFIX_PATH "$VIRTUAL_ENV"

    # colcon's setup scripts read variables that may be unset.
    local had_nounset=0
    case $- in *u*) had_nounset=1 ;; esac
    set +u
    # shellcheck disable=SC1091
    source "$_tumble_base/install/setup.bash"
    local rc=$?
    [ "$had_nounset" -eq 1 ] && set -u
    if [ "$rc" -ne 0 ]; then
        _tumble_log "sourcing install/setup.bash failed"
        return 1
    fi

    # ament_python puts console scripts in lib/<package>/ (for `ros2 run`), not on PATH.
    _tumble_prepend PATH "$_tumble_base/install/tumble_ros/lib/tumble_ros"
    hash -r

    # numba checks a cached kernel only against its own file, not the files of the functions
    # it calls: a change to physics/earth.py would leave the kernels that inline it stale. So
    # the cache is one directory per digest of every module that uses numba, and the others go.
    local digest
    digest=$(grep -rl --include='*.py' numba "$repo/tumble_ros" | LC_ALL=C sort | xargs cat |
        sha1sum | cut -c1-16)
    if [ -d "$_tumble_numba_cache" ]; then
        find "$_tumble_numba_cache" -mindepth 1 -maxdepth 1 ! -name "$digest" -exec rm -rf {} +
    fi
    export NUMBA_CACHE_DIR="$_tumble_numba_cache/$digest"
    # mypy's cache holds what it read of the venv's libraries: one per venv.
    export MYPY_CACHE_DIR="$_tumble_mypy_cache"
    # The forecast code calls numba kernels from several threads: it needs a thread-safe
    # threading layer, and tbb is not installed.
    export NUMBA_THREADING_LAYER=omp
    mkdir -p "$NUMBA_CACHE_DIR"
}

if [ "${BASH_SOURCE[0]}" = "$0" ]; then
    # Run as a script: prepare only; the environment ends with this process.
    set -euo pipefail
    _tumble_setup_env
    _tumble_log "ready; 'source scripts/setup_env.sh' to enter the environment"
else
    _tumble_setup_env
    _tumble_status=$?
    unset -f _tumble_log _tumble_prepend _tumble_find_python _tumble_apt_install \
        _tumble_ensure_libgomp _tumble_select _tumble_prepare _tumble_setup_env
    unset _tumble_venv _tumble_requirements _tumble_base _tumble_build_log _tumble_numba_cache \
        _tumble_mypy_cache
    # shellcheck disable=SC2317  # reached when sourced
    return "$_tumble_status"
fi
