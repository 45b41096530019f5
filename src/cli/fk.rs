//! `bimanual fk`: the kinematic consistency interface, for checking this crate against other
//! tools.

use std::io::Write;
use std::path::PathBuf;
use std::process::ExitCode;

use bimanual::robot::{joint_vector, parse_joint_maps, JointMapError, KinematicChain, RobotModel};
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
    let refused = |e: JointMapError| match e {
        JointMapError::Robot { source, .. } => CliError::Robot(source),
        other => input(other.to_string()),
    };
    let maps = parse_joint_maps(&text).map_err(refused)?;
    let root = model.links[model.root].name.clone();
    let base = a.base.clone().unwrap_or(root);
    let chain = KinematicChain::new(&model, &base, &a.tip, |_| 0.0)?.relative_to_base();
    let mut state = chain.state();
    let mut out = Vec::with_capacity(maps.len());
    for (n, map) in maps.iter().enumerate() {
        let q = joint_vector(&model, &chain, n, map).map_err(refused)?;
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
