//! The dashboard server (port 29999): newline-terminated text commands answered with the
//! controller's own reply strings (`evade_ur::dashboard::wire`'s `Command` and `Reply`).
//!
//! The replies follow the configured software version: e-Series 5.x (the default, 500 Hz:
//! `Robotmode: RUNNING`, `Safetystatus: NORMAL`, `is in remote control` → `true`,
//! `get operational mode` → `NONE`, i.e. no operational-mode password set) or CB3 3.15
//! (125 Hz), where `is in remote control` and `get operational mode` do not exist and are
//! answered `could not understand: '…'` as a CB3 does. `get serial number` is a simulated
//! 11-digit number in the controller's format (year, model code, sequence), `get robot model`
//! the model family as the controller prints it (`UR3` for a UR3 and a UR3e).

use std::io::{BufReader, Write};
use std::net::TcpStream;

use evade_ur::dashboard::wire::{
    Command, GREETING, PolyscopeVersion, ProgramState, Reply, read_line_bounded,
};
use evade_ur::state::RuntimeState;

use crate::SimError;
use crate::controller::Controller;

/// Serve one dashboard client.
pub(crate) fn serve(controller: Controller, stream: TcpStream) -> std::io::Result<()> {
    let mut writer = stream.try_clone()?;
    writer.write_all(format!("{GREETING}\n").as_bytes())?;
    let mut reader = BufReader::new(stream);
    loop {
        let line = match read_line_bounded(&mut reader) {
            Ok(Some(l)) => l,
            Ok(None) => return Ok(()),
            Err(e) => {
                // an over-long or non-UTF-8 line cannot be answered line by line: close
                let _ = writer.write_all(b"could not understand: '<invalid line>'\n");
                return Err(e);
            }
        };
        let trimmed = line.trim();
        if trimmed.is_empty() {
            continue;
        }
        let reply = match Command::parse(trimmed) {
            Ok(cmd) => answer(&controller, &cmd),
            Err(_) => Reply::CouldNotUnderstand(trimmed.to_string()),
        };
        writer.write_all(reply.to_line().as_bytes())?;
        if reply == Reply::Disconnected {
            return Ok(());
        }
    }
}

/// The reply the simulated controller gives to `cmd` (and its effect).
pub fn answer(controller: &Controller, cmd: &Command) -> Reply {
    if is_cb3(controller)
        && matches!(
            cmd,
            Command::IsInRemoteControl | Command::GetOperationalMode
        )
    {
        // e-Series-only commands: a CB3 does not know them
        return Reply::CouldNotUnderstand(cmd.text());
    }
    let status = controller.status();
    let snap = &status.snapshot;
    let program_name = controller
        .loaded_program()
        .unwrap_or_else(|| "<unnamed>".to_string());
    match cmd {
        Command::Load(path) => load(controller, path),
        Command::Play => match controller.play() {
            Ok(()) => Reply::StartingProgram,
            Err(_) => Reply::FailedToExecute("play".into()),
        },
        Command::Stop => {
            controller.stop_program("dashboard stop");
            Reply::Stopped
        }
        Command::Pause => {
            if controller.pause_program() {
                Reply::PausingProgram
            } else {
                Reply::FailedToExecute("pause".into())
            }
        }
        Command::Quit => Reply::Disconnected,
        Command::Shutdown => {
            controller.power_off();
            Reply::ShuttingDown
        }
        Command::Running => Reply::ProgramRunning(snap.runtime_state == RuntimeState::Playing),
        Command::RobotMode => Reply::RobotMode(snap.robot_mode),
        Command::SafetyMode => Reply::SafetyMode(snap.safety_mode),
        Command::SafetyStatus => Reply::SafetyStatus(snap.safety_mode),
        Command::ProgramState => Reply::ProgramState {
            state: match snap.runtime_state {
                RuntimeState::Playing | RuntimeState::Resuming => ProgramState::Playing,
                RuntimeState::Paused | RuntimeState::Pausing => ProgramState::Paused,
                _ => ProgramState::Stopped,
            },
            program: program_name,
        },
        Command::GetLoadedProgram => match controller.loaded_program() {
            Some(p) => Reply::LoadedProgram(p),
            None => Reply::NoProgramLoaded,
        },
        Command::PowerOn => match controller.power_on() {
            Ok(()) => Reply::PoweringOn,
            Err(_) => Reply::FailedToExecute("power on".into()),
        },
        Command::PowerOff => {
            controller.power_off();
            Reply::PoweringOff
        }
        Command::BrakeRelease => match controller.brake_release() {
            Ok(()) => Reply::BrakeReleasing,
            Err(_) => Reply::FailedToExecute("brake release".into()),
        },
        Command::UnlockProtectiveStop => match controller.unlock_protective_stop() {
            Ok(_) => Reply::ProtectiveStopReleasing,
            Err(_) => Reply::CannotUnlockProtectiveStopYet,
        },
        Command::ClosePopup => {
            controller.close_popup();
            Reply::ClosingPopup
        }
        Command::Popup(text) => {
            controller.show_popup(text);
            Reply::ShowingPopup
        }
        Command::CloseSafetyPopup => Reply::ClosingSafetyPopup,
        Command::PolyscopeVersion => Reply::PolyscopeVersion(polyscope_version(controller)),
        Command::IsInRemoteControl => Reply::RemoteControl(true),
        Command::RestartSafety => {
            controller.restart_safety();
            Reply::RestartingSafety
        }
        Command::AddToLog(text) => {
            controller.add_log("dashboard", text);
            Reply::AddedLogMessage
        }
        Command::IsProgramSaved => Reply::ProgramSaved {
            saved: true,
            program: program_name,
        },
        Command::GetSerialNumber => Reply::SerialNumber(serial_number(controller)),
        Command::GetRobotModel => Reply::RobotModel(robot_model(&controller.config().model.name)),
        Command::Version => Reply::PolyscopeVersion(polyscope_version(controller)),
        Command::GetOperationalMode => Reply::OperationalMode("NONE".into()),
    }
}

