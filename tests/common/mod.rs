//! Shared helpers of the CLI tests.
use std::path::{Path, PathBuf};

/// Writes `DIR/tiny.toml`: 160 grains of 5 mm in a 40 mm cylinder on a 50 mm plate, which settle
/// and collapse in about a second of simulated time. `vtk_interval_s` and
/// `checkpoint_interval_s` set the `[output]` section.
pub fn tiny_case(dir: &Path, vtk_interval_s: f64, checkpoint_interval_s: f64) -> PathBuf {
    let text = format!(
        r#"
name = "tiny"
[geometry]
plate_diameter = 0.05
cylinder_diameter = 0.04
cylinder_height = 0.05
[particles]
count = 160
size = {{ kind = "constant", d = 0.005 }}
[settle]
ke = 1e-8
min_s = 0.2
max_s = 0.6
[rest]
ke = 1e-8
min_s = 0.4
max_s = 1.0
[output]
vtk_interval_s = {vtk_interval_s:?}
checkpoint_interval_s = {checkpoint_interval_s:?}
"#
    );
    let p = dir.join("tiny.toml");
    std::fs::write(&p, text).unwrap();
    p
}
