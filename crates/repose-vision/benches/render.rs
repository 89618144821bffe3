//! Rendering speed: 262,560 spheres (the full coke case's count) into the 8 views.
//! `cargo bench -p repose-vision --bench render`
use criterion::{criterion_group, criterion_main, Criterion};
use repose_vision::render::{cone_of_spheres, render_views, RenderOptions};

fn bench(c: &mut Criterion) {
    let opts = RenderOptions::default();
    let mut g = c.benchmark_group("render_8_views");
    g.sample_size(10);
    // diameters 1…13 mm (uniform in radius), and a monodisperse 4 mm heap
    for (name, r) in [("262560_spheres_d1-13mm", (0.0005, 0.0065)), ("262560_spheres_d4mm", (0.002, 0.002))] {
        let spheres = cone_of_spheres(38.0, 120.0, r, 262_560, 7);
        g.bench_function(name, |b| b.iter(|| render_views(&spheres, &opts)));
    }
    let small = cone_of_spheres(38.0, 120.0, (0.002, 0.002), 12_315, 7);
    g.bench_function("12315_spheres_d4mm", |b| b.iter(|| render_views(&small, &opts)));
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
