//! Readers for the real Kinect formats (documented in each sample's PROVENANCE.txt and by the
//! datasets' authors), and format detection.

use std::collections::HashMap;
use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::skeleton::{malformed, ArmJoint, Frame, JointSample, Recording, SkeletonError, Tracking};
use crate::Real;

/// A recording format.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Format {
    /// NTU RGB+D `.skeleton` (Kinect v2, 25 joints, tracking states).
    Ntu,
    /// MSRC-12 gesture files (Kinect v1, 20 joints, timestamp per line).
    Msrc12,
    /// MSR Daily Activity 3D skeleton text (Kinect v1, 20 joints, two rows per joint).
    MsrDaily,
    /// PKU-MMD skeleton text (Kinect v2 joint order, two persons per line).
    Pku,
    /// Azure Kinect Body Tracking JSON (offline processor; 32 joints, millimetres).
    Azure,
    /// Plain CSV, long or wide.
    Csv,
}

/// Kinect v2 (NTU, PKU) joint indices of the arm joints, in [`ArmJoint::ALL`] order.
const KINECT2: [usize; 8] = [4, 5, 6, 7, 8, 9, 10, 11];
/// Kinect v1 (MSRC-12, MSR Daily): the same indices.
const KINECT1: [usize; 8] = [4, 5, 6, 7, 8, 9, 10, 11];
/// Azure Kinect (k4abt) indices: SHOULDER/ELBOW/WRIST/HAND, left then right.
const AZURE: [usize; 8] = [5, 6, 7, 8, 12, 13, 14, 15];
/// The largest coordinate a recording may hold (m; in millimetres-as-metres mistakes too).
const MAX_COORDINATE: Real = 100.0;
/// Nominal Kinect frame rate for formats without time stamps.
const KINECT_HZ: Real = 30.0;

impl Format {
    /// Detects the format from the extension and the first line.
    ///
    /// # Errors
    /// [`SkeletonError::UnknownFormat`].
    pub fn detect(path: &Path, text: &str) -> Result<Self, SkeletonError> {
        let ext = path
            .extension()
            .and_then(|e| e.to_str())
            .unwrap_or("")
            .to_ascii_lowercase();
        let first = text.lines().find(|l| !l.trim().is_empty()).unwrap_or("").trim();
        let numbers: Vec<&str> = first.split_whitespace().collect();
        let all_numeric = !numbers.is_empty() && numbers.iter().all(|t| t.parse::<f64>().is_ok());
        let unknown = |why: String| SkeletonError::UnknownFormat {
            path: path.to_path_buf(),
            why,
        };
        match ext.as_str() {
            "skeleton" => Ok(Format::Ntu),
            "json" => Ok(Format::Azure),
            _ if first.starts_with('{') => Ok(Format::Azure),
            _ if first.contains(',') && first.chars().any(|c| c.is_ascii_alphabetic()) => Ok(Format::Csv),
            _ if all_numeric && numbers.len() == 81 => Ok(Format::Msrc12),
            _ if all_numeric && numbers.len() == 150 => Ok(Format::Pku),
            _ if all_numeric && numbers.len() == 2 => Ok(Format::MsrDaily),
            _ if all_numeric && numbers.len() == 1 => Ok(Format::Ntu),
            _ => Err(unknown(format!("first line has {} fields", numbers.len()))),
        }
    }
}

