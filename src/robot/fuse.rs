//! Fixed links folded into their parents before the URDF goes to rapier. A fixed joint gives the
//! multibody a link without a degree of freedom that still costs a Jacobian, a share of the mass
//! matrix and a forward-kinematics pose in every substep; folded, the parent carries the child's
//! mass and inertia and the child becomes a frame on it. The dynamics are the same (a fixed
//! joint in reduced coordinates is exact either way); MuJoCo's URDF import does the same
//! (`fusestatic`).

use nalgebra::{Isometry3, Matrix3, Translation3, UnitQuaternion, Vector3};
use std::collections::BTreeMap;
use urdf_rs::{Inertia, Inertial, JointType, Mass, Pose, Robot, Vec3};

/// A URDF with its fixed joints folded away, and where every link of the original went.
#[derive(Clone, Debug)]
pub struct Fused {
    /// The folded URDF: no fixed joints, the same movable joints and names.
    pub urdf: Robot,
    /// Every link of the original: the link of `urdf` that carries it and its frame in that
    /// link's frame.
    pub frames: BTreeMap<String, (String, Isometry3<f64>)>,
}

impl Fused {
    /// `robot` as it is: every link its own carrier, at the identity.
    pub fn unfolded(robot: &Robot) -> Fused {
        Fused { urdf: robot.clone(), frames: robot.links.iter().map(|l| (l.name.clone(), (l.name.clone(), Isometry3::identity()))).collect() }
    }
}

/// A URDF `<origin>` as an isometry (rpy: fixed axes x, y, z, i.e. `Rz Ry Rx`).
pub fn pose_iso(p: &Pose) -> Isometry3<f64> {
    Isometry3::from_parts(Translation3::new(p.xyz[0], p.xyz[1], p.xyz[2]), UnitQuaternion::from_euler_angles(p.rpy[0], p.rpy[1], p.rpy[2]))
}

fn iso_pose(t: &Isometry3<f64>) -> Pose {
    let (r, p, y) = t.rotation.euler_angles();
    Pose { xyz: Vec3([t.translation.x, t.translation.y, t.translation.z]), rpy: Vec3([r, p, y]) }
}

fn inertia_matrix(i: &Inertia) -> Matrix3<f64> {
    Matrix3::new(i.ixx, i.ixy, i.ixz, i.ixy, i.iyy, i.iyz, i.ixz, i.iyz, i.izz)
}

/// The inertial of two bodies rigidly joined, `b`'s frame at `t` in `a`'s: total mass, common
/// centre, and the inertia about it (rotated into `a`'s frame, parallel-axis shifted), with its
/// origin at the centre and no rotation.
pub fn combine(a: &Inertial, b: &Inertial, t: &Isometry3<f64>) -> Inertial {
    let parts = [(a, Isometry3::identity()), (b, *t)].map(|(i, frame)| {
        let o = frame * pose_iso(&i.origin);
        let r = o.rotation.to_rotation_matrix();
        (i.mass.value, o.translation.vector, r * inertia_matrix(&i.inertia) * r.transpose())
    });
    let m: f64 = parts.iter().map(|p| p.0).sum();
    if m <= 0.0 {
        return Inertial::default();
    }
    let c: Vector3<f64> = parts.iter().map(|p| p.0 * p.1).sum::<Vector3<f64>>() / m;
    let mut inertia = Matrix3::zeros();
    for (mi, ci, ii) in &parts {
        let d = ci - c;
        inertia += ii + *mi * (Matrix3::identity() * d.dot(&d) - d * d.transpose());
    }
    Inertial {
        origin: Pose { xyz: Vec3([c.x, c.y, c.z]), rpy: Vec3([0.0; 3]) },
        mass: Mass { value: m },
        inertia: Inertia { ixx: inertia[(0, 0)], ixy: inertia[(0, 1)], ixz: inertia[(0, 2)], iyy: inertia[(1, 1)], iyz: inertia[(1, 2)], izz: inertia[(2, 2)] },
    }
}

/// Folds every fixed joint's child into its parent (repeatedly, so chains of fixed links end on
/// their first movable ancestor). The child's collision and visual shapes move with it.
pub fn fuse_fixed_links(robot: &Robot) -> Fused {
    let Fused { mut urdf, mut frames } = Fused::unfolded(robot);
    while let Some(ji) = urdf.joints.iter().position(|j| matches!(j.joint_type, JointType::Fixed)) {
        let joint = urdf.joints.remove(ji);
        let (parent, child) = (joint.parent.link, joint.child.link);
        let t = pose_iso(&joint.origin);
        let Some(ci) = urdf.links.iter().position(|l| l.name == child) else { continue };
        let folded = urdf.links.remove(ci);
        let Some(p) = urdf.links.iter_mut().find(|l| l.name == parent) else { continue };
        p.inertial = combine(&p.inertial, &folded.inertial, &t);
        p.collision.extend(folded.collision.into_iter().map(|mut c| {
            c.origin = iso_pose(&(t * pose_iso(&c.origin)));
            c
        }));
        p.visual.extend(folded.visual.into_iter().map(|mut v| {
            v.origin = iso_pose(&(t * pose_iso(&v.origin)));
            v
        }));
        for j in urdf.joints.iter_mut().filter(|j| j.parent.link == child) {
            j.parent.link = parent.clone();
            j.origin = iso_pose(&(t * pose_iso(&j.origin)));
        }
        for (carrier, frame) in frames.values_mut().filter(|(c, _)| *c == child) {
            *carrier = parent.clone();
            *frame = t * *frame;
        }
    }
    Fused { urdf, frames }
}
