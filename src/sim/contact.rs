//! Blade–wood contact: a spring-damper against a moving cut front, per material.
//!
//! The rod stands vertically (axis +z) with a square cross-section of side `t`, clamped below
//! the cut; the horizontal saw disc (radius `R`) is fed along −y through it. In the blade's
//! plane, with feed coordinate `p` (along −y, rod centre at 0) and lateral coordinate `u`
//! (along +x), the disc's leading rim at lateral `u` is at `p_b + s(u)`,
//! `s(u) = √(R² − (u − u_b)²)`. The material already removed is the envelope of the disc at
//! the cut front `x_r` (the furthest disc position that has cut), so at lateral `u` wood
//! remains from `max(−t/2, x_r + s(u))` to `t/2`.
//!
//! Per lateral strip `du` of the rod where the rim is inside remaining wood, the penetration
//! past the front is `δ(u) = p_b + s(u) − max(−t/2, x_r + s(u))` and the contact force per
//! metre of engaged edge is the spring-damper `f = Kp δ + Kd (ẋ − ẋ_r)` (clamped at 0),
//! directed along the rim normal. The cut front advances as material is removed:
//! `ẋ_r = (F/w − f_edge) / c_cut` (≥ 0), where `F` is the total normal force and `w` the
//! engaged width, so at a steady feed `v` the force is flat-topped at `w (f_edge + c_cut v)`,
//! proportional to the thickness — the shape the real F/T data shows.
//!
//! The rotary tool's speed droops under load. A universal motor's rim speed falls about
//! linearly with its load torque, and the tangential load is a fixed share of the normal force
//! here, so `ω/ω₀ = 1 − d F/F_s` (`d` the speed droop, `F_s` the stall force); at a lower rim
//! speed each tooth takes a thicker chip, so the force per metre for a front speed `ẋ_r` is
//! `f_edge + c_cut ẋ_r / (ω/ω₀)`, i.e. `ẋ_r = (F/w − f_edge)(1 − d F/F_s) / c_cut` with `F`
//! capped at `F_s`. The front speed peaks at the tool's maximum-power force
//! `F* = (F_s/d + f_edge w)/2` when that lies below `F_s` (`d` above about 0.5), at
//! `ẋ_max = d (F_s/d − f_edge w)²/(4 w F_s c_cut)`, which falls a little faster than
//! 1/thickness; a smaller droop leaves it rising up to `F_s`. With `d = 1` the tool stops at
//! `F_s`, and a feed faster than `ẋ_max` drives the force past `F*`: the tool bogs down, the
//! front slows as the force grows (the blade's spring-damper against it compresses faster)
//! until it stops at `F_s`, where the operator hears the tool stall, backs off and
//! re-approaches. With `d = 0` the front advances no
//! faster than at the stall force (the law of material files without `speed_droop`); either
//! way the tool counts as stalled above `F_s`. A material may let the resistance grow with the
//! engaged width, `c_cut (w / w_ref)^α` (`resistance_width_exponent`, 0 unless the file names
//! it): the small disc's gullets carry the chips over the engaged arc, which is longer in thick
//! stock, so each tooth removes less per unit of force there — the real cuts remove wood at
//! a rate that does not grow with the thickness, and their force per mm grows a little
//! (docs/results.md, session 25). The spinning blade adds a tangential force
//! `μ_t f` against the rim velocity, and the blade vibration multiplies the force by
//! `1 + r ξ(t)`, `ξ` a unit Ornstein–Uhlenbeck process.
//!
//! Out of the blade's plane, the disc bears on the kerf: the real fixture sensor reads the
//! blade pressing the wood **down** by about half the horizontal force (LVL F/T, mean over
//! cuts 0.5, per-cut spread 0.44; the joint-torque estimate of every specimen agrees in sign,
//! docs/results.md). The model applies a face force `μ_v |F_h|` along the disc's axis (the
//! side facing up), `F_h` the in-plane force (normal + tangential), at the engaged rim: it
//! pushes the blade up and the wood down, and does not resist the feed.
//!
//! The 3-D overlap of the (tilted) disc and the rod is decided with parry3d; the force
//! magnitude uses the 2-D strip model above in the plane of the blade centre.
//!
//! Limitation: the cut front is one scalar along the feed, so lateral drift between passes
//! is approximated (the envelope is taken at the current lateral offset): a disc moved sideways
//! in the kerf counts strips it never reached as cut. Judging the strips only while the disc is
//! in the wood severs 104 instead of 170 of `paper_twin`'s 180 cuts, the rest then missing the
//! wood left on a re-approach along the start line; per-strip cut surfaces are the fix
//! (docs/results.md, sessions 16 and 19).

