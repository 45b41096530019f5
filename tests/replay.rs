//! The 3-D replay page (`replay.html`) rendered by a real browser: headless Chromium takes
//! screenshots at chosen frames, and the pixels where the crate's own FK and camera put the
//! tips show the hands' colours, the box is drawn between them, an unreachable step is
//! marked; no console error, no request the page made. `bimanual view` writes the same page
//! again from the files of the run.
//!
//! The browser: `$BIMANUAL_CHROMIUM`, else `chromium` / `chromium-browser` / `google-chrome`
//! on the PATH. Without one the browser tests say they skip — unless
//! `BIMANUAL_REQUIRE_BROWSER` is set (`.ci/run` sets it once it has installed Debian's
//! chromium), when a missing browser is a failure.

mod common;

use std::path::{Path, PathBuf};
use std::process::Command;

use bimanual::arms::Side;
use bimanual::replay::{colors, geometry, Camera, BAR_HEIGHT, PANEL_WIDTH};
use bimanual::robot::{BundledRobot, DualArm, RobotModel};
use bimanual::Vector3;

const BIN: &str = env!("CARGO_BIN_EXE_bimanual");
const WINDOW: (u32, u32) = (1280, 800);

fn on_path(name: &str) -> Option<PathBuf> {
    std::env::var_os("PATH").and_then(|paths| {
        std::env::split_paths(&paths)
            .map(|d| d.join(name))
            .find(|p| p.is_file())
    })
}

fn browser() -> Option<PathBuf> {
    let found = std::env::var_os("BIMANUAL_CHROMIUM")
        .map(PathBuf::from)
        .or_else(|| {
            ["chromium", "chromium-browser", "google-chrome"]
                .into_iter()
                .find_map(on_path)
        });
    if found.is_none() {
        assert!(
            std::env::var_os("BIMANUAL_REQUIRE_BROWSER").is_none(),
            "no Chromium on this machine although BIMANUAL_REQUIRE_BROWSER is set"
        );
        eprintln!(
            "SKIP: no Chromium (install Debian's `chromium`, or set BIMANUAL_CHROMIUM): the page is not rendered"
        );
    }
    found
}

/// What one frame of a page gave in the browser.
struct Shot {
    width: usize,
    height: usize,
    rgb: Vec<u8>,
    /// The page's last status line on the console (`bimanual-replay {...}`), or null.
    status: serde_json::Value,
    /// Console messages Chromium logged.
    console: Vec<String>,
    /// URLs of requests the page initiated (not the browser's own background requests).
    requests: Vec<String>,
}

impl Shot {
    fn pixel(&self, x: usize, y: usize) -> [u8; 3] {
        let i = 3 * (y * self.width + x);
        [self.rgb[i], self.rgb[i + 1], self.rgb[i + 2]]
    }

    fn frame(&self) -> Option<usize> {
        self.status["frame"].as_u64().map(|f| f as usize)
    }

    /// The centroid and count of the pixels within `radius` of `(x, y)` that are `color`
    /// (within `tolerance` per channel).
    fn centroid(&self, x: f64, y: f64, color: [u8; 3], tolerance: u8, radius: i64) -> (f64, f64, usize) {
        let (cx, cy) = (x.round() as i64, y.round() as i64);
        let (mut sx, mut sy, mut n) = (0.0, 0.0, 0);
        for py in (cy - radius).max(0)..(cy + radius).min(self.height as i64) {
            for px in (cx - radius).max(0)..(cx + radius).min(self.width as i64) {
                let p = self.pixel(px as usize, py as usize);
                if (0..3).all(|c| p[c].abs_diff(color[c]) <= tolerance) {
                    // Pixel centres at +0.5.
                    sx += px as f64 + 0.5;
                    sy += py as f64 + 0.5;
                    n += 1;
                }
            }
        }
        (sx / n.max(1) as f64, sy / n.max(1) as f64, n)
    }

    /// Pixels of the 5 × 5 block around `(x, y)` within `tolerance` of `color` per channel.
    fn count_near(&self, x: f64, y: f64, color: [u8; 3], tolerance: u8) -> usize {
        let (cx, cy) = (x.round() as i64, y.round() as i64);
        let mut n = 0;
        for dy in -2..=2 {
            for dx in -2..=2 {
                let (px, py) = (cx + dx, cy + dy);
                if px < 0 || py < 0 || px >= self.width as i64 || py >= self.height as i64 {
                    continue;
                }
                let p = self.pixel(px as usize, py as usize);
                if (0..3).all(|c| p[c].abs_diff(color[c]) <= tolerance) {
                    n += 1;
                }
            }
        }
        n
    }
}

