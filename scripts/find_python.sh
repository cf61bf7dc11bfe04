# shellcheck shell=bash
# Sourced by the scripts and launchers that run Python. find_python [MODULE...] prints the first
# interpreter that imports every MODULE (default: numpy), trying $PYTHON, then python3 on PATH,
# then /usr/bin/python3 (a distribution's, which has its numpy, h5py and matplotlib packages where
# another python3 earlier on PATH may not), or prints nothing.
find_python() {
  local modules=${*:-numpy} p
  for p in ${PYTHON:-} "$(command -v python3 2>/dev/null)" /usr/bin/python3; do
    if [ -n "$p" ] && [ -x "$p" ] && "$p" -c "import ${modules// /, }" 2>/dev/null; then
      echo "$p"
      return
    fi
  done
}
