//! Shadow volumes: what the camera cannot see behind an object is not free space. Each
//! surface point of an unknown object is extended along its viewing ray, away from the
//! camera, by up to `depth` metres (stopping at the static cell, skipping space the robot
//! itself fills, and leaving the workspace), and the columns under the result are filled down
//! to the table it stands on. The union, on a coarse voxel grid, is the obstacle.
//!
//! An object can also go on, unseen, behind something in front of it: [`occluded_edges`]
//! finds where an object's silhouette ends at a nearer surface and adds the space behind
//! that surface, near the edge and at the object's range, to what is cast.

use glam::{IVec3, Vec3};

use crate::cloud::grid_neighbours;
use crate::voxel::{CellMap, cell_of, pack, unpack};

/// What occupies a point of space, as far as shadow casting cares.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Space {
    /// Nothing known: a shadow may cover it.
    Open,
    /// The robot fills it (no obstacle can be there); the ray goes on past it.
    Robot,
    /// Static structure or outside the workspace: the ray stops.
    Stop,
}

/// Shadow-casting parameters.
#[derive(Clone, Copy, Debug)]
pub struct ShadowParams {
    /// Camera centre in the base frame.
    pub viewpoint: Vec3,
    /// Edge of the output voxels, metres.
    pub voxel_size: f32,
    /// How far behind the visible surface the hidden space is assumed occupied, metres.
    pub depth: f32,
    /// The support (table top) height, if the object stands on one; columns are filled down
    /// to it.
    pub support_z: Option<f32>,
}

/// The cells (of `params.voxel_size`) an object with these visible surface points may
/// occupy. `space` classifies a point; `supported` says whether a base-frame `(x, y)` has the
/// support under it.
pub fn shadow_cells(
    surface: &[Vec3],
    params: &ShadowParams,
    space: impl Fn(Vec3) -> Space,
    supported: impl Fn(f32, f32) -> bool,
) -> Vec<IVec3> {
    let s = params.voxel_size;
    let inv = 1.0 / s;
    let step = s / 3.0;
    let mut map = CellMap::with_capacity(surface.len() * 4);
    let mut cells: Vec<IVec3> = Vec::new();
    let add = |c: IVec3, map: &mut CellMap, cells: &mut Vec<IVec3>| {
        if let Some(k) = pack(c)
            && map.get_or_insert(k, cells.len() as u32).1
        {
            cells.push(c);
        }
    };
    for &p in surface {
        add(cell_of(p, inv), &mut map, &mut cells);
        let dir = (p - params.viewpoint).normalize_or_zero();
        if dir == Vec3::ZERO {
            continue;
        }
        let mut t = step;
        while t <= params.depth {
            let q = p + dir * t;
            match space(q) {
                Space::Stop => break,
                Space::Robot => {}
                Space::Open => add(cell_of(q, inv), &mut map, &mut cells),
            }
            t += step;
        }
    }
    if let Some(floor) = params.support_z {
        let columns: Vec<IVec3> = cells.clone();
        for c in columns {
            let center = (c.as_vec3() + Vec3::splat(0.5)) * s;
            if !supported(center.x, center.y) {
                continue;
            }
            let mut k = c.z - 1;
            // Fill cells whose top lies above the support.
            while (k + 1) as f32 * s > floor + 1e-4 {
                let below = IVec3::new(c.x, c.y, k);
                let bc = (below.as_vec3() + Vec3::splat(0.5)) * s;
                // Static structure does not stop the fill: the cell's top is above the support.
                if space(bc) != Space::Robot {
                    let before = cells.len();
                    add(below, &mut map, &mut cells);
                    if cells.len() == before {
                        break; // The rest of the column is already there.
                    }
                }
                k -= 1;
            }
        }
    }
    cells
}

/// Pixels without a reading [`occluded_edges`] looks across, from an object's edge, for the
/// surface beyond it.
const EDGE_GAP: usize = 4;

/// Parameters of [`occluded_edges`].
#[derive(Clone, Copy, Debug)]
pub struct OcclusionParams {
    /// Camera centre in the base frame.
    pub viewpoint: Vec3,
    /// A neighbouring pixel this much nearer the camera than an object's edge pixel hides
    /// the object's continuation, metres.
    pub step: f32,
    /// How far, across the view, the hidden continuation may reach behind the occluder,
    /// metres.
    pub reach: f32,
    /// Focal length, pixels (turns `reach` into pixels at the edge's range).
    pub focal: f32,
    /// Only every `stride`-th pixel row and column of the occluder stands for the hidden
    /// space (the output cells are much larger than a pixel).
    pub stride: usize,
}

