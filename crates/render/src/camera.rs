//! The named views and the cameras fitted to a bounding box: deterministic, so the same
//! scene always gives the same picture.

use geometry::Aabb;
use glam::{DMat4, DVec2, DVec3, DVec4};

/// The fixed viewpoints every tool and scene is shown from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum View {
    /// From -Y looking along +Y: X to the right, Z up (orthographic).
    Front,
    /// From +X looking along -X: Y to the right, Z up (orthographic).
    Side,
    /// From +Z looking down: X to the right, Y up (orthographic).
    Top,
    /// Three-quarter from the front right, above (perspective).
    Iso,
    /// Three-quarter from the back left, above (perspective).
    IsoBack,
}

impl View {
    pub const ALL: [View; 5] = [View::Front, View::Side, View::Top, View::Iso, View::IsoBack];

    /// The name used in file names and labels.
    pub fn name(self) -> &'static str {
        match self {
            View::Front => "front",
            View::Side => "side",
            View::Top => "top",
            View::Iso => "iso",
            View::IsoBack => "iso_back",
        }
    }

    pub fn from_name(name: &str) -> Option<View> {
        View::ALL.into_iter().find(|v| v.name() == name)
    }

    /// Unit vector from the target towards the eye, and the camera's up vector.
    fn direction_and_up(self) -> (DVec3, DVec3) {
        match self {
            View::Front => (DVec3::NEG_Y, DVec3::Z),
            View::Side => (DVec3::X, DVec3::Z),
            View::Top => (DVec3::Z, DVec3::Y),
            View::Iso => (DVec3::new(1.0, -1.0, 0.9).normalize(), DVec3::Z),
            View::IsoBack => (DVec3::new(-1.0, 1.0, 0.9).normalize(), DVec3::Z),
        }
    }
}

/// How the camera projects.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Projection {
    /// Parallel rays; `half_height` metres from the image centre to its top edge.
    Orthographic { half_height: f64 },
    /// A pinhole with a vertical field of view in radians.
    Perspective { fov_y: f64 },
}

/// A camera in world space (Z up, metres).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Camera {
    pub eye: DVec3,
    pub target: DVec3,
    pub up: DVec3,
    pub projection: Projection,
    pub near: f64,
    pub far: f64,
}

/// Share of the image left free around a fitted box, on each side.
const MARGIN: f64 = 0.10;
/// The perspective views' vertical field of view: narrow, so sizes read nearly true.
const FOV_Y: f64 = 30.0 * std::f64::consts::PI / 180.0;

impl Camera {
    /// The camera for `view` that frames `bounds` in an image of the given aspect
    /// (width / height), centred, with a margin on every side.
    pub fn fit(view: View, bounds: &Aabb, aspect: f64) -> Camera {
        let bounds = if bounds.is_empty() {
            Aabb::new(DVec3::splat(-0.05), DVec3::splat(0.05))
        } else {
            *bounds
        };
        // A flat or empty box still gets a sensible frame.
        let pad = DVec3::splat(bounds.extents().max_element().max(1e-3) * 1e-3);
        let bounds = Aabb::new(bounds.min - pad, bounds.max + pad);
        let (dir, up) = view.direction_and_up();
        let centre = bounds.center();
        let forward = -dir;
        let right = forward.cross(up).normalize();
        let true_up = right.cross(forward);
        let corners = bounds.corners();
        let radius = (bounds.extents() / 2.0).length();
        let fill = 1.0 - 2.0 * MARGIN;
        match view {
            View::Front | View::Side | View::Top => {
                let (mut w, mut h) = (0.0f64, 0.0f64);
                for c in corners {
                    let d = c - centre;
                    w = w.max(d.dot(right).abs());
                    h = h.max(d.dot(true_up).abs());
                }
                let half_height = (h.max(w / aspect)) / fill;
                let distance = radius * 3.0 + 0.1;
                Camera {
                    eye: centre + dir * distance,
                    target: centre,
                    up: true_up,
                    projection: Projection::Orthographic { half_height },
                    near: distance - radius * 2.0,
                    far: distance + radius * 2.0,
                }
            }
            View::Iso | View::IsoBack => {
                let ty = (FOV_Y / 2.0).tan() * fill;
                let tx = ty * aspect;
                // The nearest eye distance along `dir` at which every corner is inside.
                let mut distance = 0.0f64;
                for c in corners {
                    let d = c - centre;
                    let depth = d.dot(dir); // towards the eye
                    distance = distance.max(d.dot(right).abs() / tx + depth);
                    distance = distance.max(d.dot(true_up).abs() / ty + depth);
                }
                Camera {
                    eye: centre + dir * distance,
                    target: centre,
                    up: true_up,
                    projection: Projection::Perspective { fov_y: FOV_Y },
                    near: (distance - radius * 1.5).max(distance * 0.05),
                    far: distance + radius * 3.0,
                }
            }
        }
    }

