"""Threads and processes: the kernels survive a fork, take turns where the threading layer
needs it, and use a thread pool only for work that pays for it.

Gymnasium's ``AsyncVectorEnv`` forks its workers by default; numba's default threading
layer on Linux, GNU OpenMP, aborts a forked child once the parent has used it. The
kernels ask numba for a fork-safe layer (``wmrsim.sim.kernels.fork_safe_layer``) and run
small work on serial copies, which never touch the pool. The numbers compared here come
from another path: a forked child against its parent, ``AsyncVectorEnv`` against
``SyncVectorEnv``, the parallel copies against the serial ones.
"""

from __future__ import annotations

import faulthandler
import json
import os
import pickle
import select
import signal
import subprocess
import sys
import time

import gymnasium
import numba
import numpy as np
import pytest
from gymnasium.vector import AsyncVectorEnv, SyncVectorEnv

import wmrsim
import wmrsim.gym
from wmrsim.sim import kernel_setup, kernels

ROBOT = wmrsim.Robot(mass=12.0, inertia=0.35, com=(0.08, -0.05), viscous=(0.4, 0.9, 0.15))
#: Enough robots for two blocks of the SIMD kernel (two parallel items).
N_ROBOTS = 2 * kernels.BLOCK + 3
ENV_SETTINGS = {"layout": "differential", "task": "reach"}
CHILD_TIMEOUT = 120.0

needs_fork = pytest.mark.skipif(not hasattr(os, "fork"), reason="no os.fork on this platform")


def batch(shared: bool = True) -> wmrsim.BatchResult:
    """A batch whose robots differ in their start, on the SIMD kernel (one input for all) or
    on the per-robot kernel (an input each)."""
    eta0 = np.column_stack([np.linspace(-1, 1, N_ROBOTS), np.zeros(N_ROBOTS),
                            np.linspace(-3, 3, N_ROBOTS)])
    wrench = [2.0, -0.5, 0.3] if shared else [
        wmrsim.ConstantWrench([2.0 + 1e-3 * i, -0.5, 0.3]) for i in range(N_ROBOTS)]
    return wmrsim.simulate_batch(ROBOT, eta0, (0.2, 0.0, 0.1), wrench, n=N_ROBOTS,
                                 duration=0.5, dt=0.005, method="rk4", save="final")


@pytest.fixture
def threads_for_everything(monkeypatch):
    """Every kernel with more than one parallel item runs on the pool (and so do forked
    children, which inherit the setting): the parallel copies and the pool get exercised."""
    monkeypatch.setattr(kernel_setup, "SECONDS_PER_THREAD", 1e-12)


def pool_in_use() -> None:
    """Run parallel work here, in the parent, so that a child forked later inherits a
    process whose threading layer has started (the case that aborted under GNU OpenMP)."""
    batch()
    if numba.config.NUMBA_NUM_THREADS > 1:
        assert kernels.layer_started()
        if numba.threading_layer() == "omp" and sys.platform.startswith("linux"):
            pytest.skip("NUMBA_THREADING_LAYER chose GNU OpenMP, which is not fork-safe")


def in_child(function):
    """``function()`` in a forked child; its result, pickled back through a pipe. A child
    that dies (numba aborts it), fails or hangs fails the test instead of the session."""
    read, write = os.pipe()
    pid = os.fork()
    if pid == 0:  # the child: never returns into pytest
        faulthandler.dump_traceback_later(CHILD_TIMEOUT - 10, exit=True)  # a hang says where
        code = 0
        try:
            outcome = pickle.dumps((True, function()))
        except BaseException as error:  # noqa: BLE001 - sent to the parent
            outcome, code = pickle.dumps((False, repr(error))), 1
        with os.fdopen(write, "wb") as pipe:
            pipe.write(outcome)
        os._exit(code)
    os.close(write)
    data = b""
    deadline = time.monotonic() + CHILD_TIMEOUT
    with os.fdopen(read, "rb") as pipe:
        while time.monotonic() < deadline:
            ready, _, _ = select.select([pipe], [], [], 1.0)
            if ready:
                chunk = os.read(pipe.fileno(), 1 << 20)
                if not chunk:
                    break
                data += chunk
        else:
            os.kill(pid, signal.SIGKILL)
    _, status = os.waitpid(pid, 0)
    assert os.WIFEXITED(status), f"the forked child died: status {status}"
    done, value = pickle.loads(data)
    assert done, f"the forked child failed: {value}"
    return value


