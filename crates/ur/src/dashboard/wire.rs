//! Dashboard server text on the wire (port 29999): commands, the controller's reply strings,
//! and a bounded line reader. Both directions: a client formats [`Command`]s and parses
//! [`Reply`]s; a (simulated) controller parses commands and formats replies.
//!
//! Every command and every reply is one line ending in `\n`. On connect the server greets with
//! [`GREETING`]. The reply strings are the controller's own (UR "Dashboard Server" docs for
//! CB3 3.x / e-Series 5.x): e.g. `Loading program: <file>`, `Starting program`, `Stopped`,
//! `Robotmode: IDLE`, `Safetymode: NORMAL`, `Powering on`, `Brake releasing`.

use std::fmt;
use std::io::BufRead;

use crate::state::{RobotMode, SafetyMode};

/// The line the server sends on connect.
pub const GREETING: &str = "Connected: Universal Robots Dashboard Server";
/// Longest line either side accepts (bytes, newline excluded); longer lines are rejected.
pub const MAX_LINE: usize = 4096;
/// The controller's reply to `unlock protective stop` within 5 s of the stop.
pub const CANNOT_UNLOCK_YET: &str = "Cannot unlock protective stop until 5s after occurrence. Always inspect cause of protective stop before unlocking";

/// Why a dashboard line could not be understood.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum DashboardWireError {
    /// The command is not one evade knows.
    #[error("unknown dashboard command {0:?}")]
    UnknownCommand(String),
    /// A command that needs an argument came without one.
    #[error("dashboard command {0:?} needs an argument")]
    MissingArgument(&'static str),
    /// The reply is not one the command can get.
    #[error("unexpected dashboard reply to {command:?}: {reply:?}")]
    UnexpectedReply {
        /// The command's line.
        command: String,
        /// The reply line.
        reply: String,
    },
}

/// A dashboard command.
#[derive(Clone, Debug, PartialEq, Eq, Hash)]
pub enum Command {
    /// `load <program.urp>`.
    Load(String),
    /// `play`.
    Play,
    /// `stop`.
    Stop,
    /// `pause`.
    Pause,
    /// `quit`.
    Quit,
    /// `shutdown`.
    Shutdown,
    /// `running`.
    Running,
    /// `robotmode`.
    RobotMode,
    /// `safetymode`.
    SafetyMode,
    /// `safetystatus`.
    SafetyStatus,
    /// `programState`.
    ProgramState,
    /// `get loaded program`.
    GetLoadedProgram,
    /// `power on`.
    PowerOn,
    /// `power off`.
    PowerOff,
    /// `brake release`.
    BrakeRelease,
    /// `unlock protective stop`.
    UnlockProtectiveStop,
    /// `close popup`.
    ClosePopup,
    /// `popup <text>`.
    Popup(String),
    /// `close safety popup`.
    CloseSafetyPopup,
    /// `PolyscopeVersion`.
    PolyscopeVersion,
    /// `is in remote control`.
    IsInRemoteControl,
    /// `restart safety`.
    RestartSafety,
    /// `addToLog <text>`.
    AddToLog(String),
    /// `isProgramSaved`.
    IsProgramSaved,
    /// `get serial number` (CB3 ≥ 3.12, e-Series ≥ 5.6).
    GetSerialNumber,
    /// `get robot model` (CB3 ≥ 3.12, e-Series ≥ 5.6).
    GetRobotModel,
    /// `version` (answered like `PolyscopeVersion`).
    Version,
    /// `get operational mode` (e-Series).
    GetOperationalMode,
}

impl Command {
    /// The command text without the newline.
    pub fn text(&self) -> String {
        match self {
            Command::Load(p) => format!("load {p}"),
            Command::Popup(t) => format!("popup {t}"),
            Command::AddToLog(t) => format!("addToLog {t}"),
            other => other.keyword().to_string(),
        }
    }

    /// The line to send, newline included.
    pub fn to_line(&self) -> String {
        let mut s = self.text();
        s.push('\n');
        s
    }

