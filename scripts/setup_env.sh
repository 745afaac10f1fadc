#!/usr/bin/env bash
# Set up everything VolViz needs on this machine; quick no-op when done.
#  - Debian packages (Mesa's EGL for the headless GPU, libLLVM 19 for
#    Mitsuba's LLVM backend), installed with apt where missing;
#  - .venv with a Python 3.13 interpreter found on the machine (pyenv's
#    3.13.x, else python3.13 on PATH) and the pinned requirements.txt.
set -euo pipefail
root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
venv="$root/.venv"
stamp="$venv/.volviz-requirements.sha256"
log() { echo "setup: $*" >&2; }

APT_PACKAGES=(libegl1 libegl-mesa0 libgl1-mesa-dri libgbm1 libllvm19)
missing=()
for pkg in "${APT_PACKAGES[@]}"; do
  dpkg -s "$pkg" >/dev/null 2>&1 || missing+=("$pkg")
done
if ((${#missing[@]})); then
  log "installing Debian packages: ${missing[*]}"
  if [[ $(id -u) -eq 0 ]]; then sudo=(); elif command -v sudo >/dev/null; then sudo=(sudo); else
    log "error: need root (or sudo) to apt-get install ${missing[*]}"; exit 1; fi
  "${sudo[@]}" apt-get update -qq
  DEBIAN_FRONTEND=noninteractive "${sudo[@]}" apt-get install -y -qq --no-install-recommends "${missing[@]}" >&2
fi

find_python() {
  local candidate
  if command -v pyenv >/dev/null 2>&1; then
    for candidate in $(ls -d "$(pyenv root)"/versions/3.13.* 2>/dev/null | sort -V -r); do
      [[ -x "$candidate/bin/python3.13" ]] && { echo "$candidate/bin/python3.13"; return; }
    done
  fi
  for candidate in python3.13 /usr/bin/python3.13 /usr/local/bin/python3.13; do
    if command -v "$candidate" >/dev/null 2>&1 && "$candidate" -c 'import sys; assert sys.version_info[:2] == (3, 13)' 2>/dev/null; then
      command -v "$candidate"; return
    fi
  done
  return 1
}

if [[ ! -x "$venv/bin/python" ]] || ! "$venv/bin/python" -c 'import sys; assert sys.version_info[:2] == (3, 13)' 2>/dev/null; then
  python=$(find_python) || { log "error: no Python 3.13 found (tried pyenv versions 3.13.x and python3.13 on PATH); bpy 5.2.3 needs 3.13"; exit 1; }
  log "creating .venv with $python"
  rm -rf "$venv"
  "$python" -m venv "$venv"
fi

want=$(sha256sum "$root/requirements.txt" | cut -d' ' -f1)
if [[ ! -f "$stamp" || "$(cat "$stamp")" != "$want" ]]; then
  log "installing pinned packages (requirements.txt; bpy is ~375 MB on first install)"
  "$venv/bin/python" -m pip install -q --upgrade pip >&2
  "$venv/bin/python" -m pip install -q -r "$root/requirements.txt" >&2
  echo "$want" > "$stamp"
fi

# `import volviz` in the environment: the source tree, as package volviz (its folder may have
# any name), through a .pth line naming a folder that holds a link called volviz to it.
link_dir="$root/build/python"
if [[ ! -L "$link_dir/volviz" || "$(readlink "$link_dir/volviz")" != "$root" ]]; then
  mkdir -p "$link_dir"
  ln -sfn "$root" "$link_dir/volviz"
fi
site=$("$venv/bin/python" -c 'import sysconfig; print(sysconfig.get_paths()["purelib"])')
pth="$site/volviz-source.pth"
if [[ ! -f "$pth" || "$(cat "$pth")" != "$link_dir" ]]; then
  echo "$link_dir" > "$pth"
fi
