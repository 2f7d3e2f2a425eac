//! Specimens as data: one TOML file per material in `specimens/` (e.g. `specimens/lvl.toml`)
//! holding the blade-contact parameters of that material (units in the field names, each a
//! number or a distribution, see [`super::dist`]), the operator's observed feed settings for
//! it, and the thicknesses it comes in with the dataset specimen number (`cut_C`) of each.
//! A material × thickness pair is a *specimen*; the real dataset has 12 of the 25.
//!
//! Parameters are validated on load: a negative stiffness, zero thickness label out of range,
//! an empty range or an unknown field is an error naming the file and the field.

use super::dist::Param;
use super::operator::Adjustment;
use crate::data_file::{self, DataFileError};
use crate::dataset::labels::{N_MATERIALS, N_THICKNESSES, THICKNESS_M, THICKNESS_NAMES};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// Blade–wood contact parameters of a material (see [`super::contact`] for the model).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ContactParams {
    /// Kp: contact stiffness per metre of engaged blade edge, N/m per m (N/m²).
    pub kp_n_per_m2: Param,
    /// Kd: contact damping per metre of engaged edge, N·s/m per m (N·s/m²).
    pub kd_n_s_per_m2: Param,
    /// Cutting resistance: force per metre of engaged edge per m/s of cut-front advance, N·s/m².
    pub cutting_resistance_n_s_per_m2: Param,
    /// Edge (rubbing) force per metre of engaged edge below which the cut front does not advance, N/m.
    pub edge_force_n_per_m: Param,
    /// Normal force at which the Dremel stops removing material, N (without `speed_droop`, the
    /// force above which the front advances no faster).
    pub stall_force_n: Param,
    /// Share of the tool's no-load speed lost at the stall force, 0..1, along a linear
    /// torque–speed line (1: the tool stops at the stall force, bogging down past its
    /// maximum-power force; see `crate::sim::contact`). (default: none, the speed does not droop)
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub speed_droop: Option<Param>,
    /// Exponent `α` of the cutting resistance's growth with the engaged width `w`,
    /// `c_cut (w / w_ref)^α` with `w_ref` = 5/16 in (`crate::sim::contact`), ≥ 0. (default: none,
    /// the resistance does not depend on the width)
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub resistance_width_exponent: Option<Param>,
    /// Tangential (blade-spin) force as a fraction of the normal force.
    pub tangential_coeff: Param,
    /// Face (kerf-floor) force along the disc axis, pushing the blade up and the wood down, as
    /// a fraction of the in-plane force.
    pub face_force_ratio: Param,
    /// RMS of the blade vibration as a fraction of the mean contact force.
    pub vibration_rms_ratio: Param,
    /// Correlation time of the vibration (Ornstein–Uhlenbeck process), s.
    pub vibration_corr_time_s: Param,
}

/// How the operator fed this material in the real recordings.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FeedParams {
    /// Joystick scaling: the largest commanded speed per axis, m/s.
    pub joystick_max_m_per_s: Param,
    /// Commanded approach speed, m/s.
    pub approach_speed_m_per_s: Param,
    /// Commanded feed speed while cutting, m/s.
    pub feed_speed_m_per_s: Param,
    /// The operator's corrective moves on this material (`[[feed.adjustments]]`, the fields of a
    /// scenario's `[[operator.adjustments]]`): each replaces the scenario's adjustment of the same
    /// axis and phase, or adds one. (default: the scenario's)
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub adjustments: Vec<Adjustment>,
}

impl FeedParams {
    /// The corrective moves of an operator on this material: the scenario's `base`, each
    /// replaced by this material's adjustment of the same axis and phase, then this material's
    /// others.
    pub fn adjustments_over(&self, base: &[Adjustment]) -> Vec<Adjustment> {
        let mut out: Vec<Adjustment> = base.iter().map(|a| self.adjustments.iter().find(|m| m.same_slot(a)).unwrap_or(a).clone()).collect();
        out.extend(self.adjustments.iter().filter(|m| !base.iter().any(|a| a.same_slot(m))).cloned());
        out
    }
}

/// One thickness a material comes in.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ThicknessEntry {
    /// Thickness label (0 = 3/16 in … 4 = 7/16 in).
    pub label: usize,
    /// Dataset specimen number (`cut_C`): the real numbering for the 12 real specimens.
    pub specimen: u32,
    /// Whether the real dataset holds this specimen.
    pub in_real_dataset: bool,
}

