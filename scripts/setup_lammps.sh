#!/usr/bin/env bash
# The LAMMPS part of the set-up (called by scripts/setup.sh; safe to run again):
#  1. Debian's lammps, liblammps-dev, openmpi-bin, libopenmpi-dev, dpkg-dev (when missing);
#  2. the headers of the same LAMMPS version from Debian's source package (liblammps-dev ships only the
#     core headers; pair_gran_hooke_history.h, fix_wall_gran.h, fix_neigh_history.h, ... are not in it),
#     unpacked once into $COR_LAMMPS_CACHE (default /var/cache/cor for root, ~/.cache/cor otherwise) as
#     lammps-<version>/src/**/*.h. CMake's lammps/ module looks there. Those include the fmt 7 that LAMMPS
#     bundles: Debian's liblammps has it compiled in (namespace v7_lmp), so the system's libfmt-dev is not used.
# Exits non-zero with a message naming the reason when this machine cannot have it (not Debian, no apt,
# no root/sudo, no network); setup.sh then goes on without the module. COR_NO_LAMMPS=1 skips it.
set -euo pipefail
if [[ ${COR_NO_LAMMPS:-0} == 1 ]]; then echo "setup-lammps: COR_NO_LAMMPS=1, skipped" >&2; exit 1; fi
if ! command -v apt-get >/dev/null || ! command -v dpkg-query >/dev/null; then
  echo "setup-lammps: not a Debian-like system (no apt-get/dpkg-query): LAMMPS not installed" >&2; exit 1
fi
sudo_cmd=()
if [[ $(id -u) -ne 0 ]]; then
  if command -v sudo >/dev/null && sudo -n true 2>/dev/null; then sudo_cmd=(sudo); else
    echo "setup-lammps: neither root nor password-less sudo: LAMMPS not installed" >&2; exit 1
  fi
fi
export DEBIAN_FRONTEND=noninteractive

packages=(lammps liblammps-dev openmpi-bin libopenmpi-dev dpkg-dev)
missing=()
for p in "${packages[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if ((${#missing[@]})); then
  echo "setup-lammps: installing missing Debian packages: ${missing[*]}" >&2
  "${sudo_cmd[@]}" apt-get update -qq || true
  if ! "${sudo_cmd[@]}" apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null; then
    echo "setup-lammps: apt-get could not install ${missing[*]}" >&2; exit 1
  fi
fi

version=$(dpkg-query -W -f='${source:Version}' liblammps-dev)  # of the source package (no binNMU suffix)
upstream=${version#*:}; upstream=${upstream%%-*}; upstream=${upstream%%+*}
if [[ $(id -u) -eq 0 ]]; then default_cache=/var/cache/cor; else default_cache="${XDG_CACHE_HOME:-$HOME/.cache}/cor"; fi
cache=${COR_LAMMPS_CACHE:-$default_cache}
dest="$cache/lammps-$upstream"
if [[ -f "$dest/.complete" && "$(cat "$dest/.complete")" == "$version" ]]; then
  exit 0  # already there
fi

# A deb-src entry for the archive the binary came from (Debian 12 lists deb only by default).
if ! apt-get source --download-only --print-uris "lammps=$version" >/dev/null 2>&1; then
  src_list=/etc/apt/sources.list.d/cor-deb-src.sources
  if [[ -f /etc/apt/sources.list.d/debian.sources ]]; then
    sed -n '/^Types:/,$p' /etc/apt/sources.list.d/debian.sources | sed 's/^Types:.*/Types: deb-src/' \
      | "${sudo_cmd[@]}" tee "$src_list" >/dev/null
  elif [[ -f /etc/apt/sources.list ]]; then
    grep -E '^deb ' /etc/apt/sources.list | sed 's/^deb /deb-src /' | "${sudo_cmd[@]}" tee "${src_list%.sources}.list" >/dev/null
  fi
  "${sudo_cmd[@]}" apt-get update -qq || true
fi

work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
echo "setup-lammps: fetching the source package lammps=$version for its headers (about 80 MB, once)" >&2
if ! (cd "$work" && apt-get source --download-only -qq "lammps=$version" >/dev/null 2>&1); then
  echo "setup-lammps: 'apt-get source lammps=$version' failed (no deb-src for this archive, or no network)" >&2
  exit 1
fi
dsc=$(ls "$work"/lammps_*.dsc | head -1)
(cd "$work" && dpkg-source --no-check -x "$dsc" tree >/dev/null)
mkdir -p "$cache"
staging="$cache/.lammps-$upstream.tmp$$"
rm -rf "$staging"
mkdir -p "$staging"
(cd "$work/tree" && find src -name '*.h' -exec cp --parents -t "$staging" {} +)
echo "$version" > "$staging/.complete"
rm -rf "$dest"
mv "$staging" "$dest"
echo "setup-lammps: LAMMPS $version headers in $dest" >&2
