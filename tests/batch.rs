//! `bimanual batch` (issue 13), through the binary: shards whose union is the unsharded run,
//! identical files whatever `--jobs`, kill and resume, failing jobs that fail alone, and the
//! cluster examples' command lines. Files are compared byte for byte, except the wall times
//! (`report.json`'s `timing` and `placement_search.seconds` / `first_pass_seconds`, the summary's `seconds`), which
//! are measurements, not results.

mod common;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};

fn bimanual(cwd: &Path, args: &[&str]) -> (Option<i32>, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_bimanual"))
        .current_dir(cwd)
        .args(args)
        .output()
        .unwrap();
    (
        out.status.code(),
        String::from_utf8_lossy(&out.stderr).into_owned() + &String::from_utf8_lossy(&out.stdout),
    )
}

/// A folder with four of the bundled demonstrations and a manifest of them on both bundled
/// robots (8 jobs; alone, recordings 03 and 07 leave a tip out of reach at a few steps on the
/// Panda pair, so they are not among them).
fn setup() -> tempfile::TempDir {
    let dir = tempfile::tempdir().unwrap();
    let data = common::root().join("examples/data");
    std::fs::create_dir(dir.path().join("demos")).unwrap();
    let mut manifest = String::from("demos,robot,box_width\n");
    for i in [1, 2, 5, 8] {
        let f = format!("synthetic_box_lift_{i:02}.skeleton");
        std::fs::copy(data.join(&f), dir.path().join("demos").join(&f)).unwrap();
        for robot in ["bundled:dual_panda", "bundled:dual_anthro"] {
            manifest.push_str(&format!("demos/{f},{robot},0.33\n"));
        }
    }
    std::fs::write(dir.path().join("manifest.csv"), manifest).unwrap();
    dir
}

/// Drops wall-time keys from a JSON value.
fn strip_times(v: &mut serde_json::Value) {
    if let Some(m) = v.as_object_mut() {
        m.remove("timing");
        m.remove("seconds");
        m.remove("first_pass_seconds");
        for (_, x) in m.iter_mut() {
            strip_times(x);
        }
    }
}

/// Every file under `dir` (relative path → content), wall times removed from JSON.
fn contents(dir: &Path) -> BTreeMap<PathBuf, String> {
    let mut out = BTreeMap::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                stack.push(p);
                continue;
            }
            let rel = p.strip_prefix(dir).unwrap().to_path_buf();
            let text = std::fs::read_to_string(&p).unwrap();
            let name = rel.to_string_lossy().into_owned();
            let text = if name.ends_with(".json") {
                let mut v: serde_json::Value = serde_json::from_str(&text).unwrap();
                strip_times(&mut v);
                v.to_string()
            } else if name.ends_with(".jsonl") {
                text.lines()
                    .map(|l| {
                        let mut v: serde_json::Value = serde_json::from_str(l).unwrap();
                        strip_times(&mut v);
                        v.to_string()
                    })
                    .collect::<Vec<_>>()
                    .join("\n")
            } else if name.ends_with("summary.csv") {
                // The `seconds` column (second to last).
                text.lines()
                    .map(|l| {
                        let mut f: Vec<&str> = l.split(',').collect();
                        let n = f.len();
                        f.remove(n - 2);
                        f.join(",")
                    })
                    .collect::<Vec<_>>()
                    .join("\n")
            } else {
                text
            };
            out.insert(rel, text);
        }
    }
    out
}

