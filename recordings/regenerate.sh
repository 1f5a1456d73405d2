#!/usr/bin/env bash
# Re-records the committed sample campaigns from the simulated bench (fin-sim, newest plant): recordings/README.md.
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
root="$(dirname "$here")"
python="${PYTHON:-python}"
make -s -C "$root/firmware" host
tmp="$(mktemp -d)"
trap 'rm -rf "$tmp"' EXIT
for material in rigid pdms-1-10 pdms-1-20; do
  for campaign in grid backward; do
    sed "s/MATERIAL/$material/g" "$here/campaigns/$campaign.toml" > "$tmp/$material-$campaign.toml"
    out="$here/$material/$campaign"
    rm -rf "$out"
    mkdir -p "$here/$material"
    "$python" -m bench run "$tmp/$material-$campaign.toml" --out "$out" --yes 2>/dev/null
    rm -f "$out/finbench.log" "$out/.finbench.lock"  # this machine's run log and lock: not part of the sample
  done
done
du -sh "$here"
