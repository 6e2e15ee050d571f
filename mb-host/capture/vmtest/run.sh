#!/usr/bin/env bash
# Real-kernel tests of `mb-host capture` / `mb-host replay` on vcan.
#
#   bash mb-host/capture/vmtest/run.sh            build, then test on the host if its kernel has
#                                                 vcan, else in a QEMU VM (Debian's kernel)
#   VMTEST_MODE=vm|host|both ...                  force where the tests run
#   VMTEST_ONLY=full_load,kill9 ...               run only tests whose names start so
#   VMTEST_KVM=1 ...                              use KVM instead of TCG emulation
#   VMTEST_MB_HOST=driver ...                     test the driver's built-in `capture`/`replay`
#                                                 (the same mb_capture entry points mb-host
#                                                 dispatch to) instead of building the whole
#                                                 mb-host statically (minutes instead of ~20)
#   MB_REALWORLD_DIR=DIR ...                      the folder of the real-world captures (not in
#                                                 the repository): its x250-candump.log is
#                                                 replayed too; unset, that test is SKIPPED
#                                                 (under CI, unset is a setup failure)
#
# The build machines' kernel has no vcan (docs/design.md §7): the VM boots Debian's
# linux-image-amd64 kernel under plain TCG with an initramfs of busybox-static, the can,
# can-raw, can-dev and vcan modules of that kernel package, and the statically linked
# mb-host and mb-capture-vmtest binaries plus the sample logs. /init loads the modules,
# creates vcan0, runs the tests and prints them on the serial console; this script parses the
# console for `VMTEST SUMMARY: passed=N failed=M` and exits 0 only when every test passed.
# Exit codes: 0 pass, 1 a test failed, 2 setup failed, 3 the VM timed out.
set -euo pipefail

REPO="$(cd "$(dirname "${BASH_SOURCE[0]}")/../../.." && pwd)"
HERE="$REPO/mb-host/capture/vmtest"
TARGET_DIR="${CARGO_TARGET_DIR:-$REPO/target}"
TRIPLE=x86_64-unknown-linux-gnu
WORK="${VMTEST_WORK:-$TARGET_DIR/vmtest}"
MODE="${VMTEST_MODE:-auto}"
MB_HOST_KIND="${VMTEST_MB_HOST:-mb-host}"
VM_TIMEOUT="${VMTEST_TIMEOUT:-900}"
# The real capture: the same variable and rule as the Rust tests (mb_test_support::realworld).
SAMPLE_NAME=x250-candump.log
# The first 10 s of the real capture (~4800 frames); the synthetic scooter ride adds 8 s.
SAMPLE_LINES="${VMTEST_SAMPLE_LINES:-4800}"
SYNTH_SECONDS="${VMTEST_SYNTH_SECONDS:-8}"
LOAD_SECONDS="${VMTEST_LOAD_SECONDS:-10}"
# Replay round-trip timing bound (µs): TCG emulation without KVM; see README for measurements.
TIMING_BOUND_US="${VMTEST_TIMING_BOUND_US:-100000}"

log() { echo "vmtest: $*" >&2; }

sudo_cmd=()
if [ "$(id -u)" -ne 0 ]; then
    sudo_cmd=(sudo)
fi

need_apt() {
    local missing=() pkg
    for pkg in "$@"; do
        if ! dpkg-query -W -f='${Status}' "$pkg" 2>/dev/null | grep -q 'install ok installed'; then
            missing+=("$pkg")
        fi
    done
    if [ "${#missing[@]}" -gt 0 ]; then
        log "installing ${missing[*]}"
        "${sudo_cmd[@]}" apt-get update -q
        DEBIAN_FRONTEND=noninteractive "${sudo_cmd[@]}" apt-get install -y -q --no-install-recommends "${missing[@]}"
    fi
}

is_static() {
    local out
    out="$(ldd "$1" 2>&1 || true)"
    grep -qE 'statically linked|not a dynamic executable' <<< "$out"
}

host_has_vcan() {
    if ip link add dev vcanmbprobe0 type vcan 2>/dev/null; then
        ip link del vcanmbprobe0 2>/dev/null || true
        return 0
    fi
    return 1
}

