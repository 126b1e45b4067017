//! Binary surface voxelization of a triangle mesh into a sparse grid with initial extinction.
