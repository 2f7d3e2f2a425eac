//! The plant: the robot as a rapier3d multibody (reduced coordinates, so joint angles are
//! exact and do not drift), loaded from the URDF with rapier3d-urdf, gravity along −z.
//!
//! Joint torques are applied as pure couples on each joint's parent and child bodies; the
//! multibody maps them to its generalised forces (rapier does not write multibody motor impulses
//! back, so the simulator computes the actuator torque itself and applies it explicitly). The
//! servo damping is integrated implicitly, and the plant bounds what each motor delivers: its
//! peak torque (the URDF's effort limit) when it drives the joint, `[robot]
//! backdrive_torque_ratio` times that when the load drives it backwards ([`super::saturation`]).
//!
//! Angles: the rapier joint coordinate equals the URDF joint angle, which for the Jaco 2
//! model equals the angle the Kinova driver publishes (checked against `k` in the tests).

use super::fuse::{fuse_fixed_links, Fused};
use super::model::RobotModel;
use super::saturation::{self, Limits, StepResponse};
use rapier3d::prelude::*;
use rapier3d_urdf::{UrdfLoaderOptions, UrdfMultibodyOptions, UrdfRobot};

/// One arm joint's handles.
#[derive(Clone, Debug)]
struct Dof {
    handle: MultibodyJointHandle,
    link_id: usize,
    parent: RigidBodyHandle,
    child: RigidBodyHandle,
}

/// What the plant does with links on fixed joints.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FixedLinks {
    /// Folded into their movable parent ([`super::fuse`]; the default).
    Fold,
    /// Kept as multibody links.
    Keep,
}

/// The simulated arm.
pub struct Arm {
    world: PhysicsWorld,
    dofs: Vec<Dof>,
    /// The body that carries the blade (its link, or the link its fixed joints fold it into),
    /// and the blade's frame in that body's frame.
    blade: RigidBodyHandle,
    blade_local: Pose,
    dt_s: f64,
    armature_kg_m2: [f64; 6],
    damping_nm_s_per_rad: [f64; 6],
    limits: Limits,
    /// Joint velocities before and after the last step, rad/s.
    qd_before: [f64; 6],
    qd_after: [f64; 6],
    /// Where the mean of a step's substep velocities lies between its start and end velocity.
    mean_fraction: [f64; 6],
    /// Torque each motor delivered in the last step, N·m.
    motor_nm: [f64; 6],
    /// Per arm joint, the bodies distal of it (the links whose kinematic branch contains the
    /// joint's link), in the multibody's link order: fixed by the topology, so found once.
    distal: Vec<Vec<RigidBodyHandle>>,
    /// Per arm joint, its world axis and a point on it, for the body poses the world holds now
    /// (refreshed wherever they change: a step, `set_q`, a displacement).
    axes: [(Vector, Vector); 6],
}

impl std::fmt::Debug for Arm {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Arm").field("dt_s", &self.dt_s).finish()
    }
}

fn v3(v: Vector) -> [f64; 3] {
    [v.x as f64, v.y as f64, v.z as f64]
}

fn vec(a: [f64; 3]) -> Vector {
    Vector::new(a[0] as f32, a[1] as f32, a[2] as f32)
}

impl Arm {
    /// Builds the multibody of `model` at joint positions `q` (rad), at rest, step `dt_s`, each
    /// step solved in `substeps` substeps (rapier's `num_solver_iterations`, at least 1).
    ///
    /// No colliders are made: the blade contact is the simulator's own ([`crate::sim::contact`])
    /// and the URDF's collision shapes (density 0, self-contacts disabled) would only cost the
    /// broad and narrow phase their work every step. Links on fixed joints are folded into
    /// their movable parent first ([`super::fuse`]): the same dynamics with fewer multibody links.
    ///
    /// # Panics
    /// Never for a model accepted by [`RobotModel::parse`]; the joint and link names were
    /// checked there.
    pub fn new(model: &RobotModel, q: &[f64; 6], dt_s: f64, substeps: usize) -> Arm {
        Arm::with_fixed_links(model, q, dt_s, substeps, FixedLinks::Fold)
    }

