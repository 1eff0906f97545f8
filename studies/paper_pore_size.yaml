# The paper's Fig. "k versus mean pore size": scales the whole periodic geometry up (scale
# 1 - 3, i.e. mean pore diameter 75 - 225 um) and crops it to the same 1.5 mm sample, at
# constant porosity 75 %. Holds everything else as paper_porosity. Conduction has no length
# scale, so k_conduction must stay constant within the replicate scatter (fewer pores per
# sample at large scale: more scatter); only radiation grows with the pore size.
# 2 replicates: 8 jobs, ~3 min on 2 workers here.
study: paper_pore_size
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
    geometry.scale: {values: [1.0, 1.5, 2.0, 3.0]}
replicates: 2
seed: 12
executor: {kind: process, workers: 2}
output: results/paper_pore_size
