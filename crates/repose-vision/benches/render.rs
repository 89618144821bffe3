//! Rendering speed: 262,560 spheres (the full coke case's count) into the 8 views.
//! `cargo bench -p repose-vision --bench render`
use criterion::{criterion_group, criterion_main, Criterion};
use repose_vision::render::{cone_of_spheres, render_views, RenderOptions};

fn bench(c: &mut Criterion) {
    let opts = RenderOptions::default();
    let mut g = c.benchmark_group("render_8_views");
    g.sample_size(10);
    // 262,560 spheres of d 1…3 mm fill the cone about as densely as the full case's grains
    // (most of the 1…13 mm grains by number are small); d 1…13 mm uniform in radius is a
    // worst case (the spheres' volume is ~270 times the cone's: deep overlap everywhere)
    for (name, r) in [
        ("262560_spheres_d1-3mm", (0.0005, 0.0015)),
        ("262560_spheres_d1-13mm_overlapping", (0.0005, 0.0065)),
    ] {
        let spheres = cone_of_spheres(38.0, 120.0, r, 262_560, 7);
        g.bench_function(name, |b| b.iter(|| render_views(&spheres, &opts)));
    }
    let small = cone_of_spheres(38.0, 120.0, (0.002, 0.002), 12_315, 7);
    g.bench_function("12315_spheres_d4mm", |b| {
        b.iter(|| render_views(&small, &opts))
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
