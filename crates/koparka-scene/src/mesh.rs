//! Triangle meshes from OBJ (vertices and faces) and STL (ASCII or binary) files next to the scene.

use std::collections::HashMap;
use std::path::Path;

/// Vertices and triangles, indices into the vertices.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Mesh {
    pub vertices: Vec<[f64; 3]>,
    pub triangles: Vec<[u32; 3]>,
}

/// The mesh formats read, by extension.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Format {
    Obj,
    Stl,
}

/// The format `name`'s extension says (either case), checked before the file is read.
pub fn format(name: &Path) -> Result<Format, String> {
    match name.extension().and_then(|e| e.to_str()).map(str::to_ascii_lowercase).as_deref() {
        Some("obj") => Ok(Format::Obj),
        Some("stl") => Ok(Format::Stl),
        _ => Err("a mesh file must end in .obj or .stl".to_string()),
    }
}

/// Parses a file's bytes as OBJ or STL by the extension of `name`; errors name the file and,
/// where it helps, the line.
pub fn parse(name: &Path, bytes: &[u8]) -> Result<Mesh, String> {
    let shown = name.display();
    let mesh = match format(name).map_err(|e| format!("{shown}: {e}"))? {
        Format::Obj => obj(std::str::from_utf8(bytes).map_err(|_| format!("{shown}: an OBJ file must be text (UTF-8)"))?),
        Format::Stl => stl(bytes),
    }
    .map_err(|e| format!("{shown}: {e}"))?;
    if mesh.triangles.is_empty() {
        return Err(format!("{shown}: the mesh has no triangles"));
    }
    Ok(mesh)
}

fn obj(text: &str) -> Result<Mesh, String> {
    let mut mesh = Mesh::default();
    for (n, line) in text.lines().enumerate() {
        let at = |msg: String| format!("line {}: {msg}", n + 1);
        let mut words = line.split_whitespace();
        match words.next() {
            Some("v") => {
                let xyz: Vec<f64> =
                    words.take(3).map(str::parse).collect::<Result<_, _>>().map_err(|_| at("a vertex needs three numbers".into()))?;
                match xyz[..] {
                    [x, y, z] if xyz.iter().all(|v| v.is_finite()) => mesh.vertices.push([x, y, z]),
                    _ => return Err(at("a vertex needs three finite numbers".into())),
                }
            }
            Some("f") => {
                let count = mesh.vertices.len() as i64;
                let corners: Vec<u32> = words
                    .map(|w| {
                        // `v`, `v/vt`, `v//vn` or `v/vt/vn`; negative indices count back from the last vertex.
                        let i: i64 = w.split('/').next().unwrap_or("").parse().map_err(|_| at(format!("`{w}` is not a vertex index")))?;
                        let i = if i < 0 { count + i } else { i - 1 };
                        if (0..count).contains(&i) { Ok(i as u32) } else { Err(at(format!("vertex {w} does not exist ({count} so far)"))) }
                    })
                    .collect::<Result<_, _>>()?;
                if corners.len() < 3 {
                    return Err(at("a face needs at least three vertices".into()));
                }
                for k in 1..corners.len() - 1 {
                    mesh.triangles.push([corners[0], corners[k], corners[k + 1]]);
                }
            }
            _ => {}
        }
    }
    Ok(mesh)
}

fn stl(bytes: &[u8]) -> Result<Mesh, String> {
    let binary_len = |n: u32| 84 + 50 * n as usize;
    let is_binary = bytes.len() >= 84 && binary_len(u32::from_le_bytes([bytes[80], bytes[81], bytes[82], bytes[83]])) == bytes.len();
    let mut corners = Vec::new();
    if is_binary {
        for tri in bytes[84..].chunks_exact(50) {
            for v in 0..3 {
                let at = 12 + 12 * v;
                let f =
                    |k: usize| f32::from_le_bytes([tri[at + 4 * k], tri[at + 4 * k + 1], tri[at + 4 * k + 2], tri[at + 4 * k + 3]]) as f64;
                corners.push([f(0), f(1), f(2)]);
            }
        }
    } else {
        let text = std::str::from_utf8(bytes)
            .map_err(|_| "neither a binary STL (its size does not match its triangle count) nor ASCII".to_string())?;
        if !text.trim_start().starts_with("solid") {
            return Err("an ASCII STL starts with `solid`; and the size does not match a binary STL".into());
        }
        for (n, line) in text.lines().enumerate() {
            let mut w = line.split_whitespace();
            if w.next() == Some("vertex") {
                let xyz: Vec<f64> =
                    w.map(str::parse).collect::<Result<_, _>>().map_err(|_| format!("line {}: a vertex needs three numbers", n + 1))?;
                match xyz[..] {
                    [x, y, z] => corners.push([x, y, z]),
                    _ => return Err(format!("line {}: a vertex needs three numbers", n + 1)),
                }
            }
        }
        if corners.len() % 3 != 0 {
            return Err(format!("{} vertices do not make whole triangles", corners.len()));
        }
    }
    if corners.iter().flatten().any(|v| !v.is_finite()) {
        return Err("the mesh has a non-finite coordinate".into());
    }
    // STL repeats shared corners; merge exact duplicates so the mesh is connected.
    let mut index: HashMap<[u64; 3], u32> = HashMap::new();
    let mut mesh = Mesh::default();
    let mut ids = Vec::with_capacity(corners.len());
    for c in &corners {
        let key = c.map(f64::to_bits);
        let id = *index.entry(key).or_insert_with(|| {
            mesh.vertices.push(*c);
            (mesh.vertices.len() - 1) as u32
        });
        ids.push(id);
    }
    mesh.triangles = ids.chunks_exact(3).map(|t| [t[0], t[1], t[2]]).collect();
    Ok(mesh)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn obj_faces_are_fanned_and_indices_checked() {
        let m = obj("v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nf 1 2/5 3//1 -1\n").unwrap();
        assert_eq!(m.triangles, vec![[0, 1, 2], [0, 2, 3]]);
        assert!(obj("v 0 0 0\nf 1 2 3\n").unwrap_err().contains("line 2"));
        assert!(obj("v 0 0\n").unwrap_err().contains("line 1"));
    }

    #[test]
    fn stl_ascii_and_binary_give_the_same_mesh() {
        let ascii = "solid t\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1 0 0\nvertex 0 1 0\nendloop\nendfacet\n\
                     facet normal 0 0 1\nouter loop\nvertex 1 0 0\nvertex 1 1 0\nvertex 0 1 0\nendloop\nendfacet\nendsolid t\n";
        let a = stl(ascii.as_bytes()).unwrap();
        let mut bin = vec![0u8; 80];
        bin.extend(2u32.to_le_bytes());
        for tri in [[[0.0f32, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]], [[1.0, 0.0, 0.0], [1.0, 1.0, 0.0], [0.0, 1.0, 0.0]]] {
            bin.extend([0u8; 12]);
            for v in tri {
                for c in v {
                    bin.extend(c.to_le_bytes());
                }
            }
            bin.extend([0u8; 2]);
        }
        let b = stl(&bin).unwrap();
        assert_eq!(a, b);
        assert_eq!(a.vertices.len(), 4);
        assert!(stl(&bin[..100]).is_err());
    }
}
