//! `galmix analyze ensemble DIR`: the members of an ensemble (one run directory each)
//! against their control: d(t) of thesis eq. 5.5 and its position-only part, λ and t_d
//! per member as Tables 5.4 and 5.5 (src/analysis/ensemble.rs), the JSON, and the figures
//! of Figs. 5.3, 5.5 and 5.6 (src/app/plot_ensemble.rs).

use crate::analysis::ensemble::{self, Norms};
use crate::io::atomic::{check_target, write_atomic};
use anyhow::{bail, Context};
use std::path::PathBuf;

#[derive(clap::Args)]
pub(super) struct Args {
    /// The folder holding one run directory per member (DIR/<name>/snapshots/,
    /// DIR/<name>/params.toml), and DIR/ensemble.toml or DIR/sweep.toml naming the rows.
    dir: PathBuf,
    /// The control's name (default: the member without a perturbation, else the first).
    #[arg(long)]
    control: Option<String>,
    /// Start of the fit window [Myr] (the thesis's: 200).
    #[arg(long, default_value_t = 200.0)]
    from: f64,
    /// End of the fit window [Myr] (default: the last common output).
    #[arg(long)]
    to: Option<f64>,
    /// r200 [kpc] normalising Σ|Δx| (default: the model's; the thesis used 300).
    #[arg(long, requires = "v200")]
    r200: Option<f64>,
    /// V200 [km/s] normalising Σ|Δv| (default: the model's; the thesis used 180).
    #[arg(long, requires = "r200")]
    v200: Option<f64>,
    /// Write the report, with every series, as JSON.
    #[arg(long)]
    json: Option<PathBuf>,
    /// Draw PREFIX-fig5.3.png (displacements), PREFIX-fig5.5.png (ln d) and
    /// PREFIX-fig5.6.png (ln d_x).
    #[arg(long, short)]
    out: Option<PathBuf>,
}

pub(super) fn execute(args: Args) -> anyhow::Result<()> {
    if !args.from.is_finite() {
        bail!("--from {}: must be a finite time in Myr", args.from);
    }
    if let Some(to) = args.to.filter(|&to| !(to.is_finite() && to > args.from)) {
        bail!(
            "--to {to}: must be a finite time after --from {}",
            args.from
        );
    }
    for (name, v) in [("--r200", args.r200), ("--v200", args.v200)] {
        if let Some(v) = v.filter(|v| !(v.is_finite() && *v > 0.0)) {
            bail!("{name} {v}: must be finite and > 0");
        }
    }
    let figures: Vec<PathBuf> = args
        .out
        .iter()
        .flat_map(|prefix| {
            ["5.3", "5.5", "5.6"].map(|n| {
                let mut name = prefix.as_os_str().to_os_string();
                name.push(format!("-fig{n}.png"));
                PathBuf::from(name)
            })
        })
        .collect();
    for target in args.json.iter().chain(&figures) {
        check_target(target)?;
    }
    let (members, missing) = ensemble::members(&args.dir)?;
    let control = ensemble::control_index(&members, args.control.as_deref())?;
    let norms = match (args.r200, args.v200) {
        (Some(r200_kpc), Some(v200_kms)) => Norms {
            r200_kpc,
            v200_kms,
            source: "given",
        },
        _ => Norms::of_model(&members[control].params)?,
    };
    let mut report = ensemble::analyze(
        &args.dir,
        &members,
        control,
        norms,
        (args.from, args.to.unwrap_or(f64::INFINITY)),
    )?;
    report.missing = missing;
    print!("{report}");
    if let Some(path) = &args.json {
        let text = serde_json::to_string_pretty(&report)?;
        write_atomic(path, |w| w.write_all(text.as_bytes()))
            .with_context(|| format!("writing {}", path.display()))?;
        println!("wrote {}", path.display());
    }
    if let [hist, phase, position] = figures.as_slice() {
        crate::app::plot_ensemble::figures(&report, hist, phase, position)?;
        for p in &figures {
            println!("wrote {}", p.display());
        }
    }
    Ok(())
}