    fn keyword(&self) -> &'static str {
        match self {
            Command::Load(_) => "load",
            Command::Play => "play",
            Command::Stop => "stop",
            Command::Pause => "pause",
            Command::Quit => "quit",
            Command::Shutdown => "shutdown",
            Command::Running => "running",
            Command::RobotMode => "robotmode",
            Command::SafetyMode => "safetymode",
            Command::SafetyStatus => "safetystatus",
            Command::ProgramState => "programState",
            Command::GetLoadedProgram => "get loaded program",
            Command::PowerOn => "power on",
            Command::PowerOff => "power off",
            Command::BrakeRelease => "brake release",
            Command::UnlockProtectiveStop => "unlock protective stop",
            Command::ClosePopup => "close popup",
            Command::Popup(_) => "popup",
            Command::CloseSafetyPopup => "close safety popup",
            Command::PolyscopeVersion => "PolyscopeVersion",
            Command::IsInRemoteControl => "is in remote control",
            Command::RestartSafety => "restart safety",
            Command::AddToLog(_) => "addToLog",
            Command::IsProgramSaved => "isProgramSaved",
            Command::GetSerialNumber => "get serial number",
            Command::GetRobotModel => "get robot model",
            Command::Version => "version",
            Command::GetOperationalMode => "get operational mode",
        }
    }

    /// Parses a received command line (server side). Keywords match case-insensitively and
    /// with any run of spaces; arguments keep their text.
    pub fn parse(line: &str) -> Result<Command, DashboardWireError> {
        let line = line.trim_end_matches(['\n', '\r']).trim();
        let words: Vec<&str> = line.split_whitespace().collect();
        let lower: Vec<String> = words.iter().map(|w| w.to_ascii_lowercase()).collect();
        let lw: Vec<&str> = lower.iter().map(String::as_str).collect();
        let arg = |kw: &str| line[kw.len()..].trim().to_string();
        let with_arg = |kw: &'static str, make: fn(String) -> Command| {
            let a = arg(kw);
            if a.is_empty() {
                Err(DashboardWireError::MissingArgument(kw))
            } else {
                Ok(make(a))
            }
        };
        match lw.as_slice() {
            ["load", ..] => with_arg("load", Command::Load),
            ["popup", ..] => with_arg("popup", Command::Popup),
            ["addtolog", ..] => with_arg("addToLog", Command::AddToLog),
            ["play"] => Ok(Command::Play),
            ["stop"] => Ok(Command::Stop),
            ["pause"] => Ok(Command::Pause),
            ["quit"] => Ok(Command::Quit),
            ["shutdown"] => Ok(Command::Shutdown),
            ["running"] => Ok(Command::Running),
            ["robotmode"] => Ok(Command::RobotMode),
            ["safetymode"] => Ok(Command::SafetyMode),
            ["safetystatus"] => Ok(Command::SafetyStatus),
            ["programstate"] => Ok(Command::ProgramState),
            ["get", "loaded", "program"] => Ok(Command::GetLoadedProgram),
            ["power", "on"] => Ok(Command::PowerOn),
            ["power", "off"] => Ok(Command::PowerOff),
            ["brake", "release"] => Ok(Command::BrakeRelease),
            ["unlock", "protective", "stop"] => Ok(Command::UnlockProtectiveStop),
            ["close", "popup"] => Ok(Command::ClosePopup),
            ["close", "safety", "popup"] => Ok(Command::CloseSafetyPopup),
            ["polyscopeversion"] => Ok(Command::PolyscopeVersion),
            ["is", "in", "remote", "control"] => Ok(Command::IsInRemoteControl),
            ["restart", "safety"] => Ok(Command::RestartSafety),
            ["isprogramsaved"] => Ok(Command::IsProgramSaved),
            ["get", "serial", "number"] => Ok(Command::GetSerialNumber),
            ["get", "robot", "model"] => Ok(Command::GetRobotModel),
            ["version"] => Ok(Command::Version),
            ["get", "operational", "mode"] => Ok(Command::GetOperationalMode),
            _ => Err(DashboardWireError::UnknownCommand(line.to_string())),
        }
    }
}

impl fmt::Display for Command {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.text())
    }
}

/// The program state the dashboard's `programState` prints.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum ProgramState {
    /// `STOPPED`.
    Stopped,
    /// `PLAYING`.
    Playing,
    /// `PAUSED`.
    Paused,
}

impl ProgramState {
    /// The printed word.
    pub fn name(self) -> &'static str {
        match self {
            ProgramState::Stopped => "STOPPED",
            ProgramState::Playing => "PLAYING",
            ProgramState::Paused => "PAUSED",
        }
    }

    fn from_name(s: &str) -> Option<ProgramState> {
        match s {
            "STOPPED" => Some(ProgramState::Stopped),
            "PLAYING" => Some(ProgramState::Playing),
            "PAUSED" => Some(ProgramState::Paused),
            _ => None,
        }
    }
}

