//! URScript generation: the programs evade sends to a controller.
//!
//! Three programs, each a single `def …():` … `end` block ending with a newline, as the
//! primary/secondary interface requires:
//!
//! - [`movej_program`]: joint-space waypoints, one `movej(q, a=…, v=…, t=…, r=…)` each.
//! - [`servoj_program`]: a control loop fed through RTDE input registers (layout below).
//! - [`crate::follower`] builds the seed's follower program (socket protocol).
//!
//! ## The servoj register layout
//!
//! evade owns, per streaming program, `input_int_register_{B}`, `input_int_register_{B+1}`,
//! `input_double_register_{B}` … `{B+5}` and `output_int_register_{B}`, with `B =
//! ServojLayout::base` (default 0):
//!
//! | register | direction | meaning |
//! | --- | --- | --- |
//! | `input_int_register_B` | PC → robot | command: 0 hold position, 1 servo to target, 2 finish |
//! | `input_int_register_{B+1}` | PC → robot | with hold: the token of the loop it is for; with servo: target sequence number (increments per target) |
//! | `input_double_register_{B..B+5}` | PC → robot | target joint positions q1…q6, rad |
//! | `output_int_register_B` | robot → PC | 1 while the loop runs, 2 when it has finished |
//! | `output_int_register_{B+1}` | robot → PC | the token of the running loop (written first) |
//!
//! The token is a number the PC bakes into each program it sends: a status left in the
//! register by an earlier loop (stopped from the dashboard, say) is never mistaken for the new
//! loop running.
//!
//! The token also orders the start by construction. RTDE inputs and the program travel on
//! two sockets with no order between them, so a finish command left in the register by an
//! earlier stop may still be there when the new program starts. The program therefore first
//! waits (`sync()`) until the command register holds *hold* with its own token beside it —
//! an input package the PC sends on the RTDE socket after anything of an earlier motion —
//! and only then writes its token and the running status and obeys commands.
//!
//! Each iteration the script reads the command; on 1 it reads the six targets and calls
//! `servoj(q, 0, 0, dt, lookahead, gain)`, which blocks for one control period `dt`; on 0 it
//! calls `sync()`; on 2 it leaves the loop, `stopj`s and writes 2.

use std::fmt::Write as _;

use evade_kinematics::Joints;

/// Formats a number the way evade writes URScript literals (6 decimals, enough for 1 µrad).
pub fn number(x: f64) -> String {
    let s = format!("{x:.6}");
    if s == "-0.000000" {
        "0.000000".into()
    } else {
        s
    }
}

/// A URScript joint list `[q1, …, q6]`.
pub fn joint_list(q: &Joints) -> String {
    let parts: Vec<String> = q.iter().map(|v| number(*v)).collect();
    format!("[{}]", parts.join(", "))
}

/// One `movej` waypoint.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MovejWaypoint {
    /// Target joints, rad.
    pub q: Joints,
    /// Segment duration, s (`t=`); 0 lets `a`/`v` decide.
    pub t: f64,
    /// Blend radius, m (`r=`); 0 stops exactly at the waypoint.
    pub r: f64,
}

/// `movej` parameters.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MovejParams {
    /// Joint acceleration, rad/s² (`a=`).
    pub acceleration: f64,
    /// Joint speed, rad/s (`v=`).
    pub speed: f64,
}

impl Default for MovejParams {
    fn default() -> MovejParams {
        MovejParams {
            acceleration: evade_kinematics::MOVEJ_DEFAULT_ACCELERATION,
            speed: 1.05,
        }
    }
}

/// A `movej` waypoint program named `name`. The last waypoint always gets `r=0` (the
/// controller refuses a blend into the end).
pub fn movej_program(name: &str, waypoints: &[MovejWaypoint], params: &MovejParams) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "def {name}():");
    let _ = writeln!(s, "  textmsg(\"evade: {} waypoints\")", waypoints.len());
    for (i, w) in waypoints.iter().enumerate() {
        let r = if i + 1 == waypoints.len() { 0.0 } else { w.r };
        let _ = writeln!(
            s,
            "  movej({}, a={}, v={}, t={}, r={})",
            joint_list(&w.q),
            number(params.acceleration),
            number(params.speed),
            number(w.t.max(0.0)),
            number(r.max(0.0))
        );
    }
    let _ = writeln!(s, "  textmsg(\"evade: done\")");
    let _ = writeln!(s, "end");
    s
}

