"""Performance benchmark: wmrsim's compiled paths against a naive loop and MuJoCo, same model.

Run with ``make bench`` (installs the optional ``bench`` extra, i.e. mujoco).
Prints a table and writes ``benchmarks/results/performance.json``; the
README's performance table is generated from that file
(``benchmarks/readme_table.py``). Kernel figures, wmrsim's and MuJoCo's
alike, are the fastest of seven repeats (a shared machine only ever slows a
run down); timings depend on the machine, so they are reported here and in
the README, never asserted by tests.

The MuJoCo model is the same planar body, written by :func:`wmrsim.io.export.to_mjcf`:
joints slide-x, slide-y, hinge-z in that order, the inertia about the centre of
mass at (x_bc, y_bc), the wrench applied at B through three site actuators,
viscous joint damping (isotropic, hence the same as ``-b zeta`` at B), no
gravity, no contacts, RK4. Its final state is compared with wmrsim's.
"""

from __future__ import annotations

import json
import os
import platform
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from functools import partial
from pathlib import Path

import numba
import numpy as np

import wmrsim
from wmrsim.io.export import to_mjcf
from wmrsim.sim.batch import RobotBatch, simulate_batch

sys.path.insert(0, str(Path(__file__).parent))
import roofline  # noqa: E402  (imports the kernels first: they choose the vector width)
from timing import best_seconds, interleaved_best, median_seconds  # noqa: E402

RESULTS = Path(__file__).with_name("results")
REPEATS = 5
ROBOT = wmrsim.Robot(mass=10.0, inertia=0.1, com=(0.05, -0.03), viscous=0.5)
WRENCH = np.array([1.0, 0.5, 0.1])
ZETA0 = np.array([0.2, -0.1, 0.3])


def naive_lecture_loop(steps: int, dt: float) -> np.ndarray:
    """The lecture's MATLAB recipe as a NumPy loop: D, n, J and inv(D) every step."""
    m, iz, b = ROBOT.mass, ROBOT.inertia, ROBOT.viscous[0]
    xbc, ybc = ROBOT.com
    eta, zeta = np.zeros(3), ZETA0.copy()
    for _ in range(steps):
        u, v, r = zeta
        d = np.array([[m, 0, -ybc * m], [0, m, xbc * m],
                      [-ybc * m, xbc * m, iz + m * (xbc**2 + ybc**2)]])
        n_v = np.array([-m * r * (v + xbc * r), m * r * (u - ybc * r), m * r * (xbc * u + ybc * v)])
        psi = eta[2]
        j = np.array([[np.cos(psi), -np.sin(psi), 0], [np.sin(psi), np.cos(psi), 0], [0, 0, 1]])
        zeta_dot = np.linalg.inv(d) @ (WRENCH - n_v - b * zeta)
        zeta = zeta + dt * zeta_dot
        eta = eta + dt * (j @ zeta)
    return np.concatenate([eta, zeta])


def mujoco_model(dt: float):
    import mujoco

    return mujoco.MjModel.from_xml_string(to_mjcf(ROBOT, dt))


def mujoco_initial(model):
    """qvel for body velocity ZETA0 at psi = 0: (x_dot, y_dot, psi_dot) = (u, v, r)."""
    import mujoco

    data = mujoco.MjData(model)
    data.qvel[:] = ZETA0
    data.ctrl[:] = WRENCH
    return data


