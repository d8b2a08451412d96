//! Parameter files: TOML parsed into typed structs, `--set` overrides, and validation.
//!
//! Every key has a default (the embedded Evrard run, `params/evrard.toml`); unknown keys,
//! wrong types and out-of-range values are errors naming the file, the key and what is
//! allowed. The table of keys with units is `params/README.md`.

use crate::gravity::mesh::Assignment;
use crate::units::{System, Units};
use crate::{Error, Result};
use serde::{Deserialize, Serialize};

/// The embedded default run.
pub const EVRARD_TOML: &str = include_str!("../params/evrard.toml");

/// The embedded presets of the nine disk models of thesis Table 3.1 (params/modelN.toml).
pub const DISK_PRESETS: [(u32, &str); 9] = [
    (63, include_str!("../params/model63.toml")),
    (64, include_str!("../params/model64.toml")),
    (75, include_str!("../params/model75.toml")),
    (118, include_str!("../params/model118.toml")),
    (136, include_str!("../params/model136.toml")),
    (147, include_str!("../params/model147.toml")),
    (165, include_str!("../params/model165.toml")),
    (183, include_str!("../params/model183.toml")),
    (202, include_str!("../params/model202.toml")),
];

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields, default)]
pub struct Params {
    pub run: RunParams,
    pub units: UnitParams,
    pub initial_conditions: IcParams,
    pub domain: DomainParams,
    pub sph: SphParams,
    pub thermal: ThermalParams,
    pub gravity: GravityParams,
    pub timestep: TimestepParams,
    pub tracers: TracerParams,
    pub contours: ContourParams,
    pub output: OutputParams,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RunParams {
    /// Name of the run, used in logs.
    pub name: String,
    /// End time [time unit: internal for natural units, Myr for astro].
    pub t_end: f64,
    /// Stop after this many steps (0 = no limit).
    pub max_steps: u64,
}
impl Default for RunParams {
    fn default() -> Self {
        RunParams {
            name: "evrard".into(),
            t_end: 3.0,
            max_steps: 0,
        }
    }
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct UnitParams {
    /// `natural` (G = 1) or `astro` (kpc, M_sun, km/s).
    pub system: System,
    /// Physical size of the natural length unit [kpc] (ignored for astro).
    pub length_kpc: f64,
    /// Physical size of the natural mass unit [M_sun] (ignored for astro).
    pub mass_msun: f64,
    /// Mean molecular weight for temperatures.
    pub mu: f64,
}
impl Default for UnitParams {
    fn default() -> Self {
        // The thesis's Evrard sphere: 10^12 M_sun within about 100 kpc (§2.3).
        UnitParams {
            system: System::Natural,
            length_kpc: 100.0,
            mass_msun: 1.0e12,
            mu: 0.6,
        }
    }
}
impl UnitParams {
    pub fn resolve(&self) -> Units {
        Units::new(self.system, self.length_kpc, self.mass_msun, self.mu)
    }
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum IcGenerator {
    Evrard,
    Sod,
    Lattice,
    Disk,
    File,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct IcParams {
    /// `evrard`, `sod`, `lattice`, `disk` or `file`.
    pub generator: IcGenerator,
    /// TIPSY file to start from when generator = "file".
    pub file: String,
    pub evrard: EvrardParams,
    pub sod: SodParams,
    pub lattice: LatticeParams,
    pub disk: DiskParams,
}
impl Default for IcParams {
    fn default() -> Self {
        IcParams {
            generator: IcGenerator::Evrard,
            file: String::new(),
            evrard: EvrardParams::default(),
            sod: SodParams::default(),
            lattice: LatticeParams::default(),
            disk: DiskParams::default(),
        }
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

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DomainParams {
    /// Periodic box (true) or isolated, open boundaries (false).
    pub periodic: bool,
    /// Periodic box side lengths [length unit]; the box is [0, L).
    pub box_size: [f64; 3],
}
impl Default for DomainParams {
    fn default() -> Self {
        DomainParams {
            periodic: false,
            box_size: [1.0; 3],
        }
    }
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SphParams {
    /// Target number of neighbours within 2h (the particle itself not counted).
    pub n_neighbours: u32,
    /// h is kept while the count stays within n_neighbours ± this; 0 sets h afresh every
    /// step (a continuous function of the positions).
    pub neighbour_tolerance: u32,
    /// Adiabatic index of the gamma-law equation of state.
    pub gamma: f64,
    /// Linear (bulk) artificial-viscosity coefficient, thesis eq. (3.1).
    pub alpha: f64,
    /// Quadratic (von Neumann-Richtmyer) coefficient, thesis eq. (3.1).
    pub beta: f64,
    /// nu^2 = nu2_factor * hbar^2 in mu_ij, thesis eq. (3.2).
    pub nu2_factor: f64,
    /// Smallest smoothing length [length unit] (0 = none).
    pub h_min: f64,
}
impl Default for SphParams {
    fn default() -> Self {
        SphParams {
            n_neighbours: 50,
            neighbour_tolerance: 0,
            gamma: 5.0 / 3.0,
            alpha: 1.0,
            beta: 2.0,
            nu2_factor: 0.01,
            h_min: 0.0,
        }
    }
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ThermalParams {
    /// Temperature floor e_min [K].
    pub e_min_k: f64,
    /// Temperature ceiling e_max [K] (inf = off).
    pub e_max_k: f64,
    /// Radiative cooling of a primordial gas (src/cooling.rs), applied after each step.
    pub cooling: bool,
}
impl Default for ThermalParams {
    fn default() -> Self {
        ThermalParams {
            e_min_k: 0.0,
            e_max_k: f64::INFINITY,
            cooling: false,
        }
    }
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum GravitySolver {
    None,
    Direct,
    Ap3m,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct GravityParams {
    /// `ap3m` (adaptive P3M), `direct` (exact pairwise sum, isolated boxes) or `none`.
    pub solver: GravitySolver,
    /// S2 softening scale a [length unit]; Plummer-equivalent ≈ a / 2.97.
    pub softening: f64,
    /// AP3M: nodes per side of the base mesh (0 = automatic: the FFT size nearest
    /// mesh_factor N^(1/3)).
    pub mesh: usize,
    /// AP3M: the automatic base mesh's nodes per side over N^(1/3).
    pub mesh_factor: f64,
    /// AP3M: mass assignment, `cic` or `tsc`.
    pub assignment: Assignment,
    /// AP3M: the mesh force's S2 scale in mesh cells (the pair sum covers r < this).
    pub mesh_softening: f64,
    /// AP3M: deepest refinement level (thesis §1.4.2: 6).
    pub max_depth: usize,
    /// AP3M: a refinement's spacing is its parent's divided by this.
    pub refine_factor: usize,
    /// AP3M: pairs per particle above which a chaining cell is flagged for refinement.
    pub refine_threshold: usize,
    /// AP3M: cost of one FFT node operation relative to one pair force, for placement.
    pub fft_cost: f64,
}
impl Default for GravityParams {
    fn default() -> Self {
        GravityParams {
            solver: GravitySolver::Ap3m,
            softening: 0.03,
            mesh: 0,
            mesh_factor: crate::gravity::ap3m::DEFAULT_MESH_FACTOR,
            assignment: Assignment::Tsc,
            mesh_softening: 5.0,
            max_depth: 6,
            refine_factor: 4,
            refine_threshold: 256,
            fft_cost: 0.2,
        }
    }
}

impl GravityParams {
    pub fn ap3m_config(&self) -> crate::gravity::ap3m::Ap3mConfig {
        crate::gravity::ap3m::Ap3mConfig {
            mesh: self.mesh,
            mesh_factor: self.mesh_factor,
            assignment: self.assignment,
            mesh_softening: self.mesh_softening,
            max_depth: self.max_depth,
            refine_factor: self.refine_factor,
            refine_threshold: self.refine_threshold,
            fft_cost: self.fft_cost,
        }
    }
}

/// How tracer particles move (thesis §2.2, §3.4; src/tracers.rs).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum TracerDynamics {
    /// Pairwise SPH forces from the gas (viscosity scaled by q_ij) plus gravity.
    Active,
    /// The gas acceleration interpolated at the tracer, eq. (2.5) (`asmooth`).
    Passive,
    /// Moved with the interpolated gas velocity, eq. (2.4); u is the gas's there.
    VelocityField,
}

/// Which particles set the global step.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum TracerTimestep {
    /// The gas (and collisionless) particles alone; tracers take that step.
    Gas,
    /// Tracers too, as in the thesis's runs (they can shorten everyone's step).
    Global,
}

/// How a tracer's internal energy is limited (thesis §3.8, Fields 2017).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum TracerTemperature {
    /// Only u >= 0.
    Free,
    /// Held at the gas's floor, thermal.e_min_k.
    Isothermal,
    /// The gas's floor and ceiling, thermal.e_min_k and e_max_k.
    Limits,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TracerParams {
    pub dynamics: TracerDynamics,
    pub temperature: TracerTemperature,
    /// Largest fractional rise of a tracer's u in one step (0: none; the thesis: 0.01).
    pub heating_cap: f64,
    /// No heating of a tracer where the gas density at it is below this [mass unit /
    /// length unit^3] (0: off).
    pub rho_limit: f64,
    /// Artificial-viscosity prefactor q_ij on tracer-gas pairs (active tracers, eq. 3.1).
    pub q_ij: f64,
    /// Tracers add their mass to the gravitational field (the thesis left this on).
    pub gravity_source: bool,
    pub timestep: TracerTimestep,
}
impl Default for TracerParams {
    fn default() -> Self {
        TracerParams {
            dynamics: TracerDynamics::Active,
            temperature: TracerTemperature::Limits,
            heating_cap: 0.0,
            rho_limit: 0.0,
            q_ij: 1.0,
            gravity_source: false,
            timestep: TracerTimestep::Gas,
        }
    }
}

/// How contours are chosen at the first step (src/contour.rs).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ContourSelection {
    None,
    /// One ring of gas particles per `ring_radius`, in the z = 0 plane.
    Ring,
    /// The particle IDs of `ids`, one list per contour, in order.
    Ids,
}

/// Velocity (and u) of an inserted tracer.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum InitialVelocity {
    /// The mean of the two contour neighbours, eq. (2.3).
    Pairwise,
    /// The gas's kernel-interpolated velocity at the tracer, eq. (2.4).
    Velsmooth,
}

/// The unit of `contours.ring_radius`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum RingRadiusUnit {
    Length,
    ScaleLength,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ContourParams {
    pub selection: ContourSelection,
    /// Ring radii [ring_radius_unit], one contour each.
    pub ring_radius: Vec<f64>,
    /// `length` (the length unit) or `scale-length` (the disk generator's h, so the ring
    /// follows the model: thesis §3.1 puts it at 2.5 h).
    pub ring_radius_unit: RingRadiusUnit,
    /// Members of each ring.
    pub ring_members: usize,
    /// Particle IDs of each contour (selection = "ids").
    pub ids: Vec<Vec<u64>>,
    /// Insert a tracer where neighbours are farther apart [length unit]; 0: twice the
    /// contour's initial mean spacing.
    pub insert_spacing: f64,
    /// Remove a tracer closer than this to both neighbours [length unit]; 0: an eighth of
    /// the insertion spacing.
    pub remove_spacing: f64,
    /// Remove crowded tracers (beyond the thesis).
    pub removal: bool,
    /// Cut filaments whose sides come closer than this [length unit] (0: off).
    pub filament_cutoff: f64,
    /// Most tracers in the run; insertion stops there.
    pub max_tracers: u64,
    pub initial_velocity: InitialVelocity,
    /// Mass of an inserted tracer [mass unit]; 0: tracer_mass_fraction of its
    /// neighbours' mean mass.
    pub tracer_mass: f64,
    pub tracer_mass_fraction: f64,
}
impl Default for ContourParams {
    fn default() -> Self {
        ContourParams {
            selection: ContourSelection::None,
            ring_radius: vec![0.5],
            ring_radius_unit: RingRadiusUnit::Length,
            ring_members: 24,
            ids: Vec::new(),
            insert_spacing: 0.0,
            remove_spacing: 0.0,
            removal: true,
            filament_cutoff: 0.0,
            max_tracers: 100_000,
            initial_velocity: InitialVelocity::Velsmooth,
            tracer_mass: 0.0,
            tracer_mass_fraction: 0.001,
        }
    }
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TimestepParams {
    /// Multiplies every criterion (thesis §2.3.3).
    pub dtnorm: f64,
    /// Courant factor C in dt = C h / (c + 1.2 (alpha c + beta mu_max)).
    pub courant: f64,
    /// Acceleration factor in dt = C_a sqrt(h / |a|) (softening for collisionless).
    pub accel: f64,
    /// Largest step [time unit].
    pub dt_max: f64,
}
impl Default for TimestepParams {
    fn default() -> Self {
        TimestepParams {
            dtnorm: 1.0,
            courant: 0.3,
            accel: 0.3,
            dt_max: 0.01,
        }
    }
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct OutputParams {
    /// Time between TIPSY snapshots [time unit] (0 = only the first and last).
    pub snapshot_interval: f64,
    /// Steps between checkpoints (0 = only at the end).
    pub checkpoint_every: u64,
    /// Steps between plain progress lines when not on a terminal.
    pub log_every: u64,
    /// Particle IDs whose state goes to tracked.csv every step (thesis figs. 4.3-4.6).
    pub track_ids: Vec<u64>,
}
impl Default for OutputParams {
    fn default() -> Self {
        OutputParams {
            snapshot_interval: 0.1,
            checkpoint_every: 200,
            log_every: 50,
            track_ids: Vec::new(),
        }
    }
}

impl Params {
    /// Parse a parameter file's text, apply `section.key=value` overrides, validate.
    pub fn from_toml_str(text: &str, source: &str, overrides: &[String]) -> Result<Params> {
        let perr = |message: String| Error::Params {
            path: source.to_string(),
            message,
        };
        let mut table: toml::Table = toml::from_str(text).map_err(|e| perr(e.to_string()))?;
        for ov in overrides {
            apply_override(&mut table, ov).map_err(|m| perr(format!("--set {ov}: {m}")))?;
        }
        let params: Params = toml::Value::Table(table)
            .try_into()
            .map_err(|e: toml::de::Error| perr(e.to_string()))?;
        params.validate().map_err(perr)?;
        Ok(params)
    }

    pub fn from_file(path: &std::path::Path, overrides: &[String]) -> Result<Params> {
        let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
        Params::from_toml_str(&text, &path.display().to_string(), overrides)
    }

    /// The embedded default run.
    pub fn evrard_default(overrides: &[String]) -> Result<Params> {
        Params::from_toml_str(EVRARD_TOML, "params/evrard.toml (embedded)", overrides)
    }

    /// The embedded preset of disk model `model` (thesis Table 3.1), with `overrides`.
    pub fn disk_preset(model: u32, overrides: &[String]) -> Result<Params> {
        let Some((_, text)) = DISK_PRESETS.iter().find(|(m, _)| *m == model) else {
            let known: Vec<String> = DISK_PRESETS.iter().map(|(m, _)| m.to_string()).collect();
            return Err(Error::Invalid(format!(
                "no disk model {model}; Table 3.1 has models {}",
                known.join(", ")
            )));
        };
        Params::from_toml_str(
            text,
            &format!("params/model{model}.toml (embedded)"),
            overrides,
        )
    }

    pub fn to_toml_string(&self) -> String {
        toml::to_string(self).expect("parameters always serialise")
    }

    /// Range checks, each naming its key and the allowed range.
    pub fn validate(&self) -> std::result::Result<(), String> {
        fn check(
            ok: bool,
            key: &str,
            value: impl std::fmt::Display,
            allowed: &str,
        ) -> std::result::Result<(), String> {
            if ok {
                Ok(())
            } else {
                Err(format!("{key} = {value}: must be {allowed}"))
            }
        }
        let pos = |x: f64| x.is_finite() && x > 0.0;
        let p = self;
        check(
            p.run.t_end.is_finite() && p.run.t_end >= 0.0,
            "run.t_end",
            p.run.t_end,
            "finite and >= 0",
        )?;
        check(
            pos(p.units.length_kpc),
            "units.length_kpc",
            p.units.length_kpc,
            "finite and > 0",
        )?;
        check(
            pos(p.units.mass_msun),
            "units.mass_msun",
            p.units.mass_msun,
            "finite and > 0",
        )?;
        check(pos(p.units.mu), "units.mu", p.units.mu, "finite and > 0")?;
        let e = &p.initial_conditions.evrard;
        check(
            (2..=512).contains(&e.n_side),
            "initial_conditions.evrard.n_side",
            e.n_side,
            "in 2..=512",
        )?;
        check(
            pos(e.mass),
            "initial_conditions.evrard.mass",
            e.mass,
            "finite and > 0",
        )?;
        check(
            pos(e.radius),
            "initial_conditions.evrard.radius",
            e.radius,
            "finite and > 0",
        )?;
        check(
            e.u0.is_finite() && e.u0 >= 0.0,
            "initial_conditions.evrard.u0",
            e.u0,
            "finite and >= 0",
        )?;
        let s = &p.initial_conditions.sod;
        check(
            (4..=4096).contains(&s.n_per_length),
            "initial_conditions.sod.n_per_length",
            s.n_per_length,
            "in 4..=4096",
        )?;
        for (k, v) in [
            ("rho_left", s.rho_left),
            ("p_left", s.p_left),
            ("rho_right", s.rho_right),
            ("p_right", s.p_right),
        ] {
            check(
                pos(v),
                &format!("initial_conditions.sod.{k}"),
                v,
                "finite and > 0",
            )?;
        }
        let l = &p.initial_conditions.lattice;
        check(
            (2..=512).contains(&l.n_side),
            "initial_conditions.lattice.n_side",
            l.n_side,
            "in 2..=512",
        )?;
        check(
            pos(l.density),
            "initial_conditions.lattice.density",
            l.density,
            "finite and > 0",
        )?;
        check(
            l.u.is_finite() && l.u >= 0.0,
            "initial_conditions.lattice.u",
            l.u,
            "finite and >= 0",
        )?;
        check(
            l.velocity.iter().all(|v| v.is_finite()),
            "initial_conditions.lattice.velocity",
            format!("{:?}", l.velocity),
            "finite",
        )?;
        let d = &p.initial_conditions.disk;
        for (k, v, lo, hi) in [
            ("spin", d.spin, 0.0, 1.0),
            ("disk_fraction", d.disk_fraction, 0.0, 0.5),
            ("v200", d.v200, 0.0, f64::INFINITY),
            ("concentration", d.concentration, 0.0, 100.0),
            ("scale_height", d.scale_height, 0.0, 1.0),
            ("radial_dispersion", d.radial_dispersion, 0.0, 10.0),
            ("gas_temperature_k", d.gas_temperature_k, 0.0, 1e9),
            ("halo_cutoff", d.halo_cutoff, 0.0, 100.0),
            ("disk_cutoff", d.disk_cutoff, 0.0, 100.0),
        ] {
            check(
                v.is_finite() && v > lo && v <= hi,
                &format!("initial_conditions.disk.{k}"),
                v,
                &format!("in ({lo}, {hi}]"),
            )?;
        }
        for (k, v) in [
            ("bulge_fraction", d.bulge_fraction),
            ("gas_fraction", d.gas_fraction),
        ] {
            check(
                (0.0..=1.0).contains(&v),
                &format!("initial_conditions.disk.{k}"),
                v,
                "in [0, 1]",
            )?;
        }
        check(
            d.disk_fraction + d.bulge_fraction < 1.0,
            "initial_conditions.disk.bulge_fraction",
            d.bulge_fraction,
            "below 1 - disk_fraction",
        )?;
        check(
            d.gas_fraction == 0.0 || d.n_gas > 0,
            "initial_conditions.disk.n_gas",
            d.n_gas,
            "> 0 when gas_fraction > 0",
        )?;
        check(
            d.gas_fraction == 1.0 || d.n_star > 0,
            "initial_conditions.disk.n_star",
            d.n_star,
            "> 0 when gas_fraction < 1",
        )?;
        if p.initial_conditions.generator == IcGenerator::File {
            check(
                !p.initial_conditions.file.is_empty(),
                "initial_conditions.file",
                "\"\"",
                "a TIPSY file path when generator = \"file\"",
            )?;
        }
        if p.domain.periodic {
            check(
                p.domain.box_size.iter().all(|&x| pos(x)),
                "domain.box_size",
                format!("{:?}", p.domain.box_size),
                "three finite lengths > 0",
            )?;
        }
        let sph = &p.sph;
        check(
            (8..=1000).contains(&sph.n_neighbours),
            "sph.n_neighbours",
            sph.n_neighbours,
            "in 8..=1000",
        )?;
        check(
            sph.neighbour_tolerance < sph.n_neighbours,
            "sph.neighbour_tolerance",
            sph.neighbour_tolerance,
            "smaller than sph.n_neighbours",
        )?;
        check(
            sph.gamma.is_finite() && sph.gamma > 1.0,
            "sph.gamma",
            sph.gamma,
            "finite and > 1",
        )?;
        check(
            sph.alpha.is_finite() && sph.alpha >= 0.0,
            "sph.alpha",
            sph.alpha,
            "finite and >= 0",
        )?;
        check(
            sph.beta.is_finite() && sph.beta >= 0.0,
            "sph.beta",
            sph.beta,
            "finite and >= 0",
        )?;
        check(
            pos(sph.nu2_factor),
            "sph.nu2_factor",
            sph.nu2_factor,
            "finite and > 0",
        )?;
        check(
            sph.h_min.is_finite() && sph.h_min >= 0.0,
            "sph.h_min",
            sph.h_min,
            "finite and >= 0",
        )?;
        let t = &p.thermal;
        check(
            t.e_min_k.is_finite() && t.e_min_k >= 0.0,
            "thermal.e_min_k",
            t.e_min_k,
            "finite and >= 0",
        )?;
        check(
            !t.e_max_k.is_nan() && t.e_max_k > t.e_min_k,
            "thermal.e_max_k",
            t.e_max_k,
            "greater than thermal.e_min_k (inf = off)",
        )?;
        check(
            pos(p.gravity.softening),
            "gravity.softening",
            p.gravity.softening,
            "finite and > 0",
        )?;
        check(
            pos(p.gravity.mesh_factor),
            "gravity.mesh_factor",
            p.gravity.mesh_factor,
            "finite and > 0",
        )?;
        if p.domain.periodic && p.gravity.solver == GravitySolver::Direct {
            return Err("gravity.solver = \"direct\": direct summation has no periodic images; use \"none\" with domain.periodic = true".into());
        }
        let ts = &p.timestep;
        check(
            pos(ts.dtnorm),
            "timestep.dtnorm",
            ts.dtnorm,
            "finite and > 0",
        )?;
        check(
            pos(ts.courant) && ts.courant <= 1.0,
            "timestep.courant",
            ts.courant,
            "in (0, 1]",
        )?;
        check(
            pos(ts.accel) && ts.accel <= 1.0,
            "timestep.accel",
            ts.accel,
            "in (0, 1]",
        )?;
        check(
            ts.dt_max > 0.0 && !ts.dt_max.is_nan(),
            "timestep.dt_max",
            ts.dt_max,
            "> 0 (inf = no limit)",
        )?;
        check(
            pos(p.initial_conditions.evrard.tracer_mass_fraction),
            "initial_conditions.evrard.tracer_mass_fraction",
            p.initial_conditions.evrard.tracer_mass_fraction,
            "finite and > 0",
        )?;
        check(
            p.tracers.heating_cap.is_finite() && p.tracers.heating_cap >= 0.0,
            "tracers.heating_cap",
            p.tracers.heating_cap,
            "finite and >= 0 (0: none)",
        )?;
        check(
            p.tracers.rho_limit.is_finite() && p.tracers.rho_limit >= 0.0,
            "tracers.rho_limit",
            p.tracers.rho_limit,
            "finite and >= 0 (0: off)",
        )?;
        check(
            p.tracers.q_ij.is_finite() && p.tracers.q_ij >= 0.0,
            "tracers.q_ij",
            p.tracers.q_ij,
            "finite and >= 0",
        )?;
        let c = &p.contours;
        check(
            c.ring_members >= 3,
            "contours.ring_members",
            c.ring_members,
            ">= 3",
        )?;
        check(
            c.ring_radius.iter().all(|&r| pos(r)),
            "contours.ring_radius",
            format!("{:?}", c.ring_radius),
            "finite and > 0",
        )?;
        for (key, v) in [
            ("contours.insert_spacing", c.insert_spacing),
            ("contours.remove_spacing", c.remove_spacing),
            ("contours.filament_cutoff", c.filament_cutoff),
            ("contours.tracer_mass", c.tracer_mass),
        ] {
            check(
                v.is_finite() && v >= 0.0,
                key,
                v,
                "finite and >= 0 (0: automatic)",
            )?;
        }
        check(
            pos(c.tracer_mass_fraction),
            "contours.tracer_mass_fraction",
            c.tracer_mass_fraction,
            "finite and > 0",
        )?;
        let o = &p.output;
        check(
            o.snapshot_interval.is_finite() && o.snapshot_interval >= 0.0,
            "output.snapshot_interval",
            o.snapshot_interval,
            "finite and >= 0",
        )?;
        check(o.log_every > 0, "output.log_every", o.log_every, ">= 1")?;
        Ok(())
    }
}

/// Apply one `section.key=value` override to the raw table. The key must exist in the
/// schema; the value is read as TOML (a bare word that is not TOML is taken as a string).
fn apply_override(table: &mut toml::Table, ov: &str) -> std::result::Result<(), String> {
    let (key, value) = ov
        .split_once('=')
        .ok_or_else(|| "expected section.key=value".to_string())?;
    let path: Vec<&str> = key.trim().split('.').collect();
    let schema = toml::Value::try_from(Params::default()).expect("defaults serialise");
    let mut node = &schema;
    for (depth, part) in path.iter().enumerate() {
        let t = node
            .as_table()
            .ok_or_else(|| format!("`{}` is not a section", path[..depth].join(".")))?;
        node = t.get(*part).ok_or_else(|| {
            let known: Vec<&str> = t.keys().map(|k| k.as_str()).collect();
            format!(
                "unknown key `{}`; allowed here: {}",
                path[..=depth].join("."),
                known.join(", ")
            )
        })?;
    }
    if node.is_table() {
        return Err(format!("`{}` is a section, not a key", key.trim()));
    }
    let raw = value.trim();
    let parsed = toml::from_str::<toml::Table>(&format!("v = {raw}"))
        .ok()
        .and_then(|mut t| t.remove("v"))
        .unwrap_or_else(|| toml::Value::String(raw.to_string()));
    let mut cur = table;
    for part in &path[..path.len() - 1] {
        cur = cur
            .entry(part.to_string())
            .or_insert_with(|| toml::Value::Table(toml::Table::new()))
            .as_table_mut()
            .ok_or_else(|| format!("`{part}` in the file is not a section"))?;
    }
    cur.insert(path[path.len() - 1].to_string(), parsed);
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn embedded_default_equals_struct_default() {
        // but for the one key the preset sets for its problem (params/evrard.toml)
        let mut d = Params::default();
        d.gravity.mesh_factor = 2.8;
        assert_eq!(Params::evrard_default(&[]).unwrap(), d);
    }

    #[test]
    fn override_sets_value() {
        let p = Params::evrard_default(&["sph.alpha=0.5".into(), "run.name=foo".into()]).unwrap();
        assert_eq!(p.sph.alpha, 0.5);
        assert_eq!(p.run.name, "foo");
    }

    #[test]
    fn unknown_key_named() {
        let e = Params::from_toml_str("[sph]\nalfa = 1.0\n", "x.toml", &[])
            .unwrap_err()
            .to_string();
        assert!(e.contains("x.toml") && e.contains("alfa"), "{e}");
        let e = Params::evrard_default(&["sph.alfa=1".into()])
            .unwrap_err()
            .to_string();
        assert!(e.contains("sph.alfa") && e.contains("alpha"), "{e}");
    }

    #[test]
    fn wrong_type_and_range_named() {
        let e = Params::from_toml_str("[sph]\nalpha = \"big\"\n", "x.toml", &[])
            .unwrap_err()
            .to_string();
        assert!(e.contains("alpha"), "{e}");
        let e = Params::from_toml_str("[timestep]\ndtnorm = -1.0\n", "x.toml", &[])
            .unwrap_err()
            .to_string();
        assert!(e.contains("timestep.dtnorm") && e.contains("> 0"), "{e}");
    }
}
