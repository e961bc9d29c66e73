# Mecanum robot (X pattern, wheels 1 FL, 2 FR, 3 RR, 4 RL) driving a square without turning:
# forward, left, back, right - four torque patterns, two seconds each.
name: mecanum-square
robot: {mass: 8.0, inertia: 0.3, footprint: [0.5, 0.4]}
friction: {viscous: [16.0, 16.0, 1.0]}   # a time constant m / b of 0.5 s: corners stay sharp
wheels: {layout: mecanum-4, half_wheelbase: 0.2, half_track: 0.18, wheel_radius: 0.05}
input:
  wheel_torques:
    type: piecewise
    times: [0, 2, 4, 6, 8]
    values:
      - [0.1, 0.1, 0.1, 0.1]        # +x
      - [-0.1, 0.1, -0.1, 0.1]      # +y
      - [-0.1, -0.1, -0.1, -0.1]    # -x
      - [0.1, -0.1, 0.1, -0.1]      # -y
      - [0.0, 0.0, 0.0, 0.0]
simulation: {duration: 12.0, dt: 0.01, method: rk4, output_dt: 0.05}