/// A material file.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Material {
    /// Material name, e.g. "LVL".
    pub name: String,
    /// Dataset material label (0 LVL … 4 Hardwood).
    pub material_label: usize,
    /// Wood density, kg/m³ (documentation; the rod is clamped, so it does not enter the dynamics).
    pub density_kg_per_m3: f64,
    /// Where the values come from.
    pub calibration: String,
    /// Contact model parameters.
    pub contact: ContactParams,
    /// Operator feed settings observed for this material.
    pub feed: FeedParams,
    /// Thicknesses.
    pub thickness: Vec<ThicknessEntry>,
}

/// A material × thickness pair.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Specimen {
    /// Dataset specimen number.
    pub number: u32,
    /// Material index into the catalogue.
    pub material: usize,
    /// Material label.
    pub material_label: usize,
    /// Material name.
    pub material_name: String,
    /// Thickness label.
    pub thickness_label: usize,
    /// Rod thickness (square cross-section side), m.
    pub thickness_m: f64,
    /// Whether the real dataset holds it.
    pub in_real_dataset: bool,
}

impl Specimen {
    /// e.g. "LVL 3/8 in (cut_4)".
    pub fn describe(&self) -> String {
        format!("{} {} (cut_{})", self.material_name, THICKNESS_NAMES[self.thickness_label], self.number)
    }
}

/// Every material file of a folder.
#[derive(Clone, Debug, PartialEq)]
pub struct Catalogue {
    /// Materials sorted by label.
    pub materials: Vec<Material>,
    /// Where each was read from.
    pub paths: Vec<PathBuf>,
}

/// A specimen file or folder that cannot be used.
#[derive(Debug, thiserror::Error)]
pub enum SpecimenError {
    /// Unreadable, malformed, or out-of-range file.
    #[error(transparent)]
    File(#[from] DataFileError),
    /// A specimen number used twice.
    #[error("{path}: specimen number {number} is also used in {other}")]
    DuplicateSpecimen {
        /// This file.
        path: PathBuf,
        /// The number.
        number: u32,
        /// The other file.
        other: PathBuf,
    },
    /// No material files.
    #[error("{path}: no specimen files (*.toml)")]
    Empty {
        /// The folder.
        path: PathBuf,
    },
}

fn check(path: &Path, field: &str, p: &Param, min_exclusive: Option<f64>, min_inclusive: Option<f64>) -> Result<(), SpecimenError> {
    let invalid = |problem: String| SpecimenError::from(DataFileError::invalid(path, field, problem));
    if let Some(problem) = p.problem() {
        return Err(invalid(problem));
    }
    let (lo, _) = p.support();
    if let Some(m) = min_exclusive {
        if !(lo > m) {
            return Err(invalid(format!("can take the value {lo}, expected > {m}")));
        }
    }
    if let Some(m) = min_inclusive {
        if lo < m {
            return Err(invalid(format!("can take the value {lo}, expected >= {m}")));
        }
    }
    Ok(())
}

impl Material {
    /// Parses and validates a material file's text.
    pub fn parse(text: &str, path: &Path) -> Result<Material, SpecimenError> {
        let m: Material = data_file::parse_toml(text, path)?;
        let c = &m.contact;
        check(path, "contact.kp_n_per_m2", &c.kp_n_per_m2, Some(0.0), None)?;
        check(path, "contact.kd_n_s_per_m2", &c.kd_n_s_per_m2, None, Some(0.0))?;
        check(path, "contact.cutting_resistance_n_s_per_m2", &c.cutting_resistance_n_s_per_m2, Some(0.0), None)?;
        check(path, "contact.edge_force_n_per_m", &c.edge_force_n_per_m, None, Some(0.0))?;
        check(path, "contact.stall_force_n", &c.stall_force_n, Some(0.0), None)?;
        if let Some(d) = &c.speed_droop {
            check(path, "contact.speed_droop", d, None, Some(0.0))?;
            if d.support().1 > 1.0 {
                return Err(DataFileError::invalid(
                    path,
                    "contact.speed_droop",
                    format!("can take the value {}, expected <= 1 (the share of the no-load speed lost at the stall force)", d.support().1),
                )
                .into());
            }
        }
        if let Some(a) = &c.resistance_width_exponent {
            check(path, "contact.resistance_width_exponent", a, None, Some(0.0))?;
            let max = crate::sim::contact::MAX_RESISTANCE_WIDTH_EXPONENT;
            if a.support().1 > max {
                return Err(DataFileError::invalid(path, "contact.resistance_width_exponent", format!("can take the value {}, expected <= {max}", a.support().1)).into());
            }
        }
        check(path, "contact.tangential_coeff", &c.tangential_coeff, None, Some(0.0))?;
        check(path, "contact.face_force_ratio", &c.face_force_ratio, None, None)?;
        check(path, "contact.vibration_rms_ratio", &c.vibration_rms_ratio, None, Some(0.0))?;
        check(path, "contact.vibration_corr_time_s", &c.vibration_corr_time_s, Some(0.0), None)?;
        check(path, "feed.joystick_max_m_per_s", &m.feed.joystick_max_m_per_s, Some(0.0), None)?;
        check(path, "feed.approach_speed_m_per_s", &m.feed.approach_speed_m_per_s, Some(0.0), None)?;
        check(path, "feed.feed_speed_m_per_s", &m.feed.feed_speed_m_per_s, Some(0.0), None)?;
        let invalid = |field: &str, problem: String| SpecimenError::from(DataFileError::invalid(path, field, problem));
        for (i, a) in m.feed.adjustments.iter().enumerate() {
            if let Some(problem) = a.problem() {
                return Err(invalid(&format!("feed.adjustments[{i}]"), problem));
            }
            if let Some(k) = m.feed.adjustments[..i].iter().position(|o| o.same_slot(a)) {
                return Err(invalid(&format!("feed.adjustments[{i}]"), format!("the same axis and phase as feed.adjustments[{k}]: one adjustment per axis and phase")));
            }
        }
        if m.material_label >= N_MATERIALS {
            return Err(invalid("material_label", format!("{} is not a material label (0..={})", m.material_label, N_MATERIALS - 1)));
        }
        if !(m.density_kg_per_m3 > 0.0) {
            return Err(invalid("density_kg_per_m3", format!("{} must be > 0", m.density_kg_per_m3)));
        }
        if m.thickness.is_empty() {
            return Err(invalid("thickness", "no thicknesses listed".into()));
        }
        for (i, t) in m.thickness.iter().enumerate() {
            if t.label >= N_THICKNESSES {
                return Err(invalid(&format!("thickness[{i}].label"), format!("{} is not a thickness label (0..={}); a zero or missing thickness is not a specimen", t.label, N_THICKNESSES - 1)));
            }
            if t.specimen == 0 {
                return Err(invalid(&format!("thickness[{i}].specimen"), "specimen numbers start at 1".into()));
            }
            if let Some(k) = m.thickness[..i].iter().position(|o| o.label == t.label) {
                return Err(invalid(&format!("thickness[{i}].label"), format!("{} ({}) is already thickness[{k}]: one specimen per thickness of a material", t.label, THICKNESS_NAMES[t.label])));
            }
        }
        Ok(m)
    }

