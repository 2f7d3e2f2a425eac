//! The identified-arm data file (`robots/<robot>/identified_*.toml`), written by
//! `cutbench identify` and named by scenarios (`[controller] identified = "…"`): the firmware
//! map and servo lag ([`super::firmware`]), the free-motion torque model (payload, per-joint
//! offsets, friction) and the provenance of the fit (data, cuts used and held out, errors).

use super::firmware::{FirmwareParams, ServoParams};
use crate::data_file::{self, DataFileError};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// The free-motion torque model: measured torque = rigid-body dynamics of the URDF with this
/// payload + per-joint offset + viscous and Coulomb friction.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TorqueModel {
    /// URDF link that carries the payload (its inertial is replaced).
    pub payload_link: String,
    /// Payload mass, kg.
    pub payload_mass_kg: f64,
    /// Payload centre of mass in the payload link's frame, m.
    pub payload_com_m: [f64; 3],
    /// Offset per joint (mean over cuts), N·m.
    pub offset_nm: [f64; 6],
    /// Cut-to-cut standard deviation of the offset, N·m.
    pub offset_spread_nm: [f64; 6],
    /// Viscous friction per joint, N·m·s/rad.
    pub viscous_nm_s_per_rad: [f64; 6],
    /// Coulomb friction per joint, N·m (smoothed with `tanh(q̇ / coulomb_speed_rad_per_s)`).
    pub coulomb_nm: [f64; 6],
    /// Speed scale of the Coulomb smoothing, rad/s.
    pub coulomb_speed_rad_per_s: f64,
}

impl TorqueModel {
    /// The friction torque at joint speeds `qd`, N·m.
    pub fn friction_nm(&self, qd: &[f64; 6]) -> [f64; 6] {
        std::array::from_fn(|i| self.viscous_nm_s_per_rad[i] * qd[i] + self.coulomb_nm[i] * (qd[i] / self.coulomb_speed_rad_per_s.max(1e-9)).tanh())
    }
}

/// Where the numbers came from and how well they fit.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Provenance {
    /// What produced the file (command line and code version).
    pub produced_by: String,
    /// The data it was fitted to.
    pub data: String,
    /// Rule that split fitting and held-out cuts.
    pub split: String,
    /// Cuts fitted.
    pub cuts_fitted: usize,
    /// Cuts held out.
    pub cuts_held_out: usize,
    /// Held-out open-loop error of the joint reference per joint, rad (whole cuts).
    pub reference_rmse_held_out_rad: [f64; 6],
    /// Held-out servo error per joint, rad.
    pub servo_rmse_held_out_rad: [f64; 6],
    /// Held-out free-motion torque error per joint, N·m.
    pub torque_rmse_held_out_nm: [f64; 6],
}

/// The identified-arm file.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct IdentifiedModel {
    /// Provenance.
    pub provenance: Provenance,
    /// Firmware map.
    pub firmware: FirmwareParams,
    /// Servo lag.
    pub servo: ServoParams,
    /// Free-motion torque model.
    pub torque: TorqueModel,
}

impl IdentifiedModel {
    /// Reads and checks an identified-arm file.
    pub fn from_file(path: &Path) -> Result<IdentifiedModel, DataFileError> {
        let m: IdentifiedModel = data_file::parse_toml(&data_file::read(path)?, path)?;
        m.validate(path)?;
        Ok(m)
    }

    /// Checks every range; errors name `path` and the field.
    pub fn validate(&self, path: &Path) -> Result<(), DataFileError> {
        if let Some((f, p)) = self.firmware.problem() {
            return Err(DataFileError::invalid(path, format!("firmware.{f}"), p));
        }
        if let Some((f, p)) = self.servo.problem() {
            return Err(DataFileError::invalid(path, format!("servo.{f}"), p));
        }
        let t = &self.torque;
        if !(t.payload_mass_kg >= 0.0 && t.payload_mass_kg.is_finite()) {
            return Err(DataFileError::invalid(path, "torque.payload_mass_kg", format!("{} kg: expected ≥ 0", t.payload_mass_kg)));
        }
        if !(t.coulomb_speed_rad_per_s > 0.0) {
            return Err(DataFileError::invalid(path, "torque.coulomb_speed_rad_per_s", format!("{}: expected > 0", t.coulomb_speed_rad_per_s)));
        }
        let all = t.payload_com_m.iter().chain(&t.offset_nm).chain(&t.offset_spread_nm).chain(&t.viscous_nm_s_per_rad).chain(&t.coulomb_nm);
        if all.clone().any(|v| !v.is_finite()) || t.offset_spread_nm.iter().any(|v| *v < 0.0) {
            return Err(DataFileError::invalid(path, "torque", "every value must be finite and offset_spread_nm ≥ 0"));
        }
        Ok(())
    }

    /// The file's TOML text.
    pub fn to_toml(&self) -> String {
        toml::to_string(self).expect("an identified model serialises")
    }
}
