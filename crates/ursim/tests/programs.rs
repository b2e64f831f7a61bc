//! URScript programs on the simulated controller: motion within limits, runtime errors, the
//! seed's follower program against a PC-side server, disconnect mid-motion, collisions.

mod common;

use std::io::{Read, Write};
use std::net::TcpListener;
use std::time::Duration;

use common::*;
use evade_geometry::Scene;
use evade_ur::rtde::wire::{ClientPackage, ServerPackage, Value, encode_values};
use evade_ur::state::{RobotMode, RuntimeState, SafetyMode};
use evade_ursim::script::ScriptErrorKind;
use evade_ursim::{Config, ProgramOrigin};

fn run_to_end(
    sim: &evade_ursim::Handle,
    program: &str,
) -> Option<evade_ursim::script::ScriptError> {
    let id = sim
        .controller()
        .run_program(program, ProgramOrigin::Api)
        .expect("program starts");
    sim.controller()
        .wait_program(id, Duration::from_secs(30))
        .expect("program ends")
        .error
}

#[test]
fn movej_reaches_its_target_within_speed_and_acceleration_limits() {
    let sim = start_default();
    let c = sim.controller().clone();
    let model = c.config().model.clone();
    let target = [0.8, -1.2, 0.6, -1.4, 0.4, 0.9];
    let id = c
        .run_program(
            &format!("def p():\n  movej({target:?}, a=1.4, v=1.05)\n  textmsg(\"done\")\nend\n"),
            ProgramOrigin::Api,
        )
        .unwrap();
    // sample the arm while it moves
    let mut last = c.snapshot();
    let mut max_speed = [0.0f64; 6];
    let mut max_acc = [0.0f64; 6];
    while c.wait_program(id, Duration::from_millis(1)).is_none() {
        let s = c.snapshot();
        for j in 0..6 {
            max_speed[j] = max_speed[j].max(s.joints.qd[j].abs());
            max_acc[j] = max_acc[j].max(s.joints.qdd[j].abs());
        }
        last = s;
    }
    let _ = last;
    let end = c.snapshot();
    for j in 0..6 {
        assert!(
            (end.joints.q[j] - target[j]).abs() < 1e-9,
            "joint {j}: {} vs {}",
            end.joints.q[j],
            target[j]
        );
        assert!(
            max_speed[j] <= model.max_speed[j].min(1.05) + 1e-9,
            "joint {j} speed {}",
            max_speed[j]
        );
        assert!(
            max_acc[j] <= model.acceleration[j] + 1e-6,
            "joint {j} acceleration {}",
            max_acc[j]
        );
    }
    assert!(
        max_speed.iter().any(|v| *v > 0.5),
        "the arm moved: {max_speed:?}"
    );
    assert!(c.log().iter().any(|l| l.text == "done"));
    assert_eq!(c.collisions(), 0);
    sim.stop();
}

