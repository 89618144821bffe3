//! Write the generated fixture sets to `fixtures/` (or the folder given as the first argument):
//! three 8-view heaps with known truth, each in its own folder with a `truth.json`.
//!
//! `cargo run --example gen_fixtures [-- OUT_DIR]`. Deterministic: same output on every run.
use repose_vision::synth::{generate_set, SynthParams, SynthTruth};
use repose_vision::Polarity;
use std::path::{Path, PathBuf};

/// One fixture set: folder name, what it shows, generator parameters, file extension.
struct Set {
    name: &'static str,
    about: &'static str,
    params: SynthParams,
    ext: &'static str,
}

fn sets() -> Vec<Set> {
    let base = SynthParams {
        width: 600,
        height: 420,
        px_per_mm: 4.2,
        plate_center_x: 300.37,
        base_row: 272.41,
        left_deg: 38.5,
        right_deg: 37.5,
        apex_radius_mm: 5.0,
        rim_step_mm: 2.0,
        roughness_mm: 0.25,
        roughness_scale_mm: 3.0,
        slab_mm: 6.0,
        pedestal_frac: 0.45,
        grain_mm: 2.0,
        blur_px: 1.0,
        noise: 2.5,
        view_spread_deg: 1.5,
        ..SynthParams::default()
    };
    vec![
        Set {
            name: "photo_like",
            about: "colour JPEG: dark heap, dark slab and pedestal, uneven light, texture, stray grains, specks",
            params: SynthParams {
                colour: true,
                jpeg_quality: Some(88),
                stray_grains: 3,
                specks: 12,
                light_gradient_x: 0.15,
                light_gradient_y: 0.08,
                texture: 0.15,
                ..base.clone()
            },
            ext: "jpg",
        },
        Set {
            name: "inverted",
            about: "light heap on a dark background (inverted polarity), grey PNG",
            params: SynthParams {
                polarity: Polarity::LightHeap,
                left_deg: 33.0,
                right_deg: 34.0,
                light_gradient_x: -0.1,
                ..base.clone()
            },
            ext: "png",
        },
        Set {
            name: "coarse_3px",
            about: "3 px/mm, light slab (lighter than heap and background), grey PNG",
            params: SynthParams {
                px_per_mm: 3.0,
                left_deg: 41.0,
                right_deg: 40.0,
                base_row: 262.77,
                background_grey: 0.66,
                slab_grey: 0.84,
                pedestal_grey: 0.5,
                ..base
            },
            ext: "png",
        },
    ]
}

#[derive(serde::Serialize)]
struct TruthFile<'a> {
    about: &'a str,
    /// the angles every view varies around, and every other condition
    params: &'a SynthParams,
    /// image file name -> truth, in azimuth order
    views: Vec<(String, &'a SynthTruth)>,
    regression_mean_deg: f64,
    triangle_mean_deg: f64,
}

fn write_set(out: &Path, set: &Set) -> anyhow::Result<()> {
    let dir = out.join(set.name);
    std::fs::create_dir_all(&dir)?;
    // a JPEG set is compressed once, when written, at the quality of the parameters
    let quality = set.params.jpeg_quality.filter(|_| set.ext == "jpg");
    let gen = SynthParams {
        jpeg_quality: if quality.is_some() {
            None
        } else {
            set.params.jpeg_quality
        },
        ..set.params.clone()
    };
    let views = generate_set(&gen, 8, 20_26);
    let mut names = Vec::new();
    for (k, (img, _)) in views.iter().enumerate() {
        let name = format!("view_{k}.{}", set.ext);
        let path = dir.join(&name);
        if let Some(q) = quality {
            let mut f = std::io::BufWriter::new(std::fs::File::create(&path)?);
            let enc = image::codecs::jpeg::JpegEncoder::new_with_quality(&mut f, q);
            img.write_with_encoder(enc)?;
        } else {
            img.save(&path)?;
        }
        names.push(name);
    }
    let n = views.len() as f64;
    let truth = TruthFile {
        about: set.about,
        params: &set.params,
        views: names.into_iter().zip(views.iter().map(|v| &v.1)).collect(),
        regression_mean_deg: views.iter().map(|v| v.1.regression_mean_deg).sum::<f64>() / n,
        triangle_mean_deg: views.iter().map(|v| v.1.triangle_deg).sum::<f64>() / n,
    };
    std::fs::write(
        dir.join("truth.json"),
        serde_json::to_string_pretty(&truth)? + "\n",
    )?;
    println!(
        "{}: 8 views, regression {:.2}°, triangle {:.2}°",
        dir.display(),
        truth.regression_mean_deg,
        truth.triangle_mean_deg
    );
    Ok(())
}

fn main() -> anyhow::Result<()> {
    let out: PathBuf = std::env::args()
        .nth(1)
        .map(PathBuf::from)
        .unwrap_or_else(|| "fixtures".into());
    for set in sets() {
        write_set(&out, &set)?;
    }
    Ok(())
}
