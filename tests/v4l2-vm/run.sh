#!/usr/bin/env bash
# The V4L2 backend against a real kernel driver: boots a small QEMU VM (TCG, no network, a hard
# timeout) with Linux's virtual video test driver (vivid), runs rigtrack in it (with the shared
# libraries it links), and reads the results back from the serial console.
#
#   tests/v4l2-vm/run.sh            # from the repository root; needs qemu-system-x86,
#                                   # busybox-static, cpio, v4l-utils and apt-get download
#
# Downloads (the pinned Debian kernel package) are cached in $RIGTRACK_VM_CACHE (default
# ~/.cache/rigtrack-v4l2-vm), so a second run works offline. Exit status 0 when every test in
# the VM passed, 1 otherwise; the console log is kept in target/v4l2-vm/console.txt.
# RIGTRACK_VM_GUEST=FILE runs another guest script instead of guest.sh (to try things in the
# VM; its output is in the console log). RIGTRACK_VM_BIN=FILE runs that rigtrack binary (the
# test passes the one `cargo test` built); without it the harness builds a release binary.
set -euo pipefail

here=$(cd "$(dirname "$0")" && pwd)
repo=$(cd "$here/../.." && pwd)
# Pinned so that vivid's behaviour cannot drift under the tests.
KVER=6.1.0-58-amd64
KPKG=6.1.194-1
KDEB_SHA256=e5eb7add01e7993adf13dd57842cd1fb0f7fe9d99aa893268bec6adce2de7e55
cache=${RIGTRACK_VM_CACHE:-${XDG_CACHE_HOME:-$HOME/.cache}/rigtrack-v4l2-vm}
out=$repo/target/v4l2-vm
# The VM takes ~160 s on an idle 2-core machine (TCG); a busy one took over 240 s.
timeout_s=${RIGTRACK_VM_TIMEOUT:-480}
MODULES="rc-core cec mc videodev videobuf2-common videobuf2-v4l2 videobuf2-memops videobuf2-vmalloc videobuf2-dma-contig v4l2-dv-timings v4l2-tpg vivid"

need() { command -v "$1" >/dev/null || { echo "v4l2-vm: '$1' is missing (install: $2)" >&2; exit 1; }; }
need qemu-system-x86_64 qemu-system-x86
need busybox busybox-static
need cpio cpio
need v4l2-ctl v4l-utils
need xz xz-utils

started=$(date +%s)
mkdir -p "$cache" "$out"
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT

# 1. The kernel and the media modules, cached.
kdir=$cache/linux-$KVER-$KPKG
if [ ! -s "$kdir/vmlinux" ]; then
    deb=$cache/linux-image-${KVER}_${KPKG}_amd64.deb
    if [ -n "${RIGTRACK_VM_KERNEL_DEB:-}" ]; then
        cp "$RIGTRACK_VM_KERNEL_DEB" "$deb"
    fi
    if [ ! -s "$deb" ]; then
        echo "v4l2-vm: downloading linux-image-$KVER ($KPKG)"
        fetch() { (cd "$work" && apt-get download -q "linux-image-$KVER=$KPKG" > "$work/apt.log" 2>&1); }
        # A fresh machine may have no package lists yet.
        fetch || { [ "$(id -u)" = 0 ] && apt-get update -qq && fetch; } || true
        ls "$work"/linux-image-"${KVER}"_*.deb >/dev/null 2>&1 || {
            cat "$work/apt.log" >&2 || true
            echo "v4l2-vm: cannot download linux-image-$KVER=$KPKG; if the mirror dropped it, get it from snapshot.debian.org and set RIGTRACK_VM_KERNEL_DEB=FILE" >&2
            exit 1
        }
        mv "$work"/linux-image-"${KVER}"_*.deb "$deb"
    fi
    echo "$KDEB_SHA256  $deb" | sha256sum -c --quiet - || { rm -f "$deb"; echo "v4l2-vm: $deb is not the pinned package" >&2; exit 1; }
    # Only the kernel and the media modules: the whole package unpacks to ~400 MB.
    patterns=("./boot/vmlinuz-$KVER")
    for m in $MODULES; do patterns+=("*/$m.ko"); done
    mkdir -p "$work/kern"
    dpkg-deb --fsys-tarfile "$deb" | tar -x -C "$work/kern" --wildcards "${patterns[@]}"
    rm -rf "$kdir.tmp" && mkdir -p "$kdir.tmp/modules"
    for m in $MODULES; do
        f=$(find "$work/kern/lib/modules/$KVER" -name "$m.ko" | head -1)
        [ -n "$f" ] || { echo "v4l2-vm: module $m not in the kernel package" >&2; exit 1; }
        cp "$f" "$kdir.tmp/modules/"
    done
    # The uncompressed kernel boots ~4 s faster under TCG (the kernel tree's extract-vmlinux).
    vmlinuz=$work/kern/boot/vmlinuz-$KVER
    pos=$(LC_ALL=C grep -abo -P '\xfd7zXZ\x00' "$vmlinuz" | head -1 | cut -d: -f1)
    tail -c +"$((pos + 1))" "$vmlinuz" | xz -dc > "$kdir.tmp/vmlinux" 2>/dev/null || true
    [ -s "$kdir.tmp/vmlinux" ] || { echo "v4l2-vm: could not extract vmlinux" >&2; exit 1; }
    rm -rf "$kdir" && mv "$kdir.tmp" "$kdir"
