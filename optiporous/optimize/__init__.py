"""Optimisation of a study objective (k_eff at fixed porosity) with nlopt."""
