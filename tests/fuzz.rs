//! A bounded mutation fuzz of the readers of files a user hands galmix: parameter files and
//! `--set` overrides, TIPSY initial conditions (with their `.iord` and `.galmix_kind`
//! arrays) and checkpoints. Seeded random truncations, byte flips, insertions, deletions
//! and field edits of small valid files; each must be refused with an error naming the
//! file, or parse into something that then passes (or is refused by) the validation a run
//! applies. No input may panic, and none may allocate more than a bound far above what its
//! bytes could hold (a count read from a file is checked against the file's length first).

mod common;

use galmix::config::{IcGenerator, Params};
use galmix::engine::run::{self, RunOptions, Silent, Start};
use galmix::io::{checkpoint, tipsy};
use galmix::particles::Kind;
use galmix::tracers::contour::Contour;
use glam::DVec3;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};

/// The system allocator, recording the largest request made while an input is read.
struct Watch;
static LARGEST: AtomicUsize = AtomicUsize::new(0);
unsafe impl GlobalAlloc for Watch {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        LARGEST.fetch_max(layout.size(), Ordering::Relaxed);
        System.alloc(layout)
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        System.dealloc(ptr, layout)
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        LARGEST.fetch_max(new_size, Ordering::Relaxed);
        System.realloc(ptr, layout, new_size)
    }
}
#[global_allocator]
static ALLOC: Watch = Watch;

/// The most one input (a few kB) may make a reader ask for at once.
const ALLOCATION_BOUND: usize = 64 << 20;

thread_local! {
    /// Set while a fuzz input is read: its panics are counted, not printed.
    static QUIET: Cell<bool> = const { Cell::new(false) };
}

fn quiet_panics_while_fuzzing() {
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| {
        let default = std::panic::take_hook();
        std::panic::set_hook(Box::new(move |info| {
            if !QUIET.with(Cell::get) {
                default(info)
            }
        }));
    });
}

/// A folder for the inputs, in memory where the system has one: each input is a file
/// written anew, and on a disk the writes take longer than the reading.
fn scratch() -> tempfile::TempDir {
    let shm = Path::new("/dev/shm");
    match shm.is_dir() {
        true => tempfile::tempdir_in(shm).or_else(|_| tempfile::tempdir()),
        false => tempfile::tempdir(),
    }
    .unwrap()
}

/// What happened to the inputs of one reader.
#[derive(Default)]
struct Tally {
    tried: usize,
    refused: usize,
    failures: Vec<String>,
}

impl Tally {
    /// Read one input with `read`: an error must name `file`; a panic or an allocation
    /// above the bound is a failure, recorded with the input's description.
    fn attempt(&mut self, what: &str, file: &Path, read: impl FnOnce() -> galmix::Result<()>) {
        self.tried += 1;
        LARGEST.store(0, Ordering::Relaxed);
        QUIET.with(|q| q.set(true));
        let outcome = catch_unwind(AssertUnwindSafe(read));
        QUIET.with(|q| q.set(false));
        let largest = LARGEST.load(Ordering::Relaxed);
        if largest > ALLOCATION_BOUND {
            self.failures
                .push(format!("{what}: allocated {largest} bytes at once"));
        }
        match outcome {
            Ok(Ok(())) => {}
            Ok(Err(e)) => {
                self.refused += 1;
                let message = e.to_string();
                if !message.contains(&file.display().to_string()) {
                    self.failures
                        .push(format!("{what}: error without the file's name: {message}"));
                }
            }
            Err(payload) => {
                let message = payload
                    .downcast_ref::<String>()
                    .cloned()
                    .or_else(|| payload.downcast_ref::<&str>().map(|s| s.to_string()))
                    .unwrap_or_default();
                self.failures.push(format!("{what}: panicked: {message}"));
            }
        }
    }

    fn report(&self, reader: &str) {
        println!(
            "{reader}: {} inputs, {} refused, {} parsed and valid, {} failures",
            self.tried,
            self.refused,
            self.tried - self.refused,
            self.failures.len()
        );
        assert!(
            self.failures.is_empty(),
            "{reader}: {} of {} inputs failed; the first:\n  {}",
            self.failures.len(),
            self.tried,
            self.failures[..self.failures.len().min(8)].join("\n  ")
        );
    }
}

