#!/usr/bin/env bash
# find_python.sh [X.Y ...]: print the path of the first Python interpreter found, in the order given
# (default: 3.13 then 3.11, the two Pythons bpy has wheels for). Looks on PATH (pythonX.Y), then in pyenv's
# versions (whose shims answer only when PYENV_VERSION selects them), then uv's managed Pythons. Exit 1 if none.
set -u
wanted=("$@")
[ ${#wanted[@]} -gt 0 ] || wanted=(3.13 3.11)
works() { "$1" -c "import sys, venv; sys.exit(sys.version_info[:2] != tuple(map(int, '$2'.split('.'))))" 2>/dev/null; }
for v in "${wanted[@]}"; do
  c=$(command -v "python$v" 2>/dev/null) && works "$c" "$v" && { echo "$c"; exit 0; }
  if command -v pyenv >/dev/null 2>&1; then
    for c in "$(pyenv root)"/versions/"$v"*/bin/python"$v"; do
      [ -x "$c" ] && works "$c" "$v" && { echo "$c"; exit 0; }
    done
  fi
  for c in "$HOME"/.local/share/uv/python/cpython-"$v"*/bin/python"$v"; do
    [ -x "$c" ] && works "$c" "$v" && { echo "$c"; exit 0; }
  done
done
exit 1
