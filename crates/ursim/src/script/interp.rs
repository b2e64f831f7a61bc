//! The tree-walking URScript interpreter. It runs on its own thread; every motion, `sleep` and
//! `sync` goes through the [`Host`] (the controller), which blocks on the controller clock, so
//! the program advances in step with the simulated arm.

use std::collections::{HashMap, HashSet};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Condvar, Mutex, MutexGuard};
use std::thread::JoinHandle;
use std::time::Duration;

use evade_kinematics::{Arm, Pose};

use super::ast::{BinOp, Expr, ExprKind, FuncDef, Stmt, StmtKind, Target, UnOp};
use super::parser::parse_program;
use super::sockets::{self, Sockets};
use super::value::Value;
use super::{ScriptError, ScriptErrorKind};
use crate::motion::MotionRequest;
use crate::registers::{RegisterId, RegisterValue};

/// Why the host refused or interrupted a call.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum HostError {
    /// The program must stop (reason given).
    Stopped(String),
    /// The call failed (message given).
    Failed(String),
}

/// What `rtde_set_watchdog` does when its input is not updated often enough.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum WatchdogAction {
    /// Only a text message.
    Ignore,
    /// Pause the program.
    Pause,
    /// Stop the program.
    Stop,
}

/// Robot state a program can read.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Readout {
    /// Actual joints, rad.
    pub actual_q: [f64; 6],
    /// Actual joint speeds, rad/s.
    pub actual_qd: [f64; 6],
    /// Target joints, rad.
    pub target_q: [f64; 6],
    /// Actual TCP pose.
    pub actual_tcp: [f64; 6],
    /// Target TCP pose.
    pub target_tcp: [f64; 6],
}

/// The controller as the interpreter sees it. One host per URScript thread: `run t()` asks
/// the program's host for a sibling with [`Host::thread_host`].
pub trait Host: Send + 'static {
    /// A host for a URScript thread of the same program, stopped (its blocking calls return
    /// [`HostError::Stopped`]) once `kill` is set.
    fn thread_host(&self, kill: Arc<AtomicBool>) -> Self
    where
        Self: Sized;
    /// Called before every statement; `Err` stops the program.
    fn poll(&mut self) -> Result<(), HostError>;
    /// Execute a motion (blocking as the URScript function does).
    fn motion(&mut self, request: MotionRequest) -> Result<(), HostError>;
    /// `sleep(t)` in controller time.
    fn sleep(&mut self, seconds: f64) -> Result<(), HostError>;
    /// `sync()`: wait for the next controller tick.
    fn sync(&mut self) -> Result<(), HostError>;
    /// Current robot state.
    fn readout(&self) -> Readout;
    /// The arm (model + TCP) for `get_forward_kin`/`get_inverse_kin`.
    fn arm(&self) -> Arm;
    /// `set_tcp(pose)`.
    fn set_tcp(&mut self, flange_from_tcp: [f64; 6]);
    /// Read a register.
    fn register(&self, id: RegisterId) -> Option<RegisterValue>;
    /// Write an output register.
    fn set_register(&mut self, id: RegisterId, value: RegisterValue) -> Result<(), HostError>;
    /// `textmsg`.
    fn textmsg(&mut self, text: &str);
    /// `popup`; a blocking popup waits until closed (or the program stops).
    fn popup(&mut self, text: &str, title: &str, blocking: bool) -> Result<(), HostError>;
    /// `rtde_set_watchdog`.
    fn set_watchdog(
        &mut self,
        variable: &str,
        min_frequency: f64,
        action: WatchdogAction,
    ) -> Result<(), HostError>;
    /// Controller period, s.
    fn step_time(&self) -> f64;
    /// Set digital output bit `bit` (standard 0–7, configurable 8–15, tool 16–17).
    fn set_digital_out(&mut self, bit: u32, value: bool);
    /// The digital outputs, one bit each as in [`Host::set_digital_out`].
    fn digital_outputs(&self) -> u64;
}

/// Statements a program may run without a blocking call before it is declared stuck.
pub const MAX_STEPS_WITHOUT_YIELD: u64 = 2_000_000;
/// Deepest function call nesting.
pub const MAX_CALL_DEPTH: usize = 128;

enum Flow {
    Normal,
    Return(Value),
    Break,
    Continue,
}

#[derive(Default)]
struct Frame {
    locals: HashMap<String, Value>,
    declared_global: HashSet<String>,
}

/// Most URScript threads one program may have running at once.
pub const MAX_THREADS: usize = 32;

/// What the threads of one program share: the thread table and the critical section.
#[derive(Default)]
struct Threads {
    table: Mutex<ThreadTable>,
    /// Owner (thread id, 0 = main) and nesting depth of `enter_critical`.
    critical: Mutex<Option<(i64, usize)>>,
    critical_cv: Condvar,
}

#[derive(Default)]
struct ThreadTable {
    next: i64,
    running: HashMap<i64, (Arc<AtomicBool>, JoinHandle<()>)>,
    /// The first run-time error of a thread: it ends the program.
    failure: Option<ScriptError>,
}

fn lock_of<T>(m: &Mutex<T>) -> MutexGuard<'_, T> {
    m.lock().unwrap_or_else(|p| p.into_inner())
}

/// One program run (its main thread, or one of its URScript threads).
pub struct Interpreter<'h, H: Host> {
    host: &'h mut H,
    globals: Arc<Mutex<HashMap<String, Value>>>,
    functions: HashMap<String, Arc<FuncDef>>,
    threads: HashMap<String, Arc<FuncDef>>,
    shared: Arc<Threads>,
    /// This thread's id (0: the main program).
    thread_id: i64,
    frames: Vec<Frame>,
    sockets: Sockets,
    steps: u64,
    /// The line being executed (for errors raised by the host).
    line: usize,
}

type R<T> = Result<T, ScriptError>;

impl<'h, H: Host> Interpreter<'h, H> {
    /// A fresh interpreter over `host`.
    pub fn new(host: &'h mut H) -> Self {
        Interpreter {
            host,
            globals: Arc::new(Mutex::new(HashMap::new())),
            functions: HashMap::new(),
            threads: HashMap::new(),
            shared: Arc::new(Threads::default()),
            thread_id: 0,
            frames: Vec::new(),
            sockets: Sockets::default(),
            steps: 0,
            line: 0,
        }
    }

    /// Parse and run a program: top-level statements run in order; a program made only of
    /// definitions runs its last `def` (the usual `def prog(): … end` shape).
    pub fn run_source(&mut self, src: &str) -> R<()> {
        let program = parse_program(src)?;
        let result = self.run_program(&program);
        self.sockets.close_all();
        self.leave_critical();
        // the program's end ends its threads (as on the controller)
        let running: Vec<_> = lock_of(&self.shared.table).running.drain().collect();
        for (_, (kill, handle)) in running {
            kill.store(true, Ordering::SeqCst);
            let _ = handle.join();
        }
        let failure = lock_of(&self.shared.table).failure.take();
        match (result, failure) {
            (Err(e), _) if e.kind != ScriptErrorKind::Stopped => Err(e),
            (_, Some(f)) => Err(f),
            (r, None) => r,
        }
    }