/// Chromium's flags for a headless, software-rendered (SwiftShader) WebGL page as root.
fn chromium(browser: &Path) -> Command {
    let mut c = Command::new(browser);
    c.args([
        "--headless",
        "--no-sandbox",
        "--use-angle=swiftshader",
        "--enable-unsafe-swiftshader",
        "--hide-scrollbars",
        "--no-first-run",
        "--disable-background-networking",
        "--disable-component-update",
        &format!("--window-size={},{}", WINDOW.0, WINDOW.1),
        "--virtual-time-budget=4000",
    ]);
    c
}

/// The URLs of the requests the page made, from Chromium's NetLog: requests whose initiator
/// is an origin (a `file://` page's is the opaque `null`); the browser's own background
/// requests have none ("not an origin").
fn page_requests(netlog: &Path) -> Vec<String> {
    let log: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(netlog).unwrap()).unwrap();
    let start = log["constants"]["logEventTypes"]["URL_REQUEST_START_JOB"]
        .as_u64()
        .unwrap();
    log["events"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|e| e["type"].as_u64() == Some(start))
        .filter(|e| {
            e["params"]["initiator"]
                .as_str()
                .is_some_and(|i| i != "not an origin")
        })
        .filter_map(|e| e["params"]["url"].as_str().map(str::to_string))
        .collect()
}

