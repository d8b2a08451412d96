//! The detection run through a run's snapshots in order: the per-tracer measures of
//! each snapshot (src/analysis/tracer_errors.rs) turned into flags, the Type II streaks
//! carried from one snapshot to the next, the counts per contour, the first appearances,
//! and the report's text.

use super::*;
use std::fmt;

/// Minimum, mean and maximum temperature [K] of the particles of `kind` in `p`.
pub fn temperature_range(p: &Particles, units: &Units, gamma: f64, kind: Kind) -> TemperatureRange {
    let t: Vec<f64> = p
        .indices_of(kind)
        .into_iter()
        .map(|i| units.temperature_k(p.u[i], gamma))
        .collect();
    if t.is_empty() {
        return None;
    }
    let mean = t.iter().sum::<f64>() / t.len() as f64;
    let (lo, hi) = t
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), &v| {
            (l.min(v), h.max(v))
        });
    Some([lo, mean, hi])
}

/// Feeds a run's snapshots, in order, to the detection.
pub struct TracerErrorDetector {
    options: DetectionOptions,
    domain: Domain,
    units: Units,
    gamma: f64,
    disk: bool,
    /// Consecutive snapshots each tracer has been off the flow, up to the last one fed.
    streak: HashMap<u64, usize>,
    flagged: HashMap<u64, [bool; 2]>,
    seen: std::collections::HashSet<u64>,
    /// |Δz|/σ_z, heat and |Δv|/c_s of the tracers; |Δv|/c_s and |Δz|/σ_z of the gas.
    measures: [Vec<f64>; 5],
    report: Vec<SnapshotCounts>,
    first: Vec<FirstAppearance>,
    flags: Vec<Flag>,
}

impl TracerErrorDetector {
    /// A detection with `options` in a run of `domain`, `units` and `gamma`; `disk`: the
    /// run is a disk galaxy (the layer test applies).
    pub fn new(
        options: DetectionOptions,
        domain: Domain,
        units: Units,
        gamma: f64,
        disk: bool,
    ) -> Self {
        TracerErrorDetector {
            options,
            domain,
            units,
            gamma,
            disk,
            streak: HashMap::new(),
            flagged: HashMap::new(),
            seen: Default::default(),
            measures: Default::default(),
            report: Vec::new(),
            first: Vec::new(),
            flags: Vec::new(),
        }
    }

    /// The flags of one tracer's measures `m` at this snapshot, its streak updated.
    fn flags_of(&mut self, m: &TracerMeasure) -> Vec<(ErrorKind, f64, f64)> {
        let o = self.options;
        let mut out = Vec::new();
        if let Some(l) = m.layer.filter(|&l| l > o.k) {
            out.push((ErrorKind::Layer, l, o.k));
        }
        match m.heat {
            None => out.push((ErrorKind::Alone, 0.0, 1.0)),
            Some(r) if r > o.heat_ratio => out.push((ErrorKind::Hot, r, o.heat_ratio)),
            _ => {}
        }
        let streak = self.streak.entry(m.id).or_insert(0);
        match m.offset {
            Some(d) if d > o.f => {
                *streak += 1;
                if *streak >= o.m {
                    out.push((ErrorKind::OffFlow, d, o.f));
                }
            }
            _ => *streak = 0,
        }
        out
    }

    /// Add the next snapshot of the run: `name`, its `time` (internal units), particles
    /// and contour membership.
    pub fn add(&mut self, name: &str, time: f64, p: &Particles, contours: &[Membership]) {
        let snapshot = self.report.len();
        let time_myr = time * self.units.time_myr;
        let layer = if self.disk {
            GasLayer::new(p, self.options.gas_per_annulus)
        } else {
            None
        };
        let measures = measure(p, &self.domain, self.gamma, layer.as_ref());
        self.measures[3].extend(gas_offsets(p, &self.domain, self.gamma));
        if let Some(l) = &layer {
            self.measures[4].extend(gas_layer_distances(p, l));
        }
        let mut contour_of: HashMap<u64, u32> = HashMap::new();
        for c in contours {
            for &id in &c.members {
                contour_of.entry(id).or_insert(c.id);
            }
        }
        let mut groups: Vec<GroupCounts> = contours
            .iter()
            .map(|c| c.id)
            .map(Some)
            .chain([None])
            .map(|contour| GroupCounts {
                contour,
                tracers: 0,
                type_i: 0,
                type_ii: 0,
            })
            .collect();
        for m in &measures {
            let contour = contour_of.get(&m.id).copied();
            let g = groups.iter_mut().find(|g| g.contour == contour).unwrap();
            g.tracers += 1;
            self.seen.insert(m.id);
            for (slot, v) in [m.layer, m.heat, m.offset].into_iter().enumerate() {
                self.measures[slot].extend(v);
            }
            let found = self.flags_of(m);
            let mut types = [false; 2];
            for &(kind, measure, threshold) in &found {
                types[kind.error_type() as usize - 1] = true;
                self.flags.push(Flag {
                    id: m.id,
                    snapshot,
                    time_myr,
                    contour,
                    kind,
                    measure,
                    threshold,
                });
            }
            g.type_i += types[0] as usize;
            g.type_ii += types[1] as usize;
            let ever = self.flagged.entry(m.id).or_default();
            ever[0] |= types[0];
            ever[1] |= types[1];
        }
        groups.retain(|g| g.contour.is_some() || g.tracers > 0);
        self.note_first(&groups, snapshot, time_myr);
        self.report.push(SnapshotCounts {
            snapshot,
            name: name.to_string(),
            time,
            time_myr,
            tracers: measures.len(),
            groups,
            gas_temperature: temperature_range(p, &self.units, self.gamma, Kind::Gas),
            tracer_temperature: temperature_range(p, &self.units, self.gamma, Kind::Tracer),
        });
    }

