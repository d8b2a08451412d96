//! `galmix plot contour` (src/app/plot_contour.rs) and `galmix plot energy`
//! (src/app/plot_energy.rs): the contour's length as drawn is its closed polyline's, the
//! members are joined in the order the membership gives (another order draws another
//! picture), gas is drawn red and tracers blue, and bad inputs are clear errors; the
//! energy figure reports the largest |E - E0| / |E0| of the rows it drew; `galmix plot
//! sweep`'s Q-λ figure (src/app/plot_sweep.rs) puts each row at its Q and λ and names the
//! rows it leaves out.

use galmix::app::plot_contour::{contour_plot, ContourPlotOptions};
use galmix::io::contour_membership::{self, Membership};
use galmix::io::tipsy;
use galmix::particles::{Kind, Particles};
use galmix::units::{System, Units};
use glam::DVec3;
use std::path::Path;
use std::process::Command;

fn astro() -> Units {
    Units::new(System::Astro, 1.0, 1.0, 0.6)
}

/// 400 gas particles on a ring of radius 6 kpc, and 2 tracers; IDs 0..402.
fn scene() -> Particles {
    let mut p = Particles::default();
    for k in 0..400 {
        let phi = k as f64 * std::f64::consts::TAU / 400.0;
        let x = DVec3::new(6.0 * phi.cos(), 6.0 * phi.sin(), 0.05 * (2.0 * phi).sin());
        p.push(k, Kind::Gas, 1.0e6, x, DVec3::ZERO, 1.0);
    }
    for (k, x) in [
        (400, DVec3::new(3.0, 0.0, 0.0)),
        (401, DVec3::new(0.0, -3.0, 0.0)),
    ] {
        p.push(k, Kind::Tracer, 0.0, x, DVec3::ZERO, 1.0);
    }
    p
}

/// The RGB pixels of a PNG file.
fn pixels(path: &Path) -> Vec<[u8; 3]> {
    let bytes = std::fs::read(path).unwrap();
    let mut reader = png::Decoder::new(std::io::Cursor::new(&bytes))
        .read_info()
        .unwrap();
    let mut buf = vec![0; reader.output_buffer_size()];
    let info = reader.next_frame(&mut buf).unwrap();
    buf[..info.buffer_size()]
        .chunks(3)
        .map(|c| [c[0], c[1], c[2]])
        .collect()
}

fn count(px: &[[u8; 3]], f: impl Fn([u8; 3]) -> bool) -> usize {
    px.iter().filter(|&&c| f(c)).count()
}

#[test]
fn a_square_contour_is_drawn_in_its_order_with_its_length() {
    let dir = tempfile::tempdir().unwrap();
    let p = scene();
    // four ring members at 0, 90, 180 and 270 degrees: a square of side 6 sqrt 2
    let square = Membership {
        id: 0,
        members: vec![0, 100, 200, 300],
    };
    let crossed = Membership {
        id: 0,
        members: vec![0, 200, 100, 300],
    };
    let opts = ContourPlotOptions {
        half_width_kpc: Some(8.0),
        source: String::new(),
    };
    let (a, b) = (dir.path().join("a.png"), dir.path().join("b.png"));
    let s = contour_plot(&p, &[square], 0.0, &astro(), &opts, &a).unwrap();
    let s_crossed = contour_plot(&p, &[crossed], 0.0, &astro(), &opts, &b).unwrap();
    let side = 6.0 * 2f64.sqrt();
    assert_eq!((s.gas_particles, s.tracers), (400, 2));
    assert!(
        (s.contours[0].2 - 4.0 * side).abs() < 1e-9,
        "{:?}",
        s.contours
    );
    // the crossed order has two diagonals of 12 kpc in place of two sides
    assert!((s_crossed.contours[0].2 - (2.0 * side + 24.0)).abs() < 1e-9);
    let (pa, pb) = (pixels(&a), pixels(&b));
    assert_eq!(pa.len() as u32, s.image_size.0 * s.image_size.1);
    assert_ne!(pa, pb, "the members' order must change the picture");
    let red = |c: [u8; 3]| c[0] > 180 && c[1] < 80 && c[2] < 80;
    let blue = |c: [u8; 3]| c[2] > 180 && c[0] < 80 && c[1] < 120;
    let dark = |c: [u8; 3]| c.iter().all(|&v| v < 60);
    assert!(count(&pa, red) > 400, "gas dots: {}", count(&pa, red));
    assert!(
        count(&pa, blue) > 2 * 30,
        "tracer stars: {}",
        count(&pa, blue)
    );
    assert!(count(&pa, dark) > 0);
}