fi

# 2. rigtrack: the given binary, or a release build. The initramfs gets its libraries (below).
bin=${RIGTRACK_VM_BIN:-}
if [ -z "$bin" ]; then
    (cd "$repo" && cargo build --quiet --release --bin rigtrack)
    bin=${CARGO_TARGET_DIR:-$repo/target}/release/rigtrack
fi
[ -x "$bin" ] || { echo "v4l2-vm: $bin is not an executable rigtrack" >&2; exit 1; }

# 3. The initramfs: busybox, the modules, rigtrack, v4l2-ctl with its libraries, the tests.
root=$work/root
mkdir -p "$root"/{bin,dev,proc,sys,tmp,lib/modules,rigs,tests}
cp "$(command -v busybox)" "$root/bin/busybox"
cp "$kdir"/modules/*.ko "$root/lib/modules/"
cp "$bin" "$root/bin/rigtrack"
cp "$(command -v v4l2-ctl)" "$root/bin/v4l2-ctl"
for lib in $({ ldd "$bin"; ldd "$(command -v v4l2-ctl)"; } | grep -o '/[^ ]*' | sort -u); do
    mkdir -p "$root$(dirname "$lib")"
    cp -L "$lib" "$root$lib"
done
cp "$here"/rigs/*.toml "$root/rigs/"
cp "${RIGTRACK_VM_GUEST:-$here/guest.sh}" "$root/tests/guest.sh"
cat > "$root/init" <<INIT
#!/bin/busybox sh
/bin/busybox --install -s /bin
mount -t proc proc /proc
mount -t sysfs sys /sys
mount -t devtmpfs dev /dev
mount -t tmpfs tmp /tmp
for m in $MODULES; do
    case \$m in
        vivid) insmod /lib/modules/vivid.ko n_devs=2 node_types=0x101,0x101 ;;
        *) insmod /lib/modules/\$m.ko ;;
    esac
done
sh /tests/guest.sh
echo "RIGTRACK-VM END"
poweroff -f
INIT
chmod +x "$root/init"
(cd "$root" && find . | cpio -o -H newc --quiet | gzip -1 > "$work/initrd.gz")

# 4. Boot under TCG with a hard timeout; the guest prints its results on the serial console.
echo "v4l2-vm: booting (kernel $KVER, vivid, TCG, timeout ${timeout_s} s)"
boot=$(date +%s)
set +e
timeout "$timeout_s" qemu-system-x86_64 -M pc -accel tcg -cpu max -smp 2 -m 768 \
    -kernel "$kdir/vmlinux" -initrd "$work/initrd.gz" \
    -append "console=ttyS0 quiet panic=-1" \
    -nic none -no-reboot -monitor none -serial stdio -display none \
    > "$out/console.log" 2>&1
qemu_status=$?
set -e
tr -d '\r' < "$out/console.log" > "$out/console.txt"
vm_s=$(( $(date +%s) - boot ))

# 5. The verdict.
grep '^RIGTRACK-VM ' "$out/console.txt" || true
pass=$(grep -c '^RIGTRACK-VM PASS ' "$out/console.txt" || true)
fail=$(grep -c '^RIGTRACK-VM FAIL ' "$out/console.txt" || true)
total=$(( $(date +%s) - started ))
if [ "$qemu_status" = 124 ]; then
    echo "v4l2-vm: the VM did not finish within ${timeout_s} s (log: $out/console.txt)" >&2
    exit 1
fi
if ! grep -q '^RIGTRACK-VM END' "$out/console.txt"; then
    echo "v4l2-vm: the guest did not reach the end of its tests (log: $out/console.txt)" >&2
    exit 1
fi
echo "v4l2-vm: $pass passed, $fail failed; VM ${vm_s} s, harness ${total} s in all"
[ "$fail" = 0 ] && [ "$pass" -gt 0 ]
