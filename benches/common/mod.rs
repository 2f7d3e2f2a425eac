//! Running the peer scripts of a benchmark side by side (issue 10): `CUTBENCH_PEER_PYTHON`
//! names a Python that has the peer's packages (set-up: README "Benchmarks"), the scripts are
//! in `CUTBENCH_PEERS_DIR` (default `benches/peers/`). A peer
//! that cannot run is reported in plain words, never silently replaced by a recorded figure.
#![allow(dead_code)]

use std::path::PathBuf;

/// The Python of the peers, if one is named.
pub fn python() -> Option<String> {
    std::env::var("CUTBENCH_PEER_PYTHON").ok().filter(|s| !s.trim().is_empty())
}

/// The folder of the peer scripts.
pub fn peers_dir() -> PathBuf {
    std::env::var_os("CUTBENCH_PEERS_DIR").map(PathBuf::from).unwrap_or_else(|| PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/benches/peers")))
}

/// Runs `script` of the peers folder with `args`; its result as JSON (the file it writes
/// with `--json FILE` when `json_flag`, else its last stdout line that parses as JSON), or why
/// the peer did not run.
pub fn run_json(script: &str, args: &[String], json_flag: bool) -> Result<serde_json::Value, String> {
    let Some(py) = python() else { return Err("not run: CUTBENCH_PEER_PYTHON is not set (README, Benchmarks)".into()) };
    let path = peers_dir().join(script);
    if !path.is_file() {
        return Err(format!("not run: {} not found (set CUTBENCH_PEERS_DIR)", path.display()));
    }
    let file = std::env::temp_dir().join(format!("cutbench-peer-{}-{script}.json", std::process::id()));
    let mut cmd = std::process::Command::new(&py);
    cmd.arg(&path).args(args);
    if json_flag {
        cmd.arg("--json").arg(&file);
    }
    let o = cmd.output().map_err(|e| format!("not run: {py}: {e}"))?;
    if !o.status.success() {
        let err = String::from_utf8_lossy(&o.stderr);
        return Err(format!("not run: {} failed: {}", script, err.lines().last().unwrap_or("")));
    }
    let out = String::from_utf8_lossy(&o.stdout);
    if json_flag {
        let text = std::fs::read_to_string(&file).map_err(|e| format!("not run: {script} wrote no {}: {e}", file.display()))?;
        let _ = std::fs::remove_file(&file);
        return serde_json::from_str(&text).map_err(|e| format!("not run: {}: {e}", file.display()));
    }
    out.lines().rev().find_map(|l| serde_json::from_str(l).ok()).ok_or_else(|| format!("not run: {script} printed no JSON line"))
}

/// Writes `value` as `target/bench/<name>.json`.
pub fn write_json(name: &str, value: &serde_json::Value) {
    let dir = PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/target/bench"));
    std::fs::create_dir_all(&dir).unwrap();
    let p = dir.join(format!("{name}.json"));
    std::fs::write(&p, serde_json::to_string_pretty(value).unwrap()).unwrap();
    println!("\nwrote {}", p.display());
}