    /// Record each group's types seen for the first time at this snapshot.
    fn note_first(&mut self, groups: &[GroupCounts], snapshot: usize, time_myr: f64) {
        for g in groups {
            for (error_type, count) in [(1u8, g.type_i), (2, g.type_ii)] {
                let known = self
                    .first
                    .iter()
                    .any(|f| f.contour == g.contour && f.error_type == error_type);
                if count > 0 && !known {
                    self.first.push(FirstAppearance {
                        contour: g.contour,
                        error_type,
                        snapshot,
                        time_myr,
                        count,
                    });
                }
            }
        }
    }

    /// The report of every snapshot fed.
    pub fn finish(self) -> TracerErrorReport {
        let count = |t: usize| self.flagged.values().filter(|f| f[t]).count();
        let [layer, heat, offset, gas_offset, gas_layer] = self.measures;
        TracerErrorReport {
            options: self.options,
            disk: self.disk,
            flagged_type_i: count(0),
            flagged_type_ii: count(1),
            tracers_seen: self.seen.len(),
            snapshots: self.report,
            first: self.first,
            flags: self.flags,
            layer_tail: Tail::of(layer),
            heat_tail: Tail::of(heat),
            offset_tail: Tail::of(offset),
            gas_offset_tail: Tail::of(gas_offset),
            gas_layer_tail: Tail::of(gas_layer),
        }
    }
}

fn group_name(contour: Option<u32>) -> String {
    contour.map_or("no contour".into(), |c| format!("contour {c}"))
}

impl TracerErrorReport {
    /// The flags as CSV: id, snapshot, time_myr, type, measure, threshold, contour.
    pub fn flags_csv(&self) -> String {
        let mut s = String::from("id,snapshot,time_myr,type,measure,threshold,contour\n");
        for f in &self.flags {
            let contour = f.contour.map_or(String::new(), |c| c.to_string());
            s += &format!(
                "{},{},{},{},{},{},{}\n",
                f.id,
                f.snapshot,
                f.time_myr,
                f.kind.name(),
                f.measure,
                f.threshold,
                contour
            );
        }
        s
    }

    /// Distinct tracers flagged at least once (either type) over all seen.
    pub fn fraction_flagged(&self) -> f64 {
        let ids: std::collections::HashSet<u64> = self.flags.iter().map(|f| f.id).collect();
        ids.len() as f64 / self.tracers_seen.max(1) as f64
    }
}

impl fmt::Display for TracerErrorReport {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let o = &self.options;
        writeln!(
            f,
            "# tracer errors: Type I |dz|/sigma_z > {} (disk: {}), u_t/max u_gas(2h) > {}, no gas \
             within 2h; Type II |dv|/c_s > {} for {} snapshots",
            o.k, self.disk, o.heat_ratio, o.f, o.m
        )?;
        writeln!(
            f,
            "# snapshot  time  time_myr  tracers  group: tracers type_I type_II"
        )?;
        for s in &self.snapshots {
            let groups: Vec<String> = s
                .groups
                .iter()
                .map(|g| {
                    let name = group_name(g.contour);
                    format!("{name}: {} {} {}", g.tracers, g.type_i, g.type_ii)
                })
                .collect();
            writeln!(
                f,
                "{} {:.4} {:.3} {} {}",
                s.name,
                s.time,
                s.time_myr,
                s.tracers,
                groups.join("; ")
            )?;
        }
        for a in &self.first {
            writeln!(
                f,
                "first Type {} in {}: snapshot {} (t = {:.3} Myr), {} tracers",
                if a.error_type == 1 { "I" } else { "II" },
                group_name(a.contour),
                a.snapshot,
                a.time_myr,
                a.count
            )?;
        }
        if self.first.is_empty() {
            writeln!(f, "no tracer flagged")?;
        }
        for (name, t) in [
            ("|dz|/sigma_z", &self.layer_tail),
            ("|dz|/sigma_z of the gas itself", &self.gas_layer_tail),
            ("u_t/max u_gas", &self.heat_tail),
            ("|dv|/c_s", &self.offset_tail),
            ("|dv|/c_s of the gas itself", &self.gas_offset_tail),
        ] {
            if t.samples > 0 {
                writeln!(
                    f,
                    "{name}: median {:.3}, 99% {:.3}, 99.9% {:.3}, max {:.3} ({} samples)",
                    t.median, t.p99, t.p999, t.max, t.samples
                )?;
            }
        }
        write!(
            f,
            "flagged: {} of {} tracers ({:.3}%): {} Type I, {} Type II",
            self.flags
                .iter()
                .map(|f| f.id)
                .collect::<std::collections::HashSet<_>>()
                .len(),
            self.tracers_seen,
            100.0 * self.fraction_flagged(),
            self.flagged_type_i,
            self.flagged_type_ii
        )
    }
}