use parry3d::math::{Pose, Vector};
use parry3d::query;
use parry3d::shape::{Cuboid, Cylinder};
use rand::Rng;
use rand_distr::{Distribution, StandardNormal};

/// Lateral strips across the rod width.
const STRIPS: usize = 24;

/// Sampled contact parameters of one episode (SI units).
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ContactSample {
    /// Kp, N/m².
    pub kp_n_per_m2: f64,
    /// Kd, N·s/m².
    pub kd_n_s_per_m2: f64,
    /// Cutting resistance, N·s/m².
    pub cutting_resistance_n_s_per_m2: f64,
    /// Edge force, N/m.
    pub edge_force_n_per_m: f64,
    /// Stall force, N.
    pub stall_force_n: f64,
    /// Tangential coefficient.
    pub tangential_coeff: f64,
    /// Face (kerf-floor) force along the disc axis as a fraction of the in-plane force.
    pub face_force_ratio: f64,
    /// Vibration RMS ratio.
    pub vibration_rms_ratio: f64,
    /// Vibration correlation time, s.
    pub vibration_corr_time_s: f64,
    /// Share of the tool's no-load speed lost at the stall force (0: the front speed is capped
    /// at the stall force's, the speed does not droop).
    #[serde(default, skip_serializing_if = "is_zero")]
    pub speed_droop: f64,
    /// Exponent of the cutting resistance's growth with the engaged width: the resistance is
    /// `c_cut (w / w_ref)^α`, `w_ref` = [`RESISTANCE_REFERENCE_WIDTH_M`], the width ratio held
    /// within [`RESISTANCE_WIDTH_RATIO_BOUNDS`] (0: it does not grow).
    #[serde(default, skip_serializing_if = "is_zero")]
    pub resistance_width_exponent: f64,
}

/// The engaged width at which a material's cutting resistance is its file's value when it grows
/// with the width (`resistance_width_exponent`), m: 5/16 in, the middle of the real thicknesses.
pub const RESISTANCE_REFERENCE_WIDTH_M: f64 = 0.3125 * 0.0254;

/// Bounds of the width ratio `w / w_ref` in the growing resistance: the rim entering or leaving
/// the wood engages a strip or two (0.2–0.5 mm), where `(w / w_ref)^α` would take the resistance
/// to nothing and cut the last sliver for free; below half the reference width (4 mm, thinner
/// than any real rod) and above twice it the ratio is held.
pub const RESISTANCE_WIDTH_RATIO_BOUNDS: (f64, f64) = (0.5, 2.0);

/// Largest `resistance_width_exponent` a material file may give (the ratio's bounds then span
/// a factor of 2⁸ in resistance either way).
pub const MAX_RESISTANCE_WIDTH_EXPONENT: f64 = 4.0;

/// Serde's skip rule for optional laws left off (0).
pub(crate) fn is_zero(v: &f64) -> bool {
    *v == 0.0
}

impl ContactSample {
    /// Cut-front speed for a normal force `force_n` over an engaged width `width_m`, m/s (≥ 0).
    pub fn front_speed_m_per_s(&self, force_n: f64, width_m: f64) -> f64 {
        if !(width_m > 0.0) {
            return 0.0;
        }
        let f = force_n.min(self.stall_force_n);
        let speed_share = (1.0 - self.speed_droop * f / self.stall_force_n).max(0.0);
        let resistance = if self.resistance_width_exponent == 0.0 {
            self.cutting_resistance_n_s_per_m2
        } else {
            let (lo, hi) = RESISTANCE_WIDTH_RATIO_BOUNDS;
            self.cutting_resistance_n_s_per_m2 * (width_m / RESISTANCE_REFERENCE_WIDTH_M).clamp(lo, hi).powf(self.resistance_width_exponent)
        };
        ((f / width_m - self.edge_force_n_per_m) * speed_share / resistance).max(0.0)
    }
}

