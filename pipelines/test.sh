#!/usr/bin/env bash
# Install grit into a virtual environment (created or reused) and run the test suite.
source "$(dirname "$0")/_env.sh"
ruff check grit_cli tests
ruff format --check --quiet grit_cli tests
export GRIT_REQUIRE_DATA="${GRIT_REQUIRE_DATA:-1}"  # CI fails, not skips, without ../shared/data
exec python -m pytest -q "$@"
