//! Episodes drawn as Gymnasium's renderers draw them (the cart and pole, the acrobot's two
//! links, the pendulum, the mountain car's hill), as one animated SVG that plays in a browser
//! with no script: every moving part is a discrete `animateTransform` with one value per step,
//! and the caption (step, action, return) is a column of lines that slides one line per step
//! behind a window. The file holds `data-frames` (one frame per step) and `data-fps`.
//!
//! Not here: where frames come from (a replayed episode in `trajectories.parquet`, or a policy
//! re-run from a seed: see `replay`) or writing files.

use std::fmt::Write;

use crate::env::StepView;
use crate::env::{Action, ActionSpace, Env, EnvKind};
use crate::eval::run_env_episode;
use crate::policy::Mlp;
use crate::{Error, Result};

/// One step of an episode: the state after it, the action that led there, and the return so far.
#[derive(Debug, Clone, PartialEq)]
pub struct Frame {
    pub step: u32,
    pub state: Vec<f64>,
    pub action: Action,
    pub ret: f64,
}

/// The frames of one episode of `mlp` on `env` from the reset seed `seed` (the `episode_seed`
/// of `trajectories.parquet`): the same steps replay records.
pub fn episode_frames(env: &Env, mlp: &Mlp, seed: u64, max_steps: u32) -> Vec<Frame> {
    let mut frames = Vec::new();
    let mut ret = 0.0;
    run_env_episode(env, mlp, 0, seed, max_steps, &mut |view: &StepView| {
        ret += view.reward;
        frames.push(Frame { step: view.step, state: view.state.to_vec(), action: view.action, ret });
    });
    frames
}

/// Scene sizes are Gymnasium's (`screen_width`, `screen_height`), below our caption band: the
/// title, then the step's line.
const CAPTION: f64 = 46.0;
const TITLE: f64 = 20.0;

