//! What the GPU backend's device does in a steady step, from its counters
//! (`Backend::counters`): an Evrard sphere (n_side 16, AP3M) through warm-up steps, then
//! a few more in which the device must create no buffer and no bind group, wait once per
//! submission (no host round trip inside a pass) and three times a step, move no more
//! particle bytes than the bound below, count the mesh's transfers apart, and time its
//! passes by timestamp queries where the adapter has them.
//!
//! Like tests/gpu_parity.rs this passes with a printed reason where wgpu finds no
//! adapter, unless GALMIX_REQUIRE_GPU is on (set, and not "0").

mod common;
use common::{gpu, params, serial};

use galmix::backend::DeviceCounters;
use galmix::engine::Simulation;
use galmix::particles::Kind;

/// Particle bytes moved per step (up and down) over the state the passes need (f32
/// positions, velocities, u and h in; accelerations, du/dt and density out): the
/// issue's goal, held here (1.16 at this N = 2,176 and at 10,395). The density pass is
/// sent the gas's positions, velocities and u by row and sorts the gas into its grid on
/// the device, which keeps the masses and h from pass to pass; the mesh assignment
/// reads the gas where the density pass left it, the pair pass reads its sources and
/// targets where the assignment left them, sorts its grid on the device and adds the
/// level's mesh field and the gas's hydro acceleration at its targets, so the step's
/// accelerations come back as one; the neighbour counts and viscous parts stay on the
/// device where the run does not record them (no tracked particles here). The fixed
/// part (the passes' settings, a few hundred bytes) is 0.07 of the state at N = 280.
const BYTES_OVER_STATE: f64 = 1.2;

/// Submissions a step: the SPH (density and hydro force together), the mesh
/// assignment and the gravity (the mesh and pair fields in one pass); this sphere needs
/// no mesh refinement.
const SUBMISSIONS_PER_STEP: u64 = 3;

/// Waits a step: the mesh assignment's (its mass read back for the host's FFT), in
/// which the SPH's results land too, and the gravity's. The SPH is sent with no wait of
/// its own (`Backend::begin_density_and_hydro_forces`).
const WAITS_PER_STEP: u64 = 2;

const WARM_UP: usize = 2;
const STEPS: usize = 3;

#[test]
fn a_steady_step_creates_nothing_and_moves_what_it_needs() {
    let _serial = serial();
    let Some(g) = gpu() else { return };
    let p = params(&["initial_conditions.evrard.n_side=16"]);
    let particles = galmix::ic::build(&p).unwrap();
    let mut sim = Simulation::new(p, particles, Box::new(g)).unwrap();
    for _ in 0..WARM_UP {
        let dt = sim.dt_next;
        sim.advance(dt).unwrap();
    }
    let before = sim.backend.counters().expect("a device backend counts");
    for _ in 0..STEPS {
        let dt = sim.dt_next;
        sim.advance(dt).unwrap();
    }
    let after = sim.backend.counters().unwrap();
    let c: DeviceCounters = after.since(&before);
    let gas = sim.particles.count(Kind::Gas) as f64;
    let state = gas * (4.0 * 8.0 + 4.0 * 5.0);
    let ratio = (c.bytes_up + c.bytes_down) as f64 / STEPS as f64 / state;
    eprintln!(
        "N = {gas}, per step over {STEPS} steps: {:.0} B up, {:.0} B down ({ratio:.2} x the \
         state, {state:.0} B), mesh {:.0} B up, {:.0} B down; {:.1} dispatches, {:.1} \
         submissions, {:.1} waits, {} bind groups and {} buffers created; device seconds {:?}",
        c.bytes_up as f64 / STEPS as f64,
        c.bytes_down as f64 / STEPS as f64,
        c.mesh_bytes_up as f64 / STEPS as f64,
        c.mesh_bytes_down as f64 / STEPS as f64,
        c.dispatches as f64 / STEPS as f64,
        c.submissions as f64 / STEPS as f64,
        c.waits as f64 / STEPS as f64,
        c.bind_groups,
        c.buffers,
        c.kernel_seconds
    );
    assert_eq!(c.bind_groups, 0, "bind groups created in steady steps");
    assert_eq!(c.buffers, 0, "device buffers created in steady steps");
    assert!(
        c.submissions > 0 && c.dispatches > 0,
        "the steps ran on the device"
    );
    assert_eq!(
        c.submissions,
        SUBMISSIONS_PER_STEP * STEPS as u64,
        "submissions in {STEPS} steps"
    );
    assert_eq!(
        c.waits,
        WAITS_PER_STEP * STEPS as u64,
        "waits in {STEPS} steps"
    );
    assert!(
        ratio <= BYTES_OVER_STATE,
        "{ratio:.2} x the particle state moved per step, more than {BYTES_OVER_STATE}"
    );
    // the AP3M mesh's transfers (the assigned mass read back for the host's FFT) apart
    assert!(
        c.mesh_bytes_down > 0,
        "the mesh's read-back is counted apart"
    );
    // timestamps where the adapter has them: present and positive, never made up
    if let Some(s) = c.kernel_seconds {
        assert!(
            s.density > 0.0 && s.hydro > 0.0 && s.pair_gravity > 0.0,
            "{s:?}"
        );
    }
}