#[test]
fn runtime_and_compile_errors_name_line_and_construct() {
    let sim = start_default();
    let check = |program: &str, kind: ScriptErrorKind, line: usize, needle: &str| {
        let e = run_to_end(&sim, program).unwrap_or_else(|| panic!("{program:?} should fail"));
        assert_eq!(e.kind, kind, "{program:?}: {e}");
        assert_eq!(e.line, line, "{program:?}: {e}");
        assert!(e.to_string().contains(needle), "{program:?}: {e}");
    };
    check(
        "def p():\n  x = 1\n  set_digital_out(1, True)\nend\n",
        ScriptErrorKind::Runtime,
        3,
        "set_digital_out",
    );
    check(
        "def p():\n  x = [1, 2]\n  y = x[5]\nend\n",
        ScriptErrorKind::Runtime,
        3,
        "out of range",
    );
    check(
        "def p():\n  y = z + 1\nend\n",
        ScriptErrorKind::Runtime,
        2,
        "`z` is not defined",
    );
    check(
        "def p():\n  movej([0, 0, 0, 0, 0, 9])\nend\n",
        ScriptErrorKind::Runtime,
        2,
        "joint 6",
    );
    check(
        "def p():\n  if True\n  end\nend\n",
        ScriptErrorKind::Compile,
        2,
        "`:`",
    );
    check(
        "def p():\n  while True:\n    x = 1\n  end\nend\n",
        ScriptErrorKind::Runtime,
        2,
        "infinite loop",
    );
    check(
        "x = 1 / 0\n",
        ScriptErrorKind::Runtime,
        1,
        "division by zero",
    );
    check(
        "def p():\n  t = run worker()\nend\n",
        ScriptErrorKind::Runtime,
        2,
        "`worker` is not a thread",
    );
    // an unsupported function in a thread ends the program, naming function and line
    check(
        "def p():\n  thread t():\n    sync()\n    force_mode(p[0,0,0,0,0,0], [0,0,1,0,0,0], [0,0,5,0,0,0], 2, [0.1,0.1,0.1,0.1,0.1,0.1])\n  end\n  h = run t()\n  while True:\n    sync()\n  end\nend\n",
        ScriptErrorKind::Runtime,
        4,
        "`force_mode()` is not defined",
    );
    // a correct program with functions, globals, lists, poses, strings, elif
    let ok = run_to_end(
        &sim,
        "def p():\n  global n = 0\n  def f(a, b):\n    return a * 10 + b\n  end\n  while n < 5:\n    n = n + 1\n  end\n  \
         if f(n, 2) == 52 and not False:\n    write_output_integer_register(0, f(n, 2))\n  elif n == 3:\n    halt\n  else:\n    x = 1 / 0\n  end\n  \
         pose = p[0.1, 0.2, 0.3, 0, 0, 0]\n  write_output_float_register(0, pose[2] + pose.x)\n  textmsg(\"n = \", str_cat(\"\", n))\n  sync()\n  sleep(0.01)\nend\n",
    );
    assert_eq!(ok, None);
    use evade_ursim::registers::{RegisterId, RegisterValue};
    assert_eq!(
        sim.controller().register(RegisterId::OutputInt(0)),
        Some(RegisterValue::Int(52))
    );
    assert_eq!(
        sim.controller().register(RegisterId::OutputDouble(0)),
        Some(RegisterValue::Double(0.4))
    );
    sim.stop();
}

/// The seed's follower program (thesis §4.4 and figure 26, transcribed): connect to the PC,
/// read the mode, then follow waypoints sent as ASCII lists, sending back the actual joints.
const FOLLOWER: &str = r#"def follower():
  socket_1 = socket_open("127.0.0.1", PORT, "socket_1")
  while socket_1 == False:
    socket_1 = socket_open("127.0.0.1", PORT, "socket_1")
    sleep(0.1)
  end
  modo = socket_read_ascii_float(1, "socket_1")
  if modo[0] == 1 and modo[1] == 1:
    while True:
      receive = socket_read_ascii_float(6, "socket_1")
      if receive[0] == 6:
        qi = [receive[1], receive[2], receive[3], receive[4], receive[5], receive[6]]
        movej(qi, a=1.4, v=1.05)
        socket_send_string(get_actual_joint_positions(), "socket_1")
      else:
        break
      end
    end
  elif modo[1] == 2:
    movej([0, -1.57, 0, -1.57, 0, 0])
    socket_send_string(get_actual_joint_positions(), "socket_1")
  end
  socket_close("socket_1")
end
"#;

fn read_list(s: &mut std::net::TcpStream) -> Vec<f64> {
    let mut buf = Vec::new();
    let mut byte = [0u8; 1];
    while !buf.ends_with(b"]") {
        s.read_exact(&mut byte).expect("robot reply");
        buf.push(byte[0]);
    }
    let text = String::from_utf8(buf).unwrap();
    text.trim_start_matches('[')
        .trim_end_matches(']')
        .split(',')
        .map(|x| x.trim().parse().unwrap())
        .collect()
}

