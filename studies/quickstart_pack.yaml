# Quick start: pack pores of the paper's exponential size distribution (by number) into a
# periodic 1 mm cube up to a packing fraction of 0.45 (about 6,600 pores, ~10 s).
geometry:
  box: [1 mm, 1 mm, 1 mm]
  seed: 1
  pores:
    size_distribution: {kind: exponential, mean_diameter: 75 um, min_diameter: 20 um, max_diameter: 400 um}
    porosity: 0.45
  packing: {equilibration_collisions: 50, growth_rate: 0.01}
