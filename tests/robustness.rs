//! No reader panics on a damaged file (issue 12): thousands of random mutations of a real bag
//! (truncations, bit flips, insertions, deletions) are read; each must be read or refused with
//! an error, never crash. And the generator refuses to write over a real dataset.

mod common;

use cutbench::sim2real::bag::read_bag;
use rand::rngs::StdRng;
use rand::{RngExt, SeedableRng};

#[test]
fn no_mutation_of_a_real_bag_makes_the_reader_panic() {
    let path = common::real_root().join("robot_data/cut_4/cut_4_2.bag");
    let original = std::fs::read(&path).unwrap_or_else(|e| panic!("{}: {e} (the real dataset is needed: see README, The real dataset)", path.display()));
    assert!(read_bag(&path).is_ok());
    let dir = tempfile::tempdir().unwrap();
    let target = dir.path().join("cut_4_2.bag");
    let mut rng = StdRng::seed_from_u64(12);
    let (mut refused, mut read) = (0, 0);
    for i in 0..1500 {
        let mut b = original.clone();
        mutate(&mut b, i, &mut rng, true);
        std::fs::write(&target, &b).unwrap();
        match read_bag(&target) {
            Ok(_) => read += 1,
            Err(e) => {
                assert!(e.to_string().contains("cut_4_2.bag"), "the error names the file: {e}");
                refused += 1;
            }
        }
    }
    // Every truncation is refused (a cut-off bag is never replayed as if whole).
    assert!(refused >= 375, "refused {refused}, read {read}");
}

#[test]
fn a_truncated_bag_is_refused_with_what_is_wrong() {
    let path = common::real_root().join("robot_data/cut_4/cut_4_2.bag");
    let original = std::fs::read(&path).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let target = dir.path().join("short.bag");
    // A few kB missing at the end (the index section): the old reader replayed it as whole.
    std::fs::write(&target, &original[..original.len() - 3000]).unwrap();
    let e = read_bag(&target).unwrap_err().to_string();
    assert!(e.contains("short.bag") && (e.contains("truncated") || e.contains("cut off")), "{e}");
    std::fs::write(&target, &original[..100_000]).unwrap();
    let e = read_bag(&target).unwrap_err().to_string();
    assert!(e.contains("cut off") || e.contains("truncated"), "{e}");
    std::fs::write(&target, b"#ROSBAG V1.2\n").unwrap();
    assert!(read_bag(&target).unwrap_err().to_string().contains("format 2.0"));
}

#[test]
fn generate_refuses_to_write_over_a_real_dataset_or_a_foreign_folder() {
    use cutbench::sim::generate::{generate, GenerateArgs};
    let scenario = std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("scenarios/smoke.toml");
    let args = |out: &std::path::Path, force: bool| GenerateArgs { scenario: scenario.clone(), out: out.to_path_buf(), seed: None, threads: Some(2), shard: None, progress: false, force };
    let dir = tempfile::tempdir().unwrap();
    // A copy of a real dataset's layout: one real recording that must survive.
    let real = dir.path().join("real");
    let rec = real.join("data/cut_1/cut_1_1");
    std::fs::create_dir_all(&rec).unwrap();
    std::fs::create_dir_all(real.join("robot_data/cut_1")).unwrap();
    std::fs::write(rec.join("joint_1.csv"), "real row\n").unwrap();
    for force in [false, true] {
        let e = generate(&args(&real, force)).unwrap_err().to_string();
        assert!(e.contains("real dataset") && e.contains(&real.display().to_string()), "{e}");
    }
    assert_eq!(std::fs::read_to_string(rec.join("joint_1.csv")).unwrap(), "real row\n", "nothing real overwritten");
    assert!(!real.join("manifest.json").exists(), "nothing written");
    // A non-empty folder that is not a cutbench output: refused unless --force.
    let other = dir.path().join("other");
    std::fs::create_dir_all(&other).unwrap();
    std::fs::write(other.join("notes.txt"), "mine").unwrap();
    let e = generate(&args(&other, false)).unwrap_err().to_string();
    assert!(e.contains("--force") && e.contains("manifest"), "{e}");
    assert!(!other.join("data").exists());
    generate(&args(&other, true)).unwrap();
    assert_eq!(std::fs::read_to_string(other.join("notes.txt")).unwrap(), "mine");
    // Its own output is resumed without --force.
    let r = generate(&args(&other, false)).unwrap();
    assert_eq!(r.simulated, 0);
    // A file.
    let file = dir.path().join("file");
    std::fs::write(&file, "x").unwrap();
    let e = generate(&args(&file, false)).unwrap_err().to_string();
    assert!(e.contains("is a file"), "{e}");
}

