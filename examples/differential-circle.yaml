# Differential drive (wheel 1 left, 2 right) with its centre of mass 10 cm ahead of the
# axle: unequal torques drive it towards a steady circle (8.0 m/s on 332 m, reached
# well after the 60 s shown); no lateral slip, lateral force reported.
name: differential-circle
robot: {mass: 10.0, inertia: 0.2, com: [0.1, 0.0]}
friction: {viscous: [0.5, 0.5, 0.3]}
wheels: {layout: differential, half_track: 0.2, wheel_radius: 0.1, mu: 0.6}
input:
  wheel_torques: [0.15, 0.25]       # N m: tau_L, tau_R
simulation: {duration: 60.0, dt: 0.01, method: rk4, output_dt: 0.05}
