# Which parameter sets the circle's steady yaw rate? A Sobol' study of the lecture's
# "circle" run (m = 10 kg, b = 0.5, F = (1, 0.5) N, M_z = 0.1 N m): wmrsim sweep examples/studies/circle-sobol.yaml
base: circle
design: {type: saltelli, samples: 1024, seed: 7}    # 1024 (D + 2) = 6144 runs
parameters:
  robot.mass: {uniform: [5.0, 15.0]}                # kg
  robot.com[0]: {uniform: [-0.05, 0.05]}            # m, centre-of-mass offset ahead of B
  friction.viscous: {uniform: [0.3, 0.7]}           # N s/m, N m s/rad (all three)
  input.wrench[2]: {uniform: [0.05, 0.15]}          # N m
metrics: [final.r, max.speed, energy.input]
chunk: 1024