/// Reads a recording; `format` forces the format, `body` picks a body (NTU: body id; PKU:
/// person 0 or 1) instead of the main one.
///
/// The main body is the one present in the most frames (NTU bodies are told apart by id;
/// ties go to the one with more tracked arm joints).
///
/// # Errors
/// A missing file, an unknown format, a malformed file, or no tracked arm joint at all.
pub fn read_recording(
    path: &Path,
    format: Option<Format>,
    body: Option<u64>,
) -> Result<Recording, SkeletonError> {
    let text = std::fs::read_to_string(path).map_err(|source| SkeletonError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    read_recording_text(&text, path, format, body)
}

/// [`read_recording`] of a recording already in memory; `path` names it in messages and
/// its extension takes part in format detection.
///
/// ```
/// use bimanual::skeleton::{read_recording_text, ArmJoint, Format};
/// use std::path::Path;
///
/// let csv = "time,joint,x,y,z\n0.0,wrist_left,0.1,0.2,2.0\n0.1,wrist_left,0.1,0.3,2.0\n";
/// let r = read_recording_text(csv, Path::new("mine.csv"), None, None)?;
/// assert_eq!(r.format, Format::Csv);
/// assert_eq!(r.frames[1].get(ArmJoint::WristLeft).unwrap().position, [0.1, 0.3, 2.0]);
/// # Ok::<(), bimanual::skeleton::SkeletonError>(())
/// ```
///
/// # Errors
/// As [`read_recording`], but for the file itself.
pub fn read_recording_text(
    text: &str,
    path: &Path,
    format: Option<Format>,
    body: Option<u64>,
) -> Result<Recording, SkeletonError> {
    let format = match format {
        Some(f) => f,
        None => Format::detect(path, text)?,
    };
    let (times, frames) = match format {
        Format::Ntu => ntu(path, text, body)?,
        Format::Msrc12 => msrc12(path, text)?,
        Format::MsrDaily => msr_daily(path, text)?,
        Format::Pku => pku(path, text, body)?,
        Format::Azure => azure(path, text, body)?,
        Format::Csv => csv_table(path, text)?,
    };
    // A Kinect sees a few metres: coordinates beyond MAX_COORDINATE are not a measurement (and
    // would overflow the correction's squared errors).
    for (k, f) in frames.iter().enumerate() {
        if let Some(v) = f
            .joints
            .iter()
            .flatten()
            .flat_map(|j| j.position)
            .find(|v| v.abs() > MAX_COORDINATE)
        {
            return Err(malformed(
                path,
                0,
                format!(
                    "frame {}: a coordinate of {v:e} m is not a position a Kinect measures (at most {MAX_COORDINATE} m)",
                    k + 1
                ),
            ));
        }
    }
    if times.iter().any(|t| !t.is_finite()) || times.windows(2).any(|w| w[1] < w[0]) {
        return Err(malformed(
            path,
            0,
            "time stamps must be finite and must not decrease",
        ));
    }
    if !frames.iter().any(|f| f.joints.iter().any(Option::is_some)) {
        return Err(SkeletonError::NoArmFrames {
            path: path.to_path_buf(),
        });
    }
    Ok(Recording {
        source: path.to_path_buf(),
        format,
        times,
        frames,
    })
}

/// Whitespace tokens with their line numbers: the tokens of `str::split_whitespace` on each of
/// `str::lines` (Unicode whitespace; a line ends at `\n`), found by scanning the bytes. Written
/// by hand rather than as that chain of iterators (boxed, with a UTF-8 decode per character):
/// on the bundled recordings (~350,000 numbers) the chain took more instructions than parsing
/// the numbers (88 against 64 million), the scan half of them.
struct Tokens<'a> {
    path: &'a Path,
    text: &'a str,
    /// Where the next token's search starts (a character boundary).
    at: usize,
    /// The line of the last token returned (1-based).
    line: usize,
    /// The line at `at`.
    line_at: usize,
}

/// `char::is_whitespace` of an ASCII byte: tab, line feed, vertical tab, form feed, carriage
/// return and space.
#[inline(always)]
fn ascii_space(b: u8) -> bool {
    matches!(b, b'\t'..=b'\r' | b' ')
}

impl<'a> Tokens<'a> {
    fn new(path: &'a Path, text: &'a str) -> Self {
        Self {
            path,
            text,
            at: 0,
            line: 1,
            line_at: 1,
        }
    }

    /// The width in bytes of the non-ASCII whitespace character at `i`, or 0 where the
    /// character there is not whitespace.
    fn wide_space_at(&self, i: usize) -> usize {
        match self.text[i..].chars().next() {
            Some(c) if c.is_whitespace() => c.len_utf8(),
            _ => 0,
        }
    }