/// The animated SVG of `frames` on `env`, titled `title`.
pub fn animate(env: &Env, title: &str, frames: &[Frame]) -> Result<String> {
    let kind = env.kind();
    let spec = kind.spec();
    if frames.is_empty() {
        return Err(Error::InvalidSetting {
            name: "frames",
            value: "0".into(),
            rule: "at least one step to draw",
        });
    }
    if let Some(bad) = frames.iter().find(|f| f.state.len() != spec.state.len()) {
        return Err(Error::StateLength {
            env: spec.name,
            expected: spec.state.len(),
            names: spec.state.join(", "),
            got: bad.state.len(),
        });
    }
    let param = |name: &str| {
        env.params()
            .into_iter()
            .find(|(n, _)| *n == name)
            .map(|(_, v)| v)
            .expect("a parameter of the environment")
    };
    let (width, height) = match kind {
        EnvKind::CartPole | EnvKind::MountainCar | EnvKind::MountainCarContinuous => (600.0, 400.0),
        EnvKind::Acrobot | EnvKind::Pendulum => (500.0, 500.0),
    };
    let duration = frames.len() as f64 / spec.render_fps as f64;
    let total = height + CAPTION;
    let mut s = String::new();
    let _ = writeln!(
        s,
        r#"<svg xmlns="http://www.w3.org/2000/svg" width="{width:.0}" height="{total:.0}" viewBox="0 0 {width:.0} {total:.0}" font-family="sans-serif" font-size="13" data-frames="{}" data-fps="{}">"#,
        frames.len(),
        spec.render_fps
    );
    let _ = writeln!(s, "<title>{}</title>", escape(title));
    let _ = writeln!(s, r#"<rect width="100%" height="100%" fill="white"/>"#);
    // Everything moving refers to this one clock, so it all loops together.
    let animation = |attribute_type: &str, values: Vec<String>| {
        format!(
            r#"<animateTransform attributeName="transform" type="{attribute_type}" calcMode="discrete" dur="{duration:.3}s" repeatCount="indefinite" values="{}"/>"#,
            values.join(";")
        )
    };
    let _ = writeln!(s, r#"<g transform="translate(0,{CAPTION})">"#);
    let y = |v: f64| height - v;
    match kind {
        EnvKind::CartPole => {
            let world_width = 2.0 * param("x_threshold");
            let scale = width / world_width;
            let (pole_width, pole_len) = (10.0, scale * 2.0 * param("length"));
            let (cart_w, cart_h, cart_y) = (50.0, 30.0, 100.0);
            let axle = cart_h / 4.0;
            let _ = writeln!(
                s,
                r#"<line x1="0" y1="{0:.1}" x2="{width:.0}" y2="{0:.1}" stroke="black"/>"#,
                y(cart_y)
            );
            let at: Vec<String> = frames
                .iter()
                .map(|f| format!("{:.1},{:.1}", f.state[0] * scale + width / 2.0, y(cart_y)))
                .collect();
            let tilt: Vec<String> =
                frames.iter().map(|f| format!("{:.2}", f.state[2].to_degrees())).collect();
            let _ = writeln!(s, "<g>{}", animation("translate", at));
            let _ = writeln!(
                s,
                r#"<rect x="{:.1}" y="{:.1}" width="{cart_w}" height="{cart_h}" fill="black"/>"#,
                -cart_w / 2.0,
                -cart_h / 2.0
            );
            let _ =
                writeln!(s, r#"<g transform="translate(0,{:.1})"><g>{}"#, -axle, animation("rotate", tilt));
            let _ = writeln!(
                s,
                r##"<rect x="{:.1}" y="{:.1}" width="{pole_width}" height="{pole_len:.1}" fill="#ca9865"/>"##,
                -pole_width / 2.0,
                -(pole_len - pole_width / 2.0)
            );
            let _ = writeln!(s, r##"</g><circle r="{:.1}" fill="#8184cb"/></g></g>"##, pole_width / 2.0);
        }
        EnvKind::Acrobot => {
            let link = param("link_length");
            let scale = width / (2.0 * (2.0 * link + 0.2));
            let (centre, link_px, half) = (width / 2.0, link * scale, 0.1 * scale);
            let _ = writeln!(
                s,
                r#"<line x1="{:.1}" y1="{2:.1}" x2="{:.1}" y2="{2:.1}" stroke="black"/>"#,
                centre - 2.2 * scale,
                centre + 2.2 * scale,
                centre - scale
            );
            let first: Vec<String> =
                frames.iter().map(|f| format!("{:.2}", 90.0 - f.state[0].to_degrees())).collect();
            let second: Vec<String> =
                frames.iter().map(|f| format!("{:.2}", -f.state[1].to_degrees())).collect();
            let link_svg = format!(
                r##"<rect x="0" y="{:.1}" width="{link_px:.1}" height="{:.1}" fill="#00cccc"/><circle r="{half:.1}" fill="#cccc00"/>"##,
                -half,
                2.0 * half
            );
            let _ = writeln!(
                s,
                r#"<g transform="translate({centre:.1},{centre:.1})"><g>{}"#,
                animation("rotate", first)
            );
            let _ = writeln!(s, "{link_svg}");
            let _ =
                writeln!(s, r#"<g transform="translate({link_px:.1},0)"><g>{}"#, animation("rotate", second));
            let _ = writeln!(s, "{link_svg}</g></g></g></g>");
        }
        EnvKind::Pendulum => {
            let scale = width / (2.0 * 2.2);
            let (centre, rod, rod_w) = (width / 2.0, scale, 0.2 * scale);
            let max_torque = param("max_torque");
            let angle: Vec<String> = frames
                .iter()
                .map(|f| format!("{:.2}", -(f.state[0] + std::f64::consts::FRAC_PI_2).to_degrees()))
                .collect();
            // Gymnasium's torque arrow: its size follows |u| and it turns the way u pushes.
            let torque: Vec<String> = frames
                .iter()
                .map(|f| {
                    let u = action_value(f.action).clamp(-max_torque, max_torque);
                    let size = scale * u.abs() / 4.0;
                    format!("{:.1},{:.1}", if u > 0.0 { -size } else { size }, size)
                })
                .collect();
            let _ = writeln!(s, r#"<g transform="translate({centre:.1},{centre:.1})">"#);
            let _ = writeln!(
                s,
                r#"<g>{}<path d="M -0.7 -0.7 A 1 1 0 1 1 -1 0.05" fill="none" stroke="black" stroke-width="0.12"/><path d="M -1.25 -0.15 L -1 0.3 L -0.72 -0.12 Z" fill="black"/></g>"#,
                animation("scale", torque)
            );
            let _ = writeln!(s, "<g>{}", animation("rotate", angle));
            let _ = writeln!(
                s,
                r##"<rect x="0" y="{:.1}" width="{rod:.1}" height="{rod_w:.1}" rx="{:.1}" fill="#cc4d4d"/>"##,
                -rod_w / 2.0,
                rod_w / 2.0
            );
            let _ = writeln!(s, r##"<circle cx="{rod:.1}" r="{:.1}" fill="#cc4d4d"/></g>"##, rod_w / 2.0);
            let _ = writeln!(s, r#"<circle r="{:.1}" fill="black"/></g>"#, 0.05 * scale);
        }
        EnvKind::MountainCar | EnvKind::MountainCarContinuous => {
            let (min_position, max_position) = (-1.2, 0.6);
            let scale = width / (max_position - min_position);
            let hill = |x: f64| (3.0 * x).sin() * 0.45 + 0.55;
            let (car_w, car_h, clearance) = (40.0, 20.0, 10.0);
            let points: Vec<String> = (0..100)
                .map(|i| {
                    let x = min_position + (max_position - min_position) * i as f64 / 99.0;
                    format!("{:.1},{:.1}", (x - min_position) * scale, y(hill(x) * scale))
                })
                .collect();
            let _ = writeln!(s, r#"<polyline points="{}" fill="none" stroke="black"/>"#, points.join(" "));
            let goal = param("goal_position");
            let (flag_x, flag_y) = ((goal - min_position) * scale, hill(goal) * scale);
            let _ = writeln!(
                s,
                r##"<line x1="{flag_x:.1}" y1="{:.1}" x2="{flag_x:.1}" y2="{:.1}" stroke="black"/><polygon points="{flag_x:.1},{:.1} {flag_x:.1},{:.1} {:.1},{:.1}" fill="#cccc00"/>"##,
                y(flag_y),
                y(flag_y + 50.0),
                y(flag_y + 50.0),
                y(flag_y + 40.0),
                flag_x + 25.0,
                y(flag_y + 45.0)
            );
            let at: Vec<String> = frames
                .iter()
                .map(|f| {
                    format!(
                        "{:.1},{:.1}",
                        (f.state[0] - min_position) * scale,
                        y(clearance + hill(f.state[0]) * scale)
                    )
                })
                .collect();
            let tilt: Vec<String> =
                frames.iter().map(|f| format!("{:.2}", -(3.0 * f.state[0]).cos().to_degrees())).collect();
            let _ = writeln!(s, "<g>{}<g>{}", animation("translate", at), animation("rotate", tilt));
            let _ = writeln!(
                s,
                r##"<rect x="{:.1}" y="{:.1}" width="{car_w}" height="{car_h}" fill="black"/><circle cx="{:.1}" r="{:.1}" fill="#808080"/><circle cx="{:.1}" r="{:.1}" fill="#808080"/></g></g>"##,
                -car_w / 2.0,
                -car_h,
                car_w / 4.0,
                car_h / 2.5,
                -car_w / 4.0,
                car_h / 2.5
            );
        }
    }
    s.push_str("</g>\n");
    // The caption: one line per frame in a column that moves up a line per step.
    let line = CAPTION - TITLE;
    let slide: Vec<String> = (0..frames.len()).map(|i| format!("0,{:.0}", -(i as f64) * line)).collect();
    let _ = writeln!(
        s,
        r##"<rect width="{width:.0}" height="{CAPTION}" fill="#f4f4f4"/><text x="8" y="15" font-weight="bold">{}</text>"##,
        escape(title)
    );
    let _ = writeln!(
        s,
        r#"<svg x="0" y="{TITLE}" width="{width:.0}" height="{line}"><g>{}"#,
        animation("translate", slide)
    );
    let limit = frames.last().map_or(0, |f| f.step);
    for (i, f) in frames.iter().enumerate() {
        let _ = writeln!(
            s,
            r#"<text x="8" y="{:.0}">step {}/{limit} · {} · return {}</text>"#,
            18.0 + i as f64 * line,
            f.step,
            escape(&action_text(spec.actions, f.action)),
            crate::vecmath::fixed(f.ret, 2)
        );
    }
    s.push_str("</g></svg>\n</svg>\n");
    Ok(s)
}

/// An action as a number (a discrete one as its index), as the environments convert it.
fn action_value(action: Action) -> f64 {
    f64::try_from(action).unwrap_or(f64::NAN)
}

fn action_text(actions: ActionSpace, action: Action) -> String {
    match (actions, action) {
        (ActionSpace::Discrete(names), Action::Discrete(a)) => {
            format!("action {a} ({})", names.get(a as usize).copied().unwrap_or("?"))
        }
        (_, action) => format!("action {:.3}", action_value(action)),
    }
}

/// Text made safe inside XML (SVG, HTML) elements and attributes.
pub(crate) fn escape(text: &str) -> String {
    text.replace('&', "&amp;").replace('<', "&lt;").replace('>', "&gt;").replace('"', "&quot;")
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::env::TaskSpec;

    fn frames(state: &[f64], n: u32) -> Vec<Frame> {
        (1..=n)
            .map(|step| Frame { step, state: state.to_vec(), action: Action::Discrete(1), ret: step as f64 })
            .collect()
    }

    #[test]
    fn every_environment_draws_one_value_per_frame() {
        for &kind in EnvKind::ALL {
            let task = TaskSpec::new(kind, None, Vec::new()).unwrap();
            let state = vec![0.1; kind.state_names().len()];
            let svg = animate(task.env().unwrap(), &task.name(), &frames(&state, 7)).unwrap();
            assert!(svg.contains(r#"data-frames="7""#), "{kind}");
            for values in svg.split(r#"values=""#).skip(1) {
                let list = &values[..values.find('"').unwrap()];
                assert_eq!(list.split(';').count(), 7, "{kind}: {list}");
            }
            assert!(svg.contains("step 7/7"), "{kind}");
        }
    }

    #[test]
    fn a_state_of_the_wrong_size_or_no_frame_is_refused() {
        let task = TaskSpec::parse("cartpole:A").unwrap();
        let error = animate(task.env().unwrap(), "t", &frames(&[0.0, 0.0], 3)).unwrap_err();
        assert!(error.to_string().contains("cartpole state has 4 components"), "{error}");
        assert!(animate(task.env().unwrap(), "t", &[]).is_err());
    }
}
