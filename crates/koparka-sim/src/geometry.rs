//! Obstacle surfaces as triangles, from the same parry shapes the collision layer tests against (for drawing them).

use parry3d_f64::shape::Shape;

pub use koparka_model::Triangles;

/// Each triangle whose winding disagrees with most of its neighbours': consistently wound
/// neighbours run their shared edge in opposite directions, so a shared edge run the same way
/// by both is a disagreement. Such a mesh has no one outside, and its signed gap is wrong
/// somewhere; the face turned over is the one that disagrees with most of its neighbours.
pub fn misoriented(triangles: &[[u32; 3]]) -> Vec<bool> {
    use std::collections::HashMap;
    let mut edges: HashMap<(u32, u32), Vec<(usize, bool)>> = HashMap::new();
    for (t, tri) in triangles.iter().enumerate() {
        for k in 0..3 {
            let (a, b) = (tri[k], tri[(k + 1) % 3]);
            edges.entry((a.min(b), a.max(b))).or_default().push((t, a < b));
        }
    }
    let (mut shared, mut against) = (vec![0u32; triangles.len()], vec![0u32; triangles.len()]);
    for faces in edges.values() {
        for (i, &(t, up)) in faces.iter().enumerate() {
            for (j, &(_, other)) in faces.iter().enumerate() {
                if i != j {
                    shared[t] += 1;
                    against[t] += u32::from(up == other);
                }
            }
        }
    }
    (0..triangles.len()).map(|t| 2 * against[t] > shared[t]).collect()
}

/// Vertices (in the shape's own frame) and triangles of a convex polyhedron or a triangle mesh;
/// `None` for the shapes that have a primitive of their own (half-space, cuboid, ball).
pub fn triangles(shape: &dyn Shape) -> Option<Triangles> {
    if let Some(c) = shape.as_convex_polyhedron() {
        let (v, t) = c.to_trimesh();
        return Some((v.iter().map(|p| p.to_array()).collect(), t));
    }
    shape.as_trimesh().map(|m| (m.vertices().iter().map(|p| p.to_array()).collect(), m.indices().to_vec()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_face_wound_against_its_neighbours_is_found() {
        // A tetrahedron wound outwards, then with one face turned over.
        let good = [[0, 2, 1], [0, 1, 3], [1, 2, 3], [0, 3, 2]];
        assert_eq!(misoriented(&good), [false; 4]);
        let mut flipped = good;
        flipped[2] = [1, 3, 2];
        // The turned face alone: its three neighbours agree with each other, two to one.
        assert_eq!(misoriented(&flipped), [false, false, true, false]);
        // An open strip (the trench's surface) wound consistently has nothing to flag.
        assert_eq!(misoriented(&[[0, 1, 3], [0, 3, 2], [2, 3, 5], [2, 5, 4]]), [false; 4]);
    }
}