/// The hidden continuation of objects behind the things in front of them. `members` are the
/// cloud's pixels that belong to an object, as `(pixel index, object index)`. Where an
/// object's silhouette ends at a pixel much nearer the camera (by [`OcclusionParams::step`]),
/// the object may go on behind it: every pixel of that occluder within
/// [`OcclusionParams::reach`] of the edge (and itself still in front, so the view of the
/// object is blocked there) gives a point on its viewing ray at the range of the object's edge.
/// Those points, cast by [`shadow_cells`] like visible surface, make the space where the
/// object may continue part of its obstacle. `occluder(p)` says whether a point may hide an
/// object (not the static cell); `open(q)` whether an object may be at `q`. Returns one list
/// of points per object (`objects` of them).
///
/// The work is done in the image window around the objects (grown by the reach), so its
/// cost follows the objects' size, not the frame's.
pub fn occluded_edges(
    cloud: &crate::cloud::OrganisedCloud,
    members: &[(u32, u32)],
    objects: usize,
    params: &OcclusionParams,
    occluder: impl Fn(Vec3) -> bool,
    open: impl Fn(Vec3) -> bool,
) -> Vec<Vec<Vec3>> {
    let mut out: Vec<Vec<Vec3>> = vec![Vec::new(); objects];
    let w = cloud.width;
    if params.reach <= 0.0 || members.is_empty() || w == 0 {
        return out;
    }
    let range = |i: usize| {
        let p = cloud.points[i];
        if p.x.is_nan() {
            f32::NAN
        } else {
            (p - params.viewpoint).length()
        }
    };
    // The window: the objects' pixels, grown by the reach at their nearest range.
    let (mut u0, mut v0, mut u1, mut v1) = (usize::MAX, usize::MAX, 0usize, 0usize);
    let mut nearest = f32::INFINITY;
    for &(i, _) in members {
        let (u, v) = (i as usize % w, i as usize / w);
        (u0, v0, u1, v1) = (u0.min(u), v0.min(v), u1.max(u), v1.max(v));
        nearest = nearest.min(range(i as usize));
    }
    let grow = (params.focal * params.reach / nearest.max(0.1)) as usize + EDGE_GAP + 1;
    let (u0, v0) = (u0.saturating_sub(grow), v0.saturating_sub(grow));
    let (u1, v1) = ((u1 + grow).min(w - 1), (v1 + grow).min(cloud.height - 1));
    let (ww, wh) = (u1 - u0 + 1, v1 - v0 + 1);
    let local = |u: usize, v: usize| (v - v0) * ww + (u - u0);
    let mut object_of = vec![u32::MAX; ww * wh];
    for &(i, c) in members {
        object_of[local(i as usize % w, i as usize / w)] = c;
    }
    // Seeds: (occluder pixel, edge range, edge pixel), per object; pixels in window coordinates.
    let mut seeds: Vec<Vec<(usize, f32, usize)>> = vec![Vec::new(); objects];
    for &(i, c) in members {
        let (u, v) = (i as usize % w, i as usize / w);
        let r = range(i as usize);
        // The first pixel with a reading in each direction, across the few pixels without one
        // that a depth edge leaves (flying-pixel filter).
        for (du, dv) in [(-1isize, 0isize), (1, 0), (0, -1), (0, 1)] {
            for step in 1..=EDGE_GAP as isize {
                let (nu, nv) = (u as isize + du * step, v as isize + dv * step);
                if nu < u0 as isize || nv < v0 as isize || nu > u1 as isize || nv > v1 as isize {
                    break;
                }
                let (nu, nv) = (nu as usize, nv as usize);
                if object_of[local(nu, nv)] == c {
                    break;
                }
                let j = nv * w + nu;
                let rj = range(j);
                if rj.is_nan() {
                    continue;
                }
                if rj < r - params.step && occluder(cloud.points[j]) {
                    seeds[c as usize].push((local(nu, nv), r, local(u, v)));
                }
                break;
            }
        }
    }
    // Grow each object's occluder region from its seeds (each pixel remembers the edge it
    // came from), within the reach of that edge.
    let mut seen = vec![u32::MAX; ww * wh];
    let mut queue: std::collections::VecDeque<(usize, f32, usize)> = Default::default();
    for (c, object_seeds) in seeds.into_iter().enumerate() {
        let c32 = c as u32;
        for (k, r, edge) in object_seeds {
            if seen[k] != c32 {
                seen[k] = c32;
                queue.push_back((k, r, edge));
            }
        }
        while let Some((k, r, edge)) = queue.pop_front() {
            let (lu, lv) = (k % ww, k / ww);
            let j = (lv + v0) * w + lu + u0;
            if (lu + u0) % params.stride == 0 && (lv + v0) % params.stride == 0 {
                let dir = (cloud.points[j] - params.viewpoint).normalize_or_zero();
                let q = params.viewpoint + dir * r;
                if open(q) {
                    out[c].push(q);
                }
            }
            let reach_px = (params.focal * params.reach / r.max(0.1)) as isize;
            let (eu, ev) = ((edge % ww) as isize, (edge / ww) as isize);
            for n in grid_neighbours(k, ww, wh).into_iter().flatten() {
                if seen[n] == c32 || object_of[n] == c32 {
                    continue;
                }
                let (nu, nv) = ((n % ww) as isize, (n / ww) as isize);
                if (nu - eu).abs() > reach_px || (nv - ev).abs() > reach_px {
                    continue;
                }
                let nj = (nv as usize + v0) * w + nu as usize + u0;
                if range(nj) < r - params.step && occluder(cloud.points[nj]) {
                    seen[n] = c32;
                    queue.push_back((n, r, edge));
                }
            }
        }
    }
    out
}

