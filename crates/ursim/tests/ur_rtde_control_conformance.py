#!/usr/bin/env python3
"""Conformance of evade's simulated UR controller with ur_rtde's control and I/O interfaces.

PyPI's ur_rtde (1.6.5) drives the simulator exactly as it drives a robot or URSim:
RTDEControlInterface asks the dashboard (serial number, model, version, remote control…), sets
up its RTDE recipes, uploads its own control script (rtde_control.script) to the real-time
interface and commands it through RTDE input registers. Checked, with the receive interface
confirming where the arm went (1e-3 rad / 1 mm):

  connect, isProgramRunning, moveJ, moveL, getInverseKinematics, servoJ (2 s at 500 Hz),
  speedJ and speedL + speedStop, an asynchronous moveJ stopped by stopJ(a) (the stop distance matches a
  deceleration at a), reuploadScript, disconnect; RTDEIOInterface's speed slider, standard
  digital and analog outputs and input registers; and, with --collide, a moveL into the loaded cell's
  table that ends in a protective stop that ur_rtde reports as such.

Needs a simulator on the default ports (ur_rtde's interfaces always use 29999/30003/30004):

    evade sim controller --scene seed-cell --unlock-delay 0.5 &
    python3 crates/ursim/tests/ur_rtde_control_conformance.py --collide

Exit status 0 when every check passes; one line per check on stdout, failures on stderr.
"""

import argparse
import math
import re
import socket
import sys
import threading
import time

import dashboard_client
import rtde_control
import rtde_io
import rtde_receive

FAILURES = []
PASSED = []
JOINT_TOL = 1e-3
POS_TOL = 1e-3


def check(condition, what):
    if condition:
        PASSED.append(what)
        print(f"ok: {what}")
    else:
        FAILURES.append(what)
        print(f"FAIL: {what}", file=sys.stderr)
    return condition


def max_diff(a, b):
    return max(abs(x - y) for x, y in zip(a, b))


def dist3(a, b):
    return math.sqrt(sum((x - y) ** 2 for x, y in zip(a[:3], b[:3])))


def wait_for(pred, timeout=5.0):
    end = time.time() + timeout
    while time.time() < end:
        if pred():
            return True
        time.sleep(0.01)
    return pred()


