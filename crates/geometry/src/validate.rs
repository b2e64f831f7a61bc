//! The brute-force dense validator: written separately from [`crate::world`] on purpose, to
//! check the fast checker and every planned path. It poses the sphere model through the
//! kinematics crate's own DH chain (for UR bodies), measures the exact signed distance of
//! every sphere to every object with [`crate::Object::signed_distance`], tests every
//! self-collision pair, and walks each segment in tiny joint steps. The one shortcut: a link
//! whose posed spheres' enclosing ball (centroid, largest reach, computed here from the posed
//! spheres) is clear of an object or of the other link's ball is not tested sphere by sphere. Slow and simple; not
//! certified between its samples (that is the fast checker's job) — with small steps it is
//! the reference the fast checker must never contradict.

use evade_kinematics::Joints;

use crate::body::PosedSphere;
use crate::world::{Contact, ContactKind};
use crate::{GeometryError, RobotBody, Scene};

/// A dense validator for one scene.
#[derive(Clone, Debug)]
pub struct DenseValidator {
    body: RobotBody,
    scene: Scene,
    pairs: Vec<(usize, usize)>,
    /// `allowed[link][object]`: the scene allows that link to touch that object (looked up
    /// once here rather than by name for every sphere).
    allowed: Vec<Vec<bool>>,
}

impl DenseValidator {
    /// Builds the scene's robot body (the padding-free sphere model).
    pub fn new(scene: &Scene) -> Result<DenseValidator, GeometryError> {
        let body = scene.robot.body()?;
        let allowed = &scene.allowed_contacts;
        let pairs = body
            .sphere_model()
            .self_pairs
            .iter()
            .copied()
            .filter(|&(a, b)| {
                let (na, nb) = (body.link_name(a), body.link_name(b));
                !allowed
                    .iter()
                    .any(|(x, y)| (x == na && y == nb) || (x == nb && y == na))
            })
            .collect();
        let allowed = (0..body.sphere_model().links.len())
            .map(|l| {
                let link = body.link_name(l);
                scene
                    .objects
                    .iter()
                    .map(|o| allowed.iter().any(|(x, n)| x == link && *n == o.name))
                    .collect()
            })
            .collect();
        Ok(DenseValidator {
            body,
            scene: scene.clone(),
            pairs,
            allowed,
        })
    }

    fn posed(&self, q: &Joints) -> Vec<PosedSphere> {
        match self.body.arm() {
            Some(arm) => {
                let frames = arm.link_frames(q).frames;
                let mut out = Vec::new();
                for (i, l) in self.body.sphere_model().links.iter().enumerate() {
                    for s in &l.spheres {
                        out.push(PosedSphere {
                            link: i,
                            center: frames[l.frame] * s.center,
                            radius: s.radius,
                        });
                    }
                }
                out
            }
            None => self.body.spheres_at(q),
        }
    }

    /// The first contact at `q` (exact distances; touching counts), or `None`.
    pub fn check_state(&self, q: &Joints) -> Option<Contact> {
        if q.iter().any(|v| !v.is_finite()) {
            return Some(Contact {
                link: String::new(),
                other: String::new(),
                kind: ContactKind::InvalidJoints,
            });
        }
        let spheres = self.posed(q);
        // Per link: its spheres (posed in link order) and a ball holding them all, from the
        // posed spheres themselves — a pair of balls apart cannot hold touching spheres.
        let links = self.body.sphere_model().links.len();
        let mut range = vec![(usize::MAX, 0usize); links];
        for (i, s) in spheres.iter().enumerate() {
            let r = &mut range[s.link];
            r.0 = r.0.min(i);
            r.1 = r.1.max(i + 1);
        }
        let ball: Vec<(glam::DVec3, f64)> = range
            .iter()
            .map(|&(a, b)| {
                if a >= b {
                    return (glam::DVec3::ZERO, f64::NEG_INFINITY);
                }
                let group = &spheres[a..b];
                let c = group.iter().map(|s| s.center).sum::<glam::DVec3>() / group.len() as f64;
                let r = group
                    .iter()
                    .map(|s| s.center.distance(c) + s.radius)
                    .fold(0.0, f64::max);
                (c, r)
            })
            .collect();
        let of = |l: usize| {
            let (a, b) = range[l];
            if a < b {
                &spheres[a..b]
            } else {
                &spheres[0..0]
            }
        };
        for (l, &(centre, reach)) in ball.iter().enumerate() {
            for (o, &allowed) in self.scene.objects.iter().zip(&self.allowed[l]) {
                if allowed || o.signed_distance(centre) - reach > 0.0 {
                    continue;
                }
                for s in of(l) {
                    if o.signed_distance(s.center) - s.radius <= 0.0 {
                        return Some(Contact {
                            link: self.body.link_name(s.link).to_string(),
                            other: o.name.clone(),
                            kind: ContactKind::Object,
                        });
                    }
                }
            }
        }
        for &(a, b) in &self.pairs {
            if ball[a].0.distance(ball[b].0) - ball[a].1 - ball[b].1 > 0.0 {
                continue;
            }
            for sa in of(a) {
                for sb in of(b) {
                    if sa.center.distance(sb.center) - sa.radius - sb.radius <= 0.0 {
                        return Some(Contact {
                            link: self.body.link_name(a).to_string(),
                            other: self.body.link_name(b).to_string(),
                            kind: ContactKind::Link,
                        });
                    }
                }
            }
        }
        None
    }

    /// Walks every segment of `path` with joint steps of at most `step` radians and returns
    /// the first colliding configuration.
    pub fn validate_path(&self, path: &[Joints], step: f64) -> Result<(), (Joints, Contact)> {
        let step = if step.is_finite() && step > 0.0 {
            step
        } else {
            1e-3
        };
        if let Some(q) = path.first()
            && let Some(c) = self.check_state(q)
        {
            return Err((*q, c));
        }
        for w in path.windows(2) {
            let (a, b) = (&w[0], &w[1]);
            let span = (0..6).map(|j| (b[j] - a[j]).abs()).fold(0.0, f64::max);
            let n = ((span / step).ceil() as usize).max(1);
            for k in 1..=n {
                let t = k as f64 / n as f64;
                let q: Joints = std::array::from_fn(|j| a[j] + (b[j] - a[j]) * t);
                if let Some(c) = self.check_state(&q) {
                    return Err((q, c));
                }
            }
        }
        Ok(())
    }
}

/// Validates `path` in `scene` densely (see [`DenseValidator::validate_path`]). A scene whose
/// robot body cannot be built fails at the first waypoint with a contact of kind
/// [`ContactKind::NoRobot`] whose `other` holds the error.
pub fn validate_path_dense(
    scene: &Scene,
    path: &[Joints],
    step: f64,
) -> Result<(), (Joints, Contact)> {
    match DenseValidator::new(scene) {
        Ok(v) => v.validate_path(path, step),
        Err(e) => Err((
            path.first().copied().unwrap_or([0.0; 6]),
            Contact {
                link: String::new(),
                other: e.to_string(),
                kind: ContactKind::NoRobot,
            },
        )),
    }
}
