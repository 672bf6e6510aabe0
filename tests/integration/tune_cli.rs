//! `gimbal-bench study` and `gimbal-bench campaign`, run as binaries: a study reproduces the
//! trend of thesis table 5.7 (simulation 6) and agrees with `sim` value by value; a small
//! campaign writes both files, every run's cost is what `sim` measures for its SPEC, and the
//! thesis's published values stand beside ours; bad input is refused in one line; and the
//! search's linear loop stands in for the full simulator on the elevation (end-stops on) only
//! where the travel stays clear of the stops.

use gimbal_bench::control::spec::parse_controller;
use gimbal_bench::tune::campaign::{self, Models};
use gimbal_bench::tune::run::sim_cost;
use serde_json::Value;

use crate::support::run_bin;

/// Equal but for the last bit or two: serde_json's default float parser may round the
/// shortest printed form one ulp off the number printed.
fn same(a: f64, b: f64) -> bool {
    a == b || (a - b).abs() <= 4.0 * f64::EPSILON * a.abs().max(b.abs())
}

fn json(stdout: &str) -> Value {
    serde_json::from_str(stdout.trim()).unwrap_or_else(|e| panic!("{e}: {stdout}"))
}

/// Thesis simulation 6 (table 5.7): the integer PI at Kp = 0.25 with Ki from 1 to 10; the
/// thesis measures the overshoot growing and the rise time falling as Ki grows.
#[test]
fn study_of_ki_reproduces_table_5_7_and_agrees_with_sim() {
    let dir = tempfile::tempdir().unwrap();
    let csv = dir.path().join("study.csv");
    let (code, out, err) = run_bin(&[
        "study",
        "--axis",
        "traverse",
        "--controller",
        "pi:kp=0.25,ki=1",
        "--vary",
        "ki=1:10:4",
        "--csv",
        csv.to_str().unwrap(),
        "--json",
    ]);
    assert_eq!(code, 0, "{err}");
    let v = json(&out);
    let rows = v["rows"].as_array().unwrap();
    let values: Vec<f64> = rows.iter().map(|r| r["value"].as_f64().unwrap()).collect();
    assert_eq!(values, [1.0, 4.0, 7.0, 10.0]);
    let over: Vec<f64> = rows
        .iter()
        .map(|r| r["overshoot_pct"].as_f64().unwrap())
        .collect();
    let rise: Vec<f64> = rows
        .iter()
        .map(|r| r["rise_time_s"].as_f64().unwrap())
        .collect();
    assert!(over.windows(2).all(|w| w[1] > w[0]), "overshoot {over:?}");
    assert!(rise.windows(2).all(|w| w[1] < w[0]), "rise time {rise:?}");
    // Every row is `sim`'s run of its SPEC: the same ITSE and the same gyro rate.
    let text = std::fs::read_to_string(&csv).unwrap();
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    assert_eq!(header[0], "time [s]");
    assert_eq!(header[2], "gyro_rate ki=4 [deg/s]");
    assert_eq!(header.len(), 5);
    let body: Vec<Vec<f64>> = lines
        .map(|l| l.split(',').map(|x| x.parse().unwrap()).collect())
        .collect();
    assert_eq!(body.len(), 1600);
    for (i, r) in rows.iter().enumerate() {
        let spec = r["spec"].as_str().unwrap();
        let sim_csv = dir.path().join(format!("sim{i}.csv"));
        let (code, out, err) = run_bin(&[
            "sim",
            "--axis",
            "traverse",
            "--scenario",
            "step",
            "--controller",
            spec,
            "--out",
            sim_csv.to_str().unwrap(),
            "--json",
        ]);
        assert_eq!(code, 0, "{err}");
        let s = json(&out);
        assert!(
            same(
                r["indexes"]["itse"].as_f64().unwrap(),
                s["step"]["indexes"]["itse"].as_f64().unwrap()
            ),
            "{spec}"
        );
        assert!(same(
            r["overshoot_pct"].as_f64().unwrap(),
            s["step"]["metrics"]["overshoot_pct"].as_f64().unwrap()
        ));
        let sim_text = std::fs::read_to_string(&sim_csv).unwrap();
        let gyro: Vec<f64> = sim_text
            .lines()
            .skip(1)
            .map(|l| l.split(',').nth(2).unwrap().parse().unwrap())
            .collect();
        let ours: Vec<f64> = body.iter().map(|row| row[i + 1]).collect();
        assert_eq!(ours, gyro, "{spec}");
    }
}

