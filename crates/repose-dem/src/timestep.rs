//! The Rayleigh time-step rule of SPEC §3: the Rayleigh time and the default and largest time
//! step as fractions of it (the case resolves and checks `numerics.dt` with them).

/// Rayleigh time T_R = π R_min √(ρ/G) / (0.1631 ν + 0.8766), with G = E / (2(1+ν)) (SPEC §3).
///
/// With E = 5 MPa, ν = 0.3, ρ = 2120 kg/m³ and R_min = 2 mm this is ≈ 2.3·10⁻⁴ s.
pub fn rayleigh_time(r_min: f64, density: f64, youngs_modulus: f64, poisson_ratio: f64) -> f64 {
    let g = youngs_modulus / (2.0 * (1.0 + poisson_ratio));
    std::f64::consts::PI * r_min * (density / g).sqrt() / (0.1631 * poisson_ratio + 0.8766)
}

/// Default time step as a fraction of the Rayleigh time (SPEC §3: dt = 0.15 T_R).
pub const DEFAULT_DT_FRACTION: f64 = 0.15;

/// Largest time step accepted without forcing (SPEC §3: dt ≤ 0.5 T_R).
pub const MAX_DT_FRACTION: f64 = 0.5;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn coke_4mm_rayleigh_time_matches_spec() {
        let t = rayleigh_time(0.002, 2120.0, 5.0e6, 0.3);
        // SPEC §3 quotes ≈ 2.3e-4 s.
        assert!((t - 2.3e-4).abs() < 0.05e-4, "T_R = {t}");
    }

    #[test]
    fn rayleigh_time_scales_linearly_with_radius() {
        let a = rayleigh_time(0.001, 2000.0, 1e7, 0.25);
        let b = rayleigh_time(0.002, 2000.0, 1e7, 0.25);
        assert!((b / a - 2.0).abs() < 1e-12);
    }
}
