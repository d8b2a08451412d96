//! `galmix analyze tracers RUN_DIR`: the detection of src/analysis/tracer_errors.rs over
//! every snapshot of a run, in order; prints the counts per snapshot and contour and the
//! first appearances, writes the flagged tracers as CSV, the report as JSON and thesis
//! Fig. 4.2 (src/app/plot_temperature.rs) on request.

use crate::analysis::tracer_errors::{analyze_run, DetectionOptions};
use crate::app::plot_temperature::temperature_plot;
use anyhow::bail;
use std::path::{Path, PathBuf};

#[derive(clap::Args)]
pub(crate) struct Args {
    run_dir: PathBuf,
    /// The whole report as JSON.
    #[arg(long)]
    json: Option<PathBuf>,
    /// The flagged tracers (default: RUN_DIR/tracer_errors.csv).
    #[arg(long)]
    csv: Option<PathBuf>,
    /// Type I: half-thickness of the gas layer in gas vertical dispersions.
    #[arg(long, default_value_t = DetectionOptions::default().k)]
    k: f64,
    /// Type II: |v - v_gas| / c_s threshold.
    #[arg(long, default_value_t = DetectionOptions::default().f)]
    f: f64,
    /// Type II: consecutive snapshots off the flow.
    #[arg(long, default_value_t = DetectionOptions::default().m)]
    m: usize,
    /// Thesis Fig. 4.2: temperature bands of gas and tracers against time (PNG).
    #[arg(long, short)]
    out: Option<PathBuf>,
}

pub(super) fn execute(args: Args) -> anyhow::Result<()> {
    let options = DetectionOptions {
        k: args.k,
        f: args.f,
        m: args.m,
        ..Default::default()
    };
    if !(options.k > 0.0 && options.f > 0.0 && options.m >= 1) {
        bail!(
            "--k {} --f {} --m {}: give k > 0, f > 0 and m >= 1",
            args.k,
            args.f,
            args.m
        );
    }
    let csv = args
        .csv
        .unwrap_or_else(|| args.run_dir.join("tracer_errors.csv"));
    for out in [Some(&csv), args.json.as_ref(), args.out.as_ref()]
        .into_iter()
        .flatten()
    {
        crate::io::atomic::check_target(out)?;
    }
    let (report, units) = analyze_run(&args.run_dir, options)?;
    if report.tracers_seen == 0 {
        bail!(
            "{}: no tracers in any of its {} snapshots",
            args.run_dir.display(),
            report.snapshots.len()
        );
    }
    println!("{report}");
    write_text(&csv, &report.flags_csv())?;
    println!("wrote {} ({} flags)", csv.display(), report.flags.len());
    if let Some(json) = &args.json {
        write_text(json, &serde_json::to_string_pretty(&report)?)?;
        println!("wrote {}", json.display());
    }
    if let Some(png) = &args.out {
        let source = args.run_dir.display().to_string();
        temperature_plot(&report, &units, &source, png)?;
        println!(
            "wrote {}: temperature bands of gas and tracers, {} snapshots",
            png.display(),
            report.snapshots.len()
        );
    }
    Ok(())
}

fn write_text(path: &Path, text: &str) -> crate::Result<()> {
    crate::io::atomic::write_atomic(path, |w| std::io::Write::write_all(w, text.as_bytes()))
}