/// A byte-level mutation of `base`, and its description.
fn mutate_bytes(rng: &mut ChaCha8Rng, base: &[u8]) -> (Vec<u8>, String) {
    let mut b = base.to_vec();
    let at = rng.gen_range(0..=b.len());
    let what = match rng.gen_range(0..6) {
        0 => {
            b.truncate(at);
            format!("truncated to {at} bytes")
        }
        1 => {
            let n = rng.gen_range(1..=4);
            for _ in 0..n {
                let i = rng.gen_range(0..b.len());
                b[i] ^= 1 << rng.gen_range(0..8);
            }
            format!("{n} bits flipped, the first near byte {at}")
        }
        2 => {
            let n = rng.gen_range(1..=16);
            let bytes: Vec<u8> = (0..n).map(|_| rng.gen()).collect();
            b.splice(at..at, bytes);
            format!("{n} random bytes inserted at {at}")
        }
        3 => {
            let end = (at + rng.gen_range(1..=16)).min(b.len());
            b.drain(at..end);
            format!("bytes {at}..{end} deleted")
        }
        4 => {
            let end = (at + rng.gen_range(1..=64)).min(b.len());
            let copy = b[at..end].to_vec();
            b.splice(at..at, copy);
            format!("bytes {at}..{end} repeated")
        }
        _ => {
            let i = rng.gen_range(0..b.len());
            b[i] = rng.gen();
            format!("byte {i} replaced")
        }
    };
    (b, what)
}

/// A value a field edit writes: extremes, non-finite numbers, and ordinary ones.
fn special_f64(rng: &mut ChaCha8Rng) -> f64 {
    const VALUES: [f64; 12] = [
        f64::NAN,
        f64::INFINITY,
        f64::NEG_INFINITY,
        0.0,
        -0.0,
        -1.0,
        1e308,
        -1e308,
        1e-300,
        4e9,
        f64::MIN_POSITIVE,
        1.0,
    ];
    VALUES[rng.gen_range(0..VALUES.len())]
}

fn special_int(rng: &mut ChaCha8Rng) -> i64 {
    const VALUES: [i64; 9] = [
        0,
        -1,
        1,
        2,
        255,
        i32::MAX as i64,
        4_000_000_000,
        i64::MAX,
        i64::MIN,
    ];
    VALUES[rng.gen_range(0..VALUES.len())]
}

// ---------------------------------------------------------------- parameters

/// A TOML value of a random type, or a numeric extreme.
fn random_value(rng: &mut ChaCha8Rng) -> String {
    match rng.gen_range(0..8) {
        0 => format!("{}", special_int(rng)),
        1 => match special_f64(rng) {
            x if x.is_nan() => "nan".into(),
            x if x == f64::INFINITY => "inf".into(),
            x if x == f64::NEG_INFINITY => "-inf".into(),
            x => format!("{x:e}"),
        },
        2 => "\"../../x\"".into(),
        3 => "true".into(),
        4 => "[1, 2, 3]".into(),
        5 => "{ a = 1 }".into(),
        6 => "\"\"".into(),
        _ => "1979-05-27".into(),
    }
}

/// Every `section.key` (and `section.sub.key`) of the parameter schema.
fn schema_keys() -> Vec<String> {
    fn walk(prefix: &str, t: &toml::Table, out: &mut Vec<String>) {
        for (k, v) in t {
            let key = if prefix.is_empty() {
                k.clone()
            } else {
                format!("{prefix}.{k}")
            };
            match v.as_table() {
                Some(sub) => walk(&key, sub, out),
                None => out.push(key),
            }
        }
    }
    let schema = toml::Value::try_from(Params::default()).unwrap();
    let mut keys = Vec::new();
    walk("", schema.as_table().unwrap(), &mut keys);
    keys
}

/// A field edit of a parameter file's text: a key deleted, given a wrong or extreme value,
/// repeated, or an unknown key added.
fn edit_params(rng: &mut ChaCha8Rng, text: &str, keys: &[String]) -> (String, String) {
    let mut lines: Vec<String> = text.lines().map(str::to_string).collect();
    let assignments: Vec<usize> = (0..lines.len())
        .filter(|&i| lines[i].contains('=') && !lines[i].trim_start().starts_with('#'))
        .collect();
    let i = assignments[rng.gen_range(0..assignments.len())];
    let key = lines[i].split('=').next().unwrap().trim().to_string();
    let what = match rng.gen_range(0..4) {
        0 => {
            lines.remove(i);
            format!("line {i} (`{key}`) deleted")
        }
        1 => {
            let v = random_value(rng);
            lines[i] = format!("{key} = {v}");
            format!("`{key}` set to {v}")
        }
        2 => {
            lines.insert(i, lines[i].clone());
            format!("`{key}` repeated")
        }
        _ => {
            let section = &keys[rng.gen_range(0..keys.len())];
            let (table, _) = section.rsplit_once('.').unwrap_or(("run", ""));
            lines.push(format!("[{table}]\nno_such_key = 1"));
            format!("unknown key added to [{table}]")
        }
    };
    (lines.join("\n"), what)
}

