# A differential drive tracks a figure-eight: Kanayama's law turns the pose error into
# the forward speed and yaw rate it wants, and computed torque on the reduced (u, r)
# dynamics turns those into wheel torques (docs/tracking.md, "Differential drives").
# It starts 0.3 m from the reference's point and 0.29 rad off its heading, at rest.
name: differential-figure-eight
robot: {mass: 10.0, inertia: 0.3, com: [0.08, 0.0], footprint: [0.5, 0.4]}
friction: {viscous: [0.5, 0.0, 0.1]}
wheels:
  layout: differential
  half_track: 0.2
  wheel_radius: 0.1
  wheel_inertia: 0.002
  torque_limit: 2.0          # N m: the controller's torques are clipped here
reference: {type: figure-eight, size: 2.0, rate: 0.4}
controller:
  type: kanayama             # k_x 2 /s, k_y 4 /m^2, k_psi 4 /m, k_v 10 /s by default
initial: {pose: [0.0, 0.3, 0.5], velocity: [0.0, 0.0, 0.0]}
simulation: {duration: 31.4, dt: 0.01, method: rk4}