    /// `h = run t()`: start thread `name` on its own OS thread with its own host; returns the
    /// handle (an integer ≥ 1).
    fn spawn_thread(&mut self, name: &str, line: usize) -> R<Value> {
        let Some(def) = self.threads.get(name).cloned() else {
            return Err(ScriptError::runtime(
                line,
                format!("`run {name}()`: `{name}` is not a thread of this program"),
            ));
        };
        let mut table = lock_of(&self.shared.table);
        table.running.retain(|_, (_, h)| !h.is_finished());
        if table.running.len() >= MAX_THREADS {
            return Err(ScriptError::runtime(
                line,
                format!("`run {name}()`: more than {MAX_THREADS} threads running"),
            ));
        }
        table.next += 1;
        let id = table.next;
        let kill = Arc::new(AtomicBool::new(false));
        let host = self.host.thread_host(kill.clone());
        let globals = self.globals.clone();
        let functions = self.functions.clone();
        let threads = self.threads.clone();
        let shared = self.shared.clone();
        let spawned = std::thread::Builder::new()
            .name(format!("urscript-thread-{name}"))
            .stack_size(16 << 20)
            .spawn(move || {
                let mut host = host;
                let mut it = Interpreter {
                    host: &mut host,
                    globals,
                    functions,
                    threads,
                    shared: shared.clone(),
                    thread_id: id,
                    frames: vec![Frame::default()],
                    sockets: Sockets::default(),
                    steps: 0,
                    line: def.line,
                };
                let result = it.call_user(&def, Vec::new(), Vec::new(), def.line);
                it.sockets.close_all();
                it.leave_critical();
                if let Err(e) = result
                    && e.kind != ScriptErrorKind::Stopped
                {
                    let mut table = lock_of(&shared.table);
                    if table.failure.is_none() {
                        table.failure = Some(ScriptError {
                            message: format!("in thread `{}`: {}", def.name, e.message),
                            ..e
                        });
                    }
                }
            });
        match spawned {
            Ok(handle) => {
                table.running.insert(id, (kill, handle));
                Ok(Value::Int(id))
            }
            Err(e) => Err(ScriptError::runtime(
                line,
                format!("`run {name}()`: cannot start a thread: {e}"),
            )),
        }
    }

    /// `kill h`: stop thread `h` and wait for it to end (its blocking call returns within a
    /// controller tick). A handle that is not a running thread (`0`, an ended thread) is
    /// nothing to kill, as on the controller.
    fn kill_thread(&mut self, handle: &Value) {
        let Value::Int(id) = handle else { return };
        let entry = lock_of(&self.shared.table).running.remove(id);
        if let Some((kill, join)) = entry {
            kill.store(true, Ordering::SeqCst);
            self.shared.critical_cv.notify_all();
            let _ = join.join();
        }
    }

    /// `join h`: wait (on the controller clock) until thread `h` ends.
    fn join_thread(&mut self, handle: &Value, line: usize) -> R<()> {
        let Value::Int(id) = handle else {
            return Ok(());
        };
        loop {
            let finished = match lock_of(&self.shared.table).running.get(id) {
                None => true,
                Some((_, h)) => h.is_finished(),
            };
            if finished {
                let entry = lock_of(&self.shared.table).running.remove(id);
                if let Some((_, h)) = entry {
                    let _ = h.join();
                }
                return Ok(());
            }
            let r = self.host.sync();
            self.yielded();
            r.map_err(|e| self.host_err(line, e))?;
        }
    }

    /// `enter_critical`: wait until no other thread is in a critical section (re-entrant).
    fn enter_critical(&mut self, line: usize) -> R<()> {
        let mut owner = lock_of(&self.shared.critical);
        loop {
            match *owner {
                None => {
                    *owner = Some((self.thread_id, 1));
                    return Ok(());
                }
                Some((who, depth)) if who == self.thread_id => {
                    *owner = Some((who, depth + 1));
                    return Ok(());
                }
                Some(_) => {
                    owner = self
                        .shared
                        .critical_cv
                        .wait_timeout(owner, Duration::from_millis(1))
                        .map(|(g, _)| g)
                        .unwrap_or_else(|p| p.into_inner().0);
                    drop(owner);
                    self.host.poll().map_err(|e| self.host_err(line, e))?;
                    owner = lock_of(&self.shared.critical);
                }
            }
        }
    }

    /// `exit_critical`.
    fn exit_critical(&mut self) {
        let mut owner = lock_of(&self.shared.critical);
        if let Some((who, depth)) = *owner
            && who == self.thread_id
        {
            *owner = if depth > 1 {
                Some((who, depth - 1))
            } else {
                None
            };
            self.shared.critical_cv.notify_all();
        }
    }

    fn leave_critical(&mut self) {
        let mut owner = lock_of(&self.shared.critical);
        if matches!(*owner, Some((who, _)) if who == self.thread_id) {
            *owner = None;
            self.shared.critical_cv.notify_all();
        }
    }

    fn run_program(&mut self, program: &[Stmt]) -> R<()> {
        let only_defs = program
            .iter()
            .all(|s| matches!(s.kind, StmtKind::Def(_) | StmtKind::Thread(_)));
        self.frames.push(Frame::default());
        if only_defs {
            let mut main = None;
            for s in program {
                match &s.kind {
                    StmtKind::Def(d) => {
                        self.functions.insert(d.name.clone(), d.clone());
                        main = Some(d.clone());
                    }
                    StmtKind::Thread(d) => {
                        self.threads.insert(d.name.clone(), d.clone());
                    }
                    _ => {}
                }
            }
            if let Some(main) = main {
                if let Some((p, _)) = main.params.iter().find(|(_, d)| d.is_none()) {
                    return Err(ScriptError::runtime(
                        main.line,
                        format!("program `{}` needs an argument `{p}`", main.name),
                    ));
                }
                self.call_user(&main, Vec::new(), Vec::new(), main.line)?;
            }
            return Ok(());
        }
        // top-level statements form the program; they assign globals
        match self.exec_block(program)? {
            Flow::Normal | Flow::Return(_) => Ok(()),
            Flow::Break | Flow::Continue => Err(ScriptError::runtime(
                self.line,
                "`break`/`continue` outside a loop",
            )),
        }
    }

    fn host_err(&self, line: usize, e: HostError) -> ScriptError {
        match e {
            HostError::Stopped(reason) => ScriptError::stopped(line, reason),
            HostError::Failed(msg) => ScriptError::runtime(line, msg),
        }
    }

    fn tick(&mut self, line: usize) -> R<()> {
        self.line = line;
        self.steps += 1;
        if self.steps > MAX_STEPS_WITHOUT_YIELD {
            return Err(ScriptError::runtime(
                line,
                format!(
                    "{MAX_STEPS_WITHOUT_YIELD} statements without sync(), sleep() or a motion: infinite loop detected"
                ),
            ));
        }
        if self.thread_id == 0
            && let Some(f) = lock_of(&self.shared.table).failure.clone()
        {
            return Err(f);
        }
        self.host.poll().map_err(|e| self.host_err(line, e))
    }

    fn yielded(&mut self) {
        self.steps = 0;
    }

    fn exec_block(&mut self, stmts: &[Stmt]) -> R<Flow> {
        for s in stmts {
            match self.exec(s)? {
                Flow::Normal => {}
                other => return Ok(other),
            }
        }
        Ok(Flow::Normal)
    }

    fn exec(&mut self, stmt: &Stmt) -> R<Flow> {
        let line = stmt.line;
        self.tick(line)?;
        match &stmt.kind {
            StmtKind::Expr(e) => {
                if let ExprKind::Name(n) = &e.kind {
                    match n.as_str() {
                        "enter_critical" => {
                            self.enter_critical(line)?;
                            return Ok(Flow::Normal);
                        }
                        "exit_critical" => {
                            self.exit_critical();
                            return Ok(Flow::Normal);
                        }
                        _ => {}
                    }
                }
                self.eval(e)?;
            }
            StmtKind::Assign {
                target,
                value,
                scope,
            } => {
                let v = self.eval(value)?;
                self.assign(target, v, *scope, line)?;
            }
            StmtKind::If {
                branches,
                otherwise,
            } => {
                for (cond, body) in branches {
                    if self.truth(cond, "if")? {
                        return self.exec_block(body);
                    }
                }
                return self.exec_block(otherwise);
            }
            StmtKind::While { cond, body } => {
                while self.truth(cond, "while")? {
                    match self.exec_block(body)? {
                        Flow::Break => break,
                        Flow::Return(v) => return Ok(Flow::Return(v)),
                        Flow::Normal | Flow::Continue => {}
                    }
                    self.tick(line)?;
                }
            }
            StmtKind::Def(d) => {
                self.functions.insert(d.name.clone(), d.clone());
            }
            StmtKind::Thread(d) => {
                self.threads.insert(d.name.clone(), d.clone());
            }
            StmtKind::Run {
                handle,
                thread,
                scope,
            } => {
                let h = self.spawn_thread(thread, line)?;
                self.assign(&Target::Name(handle.clone()), h, *scope, line)?;
            }
            StmtKind::Join(h) => {
                let v = self.lookup(h, line)?;
                self.join_thread(&v, line)?;
            }
            StmtKind::Kill(h) => {
                let v = self.lookup(h, line)?;
                self.kill_thread(&v);
            }
            StmtKind::Return(e) => {
                let v = match e {
                    Some(e) => self.eval(e)?,
                    None => Value::None,
                };
                return Ok(Flow::Return(v));
            }
            StmtKind::Break => return Ok(Flow::Break),
            StmtKind::Continue => return Ok(Flow::Continue),
            StmtKind::Halt => return Err(ScriptError::stopped(line, "halt")),
        }
        Ok(Flow::Normal)
    }