#[test]
fn study_refuses_bad_input_in_one_line() {
    let dir = tempfile::tempdir().unwrap();
    let existing = dir.path().join("x.csv");
    std::fs::write(&existing, "keep").unwrap();
    let existing = existing.to_str().unwrap().to_string();
    for (controller, vary, extra, needle) in [
        (
            "pi:kp=0.25,ki=1",
            "lambda=-1:-0.5:3",
            &[][..],
            "--vary lambda",
        ),
        ("pi:kp=0.25,ki=1", "kd=0:0.01:3", &[], "--vary kd"),
        (
            "fopid:kp=0.25,ki=1,lambda=-0.5",
            "mu=0.1:0.9:3",
            &[],
            "--vary mu",
        ),
        (
            "fopid:kp=0.25,ki=1,lambda=-0.5",
            "lambda=-1:0:3",
            &[],
            "--vary lambda=0",
        ),
        ("pi:kp=0.25,ki=1", "ki=1:10:1", &[], "--vary COUNT"),
        ("pi:kp=0.25,ki=1", "ki=1:10:101", &[], "--vary COUNT"),
        ("pi:kp=0.25,ki=1", "ki=1:1:3", &[], "--vary"),
        ("pi:kp=0.25,ki=1", "ki=1:10", &[], "--vary"),
        ("pi:kp=0.25,ki=1", "gain=1:10:3", &[], "--vary key"),
        ("pi:kp=0.25,ki=1", "kp=-1:1:3", &[], "--vary kp=-1"),
        (
            "fopid:kp=0.25,ki=1,lambda=-0.5",
            "order=1:4:3",
            &[],
            "--vary order",
        ),
        (
            "pi:kp=0.25,ki=1",
            "ki=1:2:2",
            &["--scenario", "sweep"],
            "--scenario",
        ),
        ("pi:kp=0.25,ki=1", "ki=1:2:2", &["--step", "0"], "--step"),
        (
            "pi:kp=0.25,ki=1",
            "ki=1:2:2",
            &["--csv", &existing],
            "--csv",
        ),
        (
            "pi:kp=0.25,ki=1,lambda=-0.5",
            "ki=1:2:2",
            &[],
            "--controller",
        ),
    ] {
        let mut args = vec![
            "study",
            "--axis",
            "traverse",
            "--controller",
            controller,
            "--vary",
            vary,
        ];
        args.extend(extra);
        let (code, out, err) = run_bin(&args);
        assert_ne!(code, 0, "{args:?} was accepted: {out}");
        assert_eq!(err.trim().lines().count(), 1, "{args:?}: {err}");
        assert!(err.contains(needle), "{args:?}: {err}");
        assert!(out.is_empty(), "{args:?}: {out}");
    }
    assert_eq!(
        std::fs::read_to_string(dir.path().join("x.csv")).unwrap(),
        "keep"
    );
}

