#!/usr/bin/env bash
# Set up (first run only) and run the default test suite (slow tests excluded).
source "$(dirname "$0")/env.sh"
python -m pytest -q "$@"