/// Geometry of the rod and blade.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct RodGeometry {
    /// Rod centre in the horizontal plane, world x and y, m.
    pub center_xy_m: [f64; 2],
    /// Height of the rod's top face, m.
    pub top_z_m: f64,
    /// Height of the clamp (the rod's lowest free point), m.
    pub bottom_z_m: f64,
    /// Side of the square cross-section, m.
    pub thickness_m: f64,
    /// Blade radius, m.
    pub blade_radius_m: f64,
    /// Blade thickness (kerf), m.
    pub blade_thickness_m: f64,
}

/// What the contact did in one step.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ContactOutput {
    /// Force on the blade, world frame, N.
    pub force_n: [f64; 3],
    /// Torque on the blade about its centre, world frame, N·m.
    pub torque_nm: [f64; 3],
    /// Normal (feed-resisting) force magnitude before vibration, N.
    pub normal_force_n: f64,
    /// Engaged edge width, m (0 = not in the wood).
    pub engaged_width_m: f64,
    /// Whether the Dremel is bogged down (force above the stall force).
    pub stalled: bool,
}

/// The state of one cut: the cut front, the vibration process, whether the slice is severed.
#[derive(Clone, Debug)]
pub struct Cut {
    /// Parameters.
    pub params: ContactSample,
    /// Geometry.
    pub rod: RodGeometry,
    /// Cut front `x_r` (disc-centre feed coordinate of the kerf envelope), m.
    pub front_m: f64,
    /// Cut-front speed of the last step, m/s.
    pub front_speed_m_per_s: f64,
    /// Vibration state ξ.
    pub vibration: f64,
    /// True once the kerf crosses the whole rod.
    pub severed: bool,
}

impl Cut {
    /// A fresh rod.
    pub fn new(params: ContactSample, rod: RodGeometry) -> Cut {
        let front_m = -0.5 * rod.thickness_m - rod.blade_radius_m;
        Cut { params, rod, front_m, front_speed_m_per_s: 0.0, vibration: 0.0, severed: false }
    }

    /// Fraction of the cut done, 0..1 (by the front's progress through the rod).
    pub fn progress(&self) -> f64 {
        let t = self.rod.thickness_m;
        let start = -0.5 * t - self.rod.blade_radius_m;
        ((self.front_m - start) / (t + self.rod.blade_radius_m)).clamp(0.0, 1.0)
    }

    /// Does the (tilted) disc at `center` with axis `axis` overlap the rod volume (parry3d)?
    /// Most steps, the blade away from the rod, are answered without parry: a disc whose
    /// bounding sphere stays 5 mm clear of the rod's box. The margin keeps parry's answers as
    /// they were: its GJK test calls the 0.7 mm disc overlapping the rod up to 1.75 mm beyond
    /// that sphere (853 steps of `paper_twin`'s 180 cuts), which then only lets the strip model
    /// below see a rod whose every strip is already cut.
    pub fn overlaps(&self, center: [f64; 3], axis: [f64; 3]) -> bool {
        let r = &self.rod;
        let half_t = 0.5 * r.thickness_m;
        let gap = |v: f64, lo: f64, hi: f64| (lo - v).max(v - hi).max(0.0);
        let dx = gap(center[0], r.center_xy_m[0] - half_t, r.center_xy_m[0] + half_t);
        let dy = gap(center[1], r.center_xy_m[1] - half_t, r.center_xy_m[1] + half_t);
        let dz = gap(center[2], r.bottom_z_m, r.top_z_m);
        let sphere = r.blade_radius_m.hypot(0.5 * r.blade_thickness_m) + 5e-3;
        if dx * dx + dy * dy + dz * dz > sphere * sphere {
            return false;
        }
        self.overlaps_exact(center, axis)
    }

