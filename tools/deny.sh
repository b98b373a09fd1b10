#!/usr/bin/env bash
# cargo deny check (advisories, bans, sources, licences; deny.toml says what and why), offline,
# against a snapshot of the RustSec advisory database: the folder PUMA_ADVISORY_DB, by default
# the project's shared snapshot `../shared/advisory-db` beside the repository. Installs
# cargo-deny 0.22.2 if missing (about 3 minutes on a 2-core machine). CI runs it.
set -euo pipefail
cd "$(dirname "$0")/.."
db=${PUMA_ADVISORY_DB:-../shared/advisory-db}
if [ ! -d "$db/crates" ]; then
    echo "deny.sh: no advisory database at $db (set PUMA_ADVISORY_DB to a copy of the RustSec advisory-db)" >&2
    exit 1
fi
if ! cargo deny --version 2>/dev/null | grep -q '^cargo-deny 0.22'; then
    echo "deny.sh: installing cargo-deny 0.22.2"
    cargo install -q cargo-deny --version 0.22.2 --locked
fi
# cargo-deny reads a database from a git checkout under db-path, in the folder it derives from
# the default database URL (deny.toml keeps that URL).
target=target/advisory-dbs/advisory-db-3157b0e258782691
if [ ! -d "$target/.git" ] || ! diff -rq --exclude=.git "$db" "$target" >/dev/null 2>&1; then
    rm -rf "$target"
    mkdir -p "$(dirname "$target")"
    cp -r "$db" "$target"
    git -C "$target" init -q
    git -C "$target" add -A
    git -C "$target" -c user.name=deny.sh -c user.email=deny.sh@localhost commit -q -m "advisory-db snapshot"
fi
# --offline needs every platform's crates in the local registry.
cargo fetch -q
cargo deny --offline check
