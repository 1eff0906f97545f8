# Optimization at fixed porosity (the paper's demonstration B): minimise the conductivity at
# 75 % porosity with the paper's exponential PSD, 1.5 mm box, 25 um spacing (Richardson-
# extrapolated from 25/50 um) over the whole design space of the pores:
# * the expansion e (1.1 - 2.0: below ~1.1 the packing cannot reach 75 %: a penalty),
# * both aspect ratios: elongation a/b (1 - 3) and flattening b/c (1 - 6: at 6 a pore of the
#   mean size, 75 um, is 2c = 23 um thick (elongation 1) to 16 um (elongation 3), already
#   below the 25 um spacing; flatter ones the lattice would not resolve),
# * the frame: the long axis's polar angle from the heat flow (0 - 90 deg) and the roll of the
#   short axis about it (0 - 90 deg; roll 0 with polar 90 deg: short axes along the flow);
#   the azimuth is left out: the flow is along z and the box is a cube, so it cannot matter,
# * the spread: the von Mises-Fisher concentration kappa of the long axes (0: isotropic;
#   100: a mean angle of ~7 deg from the frame).
# Conduction only: at 10 degC the radiation adds ~1 % to k_eff (0.6 - 1.0 mW/m/K on these
# foams), while the boolean mesh its rays need costs 60 % of each job (54 s of 90 s for
# elongated pores here); studies/optimum_check.yaml solves the optimum and the spherical
# baseline with radiation and at half the spacing. The conduction is also what the bounds
# bound: Hashin-Shtrikman lower 46.6 mW/m/K (isotropic structures), Wiener series 34.2 (any).
# Every evaluation is the mean over 2 replicates with common random numbers (the same seeds
# at every point). GN_DIRECT_L (global) for 50 evaluations, then LN_BOBYQA from its best for
# 40 (the optimum lies in a corner of the box, which DIRECT's trisection approaches slowly
# and a local model reaches fast; 30 + 15 stopped at 50.9 mW/m/K with flattening 3.5,
# polar 75 deg, roll 15 deg); the best design re-evaluated with 6 replicates; a Latin
# hypercube of the same 90 evaluations for comparison. ~60 min on 2 workers here. The spherical-pore baselines at the
# same porosity, PSD and solver are results/paper_asphericity (asphericity 1.0) and
# results/paper_expansion (spheres at every expansion): their k_conduction_W_mK column.
study: optimize_insulation
base:
  geometry:
    box: [1.5 mm, 1.5 mm, 1.5 mm]
    pores:
      size_distribution: {kind: exponential, mean_diameter: 75 um, min_diameter: 20 um, max_diameter: 400 um}
      porosity: 0.75
      expansion: 1.5
      shape: {elongation: 1.0, flattening: 1.0}
      orientation: {polar: 90 deg, azimuth: 0 deg, roll: 0 deg, concentration: 0}
    packing: {equilibration_collisions: 50, growth_rate: 0.05}
  solver:
    direction: z
    resolution: 25 um
    radiation: {enabled: false}
replicates: 2
seed: 21
executor: {kind: process, workers: 2}
output: results/optimize_insulation
optimize:
  objective: k_eff_W_mK
  variables:
    geometry.pores.expansion: [1.1, 2.0]
    geometry.pores.shape.elongation: [1.0, 3.0]
    geometry.pores.shape.flattening: [1.0, 6.0]
    geometry.pores.orientation.polar: [0 deg, 90 deg]
    geometry.pores.orientation.roll: [0 deg, 90 deg]
    geometry.pores.orientation.concentration: [0, 100]
  algorithm: GN_DIRECT_L
  max_evals: 50
  xtol_rel: 1.0e-4
  ftol_rel: 1.0e-6
  polish: {algorithm: LN_BOBYQA, max_evals: 40}
  # above the parallel (Wiener) bound 118 mW/m/K of these phases: worse than any geometry
  infeasible: {penalty: 0.15}
  reevaluate: {replicates: 6}
  compare_latin_hypercube: true