#[test]
fn the_seeds_follower_program_follows_a_pc_side_server() {
    let sim = start_default();
    let pc = TcpListener::bind("127.0.0.1:0").unwrap();
    let port = pc.local_addr().unwrap().port();
    let id = sim
        .controller()
        .run_program(
            &FOLLOWER.replace("PORT", &port.to_string()),
            ProgramOrigin::Api,
        )
        .unwrap();
    let (mut robot, _) = pc.accept().unwrap();
    robot.set_read_timeout(Some(TIMEOUT)).unwrap();
    robot.write_all(b"[1]").unwrap();
    let path = [
        [0.2, -1.5, 0.1, -1.5, 0.1, 0.0],
        [0.4, -1.4, 0.2, -1.5, 0.2, 0.1],
        [0.5, -1.3, 0.3, -1.4, 0.2, 0.2],
    ];
    for q in path {
        let msg = format!(
            "[{}]",
            q.iter()
                .map(|x| x.to_string())
                .collect::<Vec<_>>()
                .join(", ")
        );
        robot.write_all(msg.as_bytes()).unwrap();
        let actual = read_list(&mut robot);
        assert_eq!(actual.len(), 6);
        for j in 0..6 {
            // the seed's check: within ±0.9 rad; the simulator lands exactly
            assert!(
                (actual[j] - q[j]).abs() < 1e-9,
                "joint {j}: {} vs {}",
                actual[j],
                q[j]
            );
        }
    }
    drop(robot);
    let outcome = sim
        .controller()
        .wait_program(id, TIMEOUT)
        .expect("program ends when the PC hangs up");
    assert_eq!(outcome.error, None);
    sim.stop();
}

#[test]
fn an_rtde_client_that_disconnects_mid_motion_stops_the_arm_and_can_reconnect() {
    let sim = start_default();
    let c = sim.controller().clone();
    let program = "def servo():\n  while True:\n    q = [read_input_float_register(24), read_input_float_register(25), read_input_float_register(26), read_input_float_register(27), read_input_float_register(28), read_input_float_register(29)]\n    servoj(q, t=0.002, lookahead_time=0.1, gain=300)\n  end\nend\n";
    for round in 0..2 {
        let q0 = c.snapshot().joints.q;
        let mut r = Rtde::connect(sim.ports().rtde);
        r.negotiate_v2();
        let names: Vec<String> = (24..30)
            .map(|n| format!("input_double_register_{n}"))
            .collect();
        r.send(&ClientPackage::SetupInputs { variables: names });
        let ServerPackage::SetupInputs { recipe_id, .. } = r.recv_reply() else {
            panic!()
        };
        assert_ne!(recipe_id, 0, "round {round}: registers free again");
        let send_q = |r: &mut Rtde, q: [f64; 6]| {
            r.send(&ClientPackage::Data {
                recipe_id,
                values: encode_values(&q.map(Value::Double)),
            });
        };
        send_q(&mut r, q0);
        std::thread::sleep(Duration::from_millis(20));
        let id = c.run_program(program, ProgramOrigin::Api).unwrap();
        // stream a target moving joint 1 at 0.6 rad/s for 0.4 s
        for k in 0..100 {
            let mut q = q0;
            q[0] += 0.6 * 0.004 * k as f64;
            send_q(&mut r, q);
            std::thread::sleep(Duration::from_millis(4));
        }
        let moving = c.snapshot().joints.qd[0];
        assert!(
            moving > 0.1,
            "round {round}: the arm follows ({moving} rad/s)"
        );
        drop(r);
        let outcome = c.wait_program(id, TIMEOUT).expect("the program stops");
        assert!(
            outcome
                .error
                .is_some_and(|e| e.kind == ScriptErrorKind::Stopped)
        );
        assert!(
            c.wait_until(TIMEOUT, |s| s.snapshot.joints.qd.iter().all(|v| *v == 0.0)),
            "the arm comes to rest"
        );
        let rest = c.snapshot().joints.q[0];
        std::thread::sleep(Duration::from_millis(50));
        assert_eq!(c.snapshot().joints.q[0], rest, "and stays");
    }
    sim.stop();
}

