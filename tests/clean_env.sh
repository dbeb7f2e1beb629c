#!/usr/bin/env bash
# Builds and tests isac in a clean environment: a fresh Debian root
# (debootstrap's minbase, plus gcc, libc6-dev, git and ca-certificates, and
# nothing else: no BLAS, no qemu, no util-linux extras), with this machine's
# Rust toolchain mounted read-only. It proves that the README's two commands
# need only Rust and a C compiler.
#
#   bash tests/clean_env.sh [ROOT]     (as root; ROOT defaults to /var/tmp/isac-clean-root)
#
# The root is made once and reused (delete it to start over). The crates
# come from crates.io, through this machine's cargo registry cache. The
# commit under test is the checkout's HEAD, cloned into the root. Inside,
# the two tests that need qemu-x86_64 or unshare print why they skip.
set -euo pipefail
repo=$(cd "$(dirname "$0")/.." && pwd)
root=${1:-/var/tmp/isac-clean-root}
suite=${ISAC_CLEAN_SUITE:-bookworm}
mirror=${ISAC_CLEAN_MIRROR:-http://deb.debian.org/debian}
rustup_home=${RUSTUP_HOME:-$HOME/.rustup}
cargo_home=${CARGO_HOME:-$HOME/.cargo}
[ "$(id -u)" -eq 0 ] || { echo "clean_env.sh: run as root (debootstrap, chroot)" >&2; exit 2; }
[ -x "$cargo_home/bin/cargo" ] || { echo "clean_env.sh: no cargo in $cargo_home/bin" >&2; exit 2; }

if ! command -v debootstrap >/dev/null 2>&1; then
    apt-get update -qq
    DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends debootstrap
fi
if [ ! -e "$root/.isac-clean-root" ]; then
    rm -rf "$root"
    debootstrap --variant=minbase --include=gcc,libc6-dev,git,ca-certificates "$suite" "$root" "$mirror"
    touch "$root/.isac-clean-root"
fi

echo "clean_env: root $root ($suite), packages: $(chroot "$root" dpkg-query -f '.' -W | wc -c)"
for lib in libopenblas libblas liblapack; do
    if chroot "$root" sh -c "ls /usr/lib/x86_64-linux-gnu/$lib* >/dev/null 2>&1"; then
        echo "clean_env: $lib is in the root; it is not clean" >&2
        exit 1
    fi
done

rm -rf "$root/isac"
git clone -q "$repo" "$root/isac"
cp /etc/resolv.conf "$root/etc/resolv.conf"
mkdir -p "$root/opt/rustup" "$root/opt/cargo/bin" "$root/opt/cargo/registry" "$root/proc"

# A mount namespace of its own, so that every mount ends with the script.
unshare --mount --propagation private bash -euo pipefail -c '
    root=$1 rustup_home=$2 cargo_home=$3
    mount --bind "$rustup_home" "$root/opt/rustup"
    mount -o remount,bind,ro "$root/opt/rustup"
    mount --bind "$cargo_home/bin" "$root/opt/cargo/bin"
    mount -o remount,bind,ro "$root/opt/cargo/bin"
    mkdir -p "$cargo_home/registry"
    mount --bind "$cargo_home/registry" "$root/opt/cargo/registry"
    mount -t proc proc "$root/proc"
    chroot "$root" env -i HOME=/root PATH=/opt/cargo/bin:/usr/bin:/bin \
        RUSTUP_HOME=/opt/rustup CARGO_HOME=/opt/cargo CI="${CI:-}" \
        bash -euo pipefail -c "
            cd /isac
            cargo --version
            cc --version | head -n 1
            start=\$(date +%s)
            cargo build --release
            echo clean_env: build \$(( \$(date +%s) - start )) s
            ldd target/release/isac
            out=\$(mktemp -d)
            ./target/release/isac run configs/fig3.toml --methods uc,pca --out \$out -q
            ./target/release/isac bound configs/fig3.toml --out \$out -q
            rm -rf \$out
            start=\$(date +%s)
            cargo test --release
            echo clean_env: tests \$(( \$(date +%s) - start )) s
        "
' clean_env "$root" "$rustup_home" "$cargo_home"
echo "clean_env: built and tested $(git -C "$repo" rev-parse --short HEAD) with only Rust and a C compiler"
