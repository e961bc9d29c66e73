# A figure-eight tracked by computed-torque control, with the controller's
# model 20 % off in mass and inertia. Run: wmrsim run examples/figure-eight-tracking.yaml
# Required wrench only: wmrsim inverse examples/figure-eight-tracking.yaml
name: figure-eight-tracking
robot:
  mass: 12.0                 # kg
  inertia: 0.35              # kg m^2
  com: [0.08, 0.0]           # m
  footprint: [0.6, 0.4]
friction:
  viscous: [0.4, 0.9, 0.15]
reference:
  type: figure-eight
  centre: [0.0, 0.0]
  size: 3.0                  # m
  rate: 0.35                 # rad/s: one eight in 18 s
  heading: tangent           # no sideways sliding
controller:
  type: computed-torque
  kp: 4.0                    # 1/s^2
  kd: 4.0                    # 1/s
  limits: [20.0, 20.0, 5.0]  # N, N, N m
  model:
    mass: 14.4               # the controller believes 20 % more mass
    inertia: 0.28            # and 20 % less inertia
simulation:
  duration: 36.0
  dt: 0.01
  method: rk4
  output_dt: 0.05
