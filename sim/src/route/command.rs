//! High-level navigation commands.

use serde::{Deserialize, Serialize};

/// A turn command is given this far before the junction: CARLA's planner
/// issues it within 4 nodes of the next intersection (4 × 8.215 m).
pub const TURN_LOOKAHEAD_M: f64 = 4.0 * 8.215;

/// REACH_GOAL is given within one planner node of the goal, as CARLA's
/// `is_at_goal` compares node cells.
pub const REACH_GOAL_M: f64 = 8.215;

/// What the route asks the driver to do next. The discriminants are
/// CARLA 0.8.4's, as written to datasets.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[repr(u8)]
pub enum Command {
    /// The goal is here.
    ReachGoal = 0,
    /// Follow the lane.
    LaneFollow = 2,
    /// Turn left at the next junction.
    Left = 3,
    /// Turn right at the next junction.
    Right = 4,
    /// Go straight through the next junction.
    Straight = 5,
}

impl Command {
    /// CARLA's number for the command.
    pub fn code(self) -> u8 {
        self as u8
    }

    /// The command with CARLA's number `code`.
    pub fn from_code(code: u8) -> Option<Self> {
        Some(match code {
            0 => Self::ReachGoal,
            2 => Self::LaneFollow,
            3 => Self::Left,
            4 => Self::Right,
            5 => Self::Straight,
            _ => return None,
        })
    }

    /// Upper-case name as CARLA's planner spells it.
    pub fn name(self) -> &'static str {
        match self {
            Self::ReachGoal => "REACH_GOAL",
            Self::LaneFollow => "LANE_FOLLOW",
            Self::Left => "LEFT",
            Self::Right => "RIGHT",
            Self::Straight => "STRAIGHT",
        }
    }
}

impl std::fmt::Display for Command {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}
