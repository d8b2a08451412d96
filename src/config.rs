//! Parameter files: TOML parsed into typed structs, `--set` overrides, and validation.
//!
//! Every key has a default (the embedded Evrard run, `params/evrard.toml`); unknown keys,
//! wrong types and out-of-range values are errors naming the file, the key and what is
//! allowed. The table of keys with units is `params/README.md`.
//!
//! Each section's struct, its defaults and its range checks live beside the module that
//! uses it (`src/sph/params.rs`, `src/gravity/params.rs`, ...) and are re-exported here;
//! this file composes them into [`Params`] and holds the checks that span sections.

use crate::{Error, Result};
use serde::{Deserialize, Serialize};

pub use crate::domain::params::DomainParams;
pub use crate::engine::timestep::params::{Scheme as TimestepScheme, TimestepParams};
pub use crate::gravity::params::{GravityParams, GravitySolver};
pub use crate::ic::params::{
    DiskParams, EvrardParams, HaloKind, IcGenerator, IcParams, LatticeParams, SedovParams,
    SodParams,
};
pub use crate::ic::perturb::{Direction as PerturbDirection, IdAmong, PerturbParams};
pub use crate::sph::params::SphParams;
pub use crate::star_formation::StarFormationParams;
pub use crate::thermal::params::ThermalParams;
pub use crate::tracers::contour::params::{
    AtCap, ContourParams, ContourSelection, InitialVelocity, RingRadiusUnit,
};
pub use crate::tracers::params::{TracerDynamics, TracerParams, TracerTemperature, TracerTimestep};
pub use crate::units::params::UnitParams;

/// The embedded default run.
pub const EVRARD_TOML: &str = include_str!("../params/evrard.toml");

/// The embedded Sedov-Taylor blast (`galmix ic sedov`).
pub const SEDOV_TOML: &str = include_str!("../params/sedov.toml");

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

/// The outcome of a range check: the error is the message naming the key, its value and
/// what is allowed (the caller adds the file).
pub type Checked = std::result::Result<(), String>;

/// `key = value: must be allowed` unless `ok`.
pub(crate) fn check(ok: bool, key: &str, value: impl std::fmt::Display, allowed: &str) -> Checked {
    if ok {
        Ok(())
    } else {
        Err(format!("{key} = {value}: must be {allowed}"))
    }
}

/// The most snapshots a run may ask for (`run.t_end / output.snapshot_interval`).
pub const MAX_SNAPSHOTS: u64 = 100_000;

/// Finite and > 0.
pub(crate) fn positive(x: f64) -> bool {
    x.is_finite() && x > 0.0
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields, default)]
pub struct Params {
    pub run: RunParams,
    pub units: UnitParams,
    pub initial_conditions: IcParams,
    pub domain: DomainParams,
    pub sph: SphParams,
    pub thermal: ThermalParams,
    /// Off, and left out of the canonical text, unless set (src/star_formation.rs).
    #[serde(skip_serializing_if = "StarFormationParams::is_default")]
    pub star_formation: StarFormationParams,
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
impl RunParams {
    /// Range checks, each naming its key and the allowed range.
    pub fn validate(&self) -> Checked {
        check(
            self.t_end.is_finite() && self.t_end >= 0.0,
            "run.t_end",
            self.t_end,
            "finite and >= 0",
        )?;
        // the default run directory is runs/<name>: one folder name, never a path out
        let folder = !self.name.is_empty()
            && self.name != "."
            && self.name != ".."
            && !self.name.contains(['/', '\\', '\0']);
        check(
            folder,
            "run.name",
            format!("{:?}", self.name),
            "one folder name under runs/ (not empty, no '/' or '\\', not '.' or '..')",
        )
    }
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct OutputParams {
    /// Time between snapshots [time unit] (0 = only the first and last).
    pub snapshot_interval: f64,
    /// The snapshots' format: `tipsy` (default), `hdf5` (SWIFT's layout) or `both`. Left
    /// out of the canonical parameter text while it is the default, so that the
    /// parameters' hash of runs made before the key existed is unchanged.
    #[serde(skip_serializing_if = "OutputFormat::is_tipsy")]
    pub format: OutputFormat,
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
            format: OutputFormat::Tipsy,
            checkpoint_every: 200,
            log_every: 50,
            track_ids: Vec::new(),
        }
    }
}
/// `output.format`: which snapshot formats a run writes.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum OutputFormat {
    /// TIPSY (pynbody, Topsy), which every galmix analysis reads.
    #[default]
    Tipsy,
    /// HDF5 in SWIFT's layout (swiftsimio, yt, pynbody).
    Hdf5,
    /// Both, side by side: snap_NNNN.tipsy and snap_NNNN.hdf5.
    Both,
}

