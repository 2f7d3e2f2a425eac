//! The `robots/` folder contract (after mujoco_menagerie's model_dir_test): every robot folder
//! holds its URDF, a README.md (where the model comes from), a CHANGELOG.md and a LICENSE, and
//! its URDF loads into the simulator with the joints the scenarios expect.

use cutbench::robot::{Arm, Kinematics, RobotModel, RobotSpec};
use std::path::{Path, PathBuf};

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

#[test]
fn folding_a_fixed_link_keeps_its_mass_centre_and_inertia() {
    use cutbench::robot::fuse::{combine, fuse_fixed_links};
    use nalgebra::{Isometry3, Translation3, UnitQuaternion};
    use urdf_rs::{Inertia, Inertial, Mass, Pose, Vec3};
    let point = |m: f64, x: f64| Inertial {
        origin: Pose { xyz: Vec3([x, 0.0, 0.0]), rpy: Vec3([0.0; 3]) },
        mass: Mass { value: m },
        inertia: Inertia { ixx: 0.0, ixy: 0.0, ixz: 0.0, iyy: 0.0, iyz: 0.0, izz: 0.0 },
    };
    // Two unit masses 2 m apart: mass 2 at the middle, I = 2 about the axes across the pair.
    let c = combine(&point(1.0, -1.0), &point(1.0, -1.0), &Isometry3::translation(2.0, 0.0, 0.0));
    assert!((c.mass.value - 2.0).abs() < 1e-12 && (c.origin.xyz[0] - 0.0).abs() < 1e-12, "{c:?}");
    let i = &c.inertia;
    assert!(i.ixx.abs() < 1e-12 && (i.iyy - 2.0).abs() < 1e-12 && (i.izz - 2.0).abs() < 1e-12 && i.ixy.abs() < 1e-12, "{i:?}");
    // A child's own inertia turns with its frame: Ixx = 1 turned 90° about z is Iyy = 1.
    let mut rod = point(1.0, 0.0);
    rod.inertia.ixx = 1.0;
    let c = combine(&point(0.0, 0.0), &rod, &Isometry3::from_parts(Translation3::identity(), UnitQuaternion::from_euler_angles(0.0, 0.0, std::f64::consts::FRAC_PI_2)));
    assert!(c.inertia.ixx.abs() < 1e-12 && (c.inertia.iyy - 1.0).abs() < 1e-12, "{:?}", c.inertia);
    // A turned inertia has the off-diagonal term of R I Rᵀ: diag(1, 2, 3) turned 30° about x
    // gives Iyz = (2 − 3) cos 30° sin 30° = −0.433 (Rᵀ I R would give +0.433).
    let mut plate = point(1.0, 0.0);
    (plate.inertia.ixx, plate.inertia.iyy, plate.inertia.izz) = (1.0, 2.0, 3.0);
    let th = std::f64::consts::FRAC_PI_6;
    let c = combine(&point(0.0, 0.0), &plate, &Isometry3::from_parts(Translation3::identity(), UnitQuaternion::from_euler_angles(th, 0.0, 0.0)));
    assert!((c.inertia.iyz + th.cos() * th.sin()).abs() < 1e-12 && (c.inertia.iyy - (2.0 * th.cos().powi(2) + 3.0 * th.sin().powi(2))).abs() < 1e-12, "{:?}", c.inertia);
    // URDF rpy is fixed-axis x, y, z: R = Rz(yaw) Ry(pitch) Rx(roll).
    let (r, p, y) = (0.3, -0.5, 1.1);
    let m = cutbench::robot::fuse::pose_iso(&Pose { xyz: Vec3([0.0; 3]), rpy: Vec3([r, p, y]) }).rotation.to_rotation_matrix();
    let want = nalgebra::Rotation3::from_axis_angle(&nalgebra::Vector3::z_axis(), y)
        * nalgebra::Rotation3::from_axis_angle(&nalgebra::Vector3::y_axis(), p)
        * nalgebra::Rotation3::from_axis_angle(&nalgebra::Vector3::x_axis(), r);
    assert!((m.matrix() - want.matrix()).norm() < 1e-12);
    // A chain of fixed links composes parent-first: C is turned 90° about z and 1 m along x on P,
    // G 1 m along C's x, so G sits at (1, 1, 0) on P and G's child joint is re-parented there.
    let chain = r#"<robot name="chain">
      <link name="P"><inertial><origin xyz="0 0 0"/><mass value="1"/><inertia ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/></inertial></link>
      <link name="C"><inertial><origin xyz="0 0 0"/><mass value="1"/><inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/></inertial></link>
      <link name="G"><inertial><origin xyz="0 0 0"/><mass value="2"/><inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/></inertial></link>
      <link name="H"/>
      <joint name="pc" type="fixed"><parent link="P"/><child link="C"/><origin xyz="1 0 0" rpy="0 0 1.5707963267948966"/></joint>
      <joint name="cg" type="fixed"><parent link="C"/><child link="G"/><origin xyz="1 0 0" rpy="0 0 0"/></joint>
      <joint name="gh" type="revolute"><parent link="G"/><child link="H"/><origin xyz="0 0 0.5" rpy="0 0 0"/><axis xyz="0 0 1"/><limit effort="1" velocity="1" lower="-1" upper="1"/></joint>
    </robot>"#;
    let f = fuse_fixed_links(&urdf_rs::read_from_string(chain).unwrap());
    assert_eq!(f.urdf.links.len(), 2);
    let (carrier, frame) = &f.frames["G"];
    assert_eq!(carrier, "P");
    assert!((frame.translation.vector - nalgebra::Vector3::new(1.0, 1.0, 0.0)).norm() < 1e-12, "{frame:?}");
    let gh = f.urdf.joints.iter().find(|j| j.name == "gh").unwrap();
    assert_eq!(gh.parent.link, "P");
    assert!((gh.origin.xyz[0] - 1.0).abs() < 1e-12 && (gh.origin.xyz[1] - 1.0).abs() < 1e-12 && (gh.origin.xyz[2] - 0.5).abs() < 1e-12, "{:?}", gh.origin);
    let p_link = &f.urdf.links[0];
    assert!((p_link.inertial.mass.value - 4.0).abs() < 1e-12);
    // Centre: (1·0 + 1·(1, 0) + 2·(1, 1)) / 4 = (0.75, 0.5).
    assert!((p_link.inertial.origin.xyz[0] - 0.75).abs() < 1e-12 && (p_link.inertial.origin.xyz[1] - 0.5).abs() < 1e-12, "{:?}", p_link.inertial.origin);
    // The shipped arm: the fixture and the blade fold into link 6, the blade 0.30 m down its axis.
    let model = RobotModel::load(&RobotSpec::default(), &Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios")).unwrap();
    let f = fuse_fixed_links(&model.urdf);
    assert!(f.urdf.joints.iter().all(|j| !matches!(j.joint_type, urdf_rs::JointType::Fixed)));
    assert_eq!(f.urdf.joints.len(), 6);
    let (carrier, frame) = &f.frames["saw_blade"];
    assert_eq!(carrier, "j2n6s300_link_6");
    assert!((frame.translation.vector - nalgebra::Vector3::new(0.0, 0.0, -0.30)).norm() < 1e-12, "{frame:?}");
    let l6 = f.urdf.links.iter().find(|l| l.name == "j2n6s300_link_6").unwrap();
    let parts: Vec<&urdf_rs::Link> = model.urdf.links.iter().filter(|l| ["j2n6s300_link_6", "saw_fixture", "saw_blade"].contains(&l.name.as_str())).collect();
    let m: f64 = parts.iter().map(|l| l.inertial.mass.value).sum();
    assert!((l6.inertial.mass.value - m).abs() < 1e-12);
    let z = (0.05 * -0.01 + 1.65 * -0.13 + 0.008 * -0.30) / m;
    assert!((l6.inertial.origin.xyz[2] - z).abs() < 1e-12, "{:?}", l6.inertial.origin);
}

#[test]
fn the_arm_with_its_fixed_links_folded_moves_as_with_them_kept() {
    // The same servo (gravity + PD to a moving reference) and blade force for 3 s at dt 1 ms,
    // four substeps: the folded plant (the default) against rapier's own fixed links. Measured:
    // max |Δq| 4e-6 rad, blade 8e-7 m, gravity torque 2e-5 N·m, with the arm moved 0.39 rad.
    use cutbench::robot::FixedLinks;
    let model = RobotModel::load(&RobotSpec::default(), &Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios")).unwrap();
    let q0 = [4.4, 3.2, 2.0, 5.5, 2.2, -0.5];
    let mut a = Arm::with_fixed_links(&model, &q0, 0.001, 4, FixedLinks::Fold);
    let mut b = Arm::with_fixed_links(&model, &q0, 0.001, 4, FixedLinks::Keep);
    assert!(a.blade_frame().0.iter().zip(&b.blade_frame().0).all(|(x, y)| (x - y).abs() < 1e-6), "{:?} {:?}", a.blade_frame(), b.blade_frame());
    let (mut dq, mut dblade, mut dg, mut moved) = (0.0f64, 0.0f64, 0.0f64, 0.0f64);
    for k in 0..3000 {
        let t = k as f64 * 0.001;
        let reference: [f64; 6] = std::array::from_fn(|j| q0[j] + 0.2 * (1.5 * t + j as f64).sin() - 0.2 * (j as f64).sin());
        let force = if t > 1.0 { [5.0, -3.0, 2.0] } else { [0.0; 3] };
        let servo = |arm: &Arm| -> [f64; 6] {
            let (g, q, qd) = (arm.gravity_torque(), arm.q(), arm.qd());
            std::array::from_fn(|j| g[j] + 40.0 * (reference[j] - q[j]) - 4.0 * qd[j])
        };
        let (ta, tb) = (servo(&a), servo(&b));
        let (ga, gb) = (a.gravity_torque(), b.gravity_torque());
        a.step(&ta, force, [0.0; 3]);
        b.step(&tb, force, [0.0; 3]);
        for j in 0..6 {
            dq = dq.max((a.q()[j] - b.q()[j]).abs());
            dg = dg.max((ga[j] - gb[j]).abs());
            moved = moved.max((a.q()[j] - q0[j]).abs());
        }
        for i in 0..3 {
            dblade = dblade.max((a.blade_frame().0[i] - b.blade_frame().0[i]).abs());
        }
    }
    assert!(moved > 0.2, "the servo moves the arm: {moved} rad");
    assert!(dq < 1e-4, "max |Δq| {dq:e} rad");
    assert!(dblade < 1e-4, "blade {dblade:e} m");
    assert!(dg < 1e-3, "gravity torque {dg:e} N·m");
}

#[test]
fn an_arm_held_by_its_gravity_torque_stays_put_from_the_first_step() {
    // The URDF inertials are in place before the first step: holding the start pose with the
    // plant's own gravity torque does not move it (the first step used to see every centre of
    // mass at its link's origin, a kick that moved the arm by 0.042 rad in 3 s; now 1e-7).
    let model = RobotModel::load(&RobotSpec::default(), &Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios")).unwrap();
    let q0 = [4.4, 3.2, 2.0, 5.5, 2.2, -0.5];
    let mut arm = Arm::new(&model, &q0, 0.001, 1);
    for _ in 0..3000 {
        let g = arm.gravity_torque();
        arm.step(&g, [0.0; 3], [0.0; 3]);
    }
    let drift = (0..6).map(|j| (arm.q()[j] - q0[j]).abs()).fold(0.0, f64::max);
    assert!(drift < 1e-3, "drift {drift} rad");
}