    /// The next token and its line.
    fn token(&mut self) -> Option<(usize, &'a str)> {
        let bytes = self.text.as_bytes();
        let mut i = self.at;
        loop {
            match bytes.get(i) {
                None => {
                    self.at = i;
                    return None;
                }
                Some(&b) if b < 0x80 => {
                    if !ascii_space(b) {
                        break;
                    }
                    self.line_at += usize::from(b == b'\n');
                    i += 1;
                }
                Some(_) => match self.wide_space_at(i) {
                    0 => break,
                    w => i += w,
                },
            }
        }
        let start = i;
        while let Some(&b) = bytes.get(i) {
            if b < 0x80 {
                if ascii_space(b) {
                    break;
                }
                i += 1;
            } else if self.wide_space_at(i) > 0 {
                break;
            } else {
                // A non-ASCII character of the token: step over it whole.
                i += self.text[i..].chars().next().map_or(1, char::len_utf8);
            }
        }
        self.at = i;
        Some((self.line_at, &self.text[start..i]))
    }

    fn next<T: std::str::FromStr>(&mut self, what: &str) -> Result<T, SkeletonError> {
        match self.token() {
            Some((l, t)) => {
                self.line = l;
                t.parse()
                    .map_err(|_| malformed(self.path, l, format!("expected {what}, found `{t}`")))
            }
            None => Err(malformed(
                self.path,
                self.line,
                format!("file ends where {what} was expected"),
            )),
        }
    }

    fn finite(&mut self, what: &str) -> Result<Real, SkeletonError> {
        let v: Real = self.next(what)?;
        if v.is_finite() {
            Ok(v)
        } else {
            Err(malformed(self.path, self.line, format!("{what} is not finite")))
        }
    }
}

fn sample(p: [Real; 3], tracking: Tracking) -> Option<JointSample> {
    // An all-zero position is how every Kinect format writes "no joint".
    (p != [0.0; 3]).then_some(JointSample {
        position: p,
        tracking,
    })
}

fn nominal_times(n: usize) -> Vec<Real> {
    (0..n).map(|k| k as Real / KINECT_HZ).collect()
}

fn ntu(path: &Path, text: &str, want: Option<u64>) -> Result<(Vec<Real>, Vec<Frame>), SkeletonError> {
    let mut tok = Tokens::new(path, text);
    let n_frames: usize = tok.next("the frame count")?;
    // Per frame: the bodies with their id, arm joints, and tracked-joint count.
    // Counts read from the file never size an allocation beyond what the file can hold (a
    // frame takes at least two characters): a count of 4294967296 must not reserve 1 TB.
    let mut per_frame: Vec<Vec<(u64, Frame, usize)>> = Vec::with_capacity(n_frames.min(text.len() / 2));
    for _ in 0..n_frames {
        let n_bodies: usize = tok.next("a body count")?;
        let mut bodies = Vec::with_capacity(n_bodies.min(8));
        for _ in 0..n_bodies {
            let id: u64 = tok.next("a body id")?;
            for _ in 0..9 {
                tok.finite("a body header field")?;
            }
            let n_joints: usize = tok.next("a joint count")?;
            let mut frame = Frame::default();
            let mut tracked = 0;
            for j in 0..n_joints {
                let p = [tok.finite("x")?, tok.finite("y")?, tok.finite("z")?];
                for _ in 0..8 {
                    tok.finite("a joint field")?;
                }
                let state: u8 = tok.next("a tracking state (0, 1 or 2)")?;
                if let Some(k) = KINECT2.iter().position(|&i| i == j) {
                    let tracking = match state {
                        2 => Some(Tracking::Tracked),
                        1 => Some(Tracking::Inferred),
                        0 => None,
                        _ => {
                            return Err(malformed(
                                path,
                                tok.line,
                                format!("tracking state {state} is not 0, 1 or 2"),
                            ))
                        }
                    };
                    frame.joints[k] = tracking.and_then(|t| sample(p, t));
                    tracked += usize::from(tracking == Some(Tracking::Tracked));
                }
            }
            bodies.push((id, frame, tracked));
        }
        per_frame.push(bodies);
    }
    let chosen = match want {
        Some(id) => id,
        None => {
            let mut score: HashMap<u64, (usize, usize)> = HashMap::new();
            for bodies in &per_frame {
                for (id, _, tracked) in bodies {
                    let e = score.entry(*id).or_default();
                    e.0 += 1;
                    e.1 += tracked;
                }
            }
            score
                .into_iter()
                .max_by_key(|(id, s)| (*s, u64::MAX - id))
                .map_or(0, |(id, _)| id)
        }
    };
    let frames: Vec<Frame> = per_frame
        .iter()
        .map(|bodies| {
            bodies
                .iter()
                .find(|b| b.0 == chosen)
                .map(|b| b.1)
                .unwrap_or_default()
        })
        .collect();
    if want.is_some() && frames.iter().all(|f| f.joints.iter().all(Option::is_none)) {
        return Err(malformed(path, 0, format!("no body with id {chosen}")));
    }
    Ok((nominal_times(frames.len()), frames))
}

