#!/usr/bin/env bash
# Manual check (not part of the test suite): do the README's two commands work on a
# *fresh* Debian machine?  Builds a bare Debian root filesystem with debootstrap
# (minbase + python3 + git + ca-certificates only: no python3-venv, no libusb, no GL),
# clones the repository's committed HEAD into it at /root/pipeslam, bind-mounts the
# shared data read-only at /root/shared (the repo sits beside shared/ as in CI), and
# runs inside the chroot, as root, with an empty environment:
#
#   bash scripts/setup.sh test
#   bash scripts/setup.sh info $BAG
#   bash scripts/setup.sh demo
#   bash scripts/setup.sh install     # a second setup must install nothing
#
# Usage (as root on a Debian host):
#
#   bash scripts/check_fresh_machine.sh /work/main
#
# Environment (all optional):
#   FRESHROOT  root filesystem to build and use          (default /work/freshroot)
#   SHARED     directory mounted at /root/shared          (default REPO/../shared)
#   SUITE      Debian suite                               (default bookworm)
#   MIRROR     Debian mirror for debootstrap              (default: the host apt's own)
#   BAG        mission for the info job, chroot path      (default a shared real bag)
#   REBUILD=1  re-run debootstrap instead of reusing the cached bare tarball
#   JOBS       jobs to run, space separated               (default "test info demo install")
#
# Idempotent: every run restores the bare root filesystem from FRESHROOT.base.tar
# (written by the first debootstrap), so setup.sh always meets a machine with
# nothing installed; only uncommitted changes in REPO are not seen (it is cloned).
# Network as on the host: the chroot gets the host's resolv.conf, the host apt's
# Debian sources, the host's local CA certificates (/usr/local/share/ca-certificates,
# e.g. a TLS egress proxy) and the host's system pip configuration (/etc/pip.conf,
# /etc/xdg/pip).  A user-level pip configuration (local mirrors) is not copied.
# Logs and a summary go to FRESHROOT/root/fresh-check/.  Exit code: 0 when every
# job succeeded, 1 otherwise.
set -euo pipefail

