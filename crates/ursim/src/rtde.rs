//! The RTDE server (port 30004): protocol v1 and v2, controller version, text messages, output
//! recipes answered with the real type strings (`NOT_FOUND` for unknown names), input recipes
//! (`IN_USE` when another client holds a variable), start/pause, and data packages streamed by
//! a per-connection sender thread locked to the controller clock.
//!
//! Wire formats are `evade_ur::rtde::wire`'s; this module only decides what to answer.
//! Streaming: the sender waits for the controller tick that is due (`next = sent + decimation`,
//! decimation = controller rate / recipe frequency) on the tick condition variable, so packages
//! leave at exact multiples of the controller period — the controller clock itself runs on
//! absolute deadlines. A client that reads too slowly makes only its own sender block (writes
//! time out after 2 s and close that connection).

use std::collections::HashMap;
use std::io::Write;
use std::net::TcpStream;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::Duration;

use evade_ur::rtde::vars;
use evade_ur::rtde::wire::{
    ClientPackage, DataType, FieldType, FrameBuffer, MessageLevel, ProtocolVersion, ServerPackage,
    TextMessage, Value as W, decode_values, encode_values,
};
use evade_ur::state::{RobotMode, SafetyMode, robot_status_bits, safety_status_bits};

use crate::controller::{Controller, Snapshot};
use crate::registers::Registers;

/// Frequency of v1 output recipes (v1 has no frequency field; CB3 controllers, for which v1
/// was made, stream at 125 Hz).
pub const V1_FREQUENCY: f64 = 125.0;

#[derive(Clone)]
struct OutputRecipe {
    id: u8,
    names: Vec<String>,
    decimation: u64,
}

struct InputRecipe {
    names: Vec<String>,
    types: Vec<DataType>,
}

struct Sender {
    stop: Arc<AtomicBool>,
    thread: JoinHandle<()>,
}

struct Session {
    conn: u64,
    version: ProtocolVersion,
    output: Option<OutputRecipe>,
    next_output_id: u8,
    inputs: HashMap<u8, InputRecipe>,
    next_input_id: u8,
    sender: Option<Sender>,
}

fn next_id(counter: &mut u8) -> u8 {
    *counter = counter.wrapping_add(1);
    if *counter == 0 {
        *counter = 1;
    }
    *counter
}

/// Serve one RTDE client.
pub(crate) fn serve(controller: Controller, stream: TcpStream) -> std::io::Result<()> {
    let writer = Arc::new(Mutex::new(stream.try_clone()?));
    stream.set_write_timeout(Some(Duration::from_secs(2)))?;
    let mut session = Session {
        conn: controller.next_connection_id(),
        version: ProtocolVersion::V1,
        output: None,
        next_output_id: 0,
        inputs: HashMap::new(),
        next_input_id: 0,
        sender: None,
    };
    let result = session_loop(&controller, &mut session, stream, &writer);
    stop_sender(&mut session);
    controller.release_inputs(session.conn);
    result
}

fn send(
    writer: &Mutex<TcpStream>,
    pkg: &ServerPackage,
    version: ProtocolVersion,
) -> std::io::Result<()> {
    let bytes = pkg
        .encode(version)
        .map_err(|e| std::io::Error::new(std::io::ErrorKind::InvalidData, e))?;
    let mut w = writer.lock().unwrap_or_else(|p| p.into_inner());
    w.write_all(&bytes)
}

fn send_text(
    writer: &Mutex<TcpStream>,
    version: ProtocolVersion,
    level: MessageLevel,
    message: String,
) -> std::io::Result<()> {
    let mut message = message;
    message.truncate(250);
    let pkg = ServerPackage::TextMessage(TextMessage {
        level,
        message,
        source: "RTDE".into(),
    });
    send(writer, &pkg, version)
}

fn stop_sender(session: &mut Session) {
    if let Some(s) = session.sender.take() {
        s.stop.store(true, Ordering::SeqCst);
        let _ = s.thread.join();
    }
}

