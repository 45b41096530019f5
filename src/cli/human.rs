//! The human-side arguments and figures shared by `correct` and `retarget`.

use std::path::PathBuf;

use bimanual::correction::HumanReport;
use bimanual::pipeline::{BoxWidth, HumanSettings, Job, LinkLengths};
use bimanual::skeleton::Format;

use super::CliError;

/// The human-side arguments shared by `correct` and `retarget`.
#[derive(Debug, clap::Args)]
pub(crate) struct HumanArgs {
    /// Recordings (default: the bundled synthetic demonstrations, as `bimanual demo` writes them).
    #[arg(long, num_args = 1..)]
    demos: Vec<PathBuf>,
    /// Force the format instead of detecting it.
    #[arg(long, value_enum)]
    format: Option<FormatArg>,
    /// Body to read (NTU body id, PKU person 0/1) instead of the main one.
    #[arg(long)]
    body: Option<u64>,
    /// Distance between the wrists while holding the object (m), or `none`.
    #[arg(long, default_value_t = BoxWidth::default())]
    box_width: BoxWidth,
    /// Margin h (m).
    #[arg(long, default_value_t = HumanSettings::default().margin)]
    margin: f64,
    /// Link lengths: `auto` (medians of the recording) or `L_SE,L_EW` in metres.
    #[arg(long, default_value_t = HumanSettings::default().links)]
    links: LinkLengths,
}

impl HumanArgs {
    /// The job of these arguments (the robot and IK at their defaults).
    pub(crate) fn job(&self) -> Result<Job, CliError> {
        Ok(Job {
            demos: self.demos.clone(),
            format: self.format.map(Format::from),
            body: self.body,
            human: HumanSettings {
                box_width: self.box_width.0,
                margin: self.margin,
                links: self.links,
                ..HumanSettings::default()
            },
            ..Job::default()
        })
    }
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

/// Prints the link figures.
pub(crate) fn print_human(human: &HumanReport) {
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
