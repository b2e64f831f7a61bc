//! # evade-ursim
//!
//! A simulated Universal Robots controller that speaks the real protocols on TCP, so evade (and
//! third-party clients such as `ur_rtde`) can be run and tested without a robot. It is the
//! embedded default for `evade demo` and the harness of every protocol test.
//!
//! - **Servers** ([`run`] → [`Handle`]): RTDE on 30004 (protocol v1 and v2, recipes answered
//!   with the real type strings, `NOT_FOUND`, `IN_USE`, streaming at the controller rate),
//!   the dashboard on 29999 (the real reply strings), the primary and secondary interfaces on
//!   30001/30002 and, when configured, the real-time interface on 30003 (URScript programs
//!   in, run at once). Each server is an accept loop with a
//!   connection limit; one connection's errors never reach another; every buffer is bounded;
//!   garbage is answered or the connection closed, never a panic.
//! - **Controller** ([`Controller`]): the robot state machine of the real one (POWER_OFF →
//!   power on → POWER_ON → IDLE → brake release → RUNNING; safety NORMAL, PROTECTIVE_STOP with
//!   the unlock delay, emergency stops injected by tests), joint motion integrated at the
//!   controller rate within the model's speed and acceleration limits ([`motion`]), collision
//!   checking of the arm against a scene every tick (contact → protective stop, a log line and
//!   a collision counter), tracking statistics, registers.
//! - **URScript** ([`script`]): tokenizer → parser → syntax tree → tree-walking interpreter on
//!   its own thread, advancing with the controller clock (motions, `sleep` and `sync` block on
//!   controller ticks). The subset evade generates, the seed's follower program and
//!   ur_rtde's control script use, URScript threads included
//!   (including client sockets to a PC-side server); anything else is a compile or runtime
//!   error naming line and construct.
//!
//! ```no_run
//! use evade_ursim::{Config, Shutdown, run};
//! let handle = run(Config { rtde_port: 0, dashboard_port: 0, primary_port: 0, secondary_port: 0, ..Config::default() }, Shutdown::new())?;
//! let ports = handle.ports();
//! let id = handle.controller().run_program("def p():\n  movej([0.5, -1.57, 0, -1.57, 0, 0])\nend\n", evade_ursim::ProgramOrigin::Api)?;
//! let outcome = handle.controller().wait_program(id, std::time::Duration::from_secs(10));
//! println!("RTDE on {}, program ended: {outcome:?}", ports.rtde);
//! handle.stop();
//! # Ok::<(), evade_ursim::SimError>(())
//! ```
//!
//! What it is not: not a physics simulator (no dynamics, no payload, no forces: currents and
//! forces read zero or plausible constants), not a Polyscope (`.urp` files are not read;
//! dashboard `load` takes URScript files from a program directory), no
//! robot-state stream on 30001/30002. The wire formats are `evade-ur`'s (client side); this crate
//! only decides what a controller answers.
//!
//! Design decision: plain threads and one mutex-protected controller state with a tick
//! condition variable, not an async runtime. The controller is a 500 Hz loop with absolute
//! deadlines; RTDE senders and the interpreter wait on its ticks, so everything a client sees
//! (timestamps, motion, register round trips) happens on the controller clock, as on a real
//! robot. The URScript interpreter is hand-written because no crate implements URScript.

#![deny(missing_docs)]

mod controller;
mod dashboard;
pub mod motion;
mod primary;
pub mod registers;
mod rtde;
pub mod script;
mod server;
mod world;

use std::net::{SocketAddr, TcpListener};
use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::thread::JoinHandle;
use std::time::Duration;

use evade_geometry::Scene;
use evade_kinematics::{Joints, Pose, RobotModel};
use evade_ur::rtde::wire::ControllerVersion;

pub use controller::{
    CollisionCheck, CollisionEvent, Controller, LogEntry, MAX_LOG, ProgramOrigin, ProgramOutcome,
    Snapshot, Status, Tracking,
};
pub use dashboard::{answer as dashboard_answer, fuzz_command_lines};
pub use primary::{MAX_PROGRAM_BYTES, ProgramFramer, fuzz_program_stream};
pub use rtde::{V1_FREQUENCY, output_value, safety_bits};
pub use script::fuzz_parse as fuzz_urscript;
pub use world::SceneCollision;

