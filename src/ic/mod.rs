//! Initial conditions: the generators named in `[initial_conditions]`, or a snapshot file,
//! then the perturbation of `[initial_conditions.perturb]` (src/ic/perturb.rs).

pub mod disk;
pub mod evrard;
pub mod lattice;
pub mod params;
pub mod perturb;
pub mod plummer;
pub mod sedov;
pub mod sod;
pub mod uniform;

use crate::config::{IcGenerator, Params};
use crate::particles::Particles;
use crate::Result;

/// Initial conditions and what was said about them: a disk's report (scales, Toomre Q)
/// and the particle the perturbation moved.
pub struct Built {
    pub particles: Particles,
    pub disk: Option<disk::DiskReport>,
    pub moved: Option<perturb::Moved>,
}

/// A disk galaxy's particles (perturbed, validated) and its report (scales, Toomre Q).
pub fn disk_with_report(params: &Params) -> Result<(Particles, disk::DiskReport)> {
    let built = disk_built(params, true)?;
    Ok((built.particles, built.disk.expect("a report was asked for")))
}

/// Build the initial particles a parameter set asks for, validated.
pub fn build(params: &Params) -> Result<Particles> {
    Ok(generate(params, false)?.particles)
}

/// [`build`], with a disk's report and what the perturbation moved.
pub fn build_reported(params: &Params) -> Result<Built> {
    generate(params, true)
}

/// The generator's particles, perturbed and validated; a disk's report where `report`.
fn generate(params: &Params, report: bool) -> Result<Built> {
    let units = params.units.resolve();
    let ic = &params.initial_conditions;
    let mut p = match ic.generator {
        IcGenerator::Evrard => evrard::evrard_sphere(&ic.evrard, units.g),
        IcGenerator::Lattice => lattice::uniform_lattice(&ic.lattice, params.domain.box_size),
        IcGenerator::Disk => return disk_built(params, report),
        IcGenerator::Sod => sod::shock_tube(&ic.sod, params.domain.box_size, params.sph.gamma)?,
        IcGenerator::Sedov => sedov::blast(&ic.sedov, params.domain.box_size),
        IcGenerator::File => from_file(std::path::Path::new(&ic.file), &units, params)?,
    };
    let moved = perturb::apply(&ic.perturb, &mut p)?;
    p.validate()?;
    Ok(Built {
        particles: p,
        disk: None,
        moved,
    })
}

/// A disk galaxy's particles, perturbed and validated; its report where `report`.
fn disk_built(params: &Params, report: bool) -> Result<Built> {
    let units = params.units.resolve();
    let ic = &params.initial_conditions;
    let mut d = disk::disk_galaxy(&ic.disk, &units, params.sph.gamma)?;
    let moved = perturb::apply(&ic.perturb, &mut d.particles)?;
    let disk = report.then(|| disk::DiskReport::new(&d, &ic.disk, &units, params.sph.gamma));
    d.particles.validate()?;
    Ok(Built {
        particles: d.particles,
        disk,
        moved,
    })
}

/// The particles of a snapshot file, validated; a refusal names the file.
fn from_file(
    path: &std::path::Path,
    units: &crate::units::Units,
    params: &Params,
) -> Result<Particles> {
    let p = crate::io::snapshot::read(path, units, params.sph.gamma)?.particles;
    if p.is_empty() {
        return Err(crate::Error::format(path, "holds no particles"));
    }
    p.validate()
        .map_err(|e| crate::Error::format(path, e.to_string()))?;
    Ok(p)
}
