//! `[initial_conditions.perturb]`: one particle of any generator's initial conditions
//! moved by a fraction of the local mean interparticle spacing along ±x, ±y or ±z, and
//! optionally kicked along the same axis (thesis §5.2, Table 5.3: gas particle 3128 moved
//! by 3/4 of the spacing at its radius, about 0.064 kpc); and the rows of an ensemble of
//! such variants (`galmix perturb`).
//!
//! The local mean interparticle spacing at the particle's radius is
//!
//!   s = n̄^(-1/3),   n̄ = (1/M) Σ_j n_j,   n_j = (k − 1) / (4π/3 r_{k,j}³),
//!
//! over the M = [`RING`] particles of the moved particle's kind nearest to it in
//! cylindrical radius R = √(x² + y²) about the origin (itself among them; ties by ID),
//! r_{k,j} the distance from particle j to its k-th nearest other particle of the same
//! kind, k = [`NEIGHBOURS`] ((k − 1)/V_k is the unbiased k-nearest-neighbour estimate of a
//! Poisson process's number density). The displacement is `fraction` s along `direction`.
//!
//! With no `id`, `direction = "none"`, or a zero displacement and kick, the particles are
//! left untouched, bit for bit.

use crate::config::{check, Checked};
use crate::particles::{Kind, Particles};
use crate::units::Units;
use crate::{Error, Result};
use glam::DVec3;
use serde::{Deserialize, Serialize};
use std::f64::consts::PI;

/// Particles of the same kind nearest in cylindrical radius whose densities are averaged.
pub const RING: usize = 64;
/// The k of the k-nearest-neighbour density estimate.
pub const NEIGHBOURS: usize = 16;

/// The axis and sense a particle is moved along.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum Direction {
    #[serde(rename = "none")]
    None,
    #[serde(rename = "+x")]
    PlusX,
    #[serde(rename = "-x")]
    MinusX,
    #[serde(rename = "+y")]
    PlusY,
    #[serde(rename = "-y")]
    MinusY,
    #[serde(rename = "+z")]
    PlusZ,
    #[serde(rename = "-z")]
    MinusZ,
}

impl Direction {
    /// The six moves of thesis Table 5.3, in its order (runs 0631 to 0636).
    pub const ALL: [Direction; 6] = [
        Direction::PlusX,
        Direction::MinusX,
        Direction::PlusY,
        Direction::MinusY,
        Direction::PlusZ,
        Direction::MinusZ,
    ];

    /// The unit vector (zero for `none`).
    pub fn unit(self) -> DVec3 {
        match self {
            Direction::None => DVec3::ZERO,
            Direction::PlusX => DVec3::X,
            Direction::MinusX => -DVec3::X,
            Direction::PlusY => DVec3::Y,
            Direction::MinusY => -DVec3::Y,
            Direction::PlusZ => DVec3::Z,
            Direction::MinusZ => -DVec3::Z,
        }
    }

    /// As written in a parameter file: "none", "+x", ...
    pub fn as_str(self) -> &'static str {
        match self {
            Direction::None => "none",
            Direction::PlusX => "+x",
            Direction::MinusX => "-x",
            Direction::PlusY => "+y",
            Direction::MinusY => "-y",
            Direction::PlusZ => "+z",
            Direction::MinusZ => "-z",
        }
    }

    /// One of "none", "+x", "-x", "+y", "-y", "+z", "-z".
    pub fn parse(s: &str) -> Option<Direction> {
        std::iter::once(Direction::None)
            .chain(Direction::ALL)
            .find(|d| d.as_str() == s.trim())
    }

    /// The suffix of an ensemble row's name: px, mx, py, my, pz, mz.
    fn short(self) -> &'static str {
        match self {
            Direction::None => "control",
            Direction::PlusX => "px",
            Direction::MinusX => "mx",
            Direction::PlusY => "py",
            Direction::MinusY => "my",
            Direction::PlusZ => "pz",
            Direction::MinusZ => "mz",
        }
    }
}

/// What `id` counts.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum IdAmong {
    /// `id` is the particle's ID.
    All,
    /// `id` is the index, from 0, of the particle among the gas particles in ID order
    /// (HYDRA's numbering of its SPH particles); the disk generator numbers gas first from
    /// 0, so there it is the ID too.
    Gas,
}

