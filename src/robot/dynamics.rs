//! Rigid-body dynamics of the arm from its URDF, independent of the physics engine: joint
//! torques by the recursive Newton–Euler algorithm (gravity, inertia, Coriolis and
//! centrifugal terms), and the gravity regressor used to identify the payload from recorded
//! torques (the torque is linear in each body's mass `m` and first moment `m c`).
//!
//! Conventions: torques are what the actuators apply (the driver's sign: positive about the
//! joint axis), base fixed, gravity along −z. The bodies are the six arm links plus every link
//! hanging from the last one by fixed joints (the saw fixture, the blade).

use super::model::{RobotError, RobotModel};
use nalgebra::{Matrix3, Rotation3, Unit, Vector3};

/// Gravity, m/s² (base frame).
pub const GRAVITY_M_PER_S2: [f64; 3] = [0.0, 0.0, -9.81];

/// A rigid body carried by an arm joint.
#[derive(Clone, Debug, PartialEq)]
pub struct Body {
    /// URDF link name.
    pub name: String,
    /// Index (0-based) of the arm joint whose child frame carries it.
    pub joint: usize,
    /// Mass, kg.
    pub mass_kg: f64,
    /// Centre of mass in that joint's child frame, m.
    pub com_m: Vector3<f64>,
    /// Inertia about the centre of mass, in that frame, kg·m².
    pub inertia_kg_m2: Matrix3<f64>,
}

/// The kinematic and inertial chain of the six arm joints.
#[derive(Clone, Debug)]
pub struct Dynamics {
    origins: Vec<(Rotation3<f64>, Vector3<f64>)>,
    axes: Vec<Unit<Vector3<f64>>>,
    /// The bodies, arm links first.
    pub bodies: Vec<Body>,
}

fn pose(o: &urdf_rs::Pose) -> (Rotation3<f64>, Vector3<f64>) {
    (Rotation3::from_euler_angles(o.rpy[0], o.rpy[1], o.rpy[2]), Vector3::new(o.xyz[0], o.xyz[1], o.xyz[2]))
}

fn inertia(l: &urdf_rs::Link) -> (f64, Vector3<f64>, Matrix3<f64>) {
    let i = &l.inertial.inertia;
    let (r, c) = pose(&l.inertial.origin);
    let local = Matrix3::new(i.ixx, i.ixy, i.ixz, i.ixy, i.iyy, i.iyz, i.ixz, i.iyz, i.izz);
    (l.inertial.mass.value, c, r.matrix() * local * r.matrix().transpose())
}

/// Joint frames of the chain at `q`: `(rotation, origin, axis)` of each joint in the base frame.
pub type Frames = [(Matrix3<f64>, Vector3<f64>, Vector3<f64>); 6];

impl Dynamics {
    /// The chain of `model`'s six arm joints and the bodies they carry.
    pub fn new(model: &RobotModel) -> Result<Dynamics, RobotError> {
        let urdf = &model.urdf;
        let mut origins = Vec::new();
        let mut axes = Vec::new();
        let mut bodies = Vec::new();
        let link = |name: &str| urdf.links.iter().find(|l| l.name == name);
        for (i, name) in model.spec.joints.iter().enumerate() {
            let j = urdf.joints.iter().find(|j| &j.name == name).ok_or_else(|| RobotError::Missing { path: model.path.clone(), kind: "joint", name: name.clone() })?;
            origins.push(pose(&j.origin));
            let a = Vector3::new(j.axis.xyz[0], j.axis.xyz[1], j.axis.xyz[2]);
            axes.push(Unit::try_new(a, 1e-12).ok_or_else(|| RobotError::Invalid { path: model.path.clone(), element: "joint", name: name.clone(), problem: "axis has zero length".into() })?);
            if let Some(l) = link(&j.child.link) {
                let (m, c, inertia) = inertia(l);
                bodies.push(Body { name: l.name.clone(), joint: i, mass_kg: m, com_m: c, inertia_kg_m2: inertia });
            }
        }
        // Fixed descendants of the last arm link, at their pose in its frame.
        let last = urdf.joints.iter().find(|j| j.name == model.spec.joints[5]).map(|j| j.child.link.clone()).unwrap_or_default();
        let mut stack = vec![(last, Rotation3::identity(), Vector3::zeros())];
        while let Some((parent, r, p)) = stack.pop() {
            for j in urdf.joints.iter().filter(|j| j.parent.link == parent && matches!(j.joint_type, urdf_rs::JointType::Fixed)) {
                let (rj, pj) = pose(&j.origin);
                let (r2, p2) = (r * rj, p + r * pj);
                if let Some(l) = link(&j.child.link) {
                    let (m, c, inertia) = inertia(l);
                    if m > 0.0 {
                        bodies.push(Body { name: l.name.clone(), joint: 5, mass_kg: m, com_m: p2 + r2 * c, inertia_kg_m2: r2.matrix() * inertia * r2.matrix().transpose() });
                    }
                }
                stack.push((j.child.link.clone(), r2, p2));
            }
        }
        Ok(Dynamics { origins, axes, bodies })
    }

