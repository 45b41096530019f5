//! `bimanual correct`: readers, alignment and the two-loop correction, with the paper's
//! Figs. 8–10 as numbers and plots.

use std::fmt::Write as _;
use std::path::PathBuf;
use std::process::ExitCode;

use bimanual::correction::{correct, CorrectionSettings};
use bimanual::report::{plot_links, plot_paths, write_atomic, write_json};
use bimanual::skeleton::prep::{
    complete_stretch, estimate_lengths, resample, segment_repetitions, PrepSettings, LINK_PAIRS, SIX,
};
use bimanual::skeleton::{read_recording, Format};
use serde_json::json;

use super::CliError;

#[derive(Debug, clap::Args)]
pub(crate) struct CorrectArgs {
    #[command(flatten)]
    pub(crate) human: HumanArgs,
    /// Output folder.
    #[arg(long, default_value = "out/correct")]
    out: PathBuf,
}

/// The human-side arguments shared by `correct` and `retarget`.
#[derive(Debug, clap::Args)]
pub(crate) struct HumanArgs {
    /// Recordings (default: the bundled synthetic demonstrations in examples/data).
    #[arg(long, num_args = 1..)]
    demos: Vec<PathBuf>,
    /// Force the format instead of detecting it.
    #[arg(long, value_enum)]
    format: Option<FormatArg>,
    /// Body to read (NTU body id, PKU person 0/1) instead of the main one.
    #[arg(long)]
    body: Option<u64>,
    /// Distance between the wrists while holding the object (m), or `none`.
    #[arg(long, default_value = "0.33")]
    box_width: String,
    /// Margin h (m).
    #[arg(long, default_value_t = 0.01)]
    margin: f64,
    /// Link lengths: `auto` (medians of the recording) or `L_SE,L_EW` in metres.
    #[arg(long, default_value = "0.22,0.28")]
    links: String,
}

/// The human side's results.
pub(crate) struct Human {
    /// Plain and corrected paths.
    pub(crate) result: bimanual::correction::Corrected,
    /// The `human` section.
    pub(crate) human: bimanual::correction::HumanReport,
    /// Raw distances per link.
    pub(crate) raw: [Vec<f64>; 5],
    /// Everything else `report.json` says about the inputs.
    pub(crate) inputs: serde_json::Value,
}

fn bundled_demos() -> Vec<PathBuf> {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("examples")
        .join("data");
    (0..10).map(|i| dir.join(super::demo::demo_name(i))).collect()
}

/// The recording formats, as `--format` spells them.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
enum FormatArg {
    /// NTU RGB+D `.skeleton`.
    Ntu,
    /// MSRC-12.
    Msrc12,
    /// MSR Daily Activity 3D.
    MsrDaily,
    /// PKU-MMD.
    Pku,
    /// Azure Kinect Body Tracking JSON.
    Azure,
    /// CSV, long or wide.
    Csv,
}

impl From<FormatArg> for Format {
    fn from(f: FormatArg) -> Self {
        match f {
            FormatArg::Ntu => Format::Ntu,
            FormatArg::Msrc12 => Format::Msrc12,
            FormatArg::MsrDaily => Format::MsrDaily,
            FormatArg::Pku => Format::Pku,
            FormatArg::Azure => Format::Azure,
            FormatArg::Csv => Format::Csv,
        }
    }
}