    /// [`Arm::new`] with the choice of folding the fixed links or keeping them as multibody
    /// links (rapier's own treatment; for comparison).
    pub fn with_fixed_links(model: &RobotModel, q: &[f64; 6], dt_s: f64, substeps: usize, fixed: FixedLinks) -> Arm {
        let opts = UrdfLoaderOptions { make_roots_fixed: true, create_colliders_from_collision_shapes: false, ..Default::default() };
        let fused = match fixed {
            FixedLinks::Fold => fuse_fixed_links(&model.urdf),
            FixedLinks::Keep => Fused::unfolded(&model.urdf),
        };
        let robot = UrdfRobot::from_robot(&fused.urdf, opts, std::path::Path::new("."));
        let urdf = &fused.urdf;
        let link_names: Vec<String> = robot.links.iter().map(|l| urdf.links[l.urdf_link_index].name.clone()).collect();
        let joint_names: Vec<String> = robot.joints.iter().map(|j| urdf.joints[j.urdf_joint_index].name.clone()).collect();
        let mut world = PhysicsWorld::new();
        world.gravity = Vector::new(0.0, 0.0, -9.81);
        world.integration_parameters.dt = dt_s as f32;
        debug_assert!(substeps >= 1, "a scenario's solver_substeps are validated to 1..=16");
        world.integration_parameters.num_solver_iterations = substeps.max(1);
        // Nothing collides (no colliders): continuous collision detection has nothing to do.
        world.integration_parameters.max_ccd_substeps = 0;
        let handles = robot.insert_using_multibody_joints(&mut world.bodies, &mut world.colliders, &mut world.multibody_joints, UrdfMultibodyOptions::DISABLE_SELF_CONTACTS);
        // The links' URDF inertials reach their mass properties only when the pipeline first
        // handles the new bodies, at the start of the first step: until then every body's centre
        // of mass sits at its frame's origin, which the gravity torque and a force at the blade
        // (a torque about the centre of mass) would use in that first step. Apply them now.
        for (_, rb) in world.bodies.iter_mut() {
            rb.recompute_mass_properties_from_colliders(&world.colliders);
        }
        let body_of = |name: &str| link_names.iter().position(|n| n == name).map(|i| handles.links[i].body);
        let first = handles.joints.iter().find_map(|j| j.joint).expect("a URDF with arm joints has multibody joints");
        {
            // Resolve the fixed root now (before this the multibody assumes a free root).
            let (mb, _) = world.multibody_joints.get_mut(first).expect("joint just inserted");
            mb.forward_kinematics(&world.bodies, true);
            mb.update_rigid_bodies(&mut world.bodies, true);
            // rapier gives multibodies 0.1 N·m·s/rad of damping per DoF by default; the
            // Jaco model has none (joint friction is not modelled).
            mb.damping_mut().fill(0.0);
        }
        let dofs = model
            .spec
            .joints
            .iter()
            .map(|name| {
                let i = joint_names.iter().position(|n| n == name).expect("checked by RobotModel");
                let h = &handles.joints[i];
                let handle = h.joint.expect("arm joints are multibody joints");
                let (_, link_id) = world.multibody_joints.get(handle).expect("inserted");
                Dof { handle, link_id, parent: h.link1, child: h.link2 }
            })
            .collect();
        let (carrier, local) = fused.frames.get(&model.spec.blade_link).expect("the blade link was checked by RobotModel");
        let blade = body_of(carrier).expect("a link with an inertial (the blade's, folded into it) is a body");
        let (t, r) = (local.translation.vector, local.rotation);
        let blade_local = Pose::from_parts(Vector::new(t.x as f32, t.y as f32, t.z as f32), Rotation::from_xyzw(r.i as f32, r.j as f32, r.k as f32, r.w as f32));
        let armature_kg_m2 = model.spec.armature_kg_m2;
        let mut arm = Arm {
            world,
            dofs,
            blade,
            blade_local,
            dt_s,
            armature_kg_m2,
            damping_nm_s_per_rad: [0.0; 6],
            limits: model.torque_limits(),
            qd_before: [0.0; 6],
            qd_after: [0.0; 6],
            mean_fraction: [0.0; 6],
            motor_nm: [0.0; 6],
            distal: Vec::new(),
            axes: [(Vector::X, Vector::ZERO); 6],
        };
        arm.distal = {
            let mb = arm.mb();
            arm.dofs.iter().map(|d| mb.links().filter(|l| mb.kinematic_branch(l.link_id()).contains(&d.link_id)).map(|l| l.rigid_body_handle()).collect()).collect()
        };
        arm.set_per_dof(&armature_kg_m2, Multibody::armature_mut);
        arm.mean_fraction = [arm.substep_mean_fraction(0.0, 1.0); 6];
        arm.set_q(q);
        arm
    }

