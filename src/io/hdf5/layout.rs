//! The SWIFT snapshot layout as the readers check it: the names of the groups, particle
//! types and datasets, the dimensions of each dataset (the per-dataset unit attributes),
//! and the run's unit system in cgs (the `Units` group).
//!
//! Each name was checked against the reader that needs it (swiftsimio 12.4, yt 4.4,
//! pynbody 2.8):
//! - `Header/Code` is "SWIFT": yt's `SwiftDataset._is_valid` claims a file only when it
//!   decodes to exactly that (yt/frontends/swift/data_structures.py), and its Gadget
//!   frontend claims every other file with a Header and reads it in Gadget's units. The
//!   code that wrote the file is named in the `Code` group (`Code` = "galmix", as SWIFT
//!   writes its own name and version there), which swiftsimio reads as `metadata.code`.
//! - `Units` and `InternalCodeUnits` hold the five "Unit … in cgs (U_…)" attributes as
//!   length-1 arrays: swiftsimio reads `Units` (and takes every attribute there for a
//!   unit, so nothing else may sit in it), pynbody `InternalCodeUnits`.
//! - `Policy` is pynbody's test that a file is SWIFT's; yt reads its "cosmological
//!   integration". `Cosmology` holds "Cosmological run" = 0 (pynbody, swiftsimio).
//!   `Parameters` (yt: "InitialConditions:periodic"), `RuntimePars` (yt:
//!   "PeriodicBoundariesOn"), `HydroScheme` and `SubgridScheme` (yt opens both;
//!   swiftsimio takes gamma from HydroScheme's "Adiabatic index").
//! - Per dataset: "U_M/U_L/U_t/U_I/U_T exponent" (swiftsimio, pynbody), the "a-scale" and
//!   "h-scale exponent", the cgs conversion factors and a Description, as SWIFT's
//!   `io_write_attributes` and swiftsimio's own writer store them.
//!
//! Tracers are PartType3, AREPO's tracer type; their IDs are `TracerIDs` (AREPO's tracers
//! carry no `ParticleIDs` either), so that pynbody, which maps PartType3 onto its dark
//! matter and counts a type by its `ParticleIDs`, keeps them out of `s.dm`; and their gas
//! state is `TracerDensities`, `TracerInternalEnergies`, ... ([`tracer_name`]), because yt
//! aliases its `("gas", "density")` to a `Densities` of any particle type, and one in
//! PartType3 takes the alias from the gas (its SPH projections then refuse the field).

use crate::particles::Kind;
use crate::units::Units;

/// One kpc in cm (IAU 2015: 1 pc = 648000/π au, 1 au = 1.495978707e13 cm).
pub const KPC_CM: f64 = 3.085_677_581_491_367e21;
/// One solar mass in g (IAU 2015 nominal GM_sun / CODATA 2018 G).
pub const MSUN_G: f64 = 1.988_409_870_698_051e33;
/// One Myr in s (Julian years), the year of `KPC_PER_KMS_IN_MYR`.
pub const MYR_S: f64 = 3.155_76e13;

/// The code that wrote the file's `Header/Code` (see the module's doc).
pub const HEADER_CODE: &str = "SWIFT";
/// galmix's name in the `Code` group.
pub const CODE_NAME: &str = "galmix";
/// SWIFT's particle types 0..6 (gas, dark matter, boundary, sinks, stars, black holes,
/// neutrinos): the length of the Header's per-type arrays.
pub const TYPE_COUNT: usize = 7;
/// The Header attribute SWIFT records its initial-conditions shift in: file positions are
/// galmix positions + Shift.
pub const SHIFT: &str = "Shift";
/// The top-level group with one dataset per contour: its members' IDs in order.
pub const CONTOURS: &str = "Contours";

/// The five unit attributes of `Units`, in SWIFT's names, with the dimension each is for.
pub const UNIT_NAMES: [(&str, Dim); 5] = [
    ("Unit mass in cgs (U_M)", Dim::M),
    ("Unit length in cgs (U_L)", Dim::L),
    ("Unit time in cgs (U_t)", Dim::T),
    ("Unit current in cgs (U_I)", Dim::I),
    ("Unit temperature in cgs (U_T)", Dim::K),
];

