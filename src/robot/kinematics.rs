//! The controller's kinematic model, built with the `k` crate from the same URDF as the plant:
//! forward kinematics of the tool point and the blade, the 6×6 tool Jacobian, and inverse
//! kinematics for start poses. Joint order is the six arm joints of the [`RobotSpec`].
//!
//! `k` uses nalgebra 0.30 (rapier uses 0.35): values cross the boundary as plain arrays.

use super::model::{RobotError, RobotModel};
use k::nalgebra as kna;
use k::InverseKinematicsSolver;

/// A pose as a position (m) and a rotation matrix (row-major), base frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Frame {
    /// Origin, m.
    pub position: [f64; 3],
    /// Rotation matrix, row-major; its columns are the frame's axes.
    pub rotation: [[f64; 3]; 3],
}

impl Frame {
    /// The frame's z axis in the base frame.
    pub fn z_axis(&self) -> [f64; 3] {
        [self.rotation[0][2], self.rotation[1][2], self.rotation[2][2]]
    }
}

fn frame(iso: &kna::Isometry3<f64>) -> Frame {
    let r = iso.rotation.to_rotation_matrix();
    let m = r.matrix();
    Frame { position: [iso.translation.x, iso.translation.y, iso.translation.z], rotation: [[m[(0, 0)], m[(0, 1)], m[(0, 2)]], [m[(1, 0)], m[(1, 1)], m[(1, 2)]], [m[(2, 0)], m[(2, 1)], m[(2, 2)]]] }
}

/// FK, Jacobian and IK of the arm.
pub struct Kinematics {
    tool: k::SerialChain<f64>,
    blade: k::SerialChain<f64>,
}

impl std::fmt::Debug for Kinematics {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Kinematics").field("dof", &self.tool.dof()).finish()
    }
}

impl Kinematics {
    /// Builds the chains to the tool and blade links of `model`.
    pub fn new(model: &RobotModel) -> Result<Kinematics, RobotError> {
        let chain = |link: &str| -> Result<k::SerialChain<f64>, RobotError> {
            let full = k::Chain::<f64>::from(&model.urdf);
            let node = full.find_link(link).ok_or_else(|| RobotError::Missing { path: model.path.clone(), kind: "link", name: link.to_string() })?.clone();
            let serial = k::SerialChain::from_end(&node);
            let names: Vec<String> = serial.iter_joints().map(|j| j.name.clone()).collect();
            if names != model.spec.joints {
                return Err(RobotError::Invalid {
                    path: model.path.clone(),
                    element: "link",
                    name: link.to_string(),
                    problem: format!("the movable joints from the root to it are {names:?}, expected {:?}", model.spec.joints),
                });
            }
            Ok(serial)
        };
        Ok(Kinematics { tool: chain(&model.spec.tool_link)?, blade: chain(&model.spec.blade_link)? })
    }

    fn set(&self, chain: &k::SerialChain<f64>, q: &[f64; 6]) {
        chain.set_joint_positions_clamped(q);
        chain.update_transforms();
    }

    /// Tool frame at `q`.
    pub fn tool(&self, q: &[f64; 6]) -> Frame {
        self.set(&self.tool, q);
        frame(&self.tool.end_transform())
    }

    /// Blade frame (centre and axis) at `q`.
    pub fn blade(&self, q: &[f64; 6]) -> Frame {
        self.set(&self.blade, q);
        frame(&self.blade.end_transform())
    }

    /// Tool Jacobian at `q`: rows `[v_x, v_y, v_z, ω_x, ω_y, ω_z]` of the tool point in the
    /// base frame, one column per joint.
    pub fn tool_jacobian(&self, q: &[f64; 6]) -> [[f64; 6]; 6] {
        self.set(&self.tool, q);
        let j = k::jacobian(&self.tool);
        let mut out = [[0.0; 6]; 6];
        for (r, row) in out.iter_mut().enumerate() {
            for (c, v) in row.iter_mut().enumerate() {
                *v = j[(r, c)];
            }
        }
        out
    }

    /// Tool frame and tool Jacobian at `q` with one forward-kinematics pass (see
    /// [`Kinematics::tool`] and [`Kinematics::tool_jacobian`]).
    pub fn tool_frame_and_jacobian(&self, q: &[f64; 6]) -> (Frame, [[f64; 6]; 6]) {
        self.set(&self.tool, q);
        let f = frame(&self.tool.end_transform());
        let j = k::jacobian(&self.tool);
        let mut out = [[0.0; 6]; 6];
        for (r, row) in out.iter_mut().enumerate() {
            for (c, v) in row.iter_mut().enumerate() {
                *v = j[(r, c)];
            }
        }
        (f, out)
    }

    /// Joint positions that put the tool at `position` with the orientation it has at `q0`,
    /// starting from `q0`. `None` when the solver does not converge.
    pub fn ik_tool_position(&self, q0: &[f64; 6], position: [f64; 3]) -> Option<[f64; 6]> {
        self.set(&self.tool, q0);
        let mut target = self.tool.end_transform();
        target.translation = kna::Translation3::new(position[0], position[1], position[2]);
        let solver = k::JacobianIkSolver::new(1e-5, 1e-4, 0.5, 200);
        solver.solve(&self.tool, &target).ok()?;
        let q = self.tool.joint_positions();
        Some([q[0], q[1], q[2], q[3], q[4], q[5]])
    }
}