    /// [`Cut::overlaps`] by parry3d's intersection test alone.
    fn overlaps_exact(&self, center: [f64; 3], axis: [f64; 3]) -> bool {
        let r = &self.rod;
        let half_h = 0.5 * (r.top_z_m - r.bottom_z_m);
        let rod_shape = Cuboid::new(Vector::new((0.5 * r.thickness_m) as f32, (0.5 * r.thickness_m) as f32, half_h as f32));
        let rod_pose = Pose::from_translation(Vector::new(r.center_xy_m[0] as f32, r.center_xy_m[1] as f32, (r.bottom_z_m + half_h) as f32));
        // parry's cylinder axis is local y: rotate y onto the blade axis.
        let disc = Cylinder::new((0.5 * r.blade_thickness_m) as f32, r.blade_radius_m as f32);
        let a = Vector::new(axis[0] as f32, axis[1] as f32, axis[2] as f32).normalize_or(Vector::Y);
        let rot = parry3d::math::Rotation::from_rotation_arc(Vector::Y, a);
        let disc_pose = Pose::from_parts(Vector::new(center[0] as f32, center[1] as f32, center[2] as f32), rot);
        query::intersection_test(&disc_pose, &disc, &rod_pose, &rod_shape).map(|r| r.intersecting).unwrap_or(false)
    }

    /// Advances the contact by `dt_s` with the blade centre at `center` (world, m) moving at
    /// `velocity` (m/s), blade axis `axis`; returns the force to apply on the blade.
    pub fn step<R: Rng + ?Sized>(&mut self, center: [f64; 3], velocity: [f64; 3], axis: [f64; 3], dt_s: f64, rng: &mut R) -> ContactOutput {
        let p = self.params.clone();
        // Vibration: unit-variance Ornstein–Uhlenbeck, exact discretisation.
        let tau = p.vibration_corr_time_s.max(1e-6);
        let a = (-dt_s / tau).exp();
        let xi: f64 = StandardNormal.sample(rng);
        self.vibration = a * self.vibration + (1.0 - a * a).sqrt() * xi;
        if self.severed || !self.overlaps(center, axis) {
            self.front_speed_m_per_s = 0.0;
            return ContactOutput::default();
        }
        let r = &self.rod;
        let t = r.thickness_m;
        let radius = r.blade_radius_m;
        let feed = -(center[1] - r.center_xy_m[1]);
        let feed_speed = -velocity[1];
        let ub = center[0] - r.center_xy_m[0];
        let du = t / STRIPS as f64;
        let rel = feed_speed - self.front_speed_m_per_s;
        let (mut fx, mut fy, mut tz) = (0.0, 0.0, 0.0);
        let mut normal = 0.0;
        let mut width = 0.0;
        let mut all_cut = true;
        for i in 0..STRIPS {
            let u = -0.5 * t + (i as f64 + 0.5) * du;
            let lat = u - ub;
            if lat.abs() >= radius {
                all_cut = false;
                continue;
            }
            let s = (radius * radius - lat * lat).sqrt();
            let remaining_from = (-0.5 * t).max(self.front_m + s);
            if remaining_from >= 0.5 * t {
                continue;
            }
            all_cut = false;
            let delta = feed + s - remaining_from;
            if delta <= 0.0 {
                continue;
            }
            let f = (p.kp_n_per_m2 * delta + p.kd_n_s_per_m2 * rel).max(0.0) * du;
            // Outward rim normal in world (x, y): lateral (lat/R) along +x, feed (s/R) along −y.
            let (nx, ny) = (lat / radius, -s / radius);
            fx -= f * nx;
            fy -= f * ny;
            // Torque about the disc centre of the normal force is zero (radial); the
            // tangential part is added below.
            normal += f;
            width += du;
        }
        if all_cut {
            self.severed = true;
        }
        let stalled = normal > p.stall_force_n;
        // Cut-front advance from the mean normal force (the tool's speed droop; capped at the
        // stall force).
        self.front_speed_m_per_s = p.front_speed_m_per_s(normal, width);
        // The front is the furthest the kerf has reached: it advances no further than the blade
        // and never back with it (a disc backing out along its kerf leaves the cut wood cut, so
        // the next pass resumes there).
        self.front_m = self.front_m.max((self.front_m + self.front_speed_m_per_s * dt_s).min(feed));
        if width == 0.0 {
            return ContactOutput { stalled, ..Default::default() };
        }
        // Tangential force: the disc spins clockwise seen from above (rotation vector −z), so
        // at the rim point with outward normal n the rim velocity is (−z) × n; the wood pushes
        // back against it with μ_t times the normal force, applied at the engaged rim.
        let (mx, my) = (fx / normal.max(1e-12), fy / normal.max(1e-12)); // −(mean normal direction)
        let (nx, ny) = (-mx, -my);
        let (vx, vy) = (ny, -nx); // (−z) × (nx, ny, 0) = (ny, −nx, 0)
        let ft = p.tangential_coeff * normal;
        fx -= ft * vx;
        fy -= ft * vy;
        // Torque of the tangential force about the centre: r × F with r = R n.
        tz += radius * (nx * (-ft * vy) - ny * (-ft * vx));
        // Face force along the disc axis, oriented up (the blade bears on the kerf floor),
        // applied at the engaged rim r = R n: torque r × F.
        let a = axis_up(axis);
        let fa = p.face_force_ratio * fx.hypot(fy);
        let face = [fa * a[0], fa * a[1], fa * a[2]];
        let r = [radius * nx, radius * ny, 0.0];
        let tf = [r[1] * face[2] - r[2] * face[1], r[2] * face[0] - r[0] * face[2], r[0] * face[1] - r[1] * face[0]];
        let k = (1.0 + p.vibration_rms_ratio * self.vibration).max(0.0);
        let force_n = [(fx + face[0]) * k, (fy + face[1]) * k, face[2] * k];
        let torque_nm = [tf[0] * k, tf[1] * k, (tz + tf[2]) * k];
        ContactOutput { force_n, torque_nm, normal_force_n: normal, engaged_width_m: width, stalled }
    }
}

