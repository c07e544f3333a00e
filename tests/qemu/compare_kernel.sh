#!/usr/bin/env bash
# qemu.kernel_bit_exact: runs the feature-kernel image on the emulated STM32F405 and diffs its
# per-frame features (fixed point and float reference) with the host build's output.
# usage: compare_kernel.sh IMAGE.elf HOST_GOLDEN_EXE
set -euo pipefail
elf=$1
golden=$2
fail() { echo "FAIL: $*" >&2; exit 1; }
[ -f "$elf" ] || fail "firmware image $elf is missing. Build it with:
    cmake --preset fw-stm32f405 && cmake --build --preset fw-stm32f405
(tools/check does this before building the host presets)."
command -v qemu-system-arm >/dev/null || fail "qemu-system-arm is not installed: run tools/deps (Debian package qemu-system-arm)."
[ -x "$golden" ] || fail "host golden executable $golden is missing (build the host preset)."

tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
set +e
timeout 20 qemu-system-arm -M netduinoplus2 -nographic \
  -semihosting-config enable=on,target=native -kernel "$elf" </dev/null >"$tmp/arm.txt" 2>&1
rc=$?
set -e
# Semihosting output lands on QEMU's stdout or stderr depending on its console set-up: both are
# captured; only the line-oriented records below are compared.
[ "$rc" -eq 0 ] || { tail -5 "$tmp/arm.txt" >&2; fail "QEMU run of $elf exited with $rc (124 = timeout)"; }
grep -q '^done=1$' "$tmp/arm.txt" || fail "the image did not finish (no done=1 line)"
"$golden" >"$tmp/host.txt"
grep -E '^(frame|fref) ' "$tmp/arm.txt" >"$tmp/arm_features.txt"
grep -E '^(frame|fref) ' "$tmp/host.txt" >"$tmp/host_features.txt"
n=$(grep -c '^frame ' "$tmp/host_features.txt")
[ "$n" -gt 0 ] || fail "the host golden executable printed no frames"
if ! diff -u "$tmp/host_features.txt" "$tmp/arm_features.txt" >"$tmp/diff.txt"; then
  head -40 "$tmp/diff.txt" >&2
  fail "ARM output differs from the host build ($(grep -c '^[-+][a-z]' "$tmp/diff.txt") differing lines)"
fi
echo "PASS: $n frames, fixed-point features and float reference bit-identical on ARM (QEMU) and host"