/// Kinect v1 joints from a flat row of 20 × (x, y, z, w).
fn kinect1_frame(vals: &[Real]) -> Frame {
    let mut f = Frame::default();
    for (k, &j) in KINECT1.iter().enumerate() {
        let b = 4 * j;
        f.joints[k] = sample([vals[b], vals[b + 1], vals[b + 2]], Tracking::Tracked);
    }
    f
}

fn numeric_line(path: &Path, line_no: usize, line: &str) -> Result<Vec<Real>, SkeletonError> {
    line.split_whitespace()
        .map(|t| match t.parse::<Real>() {
            Ok(v) if v.is_finite() => Ok(v),
            _ => Err(malformed(path, line_no, format!("`{t}` is not a finite number"))),
        })
        .collect()
}

fn msrc12(path: &Path, text: &str) -> Result<(Vec<Real>, Vec<Frame>), SkeletonError> {
    let (mut times, mut frames) = (Vec::new(), Vec::new());
    let mut t0 = None;
    for (i, line) in text.lines().enumerate() {
        if line.trim().is_empty() {
            continue;
        }
        let vals = numeric_line(path, i + 1, line)?;
        if vals.len() != 81 {
            return Err(malformed(
                path,
                i + 1,
                format!("expected 81 numbers (time + 20 × 4), found {}", vals.len()),
            ));
        }
        // Leading all-zero rows: no skeleton yet.
        if frames.is_empty() && vals[1..].iter().all(|v| *v == 0.0) {
            continue;
        }
        let t = vals[0];
        let start = *t0.get_or_insert(t);
        // Time stamps count microseconds (~33,170 per frame at 30 Hz).
        let ts = (t - start) * 1e-6;
        if let Some(&last) = times.last() {
            if ts <= last {
                return Err(malformed(path, i + 1, "time stamps do not increase"));
            }
        }
        times.push(ts);
        frames.push(kinect1_frame(&vals[1..]));
    }
    Ok((times, frames))
}

fn msr_daily(path: &Path, text: &str) -> Result<(Vec<Real>, Vec<Frame>), SkeletonError> {
    let mut tok = Tokens::new(path, text);
    let n_frames: usize = tok.next("the frame count")?;
    let n_joints: usize = tok.next("the joint count")?;
    if n_joints != 20 {
        return Err(malformed(
            path,
            1,
            format!("expected 20 joints (Kinect v1), found {n_joints}"),
        ));
    }
    let mut frames = Vec::with_capacity(n_frames.min(text.len() / 2));
    for _ in 0..n_frames {
        let rows: usize = tok.next("a row count")?;
        let mut vals = vec![0.0; 80];
        for r in 0..rows {
            let row = [
                tok.finite("x")?,
                tok.finite("y")?,
                tok.finite("z")?,
                tok.finite("c")?,
            ];
            // Rows alternate world (x y z c) and screen (u v d c); the first skeleton only.
            if r % 2 == 0 && r / 2 < 20 {
                vals[4 * (r / 2)..4 * (r / 2) + 4].copy_from_slice(&row);
            }
        }
        frames.push(kinect1_frame(&vals));
    }
    Ok((nominal_times(frames.len()), frames))
}

