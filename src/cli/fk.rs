//! `bimanual fk`: the kinematic consistency interface, for checking this crate against other
//! tools.

use std::collections::HashMap;
use std::io::Write;
use std::path::PathBuf;
use std::process::ExitCode;

use bimanual::robot::{KinematicChain, RobotError, RobotModel};
use bimanual::Real;
use serde_json::{json, Map, Value};

use super::CliError;

#[derive(Debug, clap::Args)]
pub(crate) struct FkArgs {
    /// The URDF file.
    #[arg(long)]
    urdf: PathBuf,
    /// The link whose pose is computed.
    #[arg(long)]
    tip: String,
    /// Express the pose (and Jacobian) in this link's frame instead of the URDF root's.
    #[arg(long)]
    base: Option<String>,
    /// A JSON array of objects mapping joint names to values (rad or m); unnamed joints are 0.
    #[arg(long)]
    joints: PathBuf,
    /// Also output the geometric Jacobian: per independent joint [vx, vy, vz, wx, wy, wz] of
    /// the tip origin, in the output frame's axes.
    #[arg(long)]
    jacobian: bool,
}

pub(crate) fn run(a: FkArgs) -> Result<ExitCode, CliError> {
    let model = RobotModel::from_file(&a.urdf)?;
    let text = std::fs::read_to_string(&a.joints).map_err(|source| CliError::Read {
        path: a.joints.clone(),
        source,
    })?;
    let input = |message: String| CliError::Input {
        path: a.joints.clone(),
        message,
    };
    let maps: Vec<HashMap<String, Value>> = serde_json::from_str(&text).map_err(|e| {
        input(format!(
            "expected a JSON array of {{\"joint\": value}} objects: {e}"
        ))
    })?;
    let root = model.links[model.root].name.clone();
    let base = a.base.clone().unwrap_or(root);
    let chain = KinematicChain::new(&model, &base, &a.tip, |_| 0.0)?.relative_to_base();
    let mut state = chain.state();
    let mut out = Vec::with_capacity(maps.len());
    for (n, map) in maps.iter().enumerate() {
        let q = joint_vector(&model, &chain, map).map_err(|e| match e {
            FkInputError::Robot(r) => CliError::Robot(r),
            FkInputError::Message(m) => input(format!("element {n}: {m}")),
        })?;
        chain.forward_with_jacobian(&q, &mut state)?;
        let pose = state.tip_pose();
        let p = pose.translation.vector;
        let r = pose.rotation.quaternion();
        let mut element = Map::new();
        element.insert("position".into(), json!([p.x, p.y, p.z]));
        element.insert("quaternion".into(), json!([r.w, r.i, r.j, r.k]));
        if a.jacobian {
            let mut jac = Map::new();
            for (i, j) in chain.joints().iter().enumerate() {
                let c = state.jacobian.column(i);
                jac.insert(j.name.clone(), json!([c[0], c[1], c[2], c[3], c[4], c[5]]));
            }
            element.insert("jacobian".into(), Value::Object(jac));
        }
        out.push(Value::Object(element));
    }
    let mut stdout = std::io::stdout().lock();
    serde_json::to_writer_pretty(&mut stdout, &out).map_err(std::io::Error::other)?;
    writeln!(stdout)?;
    Ok(ExitCode::SUCCESS)
}

enum FkInputError {
    Robot(RobotError),
    Message(String),
}

/// The chain's joint vector from one joint map: named joints must exist and be finite
/// numbers; a mimic follower may be named only with the value its leader implies.
fn joint_vector(
    model: &RobotModel,
    chain: &KinematicChain,
    map: &HashMap<String, Value>,
) -> Result<Vec<Real>, FkInputError> {
    let mut values = vec![0.0; model.joints.len()];
    let mut given = vec![false; model.joints.len()];
    for (name, v) in map {
        let j = model.joint(name).ok_or_else(|| {
            FkInputError::Robot(RobotError::UnknownJoint {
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
            .ok_or_else(|| FkInputError::Message(format!("joint `{name}`: expected a number, got {v}")))?;
        if !x.is_finite() {
            return Err(FkInputError::Robot(RobotError::NonFinite {
                joint: name.clone(),
                value: x,
            }));
        }
        if !model.joints[j].kind.is_movable() {
            return Err(FkInputError::Message(format!(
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
                    return Err(FkInputError::Message(format!(
                        "joint `{}` mimics `{}`: it must be {implied} (= {m} × {} + {o}), not {}",
                        jd.name, model.joints[leader].name, values[leader], values[j]
                    )));
                }
            }
        }
    }
    Ok(chain.joints().iter().map(|j| values[j.model_index]).collect())
}
