//! Fuzz the OBJ, STL and GLB importers (the first byte picks the format): any bytes give a
//! mesh or an error, never a panic; an imported mesh can be checked and voxelised.
#![no_main]

use geometry::io::{Format, import};
use geometry::{Grid, topology};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Some((&selector, bytes)) = data.split_first() else { return };
    let format = match selector % 3 {
        0 => Format::Obj,
        1 => Format::Stl,
        _ => Format::Glb,
    };
    if let Ok(mesh) = import(bytes, format) {
        if mesh.face_count() <= 10_000 {
            let _ = topology(&mesh);
            let mut grid = Grid::empty(mesh.aabb(), 24);
            grid.add_mesh(&mesh);
            let _ = grid.to_mesh(Some(100));
        }
    }
});
