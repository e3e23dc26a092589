//! The model's static geometry, read once from MuJoCo for recorders: bodies (name, parent) and
//! every geom (shape, size, pose in its body's frame, colour), meshes included.

use mujoco_rs::prelude::*;
use serde::{Deserialize, Serialize};

/// The drawn half extent of an infinite plane (MuJoCo size 0), m.
pub const INFINITE_PLANE_HALF: f64 = 20.0;

/// A geom's shape in MuJoCo's conventions: half sizes, capsules and cylinders centred on their
/// body-frame origin along local +z.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub enum Shape {
    /// Infinite when a half size is 0; `half` gives the drawn extent, m.
    Plane { half: [f64; 2] },
    Sphere { radius: f64 },
    Capsule { radius: f64, half_length: f64 },
    Cylinder { radius: f64, half_length: f64 },
    Box { half: [f64; 3] },
    Ellipsoid { radii: [f64; 3] },
    /// Index into [`Scene::meshes`].
    Mesh { mesh: usize },
}

#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct BodyInfo {
    pub name: String,
    /// Parent body id (the world body is its own parent).
    pub parent: usize,
}

#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct GeomInfo {
    pub name: String,
    pub body: usize,
    pub shape: Shape,
    /// Position in the body frame, m.
    pub pos: [f64; 3],
    /// Orientation in the body frame, (w, x, y, z).
    pub quat: [f64; 4],
    pub rgba: [f32; 4],
}

#[derive(Clone, Debug, Default, Serialize, Deserialize)]
pub struct MeshData {
    pub vertices: Vec<[f32; 3]>,
    pub faces: Vec<[u32; 3]>,
}

/// Static description of the model for recorders.
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
pub struct Scene {
    pub bodies: Vec<BodyInfo>,
    pub geoms: Vec<GeomInfo>,
    pub meshes: Vec<MeshData>,
    /// Foot geom ids, LF, RF, LH, RH.
    pub feet: [usize; 4],
    /// The floating base body.
    pub base_body: usize,
    /// Joint names in binding order (LF abduction, hip, knee, RF …).
    pub joint_names: Vec<String>,
}

impl Scene {
    pub fn from_model(model: &MjModel, robot: &crate::robot::Robot) -> Self {
        let nbody = model.nbody() as usize;
        let bodies = (0..nbody)
            .map(|b| BodyInfo {
                name: model.id_to_name(MjtObjBase::mjOBJ_BODY, b).map_or_else(|| format!("body{b}"), str::to_string),
                parent: model.body_parentid()[b] as usize,
            })
            .collect();
        let mut meshes = Vec::new();
        for m in 0..model.nmesh() as usize {
            let (va, vn) = (model.mesh_vertadr()[m] as usize, model.mesh_vertnum()[m] as usize);
            let (fa, fnum) = (model.mesh_faceadr()[m] as usize, model.mesh_facenum()[m] as usize);
            let verts = &model.mesh_vert()[va..va + vn];
            let faces = &model.mesh_face()[fa..fa + fnum];
            meshes.push(MeshData {
                vertices: verts.to_vec(),
                faces: faces.iter().map(|f| [f[0] as u32, f[1] as u32, f[2] as u32]).collect(),
            });
        }
        let mut geoms = Vec::new();
        for g in 0..model.ngeom() as usize {
            // The world's geoms switched off (a floor under a terrain that goes down): not drawn.
            if model.geom_bodyid()[g] == 0 && model.geom_rgba()[g][3] == 0.0 {
                continue;
            }
            let s = model.geom_size()[g];
            let shape = match model.geom_type()[g] {
                MjtGeomBase::mjGEOM_PLANE => {
                    let h = |x: f64| if x > 0.0 { x } else { INFINITE_PLANE_HALF };
                    Shape::Plane { half: [h(s[0]), h(s[1])] }
                }
                MjtGeomBase::mjGEOM_SPHERE => Shape::Sphere { radius: s[0] },
                MjtGeomBase::mjGEOM_CAPSULE => Shape::Capsule { radius: s[0], half_length: s[1] },
                MjtGeomBase::mjGEOM_CYLINDER => Shape::Cylinder { radius: s[0], half_length: s[1] },
                MjtGeomBase::mjGEOM_BOX => Shape::Box { half: s },
                MjtGeomBase::mjGEOM_ELLIPSOID => Shape::Ellipsoid { radii: s },
                MjtGeomBase::mjGEOM_MESH if model.geom_dataid()[g] >= 0 => Shape::Mesh { mesh: model.geom_dataid()[g] as usize },
                MjtGeomBase::mjGEOM_HFIELD if model.geom_dataid()[g] >= 0 => {
                    meshes.push(hfield_mesh(model, model.geom_dataid()[g] as usize));
                    Shape::Mesh { mesh: meshes.len() - 1 }
                }
                _ => continue, // SDFs: not drawn
            };
            geoms.push(GeomInfo {
                name: model.id_to_name(MjtObjBase::mjOBJ_GEOM, g).map_or_else(|| format!("geom{g}"), str::to_string),
                body: model.geom_bodyid()[g] as usize,
                shape,
                pos: model.geom_pos()[g],
                quat: model.geom_quat()[g],
                rgba: model.geom_rgba()[g],
            });
        }
        Scene { bodies, geoms, meshes, feet: robot.foot_geom, base_body: robot.base_body, joint_names: robot.joint_names.to_vec() }
    }
}

/// Largest number of samples per side of a height field drawn as a mesh (larger ones are drawn
/// at every k-th sample).
pub const HFIELD_DRAW_SAMPLES: usize = 600;

/// A height field as a triangle mesh in its geom's frame (MuJoCo's layout: x across the columns
/// from −size_x to size_x, y across the rows, z = elevation × size_z).
fn hfield_mesh(model: &MjModel, h: usize) -> MeshData {
    let (nrow, ncol) = (model.hfield_nrow()[h] as usize, model.hfield_ncol()[h] as usize);
    let size = model.hfield_size()[h];
    let adr = model.hfield_adr()[h] as usize;
    let data = &model.hfield_data()[adr..adr + nrow * ncol];
    let k = nrow.max(ncol).div_ceil(HFIELD_DRAW_SAMPLES).max(1);
    let rows: Vec<usize> = (0..nrow).step_by(k).chain(std::iter::once(nrow - 1)).collect::<std::collections::BTreeSet<_>>().into_iter().collect();
    let cols: Vec<usize> = (0..ncol).step_by(k).chain(std::iter::once(ncol - 1)).collect::<std::collections::BTreeSet<_>>().into_iter().collect();
    let at = |n: usize, i: usize| if n > 1 { -1.0 + 2.0 * i as f64 / (n - 1) as f64 } else { 0.0 };
    let mut vertices = Vec::with_capacity(rows.len() * cols.len());
    for &r in &rows {
        for &c in &cols {
            vertices.push([(size[0] * at(ncol, c)) as f32, (size[1] * at(nrow, r)) as f32, (data[r * ncol + c] as f64 * size[2]) as f32]);
        }
    }
    let nc = cols.len() as u32;
    let mut faces = Vec::with_capacity(2 * rows.len() * cols.len());
    for r in 0..rows.len().saturating_sub(1) as u32 {
        for c in 0..nc.saturating_sub(1) {
            let (a, b, d, e) = (r * nc + c, r * nc + c + 1, (r + 1) * nc + c, (r + 1) * nc + c + 1);
            faces.push([a, b, e]);
            faces.push([a, e, d]);
        }
    }
    MeshData { vertices, faces }
}
