//! Prefiltering: fitting sigma_t and gamma per voxel to a triangle scene's transmittance.
