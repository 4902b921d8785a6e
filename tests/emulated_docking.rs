//! Full simulated dockings with the vehicle's real serial links in the loop: the engine talks to
//! the chair emulator and the lift emulator over pseudo-terminal pairs (the protocol, the serial
//! links' health, both emulators' watchdogs and interlocks), the camera renders the chair where
//! the chair emulator drove it. Real time: each docking takes as long as on the vehicle, and
//! the tests take turns, building their renderer and views inside their turn too (on a shared
//! two-core machine, other work during a real-time docking tests the scheduler, and a late
//! frame rightly stops the chair).
// Test code: a broken set-up should panic with its message.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use atrs::calib::Calibration;
use atrs::control::{Command, DockingState};
use atrs::engine::links::LiftPosition;
use atrs::engine::{
    DriveMode, Engine, EngineCommand, OverrunPolicy, SimCommand, StopReason, Telemetry,
};
use atrs::sim::emulated::{EmulatedConfig, emulated_site};
use atrs::study::simulate::{
    DockingConditions, DockingOutcome, SimulationKit, SiteLinks, run_docking, start_docking,
};
use std::sync::{Mutex, MutexGuard, PoisonError};

/// Steps (15 Hz) a docking may take: a minute of real time.
const MAX_DOCKING_STEPS: usize = 900;
/// Steps for the lift's report of the lock to arrive after docking.
const LOCK_REPORT_STEPS: usize = 8;

/// Held by the running real-time test.
static ONE_AT_A_TIME: Mutex<()> = Mutex::new(());

fn take_turn() -> MutexGuard<'static, ()> {
    ONE_AT_A_TIME.lock().unwrap_or_else(PoisonError::into_inner)
}

/// Frames this many periods old still count as fresh here. These tests check the serial links,
/// the emulators and the dock, not the host's scheduler; real-time frames on a shared two-core
/// machine can be a stall late, and the stale-frame watchdog has its own test (tests/engine.rs).
const STALL_TOLERANT_FRAME_PERIODS: f64 = 15.0;

fn engine_on_emulators(kit: &SimulationKit) -> Engine {
    let site = EmulatedConfig {
        seed: 7,
        lux_klux: 40.0,
        chair: kit.calib.site.handoff_pose,
        full_frames: false,
    };
    let outside = emulated_site(&kit.calib, kit.renderer.clone(), site).expect("pseudo-terminals");
    Engine::with_views(&kit.calib, kit.engine, outside, kit.views.clone())
}

/// The study's kit; its engines count overruns instead of stopping on them (as every simulated
/// run does) and tolerate late frames.
fn kit() -> SimulationKit {
    let mut kit = SimulationKit::new(&Calibration::nominal().unwrap());
    assert_eq!(kit.engine.overrun, OverrunPolicy::Count);
    kit.engine.stale_frame_periods = STALL_TOLERANT_FRAME_PERIODS;
    kit
}

#[test]
fn a_docking_over_the_serial_links_ends_docked_and_locked_with_no_false_pose() {
    let _turn = take_turn();
    let kit = kit();
    let run = run_docking(&kit, SiteLinks::Serial, 3, 0, &DockingConditions::at(20.0));
    assert_eq!(run.outcome, DockingOutcome::Docked, "{run:?}");
    assert_eq!(run.false_poses, 0);
    assert!(run.frames > 30, "a real docking took {} frames", run.frames);
}

#[test]
fn after_docking_over_serial_the_lift_controller_accepts_raise_and_reports_it() {
    let _turn = take_turn();
    let kit = kit();
    let mut engine = engine_on_emulators(&kit);
    start_docking(&mut engine).expect("docking was accepted");
    let docked = (0..MAX_DOCKING_STEPS)
        .map(|_| engine.step().telemetry)
        .find(|t| t.docking == DockingState::Docked);
    assert!(docked.is_some(), "docked within a minute");
    // The lock's report comes with the controller's next status, at most 0.1 s apart.
    let locked = (0..LOCK_REPORT_STEPS).any(|_| engine.step().telemetry.lift.lock_engaged);
    assert!(locked, "the lock sensor reports over serial");
    engine.handle(EngineCommand::Lift(atrs::engine::links::LiftCommand::Raise));
    let raising = (0..15)
        .map(|_| engine.step().telemetry)
        .find(|t| t.lift.position == LiftPosition::Raising);
    let raising = raising.expect("the controller reported raising");
    assert_eq!(raising.refusal, None);
    assert_eq!(raising.command, Command::STOP, "the chair stays still");
}

#[test]
fn an_rf_dropout_stops_the_emulated_chair_and_the_engine_says_why() {
    let _turn = take_turn();
    let kit = kit();
    let mut engine = engine_on_emulators(&kit);
    start_docking(&mut engine).expect("docking was accepted");
    for _ in 0..20 {
        let moving = engine.step().telemetry;
        assert_eq!(moving.mode, DriveMode::Dock, "{}", moving.status);
    }
    engine.handle(EngineCommand::Sim(SimCommand::DropLink(true)));
    // The engine's watchdog: 0.5 s of silence is 7.5 periods; the stop must come by the 9th.
    let steps: Vec<Telemetry> = (0..12).map(|_| engine.step().telemetry).collect();
    let stopped_at = steps
        .iter()
        .position(|t| t.mode == DriveMode::Stopped)
        .expect("the engine stopped");
    assert!(stopped_at < 9, "stopped after {} periods", stopped_at + 1);
    assert!(matches!(
        steps[stopped_at].safe_stop,
        Some(StopReason::ChairLinkSilent { .. })
    ));
    // The chair's own watchdog stopped it already (0.3 s without a command): it stays put.
    let pose = |t: &Telemetry| t.true_pose.expect("the emulated site knows the truth");
    let still = pose(&steps[10]);
    let later = pose(&engine.step().telemetry);
    assert!(still.distance_m(&later) < 1e-9, "{still:?} -> {later:?}");
}
