//! The simulated lift platform: a state machine over stowed, deploying, at ground, raising, at
//! floor, lowering, stowing and halted, with travel times, and the dock lock that engages when
//! the chair arrives docked with speed.

use crate::engine::links::{LiftCommand, LiftPosition, LiftRefusal, LiftStatus};

/// Time to unfold and lower, or to fold, the platform, seconds.
const FOLD_TIME_S: f64 = 6.0;
/// Time to travel between the ground and the vehicle floor, seconds.
const TRAVEL_TIME_S: f64 = 8.0;

/// The simulated lift.
#[derive(Debug, Clone, PartialEq)]
pub struct SimLift {
    position: LiftPosition,
    /// 0 at the ground, 1 at the vehicle floor.
    height_fraction: f64,
    /// Progress of the current fold or unfold, 0..1.
    fold_progress: f64,
    pub lock_engaged: bool,
}

impl SimLift {
    /// A platform deployed at the ground, ready for docking.
    pub fn at_ground() -> Self {
        Self {
            position: LiftPosition::AtGround,
            height_fraction: 0.0,
            fold_progress: 0.0,
            lock_engaged: false,
        }
    }

    pub fn status(&self) -> LiftStatus {
        LiftStatus {
            position: self.position,
            height_fraction: self.height_fraction,
            lock_engaged: self.lock_engaged,
        }
    }

    /// Starts a motion. The lift's own controller accepts only moves that make sense from where it
    /// is (the engine's interlocks decide whether the chair allows them); refusals come back.
    pub fn command(&mut self, command: LiftCommand) -> Result<(), LiftRefusal> {
        use LiftPosition::*;
        let next = match (command, self.position) {
            (LiftCommand::Stop, Deploying | Raising | Lowering | Stowing) => Halted,
            (LiftCommand::Stop, position) => position,
            (LiftCommand::Deploy, Stowed) => Deploying,
            (LiftCommand::Raise, AtGround | Halted) => Raising,
            (LiftCommand::Lower, AtFloor | Halted) => Lowering,
            (LiftCommand::Stow, AtFloor) => Stowing,
            _ => return Err(LiftRefusal::WrongPosition),
        };
        if matches!(next, Deploying | Stowing) {
            self.fold_progress = 0.0;
        }
        self.position = next;
        Ok(())
    }

    /// Advances the motion by `dt_s`.
    pub fn advance(&mut self, dt_s: f64) {
        use LiftPosition::*;
        match self.position {
            Deploying | Stowing => {
                self.fold_progress += dt_s / FOLD_TIME_S;
                if self.fold_progress >= 1.0 {
                    self.position = if self.position == Deploying {
                        AtGround
                    } else {
                        Stowed
                    };
                }
            }
            Raising => {
                self.height_fraction = (self.height_fraction + dt_s / TRAVEL_TIME_S).min(1.0);
                if self.height_fraction >= 1.0 {
                    self.position = AtFloor;
                }
            }
            Lowering => {
                self.height_fraction = (self.height_fraction - dt_s / TRAVEL_TIME_S).max(0.0);
                if self.height_fraction <= 0.0 {
                    self.position = AtGround;
                }
            }
            _ => {}
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_lift_raises_then_stows_in_its_travel_times() {
        let mut lift = SimLift::at_ground();
        lift.command(LiftCommand::Raise).unwrap();
        for _ in 0..(8 * 15 + 1) {
            lift.advance(1.0 / 15.0);
        }
        assert_eq!(lift.status().position, LiftPosition::AtFloor);
        lift.command(LiftCommand::Stow).unwrap();
        for _ in 0..(6 * 15 + 1) {
            lift.advance(1.0 / 15.0);
        }
        assert_eq!(lift.status().position, LiftPosition::Stowed);
    }

    #[test]
    fn stop_halts_a_motion_and_nonsense_is_refused() {
        let mut lift = SimLift::at_ground();
        assert!(lift.command(LiftCommand::Stow).is_err());
        lift.command(LiftCommand::Raise).unwrap();
        lift.advance(1.0);
        lift.command(LiftCommand::Stop).unwrap();
        let height = lift.status().height_fraction;
        lift.advance(1.0);
        assert_eq!(lift.status().position, LiftPosition::Halted);
        assert_eq!(lift.status().height_fraction, height);
    }
}