    /// Each arm joint's index in the multibody's generalised coordinates.
    fn dof_ids(mb: &Multibody, dofs: &[Dof]) -> Vec<usize> {
        dofs.iter().map(|d| mb.link(d.link_id).expect("arm link").assembly_id()).collect()
    }

    fn mb(&self) -> &Multibody {
        self.world.multibody_joints.get(self.dofs[0].handle).expect("arm multibody").0
    }

    /// Sets the joint positions, zero velocities, and updates every body pose.
    pub fn set_q(&mut self, q: &[f64; 6]) {
        let dofs = self.dofs.clone();
        let (mb, _) = self.world.multibody_joints.get_mut(dofs[0].handle).expect("arm multibody");
        for (d, &qi) in dofs.iter().zip(q) {
            let link = mb.link_mut(d.link_id).expect("arm link");
            let cur = link.joint.coords()[3];
            link.joint.apply_displacement(&[qi as f32 - cur]);
        }
        mb.generalized_velocity_mut().fill(0.0);
        mb.forward_kinematics(&self.world.bodies, false);
        mb.update_rigid_bodies(&mut self.world.bodies, true);
        // At rest: nothing was delivered or accelerated since.
        (self.qd_before, self.qd_after, self.motor_nm) = ([0.0; 6], [0.0; 6], [0.0; 6]);
        self.refresh_axes();
    }

    /// Joint positions, rad.
    pub fn q(&self) -> [f64; 6] {
        let mb = self.mb();
        let mut q = [0.0; 6];
        for (o, d) in q.iter_mut().zip(&self.dofs) {
            *o = mb.link(d.link_id).expect("arm link").joint().coords()[3] as f64;
        }
        q
    }

    /// Joint velocities, rad/s.
    pub fn qd(&self) -> [f64; 6] {
        let mb = self.mb();
        let mut v = [0.0; 6];
        for (o, d) in v.iter_mut().zip(&self.dofs) {
            *o = mb.joint_velocity(mb.link(d.link_id).expect("arm link"))[0] as f64;
        }
        v
    }

    /// World axis and a point on it of joint `i` (the gravity torque, the blade velocity and the
    /// torques applied in a step each need all six).
    fn joint_axis_point(&self, i: usize) -> (Vector, Vector) {
        self.axes[i]
    }

    /// Recomputes [`Arm::joint_axis_point`] from the body poses.
    fn refresh_axes(&mut self) {
        let mb = self.world.multibody_joints.get(self.dofs[0].handle).expect("arm multibody").0;
        for (axis, d) in self.axes.iter_mut().zip(&self.dofs) {
            let f2 = mb.link(d.link_id).expect("arm link").joint().data.local_frame2;
            let child = &self.world.bodies[d.child];
            *axis = ((*child.rotation() * f2.rotation) * Vector::X, child.position().transform_point(f2.translation));
        }
    }