    fn truth(&mut self, cond: &Expr, construct: &str) -> R<bool> {
        let v = self.eval(cond)?;
        match v {
            Value::Bool(b) => Ok(b),
            Value::Int(i) => Ok(i != 0),
            Value::Float(f) => Ok(f != 0.0),
            other => Err(ScriptError::runtime(
                cond.line,
                format!(
                    "`{construct}` condition is a {}, expected a bool",
                    other.type_name()
                ),
            )),
        }
    }

    fn frame(&mut self) -> &mut Frame {
        if self.frames.is_empty() {
            self.frames.push(Frame::default());
        }
        let last = self.frames.len() - 1;
        &mut self.frames[last]
    }

    fn is_global_here(&self, name: &str) -> bool {
        match self.frames.last() {
            None => true,
            Some(f) => {
                self.frames.len() == 1
                    || f.declared_global.contains(name)
                    || (!f.locals.contains_key(name) && lock_of(&self.globals).contains_key(name))
            }
        }
    }

    fn assign(&mut self, target: &Target, v: Value, scope: Option<bool>, line: usize) -> R<()> {
        match target {
            Target::Name(name) => {
                match scope {
                    Some(true) => {
                        self.frame().declared_global.insert(name.clone());
                        lock_of(&self.globals).insert(name.clone(), v);
                    }
                    Some(false) => {
                        self.frame().locals.insert(name.clone(), v);
                    }
                    None => {
                        if self.is_global_here(name) {
                            lock_of(&self.globals).insert(name.clone(), v);
                        } else {
                            self.frame().locals.insert(name.clone(), v);
                        }
                    }
                }
                Ok(())
            }
            Target::Index(name, index) => {
                let idx = self.eval(index)?;
                let global = self.is_global_here(name);
                let globals = self.globals.clone();
                let mut guard = lock_of(&globals);
                let slot = if global {
                    guard.get_mut(name)
                } else {
                    self.frames.last_mut().and_then(|f| f.locals.get_mut(name))
                };
                let Some(slot) = slot else {
                    return Err(ScriptError::runtime(
                        line,
                        format!("variable `{name}` is not defined"),
                    ));
                };
                let i = index_of(&idx, line)?;
                match slot {
                    Value::List(items) => {
                        let len = items.len();
                        let Some(cell) = items.get_mut(i) else {
                            return Err(ScriptError::runtime(
                                line,
                                format!("index {i} out of range for `{name}` (length {len})"),
                            ));
                        };
                        *cell = v;
                    }
                    Value::Pose(p) => {
                        let Some(x) = v.as_f64() else {
                            return Err(ScriptError::runtime(
                                line,
                                format!("pose element must be a number, not a {}", v.type_name()),
                            ));
                        };
                        let Some(cell) = p.get_mut(i) else {
                            return Err(ScriptError::runtime(
                                line,
                                format!("index {i} out of range for pose `{name}`"),
                            ));
                        };
                        *cell = x;
                    }
                    other => {
                        return Err(ScriptError::runtime(
                            line,
                            format!("`{name}` is a {}, it cannot be indexed", other.type_name()),
                        ));
                    }
                }
                Ok(())
            }
        }
    }

    fn lookup(&self, name: &str, line: usize) -> R<Value> {
        if let Some(f) = self.frames.last()
            && !f.declared_global.contains(name)
            && let Some(v) = f.locals.get(name)
        {
            return Ok(v.clone());
        }
        if let Some(v) = lock_of(&self.globals).get(name) {
            return Ok(v.clone());
        }
        // variables of enclosing (calling) functions, innermost first
        for f in self.frames.iter().rev().skip(1) {
            if let Some(v) = f.locals.get(name) {
                return Ok(v.clone());
            }
        }
        match name {
            "pi" => Ok(Value::Float(std::f64::consts::PI)),
            _ => Err(ScriptError::runtime(
                line,
                format!("variable `{name}` is not defined"),
            )),
        }
    }

    fn eval(&mut self, e: &Expr) -> R<Value> {
        let line = e.line;
        Ok(match &e.kind {
            ExprKind::Int(v) => Value::Int(*v),
            ExprKind::Float(v) => Value::Float(*v),
            ExprKind::Bool(b) => Value::Bool(*b),
            ExprKind::Str(s) => Value::Str(s.clone()),
            ExprKind::List(items) => {
                let mut out = Vec::with_capacity(items.len());
                for i in items {
                    out.push(self.eval(i)?);
                }
                Value::List(out)
            }
            ExprKind::Pose(items) => {
                let mut p = [0.0; 6];
                for (k, i) in items.iter().enumerate() {
                    let v = self.eval(i)?;
                    p[k] = v.as_f64().ok_or_else(|| {
                        ScriptError::runtime(
                            line,
                            format!("pose element {k} is a {}, expected a number", v.type_name()),
                        )
                    })?;
                }
                Value::Pose(p)
            }
            ExprKind::Name(n) => self.lookup(n, line)?,
            ExprKind::Call { name, args, named } => {
                let mut pos = Vec::with_capacity(args.len());
                for a in args {
                    pos.push(self.eval(a)?);
                }
                let mut nv = Vec::with_capacity(named.len());
                for (n, a) in named {
                    nv.push((n.clone(), self.eval(a)?));
                }
                if let Some(f) = self.functions.get(name).cloned() {
                    self.call_user(&f, pos, nv, line)?
                } else {
                    self.line = line;
                    self.builtin(
                        name,
                        Args {
                            function: name,
                            line,
                            pos,
                            named: nv,
                        },
                    )?
                }
            }
            ExprKind::Index { base, index } => {
                let b = self.eval(base)?;
                let i = self.eval(index)?;
                let i = index_of(&i, line)?;
                match &b {
                    Value::List(items) => items.get(i).cloned().ok_or_else(|| {
                        ScriptError::runtime(
                            line,
                            format!(
                                "index {i} out of range for a list of length {}",
                                items.len()
                            ),
                        )
                    })?,
                    Value::Pose(p) => Value::Float(*p.get(i).ok_or_else(|| {
                        ScriptError::runtime(line, format!("index {i} out of range for a pose"))
                    })?),
                    other => {
                        return Err(ScriptError::runtime(
                            line,
                            format!("a {} cannot be indexed", other.type_name()),
                        ));
                    }
                }
            }
            ExprKind::Field { base, field } => {
                let b = self.eval(base)?;
                let k = ["x", "y", "z", "rx", "ry", "rz"]
                    .iter()
                    .position(|f| f == field);
                match (&b, k) {
                    (Value::Pose(p), Some(k)) => Value::Float(p[k]),
                    _ => {
                        return Err(ScriptError::runtime(
                            line,
                            format!("`.{field}` is not a field of a {}", b.type_name()),
                        ));
                    }
                }
            }
            ExprKind::Unary(op, inner) => {
                let v = self.eval(inner)?;
                match (op, v) {
                    (UnOp::Neg, Value::Int(i)) => Value::Int(i.wrapping_neg()),
                    (UnOp::Neg, Value::Float(f)) => Value::Float(-f),
                    (UnOp::Neg, Value::Pose(p)) => Value::Pose(p.map(|x| -x)),
                    (UnOp::Not, Value::Bool(b)) => Value::Bool(!b),
                    (UnOp::Not, Value::Int(i)) => Value::Bool(i == 0),
                    (op, v) => {
                        let sym = if *op == UnOp::Neg { "-" } else { "not" };
                        return Err(ScriptError::runtime(
                            line,
                            format!("`{sym}` cannot be applied to a {}", v.type_name()),
                        ));
                    }
                }
            }
            ExprKind::Binary(BinOp::And, l, r) => {
                Value::Bool(self.truth(l, "and")? && self.truth(r, "and")?)
            }
            ExprKind::Binary(BinOp::Or, l, r) => {
                Value::Bool(self.truth(l, "or")? || self.truth(r, "or")?)
            }
            ExprKind::Binary(op, l, r) => {
                let a = self.eval(l)?;
                let b = self.eval(r)?;
                binary(*op, a, b, line)?
            }
        })
    }

