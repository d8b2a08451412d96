//! `galmix plot density` (src/app/plot.rs) on an exponential gas disk of known mass and scale
//! length, with dark, star and tracer particles beside it that must not be drawn: the PNG
//! decodes to the size reported, Σ × pixel area over each panel is the gas mass inside
//! it to round-off, and the face-on Σ follows Σ0 e^(-R/h) between 1 and 3 scale lengths
//! within 10%, by cloud-in-cell (h = 0) and by kernel footprints (h > 0).

use galmix::app::plot::{density_map, DensityMapOptions, DensityMapSummary};
use galmix::io::tipsy;
use galmix::particles::{Kind, Particles};
use galmix::units::{System, Units};
use glam::DVec3;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::f64::consts::PI;
use std::path::Path;

const N_GAS: usize = 20_000;
const DISK_MASS_MSUN: f64 = 1.0e10;
const SCALE_LENGTH_KPC: f64 = 3.0;
const SCALE_HEIGHT_KPC: f64 = 0.3;

/// Natural units that are not kpc and M_sun, so the conversions are exercised.
fn units() -> Units {
    Units::new(System::Natural, 2.0, 1.0e9, 0.6)
}

/// The gas disk: Σ ∝ e^(-R/h), ρ ∝ sech²(z/z0); plus a dark halo, a star clump and a
/// tracer clump, none of which may reach the map.
fn disk(units: &Units) -> Particles {
    let mut rng = ChaCha8Rng::seed_from_u64(2024);
    let mut p = Particles::default();
    let to_internal = |x: DVec3| x / units.length_kpc;
    let m_gas = DISK_MASS_MSUN / N_GAS as f64 / units.mass_msun;
    for k in 0..N_GAS {
        // R/h of an exponential disk is Gamma(2)-distributed: the sum of two exponentials
        let r = -SCALE_LENGTH_KPC * ((1.0 - rng.gen::<f64>()).ln() + (1.0 - rng.gen::<f64>()).ln());
        let phi = 2.0 * PI * rng.gen::<f64>();
        let z = SCALE_HEIGHT_KPC * (2.0 * rng.gen::<f64>() - 1.0).atanh();
        let x = DVec3::new(r * phi.cos(), r * phi.sin(), z);
        p.push(k as u64, Kind::Gas, m_gas, to_internal(x), DVec3::ZERO, 1.0);
    }
    let mut id = N_GAS as u64;
    let mut add = |p: &mut Particles, kind, n: usize, centre: DVec3, size: f64, m: f64| {
        for _ in 0..n {
            let d = DVec3::new(rng.gen(), rng.gen(), rng.gen()) - 0.5;
            p.push(
                id,
                kind,
                m,
                to_internal(centre + size * d),
                DVec3::ZERO,
                1.0,
            );
            id += 1;
        }
    };
    add(&mut p, Kind::Dark, 2000, DVec3::ZERO, 60.0, 1.0);
    add(&mut p, Kind::Star, 500, DVec3::new(6.0, 0.0, 0.0), 0.5, 1.0);
    add(
        &mut p,
        Kind::Tracer,
        1000,
        DVec3::new(-6.0, 3.0, 0.0),
        0.5,
        1.0,
    );
    p
}

/// Gas mass (M_sun) with both plane coordinates within [-l, l) of the map centre.
fn gas_mass_inside(
    p: &Particles,
    units: &Units,
    s: &DensityMapSummary,
    plane: fn(DVec3) -> (f64, f64),
) -> f64 {
    let l = s.half_width_kpc;
    p.indices_of(Kind::Gas)
        .into_iter()
        .filter(|&i| {
            let (a, b) = plane(p.pos[i] * units.length_kpc - s.centre_kpc);
            (-l..l).contains(&a) && (-l..l).contains(&b)
        })
        .map(|i| p.mass[i] * units.mass_msun)
        .sum()
}

fn map_mass(grid: &[f64], s: &DensityMapSummary) -> f64 {
    grid.iter().sum::<f64>() * s.pixel_kpc().powi(2)
}

