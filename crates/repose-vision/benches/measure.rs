//! Speed of the measurement: one 1400×1000 view, 8 views in parallel (rayon), and the 8
//! photographs of one heap (glossy coke, front light, 8 px/mm) as `repose measure DIR` sees them.
use criterion::{criterion_group, criterion_main, Criterion};
use repose_vision::photo::{preset::preset, render_photos, PhotoOptions};
use repose_vision::render::cone_of_spheres;
use repose_vision::synth::{generate, generate_set, SynthParams};
use repose_vision::{measure_view, measure_views, MeasureOptions};

fn view_params() -> SynthParams {
    SynthParams {
        jpeg_quality: Some(90),
        stray_grains: 5,
        specks: 30,
        ..SynthParams::default() // 1400×1000 px at 10 px/mm
    }
}

fn bench(c: &mut Criterion) {
    let opts = MeasureOptions::default();
    let (img, _) = generate(&view_params());
    assert_eq!((img.width(), img.height()), (1400, 1000));
    c.bench_function("measure_view 1400x1000", |b| {
        b.iter(|| measure_view(&img, "v", 0.0, &opts).unwrap())
    });
    let views: Vec<(String, image::DynamicImage)> = generate_set(&view_params(), 8, 42)
        .into_iter()
        .enumerate()
        .map(|(k, (img, _))| (format!("v{k}"), img))
        .collect();
    c.bench_function("measure_views 8x1400x1000", |b| {
        b.iter(|| {
            let m = measure_views(&views, &opts);
            assert_eq!(m.views.len(), 8);
            m
        })
    });
    // a 35° heap of 4 mm grains photographed by the front-lit coke preset
    let spheres = cone_of_spheres(35.0, 120.0, (0.002, 0.002), 6000, 5);
    let o = PhotoOptions {
        px_per_mm: 8.0,
        ..preset("coke-front").unwrap()
    };
    let (lay, photos) = render_photos(&spheres, &o).unwrap();
    let photos: Vec<(String, image::DynamicImage)> = photos
        .into_iter()
        .map(|v| (v.name, v.photo.image))
        .collect();
    let name = format!(
        "measure_views 8 coke-front photos {}x{}",
        lay.width, lay.height
    );
    c.bench_function(&name, |b| {
        b.iter(|| {
            let m = measure_views(&photos, &opts);
            assert_eq!(m.views.len(), 8, "{:?}", m.failures);
            m
        })
    });
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(30);
    targets = bench
}
criterion_main!(benches);