/// Centre of a cell of edge `s`.
pub fn cell_center(c: IVec3, s: f32) -> Vec3 {
    (c.as_vec3() + Vec3::splat(0.5)) * s
}

/// Cells of a packed-key list.
pub fn cells_of_keys(keys: &[u64]) -> Vec<IVec3> {
    keys.iter().map(|k| unpack(*k)).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shadow_extends_away_from_the_camera_and_down_to_the_table() {
        // A small patch at y = 0.3 facing a camera at y = 2; the shadow runs towards -y.
        let surface: Vec<Vec3> = (0..5)
            .flat_map(|i| {
                (0..5).map(move |j| Vec3::new(i as f32 * 0.01, 0.3, 0.1 + j as f32 * 0.01))
            })
            .collect();
        let params = ShadowParams {
            viewpoint: Vec3::new(0.02, 2.0, 0.12),
            voxel_size: 0.02,
            depth: 0.2,
            support_z: Some(0.0),
        };
        let cells = shadow_cells(
            &surface,
            &params,
            |q| if q.y < 0.15 { Space::Stop } else { Space::Open },
            |_, _| true,
        );
        let centers: Vec<Vec3> = cells.iter().map(|c| cell_center(*c, 0.02)).collect();
        let ymin = centers.iter().map(|c| c.y).fold(f32::MAX, f32::min);
        let zmin = centers.iter().map(|c| c.z).fold(f32::MAX, f32::min);
        assert!(ymin < 0.17 && ymin > 0.14, "{ymin}");
        assert!(zmin < 0.02, "{zmin}");
        assert!(centers.iter().all(|c| c.y <= 0.32));
    }

    #[test]
    fn robot_space_is_skipped() {
        let surface = [Vec3::new(0.0, 0.3, 0.1)];
        let params = ShadowParams {
            viewpoint: Vec3::new(0.0, 2.0, 0.1),
            voxel_size: 0.02,
            depth: 0.2,
            support_z: None,
        };
        let cells = shadow_cells(
            &surface,
            &params,
            |q| {
                if q.y < 0.25 && q.y > 0.15 {
                    Space::Robot
                } else {
                    Space::Open
                }
            },
            |_, _| true,
        );
        for c in &cells {
            let y = cell_center(*c, 0.02).y;
            assert!(!(0.16..0.24).contains(&y), "{y}");
        }
        assert!(cells.iter().any(|c| cell_center(*c, 0.02).y < 0.14));
    }

    /// A far object (left half, range 2 m) whose edge meets a near surface (right half,
    /// range 1 m): the space behind the near surface next to the edge, at 2 m, is returned;
    /// nothing when the right half lies behind the object instead, or with no reach.
    #[test]
    fn the_continuation_behind_an_occluder_is_at_the_edge_range() {
        let (w, h) = (20usize, 10usize);
        let dir = |u: usize, v: usize| {
            Vec3::new((u as f32 - 10.0) * 0.01, (v as f32 - 5.0) * 0.01, 1.0).normalize()
        };
        let cloud_with = |right: f32| crate::cloud::OrganisedCloud {
            width: w,
            height: h,
            points: (0..w * h)
                .map(|i| dir(i % w, i / w) * if i % w < 10 { 2.0 } else { right })
                .collect(),
        };
        let members: Vec<(u32, u32)> = (0..w * h)
            .filter(|i| i % w < 10)
            .map(|i| (i as u32, 0))
            .collect();
        let params = OcclusionParams {
            viewpoint: Vec3::ZERO,
            step: 0.04,
            reach: 0.05,
            focal: 100.0,
            stride: 1,
        };
        let run = |right: f32, reach: f32| {
            occluded_edges(
                &cloud_with(right),
                &members,
                1,
                &OcclusionParams { reach, ..params },
                |_| true,
                |_| true,
            )
        };
        let hidden = run(1.0, 0.05);
        assert_eq!(hidden.len(), 1);
        // Columns 10 and 11 (within 0.05 m ≈ 2.5 px of the edge at column 9), every row.
        assert_eq!(hidden[0].len(), 2 * h, "{:?}", hidden[0]);
        for q in &hidden[0] {
            assert!((q.length() - 2.0).abs() < 1e-4, "{q}");
            assert!(q.x >= 0.0 && q.x < 0.025, "{q}");
        }
        assert!(run(3.0, 0.05)[0].is_empty());
        assert!(run(1.0, 0.0)[0].is_empty());
    }
}
