#!/usr/bin/env bash
# Checks deploy/systemd/ with `systemd-analyze verify` and rates its services' sandboxes with
# `systemd-analyze security` (3.0 at most each), as installed: the units in
# /etc/systemd/system and the release binaries in /usr/local/bin of a scratch root (with a copy
# of the system's own units, which the trio's refer to), for the instance name `cell1`. Any
# message from systemd-analyze (an unknown key, a value it cannot parse, a missing binary)
# fails, not only its exit status. Run after `cargo build --release`.
set -euo pipefail
cd "$(dirname "$0")/.."
command -v systemd-analyze >/dev/null 2>&1 || {
    echo "verify_units.sh: systemd-analyze not found (Debian: apt-get install systemd)" >&2
    exit 1
}
root=$(mktemp -d)
trap 'rm -rf "$root"' EXIT
mkdir -p "$root/usr/local/bin" "$root/etc/systemd/system" "$root/lib/systemd"
for b in puma-plant puma-controller puma-monitor; do
    [ -x "target/release/$b" ] || { echo "verify_units.sh: target/release/$b is not built" >&2; exit 1; }
    cp "target/release/$b" "$root/usr/local/bin/"
done
cp deploy/systemd/* "$root/etc/systemd/system/"
cp -r /lib/systemd/system "$root/lib/systemd/"
units=(puma@cell1.target puma-monitor@cell1.service puma-plant@cell1.service puma-controller@cell1.service)
if ! messages=$(systemd-analyze verify --root="$root" "${units[@]}" 2>&1) || [ -n "$messages" ]; then
    echo "verify_units.sh: systemd-analyze verify found problems:" >&2
    echo "$messages" | sed "s|$root||g" >&2
    exit 1
fi
echo "verify_units.sh: ${units[*]} verify"
# The sandbox: each service rated by systemd-analyze security at 3.0 or below (its threshold
# is in tenths).
for u in "${units[@]:1}"; do
    rating=$(systemd-analyze security --offline=true --root="$root" "$u" 2>&1 | tail -n 1)
    echo "verify_units.sh: $u: ${rating#*: }"
    if ! systemd-analyze security --offline=true --root="$root" --threshold=30 "$u" >/dev/null 2>&1; then
        echo "verify_units.sh: $u is rated above 3.0: $rating" >&2
        exit 1
    fi
done
