//! Speed of the measurement: one 1400×1000 view, and 8 views in parallel (rayon).
use criterion::{criterion_group, criterion_main, Criterion};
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
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(30);
    targets = bench
}
criterion_main!(benches);
