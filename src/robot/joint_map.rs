//! Joint values given by name, as `bimanual fk` reads them: a JSON array of objects mapping
//! joint names to values (rad or m), unnamed joints 0. Parsed and checked here (not in the
//! CLI) so that the same rules hold for every caller and the fuzz harness reaches them.

use std::collections::HashMap;

use serde_json::Value;

use crate::robot::{KinematicChain, RobotError, RobotModel};
use crate::Real;

/// Why a joint map was refused.
#[derive(Debug, thiserror::Error)]
pub enum JointMapError {
    /// Not a JSON array of objects.
    #[error("expected a JSON array of {{\"joint\": value}} objects: {0}")]
    NotJointMaps(String),
    /// An element names an unknown joint or gives a non-finite value.
    #[error("element {element}: {source}")]
    Robot {
        /// The element's index in the array.
        element: usize,
        /// What is wrong.
        source: RobotError,
    },
    /// An element gives something other than a number, a value to a fixed joint, or a mimic
    /// follower a value its leader does not imply.
    #[error("element {element}: {message}")]
    Value {
        /// The element's index in the array.
        element: usize,
        /// What is wrong.
        message: String,
    },
}

/// The joint maps of a JSON text: an array of `{"joint": value}` objects.
///
/// # Errors
/// [`JointMapError::NotJointMaps`].
pub fn parse_joint_maps(text: &str) -> Result<Vec<HashMap<String, Value>>, JointMapError> {
    serde_json::from_str(text).map_err(|e| JointMapError::NotJointMaps(e.to_string()))
}

/// The chain's joint vector from the joint map `element` of an array: named joints must exist
/// and be finite numbers; a mimic follower may be named only with the value its leader implies.
///
/// # Errors
/// [`JointMapError::Robot`] or [`JointMapError::Value`], naming the element.
pub fn joint_vector(
    model: &RobotModel,
    chain: &KinematicChain,
    element: usize,
    map: &HashMap<String, Value>,
) -> Result<Vec<Real>, JointMapError> {
    let robot = |source| JointMapError::Robot { element, source };
    let value = |message| JointMapError::Value { element, message };
    let mut values = vec![0.0; model.joints.len()];
    let mut given = vec![false; model.joints.len()];
    for (name, v) in map {
        let j = model.joint(name).ok_or_else(|| {
            robot(RobotError::UnknownJoint {
                joint: name.clone(),
                known: model
                    .independent_joints()
                    .take(12)
                    .map(|j| model.joints[j].name.as_str())
                    .collect::<Vec<_>>()
                    .join(", "),
            })
        })?;
        let x = v
            .as_f64()
            .ok_or_else(|| value(format!("joint `{name}`: expected a number, got {v}")))?;
        if !x.is_finite() {
            return Err(robot(RobotError::NonFinite {
                joint: name.clone(),
                value: x,
            }));
        }
        if !model.joints[j].kind.is_movable() {
            return Err(value(format!(
                "joint `{name}` is {} and takes no value",
                model.joints[j].urdf_type
            )));
        }
        values[j] = x;
        given[j] = true;
    }
    for (j, jd) in model.joints.iter().enumerate() {
        if given[j] && jd.mimic.is_some() {
            if let Some((leader, m, o)) = model.resolve_mimic(j) {
                let implied = m * values[leader] + o;
                // Tolerance: a value printed by another tool with ~15 significant digits.
                if (implied - values[j]).abs() > 1e-9 * (1.0 + implied.abs()) {
                    return Err(value(format!(
                        "joint `{}` mimics `{}`: it must be {implied} (= {m} × {} + {o}), not {}",
                        jd.name, model.joints[leader].name, values[leader], values[j]
                    )));
                }
            }
        }
    }
    Ok(chain.joints().iter().map(|j| values[j.model_index]).collect())
}
