#!/usr/bin/env bash
# Seeds the corpus of the from_slice target with the committed fixtures (valid and invalid).
set -euo pipefail
cd "$(dirname "$0")"
mkdir -p corpus/from_slice
for f in ../fixtures/valid/*.gltf ../fixtures/valid/*.glb ../fixtures/invalid/*.gltf ../fixtures/invalid/*.glb; do
    [ -e "$f" ] && cp "$f" "corpus/from_slice/$(basename "$(dirname "$f")")-$(basename "$f")"
done
ls corpus/from_slice | wc -l