fn pku(path: &Path, text: &str, want: Option<u64>) -> Result<(Vec<Real>, Vec<Frame>), SkeletonError> {
    let mut people: [Vec<Frame>; 2] = [Vec::new(), Vec::new()];
    for (i, line) in text.lines().enumerate() {
        if line.trim().is_empty() {
            continue;
        }
        let vals = numeric_line(path, i + 1, line)?;
        if vals.len() != 150 {
            return Err(malformed(
                path,
                i + 1,
                format!("expected 150 numbers (2 × 25 × xyz), found {}", vals.len()),
            ));
        }
        for (p, person) in people.iter_mut().enumerate() {
            let mut f = Frame::default();
            for (k, &j) in KINECT2.iter().enumerate() {
                let b = 75 * p + 3 * j;
                f.joints[k] = sample([vals[b], vals[b + 1], vals[b + 2]], Tracking::Tracked);
            }
            person.push(f);
        }
    }
    let present = |fs: &[Frame]| fs.iter().filter(|f| f.joints.iter().any(Option::is_some)).count();
    let pick = match want {
        Some(p) if p < 2 => p as usize,
        Some(p) => {
            return Err(malformed(
                path,
                0,
                format!("PKU-MMD has persons 0 and 1, not {p}"),
            ))
        }
        None => usize::from(present(&people[1]) > present(&people[0])),
    };
    let frames = std::mem::take(&mut people[pick]);
    Ok((nominal_times(frames.len()), frames))
}

/// The Azure Kinect offline processor's JSON, as far as it is read.
#[derive(Deserialize)]
struct AzureFile {
    frames: Vec<AzureFrame>,
    /// Joint names in column order (else the k4abt order).
    joint_names: Option<Vec<String>>,
}

#[derive(Deserialize)]
struct AzureFrame {
    timestamp_usec: Option<Real>,
    #[serde(default)]
    bodies: Vec<AzureBody>,
}

#[derive(Deserialize)]
struct AzureBody {
    #[serde(default)]
    body_id: u64,
    /// Per joint `[x, y, z]` in millimetres.
    joint_positions: Option<Vec<Vec<Real>>>,
    /// Per joint, k4abt's confidence level (older files: `confidence_level`).
    #[serde(alias = "confidence_level")]
    joint_confidence_levels: Option<Vec<Real>>,
}

fn azure(path: &Path, text: &str, want: Option<u64>) -> Result<(Vec<Real>, Vec<Frame>), SkeletonError> {
    let file: AzureFile = serde_json::from_str(text).map_err(|e| {
        malformed(
            path,
            e.line(),
            format!("not an Azure Kinect offline-processor JSON (a `frames` array of bodies): {e}"),
        )
    })?;
    // Joint indices from `joint_names` when present, else the k4abt order.
    let index: [usize; 8] = match &file.joint_names {
        Some(names) => {
            let mut idx = AZURE;
            for (k, j) in ArmJoint::ALL.iter().enumerate() {
                if let Some(i) = names.iter().position(|n| ArmJoint::parse(n) == Some(*j)) {
                    idx[k] = i;
                }
            }
            idx
        }
        None => AZURE,
    };
    let mut count: HashMap<u64, usize> = HashMap::new();
    for b in file.frames.iter().flat_map(|f| &f.bodies) {
        *count.entry(b.body_id).or_default() += 1;
    }
    let chosen = want.unwrap_or_else(|| {
        count
            .iter()
            .max_by_key(|(id, c)| (**c, u64::MAX - **id))
            .map_or(0, |(id, _)| *id)
    });
    let (mut times, mut frames) = (Vec::new(), Vec::new());
    let mut t0 = None;
    for (fi, f) in file.frames.iter().enumerate() {
        let ts = f
            .timestamp_usec
            .ok_or_else(|| malformed(path, 0, format!("frame {fi} has no timestamp_usec")))?;
        let start = *t0.get_or_insert(ts);
        let mut frame = Frame::default();
        if let Some(b) = f.bodies.iter().find(|b| b.body_id == chosen) {
            let pos = b
                .joint_positions
                .as_ref()
                .ok_or_else(|| malformed(path, 0, format!("frame {fi}: body without joint_positions")))?;
            for (k, &j) in index.iter().enumerate() {
                let Some(p) = pos.get(j).filter(|p| p.len() == 3) else {
                    return Err(malformed(
                        path,
                        0,
                        format!("frame {fi}: joint {j} is not [x, y, z]"),
                    ));
                };
                if p.iter().any(|x| !x.is_finite()) {
                    return Err(malformed(
                        path,
                        0,
                        format!("frame {fi}: joint {j} is not numeric"),
                    ));
                }
                let xyz = [p[0] / 1000.0, p[1] / 1000.0, p[2] / 1000.0]; // millimetres
                                                                         // k4abt confidence: 0 none, 1 low (predicted), 2 medium, 3 high.
                let level = b.joint_confidence_levels.as_ref().and_then(|c| c.get(j)).copied();
                let tracking = match level {
                    Some(0.0) => None,
                    Some(1.0) => Some(Tracking::Inferred),
                    _ => Some(Tracking::Tracked),
                };
                frame.joints[k] = tracking.and_then(|t| sample(xyz, t));
            }
        }
        times.push((ts - start) * 1e-6);
        frames.push(frame);
    }
    Ok((times, frames))
}

