#!/usr/bin/env bash
# Install artic-sim for development on a fresh Debian machine (root or sudo) or any Linux with
# a supported Python (pyproject.toml's requires-python): the Debian packages for headless EGL
# rendering and Xvfb, then a project virtual environment `.venv/` (created, or reused and
# brought to the lock) holding the package (editable) with every extra the tests need, at the
# exact versions of requirements-lock.txt.
#
# A venv is used whatever the interpreter: Debian's apt python3 refuses `pip install` outside
# one (PEP 668). Already inside an activated venv (VIRTUAL_ENV set), that venv is used instead.
#   PYTHON=/path/to/python3   the interpreter the venv is made from
#   ARTIC_VENV=DIR            another venv folder (made if absent) instead of .venv
#   ARTIC_LOCK=FILE | none    other pins, or none: the newest releases within pyproject.toml's
#                             ranges (what `scripts/lock.sh` and `scripts/test.sh --latest` use)
set -euo pipefail
cd "$(dirname "$0")/.."

SUDO=""
if [ "$(id -u)" != 0 ]; then SUDO="sudo"; fi
PY=${PYTHON:-python3}
LOCK=${ARTIC_LOCK:-requirements-lock.txt}
EXTRAS="dev,train,corpus,cluster"

# The supported Python range, from pyproject.toml (requires-python = ">=A.B,<C.D").
range=$(sed -n 's/^requires-python = ">=\([0-9.]*\),<\([0-9.]*\)"/\1 \2/p' pyproject.toml)
if ! "$PY" - $range <<'EOF'
import sys
lo, hi = (tuple(int(x) for x in v.split(".")) for v in sys.argv[1:3])
here = sys.version_info[:2]
if not lo <= here < hi:
    print(f"error: {sys.executable}: Python {here[0]}.{here[1]} is outside artic-sim's supported "
          f"range >={sys.argv[1]},<{sys.argv[2]}; run with PYTHON=/path/to/python3.11 (or 3.12, 3.13)",
          file=sys.stderr)
    sys.exit(2)
EOF
then exit 2; fi

apt_install() {
  local missing=""
  for p in "$@"; do dpkg -s "$p" >/dev/null 2>&1 || missing="$missing $p"; done
  if [ -n "$missing" ]; then
    $SUDO apt-get update -qq
    DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq $missing >/dev/null
  fi
}

if command -v apt-get >/dev/null 2>&1; then
  apt_install libegl1 libegl-mesa0 libgl1-mesa-dri libgles2 libosmesa6 libglfw3 xvfb
  # headless Chromium, for the test that opens the exported viewer page (test_gltf.py)
  apt_install chromium || echo "note: no Debian chromium; the viewer page's browser test skips"
  # festival's diphone voices of real speakers, for the training corpus's recorded-voice renditions
  # (recipes/voices, artic_sim.corpora.diphone_voices) and their tests
  apt_install festival festvox-kallpc16k festvox-kdlpc16k festvox-itapc16k festvox-italp16k \
    festvox-czech-machac festvox-czech-dita || echo "note: no Debian festival voices; the diphone-voice tests skip"
  # Debian splits venv/ensurepip out of python3: needed only when the venv is made from it.
  if [ -z "${VIRTUAL_ENV:-}" ] && ! "$PY" -c "import ensurepip, venv" >/dev/null 2>&1; then
    ver=$("$PY" -c 'import sys; print(f"{sys.version_info[0]}.{sys.version_info[1]}")')
    apt_install "python${ver}-venv"
  fi
fi

if [ -n "${ARTIC_VENV:-}" ]; then
  VENV="$ARTIC_VENV"
elif [ -n "${VIRTUAL_ENV:-}" ]; then
  VENV="$VIRTUAL_ENV"
else
  VENV=.venv
fi
if [ ! -x "$VENV/bin/python" ]; then "$PY" -m venv "$VENV"; fi
VPY="$VENV/bin/python"
# In a user's activated venv, .venv/ points at it, so the README's `.venv/bin/sim-animate` works
if [ -z "${ARTIC_VENV:-}" ] && [ "$VENV" != .venv ] && [ ! -e .venv ]; then
  ln -s "$(cd "$VENV" && pwd)" .venv
  echo "note: .venv -> $VENV (the active venv)"
fi

CONSTRAINTS=()
if [ "$LOCK" != none ]; then CONSTRAINTS=(-c "$LOCK"); fi
"$VPY" -m pip install -q --upgrade "pip>=23" "${CONSTRAINTS[@]}"
# An existing venv is brought to the lock by pip, except where two distributions share one
# import package (scripts/pins.py): those are removed first.
"$VPY" scripts/pins.py stale "$LOCK" | xargs -r "$VPY" -m pip uninstall -q -y
"$VPY" -m pip install -q "${CONSTRAINTS[@]}" -e ".[$EXTRAS]"
# three.js and the Khronos glTF validator, only for the tests of the glTF export (the
# exported page uses neither): npm packages in the venv's node_modules
if command -v npm >/dev/null 2>&1; then
  npm install --silent --no-audit --no-fund --prefix "$VENV" \
    three@0.187.0 gltf-validator@2.0.0-dev.3.10 >/dev/null \
    || echo "note: npm install failed; the three.js and validator tests of the glTF export skip"
fi
"$VPY" -m pip check >/dev/null || { "$VPY" -m pip check; exit 1; }
"$VPY" -c "import artic_sim, mujoco, casadi, torch, pyrender; print('artic-sim installed in $VENV: mujoco', mujoco.__version__, '| casadi', casadi.__version__, '| torch', torch.__version__, '| pins: ${LOCK}')"