    fn call_user(
        &mut self,
        f: &Arc<FuncDef>,
        pos: Vec<Value>,
        named: Vec<(String, Value)>,
        line: usize,
    ) -> R<Value> {
        if f.secondary {
            // secondary programs run like functions here; motion inside them is refused by name
        }
        if self.frames.len() > MAX_CALL_DEPTH {
            return Err(ScriptError::runtime(
                line,
                format!(
                    "call of `{}`: calls nested deeper than {MAX_CALL_DEPTH}",
                    f.name
                ),
            ));
        }
        if pos.len() > f.params.len() {
            return Err(ScriptError::runtime(
                line,
                format!(
                    "`{}` takes {} arguments, {} given",
                    f.name,
                    f.params.len(),
                    pos.len()
                ),
            ));
        }
        let mut frame = Frame::default();
        let mut pos = pos.into_iter();
        for (pname, default) in &f.params {
            let v = if let Some(v) = pos.next() {
                v
            } else if let Some((_, v)) = named.iter().find(|(n, _)| n == pname) {
                v.clone()
            } else if let Some(d) = default {
                self.eval(d)?
            } else {
                return Err(ScriptError::runtime(
                    line,
                    format!("`{}` is missing the argument `{pname}`", f.name),
                ));
            };
            frame.locals.insert(pname.clone(), v);
        }
        if let Some((n, _)) = named
            .iter()
            .find(|(n, _)| !f.params.iter().any(|(p, _)| p == n))
        {
            return Err(ScriptError::runtime(
                line,
                format!("`{}` has no parameter `{n}`", f.name),
            ));
        }
        self.frames.push(frame);
        let result = self.exec_block(&f.body);
        self.frames.pop();
        match result? {
            Flow::Return(v) => Ok(v),
            Flow::Normal => Ok(Value::None),
            Flow::Break | Flow::Continue => Err(ScriptError::runtime(
                line,
                format!("`break`/`continue` outside a loop in `{}`", f.name),
            )),
        }
    }

    fn motion(&mut self, line: usize, req: MotionRequest) -> R<Value> {
        let r = self.host.motion(req);
        self.yielded();
        r.map_err(|e| self.host_err(line, e))?;
        Ok(Value::None)
    }