/// Picks `movej` waypoints from timed samples: greedy decimation that keeps every dropped
/// sample within `chord_tolerance` rad (per joint) of the straight joint-space chord the
/// controller will interpolate, so the executed path stays within that distance of the
/// validated one. Returns `(indices, waypoints)`; the first sample (the start) is not a
/// waypoint, the last always is. Segment times follow `t`.
pub fn decimate(t: &[f64], q: &[Joints], chord_tolerance: f64, blend: f64) -> Vec<MovejWaypoint> {
    let n = q.len().min(t.len());
    if n < 2 {
        return q
            .iter()
            .map(|q| MovejWaypoint {
                q: *q,
                t: 0.0,
                r: 0.0,
            })
            .collect();
    }
    let mut out = Vec::new();
    let mut anchor = 0;
    let mut end = 1;
    while end < n {
        // Grow the segment anchor..=candidate while all interior samples stay near the chord.
        let mut best = end;
        let mut cand = end + 1;
        while cand < n && chord_ok(q, anchor, cand, chord_tolerance) {
            best = cand;
            cand += 1;
        }
        out.push(MovejWaypoint {
            q: q[best],
            t: t[best] - t[anchor],
            r: blend,
        });
        anchor = best;
        end = best + 1;
    }
    out
}

fn chord_ok(q: &[Joints], a: usize, b: usize, tol: f64) -> bool {
    (a + 1..b).all(|k| {
        let s = (k - a) as f64 / (b - a) as f64;
        (0..6).all(|j| {
            let on_chord = q[a][j] + s * (q[b][j] - q[a][j]);
            (q[k][j] - on_chord).abs() <= tol
        })
    })
}

/// The servoj register layout (see the module docs).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct ServojLayout {
    /// First register index `B`; uses int `B`, `B+1`, double `B..=B+5`, output int `B`.
    pub base: u32,
}

/// Command values written to `input_int_register_B`.
pub mod servoj_command {
    /// Hold the current position (`sync()`).
    pub const HOLD: i32 = 0;
    /// Servo to the target in the double registers.
    pub const SERVO: i32 = 1;
    /// Leave the loop and stop.
    pub const FINISH: i32 = 2;
}

/// Values the script writes to `output_int_register_B`.
pub mod servoj_status {
    /// The loop is running.
    pub const RUNNING: i32 = 1;
    /// The loop has finished.
    pub const FINISHED: i32 = 2;
}

impl ServojLayout {
    /// `input_int_register_B`: the command.
    pub fn command_register(&self) -> String {
        crate::rtde::vars::input_int_register(self.base)
    }

    /// `input_int_register_{B+1}`: the target sequence number.
    pub fn sequence_register(&self) -> String {
        crate::rtde::vars::input_int_register(self.base + 1)
    }

    /// `input_double_register_{B+j}` for joint `j`.
    pub fn target_register(&self, joint: u32) -> String {
        crate::rtde::vars::input_double_register(self.base + joint)
    }

    /// `output_int_register_B`: the script's status.
    pub fn status_register(&self) -> String {
        crate::rtde::vars::output_int_register(self.base)
    }

    /// `output_int_register_{B+1}`: the running loop's token.
    pub fn token_register(&self) -> String {
        crate::rtde::vars::output_int_register(self.base + 1)
    }

    /// The input recipe, in the order the client writes it: command, sequence, q1…q6.
    pub fn input_names(&self) -> Vec<String> {
        let mut v = vec![self.command_register(), self.sequence_register()];
        v.extend((0..6).map(|j| self.target_register(j)));
        v
    }
}

/// `servoj` parameters.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ServojParams {
    /// Control period, s (0.002 on e-Series, 0.008 on CB3).
    pub dt: f64,
    /// Lookahead time, s (0.03–0.2).
    pub lookahead: f64,
    /// Gain (100–2000).
    pub gain: f64,
}

impl Default for ServojParams {
    fn default() -> ServojParams {
        ServojParams {
            dt: 0.002,
            lookahead: 0.1,
            gain: 300.0,
        }
    }
}

