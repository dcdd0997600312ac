//! Oracle operators that read ground truth instead of running a model, for measuring the 3D
//! stages alone: masks from the instance label images, labels from the ground-truth points.

use crate::ground_truth::{instance_label_path, read_ground_truth, recording_root, GroundTruth};
use core3d_api::{
    Frame, Input, MaskSet, NodeInstance, ObjectMap, Operator, OperatorDescriptor, OperatorError,
    Outputs, ParamDocs, Params,
};
use core3d_api::{InPort, OutPort, Output};
use core3d_geometry::kdtree::KdTree;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

const FRAMES: InPort<Frame> = InPort::new("frames");
const MASKS: OutPort<MaskSet> = OutPort::new("masks");
const MAP_IN: InPort<ObjectMap> = InPort::new("map");
const MAP_OUT: OutPort<ObjectMap> = OutPort::new("map");

pub fn descriptors() -> Vec<OperatorDescriptor> {
    vec![
        OperatorDescriptor::new::<OracleMaskParams, _>(
            "mask_generator/oracle",
            "Masks from ground-truth instance images (labels/instanceNNNNNN.png beside results/), one per instance",
            |params, context| {
                Ok(NodeInstance::Operator(Box::new(OracleMasks {
                    params,
                    masks: context.output(MASKS)?,
                })))
            },
        )
        .input(FRAMES.spec("RGB-D frames of a recording with instance labels"))
        .output(MASKS.spec("one mask per visible instance"))
        .replicable(),
        OperatorDescriptor::new::<OracleLabelParams, _>(
            "labeler/oracle",
            "Labels each object with the majority ground-truth class of its points (nearest ground-truth point)",
            |params, context| {
                Ok(NodeInstance::Operator(Box::new(OracleLabeler {
                    params,
                    cache: None,
                    map: context.output(MAP_OUT)?,
                })))
            },
        )
        .input(MAP_IN.spec("an unlabelled object map"))
        .output(MAP_OUT.spec("the same map with labels and scores")),
    ]
}

#[derive(Clone, Debug, Serialize, Deserialize, ParamDocs)]
#[serde(default, deny_unknown_fields)]
pub struct OracleMaskParams {
    /// recording folder holding labels/ (empty: the folder the frames were read from)
    pub labels: String,
    /// instances covering fewer pixels are skipped
    pub min_area: u32,
}

impl Default for OracleMaskParams {
    fn default() -> Self {
        Self {
            labels: String::new(),
            min_area: 50,
        }
    }
}

impl Params for OracleMaskParams {}

struct OracleMasks {
    params: OracleMaskParams,
    masks: Output<MaskSet>,
}

fn root_for(configured: &str, frame_source: &str) -> Result<PathBuf, OperatorError> {
    if !configured.is_empty() {
        return Ok(PathBuf::from(configured));
    }
    recording_root(frame_source).ok_or_else(|| {
        OperatorError::invalid(format!(
            "cannot tell the recording folder of frame `{frame_source}`; set the `labels` param"
        ))
    })
}

impl Operator for OracleMasks {
    fn process(&mut self, input: &Input, outputs: &mut Outputs<'_>) -> Result<(), OperatorError> {
        let frame = FRAMES.get(input)?;
        let root = root_for(&self.params.labels, &frame.source)?;
        let path = instance_label_path(&root, frame.index);
        let image = image::open(&path)
            .map_err(|e| OperatorError::file(&path, format!("cannot read instance labels: {e}")))?;
        let image::DynamicImage::ImageLuma16(labels) = image else {
            return Err(OperatorError::file(
                &path,
                "instance labels must be a 16-bit single-channel PNG",
            ));
        };
        if labels.dimensions() != (frame.width, frame.height) {
            return Err(OperatorError::file(
                &path,
                format!(
                    "labels are {:?} but the frame is {}x{}",
                    labels.dimensions(),
                    frame.width,
                    frame.height
                ),
            ));
        }
        let mut pixels: BTreeMap<u16, Vec<(u32, u32)>> = BTreeMap::new();
        for (x, y, value) in labels.enumerate_pixels() {
            if value.0[0] > 0 && frame.depth_at(x, y) > 0.0 {
                pixels.entry(value.0[0]).or_default().push((x, y));
            }
        }
        let masks = crate::mask_generator::region_masks(pixels.values(), self.params.min_area);
        self.masks
            .send(outputs, input.seq, MaskSet { frame, masks })
    }
}

#[derive(Clone, Debug, Default, Serialize, Deserialize, ParamDocs)]
#[serde(default, deny_unknown_fields)]
pub struct OracleLabelParams {
    /// ground-truth folder (see `core3d eval semseg --gt`); empty: the recording the map's frames
    /// came from
    pub gt: String,
    /// class table overriding the ground truth's own (optional)
    pub classes: String,
}

impl Params for OracleLabelParams {}

struct OracleLabeler {
    params: OracleLabelParams,
    cache: Option<(PathBuf, GroundTruth, KdTree)>,
    map: Output<ObjectMap>,
}

/// Labels every object of `map` with the majority class of its points' nearest ground-truth
/// points; the score is the fraction of points that agree.
pub fn label_by_majority(map: &mut ObjectMap, gt: &GroundTruth, tree: &KdTree) {
    for object in &mut map.objects {
        let mut votes: BTreeMap<u32, usize> = BTreeMap::new();
        for p in object.points.0.chunks_exact(3) {
            if let Some((nearest, _)) = tree.nearest([p[0], p[1], p[2]]) {
                *votes.entry(gt.class_of_point[nearest]).or_default() += 1;
            }
        }
        let total: usize = votes.values().sum();
        if let Some((&class, &count)) = votes.iter().max_by(|a, b| a.1.cmp(b.1).then(b.0.cmp(a.0)))
        {
            object.label = Some(
                gt.class_name(class)
                    .map_or_else(|| format!("class{class}"), str::to_string),
            );
            object.score = Some(count as f32 / total.max(1) as f32);
        }
    }
}

impl Operator for OracleLabeler {
    fn process(&mut self, input: &Input, outputs: &mut Outputs<'_>) -> Result<(), OperatorError> {
        let mut map = (*MAP_IN.get(input)?).clone();
        let root = if self.params.gt.is_empty() {
            let source = map
                .cameras
                .first()
                .map(|c| c.source.clone())
                .unwrap_or_default();
            root_for("", &source)?
        } else {
            PathBuf::from(&self.params.gt)
        };
        if self
            .cache
            .as_ref()
            .is_none_or(|(cached, _, _)| cached != &root)
        {
            let classes =
                (!self.params.classes.is_empty()).then(|| Path::new(&self.params.classes));
            let gt = read_ground_truth(&root, classes)
                .map_err(|e| OperatorError::file(&e.path, e.message))?;
            let tree = KdTree::new(&gt.points);
            self.cache = Some((root, gt, tree));
        }
        if let Some((_, gt, tree)) = &self.cache {
            label_by_majority(&mut map, gt, tree);
        }
        self.map.send(outputs, input.seq, map)
    }
}