/// A `--set` override: a schema key with a random value, or a malformed one.
fn random_override(rng: &mut ChaCha8Rng, keys: &[String]) -> String {
    let key = &keys[rng.gen_range(0..keys.len())];
    match rng.gen_range(0..8) {
        0 => key.clone(),
        1 => format!("{key}.deeper=1"),
        2 => format!("no_such.{key}=1"),
        3 => format!("={}", random_value(rng)),
        4 => format!("{}=1", key.split('.').next().unwrap()),
        _ => format!("{key}={}", random_value(rng)),
    }
}

/// What a run applies to parameters before work: the ranges (again, after a round trip
/// through the text a checkpoint stores), the units and the memory estimate.
fn validate_params(params: &Params, source: &str) -> galmix::Result<()> {
    let again = Params::from_toml_str(&params.to_toml_string(), source, &[])?;
    assert_eq!(&again, params, "parameters change on a round trip");
    let _ = params.units.resolve();
    galmix::engine::budget::check(params, Some(1 << 34))
        .map_err(|e| galmix::Error::Invalid(format!("{source}: {e}")))
}

#[test]
fn parameter_reader_refuses_mutated_files_and_overrides() {
    quiet_panics_while_fuzzing();
    let dir = scratch();
    let mut bases: Vec<String> = std::fs::read_dir("params")
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "toml"))
        .map(|p| std::fs::read_to_string(p).unwrap())
        .collect();
    bases.sort();
    let keys = schema_keys();
    let mut rng = ChaCha8Rng::seed_from_u64(14);
    let mut tally = Tally::default();
    let path = dir.path().join("fuzzed.toml");
    let source = path.display().to_string();
    for n in 0..5000 {
        let base = &bases[n % bases.len()];
        let (text, what) = if rng.gen_bool(0.4) {
            // raw bytes: a flipped bit may leave the file not UTF-8
            mutate_bytes(&mut rng, base.as_bytes())
        } else {
            let (text, what) = edit_params(&mut rng, base, &keys);
            (text.into_bytes(), what)
        };
        let overrides: Vec<String> = (0..rng.gen_range(0..3))
            .map(|_| random_override(&mut rng, &keys))
            .collect();
        std::fs::write(&path, &text).unwrap();
        let what = format!(
            "input {n} (base {}): {what}; --set {overrides:?}",
            n % bases.len()
        );
        tally.attempt(&what, &path, || {
            let params = Params::from_file(&path, &overrides)?;
            validate_params(&params, &source)
        });
    }
    tally.report("parameters");
}

// ---------------------------------------------------------------- TIPSY

/// A tiny Evrard sphere with a few dark and star particles and a tracer, written as TIPSY
/// (with `.iord` and `.galmix_kind`) into `dir`: the file's bytes and the arrays' texts.
fn tiny_tipsy(dir: &Path) -> (Vec<u8>, String, String) {
    let params = common::params(&["initial_conditions.evrard.n_side=6"]);
    let mut p = galmix::ic::build(&params).unwrap();
    let next = p.len() as u64;
    p.push(
        next,
        Kind::Dark,
        0.1,
        DVec3::new(0.3, 0.1, 0.0),
        DVec3::X,
        0.0,
    );
    p.push(
        next + 1,
        Kind::Star,
        0.1,
        DVec3::new(0.0, 0.3, 0.1),
        DVec3::Y,
        0.0,
    );
    p.push(
        next + 2,
        Kind::Tracer,
        1e-4,
        DVec3::new(0.1, 0.0, 0.3),
        DVec3::Z,
        0.05,
    );
    let info = galmix::io::snapshot::SnapshotInfo {
        time: 0.25,
        units: params.units.resolve(),
        gamma: params.sph.gamma,
        softening: 0.01,
    };
    let path = dir.join("base.tipsy");
    tipsy::write(&path, &p, &info).unwrap();
    let read = |suffix| std::fs::read_to_string(tipsy::aux_path(&path, suffix)).unwrap();
    (
        std::fs::read(&path).unwrap(),
        read("iord"),
        read("galmix_kind"),
    )
}