/// A PolyScope software version as `PolyscopeVersion` prints it:
/// `URSoftware 5.11.1.108318 (Dec 21 2021)`.
#[derive(Clone, Debug, PartialEq, Eq, Hash)]
pub struct PolyscopeVersion {
    /// Major (3 = CB3, 5 = e-Series).
    pub major: u32,
    /// Minor.
    pub minor: u32,
    /// Bugfix.
    pub bugfix: u32,
    /// Build.
    pub build: u32,
    /// The text after the numbers (e.g. `(Dec 21 2021)`), may be empty.
    pub suffix: String,
}

impl PolyscopeVersion {
    fn line(&self) -> String {
        let mut s = format!(
            "URSoftware {}.{}.{}.{}",
            self.major, self.minor, self.bugfix, self.build
        );
        if !self.suffix.is_empty() {
            s.push(' ');
            s.push_str(&self.suffix);
        }
        s
    }

    fn parse(line: &str) -> Option<PolyscopeVersion> {
        let rest = line.strip_prefix("URSoftware ")?;
        let (nums, suffix) = rest.split_once(' ').unwrap_or((rest, ""));
        let parts: Vec<u32> = nums
            .split('.')
            .map(|p| p.parse().ok())
            .collect::<Option<_>>()?;
        let [major, minor, bugfix, build] = parts.as_slice() else {
            return None;
        };
        Some(PolyscopeVersion {
            major: *major,
            minor: *minor,
            bugfix: *bugfix,
            build: *build,
            suffix: suffix.trim().to_string(),
        })
    }
}

/// A dashboard reply, typed. [`Reply::to_line`] gives the controller's exact text.
#[derive(Clone, Debug, PartialEq, Eq, Hash)]
pub enum Reply {
    /// `Loading program: <file>`.
    LoadingProgram(String),
    /// `File not found: <file>`.
    FileNotFound(String),
    /// `Error while loading program: <file>`.
    ErrorLoadingProgram(String),
    /// `Starting program`.
    StartingProgram,
    /// `Failed to execute: <command>`.
    FailedToExecute(String),
    /// `Stopped`.
    Stopped,
    /// `Pausing program`.
    PausingProgram,
    /// `Disconnected` (reply to `quit`).
    Disconnected,
    /// `Shutting down`.
    ShuttingDown,
    /// `Program running: true|false`.
    ProgramRunning(bool),
    /// `Robotmode: <MODE>`.
    RobotMode(RobotMode),
    /// `Safetymode: <MODE>`.
    SafetyMode(SafetyMode),
    /// `Safetystatus: <MODE>`.
    SafetyStatus(SafetyMode),
    /// `<STATE> <program>` (reply to `programState`).
    ProgramState {
        /// The state.
        state: ProgramState,
        /// The loaded program's name (may be empty).
        program: String,
    },
    /// `Loaded program: <path>`.
    LoadedProgram(String),
    /// `No program loaded`.
    NoProgramLoaded,
    /// `Powering on`.
    PoweringOn,
    /// `Powering off`.
    PoweringOff,
    /// `Brake releasing`.
    BrakeReleasing,
    /// `Protective stop releasing`.
    ProtectiveStopReleasing,
    /// [`CANNOT_UNLOCK_YET`].
    CannotUnlockProtectiveStopYet,
    /// `closing popup`.
    ClosingPopup,
    /// `showing popup`.
    ShowingPopup,
    /// `closing safety popup`.
    ClosingSafetyPopup,
    /// `URSoftware x.y.z.b (...)`.
    PolyscopeVersion(PolyscopeVersion),
    /// `true` / `false` (reply to `is in remote control`).
    RemoteControl(bool),
    /// `Restarting safety`.
    RestartingSafety,
    /// `Added log message`.
    AddedLogMessage,
    /// `No log message to add`.
    NoLogMessage,
    /// `true <program>` / `false <program>` (reply to `isProgramSaved`).
    ProgramSaved {
        /// Saved or not.
        saved: bool,
        /// The program's name.
        program: String,
    },
    /// The serial number, digits only (reply to `get serial number`), e.g. `20215500001`.
    SerialNumber(String),
    /// The model name (reply to `get robot model`): `UR3`, `UR5`, `UR10`, `UR16`, …
    RobotModel(String),
    /// `MANUAL`, `AUTOMATIC` or `NONE` (reply to `get operational mode`; `NONE` when no
    /// operational-mode password is set).
    OperationalMode(String),
    /// `could not understand: '<line>'`.
    CouldNotUnderstand(String),
}

