#!/usr/bin/env bash
# Meshes nobody on this project made: six textured real-product meshes of the
# robosuite 1.5.2 wheel (MIT licence), put into the project's cache, never
# into the repository:
#   ${DRAKE_OBJATTN_FOREIGN:-${DRAKE_OBJATTN_CACHE:-~/.cache/drake_objattn}/foreign}/
#     <name>/<name>.obj + <name>.mtl (+ its texture .png), for name in
#     bottle bread can cereal lemon milk; LICENSE-robosuite; SOURCE.txt
# Scenarios name them as cache:foreign/<name>/<name>.obj
# (diagrams/pour_foreign_clutter.yaml).
#
# The wheel (157 MB) comes from PyPI with `pip download --no-deps
# robosuite==1.5.2` into ${DRAKE_OBJATTN_CACHE:-~/.cache/drake_objattn}/downloads,
# unless ROBOSUITE_WHEEL names a copy already on disk. The MTL files point at
# ../../textures/*.png in the wheel; here each texture sits beside its MTL and
# map_Kd names it by file name only (trimesh refuses paths that leave the
# mesh's folder). The meshes are in metres with z up already (extents: can
# 5 x 5 x 8 cm, cereal 10 x 3 x 15 cm, milk 4.4 x 4.4 x 16 cm), so nothing is
# rescaled here; robosuite's own XML scales bread by 0.8, milk by 0.9 and the
# lemon by (1.5, 1, 1), which the scenario may repeat with `scale`.
#
# Idempotent: does nothing when the folder is complete. Usage:
#   bash scripts/fetch_foreign_objects.sh
set -euo pipefail
cd "$(dirname "$0")/.."
VERSION=1.5.2
CACHE=${DRAKE_OBJATTN_CACHE:-$HOME/.cache/drake_objattn}
DEST=${DRAKE_OBJATTN_FOREIGN:-$CACHE/foreign}
STAMP="$DEST/.complete-robosuite-$VERSION"
if [ -f "$STAMP" ]; then
  echo "[fetch_foreign_objects] already in $DEST"
  exit 0
fi
PYTHON=${PYTHON:-}
if [ -z "$PYTHON" ]; then
  if [ -x .venv/bin/python ]; then PYTHON=.venv/bin/python; else PYTHON=python3; fi
fi
WHEEL=${ROBOSUITE_WHEEL:-$CACHE/downloads/robosuite-$VERSION-py3-none-any.whl}
if [ ! -f "$WHEEL" ]; then
  echo "[fetch_foreign_objects] downloading robosuite==$VERSION (157 MB) from PyPI"
  mkdir -p "$CACHE/downloads"
  "$PYTHON" -m pip download -q --no-deps --only-binary=:all: "robosuite==$VERSION" \
    -d "$CACHE/downloads"
  WHEEL=$CACHE/downloads/robosuite-$VERSION-py3-none-any.whl
fi
"$PYTHON" - "$WHEEL" "$DEST" "$VERSION" <<'EOF'
"""Extracts the six meshes, their textures and the licence; writes the
folder atomically (a temp folder renamed into place)."""
import re
import shutil
import sys
import tempfile
import zipfile
from pathlib import Path

wheel, dest, version = Path(sys.argv[1]), Path(sys.argv[2]), sys.argv[3]
NAMES = ("bottle", "bread", "can", "cereal", "lemon", "milk")
MESHES = "robosuite/models/assets/objects/meshes"
TEXTURES = "robosuite/models/assets/textures"
LICENSE = f"robosuite-{version}.dist-info/licenses/LICENSE"

dest.parent.mkdir(parents=True, exist_ok=True)
tmp = Path(tempfile.mkdtemp(prefix=".foreign_", dir=dest.parent))
tmp.chmod(0o755)  # mkdtemp makes 0700
try:
    with zipfile.ZipFile(wheel) as z:
        for name in NAMES:
            folder = tmp / name
            folder.mkdir()
            (folder / f"{name}.obj").write_bytes(z.read(f"{MESHES}/{name}.obj"))
            mtl = z.read(f"{MESHES}/{name}.mtl").decode()
            lines = []
            for line in mtl.splitlines():
                m = re.match(r"\s*map_Kd\s+(.+)$", line)
                if m:
                    image = Path(m.group(1).strip()).name  # ../../textures/x.png
                    (folder / image).write_bytes(z.read(f"{TEXTURES}/{image}"))
                    line = f"map_Kd {image}"
                lines.append(line)
            (folder / f"{name}.mtl").write_text("\n".join(lines) + "\n")
        (tmp / "LICENSE-robosuite").write_bytes(z.read(LICENSE))
    (tmp / "SOURCE.txt").write_text(
        f"From the robosuite {version} wheel on PyPI ({wheel.name}), MIT licence "
        f"(LICENSE-robosuite): {MESHES}/<name>.obj/.mtl and the textures their MTL "
        f"files name ({TEXTURES}/), map_Kd rewritten to the file beside it.\n")
    (tmp / f".complete-robosuite-{version}").write_text("")
    if dest.exists():
        shutil.rmtree(dest)
    tmp.rename(dest)
finally:
    shutil.rmtree(tmp, ignore_errors=True)
print(f"[fetch_foreign_objects] {len(NAMES)} meshes in {dest}")
EOF