/// A field edit of a TIPSY file (big-endian): a header count, or a particle's mass or
/// coordinate set to an extreme or non-finite value.
fn edit_tipsy(rng: &mut ChaCha8Rng, base: &[u8]) -> (Vec<u8>, String) {
    let mut b = base.to_vec();
    if rng.gen_bool(0.5) {
        // nbodies, nsph, ndark, nstar; with nbodies kept consistent half the time
        let field = [8usize, 16, 20, 24][rng.gen_range(0..4)];
        let v = special_int(rng) as i32;
        b[field..field + 4].copy_from_slice(&v.to_be_bytes());
        if field != 8 && rng.gen_bool(0.5) {
            let c = |o: usize| i32::from_be_bytes(b[o..o + 4].try_into().unwrap());
            let total = c(16).wrapping_add(c(20)).wrapping_add(c(24));
            b[8..12].copy_from_slice(&total.to_be_bytes());
        }
        (b, format!("header field at byte {field} set to {v}"))
    } else {
        // a gas particle's mass, a coordinate or its temperature (fields 0, 1..3, 8)
        let particle = rng.gen_range(0..(b.len() - 32) / 48);
        let field = [0usize, 1, 2, 3, 4, 8, 9][rng.gen_range(0..7)];
        let v = special_f64(rng) as f32;
        let at = 32 + 48 * particle + 4 * field;
        b[at..at + 4].copy_from_slice(&v.to_be_bytes());
        (
            b,
            format!("gas particle {particle} field {field} set to {v}"),
        )
    }
}

/// A mutation of an auxiliary array's text: a wrong count, a value that is not a number,
/// a repeated ID, or lines removed.
fn edit_aux(rng: &mut ChaCha8Rng, text: &str) -> (String, String) {
    let mut lines: Vec<String> = text.lines().map(str::to_string).collect();
    let i = rng.gen_range(0..lines.len());
    let what = match rng.gen_range(0..4) {
        0 => {
            lines[i] = format!("{}", special_int(rng));
            format!("line {i} set to {}", lines[i])
        }
        1 => {
            lines[i] = "x".into();
            format!("line {i} not a number")
        }
        2 => {
            lines[i] = lines[(i + 1) % lines.len()].clone();
            format!("line {i} repeats the next")
        }
        _ => {
            lines.truncate(i);
            format!("cut to {i} lines")
        }
    };
    (lines.join("\n") + "\n", what)
}

#[test]
fn tipsy_reader_refuses_mutated_files() {
    quiet_panics_while_fuzzing();
    let dir = scratch();
    let (base, iord, kinds) = tiny_tipsy(dir.path());
    let path = dir.path().join("fuzzed.tipsy");
    let mut params = common::params(&[]);
    params.initial_conditions.generator = IcGenerator::File;
    params.initial_conditions.file = path.display().to_string();
    let mut rng = ChaCha8Rng::seed_from_u64(15);
    let mut tally = Tally::default();
    for n in 0..5000 {
        let (bytes, mut what) = match rng.gen_range(0..3) {
            0 => mutate_bytes(&mut rng, &base),
            _ => edit_tipsy(&mut rng, &base),
        };
        let (mut iord, mut kinds) = (Some(iord.clone()), Some(kinds.clone()));
        match rng.gen_range(0..6) {
            0 => {
                let (t, w) = edit_aux(&mut rng, iord.as_deref().unwrap());
                what += &format!("; .iord {w}");
                iord = Some(t);
            }
            1 => {
                let (t, w) = edit_aux(&mut rng, kinds.as_deref().unwrap());
                what += &format!("; .galmix_kind {w}");
                kinds = Some(t);
            }
            2 => {
                what += "; no auxiliary arrays";
                (iord, kinds) = (None, None);
            }
            _ => {}
        }
        std::fs::write(&path, &bytes).unwrap();
        for (suffix, text) in [("iord", &iord), ("galmix_kind", &kinds)] {
            let aux = tipsy::aux_path(&path, suffix);
            match text {
                Some(t) => std::fs::write(aux, t).unwrap(),
                None => std::fs::remove_file(aux).unwrap_or(()),
            }
        }
        tally.attempt(&format!("input {n}: {what}"), &path, || {
            galmix::io::snapshot::read_time(&path)?;
            galmix::ic::build(&params).map(|_| ())
        });
    }
    tally.report("TIPSY");
}