    fn builtin(&mut self, name: &str, mut a: Args<'_>) -> R<Value> {
        let line = a.line;
        let v = match name {
            // --- motion
            "movej" => {
                let q = a.joints_or_pose(0, "q", self.host.arm(), self.host.readout().actual_q)?;
                let acc = a.num(1, "a", Some(1.4))?;
                let v = a.num(2, "v", Some(1.05))?;
                let t = a.num(3, "t", Some(0.0))?;
                let r = a.num(4, "r", Some(0.0))?;
                a.finish(5)?;
                return self.motion(
                    line,
                    MotionRequest::MoveJ {
                        target: q,
                        a: acc,
                        v,
                        t,
                        r,
                    },
                );
            }
            "movel" => {
                let target = a.pose_or_joints(0, "pose", self.host.arm())?;
                let acc = a.num(1, "a", Some(1.2))?;
                let v = a.num(2, "v", Some(0.25))?;
                let t = a.num(3, "t", Some(0.0))?;
                let r = a.num(4, "r", Some(0.0))?;
                a.finish(5)?;
                return self.motion(
                    line,
                    MotionRequest::MoveL {
                        target,
                        a: acc,
                        v,
                        t,
                        r,
                    },
                );
            }
            "servoj" => {
                let q = a.vec6(0, "q")?;
                let _ = a.num(1, "a", Some(0.0))?;
                let _ = a.num(2, "v", Some(0.0))?;
                let t = a.num(3, "t", Some(0.002))?;
                let lookahead_time = a.num(4, "lookahead_time", Some(0.1))?;
                let gain = a.num(5, "gain", Some(300.0))?;
                a.finish(6)?;
                return self.motion(
                    line,
                    MotionRequest::ServoJ {
                        target: q,
                        t,
                        lookahead_time,
                        gain,
                    },
                );
            }
            "speedj" => {
                let qd = a.vec6(0, "qd")?;
                let acc = a.num(1, "a", None)?;
                let t = a.num(2, "t", Some(0.0))?;
                a.finish(3)?;
                return self.motion(line, MotionRequest::SpeedJ { qd, a: acc, t });
            }
            "speedl" => {
                // tool speed [vx, vy, vz, wx, wy, wz] in the base frame, re-resolved into joint
                // speeds every controller tick (see `speedl_joint_speeds`); `t` = 0: one tick
                // (ur_rtde's speed thread calls it in a loop), else `t` seconds of ticks
                let xd = a.vec6(0, "xd")?;
                let acc = a.num(1, "a", None)?;
                let t = a.num(2, "t", Some(0.0))?;
                let _ = a.opt(3, "aRot");
                a.finish(4)?;
                let dt = self.host.step_time();
                let ticks = ((t / dt).round() as u64).max(1);
                for _ in 0..ticks {
                    let (qd, joint_acc) = self.speedl_joint_speeds(xd, acc, line)?;
                    self.motion(
                        line,
                        MotionRequest::SpeedJ {
                            qd,
                            a: joint_acc,
                            t: dt,
                        },
                    )?;
                }
                return Ok(Value::None);
            }
            "stopj" => {
                let acc = a.num(0, "a", None)?;
                a.finish(1)?;
                return self.motion(line, MotionRequest::StopJ { a: acc });
            }
            "stopl" => {
                // tool deceleration (m/s²) mapped onto joint deceleration of the same number
                let acc = a.num(0, "a", None)?;
                a.finish(1)?;
                return self.motion(line, MotionRequest::StopJ { a: acc });
            }
            "sleep" => {
                let t = a.num(0, "t", None)?;
                a.finish(1)?;
                if !(t.is_finite() && t >= 0.0) {
                    return Err(ScriptError::runtime(
                        line,
                        format!("sleep({t}): the time must be a finite number ≥ 0"),
                    ));
                }
                let r = self.host.sleep(t);
                self.yielded();
                r.map_err(|e| self.host_err(line, e))?;
                Value::None
            }
            "sync" => {
                a.finish(0)?;
                let r = self.host.sync();
                self.yielded();
                r.map_err(|e| self.host_err(line, e))?;
                Value::None
            }
            // --- state
            "get_actual_joint_positions" => {
                a.finish(0)?;
                Value::from_vector6(self.host.readout().actual_q)
            }
            "get_target_joint_positions" => {
                a.finish(0)?;
                Value::from_vector6(self.host.readout().target_q)
            }
            "get_actual_joint_speeds" => {
                a.finish(0)?;
                Value::from_vector6(self.host.readout().actual_qd)
            }
            "get_actual_tcp_pose" => {
                a.finish(0)?;
                Value::Pose(self.host.readout().actual_tcp)
            }
            "get_target_tcp_pose" => {
                a.finish(0)?;
                Value::Pose(self.host.readout().target_tcp)
            }
            "get_forward_kin" => {
                let q = match a.opt(0, "q") {
                    Some(_) => a.vec6(0, "q")?,
                    None => self.host.readout().actual_q,
                };
                a.finish(2)?;
                Value::Pose(self.host.arm().fk(&q).to_ur())
            }
            "get_inverse_kin" => {
                let x = a.pose(0, "x")?;
                let qnear = match a.opt(1, "qnear") {
                    Some(_) => a.vec6(1, "qnear")?,
                    None => self.host.readout().actual_q,
                };
                a.finish(5)?;
                match self.host.arm().ik_nearest(&Pose::from_ur(x), &qnear) {
                    Some(q) => Value::from_vector6(q),
                    None => {
                        return Err(ScriptError::runtime(
                            line,
                            format!("get_inverse_kin: no solution for p{x:?}"),
                        ));
                    }
                }
            }
            "get_inverse_kin_has_solution" => {
                let x = a.pose(0, "pose")?;
                let qnear = match a.opt(1, "qnear") {
                    Some(_) => a.vec6(1, "qnear")?,
                    None => self.host.readout().actual_q,
                };
                a.finish(4)?;
                Value::Bool(
                    self.host
                        .arm()
                        .ik_nearest(&Pose::from_ur(x), &qnear)
                        .is_some(),
                )
            }
            "is_within_safety_limits" => {
                // joints: within the joint position limits; a pose: reachable (an IK solution
                // within the limits). The safety planes and tool limits of an installation are
                // not simulated.
                let arm = self.host.arm();
                let v = a.any(0, "pose")?;
                a.finish(1)?;
                let ok = match v {
                    Value::Pose(p) => arm
                        .ik_nearest(&Pose::from_ur(p), &self.host.readout().actual_q)
                        .is_some(),
                    other => {
                        let q = other.as_vector6().ok_or_else(|| {
                            ScriptError::runtime(
                                line,
                                format!(
                                    "is_within_safety_limits: expected a pose or 6 joint values, got {other}"
                                ),
                            )
                        })?;
                        arm.model.limit_violation(&q).is_none()
                    }
                };
                Value::Bool(ok)
            }
            "is_steady" => {
                a.finish(0)?;
                Value::Bool(self.host.readout().actual_qd.iter().all(|v| v.abs() < 1e-4))
            }
            "force_mode_set_gain_scaling" | "force_mode_set_damping" => {
                // parameters of force mode; force mode itself is not simulated (`force_mode`
                // is a runtime error), so they only need to be valid
                let (pname, lo, hi) = if name == "force_mode_set_damping" {
                    ("damping", 0.0, 1.0)
                } else {
                    ("scaling", 0.0, 2.0)
                };
                let x = a.num(0, pname, None)?;
                a.finish(1)?;
                if !(lo..=hi).contains(&x) {
                    return Err(ScriptError::runtime(
                        line,
                        format!("{name}({x}): `{pname}` must be within [{lo}, {hi}]"),
                    ));
                }
                Value::None
            }
            "set_standard_digital_out"
            | "set_configurable_digital_out"
            | "set_tool_digital_out"
            | "get_standard_digital_out"
            | "get_configurable_digital_out"
            | "get_tool_digital_out" => {
                let (base, count) = if name.contains("standard") {
                    (0, 8)
                } else if name.contains("configurable") {
                    (8, 8)
                } else {
                    (16, 2)
                };
                let n = a.int(0, "n")?;
                if !(0..count).contains(&n) {
                    return Err(ScriptError::runtime(
                        line,
                        format!("{name}: output {n} outside 0…{}", count - 1),
                    ));
                }
                let bit = base + n as u32;
                if name.starts_with("set_") {
                    let b = a.boolean(1, "b")?;
                    a.finish(2)?;
                    self.host.set_digital_out(bit, b);
                    Value::None
                } else {
                    a.finish(1)?;
                    Value::Bool(self.host.digital_outputs() >> bit & 1 == 1)
                }
            }
            "get_steptime" => {
                a.finish(0)?;
                Value::Float(self.host.step_time())
            }
            "set_tcp" => {
                let p = a.pose(0, "pose")?;
                a.finish(1)?;
                self.host.set_tcp(p);
                Value::None
            }
            "set_payload" | "set_target_payload" | "set_payload_mass" | "set_payload_cog"
            | "set_gravity" => Value::None,
            // --- registers
            "read_input_integer_register" => self.read_reg(&mut a, RegisterId::InputInt)?,
            "read_input_float_register" => self.read_reg(&mut a, RegisterId::InputDouble)?,
            "read_input_boolean_register" => self.read_reg(&mut a, RegisterId::InputBit)?,
            "read_output_integer_register" => self.read_reg(&mut a, RegisterId::OutputInt)?,
            "read_output_float_register" => self.read_reg(&mut a, RegisterId::OutputDouble)?,
            "read_output_boolean_register" => self.read_reg(&mut a, RegisterId::OutputBit)?,
            "write_output_integer_register" => {
                let i = a.int(0, "address")?;
                let v = a.int(1, "value")?;
                a.finish(2)?;
                let v = i32::try_from(v).map_err(|_| {
                    ScriptError::runtime(
                        line,
                        format!("write_output_integer_register: {v} does not fit in 32 bits"),
                    )
                })?;
                self.write_reg(
                    line,
                    RegisterId::OutputInt(reg_index(i, line, name)?),
                    RegisterValue::Int(v),
                )?
            }
            "write_output_float_register" => {
                let i = a.int(0, "address")?;
                let v = a.num(1, "value", None)?;
                a.finish(2)?;
                self.write_reg(
                    line,
                    RegisterId::OutputDouble(reg_index(i, line, name)?),
                    RegisterValue::Double(v),
                )?
            }
            "write_output_boolean_register" => {
                let i = a.int(0, "address")?;
                let v = a.boolean(1, "value")?;
                a.finish(2)?;
                self.write_reg(
                    line,
                    RegisterId::OutputBit(reg_index(i, line, name)?),
                    RegisterValue::Bit(v),
                )?
            }
            "rtde_set_watchdog" => {
                let var = a.string(0, "variable_name")?;
                let freq = a.num(1, "min_frequency", None)?;
                let action = match a.opt(2, "action") {
                    None => WatchdogAction::Pause,
                    Some(_) => match a.string(2, "action")?.as_str() {
                        "ignore" => WatchdogAction::Ignore,
                        "pause" => WatchdogAction::Pause,
                        "stop" => WatchdogAction::Stop,
                        other => {
                            return Err(ScriptError::runtime(
                                line,
                                format!(
                                    "rtde_set_watchdog: unknown action \"{other}\" (ignore, pause, stop)"
                                ),
                            ));
                        }
                    },
                };
                a.finish(3)?;
                self.host
                    .set_watchdog(&var, freq, action)
                    .map_err(|e| self.host_err(line, e))?;
                Value::None
            }
            // --- messages
            "textmsg" => {
                let s1 = a.any(0, "s1")?;
                let s2 = a.opt(1, "s2").map(|v| v.to_string()).unwrap_or_default();
                a.finish(2)?;
                self.host.textmsg(&format!("{s1}{s2}"));
                Value::None
            }
            "popup" => {
                let s = a.any(0, "s")?.to_string();
                let title = a
                    .opt(1, "title")
                    .map(|v| v.to_string())
                    .unwrap_or_else(|| "Popup".into());
                let _warning = a.opt(2, "warning");
                let _error = a.opt(3, "error");
                let blocking = match a.opt(4, "blocking") {
                    Some(_) => a.boolean(4, "blocking")?,
                    None => false,
                };
                a.finish(5)?;
                let r = self.host.popup(&s, &title, blocking);
                self.yielded();
                r.map_err(|e| self.host_err(line, e))?;
                Value::None
            }
            // --- sockets
            "socket_open" => {
                let addr = a.string(0, "address")?;
                let port = a.int(1, "port")?;
                let sock = a.opt_string(2, "socket_name")?;
                a.finish(3)?;
                let ok = self.sockets.open(&addr, port, &sock);
                self.yielded();
                Value::Bool(ok)
            }
            "socket_close" => {
                let sock = a.opt_string(0, "socket_name")?;
                a.finish(1)?;
                self.sockets.close(&sock);
                Value::None
            }
            "socket_send_string" | "socket_send_line" => {
                let s = a.any(0, "str")?.to_string();
                let sock = a.opt_string(1, "socket_name")?;
                a.finish(2)?;
                let mut bytes = s.into_bytes();
                if name == "socket_send_line" {
                    bytes.push(b'\n');
                }
                Value::Bool(self.sockets.send(&sock, &bytes))
            }
            "socket_send_byte" => {
                let v = a.int(0, "value")?;
                let sock = a.opt_string(1, "socket_name")?;
                a.finish(2)?;
                Value::Bool(self.sockets.send(&sock, &[(v & 0xff) as u8]))
            }
            "socket_send_int" => {
                let v = a.int(0, "value")?;
                let sock = a.opt_string(1, "socket_name")?;
                a.finish(2)?;
                Value::Bool(self.sockets.send(&sock, &(v as i32).to_be_bytes()))
            }
            "socket_read_ascii_float" => {
                let n = a.int(0, "number")?;
                let sock = a.opt_string(1, "socket_name")?;
                let timeout = a.num(2, "timeout", Some(2.0))?;
                a.finish(3)?;
                let n = usize::try_from(n)
                    .ok()
                    .filter(|n| (1..=sockets::MAX_ASCII_FLOATS).contains(n))
                    .ok_or_else(|| {
                        ScriptError::runtime(
                            line,
                            format!(
                                "socket_read_ascii_float: number must be 1…{}",
                                sockets::MAX_ASCII_FLOATS
                            ),
                        )
                    })?;
                let got = self.read_socket(line, &sock, timeout, |buf| {
                    sockets::extract_ascii_floats(buf, n)
                })?;
                let mut out = Vec::with_capacity(n + 1);
                match got.flatten() {
                    Some(vals) => {
                        out.push(Value::Float(n as f64));
                        out.extend(vals.into_iter().map(Value::Float));
                    }
                    None => {
                        out.push(Value::Float(0.0));
                        out.extend(std::iter::repeat_n(Value::Float(f64::NAN), n));
                    }
                }
                Value::List(out)
            }
            "socket_read_string" => {
                let sock = a.opt_string(0, "socket_name")?;
                let prefix = a
                    .opt(1, "prefix")
                    .map(|v| v.to_string())
                    .unwrap_or_default();
                let suffix = a
                    .opt(2, "suffix")
                    .map(|v| v.to_string())
                    .unwrap_or_default();
                let _escape = a.opt(3, "interpret_escape");
                let timeout = a.num(4, "timeout", Some(2.0))?;
                a.finish(5)?;
                let got = self.read_socket(line, &sock, timeout, |buf| {
                    sockets::extract_string(buf, &prefix, &suffix)
                })?;
                Value::Str(got.unwrap_or_default().into())
            }
            "socket_read_line" => {
                let sock = a.opt_string(0, "socket_name")?;
                let timeout = a.num(1, "timeout", Some(2.0))?;
                a.finish(2)?;
                let got = self.read_socket(line, &sock, timeout, |buf| {
                    sockets::extract_string(buf, "", "\n")
                })?;
                Value::Str(
                    got.map(|s| s.trim_end_matches('\r').to_string())
                        .unwrap_or_default()
                        .into(),
                )
            }
            "socket_read_byte_list" => {
                let n = a.int(0, "number")?;
                let sock = a.opt_string(1, "socket_name")?;
                let timeout = a.num(2, "timeout", Some(2.0))?;
                a.finish(3)?;
                let n = usize::try_from(n)
                    .ok()
                    .filter(|n| (1..=30).contains(n))
                    .ok_or_else(|| {
                        ScriptError::runtime(line, "socket_read_byte_list: number must be 1…30")
                    })?;
                let got =
                    self.read_socket(line, &sock, timeout, |buf| sockets::extract_bytes(buf, n))?;
                match got {
                    Some(b) => {
                        let mut out = vec![Value::Int(n as i64)];
                        out.extend(b.into_iter().map(|x| Value::Int(i64::from(x))));
                        Value::List(out)
                    }
                    None => Value::List(std::iter::repeat_n(Value::Int(0), n + 1).collect()),
                }
            }
            "socket_read_binary_integer" => {
                let n = a.int(0, "number")?;
                let sock = a.opt_string(1, "socket_name")?;
                let timeout = a.num(2, "timeout", Some(2.0))?;
                a.finish(3)?;
                let n = usize::try_from(n)
                    .ok()
                    .filter(|n| (1..=30).contains(n))
                    .ok_or_else(|| {
                        ScriptError::runtime(
                            line,
                            "socket_read_binary_integer: number must be 1…30",
                        )
                    })?;
                let got = self.read_socket(line, &sock, timeout, |buf| {
                    sockets::extract_bytes(buf, 4 * n)
                })?;
                match got {
                    Some(b) => {
                        let mut out = vec![Value::Int(n as i64)];
                        out.extend(b.chunks_exact(4).map(|c| {
                            Value::Int(i64::from(i32::from_be_bytes([c[0], c[1], c[2], c[3]])))
                        }));
                        Value::List(out)
                    }
                    None => Value::List(std::iter::repeat_n(Value::Int(0), n + 1).collect()),
                }
            }
            // --- strings and math
            "to_str" | "str" => {
                let v = a.any(0, "val")?;
                a.finish(1)?;
                Value::Str(v.to_string().into())
            }
            "str_cat" => {
                let x = a.any(0, "op1")?;
                let y = a.any(1, "op2")?;
                a.finish(2)?;
                Value::Str(format!("{x}{y}").into())
            }
            "str_len" => {
                let s = a.string(0, "str")?;
                a.finish(1)?;
                Value::Int(s.chars().count() as i64)
            }
            "length" | "get_list_length" => {
                let v = a.any(0, "v")?;
                a.finish(1)?;
                match v {
                    Value::List(l) => Value::Int(l.len() as i64),
                    Value::Pose(_) => Value::Int(6),
                    Value::Str(s) => Value::Int(s.chars().count() as i64),
                    other => {
                        return Err(ScriptError::runtime(
                            line,
                            format!("{name}: a {} has no length", other.type_name()),
                        ));
                    }
                }
            }
            "to_num" => {
                let s = a.string(0, "str")?;
                a.finish(1)?;
                let t = s.trim();
                if let Ok(i) = t.parse::<i64>() {
                    Value::Int(i)
                } else if let Ok(f) = t.parse::<f64>() {
                    Value::Float(f)
                } else {
                    return Err(ScriptError::runtime(
                        line,
                        format!("to_num: \"{s}\" is not a number"),
                    ));
                }
            }
            "floor" | "ceil" | "round" => {
                let x = a.num(0, "f", None)?;
                a.finish(1)?;
                let y = match name {
                    "floor" => x.floor(),
                    "ceil" => x.ceil(),
                    _ => x.round(),
                };
                if !y.is_finite() || y.abs() > 9.0e15 {
                    return Err(ScriptError::runtime(
                        line,
                        format!("{name}({x}): result is not a representable integer"),
                    ));
                }
                Value::Int(y as i64)
            }
            "sqrt" | "sin" | "cos" | "tan" | "asin" | "acos" | "atan" | "log" | "d2r" | "r2d"
            | "fabs" | "norm" | "abs" | "exp" => {
                let arg = a.any(0, "x")?;
                a.finish(1)?;
                if matches!(name, "norm") {
                    match &arg {
                        Value::List(_) | Value::Pose(_) => {
                            let v = arg.as_vector6().map(|v| v.to_vec()).or_else(|| match &arg {
                                Value::List(l) => l.iter().map(|x| x.as_f64()).collect(),
                                _ => None,
                            });
                            let Some(v) = v else {
                                return Err(ScriptError::runtime(
                                    line,
                                    "norm: the list must hold numbers",
                                ));
                            };
                            return Ok(Value::Float(v.iter().map(|x| x * x).sum::<f64>().sqrt()));
                        }
                        _ => {}
                    }
                }
                if let (Value::Int(i), "abs" | "norm") = (&arg, name) {
                    return Ok(Value::Int(i.wrapping_abs()));
                }
                let x = arg.as_f64().ok_or_else(|| {
                    ScriptError::runtime(
                        line,
                        format!("{name}: expected a number, got a {}", arg.type_name()),
                    )
                })?;
                let y = match name {
                    "sqrt" if x < 0.0 => {
                        return Err(ScriptError::runtime(
                            line,
                            format!("sqrt({x}): negative argument"),
                        ));
                    }
                    "sqrt" => x.sqrt(),
                    "sin" => x.sin(),
                    "cos" => x.cos(),
                    "tan" => x.tan(),
                    "asin" | "acos" if !(-1.0..=1.0).contains(&x) => {
                        return Err(ScriptError::runtime(
                            line,
                            format!("{name}({x}): argument outside [-1, 1]"),
                        ));
                    }
                    "asin" => x.asin(),
                    "acos" => x.acos(),
                    "atan" => x.atan(),
                    "log" if x <= 0.0 => {
                        return Err(ScriptError::runtime(
                            line,
                            format!("log({x}): argument must be > 0"),
                        ));
                    }
                    "log" => x.ln(),
                    "exp" => x.exp(),
                    "d2r" => x.to_radians(),
                    "r2d" => x.to_degrees(),
                    _ => x.abs(),
                };
                Value::Float(y)
            }
            "atan2" => {
                let y = a.num(0, "y", None)?;
                let x = a.num(1, "x", None)?;
                a.finish(2)?;
                Value::Float(y.atan2(x))
            }
            "pow" => {
                let b = a.num(0, "base", None)?;
                let e = a.num(1, "exponent", None)?;
                a.finish(2)?;
                Value::Float(b.powf(e))
            }
            "pose_trans" => {
                let p1 = a.pose(0, "p_from")?;
                let p2 = a.pose(1, "p_from_to")?;
                a.finish(2)?;
                Value::Pose((Pose::from_ur(p1) * Pose::from_ur(p2)).to_ur())
            }
            "pose_add" | "pose_sub" => {
                let p1 = Pose::from_ur(a.pose(0, "p_1")?);
                let p2 = Pose::from_ur(a.pose(1, "p_2")?);
                a.finish(2)?;
                let out = if name == "pose_add" {
                    Pose {
                        rotation: p2.rotation * p1.rotation,
                        translation: p1.translation + p2.translation,
                    }
                } else {
                    Pose {
                        rotation: p1.rotation * p2.rotation.transpose(),
                        translation: p1.translation - p2.translation,
                    }
                };
                Value::Pose(out.to_ur())
            }
            "get_tcp_offset" => {
                a.finish(0)?;
                Value::Pose(self.host.arm().flange_from_tcp().to_ur())
            }
            "pose_inv" => {
                let p = a.pose(0, "p_from")?;
                a.finish(1)?;
                Value::Pose(Pose::from_ur(p).inverse().to_ur())
            }
            "pose_dist" => {
                let p1 = a.pose(0, "p_from")?;
                let p2 = a.pose(1, "p_to")?;
                a.finish(2)?;
                Value::Float(
                    ((p1[0] - p2[0]).powi(2) + (p1[1] - p2[1]).powi(2) + (p1[2] - p2[2]).powi(2))
                        .sqrt(),
                )
            }
            "point_dist" => {
                let p1 = a.pose(0, "p_from")?;
                let p2 = a.pose(1, "p_to")?;
                a.finish(2)?;
                Value::Float(
                    ((p1[0] - p2[0]).powi(2) + (p1[1] - p2[1]).powi(2) + (p1[2] - p2[2]).powi(2))
                        .sqrt(),
                )
            }
            _ => {
                return Err(ScriptError::runtime(
                    line,
                    format!(
                        "`{name}()` is not defined (not a function of this program nor a URScript function the simulated controller supports)"
                    ),
                ));
            }
        };
        Ok(v)
    }

