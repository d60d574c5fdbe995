//! Static stability (docs/model.md §10): the support polygon's tipping lines and the whole machine's mass centre's margin to each.

use koparka_model::SUPPORT_NAMES;

/// The tipping lines, the edges of the support polygon, in the order every output lists them:
/// each by its name and the two supports it joins (indices into [`SUPPORT_NAMES`]). Both
/// supports of one of these lifting at once is a pair lift-off.
pub const LINES: [(&str, [usize; 2]); 4] = [("front", [0, 1]), ("rear", [2, 3]), ("left", [0, 2]), ("right", [1, 3])];

/// The margin of the mass centre `centre` (world) to each tipping line of the polygon of the
/// support points `points` (world, in [`SUPPORT_NAMES`] order), in [`LINES`] order: the
/// horizontal distance from the ground projection of the line to the centre's, positive inside
/// the polygon (on the side of the four points' mean), negative outside.
pub fn margins(points: &[[f64; 3]; 4], centre: [f64; 3]) -> [f64; 4] {
    // The ground plane is y = 0: a projection keeps x and z.
    let mean = [0.25 * points.iter().map(|p| p[0]).sum::<f64>(), 0.25 * points.iter().map(|p| p[2]).sum::<f64>()];
    LINES.map(|(_, [i, j])| {
        let (p, q) = ([points[i][0], points[i][2]], [points[j][0], points[j][2]]);
        let e = [q[0] - p[0], q[1] - p[1]];
        let length = e[0].hypot(e[1]);
        if !(length > 0.0) {
            return f64::NAN;
        }
        // The signed distance from the line through p and q, positive on the mean's side.
        let side = |x: [f64; 2]| (e[0] * (x[1] - p[1]) - e[1] * (x[0] - p[0])) / length;
        let inward = if side(mean) < 0.0 { -1.0 } else { 1.0 };
        inward * side([centre[0], centre[2]])
    })
}

/// The smallest of `margins` and its line's index into [`LINES`].
pub fn smallest(margins: &[f64; 4]) -> (usize, f64) {
    margins.iter().copied().enumerate().fold((0, f64::INFINITY), |best, (i, m)| if m < best.1 { (i, m) } else { best })
}

/// A line's name, as the summary, the events and the recording give it.
pub fn line_name(i: usize) -> &'static str {
    LINES.get(i).map_or("?", |l| l.0)
}

/// The supports' names, for whoever lists a line's two ends.
pub fn ends(i: usize) -> Option<[&'static str; 2]> {
    LINES.get(i).map(|(_, [a, b])| [SUPPORT_NAMES[*a], SUPPORT_NAMES[*b]])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_centre_inside_a_rectangle_has_its_distance_to_each_side() {
        // The undercarriage's frame: front at +x, left at −z; a = 2.6, b = 2.4 on the ground.
        let (a, b) = (1.3, 1.2);
        let points = [[a, 0.0, -b], [a, 0.0, b], [-a, 0.0, -b], [-a, 0.0, b]];
        let m = margins(&points, [0.3, 5.0, -1.0]);
        let want = [1.0, 1.6, 0.2, 2.2];
        for k in 0..4 {
            assert!((m[k] - want[k]).abs() < 1e-15, "{}: {} want {}", LINES[k].0, m[k], want[k]);
        }
        assert_eq!(smallest(&m).0, 2);
        assert_eq!(line_name(2), "left");
        assert_eq!(ends(2), Some(["front_left", "rear_left"]));
        // Outside the left line: negative there, the others unchanged in sign.
        let m = margins(&points, [0.0, 0.0, -1.5]);
        assert!((m[2] + 0.3).abs() < 1e-15 && m[3] > 0.0 && m[0] > 0.0 && m[1] > 0.0, "{m:?}");
        // The polygon turned and shifted: the margins turn with it.
        let (s, c) = 0.3f64.sin_cos();
        let turn = |p: [f64; 3]| [c * p[0] + s * p[2] + 4.0, p[1], -s * p[0] + c * p[2] - 2.0];
        let turned = points.map(turn);
        let m2 = margins(&turned, turn([0.3, 5.0, -1.0]));
        for k in 0..4 {
            assert!((m2[k] - want[k]).abs() < 1e-12, "{}: {}", LINES[k].0, m2[k]);
        }
    }
}
