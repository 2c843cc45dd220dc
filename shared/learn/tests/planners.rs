//! The learned adapters behind the core's seams, on the demo maze start state with the published
//! weights: the batched adapter path must reproduce the authors' outputs (golden.json), and whole
//! planning steps must run.

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use std::path::PathBuf;
use std::sync::Arc;
use vantage_core::builtin::demo_maze;
use vantage_core::encoding::LocalMap;
use vantage_core::motion::{MotionModel, RobotProfile};
use vantage_core::planner::{
    Candidate, GainEvaluator, LocalPlanner, PlanContext, RaycastGain, SamplingPlanner,
    UniformSampler,
};
use vantage_core::sensor::{Sensor, SensorModel};
use vantage_core::sim::{Robot, SegmentCheck};
use vantage_learn::planners::{ImitationSampler, ModelGain};
use vantage_learn::{LearnedModel, ModelKind};

fn published(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../models/published")
        .join(name)
}

fn golden() -> serde_json::Value {
    let p = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../tests/fixtures/reference/demo_maze/golden.json");
    serde_json::from_str(
        &std::fs::read_to_string(&p).unwrap_or_else(|e| panic!("{}: {e}", p.display())),
    )
    .expect("golden.json is JSON")
}

fn start_robot() -> Robot {
    let (world, start) = demo_maze().expect("demo maze");
    let p = RobotProfile::paper();
    Robot::start(
        &world,
        start,
        Sensor::new(p.fov_deg, p.range_m, 0.2, SensorModel::PaperSampled),
        MotionModel::for_resolution(&p, 0.2),
        SegmentCheck::PaperSampled,
        2.0,
    )
}

#[test]
fn gain_adapters_reproduce_the_published_outputs_in_one_batch() {
    let robot = start_robot();
    let local = LocalMap::crop(&robot.observed, &robot.pose, 50);
    let ctx = PlanContext {
        observed: &robot.observed,
        free_space: &robot.observed,
        local: &local,
        pose: robot.pose,
        sensor: &robot.sensor,
        motion: &robot.motion,
        segment_check: SegmentCheck::PaperSampled,
        half_extent_vox: 25,
    };
    let g = golden();
    let poses = g["poses"].as_array().unwrap();
    assert!(!poses.is_empty(), "golden.json has no poses");
    let candidates: Vec<Candidate> = poses
        .iter()
        .map(|p| {
            Candidate::new(
                p["x"].as_f64().unwrap(),
                p["y"].as_f64().unwrap(),
                p["yaw"].as_f64().unwrap(),
            )
        })
        .collect();
    for (file, kind, key) in [
        (
            "gain_estimator.onnx",
            ModelKind::GainMlp,
            "gain_estimator_out",
        ),
        ("cnn_gain_estimator.onnx", ModelKind::GainCnn, "cnn_out"),
    ] {
        let model = Arc::new(LearnedModel::load(&published(file), kind).unwrap());
        let mut gain = ModelGain::new(file, model).unwrap();
        let mut out = Vec::new();
        gain.evaluate(&ctx, &candidates, &mut out).unwrap();
        assert_eq!(
            (out.len(), candidates.len()),
            (poses.len(), poses.len()),
            "{file}: one gain per golden pose"
        );
        for (p, got) in poses.iter().zip(&out) {
            let want = p[key].as_f64().unwrap();
            assert!(
                (got - want).abs() <= 1e-4 * want.abs().max(1.0),
                "{file}: {got} vs {want}"
            );
        }
    }
}