#[test]
fn collision_with_a_scene_object_is_a_protective_stop_until_unlocked() {
    let scene = Scene::seed_cell();
    let start_q = scene.start.expect("seed cell has a start");
    let goal = scene.goal.expect("seed cell has a goal");
    let sim = start(Config::for_tests().with_scene(scene));
    let c = sim.controller().clone();
    assert_eq!(c.snapshot().joints.q, start_q);
    let e = run_to_end(
        &sim,
        &format!("def p():\n  movej({goal:?}, a=1.4, v=1.05)\nend\n"),
    )
    .expect("stopped");
    assert_eq!(e.kind, ScriptErrorKind::Stopped);
    assert!(e.message.contains("collision"), "{e}");
    assert_eq!(c.collisions(), 1);
    let s = c.status();
    assert_eq!(s.snapshot.safety_mode, SafetyMode::ProtectiveStop);
    assert!(
        s.last_collision
            .is_some_and(|col| col.description.contains("object"))
    );
    assert!(
        c.log()
            .iter()
            .any(|l| l.source == "safety" && l.text.contains("protective stop"))
    );
    // programs are refused until unlocked; unlocking too early is refused
    assert!(c.run_program("textmsg(1)\n", ProgramOrigin::Api).is_err());
    let (mut d, _) = Dashboard::connect(sim.ports().dashboard);
    assert_eq!(d.ask("safetymode"), "Safetymode: PROTECTIVE_STOP");
    assert_eq!(
        d.ask("unlock protective stop"),
        evade_ur::dashboard::wire::CANNOT_UNLOCK_YET
    );
    assert!(
        c.wait_until(TIMEOUT, |s| s.snapshot.time > 0.0) && {
            std::thread::sleep(Duration::from_millis(300));
            true
        }
    );
    assert_eq!(d.ask("unlock protective stop"), "Protective stop releasing");
    assert_eq!(d.ask("safetymode"), "Safetymode: NORMAL");
    // back to the start: allowed again, still one collision
    assert_eq!(
        run_to_end(&sim, &format!("def back():\n  movej({start_q:?})\nend\n")),
        None
    );
    assert_eq!(c.collisions(), 1);
    sim.stop();
}

#[test]
fn emergency_stop_stops_the_program_and_powers_off() {
    let sim = start_default();
    let c = sim.controller().clone();
    let id = c
        .run_program(
            "def p():\n  movej([1.5, -1.0, 0.5, -1.0, 0.5, 0.5], v=0.3)\nend\n",
            ProgramOrigin::Api,
        )
        .unwrap();
    std::thread::sleep(Duration::from_millis(100));
    c.emergency_stop(SafetyMode::RobotEmergencyStop);
    let outcome = c.wait_program(id, TIMEOUT).unwrap();
    assert!(
        outcome
            .error
            .is_some_and(|e| e.kind == ScriptErrorKind::Stopped)
    );
    let s = c.snapshot();
    assert_eq!(
        (s.robot_mode, s.safety_mode, s.runtime_state),
        (
            RobotMode::PowerOff,
            SafetyMode::RobotEmergencyStop,
            RuntimeState::Stopped
        )
    );
    assert!(c.power_on().is_err());
    c.release_emergency_stop();
    c.power_on().unwrap();
    c.brake_release().unwrap();
    assert!(c.wait_until(TIMEOUT, |s| s.snapshot.robot_mode == RobotMode::Running));
    sim.stop();
}