/// `[initial_conditions.perturb]`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PerturbParams {
    /// The particle moved (absent: none is).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub id: Option<u64>,
    /// `all` (the particle ID) or `gas` (the index among gas particles in ID order).
    pub id_among: IdAmong,
    /// "none", "+x", "-x", "+y", "-y", "+z" or "-z".
    pub direction: Direction,
    /// The displacement over the local mean interparticle spacing (module doc).
    pub fraction: f64,
    /// A velocity added along `direction` [velocity unit].
    pub kick: f64,
}

impl Default for PerturbParams {
    fn default() -> Self {
        PerturbParams {
            id: None,
            id_among: IdAmong::All,
            direction: Direction::None,
            fraction: 0.75,
            kick: 0.0,
        }
    }
}

impl PerturbParams {
    /// Range checks, each naming its key and the allowed range.
    pub fn validate(&self) -> Checked {
        check(
            self.fraction.is_finite() && self.fraction >= 0.0,
            "initial_conditions.perturb.fraction",
            self.fraction,
            "finite and >= 0",
        )?;
        check(
            self.kick.is_finite(),
            "initial_conditions.perturb.kick",
            self.kick,
            "finite",
        )?;
        check(
            self.direction == Direction::None || self.id.is_some(),
            "initial_conditions.perturb.direction",
            format!("\"{}\"", self.direction.as_str()),
            "\"none\" unless initial_conditions.perturb.id names the particle to move",
        )
    }

    /// Does this move anything?
    pub fn is_active(&self) -> bool {
        self.id.is_some() && self.direction != Direction::None
    }
}

/// What a perturbation did, in internal units.
#[derive(Clone, Debug, PartialEq)]
pub struct Moved {
    pub id: u64,
    /// The particle's index in storage order.
    pub index: usize,
    pub kind: Kind,
    pub direction: Direction,
    /// Cylindrical radius about the origin before the move.
    pub radius: f64,
    /// The local mean interparticle spacing of the module doc (`None` when not needed:
    /// `fraction` = 0).
    pub spacing: Option<f64>,
    /// The displacement and the velocity added.
    pub displacement: DVec3,
    pub kick: DVec3,
}

impl Moved {
    /// The run-log line: which particle, its kind and radius, the spacing and the move.
    pub fn describe(&self, units: &Units) -> String {
        let kpc = units.length_kpc;
        let spacing = self
            .spacing
            .map_or("not needed (fraction 0)".to_string(), |s| {
                format!("{:.4} kpc", s * kpc)
            });
        format!(
            "perturbation: particle {} ({:?}, index {}) at R = {:.4} kpc moved {} by {:.4} kpc \
             (local mean interparticle spacing {spacing}), velocity kick {:.4} km/s",
            self.id,
            self.kind,
            self.index,
            self.radius * kpc,
            self.direction.as_str(),
            self.displacement.length() * kpc,
            self.kick.length() * units.velocity_kms,
        )
    }
}

/// The index of the particle `p` names, or an error naming the key.
fn find(p: &Particles, id: u64, among: IdAmong) -> Result<usize> {
    let key = "initial_conditions.perturb.id";
    match among {
        IdAmong::All => p.id.iter().position(|&i| i == id).ok_or_else(|| {
            Error::Invalid(format!(
                "{key} = {id}: no particle has this ID (the initial conditions hold {} particles)",
                p.len()
            ))
        }),
        IdAmong::Gas => {
            let mut gas: Vec<usize> = (0..p.len()).filter(|&i| p.kind[i] == Kind::Gas).collect();
            gas.sort_by_key(|&i| p.id[i]);
            gas.get(id as usize).copied().ok_or_else(|| {
                Error::Invalid(format!(
                    "{key} = {id} with id_among = \"gas\": there are only {} gas particles",
                    gas.len()
                ))
            })
        }
    }
}

/// Apply `params` to `p` (module doc); `None` where nothing was to move.
pub fn apply(params: &PerturbParams, p: &mut Particles) -> Result<Option<Moved>> {
    let Some(id) = params.id else {
        return Ok(None);
    };
    let index = find(p, id, params.id_among)?;
    if params.direction == Direction::None {
        return Ok(None);
    }
    let unit = params.direction.unit();
    let spacing = if params.fraction > 0.0 {
        Some(local_spacing(p, index)?)
    } else {
        None
    };
    let displacement = spacing.map_or(DVec3::ZERO, |s| params.fraction * s * unit);
    let kick = params.kick * unit;
    let radius = p.pos[index].truncate().length();
    // adding a zero would turn a -0.0 coordinate into +0.0: only a real move touches it
    if displacement != DVec3::ZERO {
        p.pos[index] += displacement;
    }
    if kick != DVec3::ZERO {
        p.vel[index] += kick;
    }
    Ok(Some(Moved {
        id: p.id[index],
        index,
        kind: p.kind[index],
        direction: params.direction,
        radius,
        spacing,
        displacement,
        kick,
    }))
}