build() {
    # The driver is its own package (vmtest/Cargo.toml): only what it needs is built.
    local targets=(-p mb-capture-vmtest --bin mb-capture-vmtest)
    BIN="$TARGET_DIR/$TRIPLE/release"
    DRIVER="$BIN/mb-capture-vmtest"
    local built=("$DRIVER")
    case "$MB_HOST_KIND" in
        mb-host)
            targets+=(-p mb-host --bin mb-host)
            built+=("$BIN/mb-host")
            MB_HOST_BIN=mb-host
            MB_HOST_PATH="$BIN/mb-host"
            ;;
        driver) MB_HOST_BIN=mb-capture-vmtest; MB_HOST_PATH="$DRIVER" ;;
        *) log "VMTEST_MB_HOST must be mb-host or driver"; exit 2 ;;
    esac
    log "building static ${built[*]##*/} ($TRIPLE, release)"
    local started=$SECONDS
    (cd "$REPO" && RUSTFLAGS="-C target-feature=+crt-static" \
        cargo build --release --target "$TRIPLE" "${targets[@]}")
    log "build took $((SECONDS - started)) s"
    local b
    for b in "${built[@]}"; do
        if ! [ -x "$b" ]; then
            log "missing $b"
            exit 2
        fi
        if ! is_static "$b"; then
            log "${b##*/} is dynamically linked; the VM has no libc"
            exit 2
        fi
    done
}

# CI set, and not empty, 0 or false.
in_ci() {
    case "${CI:-}" in
        "" | 0 | [Ff][Aa][Ll][Ss][Ee]) return 1 ;;
        *) return 0 ;;
    esac
}

HAVE_SAMPLE=0
prepare_samples() {
    mkdir -p "$WORK/samples"
    rm -f "$WORK/samples/x250-10s.log"
    if [ -z "${MB_REALWORLD_DIR:-}" ]; then
        if in_ci; then
            log "MB_REALWORLD_DIR is not set; in CI it must name the folder of the real-world captures"
            exit 2
        fi
        log "SKIPPED replay of the real capture: MB_REALWORLD_DIR is not set (the folder of the real-world captures)"
        return 0
    fi
    local src="$MB_REALWORLD_DIR/$SAMPLE_NAME"
    if ! [ -f "$src" ]; then
        log "sample log $src missing (MB_REALWORLD_DIR=$MB_REALWORLD_DIR)"
        exit 2
    fi
    head -n "$SAMPLE_LINES" "$src" > "$WORK/samples/x250-10s.log"
    HAVE_SAMPLE=1
}

driver_args() {
    # $1 = mb-host path, $2 = work dir, $3 = samples dir
    local args=(all --mb-host "$1" --iface vcan0 --work "$2")
    if [ "$HAVE_SAMPLE" = 1 ]; then
        args+=(--sample "$3/x250-10s.log")
    fi
    args+=(--synth-seconds "$SYNTH_SECONDS" --load-seconds "$LOAD_SECONDS"
        --timing-bound-us "$TIMING_BOUND_US")
    if [ -n "${VMTEST_ONLY:-}" ]; then
        args+=(--only "$VMTEST_ONLY")
    fi
    echo "${args[@]}"
}

run_on_host() {
    log "host kernel has vcan: running the tests directly"
    ip link add dev vcan0 type vcan 2>/dev/null || true
    ip link set vcan0 up
    local rc=0
    # shellcheck disable=SC2046
    "$DRIVER" $(driver_args "$MB_HOST_PATH" "$WORK/host" "$WORK/samples") \
        | tee "$WORK/host.log" || rc=$?
    return "$rc"
}

fetch_kernel() {
    local pkg
    pkg="$(apt-cache depends linux-image-amd64 | awk '/Depends: linux-image/{print $2}' | head -n1)"
    if [ -z "$pkg" ]; then
        "${sudo_cmd[@]}" apt-get update -q
        pkg="$(apt-cache depends linux-image-amd64 | awk '/Depends: linux-image/{print $2}' | head -n1)"
    fi
    if [ -z "$pkg" ]; then
        log "cannot resolve the kernel package of linux-image-amd64"
        exit 2
    fi
    KDIR="$WORK/kernel/$pkg"
    if ! [ -d "$KDIR/root/boot" ]; then
        log "downloading $pkg"
        rm -rf "$KDIR"
        mkdir -p "$KDIR"
        (cd "$KDIR" && apt-get download "$pkg" >/dev/null 2>&1 || apt-get download "$pkg")
        dpkg-deb -x "$KDIR"/linux-image-*.deb "$KDIR/root"
        rm -f "$KDIR"/linux-image-*.deb
    fi
    VMLINUZ="$(ls "$KDIR/root/boot/"vmlinuz-* | head -n1)"
    MODROOT="$(ls -d "$KDIR/root/lib/modules/"* | head -n1)"
    log "kernel $(basename "$VMLINUZ")"
}

