//! The robot: a URDF model (urdf-rs), its rapier3d multibody (the plant), and the k chain the
//! controller uses as its own kinematic model (like the arm's firmware).

pub mod arm;
pub mod dynamics;
pub mod fuse;
pub mod kinematics;
pub mod model;
pub mod saturation;

pub use arm::{Arm, FixedLinks};
pub use dynamics::Dynamics;
pub use kinematics::Kinematics;
pub use model::{RobotError, RobotModel, RobotSpec};
pub use saturation::Limits;