/// Errors of the simulated controller.
#[derive(Debug, thiserror::Error)]
pub enum SimError {
    /// A port could not be bound.
    #[error("cannot listen for {server} on {addr}: {message}")]
    Bind {
        /// Which server (`RTDE`, `dashboard`, `primary`, `secondary`).
        server: &'static str,
        /// The address.
        addr: String,
        /// The OS error.
        message: String,
    },
    /// A configuration value that cannot work.
    #[error("invalid simulator configuration: {0}")]
    InvalidConfig(String),
    /// The controller refused (robot not running, safety stop, unlock too early…).
    #[error("refused: {0}")]
    Refused(String),
    /// The scene cannot be turned into a collision world.
    #[error("scene: {0}")]
    Scene(String),
    /// Another I/O failure.
    #[error("{0}")]
    Io(String),
}

/// The simulator's configuration. [`Config::default`] is a UR3 (e-Series timing: 500 Hz)
/// at `[0, −π/2, 0, −π/2, 0, 0]`, **already powered on with brakes released** (RUNNING), so an
/// embedded demo can send programs at once; set `start_running: false` to start in POWER_OFF
/// like a freshly booted robot.
#[derive(Clone, Debug)]
pub struct Config {
    /// The robot model (limits and kinematics).
    pub model: RobotModel,
    /// `flange_from_tcp` (the installation's TCP).
    pub flange_from_tcp: Pose,
    /// Controller rate, Hz (500 e-Series, 125 CB3).
    pub rate_hz: f64,
    /// Interface to bind.
    pub host: String,
    /// RTDE port (0: ephemeral).
    pub rtde_port: u16,
    /// Dashboard port (0: ephemeral).
    pub dashboard_port: u16,
    /// Primary interface port (0: ephemeral).
    pub primary_port: u16,
    /// Secondary interface port (0: ephemeral).
    pub secondary_port: u16,
    /// Real-time interface port (30003 on a robot; 0: ephemeral; `None`: not served). It
    /// takes URScript like the secondary interface (ur_rtde uploads its control script there).
    /// Off by default so embedded simulators with ephemeral ports do not claim 30003.
    pub realtime_port: Option<u16>,
    /// Start RUNNING (powered, brakes released) instead of POWER_OFF.
    pub start_running: bool,
    /// Start joints, rad.
    pub initial_q: Joints,
    /// Joint acceleration limits, rad/s² (`None`: the model's `acceleration`).
    pub max_acceleration: Option<Joints>,
    /// How long after a protective stop `unlock protective stop` is accepted (5 s on real robots).
    pub unlock_delay: Duration,
    /// POWER_ON → IDLE time after `power on`.
    pub power_on_time: Duration,
    /// IDLE → RUNNING time after `brake release`.
    pub brake_release_time: Duration,
    /// Scene to check the arm against every tick (contact → protective stop).
    pub scene: Option<Scene>,
    /// Most simultaneous connections per port.
    pub max_connections: usize,
    /// Version reported over RTDE and the dashboard.
    pub controller_version: ControllerVersion,
    /// Stop the running program when an RTDE client that owned input variables disconnects
    /// (what `rtde_set_watchdog` does on a real robot, applied always) — so a client that
    /// drops mid-motion stops the arm.
    pub stop_on_input_client_loss: bool,
    /// Directory dashboard `load` reads URScript programs from (`None`: `load` finds nothing).
    pub program_dir: Option<PathBuf>,
}

/// The e-Series version the simulator reports at 500 Hz.
pub const E_SERIES_VERSION: ControllerVersion = ControllerVersion {
    major: 5,
    minor: 11,
    bugfix: 1,
    build: 108318,
};
/// The CB3 version the simulator reports at 125 Hz.
pub const CB3_VERSION: ControllerVersion = ControllerVersion {
    major: 3,
    minor: 15,
    bugfix: 7,
    build: 106331,
};