#[test]
fn learned_planners_plan_steps_and_refuse_the_wrong_model() {
    let robot = start_robot();
    let local = LocalMap::crop(&robot.observed, &robot.pose, 50);
    let ctx = PlanContext {
        observed: &robot.observed,
        free_space: &robot.observed,
        local: &local,
        pose: robot.pose,
        sensor: &robot.sensor,
        motion: &robot.motion,
        segment_check: SegmentCheck::PaperSampled,
        half_extent_vox: 25,
    };
    let g = Arc::new(
        LearnedModel::load(&published("gain_estimator.onnx"), ModelKind::GainMlp).unwrap(),
    );
    let mut uniform_g = SamplingPlanner::new(
        "uniform-g",
        Box::new(UniformSampler),
        Box::new(ModelGain::new("g", g.clone()).unwrap()),
        10,
        10_000,
    );
    let plan = uniform_g
        .plan(&ctx, &mut ChaCha8Rng::seed_from_u64(1))
        .unwrap()
        .unwrap();
    assert_eq!(plan.candidates.len(), 10);
    assert!(plan.candidates.iter().all(|c| c.gain.is_finite()));
    let r =
        Arc::new(LearnedModel::load(&published("regression.onnx"), ModelKind::Imitation).unwrap());
    let mut imitation = SamplingPlanner::new(
        "imitation",
        Box::new(ImitationSampler::new("r", r.clone()).unwrap()),
        Box::new(RaycastGain::default()),
        1,
        1,
    );
    // Golden: regression(Y) = (0.4509, −0.0403, −0.0880): a tiny feasible move.
    let plan = imitation
        .plan(&ctx, &mut ChaCha8Rng::seed_from_u64(1))
        .unwrap()
        .unwrap();
    assert!((plan.chosen.candidate.offset_vox.x - 0.450930).abs() < 1e-4);
    assert_eq!(plan.tries, 1);
    // A G model is not an imitation model, and an imitation model is not a gain model.
    assert!(ImitationSampler::new("x", g).is_err());
    assert!(ModelGain::new("x", r)
        .err()
        .expect("refused")
        .to_string()
        .contains("not a gain model"));
}

#[test]
fn a_model_is_never_fed_a_situation_other_than_the_one_it_was_trained_in() {
    // The published models were trained at 0.2 m with a 50-cell L_t and a 90° / 5 m camera. A
    // TurtleBot3 Burger at 0.2 m has a 36-cell L_t and a 360° / 3.5 m lidar: the condition would
    // still pool to 200 values, silently meaning something else. Refused, naming what differs.
    let (world, start) = demo_maze().expect("demo maze");
    let burger = RobotProfile::turtlebot3_burger();
    let res = world.truth.resolution_m();
    let robot = Robot::start(
        &world,
        start,
        Sensor::new(
            burger.fov_deg,
            burger.range_m,
            res,
            SensorModel::ExactTraversal,
        ),
        MotionModel::for_resolution(&burger, res),
        SegmentCheck::ExactTraversal,
        2.0,
    );
    let cells = vantage_core::episode::local_map_cells(&burger, res);
    let local = LocalMap::crop(&robot.observed, &robot.pose, cells);
    let ctx = PlanContext {
        observed: &robot.observed,
        free_space: &robot.observed,
        local: &local,
        pose: robot.pose,
        sensor: &robot.sensor,
        motion: &robot.motion,
        segment_check: SegmentCheck::ExactTraversal,
        half_extent_vox: (cells / 2) as i64,
    };
    let g = Arc::new(
        LearnedModel::load(&published("gain_estimator.onnx"), ModelKind::GainMlp).unwrap(),
    );
    let mut gain = ModelGain::new("g", g).unwrap();
    let err = gain
        .evaluate(&ctx, &[Candidate::new(1.0, 0.0, 0.0)], &mut Vec::new())
        .expect_err("a 360° lidar's situation is not the model's");
    let text = err.to_string();
    assert!(
        text.contains("90° sensor of 5 m, not 360° of 3.5 m"),
        "{text}"
    );
    assert!(text.contains("a 50×50 local map, not 36×36"), "{text}");
    let r =
        Arc::new(LearnedModel::load(&published("regression.onnx"), ModelKind::Imitation).unwrap());
    let mut imitation = ImitationSampler::new("r", r).unwrap();
    use vantage_core::planner::Sampler;
    let err = imitation
        .propose(&ctx, 1, &mut ChaCha8Rng::seed_from_u64(1), &mut Vec::new())
        .expect_err("refused");
    assert!(err.to_string().contains("not 36×36"), "{err}");
    let cnn = Arc::new(
        LearnedModel::load(&published("cnn_gain_estimator.onnx"), ModelKind::GainCnn).unwrap(),
    );
    let err = ModelGain::new("cnn", cnn)
        .unwrap()
        .evaluate(&ctx, &[Candidate::new(1.0, 0.0, 0.0)], &mut Vec::new())
        .expect_err("refused");
    assert!(err.to_string().contains("360° of 3.5 m"), "{err}");
}