def send_secondary(host, port, program):
    with socket.create_connection((host, port), timeout=5) as s:
        s.sendall(program.encode("ascii"))


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--host", default="127.0.0.1")
    parser.add_argument("--secondary-port", type=int, default=30002)
    parser.add_argument(
        "--collide",
        action="store_true",
        help="the simulator has a scene with a table under the start pose: check the protective stop",
    )
    args = parser.parse_args()

    dash = dashboard_client.DashboardClient(args.host)
    dash.connect()
    version = dash.polyscopeVersion()  # "5.11.1.108318"
    e_series = int(re.search(r"(\d+)\.\d+", version).group(1)) >= 5
    if e_series:  # ur_rtde refuses these on a CB3 (PolyScope < 5.6) without asking
        check(dash.getSerialNumber().isdigit(), f"dashboard serial number {dash.getSerialNumber()!r}")
        check(dash.getRobotModel().startswith("UR"), f"dashboard robot model {dash.getRobotModel()!r}")
        check(dash.isInRemoteControl(), "dashboard: in remote control")

    t0 = time.time()
    control = rtde_control.RTDEControlInterface(args.host)
    check(control.isConnected(), f"RTDEControlInterface connected ({time.time() - t0:.2f} s)")
    check(control.isProgramRunning(), "isProgramRunning after connect")
    receive = rtde_receive.RTDEReceiveInterface(args.host)
    io = rtde_io.RTDEIOInterface(args.host)

    # --- moveJ: near the seed cell's start, elbow bent, tool down; every motion below stays
    # clear of the seed cell's objects (base rotations toward -0.7 rad from here)
    q1 = [-0.778, -1.484, 1.995, -2.082, -1.371, 0.592]
    check(control.moveJ(q1, 1.0, 1.4), "moveJ returned True")
    check(max_diff(receive.getActualQ(), q1) < JOINT_TOL, f"moveJ arrived: {receive.getActualQ()}")
    # --- moveL (IK on the configured model)
    pose = receive.getActualTCPPose()
    up = list(pose)
    up[2] += 0.05
    check(control.moveL(up, 0.2, 1.0), "moveL returned True")
    got = receive.getActualTCPPose()
    check(dist3(got, up) < POS_TOL, f"moveL arrived: {got[:3]} vs {up[:3]}")
    # --- getInverseKinematics
    ik = control.getInverseKinematics(pose)
    check(len(ik) == 6, f"getInverseKinematics gives 6 joints: {ik}")
    check(max_diff(ik, q1) < JOINT_TOL, f"getInverseKinematics(pose at q1) is q1: {ik}")
    check(control.moveJ(q1, 1.0, 1.4), "moveJ back")
    # --- servoJ: 2 s at 500 Hz along a joint-1 ramp
    n = 1000
    for i in range(n + 1):
        t_start = control.initPeriod()
        q = list(q1)
        q[0] = q1[0] - 0.2 * i / n
        control.servoJ(q, 0.5, 0.5, 0.002, 0.1, 300)
        control.waitPeriod(t_start)
    target = list(q1)
    target[0] -= 0.2
    # hold the last target a little so the lookahead filter settles, then stop
    for _ in range(250):
        t_start = control.initPeriod()
        control.servoJ(target, 0.5, 0.5, 0.002, 0.1, 300)
        control.waitPeriod(t_start)
    control.servoStop(10.0)
    check(max_diff(receive.getActualQ(), target) < JOINT_TOL, f"servoJ tracked to {receive.getActualQ()}")
    # --- speedJ then speedStop
    before = receive.getActualQ()
    control.speedJ([-0.2, 0, 0, 0, 0, 0], 1.0, 0.0)
    time.sleep(1.0)
    moving = receive.getActualQd()
    control.speedStop(2.0)
    wait_for(lambda: max(abs(v) for v in receive.getActualQd()) < 1e-6, 3.0)
    after = receive.getActualQ()
    check(abs(moving[0] + 0.2) < 1e-3, f"speedJ reached -0.2 rad/s on joint 1: {moving[0]:.4f}")
    check(before[0] - after[0] > 0.15, f"speedJ moved joint 1 by {after[0] - before[0]:.3f} rad")
    check(max(abs(v) for v in receive.getActualQd()) < 1e-6, "speedStop stopped the arm")
    # --- speedL (tool speed in the base frame) then speedStop
    check(control.moveJ(q1, 1.0, 1.4), "moveJ back")
    before = receive.getActualTCPPose()
    control.speedL([0, 0, 0.05, 0, 0, 0], 0.5, 0.0)
    time.sleep(1.0)
    tool_speed = receive.getActualTCPSpeed()
    control.speedStop(2.0)
    wait_for(lambda: max(abs(v) for v in receive.getActualQd()) < 1e-6, 3.0)
    after = receive.getActualTCPPose()
    check(abs(tool_speed[2] - 0.05) < 2e-3, f"speedL reached 0.05 m/s upwards: {tool_speed[:3]}")
    check(dist3(after, [before[0], before[1], after[2]]) < 2e-3, f"speedL kept x, y: {after[:3]} from {before[:3]}")
    check(after[2] - before[2] > 0.04, f"speedL moved the tool up {after[2] - before[2]:.3f} m")
    # --- asynchronous moveJ, then stopJ(a): it decelerates at a
    check(control.moveJ(q1, 1.0, 1.4), "moveJ back")
    far = list(q1)
    far[0] -= 0.7
    samples = []
    sampling = [True]

    def sample():
        while sampling[0]:
            samples.append((receive.getTimestamp(), receive.getActualQ()[0], abs(receive.getActualQd()[0])))
            time.sleep(0.0005)

    sampler = threading.Thread(target=sample)
    control.moveJ(far, 0.5, 4.0, True)
    time.sleep(0.8)
    sampler.start()
    decel = 2.0
    control.stopJ(decel)
    wait_for(lambda: abs(receive.getActualQd()[0]) < 1e-6, 3.0)
    time.sleep(0.05)
    sampling[0] = False
    sampler.join()
    # the deceleration phase: from the last sample at peak speed to the first at rest
    peak = max(v for _, _, v in samples)
    i0 = max(i for i, (_, _, v) in enumerate(samples) if v >= peak - 1e-9)
    i1 = next(i for i in range(i0, len(samples)) if samples[i][2] < 1e-6)
    (t0s, q0s, _), (t1s, q1s, _) = samples[i0], samples[i1]
    measured = peak / (t1s - t0s)
    travelled = abs(q1s - q0s)
    expected = peak * peak / (2 * decel)
    check(peak > 0.2, f"the async moveJ was moving ({peak:.3f} rad/s) when stopJ came")
    check(abs(measured - decel) < 0.1 * decel, f"stopJ({decel}) decelerated at {measured:.3f} rad/s²")
    check(
        abs(travelled - expected) < 0.1 * expected,
        f"stopJ({decel}) stop distance {travelled:.4f} rad = v²/2a = {expected:.4f} rad",
    )
    check(abs(receive.getActualQd()[0]) < 1e-6, "stopJ stopped the arm")
    check(control.isProgramRunning(), "isProgramRunning after stopJ")
    # --- RTDEIOInterface
    check(io.setStandardDigitalOut(2, True), "setStandardDigitalOut(2, True)")
    check(wait_for(lambda: receive.getDigitalOutState(2)), "receive sees digital out 2 high")
    check(io.setStandardDigitalOut(2, False), "setStandardDigitalOut(2, False)")
    check(wait_for(lambda: not receive.getDigitalOutState(2)), "receive sees digital out 2 low")
    check(io.setAnalogOutputVoltage(0, 0.25), "setAnalogOutputVoltage(0, 0.25)")
    check(wait_for(lambda: receive.getStandardAnalogOutput0() == 0.25), f"receive sees analog out 0 at {receive.getStandardAnalogOutput0()}")
    check(io.setAnalogOutputCurrent(1, 0.5), "setAnalogOutputCurrent(1, 0.5)")
    check(wait_for(lambda: receive.getStandardAnalogOutput1() == 0.5), f"receive sees analog out 1 at {receive.getStandardAnalogOutput1()}")
    check(control.moveJ(q1, 1.0, 1.4), "moveJ back")
    check(io.setSpeedSlider(0.5), "setSpeedSlider(0.5)")
    check(wait_for(lambda: abs(receive.getSpeedScaling() - 0.5) < 1e-9), f"speed scaling {receive.getSpeedScaling()}")
    t = time.time()
    control.moveJ(far, 1.0, 1.0)
    slow = time.time() - t
    io.setSpeedSlider(1.0)
    t = time.time()
    control.moveJ(q1, 1.0, 1.0)
    fast = time.time() - t
    check(slow > 1.8 * fast, f"speed slider 0.5 slows moveJ down: {slow:.2f} s vs {fast:.2f} s at 1.0")
    check(io.setInputIntRegister(18, 4242), "setInputIntRegister(18, 4242)")
    check(io.setInputDoubleRegister(18, 2.5), "setInputDoubleRegister(18, 2.5)")
    time.sleep(0.05)
    send_secondary(
        args.host,
        args.secondary_port,
        "sec copy_registers():\n"
        "  write_output_integer_register(19, read_input_integer_register(18))\n"
        "  write_output_float_register(19, read_input_float_register(18))\n"
        "end\n",
    )
    check(wait_for(lambda: receive.getOutputIntRegister(19) == 4242), f"input int register 18 reached the controller ({receive.getOutputIntRegister(19)})")
    check(wait_for(lambda: receive.getOutputDoubleRegister(19) == 2.5), f"input double register 18 reached the controller ({receive.getOutputDoubleRegister(19)})")
    # --- reuploadScript
    check(control.reuploadScript(), "reuploadScript")
    check(wait_for(control.isProgramRunning), "isProgramRunning after reuploadScript")
    check(control.moveJ(q1, 1.0, 1.4), "moveJ after reuploadScript")
    # --- protective stop: moveL down into the cell's table
    if args.collide:
        pose = receive.getActualTCPPose()
        down = list(pose)
        down[2] = -0.10
        ok = control.moveL(down, 0.5, 0.25)
        check(not ok, "moveL into the table did not complete")
        check(wait_for(receive.isProtectiveStopped), "receive: isProtectiveStopped")
        check(receive.getSafetyMode() == 3, f"receive: safety mode {receive.getSafetyMode()} (3 = PROTECTIVE_STOP)")
        check("PROTECTIVE_STOP" in dash.safetystatus(), f"dashboard: {dash.safetystatus()}")
        check(not control.isProgramRunning(), "the protective stop stopped the control script")
        time.sleep(0.6)
        dash.unlockProtectiveStop()
        check(wait_for(lambda: not receive.isProtectiveStopped()), "unlock protective stop")
        check(control.reuploadScript(), "reuploadScript after the protective stop")
        check(wait_for(control.isProgramRunning), "isProgramRunning after the reupload")
        check(control.moveJ(q1, 1.0, 1.4), "moveJ away after the protective stop")
        check(max_diff(receive.getActualQ(), q1) < JOINT_TOL, "moveJ arrived after the protective stop")
    # --- disconnect
    control.stopScript()
    control.disconnect()
    check(not control.isConnected(), "disconnect")
    io.disconnect()
    receive.disconnect()
    dash.disconnect()
    print(f"ur_rtde control conformance: {len(PASSED)} passed, {len(FAILURES)} failed")
    return 1 if FAILURES else 0


if __name__ == "__main__":
    sys.exit(main())
