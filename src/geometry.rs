//! Obstacle surfaces as triangles, from the same parry shapes the collision layer tests against (for drawing them).

use parry3d_f64::shape::Shape;

/// Vertices and the triangles that index them.
pub type Triangles = (Vec<[f64; 3]>, Vec<[u32; 3]>);

/// Vertices (in the shape's own frame) and triangles of a convex polyhedron or a triangle mesh;
/// `None` for the shapes that have a primitive of their own (half-space, cuboid, ball).
pub fn triangles(shape: &dyn Shape) -> Option<Triangles> {
    if let Some(c) = shape.as_convex_polyhedron() {
        let (v, t) = c.to_trimesh();
        return Some((v.iter().map(|p| p.to_array()).collect(), t));
    }
    shape.as_trimesh().map(|m| (m.vertices().iter().map(|p| p.to_array()).collect(), m.indices().to_vec()))
}