impl Reply {
    /// The reply text without the newline.
    pub fn text(&self) -> String {
        match self {
            Reply::LoadingProgram(p) => format!("Loading program: {p}"),
            Reply::FileNotFound(p) => format!("File not found: {p}"),
            Reply::ErrorLoadingProgram(p) => format!("Error while loading program: {p}"),
            Reply::StartingProgram => "Starting program".into(),
            Reply::FailedToExecute(c) => format!("Failed to execute: {c}"),
            Reply::Stopped => "Stopped".into(),
            Reply::PausingProgram => "Pausing program".into(),
            Reply::Disconnected => "Disconnected".into(),
            Reply::ShuttingDown => "Shutting down".into(),
            Reply::ProgramRunning(b) => format!("Program running: {b}"),
            Reply::RobotMode(m) => format!("Robotmode: {m}"),
            Reply::SafetyMode(m) => format!("Safetymode: {m}"),
            Reply::SafetyStatus(m) => format!("Safetystatus: {m}"),
            Reply::ProgramState { state, program } => format!("{} {program}", state.name()),
            Reply::LoadedProgram(p) => format!("Loaded program: {p}"),
            Reply::NoProgramLoaded => "No program loaded".into(),
            Reply::PoweringOn => "Powering on".into(),
            Reply::PoweringOff => "Powering off".into(),
            Reply::BrakeReleasing => "Brake releasing".into(),
            Reply::ProtectiveStopReleasing => "Protective stop releasing".into(),
            Reply::CannotUnlockProtectiveStopYet => CANNOT_UNLOCK_YET.into(),
            Reply::ClosingPopup => "closing popup".into(),
            Reply::ShowingPopup => "showing popup".into(),
            Reply::ClosingSafetyPopup => "closing safety popup".into(),
            Reply::PolyscopeVersion(v) => v.line(),
            Reply::RemoteControl(b) => b.to_string(),
            Reply::RestartingSafety => "Restarting safety".into(),
            Reply::AddedLogMessage => "Added log message".into(),
            Reply::NoLogMessage => "No log message to add".into(),
            Reply::ProgramSaved { saved, program } => format!("{saved} {program}"),
            Reply::SerialNumber(n) => n.clone(),
            Reply::RobotModel(m) => m.clone(),
            Reply::OperationalMode(m) => m.clone(),
            Reply::CouldNotUnderstand(l) => format!("could not understand: '{l}'"),
        }
    }

    /// The line to send, newline included.
    pub fn to_line(&self) -> String {
        let mut s = self.text();
        s.push('\n');
        s
    }