fn is_cb3(controller: &Controller) -> bool {
    controller.config().controller_version.major < 5
}

fn polyscope_version(controller: &Controller) -> PolyscopeVersion {
    let v = controller.config().controller_version;
    PolyscopeVersion {
        major: v.major,
        minor: v.minor,
        bugfix: v.bugfix,
        build: v.build,
        suffix: "(Simulated)".into(),
    }
}

/// The family a model name belongs to, as `get robot model` prints it (`ur3e` → `UR3`; a
/// custom model named e.g. `ur5-calibrated` → `UR5`; anything else → `UR3`, the default arm).
fn robot_model(name: &str) -> String {
    let lower = name.to_ascii_lowercase();
    let digits: String = lower
        .strip_prefix("ur")
        .unwrap_or("")
        .chars()
        .take_while(char::is_ascii_digit)
        .collect();
    if digits.is_empty() {
        "UR3".into()
    } else {
        format!("UR{digits}")
    }
}

/// A serial number in the controller's format: the year of manufacture (2021 for an e-Series,
/// 2017 for a CB3), the model's two-digit code (`03`, `05`, `10`, `16`…, as UR numbers them),
/// and a five-digit sequence number.
fn serial_number(controller: &Controller) -> String {
    let year = if is_cb3(controller) { 2017 } else { 2021 };
    let family = robot_model(&controller.config().model.name);
    let code: u32 = family[2..].parse().unwrap_or(3);
    format!("{year}{:02}00001", code % 100)
}

fn load(controller: &Controller, path: &str) -> Reply {
    match read_program(controller, path) {
        Ok(source) => {
            controller.load_program(path, source);
            Reply::LoadingProgram(path.to_string())
        }
        Err(SimError::Refused(_)) => Reply::ErrorLoadingProgram(path.to_string()),
        Err(_) => Reply::FileNotFound(path.to_string()),
    }
}

/// A program file from the configured program directory (the robot's `/programs`): relative
/// paths only, no `..`, at most 1 MiB, URScript text that parses.
fn read_program(controller: &Controller, path: &str) -> Result<String, SimError> {
    let Some(dir) = &controller.config().program_dir else {
        return Err(SimError::Io("no program directory configured".into()));
    };
    let rel = std::path::Path::new(path.trim_start_matches("/programs/"));
    if rel.is_absolute()
        || rel
            .components()
            .any(|c| !matches!(c, std::path::Component::Normal(_)))
    {
        return Err(SimError::Io(format!(
            "{path}: only plain relative paths inside the program directory"
        )));
    }
    let full = dir.join(rel);
    let meta =
        std::fs::metadata(&full).map_err(|e| SimError::Io(format!("{}: {e}", full.display())))?;
    if !meta.is_file() || meta.len() > 1 << 20 {
        return Err(SimError::Refused(format!(
            "{}: not a program file of at most 1 MiB",
            full.display()
        )));
    }
    let text = std::fs::read_to_string(&full)
        .map_err(|e| SimError::Refused(format!("{}: {e}", full.display())))?;
    crate::script::parse_program(&text).map_err(|e| SimError::Refused(e.to_string()))?;
    Ok(text)
}

/// Fuzz entry point: feed arbitrary bytes to the dashboard command parser, line by line.
pub fn fuzz_command_lines(data: &[u8]) {
    let mut reader = BufReader::new(data);
    while let Ok(Some(line)) = read_line_bounded(&mut reader) {
        let _ = Command::parse(&line);
    }
}
