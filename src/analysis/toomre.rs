//! Toomre's stability parameter Q(R) of a disk (thesis eqs. 1.3-1.5): for the gas
//! Q_g = c_s κ/(π G Σ_g), for the stars Q* = σ_R κ/(3.36 G Σ*), and for both together
//! Q = γ c_s κ/(π G Σ_g) with γ = (1 + Σ* c_s/(Σ_g σ_R))^-1 (Wang & Silk 1994), i.e.
//! 1/Q = π G Σ_g/(c_s κ) + π G Σ*/(σ_R κ). c_s is the gas's adiabatic sound speed, the
//! one the SPH pressure responds with. Measured from particles in annuli
//! (`disk_profile`), with κ from the model's potential, and predicted by the model itself.

use super::disk_profile::Ring;
use crate::galaxy::Galaxy;
use crate::units::G_ASTRO;
use std::f64::consts::PI;

/// Q of each component and combined; infinite where a component is absent.
#[derive(Clone, Copy, Debug)]
pub struct Toomre {
    pub gas: f64,
    pub stars: f64,
    pub combined: f64,
}

/// Eqs. 1.3-1.5 from surface densities [M_sun/kpc²], c_s and σ_R [km/s], κ [km/s/kpc].
pub fn toomre(sigma_gas: f64, c_s: f64, sigma_star: f64, sigma_r: f64, kappa: f64) -> Toomre {
    let inv = |x: f64| if x > 0.0 { 1.0 / x } else { f64::INFINITY };
    let gas = c_s * kappa * inv(PI * G_ASTRO * sigma_gas);
    let stars = sigma_r * kappa * inv(3.36 * G_ASTRO * sigma_star);
    let g = PI * G_ASTRO * sigma_gas * inv(c_s * kappa);
    let s = PI * G_ASTRO * sigma_star * inv(sigma_r * kappa);
    let terms = if sigma_gas > 0.0 { g } else { 0.0 } + if sigma_star > 0.0 { s } else { 0.0 };
    Toomre {
        gas,
        stars,
        combined: inv(terms),
    }
}

/// Q of the particles in an annulus, κ from the model at its centre.
pub fn measured(ring: &Ring, galaxy: &Galaxy) -> Toomre {
    let kappa = galaxy.kappa2(ring.centre()).max(0.0).sqrt();
    toomre(
        ring.gas.surface_density,
        ring.gas.sound_speed,
        ring.stars.surface_density,
        ring.stars.sigma_r,
        kappa,
    )
}

/// The model's own Q at radius R [kpc]: Σ_g = f_g Σ_d, Σ* = (1 - f_g) Σ_d,
/// σ_R = f_R σ_z(R, 0) (`Galaxy::sigma_z2`), and the gas sound speed `c_s`.
pub fn model(
    galaxy: &Galaxy,
    gas_fraction: f64,
    radial_dispersion: f64,
    c_s: f64,
    r: f64,
) -> Toomre {
    let sigma_d = galaxy.disk_surface_density(r);
    let sigma_r = radial_dispersion * galaxy.sigma_z2(r, 0.0).sqrt();
    toomre(
        gas_fraction * sigma_d,
        c_s,
        (1.0 - gas_fraction) * sigma_d,
        sigma_r,
        galaxy.kappa2(r).max(0.0).sqrt(),
    )
}

/// A Q(R) table as CSV: per annulus the measured Σ, c_s, σ_R, κ and Q, and the model's Q.
pub fn csv(rings: &[Ring], galaxy: &Galaxy, model_q: impl Fn(f64) -> Toomre) -> String {
    let h = galaxy.scale_length();
    let mut s = String::from(
        "r_kpc,r_over_h,sigma_gas_msun_kpc2,sigma_star_msun_kpc2,c_s_kms,sigma_r_star_kms,\
         kappa_kms_kpc,omega_kms_kpc,q_gas,q_star,q,q_gas_model,q_star_model,q_model\n",
    );
    for ring in rings {
        let r = ring.centre();
        let q = measured(ring, galaxy);
        let m = model_q(r);
        s += &format!(
            "{r:.4},{:.4},{:.6e},{:.6e},{:.4},{:.4},{:.4},{:.4},{:.4},{:.4},{:.4},{:.4},{:.4},{:.4}\n",
            r / h,
            ring.gas.surface_density,
            ring.stars.surface_density,
            ring.gas.sound_speed,
            ring.stars.sigma_r,
            galaxy.kappa2(r).max(0.0).sqrt(),
            galaxy.omega2(r).sqrt(),
            q.gas,
            q.stars,
            q.combined,
            m.gas,
            m.stars,
            m.combined
        );
    }
    s
}

/// The combined Q measured and the model's at the annulus centred on `r_over_h` scale
/// lengths, read back from a table [`csv`] wrote (a run's toomre.csv); `None` where the
/// table has no such annulus or is not one of these tables.
pub fn read_combined_at(table: &str, r_over_h: f64) -> Option<(f64, f64)> {
    let [q, q_model] = read_at(table, r_over_h, ["q", "q_model"])?;
    Some((q, q_model))
}