    /// The gravity holding torque of the plant: the torque each joint must apply to hold the
    /// arm still, `τ_i = −a_i · Σ_{links distal of i} (c_b − p_i) × m_b g`, from rapier's own
    /// body masses and world centres of mass (valid once the world has stepped).
    pub fn gravity_torque(&self) -> [f64; 6] {
        let g = self.world.gravity;
        let mut out = [0.0; 6];
        for (i, o) in out.iter_mut().enumerate() {
            let (a, p) = self.joint_axis_point(i);
            let mut t = Vector::ZERO;
            for &h in &self.distal[i] {
                let rb = &self.world.bodies[h];
                t += (rb.center_of_mass() - p).cross(g * rb.mass());
            }
            *o = -(a.dot(t)) as f64;
        }
        out
    }

    /// Diagonal of the joint-space inertia `M_ii` with the actuator's armature, kg·m², valid once
    /// stepped: the point-mass sum `Σ_b m_b |a_i × (c_b − p_i)|²` over the links distal of
    /// joint `i` plus the armature, floored by rapier's `1 / (M⁻¹)_ii` (the inertia seen with
    /// every other joint free, a lower bound).
    pub fn joint_inertia(&mut self) -> [f64; 6] {
        let dofs = self.dofs.clone();
        let mut point = [0.0; 6];
        for (i, o) in point.iter_mut().enumerate() {
            let (a, p) = self.joint_axis_point(i);
            for &h in &self.distal[i] {
                let rb = &self.world.bodies[h];
                let r = a.cross(rb.center_of_mass() - p);
                *o += (rb.mass() * r.length_squared()) as f64;
            }
        }
        let (mb, _) = self.world.multibody_joints.get_mut(dofs[0].handle).expect("arm multibody");
        let inv = mb.dof_inverse_inertia(&self.world.bodies).clone();
        let mut out = [0.0; 6];
        for (i, d) in dofs.iter().enumerate() {
            let id = mb.link(d.link_id).expect("arm link").assembly_id();
            out[i] = (point[i] + self.armature_kg_m2[i]).max(1.0 / (inv[id] as f64).max(1e-12));
        }
        out
    }

    /// Sets the implicit (solver-integrated, unconditionally stable) viscous damping of each
    /// joint, N·m·s/rad: the damping acts as a torque `−d q̇` inside the step.
    pub fn set_joint_damping(&mut self, damping: &[f64; 6]) {
        self.damping_nm_s_per_rad = *damping;
        self.set_per_dof(damping, Multibody::damping_mut);
        let inertia = self.joint_inertia();
        self.mean_fraction = std::array::from_fn(|i| self.substep_mean_fraction(damping[i], inertia[i]));
    }

    /// Where the mean of a step's substep end velocities lies between the step's start and end
    /// velocity for a joint of `inertia_kg_m2` with implicit damping `damping` under a constant
    /// load: each substep `h` closes a fraction `β = h d / (I + h d)` of the gap to the damped
    /// equilibrium, so after `k` substeps the joint has covered `1 − (1 − β)^k` of its change
    /// over that many, and the mean is `Σ_k (1 − a^k) / (n (1 − a^n))`, `a = 1 − β` (from
    /// `(n + 1) / 2n` undamped to 1 when the damping dominates).
    fn substep_mean_fraction(&self, damping: f64, inertia_kg_m2: f64) -> f64 {
        let n = self.substeps();
        let h = self.dt_s / n as f64;
        let beta = h * damping / (inertia_kg_m2 + h * damping);
        if beta < 1e-9 {
            return (n + 1) as f64 / (2 * n) as f64;
        }
        let a = 1.0 - beta;
        let sum: f64 = (1..=n).map(|k| 1.0 - a.powi(k as i32)).sum();
        sum / (n as f64 * (1.0 - a.powi(n as i32)))
    }

    /// Writes one value per arm joint into a per-DoF vector of the multibody (`field`).
    fn set_per_dof(&mut self, values: &[f64; 6], field: fn(&mut Multibody) -> &mut DVector) {
        let dofs = self.dofs.clone();
        let (mb, _) = self.world.multibody_joints.get_mut(dofs[0].handle).expect("arm multibody");
        let ids = Self::dof_ids(mb, &dofs);
        for (id, &v) in ids.iter().zip(values) {
            field(mb)[*id] = v as f32;
        }
    }

