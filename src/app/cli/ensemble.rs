//! `galmix ensemble PARAMS --perturb id=3128,fraction=0.75,directions=all --out DIR`: the
//! control and its perturbed variants (thesis §5.2, Table 5.3) run as the rows of one sweep
//! (src/batch/), resumable member by member, then measured against the control as
//! `galmix analyze ensemble DIR` does (Tables 5.4 and 5.5). The rows are
//! `ic::perturb::ensemble_rows`, the same that `galmix perturb` writes. With `--backend gpu
//! --batched` the members run at once on one device, their passes batched
//! (src/backend/gpu/service.rs), each member's results bit-identical to its solo run.

use super::analyze_ensemble::{measure, MeasureArgs};
use super::perturb::{absolute, parse_directions};
use crate::backend::gpu::service::Service;
use crate::backend::gpu::AdapterChoice;
use crate::backend::BackendKind;
use crate::batch::{Backends, Row, Sweep};
use crate::ic::perturb::{self, EnsembleSpec, IdAmong};
use anyhow::{bail, Context};
use std::path::PathBuf;

#[derive(clap::Args)]
pub(super) struct EnsembleArgs {
    /// The base parameter file (e.g. params/model63.toml).
    params: PathBuf,
    /// The perturbation: id=N[,among=all|gas][,fraction=0.75][,directions=all|+x,-z,...]
    /// [,kick=V] (the thesis's: id=3128,among=gas,fraction=0.75,directions=all).
    #[arg(long, allow_hyphen_values = true)]
    perturb: String,
    /// Override a parameter of every member (repeatable).
    #[arg(long = "set", value_name = "SECTION.KEY=VALUE")]
    overrides: Vec<String>,
    /// Members run at once, sharing the threads (--threads, default all cores); default
    /// 1, or every member with --batched.
    #[arg(long)]
    jobs: Option<usize>,
    /// cpu, gpu or auto, as for `galmix run` (without --batched, each member opens the
    /// device for itself).
    #[arg(long, value_enum, default_value = "cpu")]
    backend: BackendKind,
    /// With --backend gpu: the members running at once share one device, each pass run
    /// once over all of them (one dispatch over all their particles, each member with its
    /// own grid and mesh); each member's results are bit-identical to its solo run.
    #[arg(long)]
    batched: bool,
    /// The closing measurement's fit window and normalisation, as `analyze ensemble`'s.
    #[command(flatten)]
    measure: MeasureArgs,
    /// The ensemble's directory: DIR/sweep.toml, DIR/<member>/ per member, DIR/summary.csv.
    #[arg(long)]
    out: PathBuf,
}

/// `--perturb`'s `key=value` list; a word without `=` continues the value before it, so
/// that `directions=+x,-z` reads as one list.
fn parse_spec(text: &str, thesis_names: bool) -> anyhow::Result<EnsembleSpec> {
    let mut pairs: Vec<(String, String)> = Vec::new();
    for word in text.split(',').map(str::trim) {
        match (word.split_once('='), pairs.last_mut()) {
            (Some((k, v)), _) => pairs.push((k.trim().to_string(), v.trim().to_string())),
            (None, Some((_, v))) => *v = format!("{v},{word}"),
            (None, None) => bail!("--perturb {text}: `{word}` is not key=value"),
        }
    }
    let mut spec = EnsembleSpec {
        id: u64::MAX,
        id_among: IdAmong::All,
        fraction: 0.75,
        kick: 0.0,
        directions: parse_directions("all")?,
        thesis_names,
    };
    let number = |k: &str, v: &str| -> anyhow::Result<f64> {
        v.parse::<f64>()
            .ok()
            .filter(|x| x.is_finite())
            .with_context(|| format!("--perturb {k}={v}: not a finite number"))
    };
    for (k, v) in &pairs {
        match k.as_str() {
            "id" => {
                spec.id = v
                    .parse()
                    .with_context(|| format!("--perturb id={v}: not a particle ID"))?
            }
            "among" => {
                spec.id_among = match v.as_str() {
                    "all" => IdAmong::All,
                    "gas" => IdAmong::Gas,
                    _ => bail!("--perturb among={v}: give all or gas"),
                }
            }
            "fraction" => spec.fraction = number(k, v)?,
            "kick" => spec.kick = number(k, v)?,
            "directions" => spec.directions = parse_directions(v)?,
            _ => {
                bail!("--perturb {text}: unknown key `{k}` (id, among, fraction, directions, kick)")
            }
        }
    }
    if spec.id == u64::MAX {
        bail!("--perturb {text}: id=N is required (the particle moved)");
    }
    if spec.fraction < 0.0 {
        bail!("--perturb fraction={}: must be >= 0", spec.fraction);
    }
    Ok(spec)
}

pub(super) fn execute(args: EnsembleArgs) -> anyhow::Result<()> {
    let stem = args.params.file_stem().unwrap_or_default();
    let spec = parse_spec(&args.perturb, stem == "model63")?;
    let rows = perturb::ensemble_rows(&spec);
    let sweep = Sweep {
        base: absolute(&args.params)?,
        description: format!(
            "the control and {} variants of {}: --perturb {} (thesis §5.2, Table 5.3)",
            rows.len() - 1,
            stem.to_string_lossy(),
            args.perturb
        ),
        defaults: args.overrides.clone(),
        rows: rows
            .into_iter()
            .map(|r| Row {
                name: r.name,
                description: r.description,
                set: r.set,
                base: None,
            })
            .collect(),
    };
    sweep.validate(&format!("the ensemble of {}", args.params.display()))?;
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("creating {}", args.out.display()))?;
    let dir = std::fs::canonicalize(&args.out)?;
    run_members(&sweep, &dir, &args)?;
    match measure(&dir, None, &args.measure) {
        Ok(report) => print!("{report}"),
        Err(e) => println!("no ensemble measurement: {e}"),
    }
    Ok(())
}

/// Run (or resume) the members, batched on one device or each on its own backend.
fn run_members(sweep: &Sweep, dir: &std::path::Path, args: &EnsembleArgs) -> anyhow::Result<()> {
    if !args.batched {
        let backends = Backends::Open(args.backend);
        return super::sweep::run_and_report(sweep, dir, args.jobs.unwrap_or(1), backends, None);
    }
    if args.backend != BackendKind::Gpu {
        bail!("--batched shares one GPU among the members: give it with --backend gpu");
    }
    let service = Service::open(AdapterChoice::Any)
        .map_err(|why| anyhow::anyhow!("--backend gpu --batched: {why}"))?;
    let jobs = args.jobs.unwrap_or(sweep.rows.len());
    println!(
        "batched: {jobs} of {} members at once on {}",
        sweep.rows.len(),
        service.adapter()
    );
    super::sweep::run_and_report(sweep, dir, jobs, Backends::Batched(&service), None)?;
    let (batches, requests) = service.counts();
    println!(
        "batched: {requests} member passes in {batches} device passes ({:.2} members per pass)",
        requests as f64 / batches.max(1) as f64
    );
    Ok(())
}
