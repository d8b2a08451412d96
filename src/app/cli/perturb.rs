//! `galmix perturb`: an ensemble of initial conditions that differ by one particle moved
//! (thesis §5.2, Table 5.3): the control's and each variant's TIPSY file, and
//! `DIR/ensemble.toml`, the rows as `--set` overrides of the base parameter file (the
//! rows are `ic::perturb::ensemble_rows`, src/ic/perturb.rs).

use crate::config::Params;
use crate::ic::perturb::{self, Direction, EnsembleFile, EnsembleSpec, IdAmong, PerturbParams};
use crate::io::atomic::{check_target, write_atomic};
use crate::io::snapshot;
use anyhow::{bail, Context};
use std::path::{Path, PathBuf};

#[derive(clap::Args)]
pub(super) struct PerturbArgs {
    /// The base parameter file (e.g. params/model63.toml).
    params: PathBuf,
    /// Override a parameter of every member, e.g. --set initial_conditions.disk.n_gas=4000
    /// (repeatable).
    #[arg(long = "set", value_name = "SECTION.KEY=VALUE")]
    overrides: Vec<String>,
    /// The particle moved (the thesis's: gas particle 3128).
    #[arg(long)]
    id: u64,
    /// What --id counts: all (the particle ID) or gas (the index among gas particles in ID
    /// order).
    #[arg(long, default_value = "all", value_parser = ["all", "gas"])]
    id_among: String,
    /// The displacement over the local mean interparticle spacing (thesis: 3/4).
    #[arg(long, default_value_t = 0.75)]
    fraction: f64,
    /// `all` (+x, -x, +y, -y, +z, -z: Table 5.3) or a comma list, e.g. +x,-z.
    #[arg(long, default_value = "all", allow_hyphen_values = true)]
    directions: String,
    /// A velocity added along each direction [the run's velocity unit].
    #[arg(long, default_value_t = 0.0, allow_hyphen_values = true)]
    kick: f64,
    /// The folder written: <row>.tipsy per member and ensemble.toml.
    #[arg(long)]
    out: PathBuf,
}

/// `all`, or a comma list of "+x", "-x", ..., each once.
pub(super) fn parse_directions(text: &str) -> anyhow::Result<Vec<Direction>> {
    if text.trim() == "all" {
        return Ok(Direction::ALL.to_vec());
    }
    let mut out = Vec::new();
    for word in text.split(',') {
        let d = Direction::parse(word)
            .filter(|&d| d != Direction::None)
            .with_context(|| {
                format!("--directions {text}: `{word}` is not one of +x, -x, +y, -y, +z, -z (or give all)")
            })?;
        if out.contains(&d) {
            bail!("--directions {text}: {} is given twice", d.as_str());
        }
        out.push(d);
    }
    Ok(out)
}

pub(super) fn execute(args: PerturbArgs) -> anyhow::Result<()> {
    let base = Params::from_file(&args.params, &args.overrides)?;
    if !(args.fraction.is_finite() && args.fraction >= 0.0) {
        bail!("--fraction {}: must be finite and >= 0", args.fraction);
    }
    let stem = args.params.file_stem().unwrap_or_default();
    let spec = EnsembleSpec {
        id: args.id,
        id_among: if args.id_among == "gas" {
            IdAmong::Gas
        } else {
            IdAmong::All
        },
        fraction: args.fraction,
        kick: args.kick,
        directions: parse_directions(&args.directions)?,
        thesis_names: stem == "model63" || base.run.name == "model63",
    };
    let rows = perturb::ensemble_rows(&spec);
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("creating {}", args.out.display()))?;
    let file = args.out.join("ensemble.toml");
    check_target(&file)?;
    // the generator once, without the base's own perturbation; each row perturbs a copy
    // (the generators are deterministic, so this is what a run of the row builds)
    let mut unperturbed = base.clone();
    unperturbed.initial_conditions.perturb = PerturbParams::default();
    crate::engine::budget::check(&unperturbed, crate::engine::budget::available_bytes())?;
    let particles = crate::ic::build(&unperturbed)?;
    let units = base.units.resolve();
    for row in &rows {
        let params = base.with_overrides(&format!("ensemble row {}", row.name), &row.set)?;
        let mut p = particles.clone();
        let moved = perturb::apply(&params.initial_conditions.perturb, &mut p)?;
        let out = args.out.join(format!(
            "{}.{}",
            row.name,
            snapshot::Format::default().extension()
        ));
        snapshot::write(&out, &p, &super::ic::info_at_start(&params))?;
        let what = moved.map_or("unperturbed".to_string(), |m| m.describe(&units));
        println!(
            "{} ({}): {what}; wrote {}",
            row.name,
            row.description,
            out.display()
        );
    }
    let ensemble = EnsembleFile {
        base: absolute(&args.params)?.display().to_string(),
        description: format!(
            "the control and {} variants of {}: particle {} moved by {} of the local mean \
             interparticle spacing (thesis §5.2, Table 5.3)",
            rows.len() - 1,
            stem.to_string_lossy(),
            args.id,
            args.fraction
        ),
        set: args.overrides.clone(),
        row: rows,
    };
    let text = ensemble.to_toml_string();
    write_atomic(&file, |w| w.write_all(text.as_bytes()))?;
    println!("wrote {} ({} rows)", file.display(), ensemble.row.len());
    Ok(())
}

/// `path` made absolute against the working directory (not resolving links).
pub(super) fn absolute(path: &Path) -> anyhow::Result<PathBuf> {
    std::path::absolute(path).with_context(|| format!("{}: no absolute path", path.display()))
}
