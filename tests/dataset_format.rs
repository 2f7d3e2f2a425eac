//! `docs/dataset_format.md` names every column and field the writers write: the joint-file
//! columns, `contact.csv`'s header, every key of `episode.json` (params and summary) and of
//! `manifest.json`, and the analysis outputs' headers.

use cutbench::dataset::layout::CONTACT_HEADER;
use cutbench::sim::generate::{generate, GenerateArgs};
use std::path::PathBuf;

fn doc() -> String {
    std::fs::read_to_string(PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("docs/dataset_format.md")).unwrap()
}

fn named(doc: &str, name: &str) -> bool {
    doc.contains(&format!("`{name}`")) || doc.contains(&format!("`{name},")) || doc.contains(&format!(",{name}`")) || doc.contains(&format!(",{name},"))
}

#[test]
fn the_format_page_names_every_column_and_field_the_writers_write() {
    let doc = doc();
    let d = tempfile::tempdir().unwrap();
    let out = d.path().join("syn");
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    generate(&GenerateArgs { scenario: root.join("scenarios/smoke.toml"), out: out.clone(), seed: None, threads: Some(2), shard: Some((1, 4)), progress: false, force: false }).unwrap();
    let mut missing = Vec::new();
    // contact.csv: the header the writer writes, column by column.
    let contact = std::fs::read_to_string(out.join("data/cut_1/cut_1_1/contact.csv")).unwrap();
    assert_eq!(contact.lines().next(), Some(CONTACT_HEADER));
    missing.extend(CONTACT_HEADER.split(',').filter(|c| !named(&doc, c)).map(|c| format!("contact.csv column {c}")));
    // joint files: seven columns.
    let joint = std::fs::read_to_string(out.join("data/cut_1/cut_1_1/joint_1.csv")).unwrap();
    assert_eq!(joint.lines().next().unwrap().split(',').count(), 7);
    for c in ["position_rad", "velocity_rad_per_s", "torque_nm", "time_s", "cutting_flag", "material_label", "thickness_label"] {
        if !named(&doc, c) {
            missing.push(format!("joint column {c}"));
        }
    }
    // episode.json and manifest.json: every top-level key, and every key of params and summary.
    let ep: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(out.join("data/cut_1/cut_1_1/episode.json")).unwrap()).unwrap();
    for (what, obj) in [("episode.json", &ep), ("episode.json params", &ep["params"]), ("episode.json summary", &ep["summary"])] {
        for k in obj.as_object().unwrap().keys() {
            if !named(&doc, k) {
                missing.push(format!("{what} key {k}"));
            }
        }
    }
    let manifest: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(out.join("manifest.json")).unwrap()).unwrap();
    for k in manifest.as_object().unwrap().keys() {
        if !named(&doc, k) {
            missing.push(format!("manifest.json key {k}"));
        }
    }
    // The analysis outputs' headers.
    for h in ["time_s,fx_n,fy_n,fz_n,force_n", "time_s,contact,ft_force_n", "time_s,contact_probability,contact"] {
        if !doc.contains(h) {
            missing.push(format!("header {h}"));
        }
    }
    assert!(missing.is_empty(), "docs/dataset_format.md does not name: {missing:?}");
}