/// A base dimension of SWIFT's unit system.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Dim {
    M,
    L,
    T,
    I,
    K,
}

/// The SWIFT particle type of a galmix particle kind.
pub fn part_type(kind: Kind) -> usize {
    match kind {
        Kind::Gas => 0,
        Kind::Dark => 1,
        Kind::Tracer => 3,
        Kind::Star => 4,
    }
}

/// The group of a particle type, `PartTypeN`.
pub fn group_name(part_type: usize) -> String {
    format!("PartType{part_type}")
}

/// The kinds in the order the file holds their groups.
pub const KINDS: [Kind; 4] = [Kind::Gas, Kind::Dark, Kind::Tracer, Kind::Star];

/// Powers of mass, length, time and temperature of a quantity, and SWIFT's a-scale
/// exponent for it (its comoving scaling; a = 1 here).
#[derive(Clone, Copy, Debug)]
pub struct Dims {
    pub mass: f64,
    pub length: f64,
    pub time: f64,
    pub temperature: f64,
    pub a_scale: f64,
}

const fn dims(mass: f64, length: f64, time: f64, temperature: f64, a_scale: f64) -> Dims {
    Dims {
        mass,
        length,
        time,
        temperature,
        a_scale,
    }
}

/// A dataset of a particle group: its name, what it holds, and its dimensions.
#[derive(Clone, Copy, Debug)]
pub struct Field {
    pub name: &'static str,
    pub description: &'static str,
    pub dims: Dims,
}

pub const COORDINATES: Field = Field {
    name: "Coordinates",
    description: "Co-moving positions of the particles",
    dims: dims(0.0, 1.0, 0.0, 0.0, 1.0),
};
pub const VELOCITIES: Field = Field {
    name: "Velocities",
    description: "Peculiar velocities of the particles",
    dims: dims(0.0, 1.0, -1.0, 0.0, 0.0),
};
pub const MASSES: Field = Field {
    name: "Masses",
    description: "Masses of the particles",
    dims: dims(1.0, 0.0, 0.0, 0.0, 0.0),
};
pub const PARTICLE_IDS: Field = Field {
    name: "ParticleIDs",
    description: "Unique IDs of the particles",
    dims: dims(0.0, 0.0, 0.0, 0.0, 0.0),
};
pub const TRACER_IDS: Field = Field {
    name: "TracerIDs",
    description: "Unique IDs of the tracer particles (galmix particle IDs)",
    dims: dims(0.0, 0.0, 0.0, 0.0, 0.0),
};
pub const SMOOTHING_LENGTHS: Field = Field {
    name: "SmoothingLengths",
    description: "Smoothing lengths h of the particles (the B2 kernel reaches 2h)",
    dims: dims(0.0, 1.0, 0.0, 0.0, 1.0),
};
pub const INTERNAL_ENERGIES: Field = Field {
    name: "InternalEnergies",
    description: "Specific internal energies of the particles",
    dims: dims(0.0, 2.0, -2.0, 0.0, -2.0),
};
pub const DENSITIES: Field = Field {
    name: "Densities",
    description: "SPH densities of the particles",
    dims: dims(1.0, -3.0, 0.0, 0.0, -3.0),
};
pub const PRESSURES: Field = Field {
    name: "Pressures",
    description: "Pressures of the particles, (gamma - 1) rho u",
    dims: dims(1.0, -1.0, -2.0, 0.0, -5.0),
};
pub const TEMPERATURES: Field = Field {
    name: "Temperatures",
    description: "Temperatures of the particles, (gamma - 1) mu m_p u / k_B",
    dims: dims(0.0, 0.0, 0.0, 1.0, 0.0),
};
pub const POTENTIALS: Field = Field {
    name: "Potentials",
    description: "Gravitational potentials per unit mass of the particles",
    dims: dims(0.0, 2.0, -2.0, 0.0, -1.0),
};
pub const SOFTENINGS: Field = Field {
    name: "Softenings",
    description: "Plummer-equivalent gravitational softenings (S2 scale a / 2.97)",
    dims: dims(0.0, 1.0, 0.0, 0.0, 1.0),
};
pub const CONTOUR_IDS: Field = Field {
    name: "ContourIDs",
    description: "The contour each tracer belongs to (-1: none); members in order in /Contours",
    dims: dims(0.0, 0.0, 0.0, 0.0, 0.0),
};