# Copy module $1 (name) and, first, its dependencies into the initramfs; append to the order.
add_module() {
    local name=$1 file dep deps out
    case " ${ADDED:-} " in *" $name "*) return 0 ;; esac
    file="$(find "$MODROOT/kernel" -name "$name.ko*" -o -name "${name//-/_}.ko*" | head -n1)"
    if [ -z "$file" ]; then
        log "module $name not in the kernel package"
        exit 2
    fi
    out="$INITRD_DIR/lib/modules/$name.ko"
    case "$file" in
        *.ko.xz) xz -dc "$file" > "$out" ;;
        *.ko.zst) zstd -qdc "$file" > "$out" ;;
        *.ko.gz) gzip -dc "$file" > "$out" ;;
        *) cp "$file" "$out" ;;
    esac
    deps="$(tr '\0' '\n' < "$out" | sed -n 's/^depends=//p' | head -n1)"
    for dep in ${deps//,/ }; do
        add_module "$dep"
    done
    ADDED="${ADDED:-} $name"
    echo "$name.ko" >> "$INITRD_DIR/modules.order"
}

build_initramfs() {
    INITRD_DIR="$WORK/initramfs"
    rm -rf "$INITRD_DIR"
    mkdir -p "$INITRD_DIR"/{bin,sbin,proc,sys,dev,tmp,lib/modules,samples}
    cp /bin/busybox "$INITRD_DIR/bin/busybox"
    if ! is_static "$INITRD_DIR/bin/busybox"; then
        log "/bin/busybox is not static (install busybox-static)"
        exit 2
    fi
    ADDED=""
    : > "$INITRD_DIR/modules.order"
    for m in can can-raw can-dev vcan; do
        add_module "$m"
    done
    cp "$DRIVER" "$INITRD_DIR/bin/"
    if [ "$MB_HOST_BIN" = mb-host ]; then
        cp "$MB_HOST_PATH" "$INITRD_DIR/bin/"
    fi
    if [ "$HAVE_SAMPLE" = 1 ]; then
        cp "$WORK/samples/x250-10s.log" "$INITRD_DIR/samples/"
    fi
    # shellcheck disable=SC2046
    driver_args "/bin/$MB_HOST_BIN" /tmp/work /samples > "$INITRD_DIR/vmtest.args"
    cp "$HERE/init" "$INITRD_DIR/init"
    chmod +x "$INITRD_DIR/init"
    (cd "$INITRD_DIR" && find . -print0 | cpio --null -o -H newc --quiet | gzip -1) > "$WORK/initrd.gz"
    log "initramfs $(du -h "$WORK/initrd.gz" | cut -f1) (modules: $(tr '\n' ' ' < "$INITRD_DIR/modules.order"))"
}

run_vm() {
    need_apt qemu-system-x86 busybox-static cpio
    fetch_kernel
    build_initramfs
    local console="$WORK/console.log" accel=() rc=0 started=$SECONDS
    # TCG by default: /dev/kvm may exist without working (nested virtualisation).
    if [ "${VMTEST_KVM:-0}" = 1 ]; then
        accel=(-enable-kvm -cpu host)
    fi
    log "booting $(basename "$VMLINUZ") under qemu-system-x86_64 ${accel[*]:-(TCG)}; timeout ${VM_TIMEOUT} s"
    timeout --foreground -k 10 "$VM_TIMEOUT" qemu-system-x86_64 "${accel[@]}" -m 512 -smp 2 \
        -nographic -no-reboot -monitor none -serial stdio \
        -kernel "$VMLINUZ" -initrd "$WORK/initrd.gz" \
        -append "console=ttyS0 panic=-1 loglevel=3" < /dev/null 2>&1 \
        | tr -d '\r' | tee "$console" || rc=$?
    log "VM ran $((SECONDS - started)) s"
    if [ "$rc" -eq 124 ] || [ "$rc" -eq 137 ]; then
        log "TIMEOUT after ${VM_TIMEOUT} s"
        return 3
    fi
    parse_console "$console"
}

parse_console() {
    local summary
    summary="$(grep -a '^VMTEST SUMMARY:' "$1" | tail -n1 || true)"
    if [ -z "$summary" ]; then
        log "no VMTEST SUMMARY line on the console (boot or driver failure); see $1"
        return 2
    fi
    log "$summary"
    if grep -aq '^VMTEST SUMMARY: passed=[1-9][0-9]* failed=0$' "$1"; then
        return 0
    fi
    return 1
}

main() {
    mkdir -p "$WORK"
    if [ "$MODE" = auto ]; then
        if host_has_vcan; then MODE=host; else MODE=vm; fi
    fi
    prepare_samples
    build
    local rc=0
    case "$MODE" in
        host) run_on_host || rc=$? ;;
        vm) run_vm || rc=$? ;;
        both)
            run_on_host || rc=$?
            run_vm || { local r=$?; [ "$rc" -ne 0 ] || rc=$r; }
            ;;
        *)
            log "VMTEST_MODE must be auto, vm, host or both"
            exit 2
            ;;
    esac
    exit "$rc"
}

main "$@"
