# A differential robot driven by its DC motors: terminal voltages, not torques.
# Wheels and rotors spin (the rotor's inertia reflected through the 15:1 gearbox
# counts 15^2 times), the back-EMF brakes like friction, and the run records each
# motor's voltage_k, current_k and the electrical power flows (docs/wheels.md).
name: differential-motors
robot: {mass: 8.0, inertia: 0.15, com: [0.05, 0.0]}
friction: {viscous: [0.3, 0.3, 0.05]}
wheels:
  layout: differential
  half_track: 0.15
  wheel_radius: 0.05
  wheel_inertia: 2.0e-4              # kg m^2, each wheel about its axle
  motor:
    torque_constant: 0.03            # N m/A
    back_emf_constant: 0.03          # V s/rad (= k_t in SI)
    resistance: 1.2                  # ohm
    inductance: 1.0e-3               # H: the current is a state
    gear_ratio: 15.0
    efficiency: 0.85                 # gearbox, in the direction power flows
    rotor_inertia: 2.0e-5            # kg m^2 (x 15^2 at the wheel)
    current_limit: 3.0               # A, the driver's limit: held at the start and braking
    voltage_limit: 12.0              # V
input:
  wheel_voltages:                    # V, left and right: go, turn left, brake on shorted motors
    type: piecewise
    times: [0.0, 3.0, 6.0]
    values: [[6.0, 6.0], [3.0, 9.0], [0.0, 0.0]]
# radau: the current (L / R = 0.8 ms) is stiff beside the motion; an implicit adaptive method
# integrates both to 1e-10 of the energy in a few seconds (rk4 at dt = 1e-4 s still
# differs by 0.6 % in the electrical energy supplied)
simulation: {duration: 9.0, dt: 1.0e-3, method: radau, output_dt: 0.01}
