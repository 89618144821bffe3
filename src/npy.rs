//! `.npy` files for NumPy users (ndarray-npy): written through a temporary sibling and a rename,
//! so a reader never sees half a file. `numpy.load("map_a.npy")` gives the array as written
//! (row 0 at the top for maps; NaN where a sweep point has not finished).
use anyhow::{Context, Result};
use ndarray::{ArrayBase, Data, Dimension};
use ndarray_npy::WritableElement;
use std::path::Path;

/// Writes `array` as a `.npy` file.
pub fn write<A, S, D>(path: &Path, array: &ArrayBase<S, D>) -> Result<()>
where
    A: WritableElement,
    S: Data<Elem = A>,
    D: Dimension,
{
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let tmp = path.with_file_name(format!(".{name}.partial"));
    ndarray_npy::write_npy(&tmp, array)
        .with_context(|| format!("{}: cannot write", tmp.display()))?;
    std::fs::rename(&tmp, path).with_context(|| format!("{}: cannot write", path.display()))
}
