//! Tuning runs end to end: a result's cost and margins are what `sim` and the loop check
//! measure for its SPEC; a seed reproduces a run bit for bit; the search leaves the first basin;
//! robust mode holds where the nominal optimum does not; the frequency-domain design meets its
//! specifications; bad `tune` arguments give one clear line.

use gimbal_bench::control::spec::parse_controller;
use gimbal_bench::plant::{Axis, AxisModel};
use gimbal_bench::sim::loop_check::check_speed_loop;
use gimbal_bench::tune::optim::Optimizer;
use gimbal_bench::tune::run::{TuneOptions, TuneResult, tune};
use gimbal_bench::tune::{
    Constraints, Evaluator, Objective, ParamBounds, Problem, RobustMode, Specs,
};

use super::support::run_bin;

fn run(problem: &Problem, optimizer: Optimizer, budget: usize, seed: u64) -> TuneResult {
    tune(
        problem,
        &TuneOptions {
            optimizer,
            budget,
            seed,
        },
        &(),
    )
    .unwrap()
}

#[test]
fn the_reported_cost_and_margins_are_what_sim_and_the_loop_check_measure() {
    for axis in Axis::ALL {
        let problem = Problem::thesis(axis);
        let r = run(&problem, Optimizer::De, 600, 3);
        assert!(r.constraints.pass, "{axis}: {:?}", r.constraints);
        let (code, out, err) = run_bin(&[
            "sim",
            "--axis",
            axis.name(),
            "--scenario",
            "step",
            "--controller",
            &r.best.spec,
            "--seed",
            "1",
            "--json",
            "--out",
            "/dev/null",
            "--force",
        ]);
        assert_eq!(code, 0, "{err}");
        let v: serde_json::Value = serde_json::from_str(out.trim()).unwrap();
        let sim_itse = v["step"]["indexes"]["itse"].as_f64().unwrap();
        assert_eq!(
            r.cost, sim_itse,
            "{axis}: tune says {}, sim {sim_itse}",
            r.cost
        );
        let p = parse_controller(&r.best.spec).unwrap();
        assert_eq!(p, r.best.controller, "the SPEC is the controller");
        let lc = check_speed_loop(&AxisModel::default_for(axis), &p).unwrap();
        assert_eq!(lc, r.constraints.loop_check);
        // Each reported parameter is the controller's.
        for t in &r.best.params {
            let v = match t.name {
                "kp" => p.kp,
                "ki" => p.ki,
                "lambda" => p.lambda,
                other => panic!("unexpected parameter {other}"),
            };
            assert_eq!(t.value, v);
        }
    }
}

#[test]
fn a_seed_reproduces_a_run_bit_for_bit() {
    let problem = Problem::thesis(Axis::Elevation);
    for opt in Optimizer::ALL {
        let a = run(&problem, opt, 400, 11);
        let b = run(&problem, opt, 400, 11);
        let strip = |r: &TuneResult| {
            let mut v = serde_json::to_value(r).unwrap();
            v["wall_s"] = serde_json::Value::Null;
            v.to_string()
        };
        assert_eq!(strip(&a), strip(&b), "{opt}");
        assert_eq!(a.cost.to_bits(), b.cost.to_bits());
    }
}

#[test]
fn the_search_leaves_the_first_basin() {
    // The thesis's unconstrained problem on the shipped traverse model has a basin at high Kp
    // (Ki at its bound), another near λ → 0 where PI^λ is a proportional gain Kp (1 + Ki),
    // and the integer PI (λ = −1 exactly) below both.
    let mut problem = Problem::thesis(Axis::Traverse);
    problem.constraints = Constraints::none();
    let gs = run(&problem, Optimizer::GlobalSearch, 5000, 1);
    let basins = &gs.basins;
    assert!(basins.len() >= 3, "{basins:?}");
    assert!(
        basins.iter().any(|b| b.x[2] > -0.05),
        "no λ → 0 basin: {basins:?}"
    );
    assert!(
        basins.iter().any(|b| b.x[1] > 19.0 && b.x[2] < -0.5),
        "no high-Ki basin: {basins:?}"
    );
    let de = run(&problem, Optimizer::De, 5000, 1);
    let deepest = basins.iter().map(|b| b.cost).fold(f64::INFINITY, f64::min);
    assert!(
        de.search_cost <= deepest * (1.0 + 1e-6),
        "DE {} vs the deepest basin {deepest}",
        de.search_cost
    );
    // The λ → 0 basin is not where the search ends.
    let lambda = de
        .best
        .params
        .iter()
        .find(|t| t.name == "lambda")
        .unwrap()
        .value;
    assert!(lambda < -0.5, "DE stopped at λ = {lambda}");
}

