//! The `robots/` folder contract (after mujoco_menagerie's model_dir_test): every robot folder
//! holds its URDF, a README.md (where the model comes from), a CHANGELOG.md and a LICENSE, and
//! its URDF loads into the simulator with the joints the scenarios expect.

use cutbench::robot::{Arm, Kinematics, RobotModel, RobotSpec};
use std::path::PathBuf;

#[test]
fn every_robot_folder_holds_its_model_readme_changelog_and_license() {
    let robots = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("robots");
    let mut n = 0;
    for e in std::fs::read_dir(&robots).unwrap() {
        let dir = e.unwrap().path();
        if !dir.is_dir() {
            continue;
        }
        n += 1;
        let name = dir.file_name().unwrap().to_string_lossy().into_owned();
        for f in ["README.md", "CHANGELOG.md", "LICENSE"] {
            assert!(dir.join(f).is_file(), "robots/{name}/{f} is missing (the file name must be exactly {f})");
        }
        let urdfs: Vec<PathBuf> = std::fs::read_dir(&dir).unwrap().filter_map(|e| e.ok().map(|e| e.path())).filter(|p| p.extension().is_some_and(|x| x == "urdf")).collect();
        assert_eq!(urdfs.len(), 1, "robots/{name}/ must hold exactly one .urdf, found {urdfs:?}");
        let readme = std::fs::read_to_string(dir.join("README.md")).unwrap();
        assert!(readme.to_lowercase().contains("source"), "robots/{name}/README.md must say where the model comes from (a Sources section)");
        // The model loads, has the scenario's joints and links, and steps.
        let spec = RobotSpec { urdf: urdfs[0].clone(), ..RobotSpec::default() };
        let model = RobotModel::load(&spec, &dir).unwrap_or_else(|e| panic!("robots/{name}: {e}"));
        Kinematics::new(&model).unwrap_or_else(|e| panic!("robots/{name}: {e}"));
        let mut arm = Arm::new(&model, &[4.3, 3.2, 2.0, 5.4, 2.3, -0.5], 0.001, 4);
        for _ in 0..100 {
            let g = arm.gravity_torque();
            arm.step(&g, [0.0; 3], [0.0; 3]);
        }
        assert!(arm.q().iter().all(|v| v.is_finite()), "robots/{name}: the model does not step");
    }
    assert!(n >= 1, "no robot folder under robots/");
}
