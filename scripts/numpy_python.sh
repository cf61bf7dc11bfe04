# Sourced by the scripts that run perf_gate.py: numpy_python prints a Python that has numpy
# (PYTHON, else python3 in PATH, else /usr/bin/python3: on this project's Debian machines the first
# python3 in PATH lacks numpy), or nothing.
numpy_python() {
  local p
  for p in ${PYTHON:-} "$(command -v python3 2>/dev/null)" /usr/bin/python3; do
    if [ -n "$p" ] && [ -x "$p" ] && "$p" -c "import numpy" 2>/dev/null; then echo "$p"; return; fi
  done
}
