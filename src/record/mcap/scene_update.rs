//! The [`Scene`] as Foxglove `SceneUpdate`s: one frame-locked entity per body (frame = body
//! name, moved by `/tf`), MuJoCo shapes as Foxglove primitives, and the foot force arrows.
//!
//! MuJoCo sizes are half sizes and Foxglove's are full sizes; Foxglove has no capsule, so a
//! capsule is a cylinder plus a sphere at each end; a plane is a thin cube; a mesh is a triangle
//! list.

use foxglove::messages::{
    ArrowPrimitive, Color, CubePrimitive, CylinderPrimitive, KeyValuePair, Point3, Pose, Quaternion, SceneEntity, SceneUpdate, SpherePrimitive, Timestamp, TriangleListPrimitive,
    Vector3,
};

use super::{LEGS, WORLD_FRAME};
use crate::record::{FootFrame, Scene, Shape};

/// Drawn thickness of a plane, m.
const PLANE_THICKNESS: f64 = 0.002;
/// Length of a force arrow per newton, m/N.
pub const ARROW_M_PER_N: f64 = 0.001;

fn v3(v: [f64; 3]) -> Vector3 {
    Vector3 { x: v[0], y: v[1], z: v[2] }
}

/// (w, x, y, z) to Foxglove's quaternion.
fn quat(q: [f64; 4]) -> Quaternion {
    Quaternion { w: q[0], x: q[1], y: q[2], z: q[3] }
}

fn pose(p: [f64; 3], q: [f64; 4]) -> Option<Pose> {
    Some(Pose { position: Some(v3(p)), orientation: Some(quat(q)) })
}

/// Rotate `v` by the unit quaternion `q` = (w, x, y, z).
fn rotate(q: [f64; 4], v: [f64; 3]) -> [f64; 3] {
    let [w, x, y, z] = q;
    // v' = v + 2 u × (u × v + w v), u = (x, y, z)
    let u = [x, y, z];
    let cross = |a: [f64; 3], b: [f64; 3]| [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]];
    let c = cross(u, v);
    let t = [c[0] + w * v[0], c[1] + w * v[1], c[2] + w * v[2]];
    let c2 = cross(u, t);
    [v[0] + 2.0 * c2[0], v[1] + 2.0 * c2[1], v[2] + 2.0 * c2[2]]
}

fn color(rgba: [f32; 4]) -> Option<Color> {
    Some(Color { r: rgba[0] as f64, g: rgba[1] as f64, b: rgba[2] as f64, a: rgba[3] as f64 })
}

/// The robot (and the floor) once: an entity per body that has geoms.
pub fn robot(scene: &Scene) -> SceneUpdate {
    let mut entities: Vec<SceneEntity> = Vec::new();
    for (b, body) in scene.bodies.iter().enumerate() {
        let geoms: Vec<_> = scene.geoms.iter().filter(|g| g.body == b).collect();
        if geoms.is_empty() {
            continue;
        }
        let frame = if b == 0 { WORLD_FRAME.to_string() } else { body.name.clone() };
        let mut e = SceneEntity {
            frame_id: frame,
            id: body.name.clone(),
            frame_locked: true,
            metadata: vec![KeyValuePair { key: "body_id".into(), value: b.to_string() }],
            ..Default::default()
        };
        for g in geoms {
            let c = color(g.rgba);
            match g.shape {
                Shape::Plane { half } => e.cubes.push(CubePrimitive {
                    pose: pose(rotate(g.quat, [0.0, 0.0, -PLANE_THICKNESS / 2.0]).map_with(g.pos, |a, b| a + b), g.quat),
                    size: Some(v3([2.0 * half[0], 2.0 * half[1], PLANE_THICKNESS])),
                    color: c,
                }),
                Shape::Sphere { radius } => e.spheres.push(SpherePrimitive { pose: pose(g.pos, g.quat), size: Some(v3([2.0 * radius; 3])), color: c }),
                Shape::Ellipsoid { radii } => e.spheres.push(SpherePrimitive { pose: pose(g.pos, g.quat), size: Some(v3(radii.map(|r| 2.0 * r))), color: c }),
                Shape::Box { half } => e.cubes.push(CubePrimitive { pose: pose(g.pos, g.quat), size: Some(v3(half.map(|h| 2.0 * h))), color: c }),
                Shape::Cylinder { radius, half_length } => e.cylinders.push(CylinderPrimitive {
                    pose: pose(g.pos, g.quat),
                    size: Some(v3([2.0 * radius, 2.0 * radius, 2.0 * half_length])),
                    bottom_scale: 1.0,
                    top_scale: 1.0,
                    color: c,
                }),
                Shape::Capsule { radius, half_length } => {
                    e.cylinders.push(CylinderPrimitive {
                        pose: pose(g.pos, g.quat),
                        size: Some(v3([2.0 * radius, 2.0 * radius, 2.0 * half_length])),
                        bottom_scale: 1.0,
                        top_scale: 1.0,
                        color: c,
                    });
                    for s in [-1.0, 1.0] {
                        let end = rotate(g.quat, [0.0, 0.0, s * half_length]).map_with(g.pos, |a, b| a + b);
                        e.spheres.push(SpherePrimitive { pose: pose(end, g.quat), size: Some(v3([2.0 * radius; 3])), color: c });
                    }
                }
                Shape::Mesh { mesh } => {
                    let Some(m) = scene.meshes.get(mesh) else { continue };
                    e.triangles.push(TriangleListPrimitive {
                        pose: pose(g.pos, g.quat),
                        points: m.vertices.iter().map(|v| Point3 { x: v[0] as f64, y: v[1] as f64, z: v[2] as f64 }).collect(),
                        color: c,
                        colors: Vec::new(),
                        indices: m.faces.iter().flatten().copied().collect(),
                    });
                }
            }
        }
        entities.push(e);
    }
    SceneUpdate { deletions: Vec::new(), entities }
}

