//! URScript: tokenizer → parser → syntax tree → tree-walking interpreter.
//!
//! The subset is what evade generates, what the seed's follower program uses and what
//! ur_rtde's control script (`rtde_control.script`, as RTDEControlInterface 1.6 uploads it)
//! needs; anything else is a compile or run-time error naming the line and the construct,
//! never silently ignored.
//!
//! Supported: `def`/`sec`/`thread`, `global`/`local`, `if`/`elif`/`else`, `while`,
//! `break`/`continue`/`return`/`halt`, `run`/`kill`/`join`, `enter_critical`/`exit_critical`;
//! motion `movej`, `movel`, `servoj`, `speedj`, `speedl`, `stopj`, `stopl`; state
//! `get_actual_joint_positions`, `get_target_joint_positions`, `get_actual_joint_speeds`,
//! `get_actual_tcp_pose`, `get_target_tcp_pose`, `get_forward_kin`, `get_inverse_kin`,
//! `get_inverse_kin_has_solution`, `is_within_safety_limits`, `is_steady`, `get_steptime`,
//! `get_tcp_offset`, `set_tcp`, payload setters (accepted, no dynamics); registers
//! `read_*_register`/`write_output_*_register`, `rtde_set_watchdog`; digital outputs
//! `set_/get_standard_digital_out`, `…configurable…`, `…tool…`; `textmsg`, `popup`, sockets,
//! math, poses (`pose_trans`, `pose_inv`, `pose_add`, `pose_sub`, `pose_dist`, `point_dist`),
//! strings; `force_mode_set_damping`/`force_mode_set_gain_scaling` (range-checked; force mode
//! itself is not simulated). Not supported (a runtime error): force mode, freedrive, teach
//! mode, `tool_contact`, `servoc`, `protective_stop()`, joint-position history, torques, FT
//! sensor functions, analog I/O.
//!
//! Threads: each `run t()` starts an OS thread with its own interpreter and host (same program,
//! shared globals behind a mutex); a thread's blocking calls (motions, `sleep`, `sync`) wait on
//! the controller clock like the main program's. `enter_critical` is a re-entrant program-wide
//! lock; `kill h` stops the thread within a controller tick and waits for it; the program's end
//! kills its threads; a thread's runtime error ends the program with that error. Thread handles
//! are integers ≥ 1, so `h != 0` and `kill 0` (nothing) behave as ur_rtde's script expects.

pub mod ast;
mod interp;
pub mod lexer;
pub mod parser;
mod sockets;
pub mod value;

pub use interp::{Host, HostError, Interpreter, Readout, WatchdogAction};
pub use parser::parse_program;
pub use value::Value;

use std::fmt;

/// What kind of failure a [`ScriptError`] is.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ScriptErrorKind {
    /// The program does not parse (the controller's "compile error").
    Compile,
    /// The program failed while running.
    Runtime,
    /// The program was stopped from outside (dashboard `stop`, a new program, protective stop…).
    Stopped,
}

/// A URScript error: kind, 1-based line and message.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct ScriptError {
    /// Kind.
    pub kind: ScriptErrorKind,
    /// Source line (1-based).
    pub line: usize,
    /// What went wrong, naming the construct.
    pub message: String,
}

impl ScriptError {
    /// A compile error.
    pub fn compile(line: usize, message: impl Into<String>) -> ScriptError {
        ScriptError {
            kind: ScriptErrorKind::Compile,
            line,
            message: message.into(),
        }
    }

    /// A run-time error.
    pub fn runtime(line: usize, message: impl Into<String>) -> ScriptError {
        ScriptError {
            kind: ScriptErrorKind::Runtime,
            line,
            message: message.into(),
        }
    }

    /// A stop from outside.
    pub fn stopped(line: usize, reason: impl Into<String>) -> ScriptError {
        ScriptError {
            kind: ScriptErrorKind::Stopped,
            line,
            message: reason.into(),
        }
    }
}

impl fmt::Display for ScriptError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self.kind {
            ScriptErrorKind::Compile => {
                write!(f, "compile error, line {}: {}", self.line, self.message)
            }
            ScriptErrorKind::Runtime => {
                write!(f, "runtime error, line {}: {}", self.line, self.message)
            }
            ScriptErrorKind::Stopped => {
                write!(f, "program stopped at line {}: {}", self.line, self.message)
            }
        }
    }
}

impl std::error::Error for ScriptError {}

/// Fuzz entry point: tokenize and parse arbitrary bytes. Never panics.
pub fn fuzz_parse(data: &[u8]) {
    let text = String::from_utf8_lossy(data);
    let _ = parse_program(&text);
}
