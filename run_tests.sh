#!/usr/bin/env bash
# README command 2: lint, format check, type check and the test suite.
#   ./run_tests.sh                      # everything
#   ./run_tests.sh -m "not slow" -x     # extra arguments go to pytest
#   ./run_tests.sh test/physics         # only these paths
#   TUMBLE_DEPS=oldest ./run_tests.sh   # pytest with the oldest supported versions
#                                       # (.venv-oldest, requirements-oldest.txt)
# Exits non-zero when any step fails; pytest's "no tests collected" (exit 5) is a failure.
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")"
# shellcheck source=scripts/setup_env.sh
source scripts/setup_env.sh

failed=()
step() {
    local name="$1"
    shift
    echo "== $name: $*"
    if ! "$@"; then
        failed+=("$name")
    fi
}

# bench/ is optional (git keeps no empty directory).
lint_paths=(tumble_ros test)
[ -d bench ] && lint_paths+=(bench)

# ruff only in the pinned venv: it is the same pin in both and reads nothing but the sources,
# so a second run would repeat the first. mypy in both: it checks the calls against each
# venv's own libraries (an API a floor lacks is an error there).
if [ "${TUMBLE_DEPS:-pinned}" = pinned ]; then
    step "ruff check" ruff check "${lint_paths[@]}"
    step "ruff format" ruff format --check "${lint_paths[@]}"
else
    echo "== ruff: runs with the pinned venv only (TUMBLE_DEPS=${TUMBLE_DEPS})"
fi
step "mypy" mypy tumble_ros

# Test the whole of test/ unless the arguments name paths or test ids themselves.
pytest_args=("$@")
names_a_path=0
for arg in "$@"; do
    case "$arg" in
        -*) ;;
        *::*) names_a_path=1 ;;
        *) [ -e "$arg" ] && names_a_path=1 ;;
    esac
done
[ "$names_a_path" -eq 1 ] || pytest_args=(test "${pytest_args[@]}")

if [ "${#failed[@]}" -gt 0 ]; then
    echo "== failed before pytest: ${failed[*]}" >&2
fi
echo "== pytest: python -m pytest ${pytest_args[*]}"
pytest_status=0
python -m pytest "${pytest_args[@]}" || pytest_status=$?
if [ "$pytest_status" -eq 5 ]; then
    echo "== pytest collected no tests: counted as a failure" >&2
fi
if [ "$pytest_status" -ne 0 ]; then
    failed+=("pytest (exit $pytest_status)")
fi
if [ "${#failed[@]}" -gt 0 ]; then
    echo "== FAILED: ${failed[*]}" >&2
    exit 1
fi