    /// Parses the reply to `command` (client side). Replies any command can get
    /// (`could not understand`, `Failed to execute`) are recognised first.
    pub fn parse(command: &Command, line: &str) -> Result<Reply, DashboardWireError> {
        let line = line.trim_end_matches(['\n', '\r']);
        let bad = || DashboardWireError::UnexpectedReply {
            command: command.text(),
            reply: line.to_string(),
        };
        if let Some(rest) = line.strip_prefix("could not understand: ") {
            let inner = rest
                .strip_prefix('\'')
                .and_then(|r| r.strip_suffix('\''))
                .unwrap_or(rest);
            return Ok(Reply::CouldNotUnderstand(inner.to_string()));
        }
        if let Some(rest) = line.strip_prefix("Failed to execute: ") {
            return Ok(Reply::FailedToExecute(rest.to_string()));
        }
        let parse_bool = |s: &str| match s.to_ascii_lowercase().as_str() {
            "true" => Some(true),
            "false" => Some(false),
            _ => None,
        };
        let reply = match command {
            Command::Load(_) => {
                if let Some(p) = line.strip_prefix("Loading program: ") {
                    Some(Reply::LoadingProgram(p.to_string()))
                } else if let Some(p) = line.strip_prefix("File not found: ") {
                    Some(Reply::FileNotFound(p.to_string()))
                } else if let Some(p) = line.strip_prefix("Error while loading program: ") {
                    Some(Reply::ErrorLoadingProgram(p.to_string()))
                } else if line == "Error while loading program" {
                    Some(Reply::ErrorLoadingProgram(String::new()))
                } else {
                    None
                }
            }
            Command::Play => exact(line, "Starting program", Reply::StartingProgram),
            Command::Stop => exact(line, "Stopped", Reply::Stopped),
            Command::Pause => exact(line, "Pausing program", Reply::PausingProgram),
            Command::Quit => exact(line, "Disconnected", Reply::Disconnected),
            Command::Shutdown => exact(line, "Shutting down", Reply::ShuttingDown),
            Command::Running => line
                .strip_prefix("Program running: ")
                .or_else(|| line.strip_prefix("Robot running: "))
                .and_then(parse_bool)
                .map(Reply::ProgramRunning),
            Command::RobotMode => line
                .strip_prefix("Robotmode: ")
                .and_then(|m| RobotMode::from_name(m.trim()))
                .map(Reply::RobotMode),
            Command::SafetyMode => line
                .strip_prefix("Safetymode: ")
                .and_then(|m| SafetyMode::from_name(m.trim()))
                .map(Reply::SafetyMode),
            Command::SafetyStatus => line
                .strip_prefix("Safetystatus: ")
                .and_then(|m| SafetyMode::from_name(m.trim()))
                .map(Reply::SafetyStatus),
            Command::ProgramState => {
                let (state, program) = line.split_once(' ').unwrap_or((line, ""));
                ProgramState::from_name(state).map(|state| Reply::ProgramState {
                    state,
                    program: program.to_string(),
                })
            }
            Command::GetLoadedProgram => {
                if line == "No program loaded" {
                    Some(Reply::NoProgramLoaded)
                } else {
                    line.strip_prefix("Loaded program: ")
                        .map(|p| Reply::LoadedProgram(p.to_string()))
                }
            }
            Command::PowerOn => exact(line, "Powering on", Reply::PoweringOn),
            Command::PowerOff => exact(line, "Powering off", Reply::PoweringOff),
            Command::BrakeRelease => exact(line, "Brake releasing", Reply::BrakeReleasing),
            Command::UnlockProtectiveStop => {
                if line == CANNOT_UNLOCK_YET {
                    Some(Reply::CannotUnlockProtectiveStopYet)
                } else {
                    exact(
                        line,
                        "Protective stop releasing",
                        Reply::ProtectiveStopReleasing,
                    )
                }
            }
            Command::ClosePopup => exact(line, "closing popup", Reply::ClosingPopup),
            Command::Popup(_) => exact(line, "showing popup", Reply::ShowingPopup),
            Command::CloseSafetyPopup => {
                exact(line, "closing safety popup", Reply::ClosingSafetyPopup)
            }
            Command::PolyscopeVersion => PolyscopeVersion::parse(line).map(Reply::PolyscopeVersion),
            Command::IsInRemoteControl => parse_bool(line.trim()).map(Reply::RemoteControl),
            Command::RestartSafety => exact(line, "Restarting safety", Reply::RestartingSafety),
            Command::AddToLog(_) => {
                if line == "No log message to add" {
                    Some(Reply::NoLogMessage)
                } else {
                    exact(line, "Added log message", Reply::AddedLogMessage)
                }
            }
            Command::IsProgramSaved => {
                let (b, program) = line.split_once(' ').unwrap_or((line, ""));
                parse_bool(b).map(|saved| Reply::ProgramSaved {
                    saved,
                    program: program.to_string(),
                })
            }
            Command::GetSerialNumber => {
                let n = line.trim();
                (!n.is_empty() && n.bytes().all(|b| b.is_ascii_digit()))
                    .then(|| Reply::SerialNumber(n.to_string()))
            }
            Command::GetRobotModel => {
                let m = line.trim();
                (m.starts_with("UR") && m.len() > 2 && m.bytes().all(|b| b.is_ascii_alphanumeric()))
                    .then(|| Reply::RobotModel(m.to_string()))
            }
            Command::Version => PolyscopeVersion::parse(line).map(Reply::PolyscopeVersion),
            Command::GetOperationalMode => match line.trim() {
                m @ ("MANUAL" | "AUTOMATIC" | "NONE") => Some(Reply::OperationalMode(m.into())),
                _ => None,
            },
        };
        reply.ok_or_else(bad)
    }
}