    /// The joint speeds that move the TCP by `xd·h` in `h` = 10 ms from the current joints
    /// (nearest IK branch), and the joint acceleration that matches the tool acceleration `a`
    /// (scaled like the speeds).
    fn speedl_joint_speeds(&self, xd: [f64; 6], a: f64, line: usize) -> R<([f64; 6], f64)> {
        let q = self.host.readout().actual_q;
        let arm = self.host.arm();
        let h = 0.01;
        let now = arm.fk(&q);
        let step = Pose::from_ur([xd[0] * h, xd[1] * h, xd[2] * h, 0.0, 0.0, 0.0]);
        let turn = Pose::from_ur([0.0, 0.0, 0.0, xd[3] * h, xd[4] * h, xd[5] * h]);
        let goal = Pose {
            rotation: turn.rotation * now.rotation,
            translation: now.translation + step.translation,
        };
        let q2 = arm.ik_nearest(&goal, &q).ok_or_else(|| {
            ScriptError::runtime(
                line,
                format!(
                    "speedl: no inverse kinematics solution along {xd:?} from the current pose"
                ),
            )
        })?;
        let qd: [f64; 6] = std::array::from_fn(|j| (q2[j] - q[j]) / h);
        let tool = (xd[0] * xd[0] + xd[1] * xd[1] + xd[2] * xd[2]).sqrt();
        let qd_max = qd.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        let joint_acc = if tool > 1e-9 { a * qd_max / tool } else { a };
        Ok((qd, joint_acc.max(1e-3)))
    }

