//! The operator: a joystick teleoperator commanding the tool's Cartesian velocity, as in the
//! real recordings (`real_cuts.md` §2): approach along −y, slow down near the rod, feed while
//! cutting, retract and re-approach when the saw stalls or their patience runs out, and
//! retract along +y when the slice is off. Commands change at 100 Hz and are held between.

use super::dist::Param;
use rand::rngs::StdRng;
use rand::RngExt;
use serde::{Deserialize, Serialize};

/// An axis the operator nudges besides the feed.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Axis {
    /// Base x, m/s.
    X,
    /// Base z, m/s.
    Z,
    /// Tool-frame rotation about x, rad/s.
    Wx,
    /// Tool-frame rotation about y, rad/s.
    Wy,
}

impl Axis {
    fn index(self) -> usize {
        match self {
            Axis::X => 0,
            Axis::Z => 2,
            Axis::Wx => 3,
            Axis::Wy => 4,
        }
    }
    fn linear(self) -> bool {
        matches!(self, Axis::X | Axis::Z)
    }
}

/// When an adjustment happens.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum AdjustPhase {
    /// From the first command to the first contact.
    Approach,
    /// From the first contact to the final retract (feeding, backing off, re-approaching).
    Feed,
}

/// The operator's short corrective moves on one axis (measured in the real commands,
/// the numbers and method are in the comments of `scenarios/paper_twin.toml`): pulses started at random (a Poisson process), each of a random
/// duration and speed, whose sign turns back once the accumulated excursion exceeds a bound.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Adjustment {
    /// The axis.
    pub axis: Axis,
    /// The phase.
    pub phase: AdjustPhase,
    /// Pulses started per second of the phase.
    pub rate_per_s: f64,
    /// Pulse duration, s.
    pub duration_s: Param,
    /// Linear axes: speed as a fraction of the joystick maximum.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub speed_fraction_of_joystick: Option<Param>,
    /// Angular axes: speed, rad/s.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub speed_rad_per_s: Option<Param>,
    /// Probability that a pulse is positive (while the excursion is within its bound).
    pub positive_fraction: f64,
    /// Bound of the accumulated excursion (m or rad) beyond which pulses turn back.
    pub max_excursion: f64,
}

impl Adjustment {
    /// Whether `other` moves the same axis in the same phase (what a material's adjustment
    /// replaces in a scenario's).
    pub fn same_slot(&self, other: &Adjustment) -> bool {
        self.axis == other.axis && self.phase == other.phase
    }

    /// What is wrong with it, if anything.
    pub fn problem(&self) -> Option<String> {
        if !(self.rate_per_s >= 0.0 && self.rate_per_s.is_finite()) {
            return Some(format!("rate_per_s {}: expected >= 0", self.rate_per_s));
        }
        if !(0.0..=1.0).contains(&self.positive_fraction) {
            return Some(format!("positive_fraction {}: expected 0..1", self.positive_fraction));
        }
        if !(self.max_excursion > 0.0) {
            return Some(format!("max_excursion {}: expected > 0", self.max_excursion));
        }
        let speed = match (self.axis.linear(), &self.speed_fraction_of_joystick, &self.speed_rad_per_s) {
            (true, Some(p), None) | (false, None, Some(p)) => p,
            (true, ..) => return Some("a linear axis needs speed_fraction_of_joystick (and no speed_rad_per_s)".into()),
            (false, ..) => return Some("an angular axis needs speed_rad_per_s (and no speed_fraction_of_joystick)".into()),
        };
        for (name, p) in [("duration_s", &self.duration_s), ("speed", speed)] {
            if let Some(problem) = p.problem() {
                return Some(format!("{name}: {problem}"));
            }
            if p.support().0 < 0.0 {
                return Some(format!("{name}: can take the value {}, expected >= 0", p.support().0));
            }
        }
        None
    }
}

#[derive(Clone, Debug)]
struct Pulse {
    axis: usize,
    until_s: f64,
    value: f64,
}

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
    /// Share of the stall force at which the operator has eased the feed to a stop (0: they
    /// feed steadily whatever the load).
    #[serde(default, skip_serializing_if = "super::contact::is_zero")]
    pub load_hold_share: f64,
    /// Final retract speed, m/s.
    pub retract_speed_m_per_s: f64,
    /// Final retract duration, s.
    pub retract_duration_s: f64,
    /// Still time before the first command and after the last, s.
    pub idle_s: f64,
    /// Passes after which the operator gives up and retracts.
    pub max_passes: usize,
    /// Corrective moves besides the feed.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub adjustments: Vec<Adjustment>,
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
    /// The tool's load: the blade's normal force over the stall force.
    pub load_share: f64,
    /// Whether the slice is off.
    pub severed: bool,
    /// Tool y position, m.
    pub tool_y_m: f64,
    /// How far past the near face the blade centre can go while still in the rod, m.
    pub pass_width_m: f64,
    /// Where the blade is off the line the operator aims along, across the feed (x) and in
    /// height (z), m: what the operator sees and corrects.
    pub aim_error_xz_m: [f64; 2],
    /// Blade height above the height the operator means to cut at, m, once they move to it
    /// (`None`: they cut at the start height).
    pub height_error_m: Option<f64>,
}

/// Gain of the operator's aiming correction near the rod, 1/s (per m of aim error, m/s).
pub const AIM_GAIN_PER_S: f64 = 2.0;
/// Aim error the operator tolerates near the rod, m.
pub const AIM_TOLERANCE_M: f64 = 0.001;

/// The operator's state machine.
#[derive(Debug)]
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
    rng: StdRng,
    pulses: Vec<Pulse>,
    excursion: [f64; 6],
    last_t: Option<f64>,
}

