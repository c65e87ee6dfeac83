#!/usr/bin/env bash
# Renders the landmark figures of docs/geometry.md into docs/img/ with
# build/bench/landmark_figure: the GC4 implant (examples/gc4-implant.yaml)
# and the parametric design read back from its exported meshes, so that
# both show the mesh rules. Usage: scripts/landmark_figures.sh [BUILD_DIR]
set -eu
build="${1:-build}"
src="$(cd "$(dirname "$0")/.." && pwd)"
work=$(mktemp -d); trap 'rm -rf "$work"' EXIT
"$build/kneebench" geometry --out "$work/g" -q > /dev/null
cat > "$work/parametric.yaml" <<YAML
name: parametric-as-meshes
design:
  femur: {file: g/femur.stl}
  insert: {file: g/insert.stl}
  patella: {file: g/patella.stl}
YAML
mkdir -p "$src/docs/img"
"$build/bench/landmark_figure" "$src/examples/gc4-implant.yaml" "$src/docs/img/landmarks-gc4.png" \
  "GC4 (Grand Challenge eTibia, subject JW): landmarks from the mesh rules"
"$build/bench/landmark_figure" "$work/parametric.yaml" "$src/docs/img/landmarks-parametric.png" \
  "Parametric design, exported and read back as meshes: landmarks from the mesh rules"
