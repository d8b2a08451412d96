//! Initial conditions: the generators named in `[initial_conditions]`, or a snapshot file.

pub mod disk;
pub mod evrard;
pub mod lattice;
pub mod params;
pub mod plummer;
pub mod sedov;
pub mod sod;
pub mod uniform;

use crate::config::{IcGenerator, Params};
use crate::particles::Particles;
use crate::Result;

/// A disk galaxy's particles (validated) and its report (scales, Toomre Q).
pub fn disk_with_report(params: &Params) -> Result<(Particles, disk::DiskReport)> {
    let units = params.units.resolve();
    let d = &params.initial_conditions.disk;
    let ic = disk::disk_galaxy(d, &units, params.sph.gamma)?;
    let report = disk::DiskReport::new(&ic, d, &units, params.sph.gamma);
    ic.particles.validate()?;
    Ok((ic.particles, report))
}

/// Build the initial particles a parameter set asks for, validated.
pub fn build(params: &Params) -> Result<Particles> {
    let units = params.units.resolve();
    let ic = &params.initial_conditions;
    let p = match ic.generator {
        IcGenerator::Evrard => evrard::evrard_sphere(&ic.evrard, units.g),
        IcGenerator::Lattice => lattice::uniform_lattice(&ic.lattice, params.domain.box_size),
        IcGenerator::Disk => disk::disk_galaxy(&ic.disk, &units, params.sph.gamma)?.particles,
        IcGenerator::Sod => sod::shock_tube(&ic.sod, params.domain.box_size, params.sph.gamma)?,
        IcGenerator::Sedov => sedov::blast(&ic.sedov, params.domain.box_size),
        IcGenerator::File => return from_file(std::path::Path::new(&ic.file), &units, params),
    };
    p.validate()?;
    Ok(p)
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