    /// The torque that accelerated each actuator's rotor (armature × q̈, N·m) in the step just
    /// taken.
    pub fn rotor_torque(&self) -> [f64; 6] {
        std::array::from_fn(|i| self.armature_kg_m2[i] * (self.qd_after[i] - self.qd_before[i]) / self.dt_s)
    }

    /// The torque each motor delivered in the step just taken, N·m: the torque applied
    /// explicitly less the implicit servo damping on the step's mean velocity (that of its
    /// substeps, on which rapier's implicit damping acts), within the motor's peak.
    pub fn motor_torque(&self) -> [f64; 6] {
        self.motor_nm
    }

    /// The torque each actuator delivered at its output in the step just taken (what a joint
    /// torque sensor reads), N·m: the motor's torque less the share that accelerated its rotor.
    pub fn output_torque(&self) -> [f64; 6] {
        let rotor = self.rotor_torque();
        std::array::from_fn(|i| self.motor_nm[i] - rotor[i])
    }

    /// Blade centre (m) and axis (unit) in the world.
    pub fn blade_frame(&self) -> ([f64; 3], [f64; 3]) {
        let p = self.blade_pose();
        (v3(p.translation), v3(p.rotation * Vector::Z))
    }

    /// The blade's frame in the world.
    fn blade_pose(&self) -> Pose {
        *self.world.bodies[self.blade].position() * self.blade_local
    }

    /// Velocity of the blade centre, m/s: `Σ_i q̇_i a_i × (c − p_i)` over the arm's joints (the
    /// base is fixed), from the joint velocities and poses the last step ended with. rapier's
    /// body velocities are not used: they are refreshed only at the next step, so they lag the
    /// joint velocities by a substep and miss what bounding the motors changed.
    pub fn blade_velocity(&self) -> [f64; 3] {
        let c = self.blade_pose().translation;
        let mut v = Vector::ZERO;
        for (i, &w) in self.qd_after.iter().enumerate() {
            let (a, p) = self.joint_axis_point(i);
            v += a.cross(c - p) * w as f32;
        }
        v3(v)
    }

    /// Steps the world by one `dt` with joint torques `tau_nm` and a force and torque on the
    /// blade (applied at its centre), all held constant over the step, then bounds each motor's
    /// torque (explicit less implicit damping) by what it can deliver ([`super::saturation`]).
    pub fn step(&mut self, tau_nm: &[f64; 6], blade_force_n: [f64; 3], blade_torque_nm: [f64; 3]) {
        // What the last step (or `set_q`) left.
        self.qd_before = self.qd_after;
        self.apply_and_step(tau_nm, blade_force_n, blade_torque_nm);
        // The implicit damping acts on each substep's end velocity; their mean (per joint, the
        // joints' coupling neglected here, not in the correction below).
        let qd = self.qd();
        self.qd_after = qd;
        let mean: [f64; 6] = std::array::from_fn(|i| self.qd_before[i] + self.mean_fraction[i] * (qd[i] - self.qd_before[i]));
        let trial: [f64; 6] = std::array::from_fn(|i| tau_nm[i] - self.damping_nm_s_per_rad[i] * mean[i]);
        self.motor_nm = trial;
        // A motor driving its joint delivers at most its peak; one the load drives backwards
        // (or that holds still) resists up to `backdrive_torque_ratio` times it.
        if let Some(b) = saturation::bound(&trial, &mean, &self.limits, &self.damping_nm_s_per_rad, || self.step_response()) {
            self.motor_nm = b.motor_nm;
            self.displace(&b.dqd_rad_per_s, &b.dq_rad);
            self.qd_after = self.qd();
        }
    }

    /// Substeps rapier takes per step: its solver iterations plus the most additional iterations
    /// any body asks for (a scene with a multibody runs one solve group at the largest extra).
    fn substeps(&self) -> usize {
        let extra = self.world.bodies.iter().map(|(_, b)| b.additional_solver_iterations()).max().unwrap_or(0);
        self.world.integration_parameters.num_solver_iterations.max(1) + extra
    }

