// Monaghan artificial viscosity, thesis eqs. (3.1)-(3.2) (Monaghan 1992): the WGSL copy
// of Viscosity in src/sph/viscosity.rs.
// Pi_ij = (-alpha mu_ij cbar_ij + beta mu_ij^2) / rhobar_ij,
// mu_ij = hbar_ij v_ij.r_ij / (r_ij^2 + nu^2) for approaching pairs, else 0,
// nu^2 = nu2_factor hbar_ij^2.

// mu_ij (<= 0), eq. (3.2).
fn viscosity_mu(visc: Viscosity, h_bar: f32, v_dot_r: f32, r2: f32) -> f32 {
    var mu = 0.0;
    if v_dot_r < 0.0 {
        mu = h_bar * v_dot_r / (r2 + visc.nu2_factor * h_bar * h_bar);
    }
    return mu;
}

// Pi_ij, eq. (3.1).
fn viscosity_pi(visc: Viscosity, mu: f32, c_bar: f32, rho_bar: f32) -> f32 {
    return (-visc.alpha * mu * c_bar + visc.beta * mu * mu) / rho_bar;
}
