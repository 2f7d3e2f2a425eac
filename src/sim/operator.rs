//! The operator: a joystick teleoperator commanding the tool's Cartesian velocity, as in the
//! real recordings (`real_cuts.md` §2): approach along −y, slow down near the rod, feed while
//! cutting, retract and re-approach when the saw stalls or their patience runs out, and
//! retract along +y when the slice is off. Commands change at 100 Hz and are held between.

use serde::{Deserialize, Serialize};

/// Sampled operator behaviour of one episode (SI units).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct OperatorSample {
    /// Largest commanded speed per axis (joystick scaling), m/s.
    pub joystick_max_m_per_s: f64,
    /// Approach speed, m/s.
    pub approach_speed_m_per_s: f64,
    /// Feed speed near and in the wood, m/s.
    pub feed_speed_m_per_s: f64,
    /// Distance before the rod at which the operator slows to the feed speed, m.
    pub slow_down_distance_m: f64,
    /// Unit-less sideways (x) and vertical (z) components of the feed direction per unit of −y.
    pub direction_xz: [f64; 2],
    /// Longest pass the operator keeps feeding before retracting, s.
    pub pass_patience_s: f64,
    /// Reaction time to a stall, s.
    pub reaction_time_s: f64,
    /// Distance retracted between passes, m.
    pub retry_back_off_m: f64,
    /// Final retract speed, m/s.
    pub retract_speed_m_per_s: f64,
    /// Final retract duration, s.
    pub retract_duration_s: f64,
    /// Still time before the first command and after the last, s.
    pub idle_s: f64,
    /// Passes after which the operator gives up and retracts.
    pub max_passes: usize,
}

/// Operator phase.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum Phase {
    /// Before the first command.
    IdleBefore,
    /// Moving towards the rod.
    Approach,
    /// Feeding into the wood.
    Feed,
    /// Backing off between passes.
    BackOff,
    /// Final retract.
    Retract,
    /// After the last command.
    IdleAfter,
    /// Episode over.
    Done,
}

/// What the operator perceives each control tick.
#[derive(Clone, Copy, Debug)]
pub struct Perception {
    /// Time, s.
    pub time_s: f64,
    /// Blade-centre feed coordinate relative to the rod's near face (negative before it), m.
    pub gap_m: f64,
    /// Whether the blade is in the wood.
    pub engaged: bool,
    /// Whether the saw is bogged down.
    pub stalled: bool,
    /// Whether the slice is off.
    pub severed: bool,
    /// Tool y position, m.
    pub tool_y_m: f64,
    /// How far past the near face the blade centre can go while still in the rod, m.
    pub pass_width_m: f64,
}

/// The operator's state machine.
#[derive(Clone, Debug)]
pub struct Operator {
    /// Behaviour parameters.
    pub params: OperatorSample,
    /// Current phase.
    pub phase: Phase,
    phase_start_s: f64,
    stall_since_s: Option<f64>,
    back_off_from_y: f64,
    /// Passes started (1 = the first contact).
    pub passes: usize,
    /// Retract-and-retry events.
    pub retries: usize,
    /// True when the operator gave up on an approach that never reached the wood.
    pub missed: bool,
}

impl Operator {
    /// A new operator, idle.
    pub fn new(params: OperatorSample) -> Operator {
        Operator { params, phase: Phase::IdleBefore, phase_start_s: 0.0, stall_since_s: None, back_off_from_y: 0.0, passes: 0, retries: 0, missed: false }
    }

    fn enter(&mut self, phase: Phase, t: f64) {
        self.phase = phase;
        self.phase_start_s = t;
    }

    fn linear(&self, speed: f64, sign: f64) -> [f64; 6] {
        let p = &self.params;
        let s = speed.min(p.joystick_max_m_per_s);
        let [dx, dz] = p.direction_xz;
        let clamp = |v: f64| v.clamp(-p.joystick_max_m_per_s, p.joystick_max_m_per_s);
        [clamp(sign * dx * s), clamp(-sign * s), clamp(sign * dz * s), 0.0, 0.0, 0.0]
    }

    /// The commanded tool twist `[vx, vy, vz, wx, wy, wz]` (base frame, m/s and rad/s).
    pub fn command(&mut self, s: &Perception) -> [f64; 6] {
        let t = s.time_s;
        let p = self.params.clone();
        loop {
            let elapsed = t - self.phase_start_s;
            match self.phase {
                Phase::IdleBefore if elapsed >= p.idle_s || p.idle_s <= 0.0 => self.enter(Phase::Approach, t),
                Phase::IdleBefore => return [0.0; 6],
                Phase::Approach => {
                    if s.severed {
                        self.enter(Phase::Retract, t);
                        continue;
                    }
                    if s.engaged {
                        self.passes += 1;
                        self.stall_since_s = None;
                        self.enter(Phase::Feed, t);
                        continue;
                    }
                    // The blade went past the rod without touching it, or the approach takes far
                    // longer than any real one (30 s): give up and retract.
                    if s.gap_m > s.pass_width_m || elapsed > 30.0 {
                        self.missed = true;
                        self.enter(Phase::Retract, t);
                        continue;
                    }
                    let speed = if s.gap_m > -p.slow_down_distance_m { p.feed_speed_m_per_s } else { p.approach_speed_m_per_s };
                    return self.linear(speed, 1.0);
                }
                Phase::Feed => {
                    if s.severed {
                        self.enter(Phase::Retract, t);
                        continue;
                    }
                    if s.stalled {
                        self.stall_since_s.get_or_insert(t);
                    } else {
                        self.stall_since_s = None;
                    }
                    let stalled_long = self.stall_since_s.is_some_and(|t0| t - t0 >= p.reaction_time_s);
                    if (stalled_long || t - self.phase_start_s >= p.pass_patience_s) && self.passes >= p.max_passes {
                        self.enter(Phase::Retract, t);
                        continue;
                    }
                    if stalled_long || t - self.phase_start_s >= p.pass_patience_s {
                        self.retries += 1;
                        self.back_off_from_y = s.tool_y_m;
                        self.enter(Phase::BackOff, t);
                        continue;
                    }
                    return self.linear(p.feed_speed_m_per_s, 1.0);
                }
                Phase::BackOff => {
                    if s.tool_y_m - self.back_off_from_y >= p.retry_back_off_m {
                        self.enter(Phase::Approach, t);
                        continue;
                    }
                    return self.linear(p.retract_speed_m_per_s, -1.0);
                }
                Phase::Retract if elapsed >= p.retract_duration_s => self.enter(Phase::IdleAfter, t),
                Phase::Retract => return self.linear(p.retract_speed_m_per_s, -1.0),
                Phase::IdleAfter if elapsed >= p.idle_s => self.enter(Phase::Done, t),
                Phase::IdleAfter | Phase::Done => return [0.0; 6],
            }
        }
    }
}
