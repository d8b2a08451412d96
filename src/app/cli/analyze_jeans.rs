//! `galmix analyze jeans RUN_DIR`: the Jeans condition of src/sph/jeans.rs over every
//! snapshot of a run, in order: per snapshot the gas below the Jeans mass of its kernel
//! (the count the run's log gives, for runs made before it did), printed and as CSV.

use crate::io::snapshot;
use crate::sph::jeans;
use anyhow::bail;
use std::path::PathBuf;

#[derive(clap::Args)]
pub(crate) struct Args {
    run_dir: PathBuf,
    /// The table as CSV (default: RUN_DIR/jeans.csv).
    #[arg(long)]
    csv: Option<PathBuf>,
}

pub(super) fn execute(args: Args) -> anyhow::Result<()> {
    let params_path = args.run_dir.join("params.toml");
    if !params_path.exists() {
        bail!(
            "{}: missing (the run's parameters: units, gamma, N_ngb)",
            params_path.display()
        );
    }
    let csv = args.csv.unwrap_or_else(|| args.run_dir.join("jeans.csv"));
    crate::io::atomic::check_target(&csv)?;
    let params = super::load_params(Some(&params_path), &[])?;
    let units = params.units.resolve();
    let (gamma, n_ngb) = (params.sph.gamma, params.sph.n_neighbours);
    let snapshots = snapshot::run_snapshots(&args.run_dir)?;
    let mut rows = Vec::new();
    for path in &snapshots {
        let s = snapshot::read(path, &units, gamma)?;
        let Some(c) = jeans::of_run(&s.particles, &params) else {
            bail!(
                "{}: gravity.solver = \"none\": without self-gravity the Jeans condition does not apply",
                params_path.display()
            );
        };
        let name = path.file_name().unwrap_or_default().to_string_lossy();
        rows.push((name.into_owned(), s.time * units.time_myr, c));
    }
    println!(
        "# gas below the Jeans mass of its kernel, M_J < 2 N_ngb m (Bate & Burkert 1997), N_ngb = {n_ngb}"
    );
    println!("# snapshot  t [Myr]  gas  unresolved  of the gas mass  min M_J/(2 N_ngb m)");
    let mut text =
        String::from("snapshot,time_myr,gas,unresolved,unresolved_mass_fraction,min_ratio\n");
    for (name, t, c) in &rows {
        println!(
            "{name} {t:.3} {} {} {:.2}% {:.3}",
            c.gas,
            c.unresolved,
            100.0 * c.unresolved_mass_fraction,
            c.min_ratio
        );
        text += &format!(
            "{name},{t},{},{},{},{}\n",
            c.gas, c.unresolved, c.unresolved_mass_fraction, c.min_ratio
        );
    }
    crate::io::atomic::write_atomic(&csv, |w| std::io::Write::write_all(w, text.as_bytes()))?;
    println!("wrote {} ({} snapshots)", csv.display(), snapshots.len());
    Ok(())
}