    /// Reads and validates a material file.
    pub fn from_file(path: &Path) -> Result<Material, SpecimenError> {
        Self::parse(&data_file::read(path)?, path)
    }
}

impl Catalogue {
    /// Reads every `*.toml` of `dir`, sorted by material label.
    pub fn from_dir(dir: &Path) -> Result<Catalogue, SpecimenError> {
        let io = |source| SpecimenError::from(DataFileError::Io { path: dir.to_path_buf(), source });
        let mut files: Vec<PathBuf> = std::fs::read_dir(dir).map_err(io)?.filter_map(|e| e.ok().map(|e| e.path())).filter(|p| p.extension().is_some_and(|x| x == "toml")).collect();
        files.sort();
        if files.is_empty() {
            return Err(SpecimenError::Empty { path: dir.to_path_buf() });
        }
        let mut pairs = Vec::new();
        for f in files {
            pairs.push((Material::from_file(&f)?, f));
        }
        pairs.sort_by_key(|(m, _)| m.material_label);
        for w in pairs.windows(2) {
            if w[0].0.material_label == w[1].0.material_label {
                return Err(SpecimenError::from(DataFileError::invalid(&w[1].1, "material_label", format!("{} is also the label of {} ({})", w[1].0.material_label, w[0].0.name, w[0].1.display()))));
            }
        }
        let mut seen: Vec<(u32, PathBuf)> = Vec::new();
        for (m, p) in &pairs {
            for t in &m.thickness {
                if let Some((_, other)) = seen.iter().find(|(n, _)| *n == t.specimen) {
                    return Err(SpecimenError::DuplicateSpecimen { path: p.clone(), number: t.specimen, other: other.clone() });
                }
                seen.push((t.specimen, p.clone()));
            }
        }
        let (materials, paths) = pairs.into_iter().unzip();
        Ok(Catalogue { materials, paths })
    }

    /// Every specimen, sorted by specimen number.
    pub fn specimens(&self) -> Vec<Specimen> {
        let mut out: Vec<Specimen> = self
            .materials
            .iter()
            .enumerate()
            .flat_map(|(mi, m)| {
                m.thickness.iter().map(move |t| Specimen {
                    number: t.specimen,
                    material: mi,
                    material_label: m.material_label,
                    material_name: m.name.clone(),
                    thickness_label: t.label,
                    thickness_m: THICKNESS_M[t.label],
                    in_real_dataset: t.in_real_dataset,
                })
            })
            .collect();
        out.sort_by_key(|s| s.number);
        out
    }
}
