#!/usr/bin/env bash
# The test command: set up (venv, wheels, colcon build; seconds when done), then run all tests.
# Extra arguments go to pytest, e.g. scripts/test.sh -k ppca
set -euo pipefail
# shellcheck disable=SC1091
source "$(dirname "${BASH_SOURCE[0]}")/workspace.sh"
# Keep DDS traffic of the tests away from other ROS graphs on this machine.
export ROS_DOMAIN_ID="${ROS_DOMAIN_ID:-$(( ($$ % 100) + 100 ))}"
set +e
python -m pytest -c test/pytest.ini --rootdir test -ra -q -p no:cacheprovider "$@"
rc=$?
set -e
if [ "$rc" -eq 5 ]; then
  echo "test.sh: pytest collected no tests: failing" >&2
  exit 1
fi
exit "$rc"