#[test]
fn a_member_missing_from_the_snapshot_or_no_membership_is_a_clear_error() {
    let dir = tempfile::tempdir().unwrap();
    let p = scene();
    let bad = Membership {
        id: 3,
        members: vec![0, 100, 999],
    };
    let opts = ContourPlotOptions {
        half_width_kpc: None,
        source: String::new(),
    };
    let err = contour_plot(&p, &[bad], 0.0, &astro(), &opts, &dir.path().join("x.png"))
        .unwrap_err()
        .to_string();
    assert!(err.contains("contour 3") && err.contains("999"), "{err}");

    // through the command line: a snapshot with no membership beside it
    std::fs::create_dir(dir.path().join("snapshots")).unwrap();
    std::fs::write(
        dir.path().join("params.toml"),
        "[units]\nsystem = \"astro\"\n",
    )
    .unwrap();
    let snap = dir.path().join("snapshots/snap_0000.tipsy");
    let info = tipsy::SnapshotInfo {
        time: 0.0,
        units: astro(),
        gamma: 5.0 / 3.0,
        softening: 0.01,
    };
    tipsy::write(&snap, &p, &info).unwrap();
    let run = |snap: &Path| {
        Command::new(env!("CARGO_BIN_EXE_galmix"))
            .args(["plot", "contour"])
            .arg(snap)
            .output()
            .unwrap()
    };
    let out = run(&snap);
    assert!(!out.status.success());
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stderr.contains("no contours beside this snapshot"),
        "{stderr}"
    );
    // with the membership the run driver writes, the command draws it beside the snapshot
    let ring = Membership {
        id: 0,
        members: (0..400).step_by(25).collect(),
    };
    contour_membership::write(&snap, &[ring]).unwrap();
    let out = run(&snap);
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{stdout}{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(stdout.contains("contour 0: 16 members"), "{stdout}");
    assert!(dir
        .path()
        .join("snapshots/snap_0000.tipsy.contour.png")
        .exists());
}

