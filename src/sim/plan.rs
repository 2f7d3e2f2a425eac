//! A loaded scenario with everything it names — the specimen catalogue, the robot (with the
//! identified payload when the scenario names an identified arm) and the selected specimens —
//! checked as a whole before anything runs. `generate`, `replay`, `calibrate`, `ablate`,
//! `forces` and the benchmarks start from it.

use super::episode::{self, Episode};
use super::identified::IdentifiedModel;
use super::scenario::{IdentifiedRef, Scenario, ScenarioError};
use super::specimen::{Catalogue, Specimen};
use crate::robot::{Kinematics, RobotError, RobotModel};
use std::path::{Path, PathBuf};

/// Why a scenario could not become a plan: the scenario, a specimen file, the identified arm
/// it names or its robot is wrong (each error names the file and field).
#[derive(Debug, thiserror::Error)]
pub enum PlanError {
    /// The scenario, the specimen catalogue or the identified model.
    #[error(transparent)]
    Scenario(#[from] ScenarioError),
    /// The robot description.
    #[error(transparent)]
    Robot(#[from] RobotError),
}

/// A loaded scenario with everything it refers to.
pub struct Plan {
    /// The scenario.
    pub scenario: Scenario,
    /// Its file.
    pub path: PathBuf,
    /// Specimen catalogue.
    pub catalogue: Catalogue,
    /// Robot model.
    pub robot: RobotModel,
    /// Specimens to run.
    pub specimens: Vec<Specimen>,
}

impl Plan {
    /// Loads a scenario and everything it names, checking it all before anything runs.
    pub fn load(path: &Path, seed: Option<u64>) -> Result<Plan, PlanError> {
        let mut scenario = Scenario::from_file(path)?;
        if let Some(s) = seed {
            scenario.seed = s;
        }
        let base = Scenario::base_dir(path);
        let catalogue = Catalogue::from_dir(&base.join(&scenario.specimens_dir)).map_err(ScenarioError::from)?;
        let mut robot = RobotModel::load(&scenario.robot, &base)?;
        if let Some(IdentifiedRef::File(f)) = &scenario.controller.identified {
            let file = if f.is_absolute() { f.clone() } else { base.join(f) };
            let model = IdentifiedModel::from_file(&file).map_err(ScenarioError::from)?;
            scenario.controller.identified = Some(IdentifiedRef::Loaded(Box::new(model)));
        }
        if let Some(m) = scenario.controller.identified.as_ref().and_then(IdentifiedRef::model) {
            let t = &m.torque;
            robot = robot.with_payload(&t.payload_link, t.payload_mass_kg, t.payload_com_m)?;
        }
        Kinematics::new(&robot)?;
        let specimens = scenario.selected_specimens(&catalogue, path)?;
        Ok(Plan { scenario, path: path.to_path_buf(), catalogue, robot, specimens })
    }

    /// The plan of `scenario` modified in memory (e.g. an ablation variant of a loaded
    /// plan): the specimens are selected again, paths still resolve against `self.path`.
    pub fn derive(&self, scenario: Scenario) -> Result<Plan, PlanError> {
        scenario.validate(&self.path)?;
        let specimens = scenario.selected_specimens(&self.catalogue, &self.path)?;
        Ok(Plan { scenario, path: self.path.clone(), catalogue: self.catalogue.clone(), robot: self.robot.clone(), specimens })
    }

    /// Every `(specimen, repetition)` of the scenario, in order.
    pub fn episodes(&self) -> Vec<(Specimen, u32)> {
        self.specimens.iter().flat_map(|s| (1..=self.scenario.repetitions).map(move |r| (s.clone(), r))).collect()
    }

    /// Samples, places and simulates one episode.
    pub fn simulate(&self, specimen: &Specimen, repetition: u32) -> Result<Episode, PlanError> {
        let kin = Kinematics::new(&self.robot)?;
        let mut params = self.scenario.sample_episode(&self.catalogue, specimen, repetition);
        episode::place(&mut params, &kin);
        Ok(episode::run(&self.scenario, &self.robot, &kin, params))
    }
}
