"""The reference of `hybridpos bench graph`: a bare ring of four rclpy processes passing one small message.

    python -m hybridpos.bench.chain_reference INDEX DURATION_S   (one process of the ring; `bench_chain` starts four)

Process i subscribes to /chain_i and publishes each message it gets on /chain_(i+1) mod 4, unchanged;
process 0 sends step k + 1 when step k has come round. Each process spins rclpy's EventsExecutor, the
message is a rosgraph_msgs/Clock (8 bytes of data), the QoS is rclpy's default (reliable, volatile, keep
last 10), the environment is a run's own (private ROS_DOMAIN_ID, loopback DDS profile). So steps/s is what
rclpy and DDS allow for four hops between four processes on this machine, no work done; the lockstep
graph needs more hops per cycle (sim → compensator → sim on its critical path, the rest beside it), so
the ratio of its cycles/s to these steps/s says what our own code costs.
"""

from __future__ import annotations

import contextlib
import json
import subprocess
import sys
import time
from typing import Any

RING = 4
WARMUP_STEPS = 200
KICK_PERIOD_S = 0.1
STOP_WAIT_S = 5.0  # then a ring process that has not ended on SIGTERM is killed


def _ring_process(index: int, duration_s: float) -> None:
    """One process of the ring; process 0 prints {"steps", "wall_s"} as JSON and exits, the others run until
    they are stopped."""
    import rclpy
    from rclpy.executors import ExternalShutdownException
    from rclpy.experimental import EventsExecutor
    from rclpy.task import Future
    from rosgraph_msgs.msg import Clock

    rclpy.init()
    node = rclpy.create_node(f"chain_{index}")
    pub = node.create_publisher(Clock, f"/chain_{(index + 1) % RING}", 10)
    done = Future()
    if index == 0:
        state: dict[str, Any] = {"next": 0, "t0": None, "k0": 0}

        def send(k: int) -> None:
            msg = Clock()
            msg.clock.sec = k
            pub.publish(msg)

        def on_message(msg: Clock) -> None:
            k = msg.clock.sec
            if k != state["next"] or done.done():
                return  # a repeated kick
            state["next"] = k + 1
            if k == WARMUP_STEPS:
                state["t0"], state["k0"], state["cpu0"] = time.perf_counter(), k, time.process_time()
            elif state["t0"] is not None and time.perf_counter() - state["t0"] >= duration_s:
                done.set_result({"steps": k - state["k0"], "wall_s": time.perf_counter() - state["t0"],
                                 "cpu_s": time.process_time() - state["cpu0"]})
                return
            send(k + 1)

        kick = node.create_timer(KICK_PERIOD_S, lambda: send(0) if state["next"] == 0 else kick.cancel())
    else:
        def on_message(msg: Clock) -> None:
            pub.publish(msg)

    node.create_subscription(Clock, f"/chain_{index}", on_message, 10)
    executor = EventsExecutor()
    executor.add_node(node)
    with contextlib.suppress(KeyboardInterrupt, ExternalShutdownException):
        while rclpy.ok() and not done.done():
            executor.spin_until_future_complete(done, timeout_sec=0.2)
    if done.done():
        print(json.dumps(done.result()), flush=True)
    node.destroy_node()
    rclpy.try_shutdown()


def bench_chain(duration_s: float = 3.0, timeout_s: float = 60.0) -> dict[str, Any]:
    """Steps/s of the four-process ring and the CPU µs per step of process 0 (receive and publish)."""
    from hybridpos.launcher import DomainLease, private_environment

    lease = DomainLease()
    env = private_environment(lease.domain_id)
    procs = [subprocess.Popen([sys.executable, "-m", __name__, str(i), str(duration_s)], env=env,
                              stdout=subprocess.PIPE if i == 0 else subprocess.DEVNULL, stdin=subprocess.DEVNULL)
             for i in range(RING)]
    try:
        out, _ = procs[0].communicate(timeout=timeout_s)
    finally:
        for p in procs[1:]:
            p.terminate()
        for p in procs:
            try:
                p.wait(timeout=STOP_WAIT_S)
            except subprocess.TimeoutExpired:  # seen once: a ring process hung in its shutdown after SIGTERM
                p.kill()
                p.wait()
        lease.release()
    if procs[0].returncode != 0 or not out.strip():
        raise RuntimeError(f"chain reference process 0 exited with code {procs[0].returncode}")
    result = json.loads(out)
    steps = result["steps"]
    return {"processes": RING, "message": "rosgraph_msgs/Clock", "executor": "events", "steps": steps,
            "wall_s": round(result["wall_s"], 3), "steps_per_s": round(steps / result["wall_s"], 1),
            "cpu_us_per_step_one_process": round(1e6 * result["cpu_s"] / steps, 1)}


if __name__ == "__main__":
    _ring_process(int(sys.argv[1]), float(sys.argv[2]))