fn session_loop(
    controller: &Controller,
    session: &mut Session,
    mut reader: TcpStream,
    writer: &Arc<Mutex<TcpStream>>,
) -> std::io::Result<()> {
    let mut frames = FrameBuffer::new();
    loop {
        let frame = match frames.read_frame(&mut reader) {
            Ok(Some(f)) => f,
            Ok(None) => return Ok(()),
            Err(e) if e.kind() == std::io::ErrorKind::InvalidData => {
                // the stream cannot be resynchronised: say why, then close
                let _ = send_text(
                    writer,
                    session.version,
                    MessageLevel::Error,
                    format!("RTDE: {e}; closing"),
                );
                return Err(e);
            }
            Err(e) => return Err(e),
        };
        let version = session.version;
        let package = match ClientPackage::decode(frame.as_frame(), version) {
            Ok(p) => p,
            Err(e) => {
                send_text(writer, version, MessageLevel::Error, format!("RTDE: {e}"))?;
                continue;
            }
        };
        match package {
            ClientPackage::RequestProtocolVersion(n) => {
                let accepted = match ProtocolVersion::from_number(n) {
                    Some(v) if session.sender.is_none() => {
                        session.version = v;
                        true
                    }
                    _ => false,
                };
                send(
                    writer,
                    &ServerPackage::ProtocolVersionAccepted(accepted),
                    version,
                )?;
            }
            ClientPackage::GetUrcontrolVersion => {
                send(
                    writer,
                    &ServerPackage::UrcontrolVersion(controller.config().controller_version),
                    version,
                )?;
            }
            ClientPackage::TextMessage(t) => {
                let source = if t.source.is_empty() {
                    "RTDE client".to_string()
                } else {
                    t.source.clone()
                };
                controller.add_log(&source, &t.message);
            }
            ClientPackage::SetupOutputs {
                frequency,
                variables,
            } => {
                let types: Vec<FieldType> = variables
                    .iter()
                    .map(|n| match vars::variable(n) {
                        Some(info) if info.readable => FieldType::Known(info.data_type),
                        _ => FieldType::NotFound,
                    })
                    .collect();
                let rate = controller.config().rate_hz;
                let frequency = frequency.unwrap_or(V1_FREQUENCY.min(rate));
                let valid_frequency = frequency.is_finite() && frequency > 0.0;
                let ok = !variables.is_empty()
                    && valid_frequency
                    && types.iter().all(|t| matches!(t, FieldType::Known(_)));
                let recipe_id = if ok {
                    let decimation = ((rate / frequency.min(rate)).round() as u64).max(1);
                    let id = next_id(&mut session.next_output_id);
                    let recipe = OutputRecipe {
                        id,
                        names: variables.clone(),
                        decimation,
                    };
                    session.output = Some(recipe);
                    id
                } else {
                    if !valid_frequency {
                        send_text(
                            writer,
                            version,
                            MessageLevel::Error,
                            format!("RTDE: output frequency {frequency} Hz is not > 0"),
                        )?;
                    }
                    0
                };
                let reply = ServerPackage::SetupOutputs {
                    recipe_id: (version == ProtocolVersion::V2).then_some(recipe_id),
                    types,
                };
                send(writer, &reply, version)?;
                // a running sender picks up the new recipe when restarted
                if ok && session.sender.is_some() {
                    stop_sender(session);
                    start_sender(controller, session, writer);
                }
            }
            ClientPackage::SetupInputs { variables } => {
                let mut types: Vec<FieldType> = variables
                    .iter()
                    .map(|n| match vars::variable(n) {
                        Some(info) if info.writable => FieldType::Known(info.data_type),
                        _ => FieldType::NotFound,
                    })
                    .collect();
                let found =
                    !variables.is_empty() && types.iter().all(|t| matches!(t, FieldType::Known(_)));
                let mut ok = found;
                if found {
                    let in_use = controller.claim_inputs(session.conn, &variables);
                    for (t, used) in types.iter_mut().zip(&in_use) {
                        if *used {
                            *t = FieldType::InUse;
                            ok = false;
                        }
                    }
                }
                let recipe_id = if ok {
                    let id = next_id(&mut session.next_input_id);
                    let data_types = types
                        .iter()
                        .filter_map(|t| match t {
                            FieldType::Known(d) => Some(*d),
                            _ => None,
                        })
                        .collect();
                    session.inputs.insert(
                        id,
                        InputRecipe {
                            names: variables.clone(),
                            types: data_types,
                        },
                    );
                    id
                } else {
                    0
                };
                send(
                    writer,
                    &ServerPackage::SetupInputs { recipe_id, types },
                    version,
                )?;
            }
            ClientPackage::Start => {
                // The reply is written before the sender thread exists, so no data package of
                // the recipe can reach the client ahead of it (as on a real controller).
                send(writer, &ServerPackage::Started(true), version)?;
                if session.sender.is_none() && session.output.is_some() {
                    start_sender(controller, session, writer);
                }
            }
            ClientPackage::Pause => {
                stop_sender(session);
                send(writer, &ServerPackage::Paused(true), version)?;
            }
            ClientPackage::Data { recipe_id, values } => {
                let Some(recipe) = session.inputs.get(&recipe_id) else {
                    send_text(
                        writer,
                        version,
                        MessageLevel::Error,
                        format!("RTDE: unknown input recipe id {recipe_id}"),
                    )?;
                    continue;
                };
                match decode_values(&recipe.types, &values) {
                    Ok(decoded) => {
                        let named: Vec<(String, W)> =
                            recipe.names.iter().cloned().zip(decoded).collect();
                        controller.apply_inputs(&named);
                    }
                    Err(e) => send_text(
                        writer,
                        version,
                        MessageLevel::Error,
                        format!("RTDE: input recipe {recipe_id}: {e}"),
                    )?,
                }
            }
        }
    }
}

