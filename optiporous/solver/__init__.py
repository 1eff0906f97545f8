"""Effective thermal conductivity: SPH conduction on a particle lattice plus ray-traced radiation."""
