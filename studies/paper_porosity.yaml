# The paper's Fig. "k versus porosity": varies geometry.pores.porosity from 30 % to 85 %.
# Holds the paper's pore size distribution (exponential by number, mean 75 um, 20-400 um),
# expansion 1.5 (open cells, so that 85 % is reachable), spherical pores, the 1.5 mm periodic
# box, 25 um particle spacing (216,000 particles, Richardson-extrapolated), k_solid 395.2 and
# k_gas 26.2 mW/m/K, radiation (paper model, emissivity 0.9). 2 replicates: 10 jobs, ~3 min
# on 2 workers here.
study: paper_porosity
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
    geometry.pores.porosity: {values: [0.30, 0.45, 0.60, 0.75, 0.85]}
replicates: 2
seed: 11
executor: {kind: process, workers: 2}
output: results/paper_porosity