/// The name of a gas-state dataset in the tracers' group: `Tracer` + the gas's name.
pub fn tracer_name(field: &Field) -> &'static str {
    match field.name {
        "SmoothingLengths" => "TracerSmoothingLengths",
        "InternalEnergies" => "TracerInternalEnergies",
        "Densities" => "TracerDensities",
        "Pressures" => "TracerPressures",
        "Temperatures" => "TracerTemperatures",
        other => other,
    }
}

/// The names a quantity goes by in initial conditions: SWIFT's snapshot name first, then
/// GADGET's (which SWIFT's own IC reader and makeIC scripts use).
pub const SMOOTHING_LENGTH_NAMES: [&str; 2] = ["SmoothingLengths", "SmoothingLength"];
pub const INTERNAL_ENERGY_NAMES: [&str; 2] = ["InternalEnergies", "InternalEnergy"];
pub const DENSITY_NAMES: [&str; 2] = ["Densities", "Density"];

/// A unit system as the sizes of its units in cgs.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CgsUnits {
    pub mass_g: f64,
    pub length_cm: f64,
    pub time_s: f64,
}

impl CgsUnits {
    /// The run's internal units in cgs. The time unit is length / velocity, so that a
    /// velocity's conversion (U_L / U_t) is exactly the run's km/s scale.
    pub fn of(units: &Units) -> CgsUnits {
        let length_cm = units.length_kpc * KPC_CM;
        CgsUnits {
            mass_g: units.mass_msun * MSUN_G,
            length_cm,
            time_s: length_cm / (units.velocity_kms * 1.0e5),
        }
    }

    /// The cgs value of one unit of a quantity of these dimensions.
    pub fn factor(&self, d: &Dims) -> f64 {
        self.mass_g.powf(d.mass) * self.length_cm.powf(d.length) * self.time_s.powf(d.time)
    }

    /// The value of `dim`'s unit attribute (current and temperature: 1, galmix's
    /// temperatures are in K).
    pub fn unit(&self, dim: Dim) -> f64 {
        match dim {
            Dim::M => self.mass_g,
            Dim::L => self.length_cm,
            Dim::T => self.time_s,
            Dim::I | Dim::K => 1.0,
        }
    }

    /// The factor that takes a value of dimensions `d` from these units to `to`'s.
    pub fn to(&self, to: &CgsUnits, d: &Dims) -> f64 {
        (self.mass_g / to.mass_g).powf(d.mass)
            * (self.length_cm / to.length_cm).powf(d.length)
            * (self.time_s / to.time_s).powf(d.time)
    }
}

/// One time unit of `units` in Myr, as [`CgsUnits::of`] has it (a check on the constants).
pub fn time_unit_myr(units: &Units) -> f64 {
    CgsUnits::of(units).time_s / MYR_S
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::units::{System, KPC_PER_KMS_IN_MYR};

    /// The cgs time unit agrees with galmix's own Myr (KPC_PER_KMS_IN_MYR), so SWIFT
    /// readers' times in Myr are the run log's.
    #[test]
    fn cgs_units_agree_with_the_run_units() {
        for units in [
            Units::new(System::Astro, 1.0, 1.0, 0.6),
            Units::new(System::Natural, 100.0, 1.0e12, 0.6),
        ] {
            let rel = time_unit_myr(&units) / units.time_myr - 1.0;
            assert!(rel.abs() < 1e-6, "{rel}");
        }
        assert!((KPC_PER_KMS_IN_MYR * MYR_S / (KPC_CM / 1e5) - 1.0).abs() < 1e-6);
        let astro = CgsUnits::of(&Units::new(System::Astro, 1.0, 1.0, 0.6));
        // a velocity unit of exactly 1 km/s
        let v = astro.factor(&VELOCITIES.dims);
        assert!((v / 1e5 - 1.0).abs() < 1e-12, "{v}");
        // G in these units is G_ASTRO
        let g_cgs = 6.674_30e-8;
        let g = g_cgs * astro.mass_g * astro.time_s.powi(2) / astro.length_cm.powi(3);
        assert!((g / crate::units::G_ASTRO - 1.0).abs() < 1e-4, "{g}");
    }
}