impl Default for Config {
    fn default() -> Self {
        use std::f64::consts::FRAC_PI_2;
        Config {
            model: RobotModel::ur3(),
            flange_from_tcp: Pose::IDENTITY,
            rate_hz: 500.0,
            host: "127.0.0.1".into(),
            rtde_port: 30004,
            dashboard_port: 29999,
            primary_port: 30001,
            secondary_port: 30002,
            realtime_port: None,
            start_running: true,
            initial_q: [0.0, -FRAC_PI_2, 0.0, -FRAC_PI_2, 0.0, 0.0],
            max_acceleration: None,
            unlock_delay: Duration::from_secs(5),
            power_on_time: Duration::from_millis(1000),
            brake_release_time: Duration::from_millis(500),
            scene: None,
            max_connections: 32,
            controller_version: E_SERIES_VERSION,
            stop_on_input_client_loss: true,
            program_dir: None,
        }
    }
}

impl Config {
    /// All ports ephemeral (tests), short power-on, brake-release and unlock delays.
    pub fn for_tests() -> Config {
        Config {
            rtde_port: 0,
            dashboard_port: 0,
            primary_port: 0,
            secondary_port: 0,
            unlock_delay: Duration::from_millis(200),
            power_on_time: Duration::from_millis(50),
            brake_release_time: Duration::from_millis(50),
            ..Config::default()
        }
    }

    /// Use `scene`: its robot model, TCP and (when given) start configuration.
    pub fn with_scene(mut self, scene: Scene) -> Config {
        self.model = scene.robot.model.clone();
        self.flange_from_tcp = scene.robot.tcp;
        if let Some(q) = scene.start {
            self.initial_q = q;
        }
        self.scene = Some(scene);
        self
    }

    /// Set the rate and the matching controller version (≤ 125 Hz: CB3, else e-Series).
    pub fn with_rate(mut self, rate_hz: f64) -> Config {
        self.rate_hz = rate_hz;
        self.controller_version = if rate_hz <= 125.0 {
            CB3_VERSION
        } else {
            E_SERIES_VERSION
        };
        self
    }

    fn validate(&self) -> Result<(), SimError> {
        if !(self.rate_hz.is_finite() && (10.0..=2000.0).contains(&self.rate_hz)) {
            return Err(SimError::InvalidConfig(format!(
                "rate {} Hz: expected 10…2000 (UR: 125 or 500)",
                self.rate_hz
            )));
        }
        self.model
            .validate()
            .map_err(|e| SimError::InvalidConfig(e.to_string()))?;
        if let Some((j, v)) = self.model.limit_violation(&self.initial_q) {
            return Err(SimError::InvalidConfig(format!(
                "initial joint {} = {v} rad is outside its limits",
                j + 1
            )));
        }
        if let Some(a) = &self.max_acceleration
            && a.iter().any(|x| !(x.is_finite() && *x > 0.0))
        {
            return Err(SimError::InvalidConfig(format!(
                "max_acceleration {a:?} must be finite and > 0"
            )));
        }
        if self.max_connections == 0 {
            return Err(SimError::InvalidConfig(
                "max_connections must be ≥ 1".into(),
            ));
        }
        Ok(())
    }
}

/// A stop signal shared by the simulator's threads (trigger it from a signal handler).
#[derive(Clone, Debug, Default)]
pub struct Shutdown(Arc<AtomicBool>);

impl Shutdown {
    /// A fresh, untriggered signal.
    pub fn new() -> Shutdown {
        Shutdown::default()
    }

    /// Ask everything to stop.
    pub fn trigger(&self) {
        self.0.store(true, Ordering::SeqCst);
    }

    /// Whether stop was asked.
    pub fn is_triggered(&self) -> bool {
        self.0.load(Ordering::SeqCst)
    }
}

/// The bound addresses.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Ports {
    /// RTDE.
    pub rtde: SocketAddr,
    /// Dashboard.
    pub dashboard: SocketAddr,
    /// Primary interface.
    pub primary: SocketAddr,
    /// Secondary interface.
    pub secondary: SocketAddr,
    /// Real-time interface (when [`Config::realtime_port`] is set).
    pub realtime: Option<SocketAddr>,
}

/// A running simulator. Dropping it stops it (and joins its threads).
pub struct Handle {
    controller: Controller,
    ports: Ports,
    shutdown: Shutdown,
    threads: Vec<JoinHandle<()>>,
}

impl Handle {
    /// The controller (state, programs, safety, registers).
    pub fn controller(&self) -> &Controller {
        &self.controller
    }

