//! Throughput benchmark (not a test): training windows/s of the VAE, VQ-VAE and LSTM on the
//! real dataset's training windows, and the exact SVM's fit time on raw windows and on 11-d
//! latents — against peers run in the same run: PyTorch training the same models on windows of
//! the same shapes (`torch_train.py`, when `CUTBENCH_PEER_PYTHON` has `torch`) and
//! scikit-learn's SVC on the same windows (when that Python, else `python3`, has
//! `scikit-learn`); ratios printed, `target/bench/throughput.json` written.
//!
//! Run: `cargo bench --bench throughput` (real data from `CUTBENCH_REAL_DATA`, else
//! `../shared/datasets/aml_robot_cutting_dataset`). Thread count: `RAYON_NUM_THREADS`.

use cutbench::dataset::{self, Fractions, Normalizer, Protocol, Task, WindowConfig};
use cutbench::eval::svm::{fit, SvmParams};
use cutbench::models::train::{train, Data, TrainConfig};
use cutbench::models::{build, map_rows, Decoder, LstmConfig, ModelSpec, VaeConfig, VqVaeConfig};
use indicatif::ProgressBar;
use std::io::Write;
use std::path::PathBuf;
use std::time::Instant;

mod common;

fn main() {
    // As the CLI does: the pool with RAYON_NUM_THREADS's count (1 for the figures), candle's
    // matmuls on one thread (else candle reads /proc/cpuinfo on every matmul).
    let pool_threads = cutbench::threads::configure();
    let root = std::env::var_os("CUTBENCH_REAL_DATA").map(PathBuf::from).unwrap_or_else(|| PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/../shared/datasets/aml_robot_cutting_dataset")));
    let ds = dataset::load_root(&root).unwrap_or_else(|e| panic!("{e}"));
    let w = dataset::make_windows(&ds, &WindowConfig::default());
    let s = dataset::split(&w, Protocol::ByCut, Fractions::default(), 0);
    let (tr, va) = (w.subset(&s.train), w.subset(&s.val));
    let norm = Normalizer::fit(&tr).unwrap();
    let dim = tr.input_dim();
    let (xtr, ytr, xva, yva) = (norm.inputs(&tr), norm.targets(&tr), norm.inputs(&va), norm.targets(&va));
    let threads = pool_threads.to_string();
    println!("cutbench throughput benchmark — {} training windows, H = 5, input {} features, {threads} pool thread(s) (RAYON_NUM_THREADS), candle on one", tr.len(), dim);
    // The peer and cutbench alternate over ROUNDS rounds and each side keeps its best round:
    // on this shared 2-core machine one round of either moves by 10–20 % from run to run.
    const ROUNDS: usize = 2;
    let epochs = 10;
    println!("\n## Training throughput (Adam, batch 128, {epochs} epochs each; windows/s = epochs × windows / wall time; best of {ROUNDS} rounds, the peer and cutbench alternating)");
    let cfg = TrainConfig { max_epochs: epochs, patience: epochs, ..TrainConfig::default() };
    let specs = [
        ("vae-both", ModelSpec::Vae(VaeConfig { input_dim: dim, decoder: Decoder::Both, ..VaeConfig::default() })),
        ("vae-recon", ModelSpec::Vae(VaeConfig { input_dim: dim, decoder: Decoder::Reconstruction, ..VaeConfig::default() })),
        ("vqvae-both", ModelSpec::VqVae(VqVaeConfig { input_dim: dim, ..VqVaeConfig::default() })),
        ("lstm", ModelSpec::Lstm(LstmConfig::default())),
    ];
    let (mut ours, mut peers) = (vec![0f64; specs.len()], vec![None::<f64>; specs.len()]);
    let mut peer_errors = Vec::new();
    let mut latent11 = None;
    for _ in 0..ROUNDS {
        match common::run_json("torch_train.py", &["--windows".into(), tr.len().to_string(), "--history".into(), "5".into(), "--threads".into(), "1".into()], false) {
            Ok(v) => {
                for ((name, _), best) in specs.iter().zip(peers.iter_mut()) {
                    if let Some(p) = v[name.replace('-', "_")].as_f64() {
                        *best = Some(best.map_or(p, |b: f64| b.max(p)));
                    }
                }
            }
            Err(why) => peer_errors.push(why),
        }
        for ((name, spec), best) in specs.iter().zip(ours.iter_mut()) {
            let (model, vm) = build(spec, 0).unwrap();
            let t0 = Instant::now();
            let rep =
                train(&model, &vm, Data { x: &xtr, y: &ytr, input_dim: dim, target_dim: 12 }, Data { x: &xva, y: &yva, input_dim: dim, target_dim: 12 }, &cfg, 0, &ProgressBar::hidden()).unwrap();
            *best = best.max((rep.epochs_run * tr.len()) as f64 / t0.elapsed().as_secs_f64());
            if *name == "vae-both" {
                latent11 = map_rows(&xtr, dim, |t| model.latent(t)).unwrap();
            }
        }
    }
    // Said when no round ran the peer (its figures then null); a round that failed beside one that
    // ran is said too, the figures being that one round's.
    let peer_note = (!peer_errors.is_empty()).then(|| format!("{} ({} of {ROUNDS} rounds)", peer_errors[0], peer_errors.len()));
    if let Some(why) = &peer_note {
        println!("PyTorch peer {why}");
    }
    println!("| model | windows/s | peer (PyTorch, this run) | ratio |");
    println!("|---|---|---|---|");
    let mut wps_json = serde_json::Map::new();
    for (((name, _), wps), peer) in specs.iter().zip(&ours).zip(&peers) {
        match peer {
            Some(p) => println!("| {name} | {wps:.0} | {p:.0} | {:.2} |", wps / p),
            None => println!("| {name} | {wps:.0} | not run | — |"),
        }
        wps_json.insert(name.replace('-', "_"), serde_json::json!({ "cutbench": wps, "torch": peer }));
    }
    let raw = norm.inputs_f64(&tr);
    let (lat, ldim) = latent11.unwrap();
    let lat: Vec<f64> = lat.into_iter().map(f64::from).collect();
    let cases: Vec<(&str, &[f64], usize, Task)> = vec![
        ("raw window, cutting (2 classes)", &raw, dim, Task::Cutting),
        ("raw window, material (5 classes)", &raw, dim, Task::Material),
        ("11-d latent, cutting", &lat, ldim, Task::Cutting),
        ("11-d latent, material", &lat, ldim, Task::Material),
    ];
    let py = common::python().unwrap_or_else(|| "python3".into());
    let sklearn = std::process::Command::new(&py).args(["-c", "import sklearn"]).status().map(|s| s.success()).unwrap_or(false);
    let mut svm_json = serde_json::Map::new();
    println!("\n## Exact RBF SVM fit (C = 1, gamma = scale) on {} training windows", tr.len());
    println!("| features | cutbench fit (s) | support vectors | scikit-learn SVC fit (s) | ratio (cutbench / sklearn) |");
    println!("|---|---|---|---|---|");
    let tmp = std::env::temp_dir().join(format!("cutbench-svm-bench-{}", std::process::id()));
    std::fs::create_dir_all(&tmp).unwrap();
    for (i, (name, x, d, task)) in cases.iter().enumerate() {
        let y = tr.labels(*task);
        let t0 = Instant::now();
        let m = fit(x, *d, &y, &SvmParams::default()).unwrap();
        let ours = t0.elapsed().as_secs_f64();
        let theirs = if sklearn {
            let file = tmp.join(format!("case{i}.csv"));
            let mut f = std::io::BufWriter::new(std::fs::File::create(&file).unwrap());
            for (row, label) in x.chunks_exact(*d).zip(&y) {
                let line: Vec<String> = row.iter().map(|v| format!("{v:e}")).collect();
                writeln!(f, "{},{}", line.join(","), label).unwrap();
            }
            drop(f);
            let script = "import sys,time,numpy as np\nfrom sklearn.svm import SVC\nd=np.loadtxt(sys.argv[1],delimiter=',')\nX,y=d[:,:-1],d[:,-1].astype(int)\nt=time.perf_counter();m=SVC(kernel='rbf',C=1.0,gamma='scale').fit(X,y);print(time.perf_counter()-t, m.n_support_.sum())";
            let o = std::process::Command::new(&py).args(["-c", script]).arg(&file).output().unwrap();
            let out = String::from_utf8_lossy(&o.stdout);
            let mut it = out.split_whitespace();
            let secs: Option<f64> = it.next().and_then(|v| v.parse().ok());
            let nsv: Option<usize> = it.next().and_then(|v| v.parse().ok());
            secs.map(|s| (s, nsv.unwrap_or(0)))
        } else {
            None
        };
        match theirs {
            Some((s, nsv)) => println!("| {name} | {ours:.2} | {} (sklearn {nsv}) | {s:.2} | {:.2} |", m.n_support(), ours / s),
            None => println!("| {name} | {ours:.2} | {} | not run (no scikit-learn in {py}) | — |", m.n_support()),
        }
        svm_json.insert(name.to_string(), serde_json::json!({ "cutbench": ours, "sklearn": theirs.map(|t| t.0) }));
    }
    let _ = std::fs::remove_dir_all(&tmp);
    common::write_json(
        "throughput",
        &serde_json::json!({ "windows_per_s": wps_json, "svm_fit_s": svm_json, "threads": threads, "training_windows": tr.len(), "rounds": ROUNDS, "peer_note": peer_note }),
    );
}
