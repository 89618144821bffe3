//! `repose render --style pov`: POV-Ray scenes of the photo set-ups, one `view_NN.pov` per view,
//! and with `--povray` their renders by POV-Ray, developed through the preset's camera (white
//! balance, vignetting, noise, JPEG) into `view_NN.png` / `.jpg` — an independent renderer of
//! the same heap, stage, lights and camera as `--style photo`.
use crate::render::{describe_projection, photo_options, write_photo_views, Args};
use anyhow::{bail, Context, Result};
use repose_vision::photo::{self, post::develop_rendered, PhotoView};
use repose_vision::pov::{povray_args, scene, PovQuality};
use repose_vision::render::Sphere;
use std::path::Path;
use std::process::{Command, ExitCode};

/// The POV-Ray program.
pub const POVRAY: &str = "povray";

pub fn run(args: &Args, dump: &Path, spheres: &[Sphere]) -> Result<ExitCode> {
    let o = photo_options(args)?;
    photo::validate(spheres, &o).with_context(|| format!("{}", dump.display()))?;
    let lay = photo::layout(spheres, &o);
    let q = PovQuality::default();
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("cannot create the folder {}", args.out.display()))?;
    let t0 = std::time::Instant::now();
    let mut rendered = Vec::new();
    for k in 0..o.views {
        let pov = args.out.join(format!("view_{k:02}.pov"));
        std::fs::write(&pov, scene(spheres, &o, k, &lay, &q))
            .with_context(|| format!("cannot write {}", pov.display()))?;
        if args.povray {
            rendered.push(render_one(&pov, &lay, &q, &o, k)?);
        }
    }
    if args.povray {
        write_photo_views(&args.out, &rendered)?;
    }
    println!(
        "wrote {} POV-Ray scenes of the {} spheres of {} ('{}' set-up, {}×{} px at {} px/mm, {}, elevation {}°) in {}{}",
        o.views,
        spheres.len(),
        dump.display(),
        args.preset,
        lay.width,
        lay.height,
        o.px_per_mm,
        describe_projection(o.projection),
        o.elevation_deg,
        args.out.display(),
        if args.povray {
            format!(", rendered by POV-Ray ({:.0} s)", t0.elapsed().as_secs_f64())
        } else {
            String::new()
        }
    );
    if args.povray {
        println!("measure them with: repose measure {}", args.out.display());
    } else {
        println!(
            "render one with: povray {}",
            povray_args(
                &lay,
                &args.out.join("view_00.pov"),
                &args.out.join("view_00.png"),
                &q
            )
            .join(" ")
        );
    }
    Ok(ExitCode::SUCCESS)
}

/// Renders one scene with POV-Ray and develops it through the preset's sensor.
fn render_one(
    pov: &Path,
    lay: &photo::PhotoLayout,
    q: &PovQuality,
    o: &photo::PhotoOptions,
    k: usize,
) -> Result<PhotoView> {
    let dir = pov.parent().unwrap_or(Path::new("."));
    let raw = dir.join(format!(".view_{k:02}.povray.png"));
    let out = Command::new(POVRAY)
        .args(povray_args(lay, pov, &raw, q))
        .output()
        .map_err(|e| match e.kind() {
            std::io::ErrorKind::NotFound => anyhow::anyhow!(
                "POV-Ray ({POVRAY}) is not on PATH: install it (apt-get install povray) or leave \
                 out --povray to write the scenes only"
            ),
            _ => anyhow::anyhow!("cannot run {POVRAY}: {e}"),
        })?;
    if !out.status.success() {
        let err = String::from_utf8_lossy(&out.stderr);
        let tail: Vec<&str> = err.lines().rev().take(8).collect();
        bail!(
            "POV-Ray failed on {} ({}):\n{}",
            pov.display(),
            out.status,
            tail.into_iter().rev().collect::<Vec<_>>().join("\n")
        );
    }
    let img = image::open(&raw)
        .with_context(|| format!("cannot read POV-Ray's image {}", raw.display()))?
        .to_rgb8();
    let _ = std::fs::remove_file(&raw);
    let seed = repose_vision::photo::shade::hash64(o.seed ^ 0xC0FFEE ^ k as u64);
    Ok(PhotoView {
        name: photo::photo_name(k, &o.sensor),
        photo: develop_rendered(&img, &o.sensor, seed),
    })
}
