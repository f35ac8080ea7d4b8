# Sourced by tools/*.sh: find a Python >= 3.12 on this machine, make .venv, install the package.
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
VENV="${BAYESMETEOR_VENV:-$ROOT/.venv}"
find_python() {
  local c
  for c in python3.13 python3.12 python3 \
           "$HOME"/.pyenv/versions/3.13*/bin/python /root/.pyenv/versions/3.13*/bin/python \
           "$HOME"/.pyenv/versions/3.12*/bin/python /root/.pyenv/versions/3.12*/bin/python \
           /usr/local/bin/python3.1[2-9] /usr/bin/python3.1[2-9]; do
    if command -v "$c" >/dev/null 2>&1 &&
       "$c" -c 'import sys; sys.exit(0 if sys.version_info >= (3, 12) else 1)' 2>/dev/null; then
      command -v "$c"; return 0
    fi
  done
  echo "error: bayesmeteor needs Python >= 3.12 and none was found" >&2; return 1
}
if [ ! -x "$VENV/bin/python" ]; then
  PY="$(find_python)"
  echo "Using $PY ($("$PY" --version)) for $VENV" >&2
  "$PY" -m venv "$VENV"
fi
if ! "$VENV/bin/python" -c 'import bayesmeteor, pytest, hypothesis' 2>/dev/null ||
   [ "$ROOT/pyproject.toml" -nt "$VENV/.installed" ]; then
  "$VENV/bin/python" -m pip install --quiet --upgrade pip
  "$VENV/bin/python" -m pip install --quiet -e "$ROOT[dev]"
  touch "$VENV/.installed"
fi
export PATH="$VENV/bin:$PATH"
cd "$ROOT"