// ---------------------------------------------------------------- checkpoints

/// The checkpoint at the end of a tiny run, and the same state with a contour (so that
/// the contour records are read too).
fn tiny_checkpoints(dir: &Path) -> Vec<Vec<u8>> {
    let params = common::params(&[
        "initial_conditions.evrard.n_side=6",
        "run.max_steps=2",
        "output.snapshot_interval=0",
    ]);
    let out = dir.join("run");
    let options = RunOptions {
        out_dir: Some(out.clone()),
        force: false,
    };
    let backend = Box::new(galmix::backend::cpu::CpuBackend::new());
    run::run(
        Start::Fresh(Box::new(params)),
        backend,
        &options,
        &mut Silent,
    )
    .unwrap();
    let mut files: Vec<PathBuf> = std::fs::read_dir(out.join("checkpoints"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    files.sort();
    let last = files.last().unwrap();
    let mut ck = checkpoint::read(last).unwrap();
    ck.contours.push(Contour {
        id: 0,
        members: ck.particles.id[..6].to_vec(),
        insert_spacing: 0.1,
        remove_spacing: 0.01,
        inserted: 2,
        removed: 1,
        length_removed: 0.003,
    });
    let with_contour = dir.join("contour.bin");
    checkpoint::write(&with_contour, &ck).unwrap();
    vec![
        std::fs::read(last).unwrap(),
        std::fs::read(with_contour).unwrap(),
    ]
}

/// FNV-1a, the checkpoint's checksum, so that a mutation can keep the checksum right and
/// reach the checks behind it.
fn fnv1a(bytes: &[u8]) -> u64 {
    bytes.iter().fold(0xcbf29ce484222325, |h, &b| {
        (h ^ b as u64).wrapping_mul(0x100000001b3)
    })
}

/// A field edit of a checkpoint: a length or count (the parameters' length, the particle
/// count, the contour count) or a random aligned word set to an extreme value.
fn edit_checkpoint(rng: &mut ChaCha8Rng, base: &[u8]) -> (Vec<u8>, String) {
    let mut b = base.to_vec();
    let text_len = u64::from_le_bytes(b[12..20].try_into().unwrap()) as usize;
    // after magic, version, length, text: time, step, dt, snapshot index, particle count
    let count_at = 20 + text_len + 32;
    let word = |rng: &mut ChaCha8Rng| 8 * rng.gen_range(0..(b.len() / 8));
    let at = match rng.gen_range(0..4) {
        0 => 12,
        1 => count_at,
        2 => 20 + text_len,
        _ => word(rng),
    };
    let at = at.min(b.len() - 8);
    let v = if rng.gen_bool(0.5) {
        special_int(rng) as u64
    } else {
        special_f64(rng).to_bits()
    };
    b[at..at + 8].copy_from_slice(&v.to_le_bytes());
    (b, format!("word at byte {at} set to {v:#x}"))
}

#[test]
fn checkpoint_reader_refuses_mutated_files() {
    quiet_panics_while_fuzzing();
    let dir = scratch();
    let bases = tiny_checkpoints(dir.path());
    let path = dir.path().join("fuzzed.bin");
    let mut rng = ChaCha8Rng::seed_from_u64(16);
    let mut tally = Tally::default();
    for n in 0..5000 {
        let base = &bases[n % 2];
        let (mut bytes, mut what) = match rng.gen_range(0..2) {
            0 => mutate_bytes(&mut rng, base),
            _ => edit_checkpoint(&mut rng, base),
        };
        if bytes.len() >= 8 && rng.gen_bool(0.5) {
            // the checksum made right again, to reach the checks behind it
            let body = bytes.len() - 8;
            let sum = fnv1a(&bytes[..body]);
            bytes[body..].copy_from_slice(&sum.to_le_bytes());
            what += ", checksum fixed";
        }
        std::fs::write(&path, &bytes).unwrap();
        tally.attempt(
            &format!("input {n} (base {}): {what}", n % 2),
            &path,
            || {
                let ck = checkpoint::read(&path)?;
                // what a restart applies to the stored parameters
                validate_params(&ck.params, &format!("{} (parameters)", path.display()))
            },
        );
    }
    tally.report("checkpoints");
}