fn exact(line: &str, text: &str, reply: Reply) -> Option<Reply> {
    (line == text).then_some(reply)
}

impl fmt::Display for Reply {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.text())
    }
}

/// Reads one `\n`-terminated line of at most [`MAX_LINE`] bytes (the `\n` and a preceding `\r`
/// are stripped). `Ok(None)` at a clean end of stream. A longer line, a line that is not UTF-8,
/// or a stream ending mid-line is an `InvalidData`/`UnexpectedEof` error; memory use is
/// bounded by `MAX_LINE` whatever the peer sends.
pub fn read_line_bounded<R: BufRead>(reader: &mut R) -> std::io::Result<Option<String>> {
    let mut line = Vec::new();
    loop {
        let buf = match reader.fill_buf() {
            Ok(b) => b,
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => continue,
            Err(e) => return Err(e),
        };
        if buf.is_empty() {
            if line.is_empty() {
                return Ok(None);
            }
            return Err(std::io::Error::new(
                std::io::ErrorKind::UnexpectedEof,
                "dashboard stream ended mid-line",
            ));
        }
        let (used, done) = match buf.iter().position(|&b| b == b'\n') {
            Some(i) => {
                line.extend_from_slice(&buf[..i]);
                (i + 1, true)
            }
            None => {
                line.extend_from_slice(buf);
                (buf.len(), false)
            }
        };
        reader.consume(used);
        if line.len() > MAX_LINE {
            return Err(std::io::Error::new(
                std::io::ErrorKind::InvalidData,
                format!("dashboard line longer than {MAX_LINE} bytes"),
            ));
        }
        if done {
            if line.last() == Some(&b'\r') {
                line.pop();
            }
            return String::from_utf8(line).map(Some).map_err(|_| {
                std::io::Error::new(
                    std::io::ErrorKind::InvalidData,
                    "dashboard line is not UTF-8",
                )
            });
        }
    }
}

/// Fuzz entry point: reads bounded lines from `bytes`, parses each as a command and as the
/// reply to every command kind. Never panics; returns how many parses succeeded.
pub fn fuzz_parse(bytes: &[u8]) -> usize {
    let probes = [
        Command::Load("a.urp".into()),
        Command::Play,
        Command::Stop,
        Command::Pause,
        Command::Running,
        Command::RobotMode,
        Command::SafetyMode,
        Command::SafetyStatus,
        Command::ProgramState,
        Command::GetLoadedProgram,
        Command::PowerOn,
        Command::UnlockProtectiveStop,
        Command::PolyscopeVersion,
        Command::IsInRemoteControl,
        Command::IsProgramSaved,
        Command::AddToLog("x".into()),
        Command::GetSerialNumber,
        Command::GetRobotModel,
        Command::GetOperationalMode,
    ];
    let mut reader = std::io::BufReader::new(bytes);
    let mut ok = 0;
    while let Ok(Some(line)) = read_line_bounded(&mut reader) {
        if Command::parse(&line).is_ok() {
            ok += 1;
        }
        for c in &probes {
            if Reply::parse(c, &line).is_ok() {
                ok += 1;
            }
        }
    }
    ok
}

#[cfg(test)]
mod tests {
    use super::*;

    fn check(command: Command, line: &str, expected: Reply) {
        let got = Reply::parse(&command, line).unwrap();
        assert_eq!(got, expected, "reply {line:?} to {command:?}");
        assert_eq!(got.text(), line.trim_end(), "formatting {expected:?}");
    }