/// Largest |mean Σ / mean Σ0 e^(-R/h) - 1| over annuli of h/2 from h to 3h, pixels by
/// their centres.
fn worst_profile_error(s: &DensityMapSummary, label: &str) -> f64 {
    let sigma0 = DISK_MASS_MSUN / (2.0 * PI * SCALE_LENGTH_KPC.powi(2));
    let n = s.pixels;
    let mut worst = 0.0f64;
    for bin in 0..4 {
        let (lo, hi) = (1.0 + 0.5 * bin as f64, 1.5 + 0.5 * bin as f64);
        let (mut map, mut exact, mut count) = (0.0, 0.0, 0);
        for j in 0..n {
            for i in 0..n {
                let r = (s.pixel_offset_kpc(i).powi(2) + s.pixel_offset_kpc(j).powi(2)).sqrt()
                    / SCALE_LENGTH_KPC;
                if (lo..hi).contains(&r) {
                    map += s.face_on[j * n + i];
                    exact += sigma0 * (-r).exp();
                    count += 1;
                }
            }
        }
        let ratio = map / exact;
        println!(
            "{label}: R/h in [{lo:.1}, {hi:.1}): {count} pixels, mean Sigma {:.4e}, \
             exponential {:.4e} M_sun/kpc^2, ratio {ratio:.4}",
            map / count as f64,
            exact / count as f64
        );
        worst = worst.max((ratio - 1.0).abs());
    }
    worst
}

/// The PNG signature, its size as reported, and more than a few colours in it.
fn check_png(path: &Path, s: &DensityMapSummary) {
    let bytes = std::fs::read(path).expect("the PNG is written");
    assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n", "PNG signature");
    let mut reader = png::Decoder::new(std::io::Cursor::new(&bytes))
        .read_info()
        .expect("the PNG decodes");
    let mut rgb = vec![0; reader.output_buffer_size()];
    let info = reader.next_frame(&mut rgb).expect("one frame");
    assert_eq!((info.width, info.height), s.image_size);
    assert!(info.width > info.height, "two panels side by side");
    let colours: std::collections::HashSet<&[u8]> = rgb.chunks(3).collect();
    println!(
        "{}: {} bytes, {}x{}, {} colours",
        path.display(),
        bytes.len(),
        info.width,
        info.height,
        colours.len()
    );
    assert!(colours.len() > 200, "only {} colours", colours.len());
    let tmp = path.with_file_name(format!(
        "{}.tmp",
        path.file_name().unwrap().to_string_lossy()
    ));
    assert!(!tmp.exists(), "the temporary file is renamed away");
}

fn check_maps(p: &Particles, units: &Units, s: &DensityMapSummary, label: &str) {
    let gas: Vec<usize> = p.indices_of(Kind::Gas);
    let m: f64 = gas.iter().map(|&i| p.mass[i]).sum();
    let com = gas.iter().map(|&i| p.pos[i] * p.mass[i]).sum::<DVec3>() / m * units.length_kpc;
    assert!((s.centre_kpc - com).length() < 1e-9, "{:?}", s.centre_kpc);
    assert_eq!(s.gas_particles, N_GAS);
    for (name, grid, plane) in [
        (
            "face-on",
            &s.face_on,
            (|r: DVec3| (r.x, r.y)) as fn(DVec3) -> (f64, f64),
        ),
        ("edge-on", &s.edge_on, |r: DVec3| (r.x, r.z)),
    ] {
        let (on_map, inside) = (map_mass(grid, s), gas_mass_inside(p, units, s, plane));
        println!(
            "{label} {name}: Sigma x pixel area summed {on_map:.10e} M_sun, gas inside \
             {inside:.10e} M_sun, relative difference {:.2e}",
            (on_map / inside - 1.0).abs()
        );
        assert!((on_map / inside - 1.0).abs() < 1e-12);
    }
    let worst = worst_profile_error(s, label);
    assert!(worst < 0.10, "{label}: profile off by {worst:.3}");
}

#[test]
fn disk_by_cloud_in_cell() {
    let units = units();
    let p = disk(&units);
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("disk.png");
    let s = density_map(&p, 50.0, &units, &DensityMapOptions::default(), &out).unwrap();
    println!(
        "auto half-width {} kpc, {} px/side, Sigma {:.3e} .. {:.3e}, floor {:.3e} M_sun/kpc^2",
        s.half_width_kpc, s.pixels, s.sigma_min, s.sigma_max, s.sigma_floor
    );
    // 95% of an exponential disk's mass lies within 4.74 h = 14.2 kpc: rounded up, 20
    assert_eq!(s.half_width_kpc, 20.0);
    assert_eq!(s.pixels, 256);
    assert!((s.sigma_floor / s.sigma_max - 10f64.powf(-3.5)).abs() < 1e-15);
    check_maps(&p, &units, &s, "CIC");
    check_png(&out, &s);
}

