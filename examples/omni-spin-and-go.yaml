# Three omni wheels (1 straight ahead, 2 and 3 at +120 and +240 deg): spin in place,
# then translate along body x while the heading holds.
name: omni-spin-and-go
robot: {mass: 5.0, inertia: 0.1, footprint: [0.45, 0.45]}
friction: {viscous: [1.0, 1.0, 0.2]}
wheels: {layout: omni-3, radius: 0.18, wheel_radius: 0.04}
input:
  wheel_torques:
    type: piecewise
    times: [0, 3, 6]
    values:
      - [0.02, 0.02, 0.02]          # equal: pure yaw
      - [0.0, -0.1, 0.1]            # wheels 2, 3 opposed: pure +x
      - [0.0, 0.0, 0.0]
simulation: {duration: 10.0, dt: 0.01, method: rk4, output_dt: 0.05}