repo="$(cd "${1:?usage: bash scripts/check_fresh_machine.sh REPO}" && pwd)"
[ -f "$repo/pyproject.toml" ] && [ -d "$repo/.git" ] || { echo "check: $repo is not the pipeslam repository" >&2; exit 2; }
[ "$(id -u)" -eq 0 ] || { echo "check: run as root (debootstrap, chroot, mount)" >&2; exit 2; }
root="${FRESHROOT:-/work/freshroot}"
root="${root%/}"
base_tar="$root.base.tar"
shared="$(cd "${SHARED:-$repo/../shared}" && pwd)"
suite="${SUITE:-bookworm}"
bag="${BAG:-/root/shared/data/real/robot_localization/test2.bag}"
jobs="${JOBS:-test info demo install}"
case "$root" in "$repo"|"$repo"/*|/|"") echo "check: FRESHROOT must be outside the repository" >&2; exit 2 ;; esac

log() { printf 'check: %s\n' "$*" >&2; }

# --- mounts ------------------------------------------------------------------
unmount_all() {
  local m
  # deepest first; -l so a busy /dev does not leave the rest mounted
  for m in $(findmnt -rn -o TARGET | grep -E "^$root(/|$)" | sort -r); do
    umount -l "$m" || log "could not unmount $m"
  done
}
mount_all() {
  mount -t proc proc "$root/proc"
  mount -t sysfs sysfs "$root/sys"
  mount --rbind /dev "$root/dev"
  mount --make-rslave "$root/dev"
  mkdir -p "$root/root/shared"
  mount --bind "$shared" "$root/root/shared"
  mount -o remount,bind,ro "$root/root/shared"
}
wipe_root() {
  unmount_all
  if findmnt -rn -o TARGET | grep -qE "^$root(/|$)"; then
    log "refusing to delete $root: something is still mounted under it"; exit 1
  fi
  rm -rf --one-file-system "$root"
}
trap unmount_all EXIT

# --- the bare root filesystem --------------------------------------------------
host_debian_uris() {
  # the Debian repositories the host's apt uses: "URI SUITE" lines, from apt's own view
  apt-get indextargets --format '$(REPO_URI) $(RELEASE) $(ORIGIN)' 'Identifier: Packages' \
    | awk '$3 == "Debian" { print $1, $2 }' | sort -u
}
if [ "${REBUILD:-0}" = 1 ] || [ ! -f "$base_tar" ]; then
  command -v debootstrap >/dev/null || { apt-get update -qq; DEBIAN_FRONTEND=noninteractive apt-get install -y -qq debootstrap >/dev/null; }
  mirror="${MIRROR:-$(host_debian_uris | awk -v s="$suite" '$2 == s { print $1; exit }')}"
  [ -n "$mirror" ] || { log "no Debian mirror for $suite in the host's apt sources; set MIRROR"; exit 2; }
  log "debootstrap $suite (minbase + python3 git ca-certificates) into $root"
  wipe_root
  t0=$SECONDS
  debootstrap --variant=minbase --include=python3,git,ca-certificates "$suite" "$root" "$mirror" >"$root.debootstrap.log" 2>&1 \
    || { log "debootstrap failed, see $root.debootstrap.log"; exit 1; }
  chroot "$root" apt-get clean
  tar -C "$root" -cf "$base_tar.tmp" . && mv "$base_tar.tmp" "$base_tar"
  log "bare root filesystem built in $((SECONDS - t0)) s, cached in $base_tar"
else
  log "restoring the bare root filesystem from $base_tar"
  wipe_root
  mkdir -p "$root"
  tar -C "$root" -xf "$base_tar"
fi

# --- network as on the host ------------------------------------------------------
cp -L /etc/resolv.conf "$root/etc/resolv.conf"
rm -f "$root/etc/apt/sources.list"
host_debian_uris | while read -r uri rel; do
  printf 'Types: deb\nURIs: %s\nSuites: %s\nComponents: main\nSigned-By: /usr/share/keyrings/debian-archive-keyring.gpg\n\n' "$uri" "$rel"
done >"$root/etc/apt/sources.list.d/debian.sources"
if compgen -G "/usr/local/share/ca-certificates/*.crt" >/dev/null; then
  cp /usr/local/share/ca-certificates/*.crt "$root/usr/local/share/ca-certificates/"
  chroot "$root" update-ca-certificates >/dev/null 2>&1
fi
[ -f /etc/pip.conf ] && cp /etc/pip.conf "$root/etc/pip.conf"
[ -d /etc/xdg/pip ] && mkdir -p "$root/etc/xdg" && cp -r /etc/xdg/pip "$root/etc/xdg/"

# --- the repository beside shared/ -----------------------------------------------
git clone --quiet --no-hardlinks "$repo" "$root/root/pipeslam"
commit="$(git -C "$root/root/pipeslam" rev-parse --short HEAD)"
out="$root/root/fresh-check"
mkdir -p "$out"
chroot "$root" dpkg-query -W -f '${Package}\n' | sort >"$out/dpkg-before.txt"
mount_all

# --- the jobs ----------------------------------------------------------------------
run_in_chroot() {  # NAME ARGS...: run "bash scripts/setup.sh ARGS" in the chroot, timestamp each line
  local name="$1"; shift
  local start rc
  start=$(date +%s)
  log "[$name] bash scripts/setup.sh $*"
  set +e
  env -i HOME=/root PATH=/usr/local/sbin:/usr/local/bin:/usr/sbin:/usr/bin:/sbin:/bin \
      LANG=C.UTF-8 TERM=dumb PIP_DEFAULT_TIMEOUT="${PIP_DEFAULT_TIMEOUT:-180}" \
      chroot "$root" /bin/bash -c 'cd /root/pipeslam && exec bash scripts/setup.sh "$@"' setup "$@" 2>&1 \
    | while IFS= read -r line; do printf '[%5ds] %s\n' $(( $(date +%s) - start )) "$line"; done \
    | tee "$out/$name.log"
  rc=${PIPESTATUS[0]}
  set -e
  printf '%s rc=%d elapsed=%ds\n' "$name" "$rc" $(( $(date +%s) - start )) >>"$out/summary.txt"
  return "$rc"
}
: >"$out/summary.txt"
failed=0
for job in $jobs; do
  case "$job" in
    info) run_in_chroot info info "$bag" || failed=1 ;;
    *)    run_in_chroot "$job" "$job" || failed=1 ;;
  esac
done

# --- what setup.sh had to install, disk used -----------------------------------------
chroot "$root" dpkg-query -W -f '${Package}\n' | sort >"$out/dpkg-after.txt"
{
  echo "commit $commit"
  echo "apt packages added: $(comm -13 "$out/dpkg-before.txt" "$out/dpkg-after.txt" | tr '\n' ' ')"
  for job in $jobs; do
    sed -n -E "s/^\[ *[0-9]+s\] (setup: (installing|creating) .*)/$job: \1/p" "$out/$job.log"
  done
  pytest_start="$(grep -m1 -E '=+ test session starts' "$out/test.log" 2>/dev/null | sed -E 's/^\[ *([0-9]+)s\].*/\1/')"
  [ -n "$pytest_start" ] && echo "test job: setup (apt + venv + pip) ${pytest_start}s, then pytest"
  grep -h -E '^\[ *[0-9]+s\] =+ .*(passed|failed|error).* in ' "$out/test.log" 2>/dev/null | tail -1
  echo "disk: rootfs $(du -sh --one-file-system "$root" | cut -f1), venv $(du -sh "$root/root/pipeslam/.venv" 2>/dev/null | cut -f1), bare tarball $(du -sh "$base_tar" | cut -f1)"
} >>"$out/summary.txt"
log "summary ($out/summary.txt):"
cat "$out/summary.txt" >&2
exit "$failed"