#[test]
fn programs_arrive_over_the_primary_and_secondary_interfaces() {
    let sim = start_default();
    let c = sim.controller().clone();
    send_program(
        sim.ports().primary,
        "def prim():\n  write_output_integer_register(1, 7)\nend\n",
    );
    assert!(c.wait_until(
        TIMEOUT,
        |_| c.register(evade_ursim::registers::RegisterId::OutputInt(1))
            == Some(evade_ursim::registers::RegisterValue::Int(7))
    ));
    send_program(
        sim.ports().secondary,
        "write_output_integer_register(2, 9)\n",
    );
    assert!(c.wait_until(
        TIMEOUT,
        |_| c.register(evade_ursim::registers::RegisterId::OutputInt(2))
            == Some(evade_ursim::registers::RegisterValue::Int(9))
    ));
    // a secondary program runs beside a running main program and may not move the arm
    let main = c
        .run_program("def main():\n  sleep(5)\nend\n", ProgramOrigin::Api)
        .unwrap();
    send_program(
        sim.ports().secondary,
        "sec side():\n  write_output_integer_register(4, 13)\nend\n",
    );
    assert!(c.wait_until(
        TIMEOUT,
        |_| c.register(evade_ursim::registers::RegisterId::OutputInt(4))
            == Some(evade_ursim::registers::RegisterValue::Int(13))
    ));
    let e = c
        .run_secondary("sec bad():\n  movej([0, 0, 0, 0, 0, 0])\nend\n")
        .unwrap_err();
    assert!(e.to_string().contains("secondary"), "{e}");
    assert_eq!(
        c.snapshot().runtime_state,
        RuntimeState::Playing,
        "the main program still runs"
    );
    assert!(c.stop_program("test"));
    assert!(c.wait_program(main, TIMEOUT).is_some());
    // garbage on both ports: no panic, the ports still serve
    for addr in [sim.ports().primary, sim.ports().secondary] {
        let mut s = connect(addr);
        let _ = s.write_all(&[0xff, 0x00, b'\n', b'd', b'e', b'f', b'\n']);
        let _ = s.write_all(&vec![b'x'; 2 << 20]);
        // the server closes an oversized program's connection: wait for that, so that the
        // garbage's units have all been handled before the next program is sent
        s.set_read_timeout(Some(TIMEOUT)).unwrap();
        let mut sink = [0u8; 256];
        while matches!(s.read(&mut sink), Ok(n) if n > 0) {}
    }
    send_program(
        sim.ports().primary,
        "write_output_integer_register(3, 11)\n",
    );
    assert!(c.wait_until(
        TIMEOUT,
        |_| c.register(evade_ursim::registers::RegisterId::OutputInt(3))
            == Some(evade_ursim::registers::RegisterValue::Int(11))
    ));
    sim.stop();
}

#[test]
fn threads_share_globals_run_on_the_clock_and_are_killed() {
    let sim = start_default();
    let c = sim.controller().clone();
    // a thread counts ticks into a global; the main program waits for it, kills it, and
    // reports through registers that the count stopped and that killing `0` is nothing
    let program = "def p():\n  global n = 0\n  thread counter():\n    while True:\n      enter_critical\n      n = n + 1\n      exit_critical\n      sync()\n    end\n  end\n  \
                   global h = run counter()\n  while n < 50:\n    sync()\n  end\n  kill h\n  z = 0\n  kill z\n  m = n\n  sleep(0.1)\n  \
                   write_output_integer_register(0, n - m)\n  write_output_integer_register(1, h)\n  write_output_integer_register(2, m)\nend\n";
    assert_eq!(run_to_end(&sim, program), None);
    use evade_ursim::registers::{RegisterId, RegisterValue};
    assert_eq!(
        c.register(RegisterId::OutputInt(0)),
        Some(RegisterValue::Int(0)),
        "the killed thread stopped counting"
    );
    assert_eq!(
        c.register(RegisterId::OutputInt(1)),
        Some(RegisterValue::Int(1))
    );
    match c.register(RegisterId::OutputInt(2)) {
        Some(RegisterValue::Int(m)) => assert!((50..60).contains(&m), "count {m}"),
        other => panic!("register 2: {other:?}"),
    }
    // a thread that moves the arm while the main program feeds its target (ur_rtde's servo
    // thread pattern); the program's end kills the thread
    let start = c.snapshot().joints.q;
    let mut target = start;
    target[0] += 0.3;
    let program = format!(
        "def p():\n  global goal = get_actual_joint_positions()\n  thread servo():\n    while True:\n      servoj(goal, t=0.002, lookahead_time=0.1, gain=300)\n    end\n  end\n  \
         s = run servo()\n  goal = {target:?}\n  sleep(2.0)\nend\n"
    );
    assert_eq!(run_to_end(&sim, &program), None);
    let q = c.snapshot().joints.q;
    assert!(
        (0..6).all(|j| (q[j] - target[j]).abs() < 1e-3),
        "the servo thread moved the arm: {q:?}"
    );
    sim.stop();
}