fn start_sender(controller: &Controller, session: &mut Session, writer: &Arc<Mutex<TcpStream>>) {
    let Some(recipe) = session.output.clone() else {
        return;
    };
    let stop = Arc::new(AtomicBool::new(false));
    let (c, w, s, version) = (
        controller.clone(),
        writer.clone(),
        stop.clone(),
        session.version,
    );
    let spawned = std::thread::Builder::new()
        .name(format!("rtde-send-{}", session.conn))
        .spawn(move || stream_outputs(&c, &w, &recipe, version, &s));
    match spawned {
        Ok(thread) => session.sender = Some(Sender { stop, thread }),
        Err(e) => tracing::error!(error = %e, "cannot start the RTDE sender thread"),
    }
}

fn stream_outputs(
    controller: &Controller,
    writer: &Mutex<TcpStream>,
    recipe: &OutputRecipe,
    version: ProtocolVersion,
    stop: &AtomicBool,
) {
    let mut last_sent = controller.snapshot().tick;
    // first package on the next tick that is a multiple of the decimation
    let mut due = (last_sent / recipe.decimation + 1) * recipe.decimation;
    while !stop.load(Ordering::SeqCst) && !controller.is_shutting_down() {
        let Some(snap) =
            controller.wait_tick_after(due.saturating_sub(1), Duration::from_millis(100))
        else {
            continue;
        };
        if snap.tick < due {
            continue;
        }
        let values: Vec<W> = recipe
            .names
            .iter()
            .map(|n| output_value(n, &snap, controller))
            .collect();
        let pkg = ServerPackage::Data {
            recipe_id: (version == ProtocolVersion::V2).then_some(recipe.id),
            values: encode_values(&values),
        };
        if let Err(e) = send(writer, &pkg, version) {
            tracing::debug!(error = %e, "RTDE sender stops");
            // unblock the reader too
            let w = writer.lock().unwrap_or_else(|p| p.into_inner());
            let _ = w.shutdown(std::net::Shutdown::Both);
            return;
        }
        last_sent = snap.tick;
        due = last_sent + recipe.decimation;
    }
}

fn joint_mode(mode: RobotMode) -> i32 {
    match mode {
        RobotMode::Running => 253,
        RobotMode::Idle => 255,
        RobotMode::PowerOn | RobotMode::Booting => 247,
        RobotMode::Backdrive => 238,
        _ => 239,
    }
}

/// The `safety_status_bits` word for a safety mode.
pub fn safety_bits(mode: SafetyMode) -> u32 {
    use safety_status_bits::*;
    let mut bits = match mode {
        SafetyMode::Normal => NORMAL_MODE,
        SafetyMode::Reduced => REDUCED_MODE,
        SafetyMode::ProtectiveStop => PROTECTIVE_STOPPED,
        SafetyMode::Recovery => RECOVERY_MODE,
        SafetyMode::SafeguardStop | SafetyMode::AutomaticModeSafeguardStop => SAFEGUARD_STOPPED,
        SafetyMode::SystemEmergencyStop => SYSTEM_EMERGENCY_STOPPED | EMERGENCY_STOPPED,
        SafetyMode::RobotEmergencyStop => ROBOT_EMERGENCY_STOPPED | EMERGENCY_STOPPED,
        SafetyMode::Violation => VIOLATION,
        SafetyMode::Fault => FAULT,
        _ => 0,
    };
    if mode.stops_motion() {
        bits |= STOPPED_DUE_TO_SAFETY;
    }
    bits
}

fn register_index(name: &str, prefix: &str) -> Option<usize> {
    name.strip_prefix(prefix)?.parse().ok()
}

