//! The `[initial_conditions]` table: which generator makes the particles and each
//! generator's parameters, with their range checks.

use crate::config::{check, positive, Checked};
use serde::{Deserialize, Serialize};

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum IcGenerator {
    Evrard,
    Sod,
    Sedov,
    Lattice,
    Disk,
    File,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct IcParams {
    /// `evrard`, `sod`, `sedov`, `lattice`, `disk` or `file`.
    pub generator: IcGenerator,
    /// TIPSY file to start from when generator = "file".
    pub file: String,
    pub evrard: EvrardParams,
    pub sod: SodParams,
    pub sedov: SedovParams,
    pub lattice: LatticeParams,
    pub disk: DiskParams,
    /// One particle moved after any generator (src/ic/perturb.rs, thesis §5.2).
    pub perturb: crate::ic::perturb::PerturbParams,
}
impl Default for IcParams {
    fn default() -> Self {
        IcParams {
            generator: IcGenerator::Evrard,
            file: String::new(),
            evrard: EvrardParams::default(),
            sod: SodParams::default(),
            sedov: SedovParams::default(),
            lattice: LatticeParams::default(),
            disk: DiskParams::default(),
            perturb: Default::default(),
        }
    }
}

impl IcParams {
    /// Range checks of every generator's parameters (whichever is chosen), each naming its
    /// key and the allowed range.
    pub fn validate(&self) -> Checked {
        self.evrard.validate()?;
        self.sod.validate()?;
        self.sedov.validate()?;
        self.lattice.validate()?;
        self.disk.validate()?;
        self.perturb.validate()?;
        if self.generator == IcGenerator::File {
            check(
                !self.file.is_empty(),
                "initial_conditions.file",
                "\"\"",
                "a TIPSY file path when generator = \"file\"",
            )?;
        }
        Ok(())
    }
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct EvrardParams {
    /// Lattice points per side of the cube the sphere is cut from.
    pub n_side: u32,
    /// Total mass [mass unit].
    pub mass: f64,
    /// Radius [length unit].
    pub radius: f64,
    /// Initial specific internal energy in units of G M / R.
    pub u0: f64,
    /// Add the tracer sphere of thesis §2.3 (fig. 2.2): a second lattice offset by half a
    /// spacing in each axis, cut and stretched alike, as tracers.
    pub tracers: bool,
    /// Mass of each tracer over the gas particle mass (thesis: 0.001).
    pub tracer_mass_fraction: f64,
}
impl Default for EvrardParams {
    fn default() -> Self {
        EvrardParams {
            n_side: 32,
            mass: 1.0,
            radius: 1.0,
            u0: 0.05,
            tracers: false,
            tracer_mass_fraction: 0.001,
        }
    }
}

impl EvrardParams {
    /// Range checks, each naming its key and the allowed range.
    pub fn validate(&self) -> Checked {
        check(
            (2..=512).contains(&self.n_side),
            "initial_conditions.evrard.n_side",
            self.n_side,
            "in 2..=512",
        )?;
        check(
            positive(self.mass),
            "initial_conditions.evrard.mass",
            self.mass,
            "finite and > 0",
        )?;
        check(
            positive(self.radius),
            "initial_conditions.evrard.radius",
            self.radius,
            "finite and > 0",
        )?;
        check(
            self.u0.is_finite() && self.u0 >= 0.0,
            "initial_conditions.evrard.u0",
            self.u0,
            "finite and >= 0",
        )?;
        check(
            positive(self.tracer_mass_fraction),
            "initial_conditions.evrard.tracer_mass_fraction",
            self.tracer_mass_fraction,
            "finite and > 0",
        )
    }
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SodParams {
    /// Lattice points per unit length on the dense (left) side.
    pub n_per_length: u32,
    pub rho_left: f64,
    pub p_left: f64,
    pub rho_right: f64,
    pub p_right: f64,
}
impl Default for SodParams {
    fn default() -> Self {
        SodParams {
            n_per_length: 64,
            rho_left: 1.0,
            p_left: 1.0,
            rho_right: 0.125,
            p_right: 0.1,
        }
    }
}

impl SodParams {
    /// Range checks, each naming its key and the allowed range.
    pub fn validate(&self) -> Checked {
        check(
            (4..=4096).contains(&self.n_per_length),
            "initial_conditions.sod.n_per_length",
            self.n_per_length,
            "in 4..=4096",
        )?;
        for (k, v) in [
            ("rho_left", self.rho_left),
            ("p_left", self.p_left),
            ("rho_right", self.rho_right),
            ("p_right", self.p_right),
        ] {
            check(
                positive(v),
                &format!("initial_conditions.sod.{k}"),
                v,
                "finite and > 0",
            )?;
        }
        Ok(())
    }
}

/// A Sedov-Taylor blast (src/ic/sedov.rs): a uniform lattice filling the periodic box,
/// with `energy` deposited as heat in the `n_hot` particles nearest the box's centre.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SedovParams {
    /// Lattice points per side of the box.
    pub n_side: u32,
    /// Ambient density rho0 [mass unit / length unit^3].
    pub density: f64,
    /// Blast energy E [mass unit length unit^2 / time unit^2].
    pub energy: f64,
    /// Specific internal energy of the ambient gas (tiny: the blast is strong).
    pub u_background: f64,
    /// How many particles nearest the centre share E equally (lattice shells about the
    /// centre of an even lattice close at 8, 32, 56, 80, ...).
    pub n_hot: u32,
}
impl Default for SedovParams {
    fn default() -> Self {
        SedovParams {
            n_side: 32,
            density: 1.0,
            energy: 1.0,
            u_background: 1.0e-6,
            n_hot: 32,
        }
    }
}

impl SedovParams {
    /// Range checks, each naming its key and the allowed range.
    pub fn validate(&self) -> Checked {
        check(
            (4..=512).contains(&self.n_side),
            "initial_conditions.sedov.n_side",
            self.n_side,
            "in 4..=512",
        )?;
        for (k, v) in [("density", self.density), ("energy", self.energy)] {
            check(
                positive(v),
                &format!("initial_conditions.sedov.{k}"),
                v,
                "finite and > 0",
            )?;
        }
        check(
            self.u_background.is_finite() && self.u_background >= 0.0,
            "initial_conditions.sedov.u_background",
            self.u_background,
            "finite and >= 0",
        )?;
        check(
            self.n_hot >= 1 && u64::from(self.n_hot) <= u64::from(self.n_side).pow(3),
            "initial_conditions.sedov.n_hot",
            self.n_hot,
            "in 1..=n_side^3",
        )
    }
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LatticeParams {
    /// Lattice points per side of the periodic box.
    pub n_side: u32,
    /// Density of the lattice [mass unit / length unit^3].
    pub density: f64,
    /// Specific internal energy.
    pub u: f64,
    /// Uniform velocity of the whole lattice.
    pub velocity: [f64; 3],
}
impl Default for LatticeParams {
    fn default() -> Self {
        LatticeParams {
            n_side: 16,
            density: 1.0,
            u: 1.0,
            velocity: [0.0; 3],
        }
    }
}

impl LatticeParams {
    /// Range checks, each naming its key and the allowed range.
    pub fn validate(&self) -> Checked {
        check(
            (2..=512).contains(&self.n_side),
            "initial_conditions.lattice.n_side",
            self.n_side,
            "in 2..=512",
        )?;
        check(
            positive(self.density),
            "initial_conditions.lattice.density",
            self.density,
            "finite and > 0",
        )?;
        check(
            self.u.is_finite() && self.u >= 0.0,
            "initial_conditions.lattice.u",
            self.u,
            "finite and >= 0",
        )?;
        check(
            self.velocity.iter().all(|v| v.is_finite()),
            "initial_conditions.lattice.velocity",
            format!("{:?}", self.velocity),
            "finite",
        )
    }
}

/// How a disk galaxy's dark halo is represented.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum HaloKind {
    Live,
    Static,
}

/// A disk galaxy (src/ic/disk): halo, stellar disk, bulge and gas disk from the model
/// parameters of thesis Table 3.1 (defaults: Model 63 at the thesis's resolution, §3.1).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DiskParams {
    /// Halo spin λ0 (thesis eq. 1.1).
    pub spin: f64,
    /// Disk mass (stars and gas) over M200, m_d.
    pub disk_fraction: f64,
    /// Bulge mass over M200, m_b.
    pub bulge_fraction: f64,
    /// Circular velocity at R200 [km/s].
    pub v200: f64,
    /// NFW concentration c of the halo the Hernquist halo is matched to.
    pub concentration: f64,
    /// Gas mass over disk mass.
    pub gas_fraction: f64,
    /// Stellar sech² scale height z0 over the disk scale length h.
    pub scale_height: f64,
    /// Stellar σ_R over σ_z.
    pub radial_dispersion: f64,
    /// Initial gas temperature [K] (isothermal in its vertical equilibrium).
    pub gas_temperature_k: f64,
    pub n_dark: u32,
    /// Disk and bulge stars (split between them by mass).
    pub n_star: u32,
    pub n_gas: u32,
    /// `live` (halo particles) or `static` (a rigid Hernquist potential, no particles:
    /// no two-body heating of the disk by heavy halo particles, and no halo response).
    pub halo: HaloKind,
    /// Halo and bulge are cut at this many R200.
    pub halo_cutoff: f64,
    /// Stellar and gas disks are cut at this many scale lengths.
    pub disk_cutoff: f64,
    /// Random seed: the same parameters give the same particles.
    pub seed: u64,
}
impl Default for DiskParams {
    fn default() -> Self {
        DiskParams {
            spin: 0.02,
            disk_fraction: 0.05,
            bulge_fraction: 0.0,
            v200: 180.0,
            concentration: 5.0,
            gas_fraction: 0.1,
            scale_height: 0.2,
            radial_dispersion: 1.0,
            gas_temperature_k: 1.0e4,
            n_dark: 48_036,
            n_star: 59_965,
            n_gas: 40_000,
            halo: HaloKind::Live,
            halo_cutoff: 1.0,
            disk_cutoff: 8.0,
            seed: 63,
        }
    }
}

impl DiskParams {
    /// Range checks, each naming its key and the allowed range.
    pub fn validate(&self) -> Checked {
        for (k, v, lo, hi) in [
            ("spin", self.spin, 0.0, 1.0),
            ("disk_fraction", self.disk_fraction, 0.0, 0.5),
            ("v200", self.v200, 0.0, f64::INFINITY),
            ("concentration", self.concentration, 0.0, 100.0),
            ("scale_height", self.scale_height, 0.0, 1.0),
            ("radial_dispersion", self.radial_dispersion, 0.0, 10.0),
            ("gas_temperature_k", self.gas_temperature_k, 0.0, 1e9),
            ("halo_cutoff", self.halo_cutoff, 0.0, 100.0),
            ("disk_cutoff", self.disk_cutoff, 0.0, 100.0),
        ] {
            check(
                v.is_finite() && v > lo && v <= hi,
                &format!("initial_conditions.disk.{k}"),
                v,
                &format!("in ({lo}, {hi}]"),
            )?;
        }
        for (k, v) in [
            ("bulge_fraction", self.bulge_fraction),
            ("gas_fraction", self.gas_fraction),
        ] {
            check(
                (0.0..=1.0).contains(&v),
                &format!("initial_conditions.disk.{k}"),
                v,
                "in [0, 1]",
            )?;
        }
        check(
            self.disk_fraction + self.bulge_fraction < 1.0,
            "initial_conditions.disk.bulge_fraction",
            self.bulge_fraction,
            "below 1 - disk_fraction",
        )?;
        check(
            self.gas_fraction == 0.0 || self.n_gas > 0,
            "initial_conditions.disk.n_gas",
            self.n_gas,
            "> 0 when gas_fraction > 0",
        )?;
        check(
            self.gas_fraction == 1.0 || self.n_star > 0,
            "initial_conditions.disk.n_star",
            self.n_star,
            "> 0 when gas_fraction < 1",
        )
    }
}