/// The local mean interparticle spacing at particle `index`'s radius (module doc).
pub fn local_spacing(p: &Particles, index: usize) -> Result<f64> {
    let kind = p.kind[index];
    let same: Vec<usize> = (0..p.len()).filter(|&i| p.kind[i] == kind).collect();
    if same.len() < 3 {
        return Err(Error::Invalid(format!(
            "initial_conditions.perturb.fraction = a fraction of the spacing of {kind:?} \
             particles, but there are {} of them: give fraction = 0 (a kick alone)",
            same.len()
        )));
    }
    let cyl = |i: usize| p.pos[i].truncate().length();
    let r0 = cyl(index);
    let mut ring = same.clone();
    ring.sort_by(|&a, &b| {
        (cyl(a) - r0)
            .abs()
            .total_cmp(&(cyl(b) - r0).abs())
            .then(p.id[a].cmp(&p.id[b]))
    });
    ring.truncate(RING);
    let k = NEIGHBOURS.min(same.len() - 1).max(2);
    let mut d2 = Vec::with_capacity(same.len());
    let mean_n = ring
        .iter()
        .map(|&j| {
            d2.clear();
            d2.extend(
                same.iter()
                    .filter(|&&i| i != j)
                    .map(|&i| p.pos[i].distance_squared(p.pos[j])),
            );
            let (_, rk2, _) = d2.select_nth_unstable_by(k - 1, f64::total_cmp);
            (k as f64 - 1.0) / (4.0 / 3.0 * PI * rk2.sqrt().powi(3))
        })
        .sum::<f64>()
        / ring.len() as f64;
    Ok(mean_n.powf(-1.0 / 3.0))
}

/// One member of an ensemble: its name, what it is, and the `--set` overrides that make it
/// from the base parameters.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct EnsembleRow {
    pub name: String,
    pub description: String,
    pub set: Vec<String>,
}

/// What the variants of an ensemble share.
#[derive(Clone, Debug, PartialEq)]
pub struct EnsembleSpec {
    pub id: u64,
    pub id_among: IdAmong,
    pub fraction: f64,
    pub kick: f64,
    pub directions: Vec<Direction>,
    /// Name the rows by thesis Table 5.3's run IDs (0630 control, 0631 +x, ... 0636 -z),
    /// for a Model 63 base; otherwise control, px, mx, py, my, pz, mz.
    pub thesis_names: bool,
}

/// The control (direction "none") and one row per direction of `spec`.
pub fn ensemble_rows(spec: &EnsembleSpec) -> Vec<EnsembleRow> {
    let key = "initial_conditions.perturb";
    let name = |d: Direction| {
        if spec.thesis_names {
            let k = Direction::ALL
                .iter()
                .position(|&a| a == d)
                .map_or(0, |k| k + 1);
            format!("063{k}")
        } else {
            d.short().to_string()
        }
    };
    let control = EnsembleRow {
        name: name(Direction::None),
        description: "control".into(),
        set: vec![format!("{key}.direction=\"none\"")],
    };
    let among = match spec.id_among {
        IdAmong::All => "",
        IdAmong::Gas => " (among the gas)",
    };
    let variants = spec.directions.iter().map(|&d| {
        let mut description = format!(
            "particle {}{among} moved {} by {} of the spacing",
            spec.id,
            d.as_str(),
            spec.fraction
        );
        let mut set = vec![format!("{key}.id={}", spec.id)];
        if spec.id_among != IdAmong::All {
            set.push(format!("{key}.id_among=\"gas\""));
        }
        set.push(format!("{key}.direction=\"{}\"", d.as_str()));
        set.push(format!("{key}.fraction={}", spec.fraction));
        if spec.kick != 0.0 {
            description.push_str(&format!(", kicked by {} along it", spec.kick));
            set.push(format!("{key}.kick={}", spec.kick));
        }
        EnsembleRow {
            name: name(d),
            description,
            set,
        }
    });
    std::iter::once(control).chain(variants).collect()
}

/// An ensemble's description file (`DIR/ensemble.toml`): the base parameter file, the
/// overrides every row shares, and the rows.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct EnsembleFile {
    pub base: String,
    pub description: String,
    pub set: Vec<String>,
    pub row: Vec<EnsembleRow>,
}

impl EnsembleFile {
    pub fn to_toml_string(&self) -> String {
        toml::to_string(self).expect("an ensemble description always serialises")
    }
}