/// CSV, long (`time,joint,x,y,z[,confidence]`) or wide (`time,<joint>_x,<joint>_y,<joint>_z,...`).
/// Confidence: if any value exceeds 1 the column holds Kinect tracking states (0 gap,
/// 1 inferred, 2 tracked); otherwise confidences in [0, 1] (0 gap, below 0.5 inferred).
fn csv_table(path: &Path, text: &str) -> Result<(Vec<Real>, Vec<Frame>), SkeletonError> {
    let mut rdr = csv::ReaderBuilder::new()
        .trim(csv::Trim::All)
        .from_reader(text.as_bytes());
    let headers: Vec<String> = rdr
        .headers()
        .map_err(|e| malformed(path, 1, format!("bad CSV header: {e}")))?
        .iter()
        .map(|h| h.to_ascii_lowercase())
        .collect();
    let col = |name: &str| headers.iter().position(|h| h == name);
    let time_col = col("time")
        .or_else(|| col("t"))
        .or_else(|| col("time_s"))
        .ok_or_else(|| malformed(path, 1, "no `time` column"))?;
    let num = |rec: &csv::StringRecord, c: usize, line: usize| -> Result<Real, SkeletonError> {
        let s = rec.get(c).unwrap_or("");
        match s.parse::<Real>() {
            Ok(v) if v.is_finite() => Ok(v),
            _ => Err(malformed(
                path,
                line,
                format!("`{s}` in column `{}` is not a finite number", headers[c]),
            )),
        }
    };
    let records: Vec<csv::StringRecord> = rdr.records().collect::<Result<_, _>>().map_err(|e| {
        malformed(
            path,
            e.position().map_or(0, |p| p.line() as usize),
            format!("bad CSV row: {e}"),
        )
    })?;
    let mut rows: Vec<(Real, ArmJoint, [Real; 3], Option<Real>)> = Vec::new();
    if let (Some(jc), Some(xc), Some(yc), Some(zc)) = (col("joint"), col("x"), col("y"), col("z")) {
        let cc = col("confidence");
        for (i, r) in records.iter().enumerate() {
            let line = i + 2;
            let name = r.get(jc).unwrap_or("");
            let Some(j) = ArmJoint::parse(name) else { continue }; // other joints are not arm joints
            let c = cc.map(|c| num(r, c, line)).transpose()?;
            rows.push((
                num(r, time_col, line)?,
                j,
                [num(r, xc, line)?, num(r, yc, line)?, num(r, zc, line)?],
                c,
            ));
        }
    } else {
        let mut found = false;
        for j in ArmJoint::ALL {
            let find = |axis: &str| {
                headers.iter().position(|h| {
                    h.strip_suffix(axis).is_some_and(|stem| {
                        ArmJoint::parse(stem.trim_end_matches(['_', '.', ' '])) == Some(j)
                    })
                })
            };
            if let (Some(xc), Some(yc), Some(zc)) = (find("x"), find("y"), find("z")) {
                found = true;
                let cc = find("confidence");
                for (i, r) in records.iter().enumerate() {
                    let line = i + 2;
                    let c = cc.map(|c| num(r, c, line)).transpose()?;
                    rows.push((
                        num(r, time_col, line)?,
                        j,
                        [num(r, xc, line)?, num(r, yc, line)?, num(r, zc, line)?],
                        c,
                    ));
                }
            }
        }
        if !found {
            return Err(malformed(
                path,
                1,
                "neither long (time,joint,x,y,z) nor wide (time,<joint>_x,...) columns",
            ));
        }
    }
    let states = rows.iter().any(|r| r.3.is_some_and(|c| c > 1.0));
    let mut times: Vec<Real> = rows.iter().map(|r| r.0).collect();
    times.sort_by(Real::total_cmp);
    times.dedup();
    let mut frames = vec![Frame::default(); times.len()];
    for (t, j, p, c) in rows {
        let k = times.partition_point(|&x| x < t);
        let tracking = match (c, states) {
            (None, _) => Some(Tracking::Tracked),
            (Some(c), true) if c >= 2.0 => Some(Tracking::Tracked),
            (Some(c), true) if c >= 1.0 => Some(Tracking::Inferred),
            (Some(c), false) if c >= 0.5 => Some(Tracking::Tracked),
            (Some(c), false) if c > 0.0 => Some(Tracking::Inferred),
            _ => None,
        };
        frames[k].joints[j.index()] = tracking.and_then(|tr| sample(p, tr));
    }
    let t0 = times.first().copied().unwrap_or(0.0);
    Ok((times.iter().map(|t| t - t0).collect(), frames))
}

