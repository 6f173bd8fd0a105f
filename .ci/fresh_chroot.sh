#!/usr/bin/env bash
# Runs the README's commands, `bash scripts/dev.sh test` and then `bash scripts/dev.sh sample`, on a
# clean clone of this checkout's HEAD inside a fresh Debian 12 chroot (debootstrap minbase: nothing
# installed but the base system, no ../shared beside the clone), as a newcomer's machine would, so
# that a missing install step or a file outside the repository fails here; then, in the same
# chroot, the sanitizer suites and the fuzzers (.ci/sanitize.sh; FUZZ_SECONDS per target,
# default 30; PIPEWALL_CI_SANITIZE=0 skips them). Measured on an idle machine on
# 2026-12-17: on 16f02b2, README commands 1267 s, ASan + UBSan build 902 s, ASan suite 1679 s
# (21 slow tests the skip list missed then ran), fuzzers 188 s, TSan build 90 s, then 41 TSan
# failures inside Debian's TBB, libzmq and OpenImageIO; on 4e8b442, with both fixed, 1065 s,
# 871 s, 523 s (420 of 420 passed) and a fuzz finding (a --set value that is not UTF-8 made
# nlohmann throw while an error was worded; fixed, kept in fuzz/regressions/pipeline_json/).
# On f7d9abf (2026-12-18, the machine shared with two builds) 1018 s, 1877 s, 797 s (421 of 421
# passed), no fuzz finding, TSan 84 tests without a report but 3 real-time counts missed (now run
# for races only, as the first was): about 4300 s in all; idle, the step takes about 2900 s.
# Needs root.
#
# Cached outside the clone, under $PIPEWALL_CI_CACHE (default /var/tmp/pipewall-ci): the base
# system as a tarball, made once, and the .deb files apt downloads. The latter is a download cache
# only: every run starts from the bare base system and installs everything through dev.sh.
set -euo pipefail
repo=$(git -C "$(dirname "${BASH_SOURCE[0]}")" rev-parse --show-toplevel)
cache=${PIPEWALL_CI_CACHE:-/var/tmp/pipewall-ci}
base=$cache/bookworm-minbase.tar
debs=$cache/apt-archives
mkdir -p "$cache" "$debs/partial"
started=$SECONDS
stamp() { echo "[fresh chroot +$((SECONDS - started)) s] $*"; }

exec 9>"$cache/base.lock"
flock 9
if [[ ! -f $base ]]; then
    stamp "making the Debian 12 base system (once; cached in $base)"
    mirror=$(awk '/^URIs:/ {print $2; exit}' /etc/apt/sources.list.d/debian.sources 2>/dev/null || true)
    [[ -n $mirror ]] || mirror=$(awk '/^deb / {print $2; exit}' /etc/apt/sources.list)
    boot=$(mktemp -d "$cache/boot.XXXXXX")
    if ! debootstrap --variant=minbase bookworm "$boot" "$mirror" >"$cache/debootstrap.log" 2>&1; then
        tail -n 20 "$cache/debootstrap.log"
        rm -rf --one-file-system "$boot"
        exit 1
    fi
    tar -C "$boot" -cf "$base.partial" . && mv "$base.partial" "$base"
    rm -rf --one-file-system "$boot"
fi
flock -u 9

root=$(mktemp -d "$cache/root.XXXXXX")
mounts=()
release() {
    local m
    for ((i = ${#mounts[@]} - 1; i >= 0; i--)); do umount -R -l "${mounts[i]}" 2>/dev/null || true; done
    for m in "${mounts[@]}"; do
        if mountpoint -q "$m"; then
            echo "fresh chroot: $m is still mounted; leaving $root in place" >&2
            return
        fi
    done
    rm -rf --one-file-system "$root"
}
trap release EXIT
tar -C "$root" -xf "$base"
cp /etc/resolv.conf "$root/etc/resolv.conf"
bind() {  # bind SOURCE TARGET_IN_ROOT [mount options]
    mkdir -p "$root$2"
    mount "${@:3}" "$1" "$root$2"
    mounts+=("$root$2")
}
bind proc /proc -t proc
bind /sys /sys --rbind
bind /dev /dev --rbind
bind "$debs" /var/cache/apt/archives --bind
git clone -q --no-local "$repo" "$root/home/newcomer/pipewall"
rev=$(git -C "$root/home/newcomer/pipewall" rev-parse --short HEAD)
stamp "clean clone of $rev in a fresh Debian 12 chroot"
steps=("scripts/dev.sh test" "scripts/dev.sh sample")
if [[ ${PIPEWALL_CI_SANITIZE:-1} == 1 ]]; then
    steps+=(".ci/sanitize.sh")
else
    stamp "sanitizers and fuzzers skipped (PIPEWALL_CI_SANITIZE=0)"
fi
for step in "${steps[@]}"; do
    stamp "bash $step"
    chroot "$root" /usr/bin/env -i HOME=/root PATH=/usr/sbin:/usr/bin:/sbin:/bin LANG=C.UTF-8 \
        ${FUZZ_SECONDS:+FUZZ_SECONDS=$FUZZ_SECONDS} \
        /bin/bash -c "cd /home/newcomer/pipewall && bash $step"
done
stamp "passed in the fresh chroot ($rev): ${steps[*]}"