    /// How the arm's joint velocities and positions at the end of the step just taken respond to
    /// a joint torque held over it, from the augmented mass rapier factored for its last substep.
    fn step_response(&self) -> StepResponse {
        let mb = self.mb();
        let substeps = self.substeps();
        let h_s = self.dt_s / substeps as f64;
        let ids = Self::dof_ids(mb, &self.dofs);
        let mut b = nalgebra::Matrix6::zeros();
        for (j, &idj) in ids.iter().enumerate() {
            let mut x = DVector::zeros(mb.ndofs());
            x[idj] = 1.0;
            mb.inv_augmented_mass().solve_mut(&mut x);
            for (i, &idi) in ids.iter().enumerate() {
                b[(i, j)] = h_s * x[idi] as f64;
            }
        }
        StepResponse::of_substeps(&b, &self.damping_nm_s_per_rad, substeps, h_s)
    }

    /// Adds `dqd` to the joint velocities and `dq` to the positions, moving every body.
    fn displace(&mut self, dqd: &[f64; 6], dq: &[f64; 6]) {
        let dofs = self.dofs.clone();
        let (mb, _) = self.world.multibody_joints.get_mut(dofs[0].handle).expect("arm multibody");
        let ids = Self::dof_ids(mb, &dofs);
        let mut disp = vec![0.0; mb.ndofs()];
        {
            let mut v = mb.generalized_velocity_mut();
            for (i, &id) in ids.iter().enumerate() {
                v[id] += dqd[i] as f32;
                disp[id] = dq[i] as f32;
            }
        }
        mb.apply_displacements(&disp);
        mb.forward_kinematics(&self.world.bodies, false);
        mb.update_rigid_bodies(&mut self.world.bodies, true);
        self.refresh_axes();
    }

    fn apply_and_step(&mut self, tau_nm: &[f64; 6], blade_force_n: [f64; 3], blade_torque_nm: [f64; 3]) {
        for (_, rb) in self.world.bodies.iter_mut() {
            rb.reset_forces(false);
            rb.reset_torques(false);
        }
        for (i, &tau) in tau_nm.iter().enumerate() {
            let (a, _) = self.joint_axis_point(i);
            let (p, c) = (self.dofs[i].parent, self.dofs[i].child);
            self.world.bodies[c].add_torque(a * tau as f32, true);
            self.world.bodies[p].add_torque(-a * tau as f32, true);
        }
        let center = self.blade_pose().translation;
        let rb = &mut self.world.bodies[self.blade];
        rb.add_force_at_point(vec(blade_force_n), center, true);
        rb.add_torque(vec(blade_torque_nm), true);
        self.world.step();
        self.refresh_axes();
    }

    /// Physics step, s.
    pub fn dt_s(&self) -> f64 {
        self.dt_s
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::robot::{RobotModel, RobotSpec};

    fn arm() -> Arm {
        let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
        let spec = RobotSpec::default();
        let model = RobotModel::load(&spec, &root.join("scenarios")).expect("the shipped URDF");
        Arm::new(&model, &[4.4, 3.2, 2.0, 5.5, 2.2, -0.5], 0.001, 4)
    }

    #[test]
    fn the_substep_count_includes_the_bodies_additional_iterations() {
        let mut a = arm();
        let base = a.world.integration_parameters.num_solver_iterations.max(1);
        assert_eq!(a.substeps(), base);
        let h = a.world.bodies.iter().nth(1).map(|(h, _)| h).expect("the arm has bodies");
        a.world.bodies[h].set_additional_solver_iterations(3);
        assert_eq!(a.substeps(), base + 3, "rapier runs num_solver_iterations + max(additional) substeps");
        // More substeps of a smaller h: the undamped mean of the substep velocities moves toward
        // the step's midpoint, (n + 1) / 2n.
        let n = (base + 3) as f64;
        assert!((a.substep_mean_fraction(0.0, 1.0) - (n + 1.0) / (2.0 * n)).abs() < 1e-12);
    }
}
