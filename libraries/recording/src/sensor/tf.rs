//! Transforms over time: a tree of frames (from TF or pose topics), looked up at any time by
//! composing the chain between two frames, each link interpolated between its two nearest
//! samples (linear translation, spherical rotation). A link with a single sample is static,
//! as `/tf_static` publishes once.

use super::decode::TransformMessage;
use nalgebra::{Isometry3, Quaternion, Translation3, UnitQuaternion};
use std::collections::{BTreeSet, HashMap, VecDeque};

/// Samples of one link: (time in ns, child-to-parent transform), sorted by time.
pub type LinkSamples = Vec<(u64, Isometry3<f64>)>;

#[derive(Default)]
pub struct TfTree {
    /// (parent, child) -> samples.
    links: HashMap<(String, String), LinkSamples>,
}

pub fn isometry(translation: [f64; 3], rotation: [f64; 4]) -> Isometry3<f64> {
    let [x, y, z, w] = rotation;
    Isometry3::from_parts(
        Translation3::new(translation[0], translation[1], translation[2]),
        UnitQuaternion::from_quaternion(Quaternion::new(w, x, y, z)),
    )
}

/// Why a lookup failed.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum TfProblem {
    /// The two frames are not connected by any chain of transforms.
    NoChain,
    /// Connected, but some link has no sample within the tolerance of the time asked.
    NoSampleNear,
}

impl TfTree {
    pub fn add(&mut self, transform: &TransformMessage) {
        let samples = self
            .links
            .entry((transform.parent.clone(), transform.child.clone()))
            .or_default();
        samples.push((
            transform.stamp_ns,
            isometry(transform.translation, transform.rotation),
        ));
    }

    /// Sorts the samples; call once after the last `add`.
    pub fn seal(&mut self) {
        for samples in self.links.values_mut() {
            samples.sort_by_key(|(time, _)| *time);
        }
    }

    pub fn frames(&self) -> BTreeSet<String> {
        self.links
            .keys()
            .flat_map(|(parent, child)| [parent.clone(), child.clone()])
            .collect()
    }

    /// The root above `frame` (its top-most ancestor).
    pub fn root_of(&self, frame: &str) -> String {
        let mut current = frame.to_string();
        for _ in 0..self.links.len() {
            match self.links.keys().find(|(_, child)| *child == current) {
                Some((parent, _)) => current = parent.clone(),
                None => break,
            }
        }
        current
    }

    /// The frames from `from` to `to`, each step a link used forward (parent -> child) or
    /// backward.
    fn chain(&self, from: &str, to: &str) -> Option<Vec<(String, String, bool)>> {
        let mut previous: HashMap<String, (String, String, String, bool)> = HashMap::new();
        let mut queue = VecDeque::from([from.to_string()]);
        let mut seen = BTreeSet::from([from.to_string()]);
        while let Some(frame) = queue.pop_front() {
            if frame == to {
                let mut steps = Vec::new();
                let mut current = frame;
                while let Some((before, parent, child, forward)) = previous.get(&current).cloned() {
                    steps.push((parent, child, forward));
                    current = before;
                }
                steps.reverse();
                return Some(steps);
            }
            for (parent, child) in self.links.keys() {
                let (next, forward) = if *parent == frame {
                    (child, true)
                } else if *child == frame {
                    (parent, false)
                } else {
                    continue;
                };
                if seen.insert(next.clone()) {
                    previous.insert(
                        next.clone(),
                        (frame.clone(), parent.clone(), child.clone(), forward),
                    );
                    queue.push_back(next.clone());
                }
            }
        }
        None
    }

    /// `to`'s pose in `from` (maps `to` coordinates into `from` coordinates) at `time_ns`.
    pub fn lookup(
        &self,
        from: &str,
        to: &str,
        time_ns: u64,
        tolerance_ns: u64,
    ) -> Result<Isometry3<f64>, TfProblem> {
        let chain = self.chain(from, to).ok_or(TfProblem::NoChain)?;
        let mut pose = Isometry3::identity();
        for (parent, child, forward) in chain {
            let samples = &self.links[&(parent, child)];
            let link = sample_at(samples, time_ns, tolerance_ns).ok_or(TfProblem::NoSampleNear)?;
            pose *= if forward { link } else { link.inverse() };
        }
        Ok(pose)
    }
}