@needs_fork
def test_a_forked_child_runs_the_batch_kernels_after_the_parent_did(threads_for_everything):
    pool_in_use()
    parent = {"simd": batch(True).final, "per-robot": batch(False).final}
    child = in_child(lambda: {"simd": batch(True).final, "per-robot": batch(False).final})
    for key in parent:
        np.testing.assert_array_equal(child[key], parent[key])
    # and the batch's robot is the single run's, on the reference path
    single = wmrsim.simulate(ROBOT, [-1.0, 0.0, -3.0], (0.2, 0.0, 0.1), [2.0, -0.5, 0.3],
                             duration=0.5, dt=0.005, method="rk4", engine="python")
    np.testing.assert_allclose(parent["simd"][0], np.r_[single.eta[-1], single.zeta[-1]],
                               rtol=1e-12, atol=1e-12)


def make_env():
    return gymnasium.make(wmrsim.gym.ENV_ID, **ENV_SETTINGS)


def rollout(envs, steps: int = 40) -> dict[str, np.ndarray]:
    """Observations, rewards and ends of ``steps`` steps of fixed actions from seeds 7, 8, ..."""
    rng = np.random.default_rng(3)
    actions = rng.uniform(-1.0, 1.0, (steps, *envs.action_space.shape)).astype(np.float32)
    obs, _ = envs.reset(seed=7)
    record = {"obs": [obs], "reward": [], "terminated": [], "truncated": []}
    for action in actions:
        obs, reward, terminated, truncated, _ = envs.step(action)
        for key, value in (("obs", obs), ("reward", reward), ("terminated", terminated),
                           ("truncated", truncated)):
            record[key].append(np.array(value))
    envs.close()
    return {key: np.array(values) for key, values in record.items()}


@needs_fork
def test_async_vector_env_forks_after_a_wmrsim_env_stepped(threads_for_everything):
    env = make_env()  # the report: any wmrsim environment stepped, then AsyncVectorEnv died
    env.reset(seed=0)
    for _ in range(5):
        env.step(env.action_space.sample())
    pool_in_use()
    forked = rollout(AsyncVectorEnv([make_env] * 3, context="fork"))
    serial = rollout(SyncVectorEnv([make_env] * 3))
    assert forked["obs"].shape == (41, 3, 10)
    for key in serial:
        np.testing.assert_array_equal(forked[key], serial[key], err_msg=key)


#: In a fresh interpreter: two threads each run parallel batches, at the same time.
TURNS_SCRIPT = """
import sys, threading
import numpy as np
sys.path.insert(0, {tests!r})
import test_threads
from wmrsim.sim import kernel_setup
kernel_setup.SECONDS_PER_THREAD = 1e-12  # read by thread_count
results = [None, None]

def work(k):
    for _ in range(5):
        results[k] = test_threads.batch().final

workers = [threading.Thread(target=work, args=(k,)) for k in range(2)]
for worker in workers:
    worker.start()
for worker in workers:
    worker.join()
np.save(sys.stdout.buffer, np.array(results))
"""


def test_parallel_runs_from_two_threads_take_turns(tmp_path):
    """numba's workqueue layer aborts the process when two threads launch parallel work at
    once; the kernels take turns (in a fresh interpreter, so a regression cannot end the
    session)."""
    script = TURNS_SCRIPT.format(tests=os.path.dirname(os.path.abspath(__file__)))
    env = {key: value for key, value in os.environ.items()
           if key not in kernels.LAYER_VARIABLES}
    env["NUMBA_NUM_THREADS"] = "2"
    done = subprocess.run([sys.executable, "-c", script], env=env, capture_output=True,
                          timeout=600)
    assert done.returncode == 0, done.stderr.decode()[-2000:]
    (tmp_path / "results.npy").write_bytes(done.stdout)
    results = np.load(tmp_path / "results.npy")
    expected = batch().final
    for result in results:
        np.testing.assert_array_equal(result, expected)