    fn read_reg(&mut self, a: &mut Args<'_>, kind: fn(usize) -> RegisterId) -> R<Value> {
        let line = a.line;
        let i = a.int(0, "address")?;
        a.finish(1)?;
        let id = kind(reg_index(i, line, a.function)?);
        if !id.in_range() {
            return Err(ScriptError::runtime(
                line,
                format!(
                    "{}: address {i} outside 0…{}",
                    a.function,
                    id.bank_size() - 1
                ),
            ));
        }
        Ok(match self.host.register(id) {
            Some(RegisterValue::Int(v)) => Value::Int(i64::from(v)),
            Some(RegisterValue::Double(v)) => Value::Float(v),
            Some(RegisterValue::Bit(v)) => Value::Bool(v),
            None => {
                return Err(ScriptError::runtime(
                    line,
                    format!("{}: address {i} out of range", a.function),
                ));
            }
        })
    }

    fn write_reg(&mut self, line: usize, id: RegisterId, v: RegisterValue) -> R<Value> {
        if !id.in_range() {
            return Err(ScriptError::runtime(
                line,
                format!("register address outside 0…{}", id.bank_size() - 1),
            ));
        }
        self.host
            .set_register(id, v)
            .map_err(|e| self.host_err(line, e))?;
        Ok(Value::None)
    }

    fn read_socket<T>(
        &mut self,
        line: usize,
        sock: &str,
        timeout: f64,
        extract: impl FnMut(&mut Vec<u8>) -> Option<T>,
    ) -> R<Option<T>> {
        let host = &mut *self.host;
        let mut poll = || host.poll();
        let r = self.sockets.read_with(sock, timeout, &mut poll, extract);
        self.steps = 0;
        r.map_err(|e| match e {
            HostError::Stopped(reason) => ScriptError::stopped(line, reason),
            HostError::Failed(msg) => ScriptError::runtime(line, msg),
        })
    }
}