fn render(browser: &Path, page: &Path, hash: &str, work: &Path) -> Shot {
    let url = format!("file://{}#{hash}", page.display());
    let png = work.join("shot.png");
    let netlog = work.join("net.json");
    let _ = std::fs::remove_file(&png);
    let out = chromium(browser)
        .args([
            &format!("--screenshot={}", png.display()),
            &format!("--log-net-log={}", netlog.display()),
            "--enable-logging=stderr",
            "--v=0",
            &url,
        ])
        .output()
        .unwrap();
    assert!(
        png.is_file(),
        "no screenshot: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    // Console messages: the page's status lines apart, and the driver's note about the
    // screenshot's own pixel read-back.
    let stderr = String::from_utf8_lossy(&out.stderr);
    let console_lines: Vec<&str> = stderr.lines().filter(|l| l.contains(":CONSOLE")).collect();
    let status = console_lines
        .iter()
        .rev()
        .find_map(|l| {
            let i = l.find("\"bimanual-replay ")? + 17;
            let end = l[i..].find("\", source:")? + i;
            // Chromium quotes the message: its inner quotes come as they are.
            serde_json::from_str::<serde_json::Value>(&l[i..end]).ok()
        })
        .unwrap_or(serde_json::Value::Null);
    let console = console_lines
        .iter()
        .filter(|l| !l.contains("\"bimanual-replay "))
        .filter(|l| !l.contains("GPU stall due to ReadPixels"))
        .map(|l| l.to_string())
        .collect();
    let decoder = png::Decoder::new(std::fs::File::open(&png).unwrap());
    let mut reader = decoder.read_info().unwrap();
    let mut buf = vec![0; reader.output_buffer_size()];
    let info = reader.next_frame(&mut buf).unwrap();
    let channels = info.color_type.samples();
    let rgb = buf[..info.buffer_size()]
        .chunks_exact(channels)
        .flat_map(|p| [p[0], p[1], p[2]])
        .collect();
    Shot {
        width: info.width as usize,
        height: info.height as usize,
        rgb,
        status,
        console,
        requests: page_requests(&netlog),
    }
}

/// The page's embedded data.
fn page_data(page: &str) -> serde_json::Value {
    let open = "<script type=\"application/json\" id=\"data\">";
    let i = page.find(open).unwrap() + open.len();
    let j = page[i..].find("</script>").unwrap() + i;
    serde_json::from_str(&page[i..j]).unwrap()
}

fn retarget(robot: Option<&Path>, out: &Path) -> std::process::Output {
    let mut c = Command::new(BIN);
    c.arg("retarget").arg("--out").arg(out);
    if let Some(r) = robot {
        c.arg("--robot").arg(r);
    }
    c.output().unwrap()
}

/// Rows of `trajectory.csv` (without the time column).
fn positions(out: &Path) -> Vec<Vec<f64>> {
    std::fs::read_to_string(out.join("trajectory.csv"))
        .unwrap()
        .lines()
        .skip(1)
        .map(|l| l.split(',').skip(1).map(|x| x.parse().unwrap()).collect())
        .collect()
}

/// The tips by the crate's chains for one row of joint values.
fn tips(robot: &DualArm, q: &[f64]) -> [Vector3; 2] {
    let nl = robot.left.chain.dof();
    let mut out = [Vector3::zeros(); 2];
    for (i, side) in Side::BOTH.into_iter().enumerate() {
        let arm = robot.arm(side);
        let mut st = arm.chain.state();
        let q = if i == 0 { &q[..nl] } else { &q[nl..] };
        arm.chain.forward(q, &mut st).unwrap();
        out[i] = st.tip_position();
    }
    out
}

/// What every rendered frame must satisfy: the page ran to the end without an error, made no
/// request, and drew into a view of the window minus the panel and the bar.
fn assert_clean(shot: &Shot, frame: usize) {
    assert_eq!(shot.status["status"], "ready", "{}", shot.status);
    assert_eq!(shot.status["errors"], serde_json::json!([]), "{}", shot.status);
    assert!(shot.console.is_empty(), "console: {:#?}", shot.console);
    assert!(
        shot.requests.is_empty(),
        "the page made requests: {:?}",
        shot.requests
    );
    assert_eq!(shot.status["resources"], 0);
    assert_eq!(shot.frame(), Some(frame));
    let view = format!("{}x{}", WINDOW.0 - PANEL_WIDTH, WINDOW.1 - BAR_HEIGHT);
    assert_eq!(shot.status["canvas"], view.as_str());
    assert_eq!((shot.width, shot.height), (WINDOW.0 as usize, WINDOW.1 as usize));
}

/// At `frame`: each tip's pixel (the crate's FK of the written row, projected by the crate's
/// camera) shows its hand's colour, and points on the segment between the tips show the
/// box's (lit: its channels keep the colour's ratios).
fn assert_tips_and_box(
    shot: &Shot,
    data: &serde_json::Value,
    robot: &DualArm,
    rows: &[Vec<f64>],
    frame: usize,
) {
    let camera: Camera = serde_json::from_value(data["camera"].clone()).unwrap();
    let sample = data["samples"][frame].as_u64().unwrap() as usize;
    let [l, r] = tips(robot, &rows[sample]);
    let (w, h) = (
        f64::from(WINDOW.0 - PANEL_WIDTH),
        f64::from(WINDOW.1 - BAR_HEIGHT),
    );
    for (p, color, name) in [(l, colors::LEFT_HAND, "left"), (r, colors::RIGHT_HAND, "right")] {
        let (x, y, _) = camera.project(&p, w, h).expect("tip in front of the camera");
        assert!(
            x > 10.0 && y > 10.0 && x < w - 10.0 && y < h - 10.0,
            "{name} tip off the view: {x}, {y}"
        );
        // The unlit marker (a sphere of 1.6 cm round the tip, drawn over everything) is a
        // disk of the hand's colour (2 per channel: it goes to 8 bits once) whose centre is
        // the tip's projection: within 1 px (the perspective shifts a sphere's outline
        // centre by < 0.1 px here; the disk's edge pixels are whole pixels).
        let (mx, my, n) = shot.centroid(x, y, color, 2, 30);
        assert!(
            n >= 50,
            "frame {frame}: {n} pixels of the {name} hand's colour near ({x:.1}, {y:.1})"
        );
        let off = ((mx - x).powi(2) + (my - y).powi(2)).sqrt();
        assert!(
            off < 1.0,
            "frame {frame}: the {name} tip is drawn at ({mx:.1}, {my:.1}), projected at ({x:.1}, {y:.1})"
        );
    }
    if !data["box_size"].is_null() {
        for f in [0.35, 0.5, 0.65] {
            let p = l + (r - l) * f;
            let (x, y, _) = camera.project(&p, w, h).unwrap();
            let px = shot.pixel(x.round() as usize, y.round() as usize);
            // Lit at 0.35…1 of the colour: each channel ≥ 31 of 255, so 8-bit rounding moves
            // a ratio by ≤ 1/31 ≈ 3 %; 6 % allowed.
            let ratio = |a: u8, b: u8| f64::from(a) / f64::from(b.max(1));
            let [br, bg, bb] = colors::BOX;
            let ok = (ratio(px[0], px[1]) / ratio(br, bg) - 1.0).abs() < 0.06
                && (ratio(px[1], px[2]) / ratio(bg, bb) - 1.0).abs() < 0.06
                && px[0] >= 60;
            assert!(
                ok,
                "frame {frame}: pixel {px:?} at {f} of the way between the tips is not the box"
            );
        }
    }
}

#[test]
fn the_bundled_job_s_page_shows_the_tips_and_the_box_where_the_crate_puts_them() {
    let Some(browser) = browser() else { return };
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    let run = retarget(None, &out);
    assert_eq!(
        run.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    let page_path = out.join("replay.html");
    let page = std::fs::read_to_string(&page_path).unwrap();
    assert!(page.len() < 5_000_000, "{} bytes", page.len());
    assert!(
        !page.contains("http:") && !page.contains("https:"),
        "the page names a network address"
    );
    let data = page_data(&page);
    let robot = BundledRobot::DualAnthro.load().unwrap();
    let rows = positions(&out);
    let frames = data["samples"].as_array().unwrap().len();
    assert!(frames > 100, "{frames}");
    for frame in [frames / 5, frames / 2, 4 * frames / 5] {
        let shot = render(&browser, &page_path, &format!("frame={frame}"), dir.path());
        assert_clean(&shot, frame);
        assert_tips_and_box(&shot, &data, &robot, &rows, frame);
    }
}

#[test]
fn pages_of_the_yumi_and_the_dual_panda_play_in_the_browser() {
    let Some(browser) = browser() else { return };
    let dir = tempfile::tempdir().unwrap();
    let Some(robots) = common::base_tips_robots(dir.path()) else {
        return;
    };
    for (name, toml_path) in robots {
        let name = name.as_str();
        let out = dir.path().join(name);
        let run = retarget(Some(&toml_path), &out);
        assert_eq!(
            run.status.code(),
            Some(0),
            "{name}: {}",
            String::from_utf8_lossy(&run.stderr)
        );
        let page_path = out.join("replay.html");
        let page = std::fs::read_to_string(&page_path).unwrap();
        assert!(page.len() < 5_000_000, "{name}: {} bytes", page.len());
        let data = page_data(&page);
        let robot = DualArm::from_config_file(&toml_path).unwrap();
        let rows = positions(&out);
        let frames = data["samples"].as_array().unwrap().len();
        // The meshes of both URDFs are not shipped: sticks and the URDF's primitives.
        assert!(data["bodies"].as_array().unwrap().len() > 10, "{name}");
        let frame = frames / 2;
        let shot = render(&browser, &page_path, &format!("frame={frame}"), dir.path());
        assert_clean(&shot, frame);
        assert_tips_and_box(&shot, &data, &robot, &rows, frame);
        // It plays: started at the first frame, 4 s of the browser's virtual clock move it
        // on by about 4 s of the trajectory (its timer ticks every 20 ms; a loaded machine
        // may drop some).
        let played = render(&browser, &page_path, "frame=0&play", dir.path());
        let at = played.frame().unwrap();
        let t = data["times"][at].as_f64().unwrap();
        assert!(t > 1.0, "{name}: at {t} s (frame {at}) after 4 s of play");
        assert!(played.console.is_empty() && played.requests.is_empty());
    }
}

/// The `f32` array of the page's data field `key` (base64 of little-endian floats).
fn page_floats(data: &serde_json::Value, key: &str) -> Vec<f64> {
    use base64::Engine;
    let bytes = base64::engine::general_purpose::STANDARD
        .decode(data[key].as_str().unwrap())
        .unwrap();
    bytes
        .chunks_exact(4)
        .map(|b| f64::from(f32::from_le_bytes([b[0], b[1], b[2], b[3]])))
        .collect()
}

#[test]
fn a_wrist_the_box_moves_is_joined_to_its_target_on_the_page() {
    // Baxter (its TOML as shipped: base and tips) has shoulders much wider than the 0.33 m box: the placed human's wrists (the
    // targets before the box's width is imposed) are 23.5 cm from the tips' targets at every
    // step, by `tracking.csv`. The page draws a thin line of the human's colour from each
    // wrist to its target: at the middle frame, pixels of that colour (lit: its channels keep
    // the colour's ratios) on the projected segment's middle third, for both arms.
    let Some(browser) = browser() else { return };
    let Some(toml) = common::shared_data("urdf/example_robot_data/baxter/baxter.toml") else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    let run = retarget(Some(&toml), &out);
    assert_eq!(
        run.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    // The wrists' distance from their targets, from the tracking file.
    let (header, rows) = common::csv_rows(&out.join("tracking.csv"));
    let col = |name: String| header.iter().position(|h| *h == name).unwrap();
    let mut moved = Vec::new();
    for row in &rows {
        for side in ["left", "right"] {
            let at = |prefix: String| {
                Vector3::from_fn(|i, _| row[col(format!("{prefix}_{}", ["x", "y", "z"][i]))])
            };
            let d = (at(format!("target_{side}")) - at(format!("human_{side}_wrist"))).norm();
            if d.is_finite() {
                moved.push(d);
            }
        }
    }
    assert!(
        moved.len() > 100 && moved.iter().all(|&d| d > 0.1),
        "the box moves Baxter's wrists by {:?}",
        moved.iter().copied().fold(f64::INFINITY, f64::min)
    );
    let page_path = out.join("replay.html");
    let data = page_data(&std::fs::read_to_string(&page_path).unwrap());
    let (human, targets) = (page_floats(&data, "human"), page_floats(&data, "targets"));
    let frame = data["samples"].as_array().unwrap().len() / 2;
    let shot = render(&browser, &page_path, &format!("frame={frame}"), dir.path());
    assert_clean(&shot, frame);
    let camera: Camera = serde_json::from_value(data["camera"].clone()).unwrap();
    let (w, h) = (
        f64::from(WINDOW.0 - PANEL_WIDTH),
        f64::from(WINDOW.1 - BAR_HEIGHT),
    );
    let human_like = |p: [u8; 3]| {
        let ratio = |a: u8, b: u8| f64::from(a) / f64::from(b.max(1));
        let [hr, hg, hb] = colors::HUMAN;
        p[1] >= 60
            && (ratio(p[0], p[1]) / ratio(hr, hg) - 1.0).abs() < 0.15
            && (ratio(p[2], p[1]) / ratio(hb, hg) - 1.0).abs() < 0.15
    };
    for arm in 0..2 {
        let point = |a: &[f64], i: usize| Vector3::new(a[i], a[i + 1], a[i + 2]);
        let wrist = point(&human, frame * 18 + arm * 9 + 6);
        let target = point(&targets, frame * 6 + arm * 3);
        assert!(
            (wrist - target).norm() > 0.1,
            "arm {arm}: {}",
            (wrist - target).norm()
        );
        // A pixel of the line within 2 px of the projection, at each of five points of the
        // segment's middle third (the line is 6 mm thick, 1–2 px here).
        let found = (0..5)
            .filter(|i| {
                let p = wrist + (target - wrist) * (1.0 / 3.0 + f64::from(*i) / 12.0);
                let (x, y, _) = camera.project(&p, w, h).unwrap();
                (-2..=2).any(|dy: i64| {
                    (-2..=2).any(|dx: i64| {
                        let (px, py) = (x.round() as i64 + dx, y.round() as i64 + dy);
                        px >= 0 && py >= 0 && human_like(shot.pixel(px as usize, py as usize))
                    })
                })
            })
            .count();
        assert!(found >= 4, "arm {arm}: the line seen at {found} of 5 points");
    }
}

/// The bundled anthropomorphic robot with the motion placed 20 cm forward and 10 cm up of its
/// shoulders: part of the box lift is out of reach (92 of 403 steps), the rest within (the
/// test needs both).
fn badly_placed(dir: &Path) -> PathBuf {
    let toml = common::bundled_toml("dual_anthro", "\n[retarget]\noffset = [0.2, 0.0, 0.1]\n");
    let path = dir.join("badly_placed.toml");
    std::fs::write(&path, toml).unwrap();
    path
}

#[test]
fn an_unreachable_step_is_marked_on_the_timeline_and_in_the_view() {
    let dir = tempfile::tempdir().unwrap();
    let toml = badly_placed(dir.path());
    let out = dir.path().join("out");
    let run = retarget(Some(&toml), &out);
    assert_eq!(
        run.status.code(),
        Some(3),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    let page_path = out.join("replay.html");
    let data = page_data(&std::fs::read_to_string(&page_path).unwrap());
    let mark = data["marks"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|m| m["kind"] == "unreachable")
        .max_by_key(|m| m["steps"].as_u64())
        .expect("an unreachable mark")
        .clone();
    let frame = mark["frame"].as_u64().unwrap() as usize;
    // The step there is really out of reach: its target (tracking.csv) is > 1 cm from the
    // tips of the written row nearest its time (the crate's FK of trajectory.csv).
    let robot = DualArm::from_config_file(&toml).unwrap();
    let rows = positions(&out);
    let sample = data["samples"][frame].as_u64().unwrap() as usize;
    let t = data["times"][frame].as_f64().unwrap();
    let steps = std::fs::read_to_string(out.join("tracking.csv")).unwrap();
    let step: Vec<f64> = steps
        .lines()
        .skip(1)
        .map(|l| {
            l.split(',')
                .map(|x| x.parse().unwrap_or(f64::NAN))
                .collect::<Vec<f64>>()
        })
        .min_by(|a, b| (a[2] - t).abs().total_cmp(&(b[2] - t).abs()))
        .unwrap();
    let target = [
        Vector3::new(step[10], step[11], step[12]),
        Vector3::new(step[13], step[14], step[15]),
    ];
    let tip = tips(&robot, &rows[sample]);
    let miss = (0..2).map(|i| (tip[i] - target[i]).norm()).fold(0.0, f64::max);
    assert!(
        miss > 0.01,
        "the marked step's tips are {miss} m from their targets"
    );
    let Some(browser) = browser() else { return };
    let shot = render(&browser, &page_path, &format!("frame={frame}"), dir.path());
    assert_clean(&shot, frame);
    // The view's red frame, and the red target markers around the projected targets (the
    // tip marker covers their middle).
    let red = colors::UNREACHABLE;
    assert!(
        shot.count_near(3.0, 300.0, red, 30) >= 3,
        "no red frame: {:?}",
        shot.pixel(1, 300)
    );
    let camera: Camera = serde_json::from_value(data["camera"].clone()).unwrap();
    let (w, h) = (
        f64::from(WINDOW.0 - PANEL_WIDTH),
        f64::from(WINDOW.1 - BAR_HEIGHT),
    );
    let worst = (0..2)
        .max_by(|&a, &b| {
            (tip[a] - target[a])
                .norm()
                .total_cmp(&(tip[b] - target[b]).norm())
        })
        .unwrap();
    let (x, y, _) = camera.project(&target[worst], w, h).unwrap();
    let mut reds = 0;
    for dy in -14..=14 {
        for dx in -14..=14 {
            let p = shot.pixel((x as i64 + dx) as usize, (y as i64 + dy) as usize);
            reds += usize::from((0..3).all(|c| p[c].abs_diff(red[c]) <= 2));
        }
    }
    assert!(
        reds >= 15,
        "{reds} red pixels around the unreachable target at ({x:.0}, {y:.0})"
    );
    // Without the mark the same frame pixel is not red: checked on the first frame of this
    // page whose nearest tracked step (tracking.csv) is within reach.
    let rows_csv: Vec<Vec<f64>> = steps
        .lines()
        .skip(1)
        .map(|l| l.split(',').map(|x| x.parse().unwrap_or(f64::NAN)).collect())
        .collect();
    let times = data["times"].as_array().unwrap();
    let reachable = (0..times.len())
        .find(|&f| {
            let t = times[f].as_f64().unwrap();
            let near = rows_csv
                .iter()
                .min_by(|a, b| (a[2] - t).abs().total_cmp(&(b[2] - t).abs()))
                .unwrap();
            near[3] == 0.0 && (near[2] - t).abs() < 0.02
        })
        .expect("a frame within reach");
    let calm = render(&browser, &page_path, &format!("frame={reachable}"), dir.path());
    assert_eq!(calm.count_near(3.0, 300.0, red, 30), 0, "frame {reachable}");
}

#[test]
fn view_writes_the_same_page_again_and_refuses_a_broken_run() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    let run = retarget(None, &out);
    assert_eq!(run.status.code(), Some(0));
    let written = std::fs::read(out.join("replay.html")).unwrap();
    std::fs::remove_file(out.join("replay.html")).unwrap();
    let view = Command::new(BIN).arg("view").arg(&out).output().unwrap();
    assert_eq!(
        view.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&view.stderr)
    );
    assert_eq!(std::fs::read(out.join("replay.html")).unwrap(), written);
    // Both carry every headline row (a row dropped on both sides would still compare equal).
    let page = String::from_utf8_lossy(&written);
    for label in [
        "\"robot\"",
        "\"verdict\"",
        "\"tracked steps\"",
        "\"unreachable steps\"",
        "\"tip error rms (mm)\"",
        "\"tip distance (m)\"",
        "\"duration (s)\"",
        "\"peak v / a / j\"",
        "\"min arm distance (m)\"",
    ] {
        assert!(page.contains(label), "the panel has no {label} row");
    }
    // A broken tracking.csv: exit 2 naming the file and line, the page left as it was.
    let csv = std::fs::read_to_string(out.join("tracking.csv")).unwrap();
    let broken: String = csv
        .lines()
        .enumerate()
        .map(|(i, l)| if i == 5 { l.replacen(",0,", ",NaN,", 1) } else { l.to_string() } + "\n")
        .collect();
    std::fs::write(out.join("tracking.csv"), broken).unwrap();
    let view = Command::new(BIN).arg("view").arg(&out).output().unwrap();
    let err = String::from_utf8_lossy(&view.stderr);
    assert_eq!(view.status.code(), Some(2), "{err}");
    assert!(err.contains("tracking.csv") && err.contains("line 6"), "{err}");
    assert!(!err.contains("panicked"), "{err}");
    assert_eq!(std::fs::read(out.join("replay.html")).unwrap(), written);
    // Not a run's folder at all.
    let view = Command::new(BIN).arg("view").arg(dir.path()).output().unwrap();
    assert_eq!(view.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&view.stderr).contains("report.json"));
}

#[test]
fn the_harness_sees_a_request_and_a_console_error() {
    // The checks above would pass on a browser that reported nothing: a page that makes a
    // request and logs an error must be caught by the same harness.
    let Some(browser) = browser() else { return };
    let dir = tempfile::tempdir().unwrap();
    let page = dir.path().join("bad.html");
    std::fs::write(
        &page,
        "<html><body><img src=\"http://127.0.0.1:9/x.png\"><script>console.error('boom')</script></body></html>",
    )
    .unwrap();
    let shot = render(&browser, &page, "", dir.path());
    assert_eq!(shot.requests, vec!["http://127.0.0.1:9/x.png".to_string()]);
    assert!(
        shot.console.iter().any(|l| l.contains("boom")),
        "{:?}",
        shot.console
    );
}

#[test]
fn a_mesh_on_disk_is_drawn_reduced_to_the_cap() {
    // A URDF whose one link's visual is an STL sphere of 9,024 triangles, scaled by 0.1 and
    // moved by its origin: drawn from the mesh, at most the cap of triangles, every vertex
    // within the scaled sphere around the origin (clustered vertices are means of vertices
    // on the sphere, so inside it).
    let dir = tempfile::tempdir().unwrap();
    let mut triangles = Vec::new();
    let (rings, segs) = (48, 96);
    let at = |r: usize, i: usize| {
        let (p, a) = (
            std::f32::consts::PI * r as f32 / rings as f32,
            2.0 * std::f32::consts::PI * i as f32 / segs as f32,
        );
        stl_io::Vector::new([p.sin() * a.cos(), p.sin() * a.sin(), p.cos()])
    };
    for r in 0..rings {
        for i in 0..segs {
            for v in [
                [at(r, i), at(r + 1, i), at(r + 1, i + 1)],
                [at(r, i), at(r + 1, i + 1), at(r, i + 1)],
            ] {
                triangles.push(stl_io::Triangle {
                    normal: stl_io::Vector::new([0.0, 0.0, 1.0]),
                    vertices: v,
                });
            }
        }
    }
    let mut f = std::fs::File::create(dir.path().join("ball.stl")).unwrap();
    stl_io::write_stl(&mut f, triangles.iter()).unwrap();
    // And an OBJ cube (quads, triangulated on reading) on the base, 0.2 m a side.
    let mut obj = String::new();
    for v in 0..8 {
        let c = |bit: i32| if v & bit != 0 { 0.1 } else { -0.1 };
        obj.push_str(&format!("v {} {} {}\n", c(1), c(2), c(4)));
    }
    for f in ["1 3 4 2", "5 6 8 7", "1 2 6 5", "3 7 8 4", "1 5 7 3", "2 4 8 6"] {
        obj.push_str(&format!("f {f}\n"));
    }
    std::fs::write(dir.path().join("cube.obj"), obj).unwrap();
    let urdf = r#"<robot name="m">
      <link name="base"><visual><geometry><mesh filename="cube.obj"/></geometry></visual></link>
      <link name="ball"><visual><origin xyz="0.5 0 0"/><geometry><mesh filename="ball.stl" scale="0.1 0.1 0.1"/></geometry>
        <material name="red"><color rgba="0.8 0.1 0.1 1"/></material></visual></link>
      <link name="bare"/>
      <joint name="j" type="revolute"><parent link="base"/><child link="ball"/><axis xyz="0 0 1"/>
        <limit lower="-1" upper="1" effort="1" velocity="1"/></joint>
      <joint name="k" type="revolute"><origin xyz="0 0 0.3"/><parent link="ball"/><child link="bare"/><axis xyz="0 0 1"/>
        <limit lower="-1" upper="1" effort="1" velocity="1"/></joint>
    </robot>"#;
    let path = dir.path().join("m.urdf");
    std::fs::write(&path, urdf).unwrap();
    let model = RobotModel::from_file(&path).unwrap();
    let (bodies, notes) = geometry::bodies(&model, geometry::MESH_TRIANGLE_CAP);
    assert!(notes.is_empty(), "{notes:?}");
    let ball = bodies
        .iter()
        .find(|b| model.links[b.link].name == "ball")
        .unwrap();
    assert_eq!(ball.source, geometry::Source::Visual);
    assert_eq!(ball.color, [0.8, 0.1, 0.1]);
    assert!(
        ball.triangles() <= geometry::MESH_TRIANGLE_CAP && ball.triangles() > 500,
        "{}",
        ball.triangles()
    );
    for v in ball.positions.chunks_exact(3) {
        let d = Vector3::new(f64::from(v[0]) - 0.5, f64::from(v[1]), f64::from(v[2])).norm();
        assert!(d <= 0.1 + 1e-6 && d > 0.085, "{d}");
    }
    // `ball` also has a child 0.3 m up, but its own geometry wins; `bare` (no geometry, no
    // child, turned by `k`) is a ball of the stick figure at its origin.
    let bare = bodies
        .iter()
        .find(|b| model.links[b.link].name == "bare")
        .unwrap();
    assert_eq!(bare.source, geometry::Source::Stick);
    for v in bare.positions.chunks_exact(3) {
        let r = Vector3::new(f64::from(v[0]), f64::from(v[1]), f64::from(v[2])).norm();
        assert!((r - 1.4 * geometry::STICK_RADIUS).abs() < 1e-6, "{r}");
    }
    // The base: the OBJ's 6 quads as 12 triangles, its 8 corners at ±0.1.
    let base = bodies
        .iter()
        .find(|b| model.links[b.link].name == "base")
        .unwrap();
    assert_eq!((base.source, base.triangles()), (geometry::Source::Visual, 12));
    assert!(base.positions.iter().all(|v| (v.abs() - 0.1).abs() < 1e-7));
}

#[test]
fn the_page_s_link_poses_are_the_tree_walk_s_and_the_chains() {
    // `RobotModel::link_poses` (one walk down the tree, what the page plays) against the
    // per-link path walk `pose_between` and the compiled arm chains' tips, at 20 random
    // postures of both bundled robots; 1e-12 m / rad (products of a dozen isometries).
    use rand::{Rng, SeedableRng};
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
    for bundled in [BundledRobot::DualAnthro, BundledRobot::DualPanda] {
        let robot = bundled.load().unwrap();
        let model = &robot.model;
        for _ in 0..20 {
            let q: Vec<f64> = (0..model.joints.len())
                .map(|_| rng.random_range(-1.5..1.5))
                .collect();
            let poses = model.link_poses(|j| q[j]);
            for l in 0..model.links.len() {
                let walk = model.pose_between(model.root, l, |j| q[j]).unwrap();
                assert!((poses[l].translation.vector - walk.translation.vector).norm() < 1e-12);
                assert!(poses[l].rotation.angle_to(&walk.rotation) < 1e-12);
            }
            for side in Side::BOTH {
                let arm = robot.arm(side);
                let qa: Vec<f64> = arm.chain.joints().iter().map(|j| q[j.model_index]).collect();
                let mut st = arm.chain.state();
                arm.chain.forward(&qa, &mut st).unwrap();
                let tip = model.link(arm.chain.tip_link()).unwrap();
                assert!((st.tip_position() - poses[tip].translation.vector).norm() < 1e-12);
            }
        }
    }
}

#[test]
fn a_batch_with_plots_writes_a_page_per_job_that_view_writes_again() {
    let dir = tempfile::tempdir().unwrap();
    let demo = common::root().join("examples/data/synthetic_box_lift_01.skeleton");
    let out = dir.path().join("batch");
    let run = Command::new(BIN)
        .args(["batch", "--robot", "bundled:dual_panda", "--plots", "--out"])
        .arg(&out)
        .arg("--demos")
        .arg(&demo)
        .output()
        .unwrap();
    assert_eq!(
        run.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    let job = std::fs::read_dir(&out)
        .unwrap()
        .map(|e| e.unwrap().path())
        .find(|p| p.is_dir())
        .unwrap();
    let page = std::fs::read(job.join("replay.html")).unwrap();
    let data = page_data(&String::from_utf8(page.clone()).unwrap());
    assert_eq!(data["robot"], "dual_panda");
    let again = dir.path().join("again.html");
    let view = Command::new(BIN)
        .arg("view")
        .arg(&job)
        .arg("--out")
        .arg(&again)
        .output()
        .unwrap();
    assert_eq!(
        view.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&view.stderr)
    );
    assert_eq!(std::fs::read(&again).unwrap(), page);
}
