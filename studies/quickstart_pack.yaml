# A single job config for `optiporous pack`:
# pack pores of the paper's exponential size distribution (by number; 20-400 um, mean 75 um)
# into a periodic 2 mm cube up to a packing fraction of 0.50: about 5,600 pores, ~5 s.
# e.g. optiporous pack studies/quickstart_pack.yaml --out results/quickstart_pack
geometry:
  box: [2 mm, 2 mm, 2 mm]
  seed: 1
  pores:
    size_distribution: {kind: exponential, mean_diameter: 75 um, min_diameter: 20 um, max_diameter: 400 um}
    porosity: 0.50
  packing: {equilibration_collisions: 50}
