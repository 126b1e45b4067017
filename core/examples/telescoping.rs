//! The model on its own: march a ray through voxels of different transmittance modes with the
//! telescoping step, invert the result, and take its gradient with the memoryless adjoint.
//!
//! `cargo run -p nonexp-core --example telescoping`

use nonexp_core::adjoint::adjoint_step;
use nonexp_core::inverse::optical_depth;
use nonexp_core::step::step;

fn main() {
    // (sigma_t * dt, gamma) of each voxel the ray crosses: surface-like, mixed, foliage-like.
    let voxels = [(0.4_f64, 0.0), (0.7, 0.5), (1.3, 1.0)];
    let mut t = 1.0;
    for &(sigma_dt, gamma) in &voxels {
        t = step(t, sigma_dt, gamma);
        println!("after sigma dt = {sigma_dt}, gamma = {gamma}: T = {t:.9}");
    }
    println!("optical depth of T = {t:.9} in exponential mode: {:.9}", optical_depth(t, 1.0));
    // dT/d(sigma dt) of every voxel, last to first, recovering each state by inversion.
    let mut carried = 1.0;
    for &(sigma_dt, gamma) in voxels.iter().rev() {
        match adjoint_step(t, sigma_dt, gamma, carried) {
            Ok(back) => {
                println!("dT/d(sigma dt) at gamma = {gamma}: {:.9}", back.d_sigma_dt);
                (t, carried) = (back.t_prev, back.d_t_prev);
            }
            Err(lost) => {
                println!("T = {} cannot be inverted: keep the forward states instead", lost.t);
                break;
            }
        }
    }
}