    /// World to view space (right-handed, looking down -Z).
    pub fn view_matrix(&self) -> DMat4 {
        glam::dcamera::rh::view::look_at_mat4(self.eye, self.target, self.up)
    }

    /// View to clip space, with wgpu's depth range 0..1.
    pub fn projection_matrix(&self, aspect: f64) -> DMat4 {
        use glam::dcamera::rh::proj::directx;
        match self.projection {
            Projection::Orthographic { half_height } => {
                let hw = half_height * aspect;
                directx::orthographic(-hw, hw, -half_height, half_height, self.near, self.far)
            }
            Projection::Perspective { fov_y } => {
                directx::perspective(fov_y, aspect, self.near, self.far)
            }
        }
    }

    pub fn view_proj(&self, aspect: f64) -> DMat4 {
        self.projection_matrix(aspect) * self.view_matrix()
    }

    /// Where a world point lands in a `width` x `height` image, in pixels from the top-left
    /// corner (pixel centres at .5); `None` behind the camera.
    pub fn project(&self, p: DVec3, width: u32, height: u32) -> Option<DVec2> {
        let clip = self.view_proj(f64::from(width) / f64::from(height)) * DVec4::from((p, 1.0));
        if clip.w <= 0.0 {
            return None;
        }
        let ndc = clip.truncate() / clip.w;
        Some(DVec2::new(
            (ndc.x + 1.0) / 2.0 * f64::from(width),
            (1.0 - ndc.y) / 2.0 * f64::from(height),
        ))
    }

    pub fn is_orthographic(&self) -> bool {
        matches!(self.projection, Projection::Orthographic { .. })
    }

    /// Unit vector from the target towards the eye.
    pub fn backward(&self) -> DVec3 {
        (self.eye - self.target).normalize()
    }

    /// The camera's right and up unit vectors in world space.
    pub fn right_up(&self) -> (DVec3, DVec3) {
        let forward = -self.backward();
        let right = forward.cross(self.up).normalize();
        (right, right.cross(forward))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn unit_box() -> Aabb {
        Aabb::new(DVec3::splat(-0.5), DVec3::splat(0.5))
    }

    /// Pixel of a world point in a 100 x 100 image.
    fn px(view: View, p: DVec3) -> DVec2 {
        let cam = Camera::fit(view, &unit_box(), 1.0);
        cam.project(p, 100, 100).expect("in front of the camera")
    }

    #[test]
    fn image_axes_are_the_ones_each_view_names() {
        // (view, world direction that must go right in the image, direction that goes up)
        let cases = [
            (View::Front, DVec3::X, DVec3::Z),
            (View::Side, DVec3::Y, DVec3::Z),
            (View::Top, DVec3::X, DVec3::Y),
        ];
        for (view, right, up) in cases {
            let c = px(view, DVec3::ZERO);
            let r = px(view, right * 0.3);
            let u = px(view, up * 0.3);
            assert!((c - DVec2::splat(50.0)).length() < 1e-9, "{view:?} centres the box");
            assert!(r.x > c.x + 10.0 && (r.y - c.y).abs() < 1e-9, "{view:?}: {r} vs {c}");
            assert!(u.y < c.y - 10.0 && (u.x - c.x).abs() < 1e-9, "{view:?}: {u} vs {c}");
        }
    }

    #[test]
    fn fitted_boxes_fill_the_frame_within_the_margin() {
        for view in View::ALL {
            let cam = Camera::fit(view, &unit_box(), 1.0);
            let pts: Vec<DVec2> =
                unit_box().corners().iter().map(|c| cam.project(*c, 100, 100).unwrap()).collect();
            let lo = pts.iter().fold(DVec2::splat(f64::MAX), |a, p| a.min(*p));
            let hi = pts.iter().fold(DVec2::splat(f64::MIN), |a, p| a.max(*p));
            assert!(lo.min_element() >= 9.9 && hi.max_element() <= 90.1, "{view:?}: {lo} {hi}");
            // Tight along at least one axis: the box is as large as the margin allows.
            let tight = (lo.x - 10.0).abs() < 0.2 || (lo.y - 10.0).abs() < 0.2;
            let tight = tight || (hi.x - 90.0).abs() < 0.2 || (hi.y - 90.0).abs() < 0.2;
            assert!(tight, "{view:?}: {lo} {hi}");
            for c in unit_box().corners() {
                let v = cam.view_matrix().transform_point3(c);
                assert!(-v.z > cam.near && -v.z < cam.far, "{view:?}: corner clipped");
            }
        }
    }

    #[test]
    fn views_round_trip_their_names() {
        for v in View::ALL {
            assert_eq!(View::from_name(v.name()), Some(v));
        }
        assert_eq!(View::from_name("under"), None);
    }
}