#[test]
fn a_small_campaign_reports_sim_costs_beside_the_thesis() {
    let dir = tempfile::tempdir().unwrap();
    let out_dir = dir.path().join("campaign");
    let (code, _, err) = run_bin(&[
        "campaign",
        "--out",
        out_dir.to_str().unwrap(),
        "--budget",
        "200",
    ]);
    assert_eq!(code, 0, "{err}");
    assert!(err.contains("run 50 of 50"), "{err}");
    assert!(err.contains("wall time"), "{err}");
    let md = std::fs::read_to_string(out_dir.join("campaign.md")).unwrap();
    let c = json(&std::fs::read_to_string(out_dir.join("campaign.json")).unwrap());
    let runs = c["runs"].as_array().unwrap();
    let specs = campaign::thesis_runs();
    assert_eq!(runs.len(), specs.len());
    let models = Models::shipped();
    for (r, spec) in runs.iter().zip(&specs) {
        // The fixed order of the tables, whatever order the runs finished in.
        assert_eq!(r["run"]["table"], spec.table);
        assert_eq!(r["run"]["axis"], spec.axis.name());
        let res = &r["result"];
        assert_eq!(res["evaluations"].as_u64(), Some(200));
        let controller = parse_controller(res["best"]["spec"].as_str().unwrap()).unwrap();
        let model = match spec.axis {
            gimbal_bench::plant::Axis::Traverse => &models.traverse,
            gimbal_bench::plant::Axis::Elevation => &models.elevation,
        };
        let problem = campaign::problem(spec, &model.0, &model.1, 1);
        let (cost, _, _) = sim_cost(&problem, &controller).unwrap();
        let reported = res["cost"].as_f64().unwrap();
        assert!(same(reported, cost), "{spec:?}: {reported} vs sim {cost}");
        // Our row of campaign.md carries our Kp and the thesis's beside it.
        let published = campaign::published(spec).unwrap();
        let kp = res["best"]["kp"].as_f64().unwrap();
        let row = format!(
            "| {} | {} | {kp:.4} | {} |",
            spec.cost.label(),
            spec.realization.label(),
            published.kp
        );
        assert!(md.contains(&row), "{row} not in campaign.md");
        assert_eq!(r["published"]["kp"].as_f64(), Some(published.kp));
    }
    // The thesis's chosen traverse controller (table 5.17, ITSE, Tustin) is in its table.
    let t517 = md.split("## Table 5.17").nth(1).unwrap();
    let itse_muir = t517
        .lines()
        .find(|l| l.starts_with("| ITSE | Muir"))
        .unwrap();
    assert!(itse_muir.contains("| 0.6395 |") && itse_muir.contains("| 19.6296 |"));
    assert!(itse_muir.contains("| -0.9799 |") && itse_muir.contains("| 0.0612 |"));
    assert!(md.contains("## Table 6.2"));
    // "thesis gains here" is `sim`'s measure of the published controller on our model.
    let i = specs
        .iter()
        .position(|r| {
            r.table == "5.17"
                && r.cost == gimbal_bench::analysis::PerformanceIndex::Itse
                && r.realization == campaign::Realization::Muir
        })
        .unwrap();
    let sim_csv = dir.path().join("thesis.csv");
    let (code, out, err) = run_bin(&[
        "sim",
        "--axis",
        "traverse",
        "--scenario",
        "step",
        "--controller",
        "fopid:kp=0.6395,ki=19.6296,lambda=-0.9799,method=muir,order=5",
        "--out",
        sim_csv.to_str().unwrap(),
        "--json",
    ]);
    assert_eq!(code, 0, "{err}");
    let sim_itse = json(&out)["step"]["indexes"]["itse"].as_f64().unwrap();
    let here = runs[i]["published_cost"].as_f64().unwrap();
    assert!(same(here, sim_itse), "{here} vs sim {sim_itse}");
    assert!(itse_muir.contains(&format!("| {here:.4e} |")));
    // Table 5.19's ISE block is cut off in our copy of the thesis: no cost for it.
    assert!(runs[47]["published_cost"].is_null());
}

#[test]
fn campaign_refuses_an_existing_out_and_bad_options() {
    let dir = tempfile::tempdir().unwrap();
    let existing = dir.path().join("old");
    std::fs::create_dir(&existing).unwrap();
    std::fs::write(existing.join("campaign.md"), "keep").unwrap();
    let missing_models = dir.path().join("models");
    std::fs::create_dir(&missing_models).unwrap();
    let fresh = dir.path().join("new");
    for (args, needle) in [
        (vec!["--out", existing.to_str().unwrap()], "--out"),
        (
            vec!["--out", fresh.to_str().unwrap(), "--budget", "10"],
            "--budget",
        ),
        (
            vec![
                "--out",
                fresh.to_str().unwrap(),
                "--model-dir",
                missing_models.to_str().unwrap(),
            ],
            "traverse.json",
        ),
    ] {
        let all = [&["campaign"][..], &args].concat();
        let (code, _, err) = run_bin(&all);
        assert_ne!(code, 0, "{all:?}");
        assert_eq!(err.trim().lines().count(), 1, "{err}");
        assert!(err.contains(needle), "{all:?}: {err}");
    }
    assert_eq!(
        std::fs::read_to_string(existing.join("campaign.md")).unwrap(),
        "keep"
    );
    assert!(!fresh.exists());
}

