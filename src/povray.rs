//! `repose render --style pov`: POV-Ray scenes of the photo set-ups (and, with `--povray`,
//! their renders developed through the preset's camera).
use crate::render::Args;
use anyhow::Result;
use repose_vision::render::Sphere;
use std::path::Path;
use std::process::ExitCode;

pub fn run(_args: &Args, _dump: &Path, _spheres: &[Sphere]) -> Result<ExitCode> {
    anyhow::bail!("not yet")
}
