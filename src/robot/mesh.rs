//! Triangle meshes from disk: STL (binary or ASCII, by stl_io) and OBJ (by tobj), for the
//! collision shapes (their vertices) and the replay page (their triangles).

use std::path::Path;

use crate::Real;

/// A mesh's vertices and triangles (indices into the vertices).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct TriangleMesh {
    /// Vertex positions in the mesh file's frame and units.
    pub vertices: Vec<[Real; 3]>,
    /// Triangles, counter-clockwise as the file gives them.
    pub triangles: Vec<[u32; 3]>,
}

/// Why a mesh file could not be read.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum MeshError {
    /// Not STL or OBJ (by the file's extension).
    #[error("unsupported mesh format `.{extension}` (STL and OBJ are read)")]
    Unsupported {
        /// The extension, lower case.
        extension: String,
    },
    /// The file cannot be opened or read.
    #[error("{0}")]
    Io(#[from] std::io::Error),
    /// The STL or OBJ reader refused it.
    #[error("{0}")]
    Malformed(String),
    /// More vertices than 32-bit indices address.
    #[error("too many vertices")]
    TooLarge,
    /// A triangle names a vertex that is not there.
    #[error("a triangle names a vertex beyond the {vertices} vertices")]
    BadIndex {
        /// The vertices there are.
        vertices: usize,
    },
}

/// Reads an STL or OBJ file (by its extension, any case).
///
/// # Errors
/// The file cannot be read or parsed, holds an index beyond its vertices, or has another
/// extension; the message says which.
pub fn read_mesh(path: &Path) -> Result<TriangleMesh, MeshError> {
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .map(|e| e.to_ascii_lowercase())
        .unwrap_or_default();
    let mesh = match ext.as_str() {
        "stl" => {
            let mut f = std::fs::File::open(path)?;
            let stl = stl_io::read_stl(&mut f).map_err(|e| MeshError::Malformed(e.to_string()))?;
            let triangles = stl
                .faces
                .iter()
                .map(|f| {
                    let [a, b, c] = f.vertices;
                    let index = |i: usize| u32::try_from(i).map_err(|_| MeshError::TooLarge);
                    Ok([index(a)?, index(b)?, index(c)?])
                })
                .collect::<Result<_, MeshError>>()?;
            TriangleMesh {
                vertices: stl
                    .vertices
                    .iter()
                    .map(|v| [Real::from(v.0[0]), Real::from(v.0[1]), Real::from(v.0[2])])
                    .collect(),
                triangles,
            }
        }
        "obj" => {
            let options = tobj::LoadOptions {
                triangulate: true,
                single_index: true,
                ..tobj::LoadOptions::default()
            };
            let (models, _) =
                tobj::load_obj(path, &options).map_err(|e| MeshError::Malformed(e.to_string()))?;
            let mut mesh = TriangleMesh::default();
            for m in &models {
                let base = u32::try_from(mesh.vertices.len()).map_err(|_| MeshError::TooLarge)?;
                mesh.vertices.extend(
                    m.mesh
                        .positions
                        .chunks_exact(3)
                        .map(|p| [Real::from(p[0]), Real::from(p[1]), Real::from(p[2])]),
                );
                mesh.triangles.extend(
                    m.mesh
                        .indices
                        .chunks_exact(3)
                        .map(|t| [base + t[0], base + t[1], base + t[2]]),
                );
            }
            mesh
        }
        other => {
            return Err(MeshError::Unsupported {
                extension: other.to_string(),
            })
        }
    };
    let n = mesh.vertices.len();
    if mesh.triangles.iter().flatten().any(|&i| i as usize >= n) {
        return Err(MeshError::BadIndex { vertices: n });
    }
    Ok(mesh)
}