impl Operator {
    /// A new operator, idle; its adjustments draw from the stream `operator` of `seed`.
    pub fn new(params: OperatorSample, seed: u64) -> Operator {
        Operator {
            params,
            phase: Phase::IdleBefore,
            phase_start_s: 0.0,
            stall_since_s: None,
            back_off_from_y: 0.0,
            passes: 0,
            retries: 0,
            missed: false,
            rng: crate::seed::rng(seed, "operator"),
            pulses: Vec::new(),
            excursion: [0.0; 6],
            last_t: None,
        }
    }

    /// The commanded tool twist `[vx, vy, vz, wx, wy, wz]` (linear: base frame, m/s; angular:
    /// tool frame, rad/s): the feed of the current phase plus the corrective moves.
    pub fn command(&mut self, s: &Perception) -> [f64; 6] {
        let base = self.feed_command(s);
        let dt = self.last_t.map_or(0.0, |t0| (s.time_s - t0).max(0.0));
        self.last_t = Some(s.time_s);
        let phase = match self.phase {
            Phase::Approach if self.passes == 0 => Some(AdjustPhase::Approach),
            Phase::Approach | Phase::Feed | Phase::BackOff => Some(AdjustPhase::Feed),
            _ => None,
        };
        self.pulses.retain(|p| p.until_s > s.time_s);
        if phase.is_none() || self.params.adjustments.is_empty() {
            self.pulses.clear();
            return self.hold_height(base, s);
        }
        let jmax = self.params.joystick_max_m_per_s;
        // Near the rod (inside the slow-down distance) the operator stops nudging and aims: the
        // blade's offset across the feed from the aiming line is corrected.
        let aiming = self.phase == Phase::Approach && s.gap_m > -self.params.slow_down_distance_m;
        if aiming {
            self.pulses.retain(|p| p.axis >= 3);
        }
        // The sideways excursion is what the operator sees (the blade's aim error); the others
        // are the integrated command (the firmware stops most upward moves, and the real
        // operators do not chase the height).
        self.excursion[0] = s.aim_error_xz_m[0];
        for a in self.params.adjustments.clone() {
            let i = a.axis.index();
            if Some(a.phase) != phase || self.pulses.iter().any(|p| p.axis == i) || (aiming && a.axis.linear()) {
                continue;
            }
            if self.rng.random::<f64>() >= a.rate_per_s * dt {
                continue;
            }
            let duration = a.duration_s.sample(&mut self.rng);
            let speed = match (&a.speed_fraction_of_joystick, &a.speed_rad_per_s) {
                (Some(f), _) => f.sample(&mut self.rng) * jmax,
                (None, Some(w)) => w.sample(&mut self.rng),
                (None, None) => 0.0,
            };
            let positive = if self.excursion[i].abs() >= a.max_excursion { self.excursion[i] < 0.0 } else { self.rng.random::<f64>() < a.positive_fraction };
            self.pulses.push(Pulse { axis: i, until_s: s.time_s + duration, value: if positive { speed } else { -speed } });
        }
        let mut cmd = base;
        for p in &self.pulses {
            cmd[p.axis] += p.value;
            if p.axis != 0 {
                self.excursion[p.axis] += p.value * dt;
            }
        }
        // Across the feed only: the blade must meet the rod beside its path; its height has
        // the rod's length to spare.
        if aiming && s.aim_error_xz_m[0].abs() > AIM_TOLERANCE_M {
            cmd[0] -= (AIM_GAIN_PER_S * s.aim_error_xz_m[0]).clamp(-0.5 * jmax, 0.5 * jmax);
        }
        self.hold_height(cmd, s)
    }

    /// Before the first contact the operator takes the blade to the cut height (the next piece
    /// of the rod) and holds it there against their own nudges; the linear command is bounded
    /// by the joystick.
    fn hold_height(&self, mut cmd: [f64; 6], s: &Perception) -> [f64; 6] {
        if let Some(e) = s.height_error_m.filter(|e| self.phase == Phase::Approach && self.passes == 0 && e.abs() > AIM_TOLERANCE_M) {
            cmd[2] -= AIM_GAIN_PER_S * e;
        }
        let jmax = self.params.joystick_max_m_per_s;
        for v in cmd.iter_mut().take(3) {
            *v = v.clamp(-jmax, jmax);
        }
        cmd
    }

    fn enter(&mut self, phase: Phase, t: f64) {
        self.phase = phase;
        self.phase_start_s = t;
    }

    /// The linear command at `speed` along the feed direction (`sign` 1: towards the rod).
    pub fn linear(&self, speed: f64, sign: f64) -> [f64; 6] {
        let p = &self.params;
        let s = speed.min(p.joystick_max_m_per_s);
        let [dx, dz] = p.direction_xz;
        let clamp = |v: f64| v.clamp(-p.joystick_max_m_per_s, p.joystick_max_m_per_s);
        [clamp(sign * dx * s), clamp(-sign * s), clamp(sign * dz * s), 0.0, 0.0, 0.0]
    }

    /// The feed command of the current phase (no corrective moves).
    fn feed_command(&mut self, s: &Perception) -> [f64; 6] {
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
                    return self.linear(p.feed_speed_m_per_s * feed_share(s.load_share, p.load_hold_share), 1.0);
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

/// The share of the feed speed an operator who feeds by the tool's sound keeps at `load` (normal
/// force over the stall force) when they stop pushing at `hold` of it (`hold` 0: always 1).
pub fn feed_share(load: f64, hold: f64) -> f64 {
    if hold > 0.0 {
        (1.0 - load / hold).clamp(0.0, 1.0)
    } else {
        1.0
    }
}
