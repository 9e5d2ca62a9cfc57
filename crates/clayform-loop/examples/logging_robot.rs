//! The closed loop with a robot of your own: `LoggingRobot` prints every command it is sent and
//! delegates to the simulator (a real driver would talk to its arm instead). Run:
//!
//! ```sh
//! cargo build --release --workspace --examples && target/release/examples/logging_robot
//! ```
mod common;

use clayform_loop::observe::Oracle;
use clayform_loop::{LoopConfig, LoopGoal, Phase, ShapeLoop, World};
use clayform_robot::sim::SimWorld;
use clayform_robot::{Cameras, Capture, Executed, Grip, Robot};

/// A robot that logs what it is told, then lets the simulator do it.
struct LoggingRobot {
    inner: SimWorld,
}

impl Robot for LoggingRobot {
    fn execute(&mut self, grip: &Grip, index: usize) -> clayform_robot::Result<Executed> {
        println!(
            "robot: grip {index}: centre ({:.3}, {:.3}, {:.3}) m, rz {:.2} rad, close to {:.1} mm",
            grip.x,
            grip.y,
            grip.z,
            grip.rz,
            grip.l * 1e3
        );
        self.inner.execute(grip, index)
    }

    fn open(&mut self) -> clayform_robot::Result<()> {
        println!("robot: open");
        self.inner.open()
    }
}

impl Cameras for LoggingRobot {
    fn capture(&mut self) -> clayform_robot::Result<Capture> {
        self.inner.capture()
    }
}

// The simulator's truth scores the run and feeds the oracle observer; a real robot keeps the
// default (no simulator) and is scored on what its cameras see.
impl World for LoggingRobot {
    fn simulator(&self) -> Option<&SimWorld> {
        Some(&self.inner)
    }
}

fn main() -> anyhow::Result<()> {
    let common::Tabletop {
        spec,
        occgt,
        device,
        model,
    } = common::tabletop()?;

    let scene = spec.scene.clone();
    let goal = LoopGoal::resolve("T", &scene, spec.render.render.surface_cell)?;
    let config = LoopConfig {
        grips: 2,
        min_grips: 1,
        ..LoopConfig::new(spec.generate.clone())
    };
    let shape = ShapeLoop::new(config, &scene, &goal, &model, &device, &occgt);
    let sim = clayform_sim::Simulator::new(scene.clone());
    let mut robot = LoggingRobot {
        inner: SimWorld::new(sim, spec.renderer()?, 0),
    };
    let run = shape.run(&mut robot, &Oracle, &mut |p| {
        if let Phase::Planning(k) = p {
            println!("loop: planning grip {k}");
        }
    })?;
    println!(
        "{}: {} grips ({}); CD to the goal {:.2} → {:.2} mm",
        goal.name,
        run.records.len(),
        run.stop_reason,
        run.initial.cd * 1e3,
        run.last.cd * 1e3
    );
    Ok(())
}
