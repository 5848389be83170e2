//! What the offline tool leaves on disk and prints when it fails, and the argument checks: a
//! failed run leaves no partial or temporary file and the previous files untouched; out-of-range
//! flags exit 2 naming the flag and its range.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn sins_align() -> Command {
    Command::new(env!("CARGO_BIN_EXE_sins-align"))
}

/// A fresh directory, removed on drop.
struct Scratch(PathBuf);

impl Scratch {
    fn new(tag: &str) -> Scratch {
        let d =
            std::env::temp_dir().join(format!("sins-align-outputs-{}-{tag}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        Scratch(d)
    }
}

impl Drop for Scratch {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

/// Names in a directory, sorted.
fn names(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    v.sort();
    v
}

fn run(cmd: &mut Command) -> (Option<i32>, String, String) {
    let Output {
        status,
        stdout,
        stderr,
    } = cmd.output().unwrap();
    (
        status.code(),
        String::from_utf8(stdout).unwrap(),
        String::from_utf8(stderr).unwrap(),
    )
}

fn simulate(out: &Path, duration: &str) -> Command {
    let mut c = sins_align();
    c.args([
        "simulate",
        "--scenario",
        "sway",
        "--duration",
        duration,
        "--out",
    ])
    .arg(out);
    c
}

#[test]
fn a_failed_simulate_leaves_the_previous_files_untouched() {
    let s = Scratch::new("sim-fail");
    let dir = s.0.join("run");
    std::fs::create_dir(&dir).unwrap();
    std::fs::write(dir.join("imu.csv"), "old imu").unwrap();
    std::fs::write(dir.join("scenario.toml"), "old scenario").unwrap();
    // truth.csv cannot be replaced by a file: the run fails after imu.csv is complete.
    std::fs::create_dir(dir.join("truth.csv")).unwrap();
    let (code, stdout, stderr) = run(&mut simulate(&dir, "10"));
    assert_eq!(code, Some(1), "{stdout}{stderr}");
    assert!(stderr.contains("truth.csv"), "{stderr}");
    assert_eq!(names(&dir), ["imu.csv", "scenario.toml", "truth.csv"]);
    assert_eq!(
        std::fs::read_to_string(dir.join("imu.csv")).unwrap(),
        "old imu"
    );
    assert_eq!(
        std::fs::read_to_string(dir.join("scenario.toml")).unwrap(),
        "old scenario"
    );
    assert!(names(&dir.join("truth.csv")).is_empty());

    // Once the obstacle is gone, all three files are replaced together.
    std::fs::remove_dir(dir.join("truth.csv")).unwrap();
    let (code, _, stderr) = run(&mut simulate(&dir, "10"));
    assert_eq!(code, Some(0), "{stderr}");
    assert_eq!(names(&dir), ["imu.csv", "scenario.toml", "truth.csv"]);
    assert!(std::fs::read_to_string(dir.join("imu.csv"))
        .unwrap()
        .starts_with("# sins-align simulate"));
    assert!(std::fs::read_to_string(dir.join("truth.csv"))
        .unwrap()
        .starts_with("t,pitch_deg"));
}

#[test]
fn simulate_under_a_file_fails_and_creates_nothing() {
    let s = Scratch::new("sim-parent");
    let file = s.0.join("file");
    std::fs::write(&file, "a file").unwrap();
    let (code, _, stderr) = run(&mut simulate(&file.join("sub/run"), "10"));
    assert_eq!(code, Some(1), "{stderr}");
    assert!(stderr.contains("file/sub/run"), "{stderr}");
    assert_eq!(names(&s.0), ["file"]);
    assert_eq!(std::fs::read_to_string(&file).unwrap(), "a file");
}

#[test]
fn out_of_range_flags_exit_2_naming_the_flag_and_the_range() {
    let s = Scratch::new("flags");
    let out = s.0.join("run");
    for (args, flag, range) in [
        (
            vec!["simulate", "--scenario", "sway", "--duration", "0"],
            "--duration",
            "[6, 86400] s",
        ),
        (
            vec!["simulate", "--scenario", "sway", "--duration", "5.9"],
            "--duration",
            "[6, 86400] s",
        ),
        (
            vec!["simulate", "--scenario", "sway", "--rate", "-200"],
            "--rate",
            "[50, 2000] Hz",
        ),
        (
            vec!["compare", "--scenario", "sway", "--runs", "0"],
            "--runs",
            "1..=100000",
        ),
        (
            vec!["compare", "--scenario", "sway", "--duration", "nan"],
            "--duration",
            "[6, 86400] s",
        ),
        (
            vec!["compare", "--scenario", "sway", "--threads", "0"],
            "--threads",
            "1..=1024",
        ),
        (
            vec!["errors", "--truth", "t.csv", "--at", "nan", "a.csv"],
            "--at",
            "[0, 86400] s",
        ),
        (
            vec!["errors", "--truth", "t.csv", "--at", "-1", "a.csv"],
            "--at",
            "[0, 86400] s",
        ),
    ] {
        let mut cmd = sins_align();
        cmd.args(&args);
        if args[0] == "simulate" {
            cmd.arg("--out").arg(&out);
        }
        let (code, _, stderr) = run(&mut cmd);
        assert_eq!(code, Some(2), "{args:?}: {stderr}");
        let first = stderr.lines().next().unwrap_or_default();
        assert!(
            first.contains(&format!("'{flag} <")) && first.contains(range),
            "{args:?}: {stderr}"
        );
        assert!(!out.exists(), "{args:?} created {}", out.display());
    }
    // The ranges are in --help.
    let (_, help, _) = run(sins_align().args(["simulate", "--help"]));
    assert!(help.contains("(allowed: [6, 86400] s)"), "{help}");
    let (_, help, _) = run(sins_align().args(["errors", "--help"]));
    assert!(help.contains("(allowed: [0, 86400] s)"), "{help}");
}

#[test]
fn a_short_compare_reports_at_its_end() {
    let (code, stdout, stderr) = run(sins_align().args([
        "compare",
        "--scenario",
        "static",
        "--runs",
        "2",
        "--duration",
        "30",
    ]));
    assert_eq!(code, Some(0), "{stderr}");
    assert!(stdout.contains("| 30 | *limit* |"), "{stdout}");
    for m in sins_align::METHODS {
        let row = stdout
            .lines()
            .find(|l| l.starts_with(&format!("| 30 | {m} |")))
            .unwrap_or_else(|| panic!("no 30 s row for {m}:\n{stdout}"));
        assert!(!row.contains("no estimate"), "{row}");
    }
    // Only the 30 s rows: no fixed time lies within the run.
    let rows = stdout.lines().filter(|l| l.starts_with("| ")).count();
    assert_eq!(rows, 2 + sins_align::METHODS.len(), "{stdout}");
}

#[test]
fn a_failed_compare_keeps_the_previous_plot() {
    let s = Scratch::new("plot");
    let svg = s.0.join("p.svg");
    std::fs::write(&svg, "old plot").unwrap();
    let (code, _, stderr) = run(sins_align()
        .args([
            "compare",
            "--scenario",
            "static",
            "--runs",
            "1",
            "--duration",
            "10",
            "--methods",
            "pkf,magic",
            "--plot",
        ])
        .arg(&svg));
    assert_eq!(code, Some(1), "{stderr}");
    assert!(stderr.contains("unknown method 'magic'"), "{stderr}");
    assert_eq!(std::fs::read_to_string(&svg).unwrap(), "old plot");
    assert_eq!(names(&s.0), ["p.svg"]);

    let (code, _, stderr) = run(sins_align()
        .args([
            "compare",
            "--scenario",
            "static",
            "--runs",
            "1",
            "--duration",
            "10",
            "--methods",
            "pkf",
            "--plot",
        ])
        .arg(&svg));
    assert_eq!(code, Some(0), "{stderr}");
    assert!(std::fs::read_to_string(&svg).unwrap().contains("<svg"));
    assert_eq!(names(&s.0), ["p.svg"]);
}

#[test]
fn errors_at_a_time_beyond_the_data_names_the_last_row() {
    let s = Scratch::new("errors");
    let truth = s.0.join("truth.csv");
    let mut text = String::from("t,pitch_deg,roll_deg,yaw_deg\n");
    for k in 0..=20 {
        text.push_str(&format!("{},1,-2,30\n", k as f64 * 0.5));
    }
    std::fs::write(&truth, text).unwrap();
    let att = s.0.join("att.csv");
    let mut text = String::from("t,pitch_deg,roll_deg,yaw_deg,heading_deg,qw,qx,qy,qz,status\n");
    for k in 5..=8 {
        text.push_str(&format!("{k},1,-2,30,330,1,0,0,0,coarse\n"));
    }
    std::fs::write(&att, text).unwrap();
    let errors = |at: &str| {
        run(sins_align()
            .args(["errors", "--at", at, "--truth"])
            .arg(&truth)
            .arg(&att))
    };
    for at in ["9", "4"] {
        let (code, stdout, stderr) = errors(at);
        assert_eq!(code, Some(1), "--at {at}: {stdout}{stderr}");
        assert!(stderr.contains("its rows span 5 to 8 s"), "{stderr}");
        assert!(stdout.is_empty(), "a partial table: {stdout}");
    }
    let (code, stdout, stderr) = errors("7.2");
    assert_eq!(code, Some(0), "{stderr}");
    assert!(stdout.contains("att.csv | 7 | "), "{stdout}");
}

#[test]
fn files_with_a_byte_order_mark_and_crlf_line_ends_give_the_same_results() {
    let s = Scratch::new("bom");
    let dir = s.0.join("run");
    let (code, _, stderr) = run(&mut simulate(&dir, "8"));
    assert_eq!(code, Some(0), "{stderr}");
    let dressed = |name: &str| {
        let text = std::fs::read_to_string(dir.join(name)).unwrap();
        let path = dir.join(format!("dressed-{name}"));
        std::fs::write(&path, format!("\u{feff}{}", text.replace('\n', "\r\n"))).unwrap();
        path
    };
    let (imu, truth) = (dressed("imu.csv"), dressed("truth.csv"));
    let align = |input: &Path, output: &Path| {
        let (code, stdout, stderr) = run(sins_align()
            .args(["align", "--latitude", "34", "--input"])
            .arg(input)
            .arg("--output")
            .arg(output));
        assert_eq!(code, Some(0), "{stderr}");
        stdout
    };
    let (plain_att, dressed_att) = (dir.join("att.csv"), dir.join("att-dressed.csv"));
    assert_eq!(
        align(&dir.join("imu.csv"), &plain_att),
        align(&imu, &dressed_att)
    );
    assert_eq!(
        std::fs::read(&plain_att).unwrap(),
        std::fs::read(&dressed_att).unwrap()
    );
    let errors = |truth: &Path, att: &Path| {
        let (code, stdout, stderr) =
            run(sins_align().args(["errors", "--truth"]).arg(truth).arg(att));
        assert_eq!(code, Some(0), "{stderr}");
        stdout
            .lines()
            .last()
            .unwrap()
            .split_once(" | ")
            .unwrap()
            .1
            .to_owned()
    };
    let dressed_att_crlf = dressed("att.csv");
    assert_eq!(
        errors(&dir.join("truth.csv"), &plain_att),
        errors(&truth, &dressed_att_crlf)
    );
}
