// Shared by every kernel family: the flat thread index of a 2D dispatch (grids of more
// than 65535 workgroups are laid out in rows of `num_workgroups.x`).

const WORKGROUP: u32 = 64u;

fn thread_index(gid: vec3<u32>, nwg: vec3<u32>) -> u32 {
    return gid.y * nwg.x * WORKGROUP + gid.x;
}
