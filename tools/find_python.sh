#!/bin/sh
# find_python.sh X.Y: print the path of a CPython X.Y interpreter (on PATH, else one of
# pyenv's versions), or say what to do and fail.  Used by the Makefile to pick the Python
# of a ROS 2 distribution's wheels (Jazzy: 3.12, Kilted: 3.11).
want="$1"
major=${want%%.*}
minor=${want#*.}
root=$(pyenv root 2>/dev/null || echo "$HOME/.pyenv")
for p in "python$want" "$root"/versions/"$want".*/bin/"python$want" "/usr/bin/python$want" \
    "/usr/local/bin/python$want"; do
  if "$p" -c "import sys; sys.exit(sys.version_info[:2] != ($major, $minor))" 2>/dev/null; then
    "$p" -c 'import sys; print(sys.executable)'
    exit 0
  fi
done
echo "no Python $want found: install it (e.g. pyenv install $want) or set PYTHON=..." >&2
exit 1