    /// Joint frames at `q`.
    pub fn frames(&self, q: &[f64; 6]) -> Frames {
        let mut r = Matrix3::identity();
        let mut p = Vector3::zeros();
        std::array::from_fn(|i| {
            let (ro, po) = &self.origins[i];
            p += r * po;
            r *= ro.matrix();
            let axis_world = r * self.axes[i].into_inner();
            r *= Rotation3::from_axis_angle(&self.axes[i], q[i]).matrix();
            (r, p, axis_world)
        })
    }

    /// Joint torques (N·m) that produce accelerations `qdd` at `(q, qd)` under gravity `g`
    /// (recursive Newton–Euler, base frame). With `qd = qdd = 0` this is the gravity holding
    /// torque.
    pub fn inverse_dynamics(&self, q: &[f64; 6], qd: &[f64; 6], qdd: &[f64; 6], g: [f64; 3]) -> [f64; 6] {
        let fr = self.frames(q);
        let gv = Vector3::new(g[0], g[1], g[2]);
        let (mut w, mut wd, mut a) = (Vector3::zeros(), Vector3::zeros(), -gv);
        let mut prev = Vector3::zeros();
        let mut kin = Vec::with_capacity(6);
        for (i, (_, p, z)) in fr.iter().enumerate() {
            let d = p - prev;
            a += wd.cross(&d) + w.cross(&w.cross(&d));
            let w_new = w + z * qd[i];
            wd += z * qdd[i] + w.cross(&(z * qd[i]));
            w = w_new;
            kin.push((w, wd, a));
            prev = *p;
        }
        let mut force = [Vector3::zeros(); 6];
        let mut moment = [Vector3::zeros(); 6];
        for b in &self.bodies {
            let (r, p, _) = &fr[b.joint];
            let (w, wd, a) = kin[b.joint];
            let c = r * b.com_m;
            let iw = r * b.inertia_kg_m2 * r.transpose();
            let ac = a + wd.cross(&c) + w.cross(&w.cross(&c));
            let f = ac * b.mass_kg;
            force[b.joint] += f;
            moment[b.joint] += iw * wd + w.cross(&(iw * w)) + c.cross(&f);
            let _ = p;
        }
        let (mut f_acc, mut n_acc) = (Vector3::zeros(), Vector3::zeros());
        let mut tau = [0.0; 6];
        for i in (0..6).rev() {
            if i < 5 {
                n_acc += (fr[i + 1].1 - fr[i].1).cross(&f_acc);
            }
            f_acc += force[i];
            n_acc += moment[i];
            tau[i] = fr[i].2.dot(&n_acc);
        }
        tau
    }

    /// Gravity torque regressor of body `b` at `q`: the holding torque of every joint is
    /// `Y · [m, m c_x, m c_y, m c_z]` for the body's mass and first moment in its frame.
    pub fn gravity_regressor(&self, fr: &Frames, b: usize, g: [f64; 3]) -> [[f64; 4]; 6] {
        let gv = Vector3::new(g[0], g[1], g[2]);
        let body = &self.bodies[b];
        let (r, p_i, _) = &fr[body.joint];
        let mut y = [[0.0; 4]; 6];
        for (j, row) in y.iter_mut().enumerate().take(body.joint + 1) {
            let (_, p_j, a) = &fr[j];
            row[0] = -a.dot(&(p_i - p_j).cross(&gv));
            for k in 0..3 {
                row[1 + k] = -a.dot(&r.column(k).into_owned().cross(&gv));
            }
        }
        y
    }
}
