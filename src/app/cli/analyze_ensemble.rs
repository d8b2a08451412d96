//! `galmix analyze ensemble DIR`: the members of an ensemble (one run directory each)
//! against their control: d(t) of thesis eq. 5.5 and its position-only part, λ and t_d
//! per member as Tables 5.4 and 5.5 (src/analysis/ensemble.rs), the JSON, and the figures
//! of Figs. 5.3, 5.5 and 5.6 (src/app/plot_ensemble.rs).

use crate::analysis::ensemble::{self, Norms};
use crate::io::atomic::{check_target, write_atomic};
use anyhow::{bail, Context};
use std::path::{Path, PathBuf};

#[derive(clap::Args)]
pub(super) struct Args {
    /// The folder holding one run directory per member (DIR/<name>/snapshots/,
    /// DIR/<name>/params.toml), and DIR/ensemble.toml or DIR/sweep.toml naming the rows.
    dir: PathBuf,
    /// The control's name (default: the member without a perturbation, else the first).
    #[arg(long)]
    control: Option<String>,
    #[command(flatten)]
    measure: MeasureArgs,
    /// Write the report, with every series, as JSON.
    #[arg(long)]
    json: Option<PathBuf>,
    /// Draw PREFIX-fig5.3.png (displacements), PREFIX-fig5.5.png (ln d) and
    /// PREFIX-fig5.6.png (ln d_x).
    #[arg(long, short)]
    out: Option<PathBuf>,
}

/// The fit window and the normalisation of d, shared with `galmix ensemble`.
#[derive(clap::Args)]
pub(super) struct MeasureArgs {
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
}

/// The members of the ensemble in `dir` against their control (`control`, else the
/// unperturbed member, else the first), as Tables 5.4 and 5.5 report them.
pub(super) fn measure(
    dir: &Path,
    control: Option<&str>,
    m: &MeasureArgs,
) -> anyhow::Result<ensemble::EnsembleReport> {
    if !m.from.is_finite() {
        bail!("--from {}: must be a finite time in Myr", m.from);
    }
    if let Some(to) = m.to.filter(|&to| !(to.is_finite() && to > m.from)) {
        bail!("--to {to}: must be a finite time after --from {}", m.from);
    }
    for (name, v) in [("--r200", m.r200), ("--v200", m.v200)] {
        if let Some(v) = v.filter(|v| !(v.is_finite() && *v > 0.0)) {
            bail!("{name} {v}: must be finite and > 0");
        }
    }
    let (members, missing) = ensemble::members(dir)?;
    let control = ensemble::control_index(&members, control)?;
    let norms = match (m.r200, m.v200) {
        (Some(r200_kpc), Some(v200_kms)) => Norms {
            r200_kpc,
            v200_kms,
            source: "given",
        },
        _ => Norms::of_model(&members[control].params)?,
    };
    let window = (m.from, m.to.unwrap_or(f64::INFINITY));
    let mut report = ensemble::analyze(dir, &members, control, norms, window)?;
    report.missing = missing;
    Ok(report)
}

pub(super) fn execute(args: Args) -> anyhow::Result<()> {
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
    let report = measure(&args.dir, args.control.as_deref(), &args.measure)?;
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