#[test]
fn shards_jobs_and_resume_give_the_same_files() {
    let dir = setup();
    let p = dir.path();
    let (code, err) = bimanual(p, &["batch", "manifest.csv", "--out", "one", "--jobs", "1"]);
    assert_eq!(code, Some(0), "{err}");
    let one = contents(&p.join("one"));
    let folders = std::fs::read_dir(p.join("one"))
        .unwrap()
        .filter(|e| e.as_ref().unwrap().path().is_dir())
        .count();
    assert_eq!(folders, 8);
    // Every job folder: the retarget files and the marker, and the written trajectory holds.
    for robot in ["dual_panda", "dual_anthro"] {
        let folder = std::fs::read_dir(p.join("one"))
            .unwrap()
            .map(|e| e.unwrap().path())
            .find(|f| {
                f.file_name()
                    .unwrap()
                    .to_string_lossy()
                    .contains(&format!("-{robot}-"))
            })
            .unwrap();
        let r = if robot == "dual_panda" {
            bimanual::robot::BundledRobot::DualPanda
        } else {
            bimanual::robot::BundledRobot::DualAnthro
        };
        common::check_written(&folder, &r.load().unwrap());
        assert!(folder.join("batch.json").exists() && !folder.join("robot.png").exists());
    }
    // --jobs 2: the same files.
    let (code, err) = bimanual(p, &["batch", "manifest.csv", "--out", "two", "--jobs", "2"]);
    assert_eq!(code, Some(0), "{err}");
    assert_eq!(contents(&p.join("two")), one, "--jobs 1 and --jobs 2 differ");
    // Three shards into one folder, then merged: the unsharded run's folders and summary.
    for k in 0..3 {
        let shard = format!("{k}/3");
        let (code, err) = bimanual(
            p,
            &["batch", "manifest.csv", "--out", "sharded", "--shard", &shard],
        );
        assert_eq!(code, Some(0), "{err}");
    }
    let (code, err) = bimanual(p, &["batch", "--merge", "sharded", "--out", "sharded"]);
    assert_eq!(code, Some(0), "{err}");
    let mut sharded = contents(&p.join("sharded"));
    sharded.retain(|k, _| !k.to_string_lossy().starts_with("summary.shard-"));
    assert_eq!(sharded, one, "the union of the shards differs from one run");
    // Kill a run part way, rerun: the uninterrupted run's files.
    let mut child = Command::new(env!("CARGO_BIN_EXE_bimanual"))
        .current_dir(p)
        .args(["batch", "manifest.csv", "--out", "killed", "--jobs", "2"])
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    std::thread::sleep(std::time::Duration::from_millis(600));
    let _ = child.kill();
    let _ = child.wait();
    let (code, err) = bimanual(p, &["batch", "manifest.csv", "--out", "killed", "--jobs", "2"]);
    assert_eq!(code, Some(0), "{err}");
    let mut killed = contents(&p.join("killed"));
    killed.retain(|k, _| !k.to_string_lossy().contains(".partial-"));
    assert_eq!(killed, one, "kill and resume differs from one run");
    // A rerun of a complete batch runs nothing.
    let (code, out) = bimanual(p, &["batch", "manifest.csv", "--out", "one"]);
    assert_eq!(code, Some(0));
    assert!(out.contains("(8 already complete)"), "{out}");
}

#[test]
fn a_missing_and_a_malformed_recording_fail_alone() {
    let dir = setup();
    let p = dir.path();
    std::fs::write(p.join("demos/broken.skeleton"), "3\n1\nnot a number\n").unwrap();
    std::fs::write(
        p.join("bad.jsonl"),
        "{\"demos\": \"demos/synthetic_box_lift_01.skeleton\", \"robot\": \"bundled:dual_anthro\"}\n\
         {\"demos\": \"demos/absent.skeleton\"}\n\
         {\"demos\": [\"demos/broken.skeleton\"], \"robot\": \"bundled:dual_panda\"}\n\
         {\"demos\": \"demos/synthetic_box_lift_0[25].skeleton\", \"box_width\": \"0.33\"}\n",
    )
    .unwrap();
    let (code, out) = bimanual(p, &["batch", "bad.jsonl", "--out", "o"]);
    assert_eq!(code, Some(1), "{out}");
    let rows: Vec<serde_json::Value> = std::fs::read_to_string(p.join("o/summary.jsonl"))
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert_eq!(rows.len(), 4);
    let status: Vec<&str> = rows.iter().map(|r| r["status"].as_str().unwrap()).collect();
    assert_eq!(status, ["ok", "failed", "failed", "ok"]);
    assert!(
        rows[1]["message"].as_str().unwrap().contains("absent.skeleton"),
        "{}",
        rows[1]
    );
    assert!(
        rows[2]["message"].as_str().unwrap().contains("broken.skeleton"),
        "{}",
        rows[2]
    );
    assert_eq!(rows[1]["exit"], 2);
    // The failed jobs wrote no folder; the others did.
    let folders: Vec<String> = std::fs::read_dir(p.join("o"))
        .unwrap()
        .map(|e| e.unwrap())
        .filter(|e| e.path().is_dir())
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .collect();
    assert_eq!(folders.len(), 2, "{folders:?}");
    // A manifest whose settings are wrong does not start.
    std::fs::write(p.join("worse.csv"), "demos,box_width\ndemos/x.skeleton,wide\n").unwrap();
    let (code, out) = bimanual(p, &["batch", "worse.csv", "--out", "w"]);
    assert_eq!(code, Some(2), "{out}");
    assert!(out.contains("row 1") && out.contains("box_width"), "{out}");
    assert!(!p.join("w").exists());
}