/// Reads, prepares and corrects the demonstrations.
pub(crate) fn human_side(a: &HumanArgs, quiet: bool) -> Result<Human, CliError> {
    let files = if a.demos.is_empty() {
        bundled_demos()
    } else {
        a.demos.clone()
    };
    let usage = |m: String| CliError::Usage(m);
    let box_width = match a.box_width.as_str() {
        "none" => None,
        v => Some(
            v.parse::<f64>()
                .map_err(|_| usage(format!("--box-width: `{v}` is not a number or `none`")))?,
        ),
    };
    let mut recordings = Vec::new();
    for f in &files {
        let r = read_recording(f, a.format.map(Format::from), a.body).map_err(|e| usage(e.to_string()))?;
        if !quiet {
            eprintln!("read {} ({:?}, {} frames)", f.display(), r.format, r.len());
        }
        recordings.push(r);
    }
    let prep = PrepSettings::default();
    let mut demos = Vec::new();
    let mut inputs = Vec::new();
    for r in &recordings {
        let st = complete_stretch(r, &prep);
        let (t, j, w, rep) = (&st.times, &st.joints, &st.weights, &st.report);
        if t.len() < 10 {
            return Err(usage(format!(
                "{}: fewer than 10 frames with all six arm joints",
                r.source.display()
            )));
        }
        let segments = segment_repetitions(t, j);
        for &(s, e) in &segments {
            demos.push(resample(t, j, w, s, e, prep.samples));
        }
        inputs.push(json!({
            "file": r.source.display().to_string(), "format": r.format, "frames": r.len(),
            "frames_kept": rep.frames_kept, "filled_gaps": rep.filled_gaps, "long_gaps": rep.long_gaps,
            "repetitions": segments.len(),
            "tracking": SIX.iter().map(|j| (j.name(), r.tracking(*j))).collect::<std::collections::BTreeMap<_, _>>(),
        }));
    }
    let refs: Vec<&bimanual::skeleton::Recording> = recordings.iter().collect();
    let estimated = estimate_lengths(&refs);
    let (upper, fore) = if a.links == "auto" {
        let need = |v: Option<f64>, what: &str| {
            v.ok_or_else(|| usage(format!("--links auto: no frame with both {what} tracked")))
        };
        (
            [
                need(estimated[0], "left shoulder and elbow")?,
                need(estimated[2], "right shoulder and elbow")?,
            ],
            [
                need(estimated[1], "left elbow and wrist")?,
                need(estimated[3], "right elbow and wrist")?,
            ],
        )
    } else {
        let parts: Vec<f64> = a
            .links
            .split(',')
            .map(|s| s.trim().parse::<f64>())
            .collect::<Result<_, _>>()
            .map_err(|_| {
                usage(format!(
                    "--links: expected `auto` or `L_SE,L_EW`, got `{}`",
                    a.links
                ))
            })?;
        match parts.as_slice() {
            [se, ew] => ([*se; 2], [*ew; 2]),
            _ => return Err(usage(format!("--links: expected two lengths, got `{}`", a.links))),
        }
    };
    let settings = CorrectionSettings {
        margin: a.margin,
        upper_arm: upper,
        forearm: fore,
        box_width,
        ..CorrectionSettings::default()
    };
    if !quiet {
        eprintln!(
            "correcting {} demonstrations ({} recordings)...",
            demos.len(),
            recordings.len()
        );
    }
    let result = correct(&demos, &settings).map_err(|e| usage(e.to_string()))?;
    let raw: [Vec<f64>; 5] =
        LINK_PAIRS.map(|(x, y)| recordings.iter().flat_map(|r| r.distances(x, y)).collect());
    let human = result.report(&raw);
    let inputs = json!({
        "inputs": inputs,
        "demonstrations": demos.len(),
        "estimated_lengths": {"left_upper_arm": estimated[0], "left_forearm": estimated[1], "right_upper_arm": estimated[2], "right_forearm": estimated[3], "wrist_distance": estimated[4]},
        "settings": settings,
    });
    Ok(Human {
        result,
        human,
        raw,
        inputs,
    })
}

/// Writes the corrected skeleton and the human plots into `out`.
pub(crate) fn write_human(out: &std::path::Path, h: &Human) -> Result<(), CliError> {
    std::fs::create_dir_all(out).map_err(|e| CliError::Output(out.to_path_buf(), e))?;
    let result = &h.result;
    let mut csv = String::from("time");
    for j in SIX {
        let _ = write!(csv, ",{0}_x,{0}_y,{0}_z", j.name());
    }
    csv.push('\n');
    let n = result.corrected[0].len();
    for k in 0..n {
        let _ = write!(csv, "{}", result.corrected[0].times[k]);
        for tr in &result.corrected {
            let p = tr.position(k);
            let _ = write!(csv, ",{},{},{}", p[0], p[1], p[2]);
        }
        csv.push('\n');
    }
    write_atomic(&out.join("skeleton_corrected.csv"), csv.as_bytes())?;
    plot_links(result, &h.raw, &out.join("links.png"))?;
    plot_paths(result, &out.join("paths.png"))?;
    Ok(())
}

/// Prints the link figures.
pub(crate) fn print_human(human: &bimanual::correction::HumanReport) {
    for (name, l) in human
        .links
        .iter()
        .map(|(n, l)| (n.as_str(), l))
        .chain(human.wrist_distance.iter().map(|l| ("wrist_distance", l)))
    {
        let r = |x: Option<bimanual::correction::Range>| x.map_or((f64::NAN, f64::NAN), |r| (r.min, r.max));
        let (raw, plain, cons) = (r(l.raw), r(l.plain), r(l.constrained));
        println!(
            "{name:<16} target {:.3} m  raw [{:.3}, {:.3}]  plain [{:.3}, {:.3}]  constrained [{:.4}, {:.4}]  within ±h {:.1} %",
            l.target,
            raw.0,
            raw.1,
            plain.0,
            plain.1,
            cons.0,
            cons.1,
            100.0 * l.constrained_within_margin
        );
    }
}

pub(crate) fn run(a: CorrectArgs) -> Result<ExitCode, CliError> {
    let h = human_side(&a.human, false)?;
    write_human(&a.out, &h)?;
    let mut report = h.inputs.clone();
    report["human"] = serde_json::to_value(&h.human).map_err(std::io::Error::other)?;
    write_json(&a.out.join("report.json"), &report)?;
    print_human(&h.human);
    println!(
        "wrote {}/skeleton_corrected.csv, report.json, links.png, paths.png",
        a.out.display()
    );
    Ok(ExitCode::SUCCESS)
}