#[test]
fn digital_outputs_and_the_speed_slider() {
    let sim = start_default();
    let c = sim.controller().clone();
    let program = "def p():\n  set_standard_digital_out(3, True)\n  set_tool_digital_out(1, True)\n  \
                   if get_standard_digital_out(3) and not get_standard_digital_out(2):\n    write_output_integer_register(0, 1)\n  end\nend\n";
    assert_eq!(run_to_end(&sim, program), None);
    let expected = (1u64 << 3) | (1 << 17);
    assert!(
        c.wait_until(TIMEOUT, |s| s.snapshot.digital_outputs == expected),
        "outputs {:#x}",
        c.snapshot().digital_outputs
    );
    use evade_ursim::registers::{RegisterId, RegisterValue};
    assert_eq!(
        c.register(RegisterId::OutputInt(0)),
        Some(RegisterValue::Int(1))
    );
    let err = run_to_end(&sim, "def p():\n  set_tool_digital_out(2, True)\nend\n").unwrap();
    assert!(
        err.to_string().contains("set_tool_digital_out: output 2"),
        "{err}"
    );
    // at half speed a movej takes twice the controller time
    let timed = |sim: &evade_ursim::Handle, target: f64| {
        let t0 = sim.controller().snapshot().time;
        let p =
            format!("def p():\n  movej([{target}, -1.57, 0, -1.57, 0, 0], a=1.0, v=1.0)\nend\n");
        assert_eq!(run_to_end(sim, &p), None);
        sim.controller().snapshot().time - t0
    };
    let full = timed(&sim, 0.5);
    c.set_speed_fraction(0.5);
    let half = timed(&sim, 0.0);
    assert!(
        (half / full - 2.0).abs() < 0.1,
        "{half} s at 0.5 vs {full} s at 1.0"
    );
    sim.stop();
}

#[test]
fn pose_arithmetic_safety_limits_and_speedl() {
    use evade_ursim::registers::{RegisterId, RegisterValue};
    let sim = start_default();
    let c = sim.controller().clone();
    let program = "def p():\n  a = pose_add(p[0.1, 0, 0, 0, 0, 0], p[0, 0.2, 0, 0, 0, 0])\n  \
                   b = pose_sub(p[0.3, 0, 0, 0, 0, 0], p[0.1, 0, 0, 0, 0, 0])\n  \
                   write_output_float_register(0, a[1])\n  write_output_float_register(1, b[0])\n  \
                   if not is_within_safety_limits([0, 0, 0, 0, 0, 9]) and is_within_safety_limits([0, -1.57, 0, -1.57, 0, 0]):\n    \
                   write_output_integer_register(0, 1)\n  end\n  \
                   if not get_inverse_kin_has_solution(p[5, 0, 0, 0, 0, 0]):\n    write_output_integer_register(1, 1)\n  end\n  \
                   force_mode_set_damping(0.5)\n  force_mode_set_gain_scaling(1.0)\nend\n";
    assert_eq!(run_to_end(&sim, program), None);
    let float = |i| match c.register(RegisterId::OutputDouble(i)) {
        Some(RegisterValue::Double(v)) => v,
        other => panic!("register {i}: {other:?}"),
    };
    assert!((float(0) - 0.2).abs() < 1e-12 && (float(1) - 0.2).abs() < 1e-12);
    assert_eq!(
        c.register(RegisterId::OutputInt(0)),
        Some(RegisterValue::Int(1))
    );
    assert_eq!(
        c.register(RegisterId::OutputInt(1)),
        Some(RegisterValue::Int(1))
    );
    let err = run_to_end(
        &sim,
        "def p():\n  x = 1\n  force_mode_set_damping(2)\nend\n",
    )
    .unwrap();
    assert_eq!(err.line, 3);
    assert!(err.to_string().contains("force_mode_set_damping"), "{err}");
    // speedl: the tool rises at the commanded speed, x and y stay
    let program = "def p():\n  movej([-0.778, -1.484, 1.995, -2.082, -1.371, 0.592], a=1.4, v=1.05)\n  \
                   p0 = get_actual_tcp_pose()\n  speedl([0, 0, 0.05, 0, 0, 0], 0.5, 1.0)\n  stopl(2)\n  \
                   p1 = get_actual_tcp_pose()\n  write_output_float_register(2, p1[2] - p0[2])\n  \
                   write_output_float_register(3, point_dist(p[p0[0], p0[1], 0, 0, 0, 0], p[p1[0], p1[1], 0, 0, 0, 0]))\nend\n";
    assert_eq!(run_to_end(&sim, program), None);
    let (rise, drift) = (float(2), float(3));
    // 1 s at 0.05 m/s after a 0.1 s ramp, then the stop: about 5 cm
    assert!((0.04..0.06).contains(&rise), "rise {rise} m");
    assert!(drift < 2e-3, "drift {drift} m");
    sim.stop();
}