#[test]
fn robust_mode_holds_where_the_nominal_optimum_does_not() {
    // Kp allowed to 10: the nominal optimum presses against Ms ≤ 2 on the nominal model, so a
    // lighter payload (J −20 %) or an extra millisecond of delay pushes it over.
    let mut problem = Problem::thesis(Axis::Traverse);
    problem.bounds = ParamBounds::parse(problem.structure, "kp=0:10").unwrap();
    let nominal = run(&problem, Optimizer::De, 3000, 1);
    assert!(nominal.constraints.pass, "{:?}", nominal.constraints);
    let mut robust_problem = problem.clone();
    robust_problem.robust = Some(RobustMode::Worst);
    let on_variants = Evaluator::new(&robust_problem)
        .unwrap()
        .score(&nominal.best.controller)
        .unwrap();
    let failing: Vec<&str> = on_variants
        .variants
        .iter()
        .filter(|v| v.violation > 0.0)
        .map(|v| v.name.as_str())
        .collect();
    assert!(
        !failing.is_empty(),
        "the nominal optimum holds on every variant: {on_variants:?}"
    );
    eprintln!("nominal optimum {} fails on {failing:?}", nominal.best.spec);
    let robust = run(&robust_problem, Optimizer::De, 3000, 1);
    let report = robust.robust.as_ref().unwrap();
    for v in &report.variants {
        assert!(v.pass, "robust optimum fails on {}: {:?}", v.name, v.failed);
        assert!(v.loop_check.stable, "{}", v.name);
    }
    assert!(robust.constraints.pass);
    eprintln!(
        "robust optimum {}: worst {:.4e}, nominal {:.4e} (nominal optimum's {:.4e})",
        robust.best.spec, report.worst_cost, report.nominal_cost, nominal.cost
    );
}

#[test]
fn the_frequency_domain_design_meets_its_specifications() {
    let mut problem = Problem::thesis(Axis::Traverse);
    problem.objective = Objective::Specs {
        specs: Specs::parse("wc=4,pm=60,flat=1").unwrap(),
    };
    let r = run(&problem, Optimizer::De, 2000, 1);
    let specs = r.specs.as_ref().unwrap();
    assert!(specs.iter().all(|s| s.met), "{specs:?}");
    assert_eq!(r.cost, 0.0);
    // The exact loop check agrees: crossover at 4 Hz, 60° of phase margin.
    let lc = &r.constraints.loop_check;
    assert!((lc.crossover_hz - 4.0).abs() < 0.05, "{lc:?}");
    assert!((lc.phase_margin_deg - 60.0).abs() < 1.0, "{lc:?}");
}

#[test]
fn bad_tune_arguments_give_one_line() {
    let cases: &[(&[&str], &str)] = &[
        (&["--axis", "roll"], "--axis"),
        (&["--axis", "traverse", "--structure", "pd"], "--structure"),
        (&["--axis", "traverse", "--bounds", "mu=0:1"], "bounds key"),
        (&["--axis", "traverse", "--bounds", "kp=2:1"], "LO ≤ HI"),
        (
            &["--axis", "traverse", "--bounds", "lambda=-3:0"],
            "bounds lambda",
        ),
        (&["--axis", "traverse", "--cost", "mse"], "--cost"),
        (&["--axis", "traverse", "--budget", "5"], "--budget"),
        (&["--axis", "traverse", "--specs", "wc=3"], "pm=DEG"),
        (
            &["--axis", "traverse", "--specs", "wc=400,pm=50"],
            "specs wc",
        ),
        (
            &["--axis", "traverse", "--scenario", "stewart", "--step", "5"],
            "--step",
        ),
        (
            &["--axis", "traverse", "--constraints", "gm=abc"],
            "constraints gm",
        ),
        (&["--axis", "traverse", "--robust", "best"], "robust"),
        (&["--axis", "traverse", "--optimizer", "pso"], "optimizer"),
        (&["--axis", "traverse", "--method", "nope"], "method"),
        (
            &["--axis", "traverse", "--model", "/nonexistent/m.json"],
            "/nonexistent/m.json",
        ),
    ];
    for (args, needle) in cases {
        let mut all = vec!["tune"];
        all.extend_from_slice(args);
        let (code, out, err) = run_bin(&all);
        assert_ne!(code, 0, "{args:?} passed");
        assert!(out.is_empty(), "{args:?} printed {out}");
        let lines: Vec<&str> = err.lines().filter(|l| !l.trim().is_empty()).collect();
        assert_eq!(lines.len(), 1, "{args:?}: {err}");
        assert!(lines[0].contains(needle), "{args:?}: {err}");
    }
}