/// The value of output variable `name` in `snap`: real quantities where the simulator has
/// them (joints, TCP, modes, registers, time), plausible constants for the rest (bus voltage
/// 48 V, joint temperatures 32 °C…), zero for pure I/O it does not simulate. Always of the type
/// the variable table gives.
pub fn output_value(name: &str, snap: &Snapshot, controller: &Controller) -> W {
    let powered = matches!(
        snap.robot_mode,
        RobotMode::Idle | RobotMode::Running | RobotMode::PowerOn | RobotMode::Backdrive
    );
    let running = snap.runtime_state != evade_ur::state::RuntimeState::Stopped;
    let v = match name {
        "timestamp" => W::Double(snap.time),
        "target_q" => W::Vector6d(snap.target_q),
        "target_qd" => W::Vector6d(snap.target_qd),
        "target_qdd" | "actual_qdd" => W::Vector6d(snap.joints.qdd),
        "actual_q" => W::Vector6d(snap.joints.q),
        "actual_qd" => W::Vector6d(snap.joints.qd),
        "actual_TCP_pose" => W::Vector6d(snap.actual_tcp),
        "actual_TCP_speed" | "target_TCP_speed" => W::Vector6d(snap.actual_tcp_speed),
        "target_TCP_pose" => W::Vector6d(snap.target_tcp),
        "tcp_offset" => W::Vector6d(snap.tcp_offset),
        "joint_temperatures" => W::Vector6d([32.0; 6]),
        "actual_execution_time" => W::Double(0.35),
        "target_execution_time" => W::Double(controller.step_time() * 1000.0),
        "robot_mode" => W::Int32(snap.robot_mode.code()),
        "joint_mode" => W::Vector6Int32([joint_mode(snap.robot_mode); 6]),
        "safety_mode" | "safety_status" => W::Int32(snap.safety_mode.code()),
        "actual_tool_accelerometer" => W::Vector3d([0.0, 0.0, 9.81]),
        "target_gravity" => W::Vector3d([0.0, 0.0, -9.81]),
        "speed_scaling" => W::Double(if snap.safety_mode.stops_motion() {
            0.0
        } else {
            snap.speed_fraction
        }),
        "target_speed_fraction" => W::Double(snap.speed_fraction),
        "actual_digital_output_bits" => W::Uint64(snap.digital_outputs),
        "standard_analog_output0" => W::Double(snap.analog_outputs[0]),
        "standard_analog_output1" => W::Double(snap.analog_outputs[1]),
        "analog_io_types" => W::Uint32(u32::from(snap.analog_output_voltage & 0b11) << 2),
        "actual_main_voltage" => W::Double(48.0),
        "actual_robot_voltage" => W::Double(if powered { 48.0 } else { 0.0 }),
        "actual_robot_current" => W::Double(if powered { 0.4 } else { 0.0 }),
        "actual_joint_voltage" => W::Vector6d([if powered { 47.6 } else { 0.0 }; 6]),
        "runtime_state" => W::Uint32(snap.runtime_state.code() as u32),
        "elbow_position" => W::Vector3d(snap.elbow),
        "robot_status_bits" => W::Uint32(
            if powered {
                robot_status_bits::POWER_ON
            } else {
                0
            } | if running {
                robot_status_bits::PROGRAM_RUNNING
            } else {
                0
            },
        ),
        "safety_status_bits" => W::Uint32(safety_bits(snap.safety_mode)),
        "tool_temperature" => W::Double(30.0),
        "tool_output_voltage" => W::Int32(if powered { 24 } else { 0 }),
        "euromap67_24V_voltage" => W::Double(24.0),
        "control_step" => W::Uint64(snap.tick),
        "output_bit_registers0_to_31" => {
            W::Uint32(Registers::pack_bits(&snap.registers.output_bit, 0))
        }
        "output_bit_registers32_to_63" => {
            W::Uint32(Registers::pack_bits(&snap.registers.output_bit, 32))
        }
        "input_bit_registers0_to_31" => {
            W::Uint32(Registers::pack_bits(&snap.registers.input_bit, 0))
        }
        "input_bit_registers32_to_63" => {
            W::Uint32(Registers::pack_bits(&snap.registers.input_bit, 32))
        }
        _ => {
            let r = &snap.registers;
            if let Some(i) = register_index(name, "output_int_register_") {
                r.output_int
                    .get(i)
                    .map(|x| W::Int32(*x))
                    .unwrap_or(W::Int32(0))
            } else if let Some(i) = register_index(name, "output_double_register_") {
                r.output_double
                    .get(i)
                    .map(|x| W::Double(*x))
                    .unwrap_or(W::Double(0.0))
            } else if let Some(i) = register_index(name, "output_bit_register_") {
                r.output_bit
                    .get(i)
                    .map(|x| W::Bool(*x))
                    .unwrap_or(W::Bool(false))
            } else if let Some(i) = register_index(name, "input_int_register_") {
                r.input_int
                    .get(i)
                    .map(|x| W::Int32(*x))
                    .unwrap_or(W::Int32(0))
            } else if let Some(i) = register_index(name, "input_double_register_") {
                r.input_double
                    .get(i)
                    .map(|x| W::Double(*x))
                    .unwrap_or(W::Double(0.0))
            } else if let Some(i) = register_index(name, "input_bit_register_") {
                r.input_bit
                    .get(i)
                    .map(|x| W::Bool(*x))
                    .unwrap_or(W::Bool(false))
            } else {
                vars::variable(name)
                    .map(|i| i.data_type.zero())
                    .unwrap_or(W::Double(0.0))
            }
        }
    };
    // never send a value of another type than the recipe reply announced
    match vars::variable(name) {
        Some(info) if info.data_type != v.data_type() => info.data_type.zero(),
        _ => v,
    }
}