impl OutputFormat {
    pub fn is_tipsy(&self) -> bool {
        *self == OutputFormat::Tipsy
    }

    /// The snapshot formats written, TIPSY first.
    pub fn formats(self) -> &'static [crate::io::snapshot::Format] {
        use crate::io::snapshot::Format;
        match self {
            OutputFormat::Tipsy => &[Format::Tipsy],
            OutputFormat::Hdf5 => &[Format::Hdf5],
            OutputFormat::Both => &[Format::Tipsy, Format::Hdf5],
        }
    }
}

impl OutputParams {
    /// Range checks, each naming its key and the allowed range.
    pub fn validate(&self) -> Checked {
        check(
            self.snapshot_interval.is_finite() && self.snapshot_interval >= 0.0,
            "output.snapshot_interval",
            self.snapshot_interval,
            "finite and >= 0",
        )?;
        check(
            self.log_every > 0,
            "output.log_every",
            self.log_every,
            ">= 1",
        )
    }
}

impl Params {
    /// These parameters with `overrides` applied on top, validated again; `source` names
    /// them in an error.
    pub fn with_overrides(&self, source: &str, overrides: &[String]) -> Result<Params> {
        Params::from_toml_str(&self.to_toml_string(), source, overrides)
    }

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

    /// The embedded Sedov-Taylor blast, params/sedov.toml.
    pub fn sedov_default(overrides: &[String]) -> Result<Params> {
        Params::from_toml_str(SEDOV_TOML, "params/sedov.toml (embedded)", overrides)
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

    /// The defaults with every key that is absent by default given a value, so that
    /// `--set` knows all the keys there are.
    fn schema() -> Params {
        let mut p = Params::default();
        p.initial_conditions.perturb.id = Some(0);
        p.output.format = OutputFormat::Both;
        p.thermal.jeans_floor = 1.0;
        p.star_formation.enabled = true;
        p.contours.at_cap = AtCap::End;
        p
    }

    pub fn to_toml_string(&self) -> String {
        toml::to_string(self).expect("parameters always serialise")
    }

    /// Every section's range checks, then those that span sections; the first failure
    /// names its key and the allowed range.
    pub fn validate(&self) -> Checked {
        self.run.validate()?;
        self.units.validate()?;
        self.initial_conditions.validate()?;
        self.domain.validate()?;
        self.sph.validate()?;
        self.thermal.validate()?;
        self.gravity.validate()?;
        if self.domain.periodic && self.gravity.solver == GravitySolver::Direct {
            return Err("gravity.solver = \"direct\": direct summation has no periodic images; use \"none\" with domain.periodic = true".into());
        }
        if self.thermal.jeans_floor > 0.0 && self.gravity.solver == GravitySolver::None {
            return Err("thermal.jeans_floor: the Jeans floor needs self-gravity, and gravity.solver = \"none\"; set thermal.jeans_floor = 0".into());
        }
        self.star_formation.validate()?;
        self.check_star_formation()?;
        self.timestep.validate()?;
        self.tracers.validate()?;
        self.contours.validate()?;
        self.output.validate()?;
        let interval = self.output.snapshot_interval;
        let snapshots = if interval > 0.0 {
            self.run.t_end / interval
        } else {
            0.0
        };
        check(
            snapshots <= MAX_SNAPSHOTS as f64,
            "output.snapshot_interval",
            interval,
            &format!(
                "at least run.t_end / {MAX_SNAPSHOTS} = {:e}: run.t_end = {} would take {snapshots:.3e} snapshots",
                self.run.t_end / MAX_SNAPSHOTS as f64,
                self.run.t_end
            ),
        )
    }

    /// Star formation's needs of the other sections: self-gravity (its Jeans condition),
    /// and a Jeans floor that leaves gas below the ratio it asks for.
    fn check_star_formation(&self) -> Checked {
        let sf = &self.star_formation;
        if !sf.enabled {
            return Ok(());
        }
        if self.gravity.solver == GravitySolver::None {
            return Err("star_formation.enabled: stars form from gas below its Jeans mass, which needs self-gravity, and gravity.solver = \"none\"".into());
        }
        if self.thermal.jeans_floor >= sf.jeans_ratio {
            return Err(format!(
                "star_formation.jeans_ratio = {}: no gas can form stars while thermal.jeans_floor = {} holds every M_J at or above that many kernel masses; set star_formation.jeans_ratio above it",
                sf.jeans_ratio, self.thermal.jeans_floor
            ));
        }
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
    let schema = toml::Value::try_from(Params::schema()).expect("defaults serialise");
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