/// Element-wise combination of two 3-vectors.
trait MapWith {
    fn map_with(self, other: [f64; 3], f: impl Fn(f64, f64) -> f64) -> [f64; 3];
}
impl MapWith for [f64; 3] {
    fn map_with(self, o: [f64; 3], f: impl Fn(f64, f64) -> f64) -> [f64; 3] {
        [f(self[0], o[0]), f(self[1], o[1]), f(self[2], o[2])]
    }
}

/// Rotation taking +x to the unit vector `d` (arrows point along their +x).
fn x_to(d: [f64; 3]) -> [f64; 4] {
    // Half-way quaternion: q = (1 + d·x, x × d) normalised; opposite vectors turn about z.
    let w = 1.0 + d[0];
    if w < 1e-9 {
        return [0.0, 0.0, 0.0, 1.0];
    }
    let (x, y, z) = (0.0, -d[2], d[1]);
    let n = (w * w + x * x + y * y + z * z).sqrt();
    [w / n, x / n, y / n, z / n]
}

/// The ground forces on the feet in contact, as arrows from the contact point (entity `feet`,
/// replaced every frame).
pub fn contacts(feet: &[FootFrame; 4], ts: Option<Timestamp>) -> SceneUpdate {
    let mut e = SceneEntity { timestamp: ts, frame_id: WORLD_FRAME.into(), id: "feet".into(), ..Default::default() };
    for (f, leg) in feet.iter().zip(LEGS) {
        let n = (f.force[0] * f.force[0] + f.force[1] * f.force[1] + f.force[2] * f.force[2]).sqrt();
        if !f.contact || !(n > 1e-6) || !n.is_finite() {
            continue;
        }
        let len = n * ARROW_M_PER_N;
        let head = (0.3 * len).min(0.03);
        e.arrows.push(ArrowPrimitive {
            pose: pose(f.pos, x_to(f.force.map(|c| c / n))),
            shaft_length: (len - head).max(0.0),
            shaft_diameter: 0.008,
            head_length: head,
            head_diameter: 0.02,
            color: Some(Color { r: 1.0, g: 0.3, b: 0.1, a: 1.0 }),
        });
        e.metadata.push(KeyValuePair { key: leg.into(), value: format!("{n:.1} N") });
    }
    SceneUpdate { deletions: Vec::new(), entities: vec![e] }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rotate_and_x_to_agree() {
        for d in [[0.0, 0.0, 1.0], [0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [-1.0, 0.0, 0.0], [0.6, 0.0, 0.8], [0.0, -0.6, -0.8]] {
            let r = rotate(x_to(d), [1.0, 0.0, 0.0]);
            for k in 0..3 {
                assert!((r[k] - d[k]).abs() < 1e-12, "{d:?} -> {r:?}");
            }
        }
    }
}
