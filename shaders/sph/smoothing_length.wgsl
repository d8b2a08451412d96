// HYDRA's smoothing-length rule at a point over the gas on the grid: the WGSL copy of
// Search::smoothing_length and SmoothingLengthRule (src/sph/smoothing_length.rs),
// shared by gas particles (density.wgsl) and tracers
// (tracers/sampling.wgsl). Prepended: kernel.wgsl, neighbours.wgsl. MAX_KEPT, the most
// squared distances kept while choosing h (n_neighbours + 1 of them), is injected.

// the slot of a point that is not on the grid (a tracer)
const NO_SELF: u32 = 0xffffffffu;

// Neighbours of s (itself excluded) closer than radius, and rho_s for smoothing length
// h (thesis eq. 1.6), which is the density when the rule keeps h and radius = 2h; with
// keep > 0, the squared distances of the `keep` nearest of them in `kept`, ascending
// (the first min(count, keep)), so that one walk both counts and selects, as the CPU's
// one gather does.
struct Gathered {
    count: u32,
    rho: f32,
}

var<private> kept: array<f32, MAX_KEPT>;

fn gather(s: u32, x: vec3<f32>, radius: f32, h: f32, keep: u32) -> Gathered {
    let r2max = radius * radius;
    var g = Gathered(0u, 0.0);
    if s != NO_SELF {
        g.rho = sorted[s].mass * kernel_w(0.0, h);
    }
    var len = 0u;
    var nb = walk_within(x, radius);
    while walk_next(&nb) {
        let k = nb.k;
        let dx = separation(x, sorted[k].pos);
        let r2 = dot(dx, dx);
        if k == s || r2 >= r2max {
            continue;
        }
        g.count++;
        g.rho += sorted[k].mass * kernel_w(sqrt(r2), h);
        if keep == 0u || (len == keep && r2 >= kept[keep - 1u]) {
            continue;
        }
        // insertion into the sorted list of the keep smallest
        var at = min(len, keep - 1u);
        while at > 0u && kept[at - 1u] > r2 {
            kept[at] = kept[at - 1u];
            at--;
        }
        kept[at] = r2;
        len = min(len + 1u, keep);
    }
    return g;
}

// h from the N-th and (N+1)-th nearest neighbours of a gather that kept N + 1
// (SmoothingLengthRule::from_r2); `count` is how many lie within its radius.
fn h_from_nearest(count: u32) -> f32 {
    let n = sph.n_neighbours;
    let len = min(count, n + 1u);
    var h: f32;
    if count > n {
        h = 0.5 * (sqrt(kept[n - 1u]) + sqrt(kept[n])) / SUPPORT;
    } else if len > 0u {
        // everything in the set fits inside the kernel
        h = 1.01 * sqrt(kept[len - 1u]) / SUPPORT;
    } else {
        h = 0.0;
    }
    return max(h, sph.h_min);
}

// radius of the first gather for previous h0 > 0 (SmoothingLengthRule::first_radius):
// 2 h0 when the rule may keep h0, a little beyond when h is set afresh
const FRESH_MARGIN: f32 = 1.1;

fn first_radius(h0: f32) -> f32 {
    return select(FRESH_MARGIN * SUPPORT * h0, SUPPORT * h0, sph.tolerance > 0u);
}

// radius of the first gather of a point without h: two cells of the grid
fn start_radius() -> f32 {
    return 2.0 * min(min(grid.cell.x, grid.cell.y), grid.cell.z);
}

struct Smoothed {
    h: f32,
    // neighbours within 2h (the point itself excluded)
    count: u32,
    // sum_j m_j W(r_j, h), with the point's own m W(0, h) when it is on the grid
    rho: f32,
}

// h at x for grid slot s (NO_SELF off the grid), previous h0 (0 if none), `others` the
// gas particles it can have as neighbours; with the density at x.
fn smoothing_length(s: u32, x: vec3<f32>, h0: f32, others: u32) -> Smoothed {
    let n = sph.n_neighbours;
    var radius = select(start_radius(), first_radius(h0), h0 > 0.0);
    var first = true;
    var h: f32;
    var found: Gathered;
    var have_density = false;
    loop {
        let r = min(radius, sph.max_radius);
        // the first gather, with the old h, gives the density too if the rule keeps h;
        // only where it may not does a gather select the nearest as it counts
        let may_keep = h0 > 0.0 && first && sph.tolerance > 0u;
        let keep = select(n + 1u, 0u, may_keep);
        found = gather(s, x, r, select(0.5 * r, h0, h0 > 0.0), keep);
        if may_keep && u32(abs(i32(found.count) - i32(n))) <= sph.tolerance {
            h = max(h0, sph.h_min);
            have_density = h == h0 && r == radius;
            break;
        }
        if found.count > n || radius >= sph.max_radius || found.count == others {
            if may_keep {
                _ = gather(s, x, r, h0, n + 1u);
            }
            h = h_from_nearest(found.count);
            break;
        }
        radius *= 1.5;
        first = false;
    }
    if !have_density {
        found = gather(s, x, SUPPORT * h, h, 0u);
    }
    return Smoothed(h, found.count, found.rho);
}