#[test]
fn the_cluster_examples_run_a_sharded_batch() {
    let dir = common::root().join("examples/cluster");
    let slurm = std::fs::read_to_string(dir.join("slurm_array.sh")).unwrap();
    assert!(slurm.starts_with("#!/bin/bash"));
    assert!(slurm.lines().any(|l| l.starts_with("#SBATCH --array=")));
    let line = slurm
        .lines()
        .find(|l| l.starts_with("bimanual batch"))
        .expect("a bimanual batch line");
    assert!(
        line.contains("\"$MANIFEST\"") && line.contains("--out \"$OUT\""),
        "{line}"
    );
    // The shard comes from Slurm's variables, which the batch reads itself.
    assert!(!line.contains("--shard"), "{line}");
    let k8s = std::fs::read_to_string(dir.join("k8s_indexed_job.yaml")).unwrap();
    let field = |key: &str| {
        k8s.lines()
            .find_map(|l| l.trim().strip_prefix(key).map(|v| v.trim().to_owned()))
            .unwrap_or_else(|| panic!("{key} missing"))
    };
    assert_eq!(field("completionMode:"), "Indexed");
    let completions = field("completions:");
    let command = field("command:");
    let args: Vec<String> = serde_json::from_str(&command).expect("command is a JSON-style list");
    assert_eq!(&args[..2], ["bimanual", "batch"]);
    let shards = args.iter().position(|a| a == "--shards").expect("--shards");
    assert_eq!(args[shards + 1], completions, "--shards must equal completions");
    // The Slurm script itself, as two array tasks would run it (the binary first on PATH),
    // then the merge: the unsharded batch's summary rows.
    let work = setup();
    let w = work.path();
    let bin = Path::new(env!("CARGO_BIN_EXE_bimanual"))
        .parent()
        .unwrap()
        .to_path_buf();
    let path = format!("{}:{}", bin.display(), std::env::var("PATH").unwrap_or_default());
    for task in ["1", "2"] {
        let out = Command::new("bash")
            .arg(dir.join("slurm_array.sh"))
            .args(["manifest.csv", "out"])
            .current_dir(w)
            .env("PATH", &path)
            .env("SLURM_ARRAY_TASK_ID", task)
            .env("SLURM_ARRAY_TASK_MIN", "1")
            .env("SLURM_ARRAY_TASK_COUNT", "2")
            .env("SLURM_CPUS_PER_TASK", "1")
            .output()
            .unwrap();
        assert!(
            out.status.success(),
            "task {task}: {}",
            String::from_utf8_lossy(&out.stderr)
        );
    }
    let (code, err) = bimanual(w, &["batch", "--merge", "out", "--out", "out"]);
    assert_eq!(code, Some(0), "{err}");
    let (code, err) = bimanual(w, &["batch", "manifest.csv", "--out", "whole"]);
    assert_eq!(code, Some(0), "{err}");
    let rows = |f: &Path| -> Vec<serde_json::Value> {
        std::fs::read_to_string(f)
            .unwrap()
            .lines()
            .map(|l| {
                let mut v: serde_json::Value = serde_json::from_str(l).unwrap();
                strip_times(&mut v);
                v
            })
            .collect()
    };
    assert_eq!(
        rows(&w.join("out/summary.jsonl")),
        rows(&w.join("whole/summary.jsonl"))
    );
    assert!(
        w.join("out/summary.shard-0-of-2.jsonl").exists()
            && w.join("out/summary.shard-1-of-2.jsonl").exists()
    );
    // Both command lines are accepted by the binary (dry: a manifest that does not exist is
    // a clean error naming it, not a usage error about the flags).
    let tmp = tempfile::tempdir().unwrap();
    let mut a: Vec<&str> = args[1..].iter().map(String::as_str).collect();
    a[1] = "absent_manifest.csv";
    let (code, out) = bimanual(tmp.path(), &a);
    assert_eq!(code, Some(2), "{out}");
    assert!(out.contains("absent_manifest.csv"), "{out}");
}

