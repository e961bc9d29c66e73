# Four-wheel skid-steer (1 FL, 2 FR, 3 RR, 4 RL): the right side pushes harder and the
# robot turns by skidding; its centre of rotation comes out of the friction model.
name: skid-steer-turn
robot: {mass: 20.0, inertia: 0.8, com: [0.05, 0.0], footprint: [0.8, 0.6]}
friction: {viscous: [8.0, 8.0, 2.0]}
wheels: {layout: skid-steer-4, half_wheelbase: 0.3, half_track: 0.25, wheel_radius: 0.1,
         mu: 0.3, rolling: 0.02}
initial: {velocity: [0.5, 0.0, 0.0]}
input:
  wheel_torques: [-1.0, 3.0, 3.0, -1.0]
simulation: {duration: 12.0, dt: 0.002, method: rk4, output_dt: 0.05}
