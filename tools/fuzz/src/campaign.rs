//! What a campaign is made of, shared by the driver (main.rs) and the test suite's smoke run
//! (crates/ttmr-core/tests/fuzz_smoke.rs): the seed corpus, input i of a campaign, running one
//! input on a target, and the stage an outcome reached.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use crate::rng::Rng;
use crate::targets::{self, Limits, ModelObservation};
use crate::{gen, mutate};

/// The fuzz targets.
pub const TARGETS: [&str; 4] = ["scenario", "sweep", "csv", "model"];

pub fn is_finding_name(name: &str) -> bool {
    ["crash-", "hang-", "abort-", "odd-"]
        .iter()
        .any(|p| name.starts_with(p))
}

/// The seed corpus of a target: every file of DIR/TARGET except saved findings.
pub fn load_seeds(corpus: &Path, target: &str) -> Vec<Vec<u8>> {
    let mut files: Vec<PathBuf> = std::fs::read_dir(corpus.join(target))
        .map(|d| d.filter_map(|e| e.ok().map(|e| e.path())).collect())
        .unwrap_or_default();
    files.retain(|p| {
        p.is_file()
            && !p
                .file_name()
                .and_then(|n| n.to_str())
                .is_some_and(|n| is_finding_name(n) || n.ends_with(".txt"))
    });
    files.sort();
    files.iter().filter_map(|p| std::fs::read(p).ok()).collect()
}

pub fn run_target(
    target: &str,
    input: &[u8],
    limits: &Limits,
    obs: &mut ModelObservation,
) -> String {
    match target {
        "scenario" => targets::scenario_target(input, limits),
        "sweep" => targets::sweep_target(input, limits),
        "csv" => targets::csv_target(input, limits),
        _ => targets::model_target(input, limits, obs),
    }
}

/// Input `index` of the campaign: a structured sample or mutations of pool entries.
pub fn make_input(
    target: &str,
    rng: &mut Rng,
    pool: &[Vec<u8>],
    structured: Option<f64>,
) -> Vec<u8> {
    let structured = structured.unwrap_or(match target {
        "model" => 0.6,
        _ => 0.5,
    });
    if pool.is_empty() || rng.chance(structured) {
        return match target {
            "scenario" => gen::scenario(rng).into_bytes(),
            "sweep" => gen::sweep(rng).into_bytes(),
            "csv" => gen::csv(rng).into_bytes(),
            _ => targets::ModelInput::generate(rng).to_text().into_bytes(),
        };
    }
    if target == "model" {
        let text = String::from_utf8_lossy(&pool[rng.below(pool.len())]).to_string();
        let mut input = targets::ModelInput::from_text(&text)
            .unwrap_or_else(|_| targets::ModelInput::generate(rng));
        input.mutate(rng);
        return input.to_text().into_bytes();
    }
    let a = &pool[rng.below(pool.len())];
    let b = &pool[rng.below(pool.len())];
    mutate::mutate(rng, a, b)
}

/// How far an input got: the part before the first ':' of each '\t'-separated piece of its
/// outcome (e.g. `parse`, `load`, `stepper|run`), the whole outcome for the model target.
pub fn stage(outcome: &str) -> String {
    outcome
        .split('\t')
        .map(|p| {
            let head = p.split(':').next().unwrap_or(p);
            if ["run:", "stepper:", "last:", "csv:ok"]
                .iter()
                .any(|prefix| p.starts_with(prefix))
            {
                p.split(':').take(2).collect::<Vec<_>>().join(":")
            } else if ["paper", "exact", "kinematic"].contains(&head) {
                p.to_string()
            } else {
                head.to_string()
            }
        })
        .collect::<Vec<_>>()
        .join("|")
}

pub fn stage_line(stages: &BTreeMap<String, u64>) -> String {
    stages
        .iter()
        .map(|(k, v)| format!("{}={v}", k.replace([' ', ';'], "_")))
        .collect::<Vec<_>>()
        .join(";")
}
