//! Task specifications: the names users write in pipelines and simulate input, and the errors
//! they get for bad ones.

use mfea_rl::env::{EnvKind, TaskSpec};

fn error_of(spec: &str) -> String {
    match TaskSpec::parse(spec) {
        Ok(parsed) => panic!("`{spec}` parsed as {parsed}"),
        Err(e) => e.to_string(),
    }
}

#[test]
fn all_twelve_presets_parse_and_keep_their_names() {
    for env in ["cartpole", "acrobot", "pendulum"] {
        for preset in ["A", "B", "C", "D"] {
            let name = format!("{env}:{preset}");
            let spec = TaskSpec::parse(&name).unwrap();
            assert_eq!(spec.name(), name);
            assert_eq!(spec.kind(), Some(EnvKind::parse(env).unwrap()));
        }
    }
}

#[test]
fn custom_variants_round_trip_through_their_canonical_name() {
    for text in ["cartpole(length=0.55)", "acrobot:B(link_mass_2=0.8, dt=0.1)", "pendulum(g=9.81)"] {
        let spec = TaskSpec::parse(text).unwrap();
        assert_eq!(spec.name(), text);
        assert_eq!(TaskSpec::parse(&spec.name()).unwrap(), spec);
    }
    assert_eq!(TaskSpec::parse("cartpole").unwrap().name(), "cartpole");
}

#[test]
fn the_default_configuration_equals_preset_a() {
    for env in ["cartpole", "acrobot", "pendulum"] {
        assert_eq!(TaskSpec::parse(env).unwrap().env(), TaskSpec::parse(&format!("{env}:A")).unwrap().env());
    }
}

#[test]
fn bad_specifications_get_errors_naming_what_is_wrong() {
    let cases = [
        (
            "cartpol:A",
            "unknown environment `cartpol`; did you mean `cartpole`? (the forms of a task: ENV[:PRESET][(NAME=VALUE, ...)] with ENV one of cartpole, acrobot, pendulum, mountaincar, mountaincar_continuous; cec17:PROBLEM:TASK, a CEC 2017 function; gymnasium:ID in a pipeline file, a Gymnasium task)",
        ),
        ("cartpole:E", "unknown preset `E` for cartpole (known: A, B, C, D)"),
        (
            "cartpole(lenght=0.5)",
            "unknown cartpole parameter `lenght` (known: length, gravity, masscart, masspole, force_mag, tau, x_threshold, theta_threshold_radians)",
        ),
        ("acrobot(length=1.2)", "unknown acrobot parameter `length` (known: link_length,"),
        ("cartpole(length=nan)", "cartpole parameter `length` must be a number in [0.01, 100], got NaN"),
        (
            "pendulum(max_torque=-1)",
            "pendulum parameter `max_torque` must be a number in [0.01, 1000], got -1",
        ),
        ("pendulum(max_speed=0)", "pendulum parameter `max_speed` must be a number in [0.01, 1000], got 0"),
        (
            "acrobot(link_length=inf)",
            "acrobot parameter `link_length` must be a number in [0.1, 10], got inf",
        ),
        ("cartpole(length=0.5", "invalid task `cartpole(length=0.5`: parameter list must end with `)`"),
        ("cartpole(length)", "invalid task `cartpole(length)`: `length` is not of the form NAME=VALUE"),
        ("cartpole(length=abc)", "value `abc` of parameter `length` is not a number"),
        ("cartpole(length=0.5, length=0.6)", "parameter `length` is given twice"),
        (":A", "invalid task `:A`: no environment name"),
    ];
    for (spec, expected) in cases {
        let message = error_of(spec);
        assert!(message.contains(expected), "for `{spec}`\nexpected: {expected}\ngot: {message}");
    }
}
