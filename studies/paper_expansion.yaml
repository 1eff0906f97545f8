# The paper's Fig. "k versus pore expansion": from nearly closed cells (expansion 1.2) to
# strongly overlapping pores (3.0, i.e. 300 %) at constant porosity 75 %, the packing fraction
# calibrated for each. Holds the paper's PSD, spherical pores, 1.5 mm box, 25 um spacing,
# radiation. (Expansion 1.0 = closed cells cannot reach 75 % with this PSD: the packing jams.)
# 2 replicates: 10 jobs, ~4 min on 2 workers here.
study: paper_expansion
base:
  geometry:
    box: [1.5 mm, 1.5 mm, 1.5 mm]
    pores:
      size_distribution: {kind: exponential, mean_diameter: 75 um, min_diameter: 20 um, max_diameter: 400 um}
      porosity: 0.75
      expansion: 1.5
    packing: {equilibration_collisions: 50, growth_rate: 0.05}
  solver:
    direction: z
    resolution: 25 um
    radiation: {enabled: true, model: paper, emissivity: 0.9, rays_per_element: 64}
design:
  product:
    geometry.pores.expansion: {values: [1.2, 1.6, 2.0, 2.5, 3.0]}
replicates: 2
seed: 13
executor: {kind: process, workers: 2}
output: results/paper_expansion