/// A link at `time`: interpolated inside the sampled range when the nearer of the two samples
/// around it lies within the tolerance (a gap in the transforms is no pose), the nearest
/// sample within the tolerance outside the range, and the one sample of a static link.
pub fn sample_at(
    samples: &[(u64, Isometry3<f64>)],
    time: u64,
    tolerance_ns: u64,
) -> Option<Isometry3<f64>> {
    if let [(_, only)] = samples {
        return Some(*only);
    }
    let after = samples.partition_point(|(t, _)| *t < time);
    if after == 0 {
        let (t, pose) = samples.first()?;
        return (t - time <= tolerance_ns).then_some(*pose);
    }
    if after == samples.len() {
        let (t, pose) = samples.last()?;
        return (time - t <= tolerance_ns).then_some(*pose);
    }
    let (t0, p0) = samples[after - 1];
    let (t1, p1) = samples[after];
    if t1 == t0 {
        return Some(p1);
    }
    if (time - t0).min(t1 - time) > tolerance_ns {
        return None;
    }
    let s = (time - t0) as f64 / (t1 - t0) as f64;
    let translation = p0.translation.vector.lerp(&p1.translation.vector, s);
    let rotation = p0.rotation.slerp(&p1.rotation, s);
    Some(Isometry3::from_parts(
        Translation3::from(translation),
        rotation,
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn link(
        parent: &str,
        child: &str,
        t: u64,
        translation: [f64; 3],
        rotation: [f64; 4],
    ) -> TransformMessage {
        TransformMessage {
            stamp_ns: t,
            parent: parent.into(),
            child: child.into(),
            translation,
            rotation,
        }
    }

    #[test]
    fn interpolates_halfway_and_composes_a_chain() {
        let half = std::f64::consts::FRAC_1_SQRT_2;
        let mut tree = TfTree::default();
        // world -> base moves from x=0 to x=2 while turning 0 -> 90° about z.
        tree.add(&link("world", "base", 0, [0.0; 3], [0.0, 0.0, 0.0, 1.0]));
        tree.add(&link(
            "world",
            "base",
            10,
            [2.0, 0.0, 0.0],
            [0.0, 0.0, half, half],
        ));
        // base -> cam is static: 1 m up.
        tree.add(&link(
            "base",
            "cam",
            0,
            [0.0, 0.0, 1.0],
            [0.0, 0.0, 0.0, 1.0],
        ));
        tree.seal();
        let pose = tree.lookup("world", "cam", 5, 5).unwrap();
        // Halfway: x = 1, turned 45°, camera 1 m above base.
        assert!((pose.translation.vector - nalgebra::Vector3::new(1.0, 0.0, 1.0)).norm() < 1e-12);
        assert!((pose.rotation.angle() - std::f64::consts::FRAC_PI_4).abs() < 1e-12);
        // Backward: cam -> world is the inverse.
        let back = tree.lookup("cam", "world", 5, 5).unwrap();
        assert!((back * pose).translation.vector.norm() < 1e-12);
        assert_eq!(tree.root_of("cam"), "world");
        // Inside a gap wider than twice the tolerance: no pose (nearest sample 5 away).
        assert_eq!(
            tree.lookup("world", "cam", 5, 4),
            Err(TfProblem::NoSampleNear)
        );
        // Outside the sampled range: only within the tolerance.
        assert!(tree.lookup("world", "cam", 12, 1).is_err());
        assert!(tree.lookup("world", "cam", 12, 2).is_ok());
        assert_eq!(
            tree.lookup("world", "elsewhere", 5, 0),
            Err(TfProblem::NoChain)
        );
    }
}