    /// Bound addresses.
    pub fn ports(&self) -> Ports {
        self.ports
    }

    /// The shutdown signal.
    pub fn shutdown_signal(&self) -> Shutdown {
        self.shutdown.clone()
    }

    /// Block until the shutdown signal is triggered, then stop cleanly.
    pub fn wait(mut self) {
        while !self.shutdown.is_triggered() {
            std::thread::sleep(Duration::from_millis(50));
        }
        self.join();
    }

    /// Stop now.
    pub fn stop(mut self) {
        self.shutdown.trigger();
        self.join();
    }

    fn join(&mut self) {
        self.shutdown.trigger();
        self.controller.join_program();
        for t in self.threads.drain(..) {
            let _ = t.join();
        }
    }
}

impl Drop for Handle {
    fn drop(&mut self) {
        self.join();
    }
}

fn bind(server: &'static str, host: &str, port: u16) -> Result<TcpListener, SimError> {
    TcpListener::bind((host, port)).map_err(|e| SimError::Bind {
        server,
        addr: format!("{host}:{port}"),
        message: e.to_string(),
    })
}

/// Start the simulator: bind the four ports, start the controller clock and the servers.
/// Runs until `shutdown` is triggered or the [`Handle`] is stopped or dropped.
pub fn run(config: Config, shutdown: Shutdown) -> Result<Handle, SimError> {
    config.validate()?;
    let collision: Option<Box<dyn CollisionCheck>> = match &config.scene {
        Some(scene) => Some(Box::new(SceneCollision::new(scene)?)),
        None => None,
    };
    let realtime = match config.realtime_port {
        Some(port) => Some(bind("real-time", &config.host, port)?),
        None => None,
    };
    let listeners = [
        ("RTDE", bind("RTDE", &config.host, config.rtde_port)?),
        (
            "dashboard",
            bind("dashboard", &config.host, config.dashboard_port)?,
        ),
        (
            "primary",
            bind("primary", &config.host, config.primary_port)?,
        ),
        (
            "secondary",
            bind("secondary", &config.host, config.secondary_port)?,
        ),
    ];
    let addr = |l: &TcpListener, server: &'static str| {
        l.local_addr().map_err(|e| SimError::Bind {
            server,
            addr: config.host.clone(),
            message: e.to_string(),
        })
    };
    let ports = Ports {
        rtde: addr(&listeners[0].1, "RTDE")?,
        dashboard: addr(&listeners[1].1, "dashboard")?,
        primary: addr(&listeners[2].1, "primary")?,
        secondary: addr(&listeners[3].1, "secondary")?,
        realtime: match &realtime {
            Some(l) => Some(addr(l, "real-time")?),
            None => None,
        },
    };
    let limit = config.max_connections;
    let controller = Controller::new(config, shutdown.0.clone(), collision);
    let mut threads = Vec::new();
    let spawn = |name: &str, f: Box<dyn FnOnce() + Send>| {
        std::thread::Builder::new()
            .name(name.to_string())
            .spawn(f)
            .map_err(|e| SimError::Io(format!("cannot start {name}: {e}")))
    };
    let c = controller.clone();
    threads.push(spawn("ursim-clock", Box::new(move || c.run_clock()))?);
    let all = listeners
        .into_iter()
        .chain(realtime.map(|l| ("real-time", l)));
    for (name, listener) in all {
        let c = controller.clone();
        let handler: server::Handler = match name {
            "RTDE" => Arc::new(move |s| rtde::serve(c.clone(), s)),
            "dashboard" => Arc::new(move |s| dashboard::serve(c.clone(), s)),
            "primary" => Arc::new(move |s| primary::serve(c.clone(), s, "primary")),
            "real-time" => Arc::new(move |s| primary::serve(c.clone(), s, "real-time")),
            _ => Arc::new(move |s| primary::serve(c.clone(), s, "secondary")),
        };
        let flag = shutdown.0.clone();
        threads.push(spawn(
            name,
            Box::new(move || server::run(name, listener, flag, limit, handler)),
        )?);
    }
    tracing::info!(rtde = %ports.rtde, dashboard = %ports.dashboard, primary = %ports.primary, secondary = %ports.secondary, "simulated controller running");
    Ok(Handle {
        controller,
        ports,
        shutdown,
        threads,
    })
}
