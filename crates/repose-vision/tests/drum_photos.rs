//! Real instrument images (GranuDrum; copies in tests/data/granudrum, see SOURCES.md there): not heaps, but real grey
//! powder/air interfaces. The binarisation and the boundary stage must run on them and give a
//! continuous interface; `measure_view` must fail with a clear error or succeed, never panic.
use repose_vision::binarize::detect_levels;
use repose_vision::boundary::extract;
use repose_vision::image_io::{to_luma8, Luma};
use repose_vision::plate::Plate;
use repose_vision::{load_image, measure_view, MeasureError, MeasureOptions, Polarity};
use std::path::Path;

#[test]
fn drum_interfaces_are_continuous() {
    // copies of the project's shared GranuDrum photos are kept in tests/data (REPOSE_PHOTOS
    // points the test at another folder of drum images)
    let workspace = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let candidates: Vec<std::path::PathBuf> = [
        std::env::var_os("REPOSE_PHOTOS").map(std::path::PathBuf::from),
        Some(workspace.join("tests/data/granudrum")),
    ]
    .into_iter()
    .flatten()
    .collect();
    let Some(dir) = repose_testkit::require_path(
        "drum_interfaces_are_continuous",
        &candidates,
        "tests/data/granudrum in the checkout, or REPOSE_PHOTOS=DIR",
    ) else {
        return;
    };
    let entries = std::fs::read_dir(&dir)
        .unwrap_or_else(|e| panic!("cannot read the photo folder {}: {e}", dir.display()));
    let mut files: Vec<_> = entries
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| {
            matches!(
                p.extension().and_then(|e| e.to_str()),
                Some("bmp" | "jpg" | "png")
            )
        })
        .collect();
    files.sort();
    assert!(!files.is_empty());
    for f in &files {
        let img = load_image(f).unwrap();
        let g = to_luma8(&img);
        let v = Luma::new(&g);
        let lv = detect_levels(&v, Polarity::Auto).unwrap();
        assert!(lv.dark_heap, "{}: the powder is the dark part", f.display());
        let (w, h) = (v.width as f64, v.height as f64);
        // a "plate" across the middle of the drum, low in the powder
        let plate = Plate {
            base_row: 0.85 * h,
            left: 0.3 * w,
            right: 0.7 * w,
            slab_bottom: h,
            apex_col: (0.5 * w) as usize,
            apex_row: (0.1 * h) as usize,
            edges_from_heap: false,
        };
        let t = 0.5 * (lv.background + lv.heap);
        let b =
            extract(&v, &lv, t, None, &plate).unwrap_or_else(|e| panic!("{}: {e}", f.display()));
        let valid = b.valid.iter().filter(|v| **v).count();
        assert!(
            valid * 10 >= b.valid.len() * 9,
            "{}: {valid} of {} columns",
            f.display(),
            b.valid.len()
        );
        let jump =
            b.h.windows(2)
                .map(|p| (p[1] - p[0]).abs())
                .fold(0.0, f64::max);
        // the interface is steep in places (up to ~60°): allow a few px per column, not a jump
        assert!(
            jump < 0.02 * h,
            "{}: the interface jumps by {jump:.1} px",
            f.display()
        );
        assert!(b.h.iter().all(|x| x.is_finite() && *x > 0.0));
        // A drum is not a heap on a plate: the heap pipeline must say so, not give an angle.
        match measure_view(&img, "drum", 0.0, &MeasureOptions::default()) {
            Ok(m) => panic!("{}: a drum measured as a heap: {m:?}", f.display()),
            Err(e) => assert!(
                matches!(e, MeasureError::NoPlate(_)),
                "{}: {e}",
                f.display()
            ),
        }
    }
}