/// evade's servoj streaming loop obeys no command until it sees its own hold: a finish left in
/// the command register by an earlier stop (whose RTDE package may be applied after the new
/// program arrives on the script socket) does not end it.
#[test]
fn the_servoj_loop_starts_only_on_its_own_hold() {
    use evade_ur::script::{
        ServojLayout, ServojParams, servoj_command, servoj_program, servoj_status,
    };
    use evade_ursim::registers::{RegisterId, RegisterValue};
    let sim = start_default();
    let c = sim.controller().clone();
    let int = |v: i32| RegisterValue::Int(v);
    // What an earlier stop leaves: FINISH for the loop before.
    c.set_register(RegisterId::InputInt(0), int(servoj_command::FINISH));
    c.set_register(RegisterId::InputInt(1), int(0));
    let token = 4242;
    let program = servoj_program(
        "evade_servo",
        &ServojLayout { base: 0 },
        &ServojParams::default(),
        token,
    );
    let id = c
        .run_program(&program, ProgramOrigin::Api)
        .expect("program starts");
    // A hold of another loop is not this loop's either.
    std::thread::sleep(Duration::from_millis(60));
    c.set_register(RegisterId::InputInt(0), int(servoj_command::HOLD));
    std::thread::sleep(Duration::from_millis(60));
    assert_eq!(
        c.snapshot().runtime_state,
        RuntimeState::Playing,
        "the loop ended on a stale command"
    );
    assert_ne!(
        c.register(RegisterId::OutputInt(1)),
        Some(int(token)),
        "running before its hold"
    );
    // Its own hold: running, token written.
    c.set_register(RegisterId::InputInt(1), int(token));
    let deadline = std::time::Instant::now() + Duration::from_secs(5);
    while c.register(RegisterId::OutputInt(0)) != Some(int(servoj_status::RUNNING)) {
        assert!(
            std::time::Instant::now() < deadline,
            "never reported running"
        );
        std::thread::sleep(Duration::from_millis(2));
    }
    assert_eq!(c.register(RegisterId::OutputInt(1)), Some(int(token)));
    // From now on a finish ends it.
    c.set_register(RegisterId::InputInt(0), int(servoj_command::FINISH));
    let outcome = c
        .wait_program(id, Duration::from_secs(10))
        .expect("program ends");
    assert!(outcome.error.is_none(), "{:?}", outcome.error);
    assert_eq!(
        c.register(RegisterId::OutputInt(0)),
        Some(int(servoj_status::FINISHED))
    );
}