    #[test]
    fn real_reply_strings() {
        check(
            Command::Load("/programs/a.urp".into()),
            "Loading program: /programs/a.urp",
            Reply::LoadingProgram("/programs/a.urp".into()),
        );
        check(
            Command::Load("b.urp".into()),
            "File not found: b.urp",
            Reply::FileNotFound("b.urp".into()),
        );
        check(Command::Play, "Starting program", Reply::StartingProgram);
        check(
            Command::Play,
            "Failed to execute: play",
            Reply::FailedToExecute("play".into()),
        );
        check(Command::Stop, "Stopped", Reply::Stopped);
        check(Command::Pause, "Pausing program", Reply::PausingProgram);
        check(
            Command::RobotMode,
            "Robotmode: IDLE",
            Reply::RobotMode(RobotMode::Idle),
        );
        check(
            Command::SafetyMode,
            "Safetymode: PROTECTIVE_STOP",
            Reply::SafetyMode(SafetyMode::ProtectiveStop),
        );
        check(
            Command::ProgramState,
            "PLAYING evade.urp",
            Reply::ProgramState {
                state: ProgramState::Playing,
                program: "evade.urp".into(),
            },
        );
        check(Command::PowerOn, "Powering on", Reply::PoweringOn);
        check(Command::PowerOff, "Powering off", Reply::PoweringOff);
        check(
            Command::BrakeRelease,
            "Brake releasing",
            Reply::BrakeReleasing,
        );
        check(
            Command::UnlockProtectiveStop,
            "Protective stop releasing",
            Reply::ProtectiveStopReleasing,
        );
        check(
            Command::UnlockProtectiveStop,
            CANNOT_UNLOCK_YET,
            Reply::CannotUnlockProtectiveStopYet,
        );
        check(Command::ClosePopup, "closing popup", Reply::ClosingPopup);
        check(
            Command::CloseSafetyPopup,
            "closing safety popup",
            Reply::ClosingSafetyPopup,
        );
        check(
            Command::PolyscopeVersion,
            "URSoftware 3.15.7.106331 (Oct 07 2021)",
            Reply::PolyscopeVersion(PolyscopeVersion {
                major: 3,
                minor: 15,
                bugfix: 7,
                build: 106331,
                suffix: "(Oct 07 2021)".into(),
            }),
        );
        check(
            Command::IsInRemoteControl,
            "true",
            Reply::RemoteControl(true),
        );
        check(
            Command::Running,
            "Program running: false",
            Reply::ProgramRunning(false),
        );
        check(
            Command::GetSerialNumber,
            "20215500001",
            Reply::SerialNumber("20215500001".into()),
        );
        check(
            Command::GetRobotModel,
            "UR3",
            Reply::RobotModel("UR3".into()),
        );
        check(
            Command::GetOperationalMode,
            "NONE",
            Reply::OperationalMode("NONE".into()),
        );
        check(
            Command::RobotMode,
            "could not understand: 'robotmod'",
            Reply::CouldNotUnderstand("robotmod".into()),
        );
    }

    #[test]
    fn wrong_reply_is_error() {
        assert!(Reply::parse(&Command::Play, "Stopped").is_err());
        assert!(Reply::parse(&Command::RobotMode, "Robotmode: FLYING").is_err());
        assert!(Reply::parse(&Command::GetSerialNumber, "12a4").is_err());
        assert!(Reply::parse(&Command::GetRobotModel, "").is_err());
    }

    #[test]
    fn commands_round_trip() {
        let all = [
            Command::Load("x y.urp".into()),
            Command::Play,
            Command::Stop,
            Command::Pause,
            Command::Quit,
            Command::Shutdown,
            Command::Running,
            Command::RobotMode,
            Command::SafetyMode,
            Command::SafetyStatus,
            Command::ProgramState,
            Command::GetLoadedProgram,
            Command::PowerOn,
            Command::PowerOff,
            Command::BrakeRelease,
            Command::UnlockProtectiveStop,
            Command::ClosePopup,
            Command::Popup("hi there".into()),
            Command::CloseSafetyPopup,
            Command::PolyscopeVersion,
            Command::IsInRemoteControl,
            Command::RestartSafety,
            Command::AddToLog("note".into()),
            Command::IsProgramSaved,
            Command::GetSerialNumber,
            Command::GetRobotModel,
            Command::Version,
            Command::GetOperationalMode,
        ];
        for c in all {
            assert_eq!(Command::parse(&c.to_line()).unwrap(), c);
        }
        assert_eq!(Command::parse("POWER  ON\r\n").unwrap(), Command::PowerOn);
        assert!(Command::parse("load").is_err());
        assert!(Command::parse("fly").is_err());
    }

    #[test]
    fn bounded_lines() {
        let mut r = std::io::BufReader::new(&b"a\r\nb\n"[..]);
        assert_eq!(read_line_bounded(&mut r).unwrap().as_deref(), Some("a"));
        assert_eq!(read_line_bounded(&mut r).unwrap().as_deref(), Some("b"));
        assert_eq!(read_line_bounded(&mut r).unwrap(), None);
        let long = vec![b'x'; MAX_LINE + 10];
        let mut r = std::io::BufReader::new(&long[..]);
        assert!(read_line_bounded(&mut r).is_err());
    }
}
