#!/usr/bin/env bash
# Build the reference Safety-Gymnasium 1.0.0 (Python 3.10, MuJoCo 2.3.3) in the virtualenv DIR, for the
# fidelity benchmark and cross-checks (benchmarks/reference_data/README.md). safeil never needs it.
#   bash benchmarks/reference_env.sh DIR        (exit 1 when no Python 3.10 is found)
set -euo pipefail
target=${1:?usage: reference_env.sh DIR}
if [ -x "$target/bin/python" ] && "$target/bin/python" -c "import safety_gymnasium" 2>/dev/null; then
  exit 0
fi
python310=""
for candidate in "$(command -v python3.10 || true)" "$(pyenv root 2>/dev/null || true)"/versions/3.10*/bin/python; do
  # A pyenv shim exists for every installed version but runs only where that version is selected.
  if [ -n "$candidate" ] && "$candidate" -c "import sys; assert sys.version_info[:2] == (3, 10)" 2>/dev/null; then
    python310=$candidate; break
  fi
done
if [ -z "$python310" ]; then echo "reference_env.sh: no Python 3.10 found (python3.10 or pyenv)" >&2; exit 1; fi
"$python310" -m venv "$target"
"$target/bin/pip" install --quiet --no-deps safety-gymnasium==1.0.0 gymnasium-robotics==1.2.2
"$target/bin/pip" install --quiet "gymnasium==0.28.1" "mujoco==2.3.3" "numpy<1.24" xmltodict pyyaml imageio \
  pygame jinja2 "pettingzoo<1.25"
"$target/bin/python" -c "import safety_gymnasium" 2>/dev/null