/// The unit disc axis on the side facing up (+z when the axis is degenerate).
fn axis_up(axis: [f64; 3]) -> [f64; 3] {
    let n = (axis[0] * axis[0] + axis[1] * axis[1] + axis[2] * axis[2]).sqrt();
    if !(n > 1e-12) {
        return [0.0, 0.0, 1.0];
    }
    let s = if axis[2] < 0.0 { -1.0 / n } else { 1.0 / n };
    [axis[0] * s, axis[1] * s, axis[2] * s]
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{RngExt, SeedableRng};

    #[test]
    fn the_bounding_sphere_early_out_gives_parrys_answer_around_every_shipped_thickness() {
        let params = ContactSample {
            kp_n_per_m2: 1e5,
            kd_n_s_per_m2: 100.0,
            cutting_resistance_n_s_per_m2: 1e5,
            edge_force_n_per_m: 200.0,
            stall_force_n: 24.0,
            tangential_coeff: 0.3,
            face_force_ratio: 0.5,
            vibration_rms_ratio: 0.5,
            vibration_corr_time_s: 5e-4,
            speed_droop: 0.0,
            resistance_width_exponent: 0.0,
        };
        let mut rng = rand::rngs::StdRng::seed_from_u64(3);
        let (mut inside, mut far) = (0, 0);
        for sixteenths in 3..=7 {
            let t = sixteenths as f64 * 0.0254 / 16.0;
            let rod = RodGeometry { center_xy_m: [0.09, -0.5], top_z_m: 0.47, bottom_z_m: 0.31, thickness_m: t, blade_radius_m: 0.0159, blade_thickness_m: 0.0007 };
            let cut = Cut::new(params.clone(), rod.clone());
            for _ in 0..20_000 {
                // Disc centres within ±4.5 cm of the rod's axis, axes up to 0.4 rad off vertical.
                let c = [rod.center_xy_m[0] + rng.random_range(-0.045..0.045), rod.center_xy_m[1] + rng.random_range(-0.045..0.045), rng.random_range(0.27..0.51)];
                let (tilt, dir) = (rng.random_range(0.0..0.4f64), rng.random_range(0.0..std::f64::consts::TAU));
                let axis = [tilt.sin() * dir.cos(), tilt.sin() * dir.sin(), tilt.cos()];
                let exact = cut.overlaps_exact(c, axis);
                assert_eq!(cut.overlaps(c, axis), exact, "centre {c:?}, axis {axis:?}, {sixteenths}/16 in");
                inside += exact as usize;
                let r = rod.blade_radius_m + 0.02;
                far += ((c[0] - rod.center_xy_m[0]).abs() > r || (c[1] - rod.center_xy_m[1]).abs() > r) as usize;
            }
        }
        assert!(inside > 5_000 && far > 20_000, "{inside} overlapping, {far} far");
    }
}
