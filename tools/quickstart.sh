#!/usr/bin/env bash
# Set up (first run only) and run the main job on the bundled Winchcombe fireball.
source "$(dirname "$0")/env.sh"
bayesmeteor info example:winchcombe
