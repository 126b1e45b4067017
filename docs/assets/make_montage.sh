#!/bin/sh
# The textured OBJ (inputs/quadrants.obj, made by inputs/make_inputs.py) and the Khronos
# BoxTextured glTF, each rendered as a triangle mesh and as a grid voxelized at 64^3 and fitted
# (--model nonexp), side by side in textured_montage.png. Needs the release binary and Pillow.
set -eu
cd "$(dirname "$0")"
nonexp=${NONEXP:-../../target/release/nonexp}
work=$(mktemp -d)
box=../../mesh/tests/fixtures/gltf/BoxTextured.gltf
view="--res 256x256 --spp 64 --seed 1"
for mesh in inputs/quadrants.obj "$box"; do
    name=$(basename "$mesh" | sed 's/\.[^.]*$//')
    case $name in
        quadrants) camera="--eye 0,-3.2,2.6 --target 0,0,0 --fov 40" ;;
        *) camera="--eye 1.6,1.3,2.2 --target 0,0,0 --fov 40" ;;
    esac
    "$nonexp" voxelize "$mesh" --res 64 -o "$work/$name.nxg"
    "$nonexp" fit "$work/$name.nxg" "$mesh" --model nonexp -o "$work/${name}_fit.nxg"
    # shellcheck disable=SC2086
    "$nonexp" render "$mesh" -o "$work/${name}_mesh.exr" $view $camera
    # shellcheck disable=SC2086
    "$nonexp" render "$work/${name}_fit.nxg" -o "$work/${name}_grid.exr" $view $camera
done
python3 montage.py textured_montage.png \
    "OBJ map_Kd: mesh" "$work/quadrants_mesh.png" "OBJ map_Kd: fitted 64^3 grid" "$work/quadrants_grid.png" \
    "glTF baseColorTexture: mesh" "$work/BoxTextured_mesh.png" "glTF: fitted 64^3 grid" "$work/BoxTextured_grid.png"
rm -r "$work"