#[test]
fn the_energy_figure_reports_the_rows_it_drew() {
    let dir = tempfile::tempdir().unwrap();
    let mut csv = String::from(galmix::engine::run_dir::ENERGY_HEADER);
    csv.push('\n');
    // total -1 drifting to -1.03 at the last row: max |dE/E0| = 0.03
    for k in 0..11 {
        let t = 0.1 * k as f64;
        let total = -1.0 - 0.003 * k as f64;
        let (kin, th) = (0.2 + 0.01 * k as f64, 0.3);
        let w = total - kin - th;
        csv.push_str(&format!("{k},{t},0.1,{kin},{th},{w},{total},100\n"));
    }
    std::fs::write(dir.path().join("energy.csv"), csv).unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_galmix"))
        .args(["plot", "energy"])
        .arg(dir.path())
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{stdout}{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(stdout.contains("11 rows"), "{stdout}");
    assert!(stdout.contains("max |dE/E0| = 3.000e-2"), "{stdout}");
    assert!(!pixels(&dir.path().join("energy.png")).is_empty());
}

/// A finished disk row of a sweep with the model's Q and the given λ (or why there is none).
fn row(name: &str, q: Option<f64>, lambda: Result<f64, &str>) -> galmix::batch::RowSummary {
    use galmix::batch::Exponent;
    galmix::batch::RowSummary {
        name: name.into(),
        status: galmix::batch::Status::Done,
        time: Some(330.0),
        time_unit: "Myr",
        steps: Some(330),
        wall_seconds: Some(1.0),
        max_energy_error: Some(1e-4),
        toomre_q: q.map(|q| (q * 1.1, q)),
        orbital_period: None,
        jeans_unresolved: None,
        lyapunov: lambda
            .map(|l| Exponent {
                lambda: l,
                sigma_lambda: 1e-4,
                doubling_time: 2f64.ln() / l,
                sigma_doubling_time: 1.0,
                cap_note: None,
            })
            .map_err(String::from),
        first_type_i: Err("none".into()),
        first_type_ii: Err("none".into()),
        note: String::new(),
    }
}

#[test]
fn the_q_lambda_figure_puts_each_row_at_its_q_and_lambda() {
    use galmix::app::plot_sweep::{q_lambda_figure, q_lambda_points, SweepAxis};
    let mut not_run = row("m147", None, Err("not run"));
    not_run.status = galmix::batch::Status::NotStarted;
    let rows = [
        row("m63", Some(0.72), Ok(0.018)),
        row("evrard", None, Err("no contour")),
        row("m165", Some(3.2), Ok(0.006)),
        row("m118", Some(0.89), Err("no exponential growth")),
        not_run,
    ];
    let (points, left_out) = q_lambda_points(&rows, SweepAxis::Lambda);
    let drawn: Vec<(&str, f64, f64)> = points
        .iter()
        .map(|p| (p.name.as_str(), p.q, p.value))
        .collect();
    assert_eq!(drawn, [("m63", 0.72, 0.018), ("m165", 3.2, 0.006)]);
    assert!((points[0].two_sigma - 2e-4).abs() < 1e-15);
    let why = left_out.join("; ");
    for part in [
        "evrard (no toomre.csv",
        "m118 (no λ: no exponential growth)",
        "m147 (not started)",
    ] {
        assert!(why.contains(part), "{why}");
    }
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("q.png");
    q_lambda_figure(&points, SweepAxis::Lambda, "test", &out).unwrap();
    // the markers' blue (the error bars a darker one): the low-Q, fast-mixing row left and high, the other right and low
    let px = pixels(&out);
    let w = 960;
    let blue: Vec<(usize, usize)> = (0..px.len())
        .filter(|&i| px[i] == [30, 90, 220])
        .map(|i| (i % w, i / w))
        .collect();
    let (left, right): (Vec<_>, Vec<_>) = blue.iter().partition(|p| p.0 < w / 2);
    let mean_y = |v: &[&(usize, usize)]| v.iter().map(|p| p.1 as f64).sum::<f64>() / v.len() as f64;
    assert!(
        left.len() > 50 && right.len() > 50,
        "{} {}",
        left.len(),
        right.len()
    );
    assert!(
        mean_y(&left) + 100.0 < mean_y(&right),
        "{} {}",
        mean_y(&left),
        mean_y(&right)
    );
}

/// With `--orbits` a row's point is its t_d over its orbital period at 2.5 h, and a row
/// without a period is left out by name.
#[test]
fn the_orbits_figure_puts_each_row_at_its_t_d_in_orbital_periods() {
    use galmix::app::plot_sweep::{q_lambda_figure, q_lambda_points, SweepAxis};
    let mut m63 = row("m63", Some(0.72), Ok(0.018));
    m63.orbital_period = Some(115.8);
    let mut m165 = row("m165", Some(3.2), Ok(0.006));
    m165.orbital_period = Some(360.2);
    let rows = [m63, m165, row("m118", Some(0.89), Ok(0.012))];
    let (points, left_out) = q_lambda_points(&rows, SweepAxis::Orbits);
    assert_eq!(points.len(), 2);
    for (p, (lambda, period)) in points.iter().zip([(0.018, 115.8), (0.006, 360.2)]) {
        let t_d: f64 = 2f64.ln() / lambda;
        assert!((p.value - t_d / period).abs() < 1e-12, "{}", p.value);
        assert!((p.two_sigma - 2.0 / period).abs() < 1e-12);
    }
    assert_eq!(left_out, ["m118 (no orbital period)"]);
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("q.png");
    q_lambda_figure(&points, SweepAxis::Orbits, "test", &out).unwrap();
    assert!(std::fs::metadata(&out).unwrap().len() > 1000);
}