@pytest.mark.parametrize("shared", [True, False], ids=["simd", "per-robot"])
def test_the_parallel_copies_give_the_serial_copies_numbers(monkeypatch, shared):
    monkeypatch.setattr(kernel_setup, "SECONDS_PER_THREAD", float("inf"))
    serial = batch(shared).final
    monkeypatch.setattr(kernel_setup, "SECONDS_PER_THREAD", 1e-12)
    np.testing.assert_array_equal(batch(shared).final, serial)


def test_the_fleet_steps_alike_on_the_pool_and_serially(monkeypatch):
    from wmrsim.gym.fleet import Fleet, FleetConfig

    def run():
        fleet = Fleet(FleetConfig(randomize={"mass": [8.0, 12.0]}), N_ROBOTS)
        fleet.seed(np.arange(N_ROBOTS, dtype=np.uint64))
        fleet.reset()
        actions = np.random.default_rng(5).uniform(-1, 1, (10, N_ROBOTS, fleet.n_actions))
        for action in actions:
            fleet.step(action)
        return fleet.obs.copy(), fleet.reward.copy()

    monkeypatch.setattr(kernel_setup, "SECONDS_PER_THREAD", float("inf"))
    serial = run()
    monkeypatch.setattr(kernel_setup, "SECONDS_PER_THREAD", 1e-12)
    for pooled, alone in zip(run(), serial, strict=True):
        np.testing.assert_array_equal(pooled, alone)


def test_the_thread_count_follows_the_work():
    step = kernels.SECONDS_PER_THREAD
    limit = kernels.thread_limit()
    assert kernels.thread_count(0.5 * step, 10_000) == 1  # a single environment's step
    assert kernels.thread_count(2.5 * step, 10_000) == min(limit, 3)  # ceil(2.5)
    assert kernels.thread_count(1e6 * step, 10_000) == limit  # never more than numba allows
    assert kernels.thread_count(1e6 * step, 1) == 1  # nor more than the parallel items


#: In a fresh interpreter: small work (a single environment, a small batch) leaves numba's
#: thread pool unstarted; then a large batch starts it, with the layer it prints.
POOL_SCRIPT = """
import json, numba, numpy as np, gymnasium, wmrsim, wmrsim.gym
from wmrsim.sim import kernel_setup, kernels
env = gymnasium.make(wmrsim.gym.ENV_ID)
env.reset(seed=0)
for _ in range(20):
    env.step(env.action_space.sample())
wmrsim.simulate_batch(wmrsim.Robot(), n=16, wrench=[1.0, 0.0, 0.1], duration=0.1, dt=0.01)
small = kernels.layer_started()
kernel_setup.SECONDS_PER_THREAD = 1e-12  # read by thread_count
wmrsim.simulate_batch(wmrsim.Robot(), n=300, wrench=[1.0, 0.0, 0.1], duration=0.1, dt=0.01)
print(json.dumps({"small": small, "layer": numba.threading_layer(),
                  "threads": numba.config.NUMBA_NUM_THREADS}))
"""


@pytest.mark.parametrize("chosen", [None, "omp"])
def test_small_work_starts_no_pool_and_a_users_layer_is_kept(chosen):
    env = {key: value for key, value in os.environ.items()
           if key not in kernels.LAYER_VARIABLES}
    env["NUMBA_NUM_THREADS"] = "2"  # a pool to start, whatever the machine
    if chosen:
        env["NUMBA_THREADING_LAYER"] = chosen
    done = subprocess.run([sys.executable, "-c", POOL_SCRIPT], env=env, capture_output=True,
                          text=True, timeout=600)
    if chosen == "omp" and "No threading layer could be loaded" in done.stderr:
        pytest.skip("no OpenMP threading layer in this numba")
    assert done.returncode == 0, done.stderr
    found = json.loads(done.stdout.strip().splitlines()[-1])
    assert found["small"] is False  # a single environment and 16 robots: serial copies only
    if chosen:
        assert found["layer"] == chosen
    else:  # numba's "forksafe": TBB where installed, else workqueue on Linux
        assert found["layer"] in (("tbb", "workqueue") if sys.platform.startswith("linux")
                                  else ("tbb", "omp", "workqueue"))
