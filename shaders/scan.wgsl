// An exclusive prefix sum of scan_count(0..n) into scan_start(0..=n), n = scan_len(),
// in three passes over chunks of SCAN_CHUNK counts: each chunk's total, the offsets of
// the chunks (one thread), then each chunk's offsets. The chunk totals are kept after
// the n + 1 offsets, in scan_start(n + 1 + c). Integer sums are exact, so the order the
// threads run in does not matter. The family that composes this defines scan_len,
// scan_count, scan_start and set_scan_start over its own arrays.

// The first and one past the last count of scan chunk c.
fn scan_chunk(c: u32) -> vec2<u32> {
    let lo = c * SCAN_CHUNK;
    return vec2<u32>(lo, min(lo + SCAN_CHUNK, scan_len()));
}

@compute @workgroup_size(WORKGROUP)
fn scan_chunks(inv: Invocation) {
    let c = thread_index(inv);
    let counts = scan_chunk(c);
    if counts.x >= scan_len() { return; }
    var total = 0u;
    for (var s = counts.x; s < counts.y; s++) {
        total += scan_count(s);
    }
    set_scan_start(scan_len() + 1u + c, total);
}

@compute @workgroup_size(WORKGROUP)
fn scan_totals(inv: Invocation) {
    if thread_index(inv) != 0u { return; }
    let n = scan_len();
    let chunks = (n + SCAN_CHUNK - 1u) / SCAN_CHUNK;
    var offset = 0u;
    for (var c = 0u; c < chunks; c++) {
        let total = scan_start(n + 1u + c);
        set_scan_start(n + 1u + c, offset);
        offset += total;
    }
    set_scan_start(n, offset);
}

@compute @workgroup_size(WORKGROUP)
fn scan_offsets(inv: Invocation) {
    let c = thread_index(inv);
    let counts = scan_chunk(c);
    if counts.x >= scan_len() { return; }
    var offset = scan_start(scan_len() + 1u + c);
    for (var s = counts.x; s < counts.y; s++) {
        set_scan_start(s, offset);
        offset += scan_count(s);
    }
}