#[test]
fn disk_by_kernel_footprints() {
    let units = units();
    let mut p = disk(&units);
    // h of 0.4 kpc, above the 0.156 kpc pixel: every gas particle spreads over its kernel
    for i in p.indices_of(Kind::Gas) {
        p.h[i] = 0.4 / units.length_kpc;
    }
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("disk_kernel.png");
    let opts = DensityMapOptions {
        half_width_kpc: Some(20.0),
        ..Default::default()
    };
    let s = density_map(&p, 50.0, &units, &opts, &out).unwrap();
    check_maps(&p, &units, &s, "kernel");
    check_png(&out, &s);
    // smoothing fills the pixels that cloud-in-cell leaves empty between particles
    let cic = density_map(&disk(&units), 50.0, &units, &opts, &out).unwrap();
    let empty = |g: &[f64]| g.iter().filter(|&&x| x == 0.0).count();
    println!(
        "empty face-on pixels: kernel {}, CIC {}",
        empty(&s.face_on),
        empty(&cic.face_on)
    );
    assert!(empty(&s.face_on) < empty(&cic.face_on) / 2);
}

#[test]
fn no_gas_or_a_bad_extent_is_a_clear_error() {
    let units = units();
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("none.png");
    let mut stars = disk(&units);
    let kinds = stars.kind.clone();
    stars.retain(|i| kinds[i] != Kind::Gas);
    let e = density_map(&stars, 0.0, &units, &DensityMapOptions::default(), &out).unwrap_err();
    println!("{e}");
    assert!(e.to_string().contains("no gas particles"), "{e}");
    let p = disk(&units);
    for extent in [0.0, -5.0, f64::NAN] {
        let opts = DensityMapOptions {
            half_width_kpc: Some(extent),
            ..Default::default()
        };
        let e = density_map(&p, 0.0, &units, &opts, &out).unwrap_err();
        println!("{e}");
        assert!(e.to_string().contains("extent"), "{e}");
    }
    assert!(!out.exists());
}

#[test]
fn time_from_the_tipsy_header_in_either_byte_order() {
    let units = units();
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("snap.tipsy");
    let info = tipsy::SnapshotInfo {
        time: 0.123_456_789,
        units,
        gamma: 5.0 / 3.0,
        softening: 0.01,
    };
    tipsy::write(&path, &disk(&units), &info).unwrap();
    assert_eq!(tipsy::read_time(&path).unwrap(), 0.123_456_789);
    // a little-endian header with no particles
    let mut le = 2.5f64.to_le_bytes().to_vec();
    for v in [0i32, 3, 0, 0, 0, 0] {
        le.extend(v.to_le_bytes());
    }
    let path = dir.path().join("le.tipsy");
    std::fs::write(&path, le).unwrap();
    assert_eq!(tipsy::read_time(&path).unwrap(), 2.5);
    std::fs::write(&path, [0u8; 32]).unwrap();
    assert!(tipsy::read_time(&path).is_err());
}

#[test]
fn command_line_writes_the_png_beside_the_snapshot() {
    // a run directory in astro units: internal time 0.05 kpc/(km/s) = 48.9 Myr
    let astro = Units::new(System::Astro, 1.0, 1.0, 0.6);
    let dir = tempfile::tempdir().unwrap();
    std::fs::create_dir(dir.path().join("snapshots")).unwrap();
    std::fs::write(
        dir.path().join("params.toml"),
        "[units]\nsystem = \"astro\"\n",
    )
    .unwrap();
    let snap = dir.path().join("snapshots/snap_0001.tipsy");
    let info = tipsy::SnapshotInfo {
        time: 0.05,
        units: astro,
        gamma: 5.0 / 3.0,
        softening: 0.01,
    };
    tipsy::write(&snap, &disk(&astro), &info).unwrap();
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_galmix"))
        .args(["plot", "density", "--extent", "15"])
        .arg(&snap)
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    println!("{stdout}{}", String::from_utf8_lossy(&out.stderr));
    assert!(out.status.success());
    assert!(stdout.contains("t = 48.9 Myr"), "{stdout}");
    assert!(stdout.contains("half-width 15 kpc"), "{stdout}");
    let png = dir.path().join("snapshots/snap_0001.tipsy.png");
    assert!(stdout.contains(&png.display().to_string()), "{stdout}");
    let bytes = std::fs::read(&png).unwrap();
    assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n");
}