/// The elevation's end-stops (−20°, 60°) are within the step's generous reach, so the search
/// takes the linear loop only for a candidate whose travel stays well inside them: there it
/// agrees with the full simulator (sensor errors off); a candidate that would reach a stop is
/// run on the full simulator.
#[test]
fn end_stops_leave_the_linear_loop_only_where_the_travel_reaches_them() {
    use gimbal_bench::control::FopidParams;
    use gimbal_bench::plant::Axis;
    use gimbal_bench::tune::{Constraints, Evaluator, Problem, SimPath, full_run};

    let mut problem = Problem::thesis(Axis::Elevation);
    problem.constraints = Constraints::none();
    assert!(problem.model.end_stops.enabled);
    let gains = FopidParams {
        kp: 0.4141,
        ki: 14.5674,
        lambda: -0.9481,
        ..FopidParams::default()
    };
    let s = Evaluator::new(&problem).unwrap().score(&gains).unwrap();
    assert_eq!(s.variants[0].path, SimPath::Linear);
    let quiet = problem.model.without_sensor_errors();
    let full = full_run(Axis::Elevation, &quiet, &gains, &problem.scenario, 1).unwrap();
    let k0 = problem.scenario.first_scored();
    let t: Vec<f64> = (0..full.error.len() - k0)
        .map(|k| k as f64 * 1e-3)
        .collect();
    let exact = gimbal_bench::analysis::PerformanceIndex::Itse
        .evaluate(&t, &full.error[k0..])
        .unwrap();
    let rel = (s.cost - exact).abs() / exact;
    assert!(rel < 1e-6, "linear {} vs full {exact}", s.cost);
    // A stop at 8° inside the step's 15° travel: the full simulator, which feels it.
    problem.model.end_stops.upper_deg = 8.0;
    let s = Evaluator::new(&problem).unwrap().score(&gains).unwrap();
    assert_eq!(s.variants[0].path, SimPath::Full);
}

/// `--model-dir` runs on the directory's traverse.json and elevation.json, and says so.
#[test]
fn campaign_runs_on_the_models_of_model_dir() {
    let dir = tempfile::tempdir().unwrap();
    let models = dir.path().join("models");
    std::fs::create_dir(&models).unwrap();
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    for axis in ["traverse", "elevation"] {
        std::fs::copy(
            root.join(format!("assets/models/{axis}.json")),
            models.join(format!("{axis}.json")),
        )
        .unwrap();
    }
    let out_dir = dir.path().join("out");
    let (code, _, err) = run_bin(&[
        "campaign",
        "--out",
        out_dir.to_str().unwrap(),
        "--model-dir",
        models.to_str().unwrap(),
        "--budget",
        "200",
        "--seed",
        "3",
    ]);
    assert_eq!(code, 0, "{err}");
    let c = json(&std::fs::read_to_string(out_dir.join("campaign.json")).unwrap());
    let traverse = models.join("traverse.json").display().to_string();
    assert_eq!(c["traverse_model"].as_str(), Some(traverse.as_str()));
    assert_eq!(c["options"]["seed"].as_u64(), Some(3));
    assert!(
        c["runs"]
            .as_array()
            .unwrap()
            .iter()
            .all(|r| r["result"]["seed"] == 3)
    );
    let md = std::fs::read_to_string(out_dir.join("campaign.md")).unwrap();
    assert!(md.contains(&traverse));
}
