//! Dashboard server on loopback: greeting, the real reply strings, the power-on state machine.

mod common;

use std::io::Write;
use std::time::Duration;

use common::*;
use evade_ur::state::RobotMode;
use evade_ursim::Config;

#[test]
fn replies_are_the_controllers_strings() {
    let dir = std::env::temp_dir().join(format!("ursim-dash-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(dir.join("wave.script"), "def wave():\n  sleep(0.2)\nend\n").unwrap();
    let sim = start(Config {
        start_running: false,
        program_dir: Some(dir.clone()),
        ..Config::for_tests()
    });
    let c = sim.controller().clone();
    let (mut d, greeting) = Dashboard::connect(sim.ports().dashboard);
    assert_eq!(greeting, "Connected: Universal Robots Dashboard Server");
    let check = |d: &mut Dashboard, cmd: &str, expected: &str| {
        assert_eq!(d.ask(cmd), expected, "reply to {cmd:?}")
    };
    check(&mut d, "robotmode", "Robotmode: POWER_OFF");
    check(&mut d, "safetymode", "Safetymode: NORMAL");
    check(&mut d, "safetystatus", "Safetystatus: NORMAL");
    check(
        &mut d,
        "PolyscopeVersion",
        "URSoftware 5.11.1.108318 (Simulated)",
    );
    check(&mut d, "is in remote control", "true");
    check(&mut d, "get serial number", "20210300001");
    check(&mut d, "get robot model", "UR3");
    check(&mut d, "version", "URSoftware 5.11.1.108318 (Simulated)");
    check(&mut d, "get operational mode", "NONE");
    check(&mut d, "close safety popup", "closing safety popup");
    check(&mut d, "running", "Program running: false");
    check(&mut d, "programState", "STOPPED <unnamed>");
    check(&mut d, "get loaded program", "No program loaded");
    check(&mut d, "play", "Failed to execute: play");
    check(&mut d, "pause", "Failed to execute: pause");
    check(&mut d, "load missing.urp", "File not found: missing.urp");
    check(
        &mut d,
        "load ../etc/passwd",
        "File not found: ../etc/passwd",
    );
    check(&mut d, "load wave.script", "Loading program: wave.script");
    check(&mut d, "get loaded program", "Loaded program: wave.script");
    check(&mut d, "play", "Failed to execute: play");
    check(&mut d, "power on", "Powering on");
    assert!(c.wait_until(TIMEOUT, |s| s.snapshot.robot_mode == RobotMode::Idle));
    check(&mut d, "robotmode", "Robotmode: IDLE");
    check(&mut d, "brake release", "Brake releasing");
    assert!(c.wait_until(TIMEOUT, |s| s.snapshot.robot_mode == RobotMode::Running));
    check(&mut d, "robotmode", "Robotmode: RUNNING");
    check(&mut d, "play", "Starting program");
    check(&mut d, "programState", "PLAYING wave.script");
    check(&mut d, "running", "Program running: true");
    check(&mut d, "pause", "Pausing program");
    std::thread::sleep(Duration::from_millis(30));
    check(&mut d, "programState", "PAUSED wave.script");
    check(&mut d, "play", "Starting program");
    check(&mut d, "stop", "Stopped");
    check(
        &mut d,
        "unlock protective stop",
        "Protective stop releasing",
    );
    check(&mut d, "close safety popup", "closing safety popup");
    check(&mut d, "popup hello", "showing popup");
    check(&mut d, "close popup", "closing popup");
    check(&mut d, "addToLog a line", "Added log message");
    check(&mut d, "isProgramSaved", "true wave.script");
    check(&mut d, "restart safety", "Restarting safety");
    check(&mut d, "make coffee", "could not understand: 'make coffee'");
    check(&mut d, "power off", "Powering off");
    check(&mut d, "robotmode", "Robotmode: POWER_OFF");
    check(&mut d, "quit", "Disconnected");
    assert!(c.log().iter().any(|l| l.text == "a line"));
    sim.stop();
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn garbage_and_long_lines_close_only_that_connection() {
    let sim = start_default();
    let addr = sim.ports().dashboard;
    let (mut d, _) = Dashboard::connect(addr);
    d.writer.write_all(&[0xff, 0xfe, b'\n']).unwrap();
    let _ = d.writer.write_all(&vec![b'a'; 100_000]);
    let (mut d2, _) = Dashboard::connect(addr);
    assert_eq!(d2.ask("robotmode"), "Robotmode: RUNNING");
    // connection limit: more clients than allowed are refused, the server stays up
    let sim2 = start(Config {
        max_connections: 2,
        ..Config::for_tests()
    });
    let a = Dashboard::connect(sim2.ports().dashboard);
    let b = Dashboard::connect(sim2.ports().dashboard);
    let mut third = connect(sim2.ports().dashboard);
    let mut buf = [0u8; 64];
    let n = std::io::Read::read(&mut third, &mut buf).unwrap_or(0);
    assert_eq!(n, 0, "third connection closed without a greeting");
    drop((a, b));
    assert!(sim2.controller().wait_until(TIMEOUT, |_| {
        let mut s = connect(sim2.ports().dashboard);
        let mut g = [0u8; 8];
        std::io::Read::read(&mut s, &mut g).unwrap_or(0) > 0
    }));
    sim.stop();
    sim2.stop();
}

#[test]
fn a_cb3_answers_as_a_cb3() {
    let sim = start(Config::for_tests().with_rate(125.0));
    let (mut d, _) = Dashboard::connect(sim.ports().dashboard);
    assert_eq!(
        d.ask("PolyscopeVersion"),
        "URSoftware 3.15.7.106331 (Simulated)"
    );
    assert_eq!(d.ask("get serial number"), "20170300001");
    assert_eq!(
        d.ask("is in remote control"),
        "could not understand: 'is in remote control'"
    );
    assert_eq!(
        d.ask("get operational mode"),
        "could not understand: 'get operational mode'"
    );
    sim.stop();
}
