//! `galmix analyze ...`: a run's measurements of the thesis. `lyapunov`: a contour's
//! Lyapunov exponent and doubling time with the shear taken out
//! (src/analysis/lyapunov.rs, src/analysis/shear.rs), its JSON and its figure
//! (src/app/plot_length.rs). `tracers`: the tracers that stop following the gas
//! (src/analysis/tracer_errors.rs), in its own module `analyze_tracers`. `ensemble`: runs
//! that differ by one particle moved, against their control (`analyze_ensemble`).
//! `jeans`: the gas below the Jeans mass of its kernel per snapshot (`analyze_jeans`).

use super::{analyze_ensemble, analyze_jeans, analyze_tracers};
use crate::analysis::lyapunov::{LyapunovReport, ShearRemoval};
use crate::batch::FitWindow;
use crate::io::atomic::check_target;
use anyhow::{bail, Context};
use clap::Subcommand;
use std::path::PathBuf;

#[derive(Subcommand)]
pub(super) enum AnalyzeCommand {
    /// A contour's λ and t_d = ln 2 / λ (thesis eqs. 3.3, 3.4; Tables 3.10, 5.2) from
    /// the least-squares slope of ln ΔL against t, ΔL the length of contour.csv with the
    /// shear's growth taken out; fitted on L and, where removal or filament cutting took
    /// length out, on L plus the length taken out (the thesis's contour has no removal).
    Lyapunov(LyapunovArgs),
    /// Tracers that stop following the gas: Type I (ejected from the layer, over-heated,
    /// alone) and Type II (off the gas flow m snapshots running), per snapshot and contour.
    Tracers(analyze_tracers::Args),
    /// Runs that differ by one particle moved against their control (thesis §5.2): the
    /// phase-space distance d(t) of eq. 5.5 over the gas matched by ID, its position-only
    /// part, λ and t_d ± 2σ per member (Tables 5.4, 5.5), Figs. 5.3, 5.5, 5.6.
    Ensemble(analyze_ensemble::Args),
    /// The gas below the Jeans mass of its kernel, M_J < 2 N_ngb m (Bate & Burkert 1997),
    /// per snapshot: where the run's collapse is not resolved.
    Jeans(analyze_jeans::Args),
}

/// How λ is fitted: the shear removal and the window (`analyze lyapunov`, and a sweep's
/// summary in `sweep status` and `plot sweep`).
#[derive(clap::Args)]
pub(super) struct FitArgs {
    /// Start of the fit window [Myr] (the thesis's: 200).
    #[arg(long, default_value_t = 200.0)]
    from: f64,
    /// End of the fit window [Myr] (default: the last row).
    #[arg(long)]
    to: Option<f64>,
    /// kinematic: ΔL = L − L_shear, the length rotation alone gives the initial contour;
    /// linear: ΔL = L − a − b t of L = a + b t + A exp(λt) fitted over the window;
    /// none: ΔL = L.
    #[arg(long, value_enum, default_value = "kinematic")]
    shear: ShearRemoval,
    /// Fit past the step where `contours.max_tracers` first stopped surgery's insertion
    /// (log.txt says where); by default the window ends there, since the contour's gaps
    /// are no longer filled after it.
    #[arg(long)]
    past_cap: bool,
}

impl FitArgs {
    /// The window, refused unless its ends are finite and from < to.
    pub(super) fn window(&self) -> anyhow::Result<FitWindow> {
        for (name, v) in [("--from", Some(self.from)), ("--to", self.to)] {
            if let Some(v) = v.filter(|v| !v.is_finite()) {
                bail!("{name} {v}: must be a finite time in Myr");
            }
        }
        if let Some(to) = self.to.filter(|&to| to <= self.from) {
            bail!(
                "--from {} --to {to}: the window must have from < to",
                self.from
            );
        }
        Ok(FitWindow {
            shear: self.shear,
            from: self.from,
            to: self.to,
            past_cap: self.past_cap,
        })
    }
}

#[derive(clap::Args)]
pub(super) struct LyapunovArgs {
    /// The run directory (its contour.csv, params.toml and snapshots/).
    run: PathBuf,
    /// The contour's id (contour.csv's `contour` column).
    #[arg(long, default_value_t = 0)]
    contour: u32,
    #[command(flatten)]
    fit: FitArgs,
    /// Write the report, with the series, as JSON.
    #[arg(long)]
    json: Option<PathBuf>,
    /// Draw ln ΔL against t with the fit (thesis Fig. 5.2) as a PNG.
    #[arg(long, short)]
    out: Option<PathBuf>,
}

pub(super) fn execute(which: AnalyzeCommand) -> anyhow::Result<()> {
    match which {
        AnalyzeCommand::Lyapunov(args) => lyapunov(args),
        AnalyzeCommand::Tracers(args) => analyze_tracers::execute(args),
        AnalyzeCommand::Ensemble(args) => analyze_ensemble::execute(args),
        AnalyzeCommand::Jeans(args) => analyze_jeans::execute(args),
    }
}

fn lyapunov(args: LyapunovArgs) -> anyhow::Result<()> {
    let fit = args.fit.window()?;
    let csv = args.run.join("contour.csv");
    if !csv.exists() {
        bail!(
            "{}: no contour.csv (not a run directory, or a run without contours)",
            args.run.display()
        );
    }
    let params_file = args.run.join("params.toml");
    if !params_file.exists() {
        bail!(
            "{}: no params.toml (not a run directory)",
            args.run.display()
        );
    }
    for target in args.json.iter().chain(&args.out) {
        check_target(target)?;
    }
    let params = super::load_params(Some(&params_file), &[])?;
    let units = params.units.resolve();
    let report = LyapunovReport::new(&args.run, &units, params.sph.gamma, args.contour, fit)?;
    print!("{report}");
    if let Some(path) = &args.json {
        let text = serde_json::to_string_pretty(&report)?;
        crate::io::atomic::write_atomic(path, |w| std::io::Write::write_all(w, text.as_bytes()))
            .with_context(|| format!("writing {}", path.display()))?;
        println!("wrote {}", path.display());
    }
    if let Some(path) = &args.out {
        crate::app::plot_length::lyapunov_figure(&report, path)?;
        println!("wrote {}", path.display());
    }
    Ok(())
}