#[test]
fn skill_rows_generate_carries_beside_retargetings() {
    // A JSON Lines manifest: two generated carries of one skill (`skill`, `start`, `goal`,
    // `duration`; one with the demonstrated start at the robot's body) and a retargeting.
    // Each job's folder holds what `bimanual generate` / `retarget` write (with `object.csv`
    // for the carries, and the same trajectory.csv as `bimanual generate` writes for the same
    // request, byte for byte); a second run finds them complete. A row with both `demos` and
    // `skill`, or a `box_width` on a skill row, stops the batch before it starts (exit 2).
    let dir = setup();
    let (code, log) = bimanual(dir.path(), &["learn", "--out", "skill.json"]);
    assert_eq!(code, Some(0), "{log}");
    let rows = [
        r#"{"skill": "skill.json", "goal": "0.35,-0.05,0.1,0.3", "duration": 3.0, "name": "carry_a"}"#,
        r#"{"skill": "skill.json", "start": "0.3,0.05,0.05", "goal": "0.3,-0.1,0.1,0.2", "name": "carry_b"}"#,
        r#"{"demos": "demos/synthetic_box_lift_01.skeleton", "name": "lift"}"#,
    ];
    std::fs::write(dir.path().join("skills.jsonl"), rows.join("\n")).unwrap();
    let (code, log) = bimanual(dir.path(), &["batch", "skills.jsonl", "--out", "out"]);
    assert_eq!(code, Some(0), "{log}");
    let summary = std::fs::read_to_string(dir.path().join("out/summary.jsonl")).unwrap();
    let rows: Vec<serde_json::Value> = summary
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert_eq!(rows.len(), 3);
    for r in &rows {
        assert_eq!(r["exit"], 0, "{r}");
    }
    for name in ["carry_a", "carry_b"] {
        let folder = dir.path().join("out").join(name);
        for f in ["object.csv", "trajectory.csv", "report.json", "batch.json"] {
            assert!(folder.join(f).exists(), "{name}/{f}");
        }
    }
    assert!(!dir.path().join("out/lift/object.csv").exists());
    // The retargeting row's summary carries its report's reversal totals (recounted from the
    // files by `tests/fidelity.rs`); a generated carry has no fidelity figures: empty.
    let lift = rows.iter().find(|r| r["name"] == "lift").unwrap();
    let report: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir.path().join("out/lift/report.json")).unwrap()).unwrap();
    let rev = &report["robot"]["fidelity"]["reversals"];
    assert!(rev["joints"]["total"].as_u64().unwrap() > 0, "{rev}");
    assert_eq!(lift["joint_reversals"], rev["joints"]["total"], "{lift}");
    assert_eq!(lift["arm_reversals"], rev["robot_arms"]["total"], "{lift}");
    assert_eq!(lift["human_arm_reversals"], rev["human_arms"]["total"], "{lift}");
    let carry = rows.iter().find(|r| r["name"] == "carry_a").unwrap();
    assert!(carry["joint_reversals"].is_null(), "{carry}");
    let (code, log) = bimanual(
        dir.path(),
        &[
            "generate",
            "--skill",
            "skill.json",
            "--goal",
            "0.35,-0.05,0.1,0.3",
            "--duration",
            "3",
            "--out",
            "alone",
        ],
    );
    assert_eq!(code, Some(0), "{log}");
    assert_eq!(
        std::fs::read(dir.path().join("alone/trajectory.csv")).unwrap(),
        std::fs::read(dir.path().join("out/carry_a/trajectory.csv")).unwrap()
    );
    let marker = std::fs::read(dir.path().join("out/carry_a/batch.json")).unwrap();
    let (code, log) = bimanual(dir.path(), &["batch", "skills.jsonl", "--out", "out"]);
    assert_eq!(code, Some(0), "{log}");
    assert_eq!(
        marker,
        std::fs::read(dir.path().join("out/carry_a/batch.json")).unwrap(),
        "run again"
    );
    // A carry beyond the arms' reach is a miss of its own row (exit 3, as `generate`'s), with
    // no files; the batch goes on and exits 3.
    std::fs::write(
        dir.path().join("far.jsonl"),
        [
            r#"{"skill": "skill.json", "goal": "0.3,0,2.5", "name": "far"}"#,
            r#"{"skill": "skill.json", "goal": "0.35,-0.05,0.1,0.3", "duration": 3.0, "name": "near"}"#,
        ]
        .join("\n"),
    )
    .unwrap();
    let (code, log) = bimanual(dir.path(), &["batch", "far.jsonl", "--out", "far"]);
    assert_eq!(code, Some(3), "{log}");
    let summary = std::fs::read_to_string(dir.path().join("far/summary.jsonl")).unwrap();
    let rows: Vec<serde_json::Value> = summary
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    let far = rows.iter().find(|r| r["name"] == "far").unwrap();
    assert_eq!(
        (far["exit"].clone(), far["status"].clone()),
        (3.into(), "missed".into()),
        "{far}"
    );
    assert!(
        far["message"]
            .as_str()
            .unwrap()
            .contains("beyond the arm's reach"),
        "{far}"
    );
    assert!(!dir.path().join("far/far/trajectory.csv").exists());
    let near = rows.iter().find(|r| r["name"] == "near").unwrap();
    assert_eq!(near["exit"], 0, "{near}");
    for (bad, needle) in [
        (
            r#"{"skill": "skill.json", "demos": "demos/synthetic_box_lift_01.skeleton"}"#,
            "not both",
        ),
        (r#"{"skill": "skill.json", "box_width": "0.4"}"#, "box_width"),
        (r#"{"skill": "skill.json", "goal": "1,2"}"#, "goal"),
    ] {
        std::fs::write(dir.path().join("bad.jsonl"), bad).unwrap();
        let (code, log) = bimanual(dir.path(), &["batch", "bad.jsonl", "--out", "bad"]);
        assert_eq!(code, Some(2), "{bad}: {log}");
        assert!(log.contains(needle), "{bad}: {log}");
    }
}