/// A disk run's circular orbital period 2π R / v_c at 2.5 h [Myr]: its model's, where
/// its parameters generate the disk, else what its toomre.csv says (a disk read from a
/// file, as an ensemble member's, or a run whose parameters are not at hand); None for
/// other runs.
pub fn run_orbital_period(
    params: Option<&crate::config::Params>,
    run: &std::path::Path,
) -> Option<f64> {
    let ic = params.map(|p| &p.initial_conditions);
    if let Some(ic) = ic.filter(|ic| ic.generator == crate::ic::params::IcGenerator::Disk) {
        let d = &ic.disk;
        let galaxy = Galaxy::new(d.model(), d.scale_height, d.disk_cutoff);
        return Some(galaxy.orbital_period(2.5 * galaxy.scale_length()));
    }
    let table = std::fs::read_to_string(run.join("toomre.csv")).ok()?;
    read_orbital_period_at(&table, 2.5)
}

/// The model's circular orbital period 2π R / v_c [Myr] at the annulus centred on
/// `r_over_h` scale lengths, from the Ω = v_c / R of a table [`csv`] wrote; `None` where
/// it has no such annulus or no Ω (tables written before it had the column).
pub fn read_orbital_period_at(table: &str, r_over_h: f64) -> Option<f64> {
    let [omega] = read_at(table, r_over_h, ["omega_kms_kpc"])?;
    (omega > 0.0).then(|| crate::galaxy::orbital_period(omega))
}

/// The columns `names` of the annulus centred on `r_over_h` scale lengths.
fn read_at<const N: usize>(table: &str, r_over_h: f64, names: [&str; N]) -> Option<[f64; N]> {
    let mut lines = table.lines();
    let header: Vec<&str> = lines.next()?.split(',').collect();
    let col = |name: &str| header.iter().position(|h| *h == name);
    let at = col("r_over_h")?;
    let cols: Vec<usize> = names.iter().map(|n| col(n)).collect::<Option<_>>()?;
    lines.find_map(|line| {
        let f: Vec<&str> = line.split(',').collect();
        let value = |i: usize| f.get(i)?.trim().parse::<f64>().ok();
        // the table prints r/h to 4 decimals
        if (value(at)? - r_over_h).abs() >= 5e-5 {
            return None;
        }
        let mut out = [0.0; N];
        for (o, &c) in out.iter_mut().zip(&cols) {
            *o = value(c)?;
        }
        Some(out)
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn combined_q_is_the_wang_silk_sum() {
        // gas alone gives Q_g; equal Σ and dispersions halve Q_g (π form for the stars)
        let k = 40.0;
        let only_gas = toomre(1e7, 10.0, 0.0, 0.0, k);
        assert!((only_gas.combined / only_gas.gas - 1.0).abs() < 1e-12);
        let both = toomre(1e7, 10.0, 1e7, 10.0, k);
        assert!((both.combined / (0.5 * both.gas) - 1.0).abs() < 1e-12);
        // eq. 1.4-1.5 written out
        let (sg, cs, ss, sr) = (2e7, 12.0, 1.5e8, 35.0);
        let q = toomre(sg, cs, ss, sr, k);
        let gamma = 1.0 / (1.0 + ss * cs / (sg * sr));
        let eq = gamma * cs * k / (PI * G_ASTRO * sg);
        assert!((q.combined / eq - 1.0).abs() < 1e-12, "{} {eq}", q.combined);
    }

    #[test]
    fn the_combined_q_is_read_back_from_its_annulus() {
        let table = "r_kpc,r_over_h,q,q_model\n1.0,0.5000,0.9,0.8\n5.0,2.5000,0.694,0.719\n";
        assert_eq!(read_combined_at(table, 2.5), Some((0.694, 0.719)));
        assert_eq!(read_combined_at(table, 2.0), None);
        assert_eq!(read_combined_at("step,time\n1,2.5\n", 2.5), None);
    }

    #[test]
    fn the_orbital_period_is_two_pi_r_over_v_c() {
        // v_c = 200 km/s at R = 5 kpc: Ω = 40 km/s/kpc; 2πR/v_c = 0.157 kpc s/km = 153.6 Myr
        let table = "r_kpc,r_over_h,omega_kms_kpc\n5.0,2.5000,40.0\n";
        let t = read_orbital_period_at(table, 2.5).unwrap();
        let by_hand = 2.0 * PI * 5.0 / 200.0 * 977.792;
        assert!((t / by_hand - 1.0).abs() < 1e-6, "{t} against {by_hand}");
        assert!((t - 153.6).abs() < 0.05);
        // a table written before the column, and a zero Ω
        assert_eq!(
            read_orbital_period_at("r_kpc,r_over_h,q\n5.0,2.5000,1\n", 2.5),
            None
        );
        assert_eq!(
            read_orbital_period_at("r_over_h,omega_kms_kpc\n2.5000,0\n", 2.5),
            None
        );
    }

    /// A run whose parameters do not generate its disk takes the period from its
    /// toomre.csv; one with neither has none.
    #[test]
    fn a_run_without_a_generated_disk_reads_its_period_from_toomre_csv() {
        let dir = tempfile::tempdir().unwrap();
        assert_eq!(run_orbital_period(None, dir.path()), None);
        let table = "r_kpc,r_over_h,omega_kms_kpc\n5.0,2.5000,40.0\n";
        std::fs::write(dir.path().join("toomre.csv"), table).unwrap();
        let t = run_orbital_period(None, dir.path()).unwrap();
        assert!((t - 153.59).abs() < 0.01, "{t}");
        // an Evrard run's parameters generate no disk
        let evrard = crate::config::Params::evrard_default(&[]).unwrap();
        let t = run_orbital_period(Some(&evrard), dir.path()).unwrap();
        assert!((t - 153.59).abs() < 0.01, "{t}");
    }
}
