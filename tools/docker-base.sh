#!/usr/bin/env bash
# A local base image for the covtrack images where no container registry is reachable:
# a minimal Debian (debootstrap --variant=minbase) with python3 and python3-venv, imported as
# covtrack-base:bookworm. Only Debian's package mirror is needed. Skipped when the image exists.
#   tools/docker-base.sh            (root: debootstrap needs it; installs debootstrap if absent)
#   SUITE=bookworm MIRROR=http://deb.debian.org/debian TAG=covtrack-base:bookworm tools/docker-base.sh
set -euo pipefail
SUITE=${SUITE:-bookworm}
MIRROR=${MIRROR:-http://deb.debian.org/debian}
TAG=${TAG:-covtrack-base:$SUITE}
PACKAGES=python3,python3-venv
cd "$(dirname "$0")/.."
ROOTFS=build/rootfs-$SUITE

if docker image inspect "$TAG" >/dev/null 2>&1; then
    echo "docker-base: $TAG exists, debootstrap skipped"
    exit 0
fi
if ! command -v debootstrap >/dev/null; then
    echo "docker-base: installing debootstrap"
    apt-get update -qq
    DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends debootstrap \
        >/dev/null
fi
rm -rf "$ROOTFS"
mkdir -p "$ROOTFS"
echo "docker-base: debootstrap --variant=minbase --include=$PACKAGES $SUITE $ROOTFS $MIRROR"
debootstrap --variant=minbase --include="$PACKAGES" "$SUITE" "$ROOTFS" "$MIRROR" >"$ROOTFS.log" 2>&1 \
    || { tail -n 30 "$ROOTFS.log" >&2; exit 1; }
# Smaller image: no package cache, lists, documentation or manual pages.
rm -rf "$ROOTFS"/var/cache/apt/archives/*.deb "$ROOTFS"/var/lib/apt/lists/* \
    "$ROOTFS"/usr/share/doc/* "$ROOTFS"/usr/share/man/* "$ROOTFS"/usr/share/info/*
tar -C "$ROOTFS" --numeric-owner -c . | docker import \
    --change 'ENV PATH=/usr/local/sbin:/usr/local/bin:/usr/sbin:/usr/bin:/sbin:/bin' \
    --change 'CMD ["/bin/bash"]' - "$TAG" >/dev/null
rm -rf "$ROOTFS" "$ROOTFS.log"
echo "docker-base: imported $TAG"