/// One random mutation of `b`: truncation, bit flips, inserted junk (random bytes when
/// `binary`, else characters a text reader might trip on) or deleted bytes.
fn mutate(b: &mut Vec<u8>, i: usize, rng: &mut StdRng, binary: bool) {
    if b.is_empty() {
        b.push(b'x');
        return;
    }
    match i % 4 {
        0 => b.truncate(rng.random_range(0..b.len())),
        1 => {
            for _ in 0..rng.random_range(1..8) {
                let k = rng.random_range(0..b.len());
                b[k] ^= 1 << rng.random_range(0..8);
            }
        }
        2 => {
            let k = rng.random_range(0..b.len());
            const ALPHABET: &[u8] = b",.-0123456789eEnaNinf \n\t\"=[]{}#xyz";
            let junk: Vec<u8> =
                if binary { (0..rng.random_range(1..64)).map(|_| rng.random::<u8>()).collect() } else { (0..rng.random_range(1..16)).map(|_| ALPHABET[rng.random_range(0..ALPHABET.len())]).collect() };
            b.splice(k..k, junk);
        }
        _ => {
            let k = rng.random_range(0..b.len());
            let n = rng.random_range(1..if binary { 256 } else { 64 }).min(b.len() - k);
            b.drain(k..k + n);
        }
    }
}

#[test]
fn no_mutation_of_a_joint_csv_an_ft_log_or_a_data_file_makes_a_reader_panic() {
    use cutbench::dataset::loader::load_cut;
    use cutbench::sim::scenario::Scenario;
    use cutbench::sim::specimen::Material;
    let real = common::real_root();
    let project = std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    let dir = tempfile::tempdir().unwrap();
    let cut = dir.path().join("data/cut_2/cut_2_1");
    std::fs::create_dir_all(&cut).unwrap();
    for j in 1..=6 {
        std::fs::copy(real.join(format!("data/cut_2/cut_2_1/joint_{j}.csv")), cut.join(format!("joint_{j}.csv"))).unwrap();
    }
    let csv = std::fs::read(cut.join("joint_3.csv")).unwrap();
    let ft = std::fs::read(real.join("ft_sensor_data/cut_2/cut_2_1.csv")).unwrap();
    let scenario = std::fs::read(project.join("scenarios/smoke.toml")).unwrap();
    let material = std::fs::read(project.join("specimens/oak.toml")).unwrap();
    let ft_path = dir.path().join("cut_2_1.csv");
    let mut rng = StdRng::seed_from_u64(7);
    let mut refused = [0usize; 4];
    for i in 0..600 {
        let mut b = csv.clone();
        mutate(&mut b, i, &mut rng, false);
        std::fs::write(cut.join("joint_3.csv"), &b).unwrap();
        let r = std::panic::catch_unwind(|| load_cut(&cut, 2, 1).map(|_| ()).map_err(|e| e.to_string()));
        if let Err(e) = r.unwrap_or_else(|_| panic!("load_cut panicked on mutation {i}")) {
            assert!(e.contains("joint_3.csv"), "{e}");
            refused[0] += 1;
        }
        let mut b = ft.clone();
        mutate(&mut b, i, &mut rng, false);
        std::fs::write(&ft_path, &b).unwrap();
        if let Err(e) =
            std::panic::catch_unwind(|| cutbench::dataset::ft::read_forces(&ft_path).map(|_| ()).map_err(|e| e.to_string())).unwrap_or_else(|_| panic!("read_forces panicked on mutation {i}"))
        {
            assert!(e.contains("cut_2_1.csv"), "{e}");
            refused[1] += 1;
        }
        let mut b = scenario.clone();
        mutate(&mut b, i, &mut rng, false);
        let text = String::from_utf8_lossy(&b).into_owned();
        let p = project.join("scenarios/smoke.toml");
        if std::panic::catch_unwind(|| Scenario::parse(&text, &p).map(|_| ())).unwrap_or_else(|_| panic!("Scenario::parse panicked on mutation {i}")).is_err() {
            refused[2] += 1;
        }
        let mut b = material.clone();
        mutate(&mut b, i, &mut rng, false);
        let text = String::from_utf8_lossy(&b).into_owned();
        let p = project.join("specimens/oak.toml");
        if std::panic::catch_unwind(|| Material::parse(&text, &p).map(|_| ())).unwrap_or_else(|_| panic!("Material::parse panicked on mutation {i}")).is_err() {
            refused[3] += 1;
        }
    }
    // Most mutations break something the readers check (the rest change a number or a comment).
    assert!(refused.iter().all(|&n| n >= 100), "refused per reader: {refused:?}");
}