#[cfg(test)]
mod tests {
    use super::Tokens;
    use proptest::prelude::*;
    use std::path::Path;

    /// The tokens and lines of the chain of iterators the scanner replaces.
    fn by_lines(text: &str) -> Vec<(usize, &str)> {
        text.lines()
            .enumerate()
            .flat_map(|(i, l)| l.split_whitespace().map(move |t| (i + 1, t)))
            .collect()
    }

    fn scanned(text: &str) -> Vec<(usize, &str)> {
        let mut tok = Tokens::new(Path::new("t"), text);
        std::iter::from_fn(|| tok.token()).collect()
    }

    proptest! {
        // Texts of digits, signs, ASCII whitespace of every kind (\x0B and \x0C included),
        // CR LF line ends and non-ASCII characters, whitespace (NBSP, em space, ideographic
        // space, line separator) or not (é, ∞, 😀): the same tokens on the same lines.
        #[test]
        fn the_scanner_finds_the_tokens_of_lines_and_split_whitespace(
            parts in proptest::collection::vec(
                prop_oneof![
                    Just("1"), Just("-0.5"), Just("e"), Just(" "), Just("\t"), Just("\n"),
                    Just("\r\n"), Just("\r"), Just("\u{b}"), Just("\u{c}"), Just("\u{a0}"),
                    Just("\u{2003}"), Just("\u{3000}"), Just("\u{2028}"), Just("é"), Just("∞"),
                    Just("😀"),
                ],
                0..60,
            )
        ) {
            let text: String = parts.concat();
            prop_assert_eq!(scanned(&text), by_lines(&text));
        }
    }

    #[test]
    fn a_text_ending_without_a_line_end_keeps_its_last_token() {
        assert_eq!(scanned("1 2\n\n 3"), vec![(1, "1"), (1, "2"), (3, "3")]);
        assert_eq!(scanned(""), vec![]);
        assert_eq!(scanned(" \n \t"), vec![]);
    }
}
