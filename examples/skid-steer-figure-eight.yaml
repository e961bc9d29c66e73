# A four-wheel skid-steer tracks a slow figure-eight with the point-offset law: it must
# skid sideways to turn, and the law takes the measured slip out of the velocity of a
# point 0.2 m ahead of the axle midpoint, which it tracks; computed torque on the robot's
# (u, r) dynamics goes through the tyre model (docs/tracking.md, "Skid-steers"). It starts
# on the path (no initial block: the reference's pose and velocity at t = 0).
name: skid-steer-figure-eight
robot: {mass: 20.0, inertia: 1.2, com: [0.05, 0.0], footprint: [0.7, 0.55]}
friction: {viscous: [0.5, 0.5, 0.1]}
wheels:
  layout: skid-steer-4
  half_wheelbase: 0.25
  half_track: 0.2
  wheel_radius: 0.1
  wheel_inertia: 0.002
  torque_limit: 5.0          # N m per wheel
  mu: 0.5
  rolling: 0.03
  smoothing: 0.05
reference: {type: figure-eight, size: 2.0, rate: 0.25}
controller:
  type: point-offset         # offset 0.2 m, k 1 /s, k_v 10 /s
simulation: {duration: 25.0, dt: 0.01, method: rk4}
