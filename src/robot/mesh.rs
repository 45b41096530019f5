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
            let reader =
                stl_io::create_stl_reader(&mut f).map_err(|e| MeshError::Malformed(e.to_string()))?;
            // Indexed here rather than by stl_io's `read_stl`, which does the same (each corner's
            // bit pattern mapped to its first occurrence) with std's SipHash: about a tenth of
            // the CPU samples of a TALOS-with-meshes job (perf), for its collision hulls and its
            // replay page's visual meshes. Lookups only: the map is never iterated.
            let mut index: rustc_hash::FxHashMap<[u32; 3], u32> = rustc_hash::FxHashMap::default();
            let mut mesh = TriangleMesh::default();
            for t in reader {
                let t = t.map_err(|e| MeshError::Malformed(e.to_string()))?;
                let mut corners = [0u32; 3];
                for (corner, v) in corners.iter_mut().zip(&t.vertices) {
                    let next = u32::try_from(mesh.vertices.len()).map_err(|_| MeshError::TooLarge)?;
                    *corner = *index.entry(v.0.map(f32::to_bits)).or_insert_with(|| {
                        mesh.vertices.push(v.0.map(Real::from));
                        next
                    });
                }
                mesh.triangles.push(corners);
            }
            mesh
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

#[cfg(test)]
mod tests {
    use super::*;

    /// A binary STL of a tetrahedron's four triangles (twelve corners, four distinct) read
    /// here gives exactly what stl_io's own indexing (`read_stl`, the second method) gives:
    /// the same vertices in the same order and the same triangles.
    #[test]
    fn stl_corners_are_indexed_as_stl_io_indexes_them() {
        let p = [
            [0.0f32, 0.0, 0.0],
            [1.0, 0.0, 0.0],
            [0.0, 1.0, 0.0],
            [0.0, 0.0, 1.0],
        ];
        let faces = [[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]];
        let triangles: Vec<stl_io::Triangle> = faces
            .iter()
            .map(|f| stl_io::Triangle {
                normal: stl_io::Normal::new([0.0, 0.0, 0.0]),
                vertices: f.map(|i| stl_io::Vertex::new(p[i])),
            })
            .collect();
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("tetra.STL");
        let mut f = std::fs::File::create(&path).unwrap();
        stl_io::write_stl(&mut f, triangles.iter()).unwrap();
        drop(f);
        let ours = read_mesh(&path).unwrap();
        let theirs = stl_io::read_stl(&mut std::fs::File::open(&path).unwrap()).unwrap();
        let vertices: Vec<[Real; 3]> = theirs.vertices.iter().map(|v| v.0.map(Real::from)).collect();
        let faces: Vec<[u32; 3]> = theirs
            .faces
            .iter()
            .map(|t| t.vertices.map(|i| i as u32))
            .collect();
        assert_eq!(ours.vertices.len(), 4);
        assert_eq!(ours.vertices, vertices);
        assert_eq!(ours.triangles, faces);
    }
}
