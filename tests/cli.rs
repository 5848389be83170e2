//! The offline tool from the user's side: run the binary, check what it writes and prints.

use std::path::PathBuf;
use std::process::Command;

fn sins_align() -> Command {
    Command::new(env!("CARGO_BIN_EXE_sins-align"))
}

fn temp_dir(tag: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("sins-align-cli-{}-{tag}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

#[test]
fn methods_prints_one_name_a_line() {
    let out = sins_align().arg("methods").output().unwrap();
    assert!(out.status.success());
    let text = String::from_utf8(out.stdout).unwrap();
    assert_eq!(text.lines().collect::<Vec<_>>(), sins_align::METHODS);
}

#[test]
fn simulate_then_align_every_method_recovers_the_attitude() {
    let dir = temp_dir("sim");
    let st = sins_align()
        .args([
            "simulate",
            "--scenario",
            "sway",
            "--duration",
            "60",
            "--seed",
            "3",
            "--out",
        ])
        .arg(&dir)
        .status()
        .unwrap();
    assert!(st.success());
    let toml_text = std::fs::read_to_string(dir.join("scenario.toml")).unwrap();
    for key in [
        "latitude_deg = 34",
        "arw_dpsh = 0.001",
        "seed = 3",
        "rate_hz = 200",
    ] {
        assert!(
            toml_text.contains(key),
            "scenario.toml lacks {key}:\n{toml_text}"
        );
    }
    let truth = std::fs::read_to_string(dir.join("truth.csv")).unwrap();
    assert!(truth.starts_with("t,pitch_deg,roll_deg,yaw_deg\n"));
    for method in sins_align::METHODS {
        let att = dir.join(format!("att-{method}.csv"));
        let out = sins_align()
            .args(["align", "--input"])
            .arg(dir.join("imu.csv"))
            .args([
                "--latitude",
                "34",
                "--method",
                method,
                "--interval",
                "0.5",
                "--output",
            ])
            .arg(&att)
            .output()
            .unwrap();
        assert!(
            out.status.success(),
            "{method}: {}",
            String::from_utf8_lossy(&out.stderr)
        );
        let rows = sins_align::io::read_attitude_csv(std::io::BufReader::new(
            std::fs::File::open(&att).unwrap(),
        ))
        .unwrap();
        // A row at least every 0.5 s from the first estimate (5 s) to the end (60 s).
        assert!(rows.len() >= 110, "{method}: {} rows", rows.len());
        assert!(rows.windows(2).all(|w| w[1].t - w[0].t <= 0.5 + 1e-9));
        let last = rows.last().unwrap();
        // Truth at 60 s: the sinusoids are at phase 2π·60/T: pitch 1° + 5° sin(15π), roll −2° + 6° sin(12π), yaw 30° + 4° sin(10π).
        let tr = [
            1.0 + 5.0 * (std::f64::consts::TAU * 60.0 / 8.0).sin(),
            -2.0,
            30.0,
        ];
        assert!(
            (last.angles_deg[0] - tr[0]).abs() < 0.01 && (last.angles_deg[1] - tr[1]).abs() < 0.01,
            "{method}: {last:?}"
        );
        assert!(
            (last.angles_deg[2] - tr[2]).abs() < 1.0,
            "{method}: {last:?}"
        );
        assert!((last.angles_deg[3] - (360.0 - last.angles_deg[2])).abs() < 1e-9);
    }
    // `errors` compares the final rows with the truth. At 60 s the level is within a minute of arc
    // and the yaw within 0.5° (its Monte-Carlo 1σ at 60 s is about 450″, README).
    let out = sins_align()
        .args(["errors", "--truth"])
        .arg(dir.join("truth.csv"))
        .arg(dir.join("att-pkf.csv"))
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8(out.stdout).unwrap();
    let row = text
        .lines()
        .find(|l| l.contains("att-pkf.csv"))
        .expect("a row for the file");
    let cells: Vec<f64> = row
        .split('|')
        .skip(2)
        .filter_map(|c| c.trim().parse().ok())
        .collect();
    assert_eq!(cells[0], 60.0);
    assert!(
        cells[1].abs() < 60.0 && cells[2].abs() < 60.0 && cells[3].abs() < 1800.0,
        "{row}"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn align_rejects_a_malformed_row_naming_its_line() {
    let dir = temp_dir("bad");
    let f = dir.join("bad.csv");
    std::fs::write(
        &f,
        "# c\nt,dtx,dty,dtz,dvx,dvy,dvz\n0.005,0,0,0,0,0,0.049\n0.010,0,0,x,0,0,0.049\n",
    )
    .unwrap();
    let out = sins_align()
        .args(["align", "--latitude", "34", "--input"])
        .arg(&f)
        .output()
        .unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8(out.stderr).unwrap();
    assert!(err.contains("line 4, column 'dtz'"), "{err}");
    std::fs::remove_dir_all(&dir).unwrap();
}

/// A file of several 1 MiB chunks (read, parsed and formatted on every thread): the attitude
/// CSV is byte-identical for any number of threads, and a bad row deep in the file is the same
/// error, naming its line, with no output left behind.
#[test]
fn align_on_several_threads_is_bit_identical_and_names_a_late_bad_line() {
    let dir = temp_dir("threads");
    let imu = simulated_with(&dir, &["--duration", "90", "--rate", "400"]);
    let text = std::fs::read_to_string(&imu).unwrap();
    assert!(
        text.len() > 4 << 20,
        "{} bytes: not several chunks",
        text.len()
    );
    let run = |input: &std::path::Path, threads: &str, out: &std::path::Path| {
        sins_align()
            .args(["align", "--latitude", "34", "--threads", threads, "--input"])
            .arg(input)
            .arg("--output")
            .arg(out)
            .output()
            .unwrap()
    };
    let one = dir.join("att1.csv");
    assert!(run(&imu, "1", &one).status.success());
    let rows = std::fs::read(&one).unwrap();
    assert!(rows.len() > 2 << 20, "{} bytes of rows", rows.len());
    for threads in ["2", "3"] {
        let out = dir.join(format!("att{threads}.csv"));
        assert!(run(&imu, threads, &out).status.success());
        assert!(std::fs::read(&out).unwrap() == rows, "--threads {threads}");
    }
    // A bad cell three quarters of the way in.
    let mut lines: Vec<&str> = text.lines().collect();
    let k = lines.len() * 3 / 4;
    let bad = lines[k].replacen(',', ",x", 1);
    lines[k] = &bad;
    let dirty = dir.join("dirty.csv");
    std::fs::write(&dirty, lines.join("\n")).unwrap();
    for threads in ["1", "2"] {
        let out = dir.join(format!("dirty{threads}.csv"));
        let o = run(&dirty, threads, &out);
        assert!(!o.status.success());
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(err.contains(&format!("line {}, column", k + 1)), "{err}");
        assert!(!out.exists(), "--threads {threads} left an output");
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn unknown_names_are_clear_errors() {
    let out = sins_align()
        .args(["compare", "--scenario", "storm", "--runs", "1"])
        .output()
        .unwrap();
    assert!(!out.status.success());
    assert!(String::from_utf8(out.stderr)
        .unwrap()
        .contains("unknown scenario 'storm'"));
    let out = sins_align()
        .args([
            "align",
            "--input",
            "/nonexistent",
            "--latitude",
            "34",
            "--method",
            "magic",
        ])
        .output()
        .unwrap();
    assert!(String::from_utf8(out.stderr)
        .unwrap()
        .contains("unknown method 'magic'"));
}

#[test]
fn compare_prints_the_table_and_draws_the_plot() {
    let dir = temp_dir("cmp");
    let svg = dir.join("p.svg");
    let out = sins_align()
        .args([
            "compare",
            "--scenario",
            "static",
            "--runs",
            "2",
            "--duration",
            "120",
            "--plot",
        ])
        .arg(&svg)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8(out.stdout).unwrap();
    for m in sins_align::METHODS {
        assert!(text.contains(&format!("| 120 | {m} |")), "{text}");
    }
    assert!(text.contains("| 60 | *limit* |"));
    assert!(std::fs::read_to_string(&svg).unwrap().contains("<svg"));
    std::fs::remove_dir_all(&dir).unwrap();
}

/// `sins-align simulate --scenario sway --duration 30` into `dir`: DIR/imu.csv (its comment
/// carries the site, 34° and 0 m, and the rate).
fn simulated(dir: &std::path::Path) -> PathBuf {
    simulated_with(dir, &["--duration", "30"])
}

/// `simulate --scenario sway` with `args` into `dir`; the IMU CSV's path.
fn simulated_with(dir: &std::path::Path, args: &[&str]) -> PathBuf {
    let st = sins_align()
        .args(["simulate", "--scenario", "sway"])
        .args(args)
        .arg("--out")
        .arg(dir)
        .status()
        .unwrap();
    assert!(st.success());
    dir.join("imu.csv")
}

fn align(args: &[&str]) -> (Option<i32>, String, String) {
    let out = sins_align().arg("align").args(args).output().unwrap();
    (
        out.status.code(),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

#[test]
fn the_site_comes_from_the_file_and_a_contradicting_latitude_is_refused() {
    let dir = temp_dir("site");
    let imu = simulated(&dir);
    let imu = imu.to_str().unwrap();
    // No --latitude: the CSV comment's 34° is used.
    let (code, from_file, err) = align(&["--input", imu]);
    assert_eq!(code, Some(0), "{err}");
    let (_, given, _) = align(&["--input", imu, "--latitude", "34"]);
    assert_eq!(from_file, given);
    // Another latitude is refused, naming both, unless overridden.
    let (code, _, err) = align(&["--input", imu, "--latitude", "40"]);
    assert_eq!(code, Some(1));
    assert!(
        err.contains("34 deg") && err.contains("40 deg") && err.contains("--override-site"),
        "{err}"
    );
    let (code, overridden, err) = align(&["--input", imu, "--latitude", "40", "--override-site"]);
    assert_eq!(code, Some(0), "{err}");
    assert_ne!(overridden, from_file);
    // A file without a site and no latitude: an error that says where to give it.
    let text = std::fs::read_to_string(imu).unwrap();
    let bare: String = text
        .lines()
        .filter(|l| !l.starts_with('#'))
        .map(|l| format!("{l}\n"))
        .collect();
    let bare_path = dir.join("bare.csv");
    std::fs::write(&bare_path, bare).unwrap();
    let (code, _, err) = align(&["--input", bare_path.to_str().unwrap()]);
    assert_eq!(code, Some(1));
    assert!(
        err.contains("no site latitude") && err.contains("--latitude"),
        "{err}"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn strict_refuses_dirty_input_and_a_daemon_config_is_read_offline() {
    let dir = temp_dir("strict");
    let imu = simulated(&dir);
    let text = std::fs::read_to_string(&imu).unwrap();
    let mut lines: Vec<String> = text.lines().map(str::to_owned).collect();
    let k = lines.len() / 4;
    let cells: Vec<&str> = lines[k].split(',').collect();
    let mut cells: Vec<String> = cells.iter().map(|c| c.to_string()).collect();
    cells[1] = "nan".into();
    lines[k] = cells.join(",");
    let dirty = dir.join("dirty.csv");
    std::fs::write(&dirty, lines.join("\n") + "\n").unwrap();
    let out = dir.join("att.csv");
    let dirty = dirty.to_str().unwrap();
    let (code, _, err) = align(&["--input", dirty, "--output", out.to_str().unwrap()]);
    assert_eq!(code, Some(0), "{err}");
    assert!(err.contains("rejected 1 (non_finite 1)"), "{err}");
    std::fs::remove_file(&out).unwrap();
    let (code, _, err) = align(&[
        "--input",
        dirty,
        "--output",
        out.to_str().unwrap(),
        "--strict",
    ]);
    assert_eq!(code, Some(1), "{err}");
    assert!(err.contains("--strict"), "{err}");
    assert!(!out.exists(), "a failed run leaves nothing behind");

    // alignd's file, daemon sections included: read offline, and its method applies.
    let config = dir.join("alignd.toml");
    std::fs::write(
        &config,
        "[service]\nprefix = \"x\"\n[pipeline]\nparallel_axes = true\n[site]\nlatitude_deg = 34.0\n\
         [method]\nname = \"trad\"\ndomain = \"position\"\n",
    )
    .unwrap();
    let imu = imu.to_str().unwrap();
    let (code, with_config, err) = align(&["--input", imu, "--config", config.to_str().unwrap()]);
    assert_eq!(code, Some(0), "{err}");
    let (_, with_flags, _) = align(&["--input", imu, "--method", "trad", "--domain", "position"]);
    assert_eq!(with_config, with_flags);
    assert!(with_config.starts_with("method trad"), "{with_config}");
    // A flag for another method is an error naming it.
    let (code, _, err) = align(&["--input", imu, "--domain", "position"]);
    assert_eq!(code, Some(1));
    assert!(err.contains("--domain applies to trad and oba"), "{err}");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn at_any_rate_the_truth_meets_the_attitude_rows_on_the_half_seconds() {
    let dir = temp_dir("truth125");
    let imu = simulated_with(&dir, &["--duration", "20", "--rate", "125"]);
    let truth = sins_align::io::read_truth_csv(std::io::BufReader::new(
        std::fs::File::open(dir.join("truth.csv")).unwrap(),
    ))
    .unwrap();
    // 125 Hz: half a second is 62.5 samples, yet the rows are on the half seconds, up to the last sample.
    let times: Vec<f64> = truth.iter().map(|r| r.0).collect();
    assert_eq!(times.len(), 41);
    assert!(times.iter().enumerate().all(|(k, &t)| t == k as f64 * 0.5));
    let att = dir.join("att.csv");
    let (code, _, err) = align(&[
        "--input",
        imu.to_str().unwrap(),
        "--interval",
        "5",
        "--output",
        att.to_str().unwrap(),
    ]);
    assert_eq!(code, Some(0), "{err}");
    let errors = |at: &str| {
        let out = sins_align()
            .args(["errors", "--truth"])
            .arg(dir.join("truth.csv"))
            .args(["--at", at])
            .arg(&att)
            .output()
            .unwrap();
        assert!(out.status.success());
        (
            String::from_utf8(out.stdout).unwrap(),
            String::from_utf8(out.stderr).unwrap(),
        )
    };
    // A row at 10 s meets a truth row: nothing is interpolated.
    let (table, note) = errors("10");
    assert!(table.contains("| 10 |") && note.is_empty(), "{table}{note}");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn compare_and_simulate_run_at_another_rate_and_site() {
    let out = sins_align()
        .args([
            "compare",
            "--scenario",
            "sea",
            "--runs",
            "1",
            "--duration",
            "60",
            "--rate",
            "125",
            "--latitude",
            "-75",
            "--methods",
            "trad",
        ])
        .output()
        .unwrap();
    assert!(out.status.success());
    let text = String::from_utf8(out.stdout).unwrap();
    assert!(
        text.contains("--duration 60 --rate 125 --latitude -75 (seeds 1..=1)"),
        "{text}"
    );
    assert!(text.contains("| 60 | trad |"), "{text}");
    // simulate: the site and the rate in the CSV's comment and in scenario.toml, the sea state's
    // other draws as the seed gives them.
    let dir = temp_dir("site-rate");
    let (drawn, moved) = (dir.join("drawn"), dir.join("moved"));
    for (out, extra) in [
        (&drawn, &[][..]),
        (&moved, &["--latitude", "-75", "--rate", "125"][..]),
    ] {
        let st = sins_align()
            .args([
                "simulate",
                "--scenario",
                "sea",
                "--seed",
                "5",
                "--duration",
                "6",
            ])
            .args(extra)
            .arg("--out")
            .arg(out)
            .status()
            .unwrap();
        assert!(st.success());
    }
    let imu = std::fs::read_to_string(moved.join("imu.csv")).unwrap();
    assert!(
        imu.contains("latitude_deg=-75 height_m=0 rate_hz=125"),
        "{imu}"
    );
    let toml_of = |d: &std::path::Path| std::fs::read_to_string(d.join("scenario.toml")).unwrap();
    let (a, b) = (toml_of(&drawn), toml_of(&moved));
    assert!(
        b.contains("latitude_deg = -75.0") && b.contains("rate_hz = 125.0"),
        "{b}"
    );
    let same = |t: &str| -> Vec<String> {
        t.lines()
            .filter(|l| !l.starts_with("latitude_deg") && !l.starts_with("rate_hz"))
            .map(str::to_owned)
            .collect()
    };
    assert_eq!(same(&a), same(&b));
    std::fs::remove_dir_all(&dir).unwrap();
}