fn reg_index(i: i64, line: usize, function: &str) -> R<usize> {
    usize::try_from(i).map_err(|_| {
        ScriptError::runtime(line, format!("{function}: negative register address {i}"))
    })
}

fn index_of(v: &Value, line: usize) -> R<usize> {
    match v {
        Value::Int(i) if *i >= 0 => Ok(*i as usize),
        Value::Float(f) if *f >= 0.0 && f.fract() == 0.0 && *f < 1e9 => Ok(*f as usize),
        other => Err(ScriptError::runtime(
            line,
            format!("index must be a non-negative integer, not {other}"),
        )),
    }
}

fn binary(op: BinOp, a: Value, b: Value, line: usize) -> R<Value> {
    use Value::{Bool, Float, Int, Pose as P, Str};
    let bad = |a: &Value, b: &Value| {
        ScriptError::runtime(
            line,
            format!(
                "`{}` is not defined for {} and {}",
                op.symbol(),
                a.type_name(),
                b.type_name()
            ),
        )
    };
    Ok(match (op, &a, &b) {
        (BinOp::Eq, _, _) => Bool(values_equal(&a, &b)),
        (BinOp::Ne, _, _) => Bool(!values_equal(&a, &b)),
        (BinOp::Add, Int(x), Int(y)) => Int(x.wrapping_add(*y)),
        (BinOp::Sub, Int(x), Int(y)) => Int(x.wrapping_sub(*y)),
        (BinOp::Mul, Int(x), Int(y)) => Int(x.wrapping_mul(*y)),
        (BinOp::Rem, Int(_), Int(0)) | (BinOp::Div, Int(_), Int(0)) => {
            return Err(ScriptError::runtime(line, "division by zero"));
        }
        (BinOp::Rem, Int(x), Int(y)) => Int(x.wrapping_rem(*y)),
        (BinOp::Add, Str(x), Str(y)) => Str(format!("{x}{y}").into()),
        (BinOp::Add, P(x), P(y)) => P(std::array::from_fn(|k| x[k] + y[k])),
        (BinOp::Sub, P(x), P(y)) => P(std::array::from_fn(|k| x[k] - y[k])),
        (
            BinOp::Add
            | BinOp::Sub
            | BinOp::Mul
            | BinOp::Div
            | BinOp::Rem
            | BinOp::Lt
            | BinOp::Le
            | BinOp::Gt
            | BinOp::Ge,
            _,
            _,
        ) => {
            let (Some(x), Some(y)) = (a.as_f64(), b.as_f64()) else {
                return Err(bad(&a, &b));
            };
            match op {
                BinOp::Add => Float(x + y),
                BinOp::Sub => Float(x - y),
                BinOp::Mul => Float(x * y),
                BinOp::Div if y == 0.0 => {
                    return Err(ScriptError::runtime(line, "division by zero"));
                }
                BinOp::Div => Float(x / y),
                BinOp::Rem if y == 0.0 => {
                    return Err(ScriptError::runtime(line, "division by zero"));
                }
                BinOp::Rem => Float(x % y),
                BinOp::Lt => Bool(x < y),
                BinOp::Le => Bool(x <= y),
                BinOp::Gt => Bool(x > y),
                _ => Bool(x >= y),
            }
        }
        _ => return Err(bad(&a, &b)),
    })
}

fn values_equal(a: &Value, b: &Value) -> bool {
    match (a.as_f64(), b.as_f64()) {
        (Some(x), Some(y)) => x == y,
        _ => a == b,
    }
}

/// Arguments of a built-in call: positional, then by name.
struct Args<'a> {
    function: &'a str,
    line: usize,
    pos: Vec<Value>,
    named: Vec<(String, Value)>,
}

impl Args<'_> {
    fn opt(&self, i: usize, name: &str) -> Option<Value> {
        self.pos.get(i).cloned().or_else(|| {
            self.named
                .iter()
                .find(|(n, _)| n == name)
                .map(|(_, v)| v.clone())
        })
    }

    fn err(&self, msg: String) -> ScriptError {
        ScriptError::runtime(self.line, format!("{}: {msg}", self.function))
    }

    fn any(&self, i: usize, name: &str) -> R<Value> {
        self.opt(i, name)
            .ok_or_else(|| self.err(format!("missing argument `{name}`")))
    }

    fn num(&self, i: usize, name: &str, default: Option<f64>) -> R<f64> {
        match (self.opt(i, name), default) {
            (Some(v), _) => {
                let x = v.as_f64().ok_or_else(|| {
                    self.err(format!(
                        "`{name}` must be a number, not a {}",
                        v.type_name()
                    ))
                })?;
                if !x.is_finite() {
                    return Err(self.err(format!("`{name}` = {x} is not a finite number")));
                }
                Ok(x)
            }
            (None, Some(d)) => Ok(d),
            (None, None) => Err(self.err(format!("missing argument `{name}`"))),
        }
    }

    fn int(&self, i: usize, name: &str) -> R<i64> {
        match self.any(i, name)? {
            Value::Int(v) => Ok(v),
            Value::Float(f) if f.fract() == 0.0 && f.abs() < 9.0e15 => Ok(f as i64),
            other => Err(self.err(format!("`{name}` must be an integer, not {other}"))),
        }
    }

    fn boolean(&self, i: usize, name: &str) -> R<bool> {
        match self.any(i, name)? {
            Value::Bool(b) => Ok(b),
            other => Err(self.err(format!("`{name}` must be True or False, not {other}"))),
        }
    }

    fn string(&self, i: usize, name: &str) -> R<String> {
        match self.any(i, name)? {
            Value::Str(s) => Ok(s.to_string()),
            other => Err(self.err(format!(
                "`{name}` must be a string, not a {}",
                other.type_name()
            ))),
        }
    }

    fn opt_string(&self, i: usize, name: &str) -> R<String> {
        match self.opt(i, name) {
            None => Ok("socket_0".to_string()),
            Some(_) => self.string(i, name),
        }
    }

    fn vec6(&self, i: usize, name: &str) -> R<[f64; 6]> {
        let v = self.any(i, name)?;
        let out = v
            .as_vector6()
            .ok_or_else(|| self.err(format!("`{name}` must be a list of 6 numbers, not {v}")))?;
        if out.iter().any(|x| !x.is_finite()) {
            return Err(self.err(format!("`{name}` = {v} holds a non-finite number")));
        }
        Ok(out)
    }

    fn pose(&self, i: usize, name: &str) -> R<[f64; 6]> {
        match self.any(i, name)? {
            Value::Pose(p) => Ok(p),
            other => Err(self.err(format!("`{name}` must be a pose p[…], not {other}"))),
        }
    }

    /// `movej` takes joints, or a pose (converted by IK near the current joints).
    fn joints_or_pose(&self, i: usize, name: &str, arm: Arm, near: [f64; 6]) -> R<[f64; 6]> {
        match self.any(i, name)? {
            Value::Pose(p) => arm
                .ik_nearest(&Pose::from_ur(p), &near)
                .ok_or_else(|| self.err(format!("no inverse kinematics solution for p{p:?}"))),
            _ => self.vec6(i, name),
        }
    }

    /// `movel` takes a pose, or joints (converted by FK).
    fn pose_or_joints(&self, i: usize, name: &str, arm: Arm) -> R<[f64; 6]> {
        match self.any(i, name)? {
            Value::Pose(p) => Ok(p),
            _ => Ok(arm.fk(&self.vec6(i, name)?).to_ur()),
        }
    }

    fn finish(&self, max: usize) -> R<()> {
        if self.pos.len() > max {
            return Err(self.err(format!(
                "takes at most {max} arguments, {} given",
                self.pos.len()
            )));
        }
        Ok(())
    }
}

impl From<ScriptErrorKind> for &'static str {
    fn from(k: ScriptErrorKind) -> Self {
        match k {
            ScriptErrorKind::Compile => "compile",
            ScriptErrorKind::Runtime => "runtime",
            ScriptErrorKind::Stopped => "stopped",
        }
    }
}
