//! The reference pages under `docs/` are kept true: every field a report can carry is listed
//! in `docs/report.md`, and the README links every page.

mod common;

use bimanual::pipeline::{run, Job, RobotSource, Timing};
use bimanual::robot::BundledRobot;
use serde_json::Value;

/// The field paths of `v` as `docs/report.md` writes them: nested keys joined by `.`, `[]` for
/// the elements of an array of objects (the first element stands for all), and the keys that
/// name a side, a link or a joint replaced by `<side>`, `<link>`, `<joint>`. The approach's
/// check has the trajectory check's fields (the page lists them once).
fn field_paths(v: &Value, prefix: &str, out: &mut std::collections::BTreeSet<String>) {
    let named = |key: &str| -> String {
        if prefix == "human.links" || prefix == "inputs.estimated_lengths" {
            "<link>".into()
        } else if prefix.ends_with(".tracking") {
            "<joint>".into()
        } else if key == "left" || key == "right" {
            "<side>".into()
        } else {
            key.into()
        }
    };
    match v {
        Value::Object(map) if !map.is_empty() => {
            for (k, x) in map {
                let p = if prefix.is_empty() {
                    k.clone()
                } else {
                    format!("{prefix}.{}", named(k))
                };
                field_paths(x, &p, out);
            }
        }
        Value::Array(items) if items.first().is_some_and(|x| x.is_object()) => {
            field_paths(&items[0], &format!("{prefix}.[]"), out);
        }
        _ => {
            out.insert(prefix.replace("robot.trajectory.approach.check.", "robot.trajectory.check."));
        }
    }
}

#[test]
fn every_report_field_is_documented() {
    // Two reports between them carry the optional sections: the default job (a box, palms
    // facing, the mapping reaching) and the Panda pair placed 3 m away (the placement given,
    // every target out of reach: the verdict's misses, the failures).
    let default = run(&Job::default()).unwrap();
    let toml = common::bundled_toml(
        "dual_panda",
        "\n[retarget]\nscale = 1.0\noffset = [3.0, 0.0, 0.45]\n",
    );
    let (_dir, far) = common::temp_file("far.toml", &toml);
    let mut job = Job {
        robot: RobotSource::File(far),
        ..Job::default()
    };
    job.timing.mode = Timing::Demo;
    let missed = run(&job).unwrap();
    assert!(!missed.report.robot.verdict.ok, "the far placement reached");
    // And the searched placement of the bundled Panda pair (its mapping misses).
    let searched = run(&Job {
        robot: RobotSource::Bundled(BundledRobot::DualPanda),
        ..Job::default()
    })
    .unwrap();
    assert!(searched
        .report
        .robot
        .placement_search
        .as_ref()
        .is_some_and(|p| p.plain_miss.is_some()));
    let mut paths = std::collections::BTreeSet::new();
    for r in [&default, &missed, &searched] {
        field_paths(&serde_json::to_value(&r.report).unwrap(), "", &mut paths);
    }
    // And a generated carry's (`bimanual generate`: the skill of the default job's
    // demonstrations at the bundled robot's body).
    let h = &default.human;
    let inputs = h.inputs.iter().map(|i| i.file.clone()).collect();
    let skill = bimanual::skill::Skill::learn(&h.demonstrations, &h.corrected.settings, inputs).unwrap();
    let generated_skill = skill.clone();
    let generated_skill_far = skill.clone();
    let generated = bimanual::pipeline::generate(&bimanual::pipeline::GenerateJob::new(
        skill,
        "skill.json",
        RobotSource::default(),
    ))
    .unwrap();
    field_paths(&serde_json::to_value(&generated.report).unwrap(), "", &mut paths);
    // And one around an obstacle (the bundled Panda pair, a sphere where the lifted object
    // passes: a detour).
    let pose = |c: [f64; 3]| bimanual::pipeline::ObjectPose { centre: c, yaw: 0.0 };
    let around = bimanual::pipeline::generate(&bimanual::pipeline::GenerateJob {
        start: Some(pose([0.46, 0.0, 0.86])),
        goal: Some(pose([0.47, -0.22, 0.86])),
        scene: Some(
            bimanual::scene::Scene::from_toml(
                "[[sphere]]\ncenter = [0.40, -0.10, 1.15]\nradius = 0.04\n",
                "scene.toml",
            )
            .unwrap(),
        ),
        ..bimanual::pipeline::GenerateJob::new(
            generated_skill,
            "skill.json",
            RobotSource::Bundled(BundledRobot::DualPanda),
        )
    })
    .unwrap();
    field_paths(&serde_json::to_value(&around.report).unwrap(), "", &mut paths);
    // And a carry refused before tracking (the goal 3 m away): its report alone.
    let e = bimanual::pipeline::generate(&bimanual::pipeline::GenerateJob {
        goal: Some(pose([3.0, 0.0, 1.0])),
        ..bimanual::pipeline::GenerateJob::new(generated_skill_far, "skill.json", RobotSource::default())
    })
    .unwrap_err();
    let refusal = bimanual::pipeline::RefusalReport::of(&e).expect("a refusal");
    field_paths(&serde_json::to_value(&refusal).unwrap(), "", &mut paths);
    let page = std::fs::read_to_string(common::root().join("docs/report.md")).unwrap();
    let missing: Vec<&String> = paths
        .iter()
        .filter(|p| !page.contains(&format!("`{p}`")))
        .collect();
    assert!(
        missing.is_empty(),
        "report fields that docs/report.md does not list ({} of {}): {missing:#?}",
        missing.len(),
        paths.len()
    );
    // The walk found the sections it must have walked (a broken walk finds nothing missing).
    for p in [
        "robot.verdict.misses.[].hint",
        "refused",
        "robot.reach",
        "robot.placement_search.plain_miss.worst_time",
        "robot.fidelity.height_error",
        "human.links.<link>.constrained.max",
        "robot.ee_position_error.<side>.rms",
        "object.goal_error",
        "request.start.centre",
        "obstacles.detours.[].amplitude",
        "obstacles.clearances.[].approach_links",
        "obstacles.clearances.[].rest_links",
        "feasibility.goal.tip_error.<side>",
    ] {
        assert!(paths.contains(p), "{p} not found in the reports");
    }
}

#[test]
fn the_readme_links_every_reference_page() {
    let readme = std::fs::read_to_string(common::root().join("README.md")).unwrap();
    for entry in std::fs::read_dir(common::root().join("docs")).unwrap() {
        let name = entry.unwrap().file_name().to_string_lossy().into_owned();
        if name.ends_with(".md") {
            assert!(
                readme.contains(&format!("(docs/{name}")),
                "README does not link docs/{name}"
            );
        }
    }
}