def bench_mujoco(dt: float, steps: int, batch_sizes: list[int]) -> dict:
    try:
        import mujoco
        from mujoco import rollout
    except ImportError:
        return {"available": False}
    model = mujoco_model(dt)

    def loop() -> np.ndarray:
        data = mujoco_initial(model)
        for _ in range(steps):
            mujoco.mj_step(model, data)
        return np.concatenate([data.qpos, data.qvel])

    single = steps / best_seconds(loop)
    final = loop()
    batches = {}
    for n in batch_sizes:
        data = mujoco_initial(model)
        size = mujoco.mj_stateSize(model, mujoco.mjtState.mjSTATE_FULLPHYSICS)
        state0 = np.empty(size)
        mujoco.mj_getState(model, data, state0, mujoco.mjtState.mjSTATE_FULLPHYSICS)
        initial = np.tile(state0, (n, 1))
        control = np.tile(WRENCH, (n, 1, 1))
        nstep = max(10, 2_000_000 // n)
        datas = [mujoco.MjData(model) for _ in range(os.cpu_count() or 1)]
        seconds = best_seconds(partial(rollout.rollout, model, datas, initial, control,
                                       nstep=nstep))
        batches[str(n)] = n * nstep / seconds
    return {"available": True, "version": mujoco.__version__, "steps_per_s_rk4": single,
            "rollout_robot_steps_per_s_rk4": batches, "final_state": final.tolist()}


def bench_single(dt: float, steps: int) -> dict:
    rates = {}
    for method in ("rk4", "semi-implicit-euler", "euler"):
        seconds = best_seconds(lambda m=method: wmrsim.simulate(
            ROBOT, zeta0=ZETA0, wrench=WRENCH, duration=steps * dt, dt=dt, method=m))
        rates[method] = steps / seconds
    run = wmrsim.simulate(ROBOT, zeta0=ZETA0, wrench=WRENCH, duration=steps * dt, dt=dt,
                          method="rk4")
    return {"steps_per_s": rates, "final_state": np.concatenate([run.eta[-1],
                                                                 run.zeta[-1]]).tolist()}


def bench_batch(dt: float, sizes: list[int]) -> dict:
    """Robot-steps/s of simulate_batch: every size and method timed in turn (see
    :func:`timing.interleaved_best`), so the sizes' ratios are measured side by side."""
    rng = np.random.default_rng(0)
    cases, work = {}, {}
    for n in sizes:
        batch = RobotBatch.from_arrays(n, mass=rng.uniform(5, 15, n),
                                       inertia=rng.uniform(0.05, 0.5, n),
                                       com=rng.uniform(-0.1, 0.1, (n, 2)),
                                       viscous=rng.uniform(0.1, 1.0, (n, 3)))
        steps = max(1_000, 20_000_000 // n)
        run = partial(simulate_batch, batch, zeta0=ZETA0, wrench=WRENCH, duration=steps * dt,
                      dt=dt)
        for method in ("rk4", "semi-implicit-euler"):
            cases[(method, f"{n} final")] = partial(run, method=method, save="final")
            work[(method, f"{n} final")] = n * steps
        if n == 10_000:
            cases[("rk4", f"{n} every 10th")] = partial(run, method="rk4", output_dt=10 * dt)
            work[("rk4", f"{n} every 10th")] = n * steps
    best = interleaved_best(cases)
    results: dict[str, dict[str, float]] = {}
    for (method, key), seconds in best.items():
        results.setdefault(method, {})[key] = work[(method, key)] / seconds
    return results


def bench_roofline() -> dict:
    """The machine's FMA peak in this process, and the flops of one robot-step."""
    return {"vector_bits": roofline.vector_width(),
            "fma_peak_flop_per_s": roofline.machine_peak(numba.get_num_threads()),
            "flops_per_robot_step": roofline.flops_per_robot_step()}


def bench_models(dt: float, steps: int = 200_000) -> dict:
    """Each model that runs on the compiled kernels, rk4, every step stored (steps/s)."""
    from wmrsim.physics.drivetrain import DCMotor
    from wmrsim.physics.skid_steer import SkidFriction
    from wmrsim.physics.wheels import differential, mecanum_4, skid_steer_4
    from wmrsim.sim.inputs import PiecewiseWrench, Schedule
    from wmrsim.sim.models import (
        DifferentialDrive,
        HolonomicDrive,
        RigidBody,
        SimulationOptions,
        SkidSteer,
    )
    from wmrsim.sim.motors import MotorDrive, body_speed_setpoints

    motor = DCMotor(torque_constant=0.02, back_emf_constant=0.02, resistance=1.0,
                    gear_ratio=50.0, efficiency=0.9, rotor_inertia=1e-6)
    coil = DCMotor(torque_constant=0.02, back_emf_constant=0.02, resistance=1.0,
                   gear_ratio=50.0, efficiency=0.9, rotor_inertia=1e-6, inductance=1e-3,
                   current_limit=5.0, supply_voltage=12.0)
    motor_layout = differential(0.25, 0.05, wheel_inertia=0.002)
    cmd_vel = Schedule.piecewise([0.0, 50.0], [[0.3, 0.2], [0.4, -0.3]], 2, "m/s, rad/s")

    options = SimulationOptions(duration=steps * dt, dt=dt, method="rk4", engine="compiled")
    schedule = Schedule.piecewise([0.0, 50.0, 120.0], [[0.4, 0.4], [0.6, 0.2], [0.1, 0.5]], 2,
                                  "wheel torques, N m")
    models = {
        "rigid body, piecewise wrench": RigidBody(ROBOT, PiecewiseWrench(
            [0.0, 50.0], [[1.0, 0.5, 0.1], [-0.5, 0.2, 0.3]])),
        "mecanum, constant torques, wheel inertia": HolonomicDrive(
            ROBOT, mecanum_4(wheel_inertia=0.002), [0.3, -0.1, 0.2, 0.1]),
        "differential, piecewise torques, wheel inertia": DifferentialDrive(
            ROBOT, differential(0.25, 0.05, wheel_inertia=0.002), schedule),
        "skid-steer, constant torques, tyre friction": SkidSteer(
            ROBOT, skid_steer_4(), [0.3, 0.5, 0.5, 0.3], SkidFriction(smoothing=0.05)),
        "differential, quasi-static DC motors (volts)": DifferentialDrive(
            ROBOT, motor_layout, MotorDrive(motor_layout, motor, voltages=[6.0, 7.0])),
        "differential, inductive DC motors, speed loop on cmd_vel": DifferentialDrive(
            ROBOT, motor_layout, MotorDrive(motor_layout, coil, speeds=body_speed_setpoints(
                motor_layout, cmd_vel))),
    }
    rates = {}
    for name, model in models.items():
        rates[name] = steps / best_seconds(
            lambda m=model: m.simulate(zeta0=[0.2, 0.0, 0.3], options=options))
    return rates


def bench_cli() -> dict:
    """Wall time of `wmrsim run` (default scenario): cold (no compiled cache) and warm."""
    script = shutil.which("wmrsim") or str(Path(sys.executable).with_name("wmrsim"))
    cache = roofline.kernels.cache_folder() or Path(wmrsim.__file__).with_name("__pycache__")
    with tempfile.TemporaryDirectory() as folder:
        def run(*extra: str) -> float:
            start = time.perf_counter()
            subprocess.run([script, "run", "--quiet", "--out", folder, *extra], check=True)
            return time.perf_counter() - start

        for stem in ("kernels", "kernel_steps", "batch_kernel", "block_kernel"):  # every file
            for stale in cache.glob(f"{stem}.*.nb[ic]"):                       # of kernels
                stale.unlink()
        cold = run("--no-animation")
        warm = statistics.median(run("--no-animation") for _ in range(REPEATS))
        full = statistics.median(run() for _ in range(3))
    return {"cold_no_animation_s": cold, "warm_no_animation_s": warm, "warm_with_animation_s": full}


def main() -> None:
    dt = 0.001
    steps = 1_000_000
    naive_steps = 20_000
    results = {
        "machine": {"python": platform.python_version(), "platform": platform.platform(),
                    "cpu_count": os.cpu_count(), "numba_threads": numba.get_num_threads(),
                    "numpy": np.__version__, "numba": numba.__version__,
                    "wmrsim": wmrsim.__version__},
        "model": {"robot": str(ROBOT), "wrench": WRENCH.tolist(), "dt": dt},
        "naive_python_lecture_loop_steps_per_s": naive_steps / median_seconds(
            lambda: naive_lecture_loop(naive_steps, dt), repeats=3),
        "single": bench_single(dt, steps),
        "batch_robot_steps_per_s": bench_batch(dt, [1_000, 10_000, 100_000]),
        "mujoco": bench_mujoco(dt, 200_000, [1_000, 10_000]),
        "models_steps_per_s": bench_models(dt),
        "roofline": bench_roofline(),
        "first_call_s": roofline.first_call_seconds(),
        "cli": bench_cli(),
    }
    single = results["single"]["steps_per_s"]
    mj = results["mujoco"]
    ratios = {"rk4_vs_naive": single["rk4"] / results["naive_python_lecture_loop_steps_per_s"]}
    if mj["available"]:
        ratios["rk4_single_vs_mj_step"] = single["rk4"] / mj["steps_per_s_rk4"]
        for n, rate in mj["rollout_robot_steps_per_s_rk4"].items():
            ratios[f"rk4_batch_{n}_vs_rollout"] = (
                results["batch_robot_steps_per_s"]["rk4"][f"{n} final"] / rate)
        steps_mj = 200_000
        run = wmrsim.simulate(ROBOT, zeta0=ZETA0, wrench=WRENCH, duration=steps_mj * dt, dt=dt,
                              method="rk4")
        ours = np.concatenate([run.eta[-1], run.eta_dot[-1]])  # MuJoCo's qvel is inertial
        ratios["max_state_difference_vs_mujoco_after_200s"] = float(
            np.abs(ours - np.array(mj["final_state"])).max())
    top = results["roofline"]
    batch_rk4 = results["batch_robot_steps_per_s"]["rk4"]["10000 final"]
    top["batch_rk4_10000_flop_per_s"] = batch_rk4 * top["flops_per_robot_step"]["rk4"]
    top["batch_rk4_10000_fraction_of_peak"] = (top["batch_rk4_10000_flop_per_s"]
                                               / top["fma_peak_flop_per_s"])
    semi = results["batch_robot_steps_per_s"]["semi-implicit-euler"]["10000 final"]
    ratios["semi_implicit_vs_rk4_batch_10000"] = semi / batch_rk4
    ratios["rk4_batch_100000_vs_10000"] = (results["batch_robot_steps_per_s"]["rk4"]
                                           ["100000 final"] / batch_rk4)
    results["ratios"] = ratios
    RESULTS.mkdir(exist_ok=True)
    (RESULTS / "performance.json").write_text(json.dumps(results, indent=2))
    print(f"{'measure':<58} value")
    print(f"{'naive Python lecture loop, steps/s':<58} "
          f"{results['naive_python_lecture_loop_steps_per_s']:.3g}")
    for method, rate in single.items():
        print(f"{'simulate(), ' + method + ', every step stored, steps/s':<58} {rate:.3g}")
    for method, table in results["batch_robot_steps_per_s"].items():
        for key, rate in table.items():
            print(f"{'simulate_batch, ' + method + ', N = ' + key + ', robot-steps/s':<58} "
                  f"{rate:.3g}")
    if mj["available"]:
        print(f"{'MuJoCo ' + mj['version'] + ' mj_step loop, RK4, steps/s':<58} "
              f"{mj['steps_per_s_rk4']:.3g}")
        for n, rate in mj["rollout_robot_steps_per_s_rk4"].items():
            print(f"{'MuJoCo rollout, RK4, N = ' + n + ', robot-steps/s':<58} {rate:.3g}")
    else:
        print("MuJoCo: not installed (pip install 'wmrsim[bench]')")
    for key, value in ratios.items():
        print(f"{'ratio ' + key:<58} {value:.3g}")
    for key, value in results["models_steps_per_s"].items():
        print(f"{'simulate(), rk4, ' + key + ', steps/s':<58} {value:.3g}")
    top = results["roofline"]
    print(f"{'machine FMA peak, ' + str(top['vector_bits']) + '-bit vectors, GFLOP/s':<58} "
          f"{top['fma_peak_flop_per_s'] / 1e9:.3g}")
    print(f"{'flops per robot-step, rk4 / semi-implicit-euler':<58} "
          f"{top['flops_per_robot_step']['rk4']} / "
          f"{top['flops_per_robot_step']['semi-implicit-euler']}")
    print(f"{'batch rk4, N = 10000: GFLOP/s, fraction of the peak':<58} "
          f"{top['batch_rk4_10000_flop_per_s'] / 1e9:.3g}, "
          f"{top['batch_rk4_10000_fraction_of_peak']:.2f}")
    for key, value in results["first_call_s"].items():
        print(f"{'first call, ' + key:<58} {value:.3g}")
    for key, value in results["cli"].items():
        print(f"{'wmrsim run (default scenario), ' + key:<58} {value:.3g}")
    print(f"written to {RESULTS / 'performance.json'}")


if __name__ == "__main__":
    main()