/// The register-fed `servoj` streaming program.
pub fn servoj_program(
    name: &str,
    layout: &ServojLayout,
    params: &ServojParams,
    token: i32,
) -> String {
    let b = layout.base;
    let mut s = String::new();
    let _ = writeln!(s, "def {name}():");
    // Wait for this loop's own hold (see the module docs): earlier commands are not ours.
    let _ = writeln!(s, "  waiting = True");
    let _ = writeln!(s, "  while waiting:");
    let _ = writeln!(
        s,
        "    if read_input_integer_register({b}) == {}:",
        servoj_command::HOLD
    );
    let _ = writeln!(
        s,
        "      if read_input_integer_register({}) == {token}:",
        b + 1
    );
    let _ = writeln!(s, "        waiting = False");
    let _ = writeln!(s, "      end");
    let _ = writeln!(s, "    end");
    let _ = writeln!(s, "    if waiting:");
    let _ = writeln!(s, "      sync()");
    let _ = writeln!(s, "    end");
    let _ = writeln!(s, "  end");
    let _ = writeln!(s, "  write_output_integer_register({}, {token})", b + 1);
    let _ = writeln!(
        s,
        "  write_output_integer_register({b}, {})",
        servoj_status::RUNNING
    );
    let _ = writeln!(s, "  q = get_actual_joint_positions()");
    let _ = writeln!(s, "  running = True");
    let _ = writeln!(s, "  while running:");
    let _ = writeln!(s, "    cmd = read_input_integer_register({b})");
    let _ = writeln!(s, "    if cmd == {}:", servoj_command::FINISH);
    let _ = writeln!(s, "      running = False");
    let _ = writeln!(s, "    elif cmd == {}:", servoj_command::SERVO);
    let regs: Vec<String> = (0..6)
        .map(|j| format!("read_input_float_register({})", b + j))
        .collect();
    let _ = writeln!(s, "      q = [{}]", regs.join(", "));
    let _ = writeln!(
        s,
        "      servoj(q, 0, 0, {}, {}, {})",
        number(params.dt),
        number(params.lookahead),
        number(params.gain)
    );
    let _ = writeln!(s, "    else:");
    let _ = writeln!(s, "      sync()");
    let _ = writeln!(s, "    end");
    let _ = writeln!(s, "  end");
    let _ = writeln!(s, "  stopj(2.0)");
    let _ = writeln!(
        s,
        "  write_output_integer_register({b}, {})",
        servoj_status::FINISHED
    );
    let _ = writeln!(s, "end");
    s
}

/// A program that stops any motion (sent to replace a running program).
pub fn stop_program(deceleration: f64) -> String {
    format!(
        "def evade_stop():\n  stopj({})\nend\n",
        number(deceleration)
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn movej_program_text() {
        let w = [
            MovejWaypoint {
                q: [0.0, -1.57, 1.0, 0.0, 1.57, 0.0],
                t: 1.0,
                r: 0.01,
            },
            MovejWaypoint {
                q: [0.5, -1.0, 1.0, -0.25, 1.57, 0.0],
                t: 2.0,
                r: 0.01,
            },
        ];
        let p = movej_program("evade_move", &w, &MovejParams::default());
        assert!(p.starts_with("def evade_move():\n"));
        assert!(p.ends_with("end\n"));
        assert!(p.contains(
            "movej([0.000000, -1.570000, 1.000000, 0.000000, 1.570000, 0.000000], a=1.400000, v=1.050000, t=1.000000, r=0.010000)"
        ));
        // Last waypoint never blends.
        assert!(p.contains("t=2.000000, r=0.000000)"));
    }

    #[test]
    fn decimation_keeps_chord_error_and_last_sample() {
        // A straight line decimates to one waypoint; a corner keeps the corner.
        let t: Vec<f64> = (0..21).map(|i| i as f64 * 0.1).collect();
        let mut q: Vec<Joints> = (0..21)
            .map(|i| [i as f64 * 0.01, 0.0, 0.0, 0.0, 0.0, 0.0])
            .collect();
        let w = decimate(&t, &q, 1e-6, 0.0);
        assert_eq!(w.len(), 1);
        assert_eq!(w[0].q, q[20]);
        assert!((w[0].t - 2.0).abs() < 1e-12);
        for (i, s) in q.iter_mut().enumerate().skip(10) {
            s[1] = (i - 10) as f64 * 0.01;
        }
        let w = decimate(&t, &q, 1e-6, 0.0);
        assert_eq!(w.len(), 2);
        assert_eq!(w[0].q, q[10]);
    }

    #[test]
    fn servoj_program_uses_layout() {
        let p = servoj_program(
            "evade_servo",
            &ServojLayout { base: 24 },
            &ServojParams::default(),
            77,
        );
        assert!(p.contains("write_output_integer_register(25, 77)"));
        // The loop starts only on its own hold.
        assert!(p.contains("if read_input_integer_register(25) == 77:"));
        assert!(
            p.find("== 77:").unwrap() < p.find("write_output_integer_register(25, 77)").unwrap()
        );
        assert!(p.contains("read_input_integer_register(24)"));
        assert!(p.contains("read_input_float_register(29)"));
        assert!(p.contains("write_output_integer_register(24, 2)"));
        assert!(p.contains("servoj(q, 0, 0, 0.002000, 0.100000, 300.000000)"));
        assert!(p.ends_with("end\n"));
        assert_eq!(ServojLayout { base: 24 }.input_names().len(), 8);
    }
}
